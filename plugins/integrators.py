"""Time integrators (PHYSICS.md section 2).

``ab2``: second-order Adams–Bashforth on position, angle, velocity and
angular velocity.  A floe without a previous tendency (the first step, or a
floe just created by a process) takes a forward-Euler step instead of AB2
with a zero previous tendency, so the scheme stays second order.

Variable steps (``run.substeps=auto``): with ``r = h_n / h_{n−1}`` the
previous step's tendency is weighted ``x_{n+1} = x_n + h_n[(1 + r/2) f_n −
(r/2) f_{n−1}]``, the variable-step AB2, second order for any step sequence.

``symplectic_euler``: kick then drift (``U += dt F/m``, then
``X += dt U``), first order but symplectic: an undamped contact spring keeps
its energy bounded for ``ω dt < 2``, where AB2 (whose stability region
misses the imaginary axis) gains ``~(ω dt)⁴/4`` per step.  No history, so
floes created mid-run need no special first step.

``verlet``: velocity Verlet (kick–drift–kick, second order, symplectic for
position-dependent forces) in a form that needs one force evaluation per
step although the forces (drag, friction) also depend on velocity.  The
state carries ``u_n`` as a second-order *prediction* ``ũ_n = u_{n−½} +
(h_{n−1}/2) a_{n−1}``; the forces ``a_n = a(x_n, ũ_n)`` are evaluated with
it; the integrator then corrects ``u_n = u_{n−½} + (h_{n−1}/2) a_n``, kicks
``u_{n+½} = u_n + (h_n/2) a_n``, drifts ``x_{n+1} = x_n + h_n u_{n+½}`` and
predicts ``ũ_{n+1} = u_{n+½} + (h_n/2) a_n``.  The prediction error
``(h/2)(a_n − a_{n+1}) = O(h²)`` enters only velocity-dependent forces, so
drift under smooth forcing is second order, while for contacts (forces of
position) the scheme is exactly velocity Verlet: bounded energy for
``ω h < 2``, no AB2-style gain.  A process that changes a floe's velocity
between steps (``state.u`` differs from the stored prediction) has that
change carried into the corrected velocity.  A floe without history (first
step, new floe) starts from its state velocity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba

import floesim
from floesim.parallel import parallel_chunks
from floesim.plugin import Plugin
from floesim.state import FieldSpec

# Previous tendencies: dx/dt, dy/dt, dalpha/dt, du/dt, dv/dt, domega/dt.
HISTORY = "ab2_previous_tendency"
HAS_HISTORY = "ab2_has_history"


@numba.njit(cache=True, error_model="numpy")
def _ab2_step(dt, ratio, x, y, alpha, u, v, omega, force_x, force_y, torque, mass, inertia, previous, has_history):
    """AB2 step ``dt``; ``ratio = dt / previous dt`` (1 for a constant step)."""
    a = 1.0 + 0.5 * ratio
    b = 0.5 * ratio
    for i in range(x.shape[0]):
        t0 = u[i]
        t1 = v[i]
        t2 = omega[i]
        t3 = force_x[i] / mass[i]
        t4 = force_y[i] / mass[i]
        t5 = torque[i] / inertia[i]
        if has_history[i]:
            x[i] += dt * (a * t0 - b * previous[i, 0])
            y[i] += dt * (a * t1 - b * previous[i, 1])
            alpha[i] += dt * (a * t2 - b * previous[i, 2])
            u[i] += dt * (a * t3 - b * previous[i, 3])
            v[i] += dt * (a * t4 - b * previous[i, 4])
            omega[i] += dt * (a * t5 - b * previous[i, 5])
        else:
            x[i] += dt * t0
            y[i] += dt * t1
            alpha[i] += dt * t2
            u[i] += dt * t3
            v[i] += dt * t4
            omega[i] += dt * t5
            has_history[i] = True
        previous[i, 0] = t0
        previous[i, 1] = t1
        previous[i, 2] = t2
        previous[i, 3] = t3
        previous[i, 4] = t4
        previous[i, 5] = t5


class _Integrator(Plugin):
    """What every integrator shares: it owns the kinematic fields and has no parameters."""

    owns = ("x", "y", "alpha", "u", "v", "omega")

    @dataclass
    class Params:
        pass


class _MultistepIntegrator(_Integrator):
    """An integrator that remembers the previous step ``previous_dt`` (s) for variable steps."""

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        self.previous_dt = None


class AdamsBashforth2(_MultistepIntegrator):
    """AB2 with a forward-Euler first step per floe."""

    @floesim.hookimpl
    def floesim_state_fields(self):
        return [
            # A floe made by a process restarts with a forward-Euler step.
            FieldSpec(HISTORY, "mixed", "AB2 previous tendencies (u, v, omega, du/dt, dv/dt, domega/dt)", shape=(6,),
                      on_split="fill", on_merge="fill"),
            FieldSpec(HAS_HISTORY, "1", "floe has an AB2 previous tendency", dtype="bool", fill=False,
                      on_split="fill", on_merge="fill"),
        ]

    @floesim.hookimpl
    def floesim_integrate(self, state, clock):
        ratio = 1.0 if self.previous_dt is None else clock.dt / self.previous_dt
        self.previous_dt = clock.dt
        _ab2_step(clock.dt, ratio, state.x, state.y, state.alpha, state.u, state.v, state.omega,
                  state.force_x, state.force_y, state.torque, state.mass, state.inertia,
                  state.fields[HISTORY], state.fields[HAS_HISTORY])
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


VERLET_HALF = "verlet_half_velocity"
VERLET_PREDICTED = "verlet_predicted_velocity"
VERLET_HAS_HISTORY = "verlet_has_history"


@numba.njit(cache=True, error_model="numpy")
def _verlet_range(lo, hi, dt, previous_dt, x, y, alpha, u, v, omega, force_x, force_y, torque, mass, inertia,
                  half, predicted, has_history):
    """One velocity-Verlet step with a predicted velocity (see the module docstring) of floes ``lo:hi``."""
    for i in range(lo, hi):
        a0 = force_x[i] / mass[i]
        a1 = force_y[i] / mass[i]
        a2 = torque[i] / inertia[i]
        if has_history[i]:
            # Corrected u_n, plus any change made to the state velocity since the prediction.
            u0 = half[i, 0] + 0.5 * previous_dt * a0 + (u[i] - predicted[i, 0])
            u1 = half[i, 1] + 0.5 * previous_dt * a1 + (v[i] - predicted[i, 1])
            u2 = half[i, 2] + 0.5 * previous_dt * a2 + (omega[i] - predicted[i, 2])
        else:
            u0 = u[i]
            u1 = v[i]
            u2 = omega[i]
            has_history[i] = True
        h0 = u0 + 0.5 * dt * a0
        h1 = u1 + 0.5 * dt * a1
        h2 = u2 + 0.5 * dt * a2
        x[i] += dt * h0
        y[i] += dt * h1
        alpha[i] += dt * h2
        half[i, 0] = h0
        half[i, 1] = h1
        half[i, 2] = h2
        u[i] = h0 + 0.5 * dt * a0
        v[i] = h1 + 0.5 * dt * a1
        omega[i] = h2 + 0.5 * dt * a2
        predicted[i, 0] = u[i]
        predicted[i, 1] = v[i]
        predicted[i, 2] = omega[i]


_FLOE_CHUNK = 64  # floes per parallel chunk: drag's, so a thread updates the floes whose drag it computed
_FLOE_PARALLEL_MIN = 512  # floes below which the step runs serially


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _verlet_chunks(n_chunks, dt, previous_dt, x, y, alpha, u, v, omega, force_x, force_y, torque, mass, inertia,
                   half, predicted, has_history):
    n = x.shape[0]
    for c in numba.prange(n_chunks):
        _verlet_range(c * _FLOE_CHUNK, min((c + 1) * _FLOE_CHUNK, n), dt, previous_dt, x, y, alpha, u, v, omega,
                      force_x, force_y, torque, mass, inertia, half, predicted, has_history)


def _verlet_step(dt, previous_dt, x, *rest):
    """:func:`_verlet_range` over all floes (its arguments after ``lo, hi``), in parallel chunks
    when that pays (the floes are independent: the result does not depend on the thread count)."""
    n = x.shape[0]
    n_chunks = parallel_chunks(n, _FLOE_CHUNK, _FLOE_PARALLEL_MIN)
    if n_chunks:
        _verlet_chunks(n_chunks, dt, previous_dt, x, *rest)
    else:
        _verlet_range(0, n, dt, previous_dt, x, *rest)


class VelocityVerlet(_MultistepIntegrator):
    """Velocity Verlet with a second-order velocity predictor for velocity-dependent forces."""

    @floesim.hookimpl
    def floesim_state_fields(self):
        return [
            # A floe made from others restarts the scheme (its centroid velocity is not the parent's).
            FieldSpec(VERLET_HALF, "m/s, rad/s", "velocity Verlet half-step velocity (u, v, omega)", shape=(3,),
                      on_split="fill", on_merge="fill"),
            FieldSpec(VERLET_PREDICTED, "m/s, rad/s", "velocity predicted for the next force evaluation",
                      shape=(3,), on_split="fill", on_merge="fill"),
            FieldSpec(VERLET_HAS_HISTORY, "1", "floe has a velocity Verlet half-step velocity", dtype="bool",
                      fill=False, on_split="fill", on_merge="fill"),
        ]

    @floesim.hookimpl
    def floesim_integrate(self, state, clock):
        previous_dt = clock.dt if self.previous_dt is None else self.previous_dt
        self.previous_dt = clock.dt
        _verlet_step(clock.dt, previous_dt, state.x, state.y, state.alpha, state.u, state.v, state.omega,
                     state.force_x, state.force_y, state.torque, state.mass, state.inertia,
                     state.fields[VERLET_HALF], state.fields[VERLET_PREDICTED], state.fields[VERLET_HAS_HISTORY])
        return True
