"""Time integrators (docs/physics/model.md section 2).

``ab2``: second-order Adams–Bashforth on position, angle, velocity and
angular velocity.  Variable steps (``run.substeps=auto``): with ``r = h_n /
h_{n−1}`` the previous tendency is weighted ``x_{n+1} = x_n + h_n[(1 + r/2)
f_n − (r/2) f_{n−1}]``, the variable-step AB2, second order for any step
sequence.  The first step of a run takes forward Euler (not AB2 with a zero
previous tendency), and so does the first step of a floe made without
parents (packing); a floe made from others inherits its parents' history.

``symplectic_euler``: kick then drift (``U += dt F/m``, then
``X += dt U``), first order but symplectic: an undamped contact spring keeps
its energy bounded for ``ω dt < 2``, where AB2 (whose stability region
misses the imaginary axis) gains ``~(ω dt)⁴/4`` per step.  No history.

``verlet``: velocity Verlet (kick–drift–kick, second order, symplectic for
position-dependent forces) in a form that needs one force evaluation per
step although the forces (drag, friction) also depend on velocity.  Between
steps the state carries ``u_n`` as a second-order *prediction* ``ũ_n =
u_{n−½} + (h_{n−1}/2) a_{n−1}``; the forces ``a_n = a(x_n, ũ_n)`` are
evaluated with it; the integrator corrects ``u_n = u_{n−½} + (h_{n−1}/2)
a_n``, kicks ``u_{n+½} = u_n + (h_n/2) a_n``, drifts ``x_{n+1} = x_n + h_n
u_{n+½}`` and predicts ``ũ_{n+1} = u_{n+½} + (h_n/2) a_n``.  The prediction
error ``(h/2)(a_n − a_{n+1}) = O(h²)`` enters only velocity-dependent
forces, so drift under smooth forcing is second order, while for contacts
(forces of position) the scheme is exactly velocity Verlet: bounded energy
for ``ω h < 2``, no AB2-style gain.

**History as a velocity offset, and exact momentum through processes.**
Both multistep schemes keep their history as one velocity offset per floe,
``Δ = (h/2) a`` of the last step (field ``ab2_velocity_offset`` /
``verlet_velocity_offset``): the state velocity is ``u = u_s + Δ``, where
the *settled* velocity ``u_s`` (Verlet: the half-step velocity ``u_{n+½}``)
is what the next step builds on, ``u_{n+1} = u_s + c a_n`` with one weight
``c`` for every floe.  The core hands the processes the settled velocities
(:func:`~floesim.engine.hookspecs.floesim_before_processes` subtracts ``Δ``,
:func:`~floesim.engine.hookspecs.floesim_after_processes` adds it back), so a
process that conserves ``Σ m u`` and ``Σ (X × m u + I ω)`` on what it is
given — rafting moving mass between floes, welding, fracture, removal —
leaves the next step's momentum and angular momentum exact: the offsets
are added and removed per floe, whatever their masses did in between, and
``Σ c F = 0`` for the internal forces.  A floe made from others inherits
its parents' offset (``copy`` on split, ``mass_mean`` on merge: its
prediction stays consistent); velocity Verlet conserves linear and angular
momentum of the settled velocities exactly across steps and processes
(contact forces are equal and opposite, torques are about centroids).
AB2's position update mixes two velocities, so it conserves linear
momentum exactly but angular momentum only to its truncation error.

Variable-step AB2 weights the previous tendency by ``r²`` in this form
(``u_{n+1} = u_n − r² Δ + h(1 + r/2) a_n``); ``Σ m Δ`` is zero between
steps (``Δ ∝ F/m``) but a process that moves mass changes it, so on the
first step after a process phase with ``r ≠ 1`` AB2 uses the weights
``u_{n+1} = u_n − Δ + h(1 + 1/(2r)) a_n`` instead (the velocity-Verlet
weights: exact momentum, first order locally at that one step).  With a
constant step (``run.substeps`` fixed) AB2 is AB2 throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

import floesim
from floesim.engine.plugin import Plugin
from floesim.geometry.parallel import Launcher
from floesim.model.state import FieldSpec

AB2_VELOCITY_OFFSET = "ab2_velocity_offset"
AB2_PREVIOUS_VELOCITY = "ab2_previous_velocity"


@numba.njit(cache=True, error_model="numpy")
def _ab2_step(dt, ratio, settled_weights, x, y, alpha, u, v, omega, force_x, force_y, torque, mass, inertia,
              offset, previous_velocity):
    """AB2 step ``dt``; ``ratio = dt / previous dt`` (1 for a constant step).

    ``offset``: the velocity offsets ``Δ = (h/2) a`` of the previous step (NaN: none, forward
    Euler); ``previous_velocity``: ``u_{n−1}, v_{n−1}, ω_{n−1}`` for the position update (NaN:
    none, forward Euler); ``settled_weights``: use the velocity-Verlet weights on the previous
    tendency (the first step after a process phase with ``ratio != 1``, see the module docstring).
    """
    ratio2 = ratio * ratio
    a = 1.0 + 0.5 * ratio
    b = 0.5 * ratio
    kick = 1.0 + 0.5 / ratio
    for i in range(x.shape[0]):
        acc0 = force_x[i] / mass[i]
        acc1 = force_y[i] / mass[i]
        acc2 = torque[i] / inertia[i]
        if math.isnan(previous_velocity[i, 0]):
            x[i] += dt * u[i]
            y[i] += dt * v[i]
            alpha[i] += dt * omega[i]
        else:
            x[i] += dt * (a * u[i] - b * previous_velocity[i, 0])
            y[i] += dt * (a * v[i] - b * previous_velocity[i, 1])
            alpha[i] += dt * (a * omega[i] - b * previous_velocity[i, 2])
        previous_velocity[i, 0] = u[i]
        previous_velocity[i, 1] = v[i]
        previous_velocity[i, 2] = omega[i]
        if math.isnan(offset[i, 0]):
            u[i] += dt * acc0
            v[i] += dt * acc1
            omega[i] += dt * acc2
        elif settled_weights:
            u[i] += dt * kick * acc0 - offset[i, 0]
            v[i] += dt * kick * acc1 - offset[i, 1]
            omega[i] += dt * kick * acc2 - offset[i, 2]
        else:
            u[i] += dt * a * acc0 - ratio2 * offset[i, 0]
            v[i] += dt * a * acc1 - ratio2 * offset[i, 1]
            omega[i] += dt * a * acc2 - ratio2 * offset[i, 2]
        offset[i, 0] = 0.5 * dt * acc0
        offset[i, 1] = 0.5 * dt * acc1
        offset[i, 2] = 0.5 * dt * acc2


@numba.njit(cache=True, error_model="numpy")
def _shift_velocities(sign, u, v, omega, offset):
    """``u += sign * Δ`` for every floe with an offset (NaN offsets: none)."""
    for i in range(u.shape[0]):
        if not math.isnan(offset[i, 0]):
            u[i] += sign * offset[i, 0]
            v[i] += sign * offset[i, 1]
            omega[i] += sign * offset[i, 2]


def settled_velocities(state):
    """The settled velocities ``(u, v, omega)`` (m/s, m/s, rad/s; copies): the state velocities
    minus the multistep integrator's velocity offset, if the state carries one (see the module
    docstring).  Their momentum and angular momentum are what the integrators and processes
    conserve; the state velocities between steps are the integrators' predictions."""
    for name in (AB2_VELOCITY_OFFSET, VERLET_VELOCITY_OFFSET):
        if name in state.fields:
            offset = np.nan_to_num(state.fields[name])
            return state.u - offset[:, 0], state.v - offset[:, 1], state.omega - offset[:, 2]
    return state.u.copy(), state.v.copy(), state.omega.copy()


class _Integrator(Plugin):
    """Time integration of floe motion.

    What every integrator shares: it owns the kinematic fields and has no parameters.
    """

    # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize
    saved = ("previous_dt", "processes_ran")

    writes = ("x", "y", "alpha", "u", "v", "omega")

    @dataclass
    class Params:
        pass


class _MultistepIntegrator(_Integrator):
    """An integrator whose history is a velocity offset per floe (see the module docstring).

    ``previous_dt`` (s) is the previous step, for variable steps; the offsets are taken off the
    state velocities before the process phase and put back after it.
    """

    offset_field: str  # name of the (n, 3) velocity-offset field (m/s, m/s, rad/s)

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        self.previous_dt = None
        self.processes_ran = False

    def offset_spec(self, fill):
        # A floe made from others keeps its parents' offset, so its prediction stays consistent
        # and the offsets added after the processes are the ones the next step removes.
        return FieldSpec(self.offset_field, "m/s, m/s, rad/s",
                         "velocity offset (h/2) a of the last step: state velocity minus settled velocity",
                         shape=(3,), fill=fill, on_split="copy", on_merge="mass_mean")

    @floesim.hookimpl
    def floesim_before_processes(self, state, clock):
        _shift_velocities(-1.0, state.u, state.v, state.omega, state.fields[self.offset_field])

    @floesim.hookimpl
    def floesim_after_processes(self, state, clock):
        _shift_velocities(1.0, state.u, state.v, state.omega, state.fields[self.offset_field])
        self.processes_ran = True


class AdamsBashforth2(_MultistepIntegrator):
    """AB2 with a forward-Euler first step per floe."""

    offset_field = AB2_VELOCITY_OFFSET

    @floesim.hookimpl
    def floesim_state_fields(self):
        return [
            self.offset_spec(math.nan),  # NaN: no previous tendency (forward Euler)
            # The centroid velocity of a floe made from others is not its parents' centroid
            # velocity: its first position update is forward Euler.
            FieldSpec(AB2_PREVIOUS_VELOCITY, "m/s, m/s, rad/s", "AB2 previous velocity (u, v, omega)", shape=(3,),
                      fill=math.nan, on_split="fill", on_merge="fill"),
        ]

    @floesim.hookimpl
    def floesim_integrate(self, state, clock):
        ratio = 1.0 if self.previous_dt is None else clock.dt / self.previous_dt
        settled_weights = self.processes_ran and ratio != 1.0
        self.previous_dt = clock.dt
        self.processes_ran = False
        _ab2_step(clock.dt, ratio, settled_weights, state.x, state.y, state.alpha, state.u, state.v, state.omega,
                  state.force_x, state.force_y, state.torque, state.mass, state.inertia,
                  state.fields[AB2_VELOCITY_OFFSET], state.fields[AB2_PREVIOUS_VELOCITY])
        return True


@numba.njit(cache=True, error_model="numpy")
def _kick_drift(dt, x, y, alpha, u, v, omega, force_x, force_y, torque, mass, inertia):
    for i in range(x.shape[0]):
        u[i] += dt * force_x[i] / mass[i]
        v[i] += dt * force_y[i] / mass[i]
        omega[i] += dt * torque[i] / inertia[i]
        x[i] += dt * u[i]
        y[i] += dt * v[i]
        alpha[i] += dt * omega[i]


class SymplecticEuler(_Integrator):
    """Semi-implicit (symplectic) Euler: velocities first, then positions with the new velocities."""

    @floesim.hookimpl
    def floesim_integrate(self, state, clock):
        _kick_drift(clock.dt, state.x, state.y, state.alpha, state.u, state.v, state.omega,
                    state.force_x, state.force_y, state.torque, state.mass, state.inertia)
        return True


VERLET_VELOCITY_OFFSET = "verlet_velocity_offset"


@numba.njit(cache=True, error_model="numpy")
def _verlet_range(lo, hi, dt, previous_dt, x, y, alpha, u, v, omega, force_x, force_y, torque, mass, inertia,
                  offset):
    """One velocity-Verlet step of floes ``lo:hi`` (see the module docstring); ``previous_dt`` is 0
    on a run's first step (the state velocity is then ``u_0`` itself)."""
    for i in range(lo, hi):
        a0 = force_x[i] / mass[i]
        a1 = force_y[i] / mass[i]
        a2 = torque[i] / inertia[i]
        # Corrected u_n: the settled (half-step) velocity plus the previous step's closing half kick.
        h0 = u[i] - offset[i, 0] + 0.5 * previous_dt * a0 + 0.5 * dt * a0
        h1 = v[i] - offset[i, 1] + 0.5 * previous_dt * a1 + 0.5 * dt * a1
        h2 = omega[i] - offset[i, 2] + 0.5 * previous_dt * a2 + 0.5 * dt * a2
        x[i] += dt * h0
        y[i] += dt * h1
        alpha[i] += dt * h2
        offset[i, 0] = 0.5 * dt * a0
        offset[i, 1] = 0.5 * dt * a1
        offset[i, 2] = 0.5 * dt * a2
        u[i] = h0 + offset[i, 0]
        v[i] = h1 + offset[i, 1]
        omega[i] = h2 + offset[i, 2]


_FLOE_CHUNK = 64  # floes per parallel chunk: drag's, so a thread updates the floes whose drag it computed
_FLOE_PARALLEL_MIN = 512  # floes below which the step runs serially


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _verlet_chunks(n_chunks, dt, previous_dt, x, y, alpha, u, v, omega, force_x, force_y, torque, mass, inertia,
                   offset):
    n = x.shape[0]
    for c in numba.prange(n_chunks):
        _verlet_range(c * _FLOE_CHUNK, min((c + 1) * _FLOE_CHUNK, n), dt, previous_dt, x, y, alpha, u, v, omega,
                      force_x, force_y, torque, mass, inertia, offset)


_VERLET = Launcher(serial_range=_verlet_range, parallel=_verlet_chunks, chunk=_FLOE_CHUNK,
                   min_items=_FLOE_PARALLEL_MIN)


def _verlet_step(dt, previous_dt, x, y, alpha, u, v, omega, force_x, force_y, torque, mass, inertia, offset):
    """:func:`_verlet_range` over all floes, in parallel chunks when that pays (the floes are
    independent: the result does not depend on the thread count)."""
    _VERLET(x.shape[0], dt, previous_dt, x, y, alpha, u, v, omega, force_x, force_y, torque, mass, inertia, offset)


class VelocityVerlet(_MultistepIntegrator):
    """Velocity Verlet with a second-order velocity predictor for velocity-dependent forces."""

    offset_field = VERLET_VELOCITY_OFFSET

    @floesim.hookimpl
    def floesim_state_fields(self):
        # 0: a floe made without parents starts from its state velocity as a settled velocity.
        return [self.offset_spec(0.0)]

    @floesim.hookimpl
    def floesim_integrate(self, state, clock):
        previous_dt = 0.0 if self.previous_dt is None else self.previous_dt
        self.previous_dt = clock.dt
        _verlet_step(clock.dt, previous_dt, state.x, state.y, state.alpha, state.u, state.v, state.omega,
                     state.force_x, state.force_y, state.torque, state.mass, state.inertia,
                     state.fields[VERLET_VELOCITY_OFFSET])
        return True
