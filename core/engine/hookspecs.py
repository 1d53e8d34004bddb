"""Hook specifications: the phases of a floesim step.

Every physical process is a plugin implementing some of these hooks.  The
core calls each hook at most once per phase per step, with keyword
arguments, and only on the plugins that are due (a plugin's ``every:``
schedule); plugins run in the order the config's ``pipeline`` lists them.
A hook is never called per floe or per contact: implementations work on the
whole :class:`~floesim.model.state.FloeState` with vectorized or numba kernels.

One step, in order::

    zero force accumulators
    floesim_add_forces          drag, contacts, walls ... (accumulate)
    floesim_integrate           the integrator advances x, y, alpha, u, v, omega
    floesim_constrain           boundaries: periodic wrap, open-side removal
    (instability guard)
    floesim_before_processes    on steps where a process is due: the integrator settles velocities
    floesim_process             interval processes that change floes, in pipeline order
    floesim_after_processes     the integrator restores its velocity prediction
    floesim_diagnostics         plugin output fields, at output steps only
    floesim_summary             plugin scalars for /summary, at output steps only
    floesim_report              end-of-run summary lines (once per run)

Write a plugin as a class with methods named after these hooks, decorated
with :data:`floesim.hookimpl` (see ``README.md`` for a worked example).
"""

from __future__ import annotations

import pluggy

PROJECT = "floesim"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


# --------------------------------------------------------------- configure
@hookspec
def floesim_state_fields(clock):
    """Return the extra per-floe fields this plugin needs, as a list of
    :class:`~floesim.model.state.FieldSpec`.

    Called once before any floe is created.  The core allocates exactly the
    fields declared by the registered plugins.  ``clock`` (a
    :class:`~floesim.model.clock.Clock`) is there for a field whose shape
    follows the time step (``clock.dt``, s: a buffer of the last steps of a
    window given in seconds); most implementations take no argument.
    """


@hookspec
def floesim_initialize(simulation):
    """Prepare the plugin once the initial floes exist.

    :param simulation: the :class:`~floesim.engine.simulation.Simulation`; plugins
        may read ``simulation.state``, ``simulation.domain``,
        ``simulation.clock`` and draw their random generator with
        ``simulation.rng_for(self.name)``.
    """


# ------------------------------------------------------------------ forces
@hookspec
def floesim_add_forces(state, clock):
    """Add this step's forces (N) and torques (N m, about each centroid) into
    ``state.force_x``, ``state.force_y`` and ``state.torque``.

    The accumulators are zeroed by the core before this phase.  Never
    overwrite them: several plugins contribute.
    """


@hookspec
def floesim_stable_dt(state, clock):
    """Return the largest stable time step this plugin's forces allow for
    the current state, for a step of ``clock.dt`` (s) from ``clock.time``: a :class:`~floesim.model.clock.StableBound` (``dt`` in s,
    the ``floe_ids`` that set it, its ``cause`` and a ``remedy``), a number
    of seconds, or ``None`` if it imposes no bound.

    The core takes the smallest answer of all plugins and compares it
    with ``run.dt``; ``run.substeps=auto`` splits the step to it, and a
    step that would need more than ``run.max_substeps`` stops the run with
    a message naming the bound's floes, cause and remedy.
    """


# --------------------------------------------------------------- integrate
@hookspec(firstresult=True)
def floesim_integrate(state, clock):
    """Advance positions, angles, velocities and angular velocities by
    ``clock.dt`` from the accumulated forces.  Exactly one integrator runs;
    return ``True`` once done.
    """


@hookspec
def floesim_constrain(state, clock):
    """Apply domain constraints after integration: wrap periodic positions,
    remove floes that left through open sides (recording their mass).
    """


# ---------------------------------------------------------------- process
@hookspec
def floesim_before_processes(state, clock):
    """Called once before the process phase, on steps where at least one
    ``floesim_process`` is due (not otherwise).

    A multistep integrator makes ``state.u``, ``state.v`` and ``state.omega``
    its *settled* velocities here (m/s, rad/s): the velocities the next step
    builds on, whose momentum ``Σ m U`` and angular momentum
    ``Σ (X × m U + I ω)`` the processes must conserve, so that a change of
    mass, inertia or existence between steps leaves the integrator's
    momentum exact.  See :mod:`floesim.plugins.integrators`.
    """


@hookspec
def floesim_after_processes(state, clock):
    """Called once after the process phase, whenever
    :func:`floesim_before_processes` was: the integrator puts its velocity
    prediction back onto the (possibly changed) floes."""


@hookspec
def floesim_process(state, clock):
    """Run an interval process that changes floes (fracture, welding,
    ridging, thermodynamics, packing, simplification ...).

    Must conserve mass and linear momentum, and angular momentum where the
    physics says so, of the velocities it is handed (the integrator's settled
    velocities, see :func:`floesim_before_processes`); add and remove floes in batches with
    ``state.add(..., parents=[[ids]], process=self.key)`` (children first,
    then ``state.remove(rows)`` of the parents) and change shapes or
    thicknesses in place with ``state.reshape(rows, polygons, h=...,
    motion=...)``.
    """


# ------------------------------------------------------------- diagnostics
@hookspec
def floesim_diagnostics(state, clock):
    """At output steps, return a dict of extra output fields.

    ``{name: (array of length state.n, attrs)}`` adds a per-floe field to the
    ``/floes`` group (trailing dimensions allowed, e.g. 2×2 tensors);
    ``{"group/name": (array, attrs)}`` appends one array per output time to
    ``/group`` with dims ``(time, …)`` (coordinates set once with
    ``simulation.writer.set_group_coords``).  ``attrs`` holds at least
    ``units`` and ``long_name``.
    """


@hookspec
def floesim_summary(state, clock):
    """At output steps, return a dict of extra scalars for the ``/summary`` group.

    ``{name: (value, attrs)}``: one float per output time, appended to
    ``/summary`` beside the core's totals (dimension ``time``).  ``attrs``
    holds at least ``units`` and ``long_name``.  Use it for run-wide
    budgets and counters (dissolved mass, mass moved by a process, how many
    steps exceeded a bound); a counter is cumulative since the start of
    the run unless its ``long_name`` says otherwise.

    Mass budget convention: the plugin that holds ice outside the floe
    arrays reports it as ``dissolved_mass`` (kg), so that
    ``total_mass + dissolved_mass + exported_mass`` is constant for a
    mechanical scene; a process reports the mass it moved as
    ``<key>_mass`` (kg, cumulative, e.g. ``fracture_mass``).
    """


@hookspec
def floesim_report(simulation):
    """At the end of a run, return the lines (a list of str) a user must see.

    Called once after the last step; the lines are printed after the one-line
    ``floesim: N steps ...``, so return only what needs attention, e.g.
    ``dt above stable bound on 12 of 2000 steps``, and nothing when all went
    well (counters a user may want go to ``/summary``, see ``floesim_summary``).
    """


@hookspec
def floesim_finalize(simulation):
    """Release resources at the end of a run (also after an error)."""
