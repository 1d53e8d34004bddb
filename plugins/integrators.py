"""Time integrators (PHYSICS.md section 2).

``ab2``: second-order Adams–Bashforth on position, angle, velocity and
angular velocity.  A floe without a previous tendency (the first step, or a
floe just created by a process) takes a forward-Euler step instead of AB2
with a zero previous tendency, so the scheme stays second order.

``symplectic_euler``: kick then drift (``U += dt F/m``, then
``X += dt U``), first order but symplectic: an undamped contact spring keeps
its energy bounded for ``ω dt < 2``, where AB2 (whose stability region
misses the imaginary axis) gains ``~(ω dt)⁴/4`` per step.  No history, so
floes created mid-run need no special first step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba

import floesim
from floesim.plugin import Plugin
from floesim.state import FieldSpec

# Previous tendencies: dx/dt, dy/dt, dalpha/dt, du/dt, dv/dt, domega/dt.
HISTORY = "ab2_previous_tendency"
HAS_HISTORY = "ab2_has_history"


@numba.njit(cache=True)
def _ab2_step(dt, x, y, alpha, u, v, omega, force_x, force_y, torque, mass, inertia, previous, has_history):
    for i in range(x.shape[0]):
        t0 = u[i]
        t1 = v[i]
        t2 = omega[i]
        t3 = force_x[i] / mass[i]
        t4 = force_y[i] / mass[i]
        t5 = torque[i] / inertia[i]
        if has_history[i]:
            x[i] += dt * (1.5 * t0 - 0.5 * previous[i, 0])
            y[i] += dt * (1.5 * t1 - 0.5 * previous[i, 1])
            alpha[i] += dt * (1.5 * t2 - 0.5 * previous[i, 2])
            u[i] += dt * (1.5 * t3 - 0.5 * previous[i, 3])
            v[i] += dt * (1.5 * t4 - 0.5 * previous[i, 4])
            omega[i] += dt * (1.5 * t5 - 0.5 * previous[i, 5])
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


class AdamsBashforth2(Plugin):
    """AB2 with a forward-Euler first step per floe."""

    owns = ("x", "y", "alpha", "u", "v", "omega")

    @dataclass
    class Params:
        pass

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
        _ab2_step(clock.dt, state.x, state.y, state.alpha, state.u, state.v, state.omega,
                  state.force_x, state.force_y, state.torque, state.mass, state.inertia,
                  state.fields[HISTORY], state.fields[HAS_HISTORY])
        return True


@numba.njit(cache=True)
def _kick_drift(dt, x, y, alpha, u, v, omega, force_x, force_y, torque, mass, inertia):
    for i in range(x.shape[0]):
        u[i] += dt * force_x[i] / mass[i]
        v[i] += dt * force_y[i] / mass[i]
        omega[i] += dt * torque[i] / inertia[i]
        x[i] += dt * u[i]
        y[i] += dt * v[i]
        alpha[i] += dt * omega[i]


class SymplecticEuler(Plugin):
    """Semi-implicit (symplectic) Euler: velocities first, then positions with the new velocities."""

    owns = ("x", "y", "alpha", "u", "v", "omega")

    @dataclass
    class Params:
        pass

    @floesim.hookimpl
    def floesim_integrate(self, state, clock):
        _kick_drift(clock.dt, state.x, state.y, state.alpha, state.u, state.v, state.omega,
                    state.force_x, state.force_y, state.torque, state.mass, state.inertia)
        return True
