"""Integrators against their closed forms under a constant force (a uniform wind, no ocean).

With acceleration ``a`` constant, the exact motion is ``x(t) = x0 + u0 t + a t²/2``:

* ``verlet`` reproduces it exactly;
* ``ab2`` takes a forward-Euler first step (which misses ``a Δt²/2``) and is
  then exact for a quadratic, so ``x_n = x(t_n) − a Δt²/2`` for ``n ≥ 1``;
* ``symplectic_euler`` (kick, then drift) gives ``x_n = x(t_n) + a t_n Δt / 2``.

All three give ``u_n = u0 + a t_n``.  A 1 % change in any weight of any
scheme shows in these numbers at 1e-9.
"""

import numpy as np
import pytest

import floesim
from conftest import square

DT = 10.0
WIND = (8.0, -6.0)  # m/s: |U| = 10
RHO_AIR, CD_AIR, RHO_ICE, H = 1.2, 1e-3, 920.0, 0.9


def pushed_floe(integrator, u0=(0.05, 0.02)):
    cfg = floesim.compose(["floes.count=0", "ocean=none", "atmos=uniform", f"atmos.u={WIND[0]}",
                           f"atmos.v={WIND[1]}", f"integrator={integrator}", "run.substeps=1", f"run.dt={DT}",
                           "domain.x0=-1e6", "domain.x1=1e6", "domain.y0=-1e6", "domain.y1=1e6"])
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(100.0, -50.0, 1000.0)], H, u=u0[0], v=u0[1])
    return floesim.Simulation(cfg, state=state, output=False)


def acceleration():
    speed = np.hypot(*WIND)
    return np.array(WIND) * RHO_AIR * CD_AIR * speed / (RHO_ICE * H)  # tau / (rho_ice h)


@pytest.mark.parametrize("integrator", ["ab2", "verlet", "symplectic_euler"])
def test_constant_force_motion_is_the_closed_form_of_each_scheme(integrator):
    u0 = np.array([0.05, 0.02])
    sim = pushed_floe(integrator, u0)
    a = acceleration()
    x0 = np.array([sim.state.x[0], sim.state.y[0]])
    for n in range(1, 41):
        sim.step()
        t = n * DT
        exact = x0 + u0 * t + a * t * t / 2
        offset = {"ab2": -a * DT * DT / 2, "verlet": 0.0 * a, "symplectic_euler": a * t * DT / 2}[integrator]
        got = np.array([sim.state.x[0], sim.state.y[0]])
        assert np.allclose(got, exact + offset, rtol=0, atol=1e-7), (n, got - exact - offset)  # m; a Δt² = 1.2e-2 m
        assert np.allclose([sim.state.u[0], sim.state.v[0]], u0 + a * t, rtol=0, atol=1e-13), n
        assert sim.state.omega[0] == 0.0 and sim.state.alpha[0] == 0.0


def test_the_ab2_offset_is_the_missing_first_step_term():
    """The offset between AB2 and the exact motion is −a Δt²/2, not 0 (AB2 with a zero previous tendency
    would start from x0 + 1.5 u0 Δt) and not growing (second order afterwards)."""
    sim = pushed_floe("ab2", (0.0, 0.0))
    sim.step()
    a = acceleration()
    assert sim.state.x[0] - 100.0 == pytest.approx(0.0, abs=1e-12)  # Euler: x1 = x0 + Δt u0, u0 = 0
    assert sim.state.u[0] == pytest.approx(a[0] * DT, rel=1e-12)


@pytest.mark.parametrize("integrator", ["verlet", "symplectic_euler"])
def test_a_velocity_change_made_between_steps_is_integrated(integrator):
    """A process that changes a floe's velocity between steps (corner grinding's rigid remainder,
    simplification's momentum fix) must see that velocity used by the next step (verlet carries it
    into its corrected velocity; AB2 weights it by 3/2 with the rest of the current tendency)."""
    sim = pushed_floe(integrator)
    for _ in range(5):
        sim.step()
    kick = np.array([0.3, -0.2])
    reference = pushed_floe(integrator)
    for _ in range(5):
        reference.step()
    sim.state.u[0] += kick[0]
    sim.state.v[0] += kick[1]
    x_ref, x_kicked = reference.state.x[0], sim.state.x[0]
    sim.step()
    reference.step()
    # The kick moves the floe by Δt × kick more in this step, for every scheme.
    assert sim.state.x[0] - reference.state.x[0] == pytest.approx(kick[0] * DT + (x_kicked - x_ref), rel=1e-9)
    assert sim.state.v[0] - reference.state.v[0] == pytest.approx(kick[1], rel=1e-9)


@pytest.mark.parametrize("integrator", ["ab2", "verlet", "symplectic_euler"])
def test_constant_force_and_torque_driven_directly(integrator):
    """The integrator alone, given a constant force and torque each step: the same closed forms for
    the centroid (x and y) and for the angle (α with the angular acceleration T / I)."""
    sim = pushed_floe(integrator, (0.03, -0.01))
    s = sim.state
    s.omega[0] = 2e-5
    step = next(p for p in sim.plugins if p.key == "integrator")
    force, torque = np.array([4.0e4, -2.5e4]), 3.0e9
    acc = np.append(force / s.mass[0], torque / s.inertia[0])
    start = np.array([s.x[0], s.y[0], s.alpha[0]])
    speed0 = np.array([s.u[0], s.v[0], s.omega[0]])
    for n in range(1, 31):
        s.force_x[:], s.force_y[:], s.torque[:] = force[0], force[1], torque
        step.floesim_integrate(state=s, clock=sim.clock)
        t = n * DT
        exact = start + speed0 * t + acc * t * t / 2
        offset = {"ab2": -acc * DT * DT / 2, "verlet": 0.0 * acc, "symplectic_euler": acc * t * DT / 2}[integrator]
        got = np.array([s.x[0], s.y[0], s.alpha[0]])
        assert np.allclose(got[:2], (exact + offset)[:2], rtol=0, atol=1e-7), (n, got - exact - offset)
        assert got[2] == pytest.approx((exact + offset)[2], rel=1e-10), n
        assert np.allclose([s.u[0], s.v[0], s.omega[0]], speed0 + acc * t, rtol=1e-12, atol=1e-15), n
