"""Drag physics against analytic results (docs/physics/model.md sections 2-3)."""

import numpy as np
import pytest

import floesim
from conftest import single_floe_sim, square

RHO_AIR, CD_AIR, RHO_OCN, CD_OCN, RHO_ICE = 1.2, 1e-3, 1027.0, 3e-3, 920.0
NO_FORCING = ["ocean=uniform", "atmos=none", "domain.x0=-1e6", "domain.x1=1e6", "domain.y0=-1e6", "domain.y1=1e6"]


@pytest.mark.parametrize("quadrature", ["gauss", "monte_carlo"])
def test_free_drift_terminal_speed(quadrature):
    wind = np.array([8.0, 6.0])  # |u_atm| = 10 m/s
    sim = single_floe_sim([*NO_FORCING, "atmos=uniform", f"atmos.u={wind[0]}", f"atmos.v={wind[1]}",
                           f"drag.quadrature={quadrature}", "run.dt=20"])
    sim.run(2000, progress=False)  # 11 h: many e-folding times
    s = sim.state
    terminal = np.linalg.norm(wind) * np.sqrt(RHO_AIR * CD_AIR / (RHO_OCN * CD_OCN))
    speed = np.hypot(s.u[0], s.v[0])
    assert abs(speed - terminal) / terminal < 0.01
    direction = np.array([s.u[0], s.v[0]]) / speed
    assert np.allclose(direction, wind / 10.0, atol=1e-6)
    assert abs(s.omega[0]) < 1e-12


def test_spin_down_in_still_water_without_translation():
    sim = single_floe_sim(NO_FORCING, omega=1e-3)
    omegas = []
    for _ in range(300):
        sim.step()
        omegas.append(sim.state.omega[0])
    omegas = np.array(omegas)
    assert np.all(np.diff(omegas) < 0) and omegas[-1] > 0
    assert omegas[-1] < 0.5e-3
    # A square is symmetric: the deterministic quadrature gives no net force.
    assert abs(sim.state.u[0]) < 1e-12 and abs(sim.state.v[0]) < 1e-12


def test_spin_down_rate_matches_rigid_body_integral():
    """Initial torque on a disc-like square spinning in still water.

    For du = -omega z × r, tau = rho Cd |omega|² |r| r_perp, so
    T = -rho Cd omega|omega| ∫∫ |r|³ dA; for a square of side L,
    ∫∫|r|³ dA = L⁵ * 0.0766818 (numerical constant, computed below).
    """
    L, omega = 1000.0, 1e-3
    sim = single_floe_sim(NO_FORCING + ["drag.points=4000"], omega=omega)
    sim.state.force_x[:] = sim.state.force_y[:] = sim.state.torque[:] = 0
    sim.plugins[0].floesim_add_forces(state=sim.state, clock=sim.clock)
    g = (np.arange(2000) + 0.5) / 2000 - 0.5
    X, Y = np.meshgrid(g, g)
    c = np.mean(np.hypot(X, Y) ** 3)
    expected = -RHO_OCN * CD_OCN * omega**2 * c * L**5
    assert np.isclose(sim.state.torque[0], expected, rtol=2e-3)


def test_spin_up_in_rotating_ocean():
    """A square at rest on the axis of a solid-body-rotating ocean spins up.

    Quadratic drag gives d(dw)/dt = -k dw² for dw = rate - omega, with
    k = rho_ocn Cd ∫∫|r|³dA / (rho_ice h J) = rho_ocn Cd c L 6 / (rho_ice h) for a
    square of side L (c = mean of |r|³ over the unit square), so
    dw(t) = dw0 / (1 + k dw0 t): slow, algebraic convergence to the ocean's rate.
    """
    rate, L, dt, steps = 2e-5, 1000.0, 20.0, 6000
    sim = single_floe_sim([*NO_FORCING, "ocean=rotation", f"ocean.rate={rate}", f"run.dt={dt}",
                           "drag.points=1600"])
    omegas = []
    for _ in range(steps):
        sim.step()
        omegas.append(sim.state.omega[0])
    omegas = np.array(omegas)
    assert np.all(np.diff(omegas) > 0) and np.all(omegas < rate)
    g = (np.arange(2000) + 0.5) / 2000 - 0.5
    X, Y = np.meshgrid(g, g)
    k = RHO_OCN * CD_OCN * np.mean(np.hypot(X, Y) ** 3) * L * 6 / (RHO_ICE * 1.0)
    t = dt * np.arange(1, steps + 1)
    analytic = rate - rate / (1 + k * rate * t)
    assert np.allclose(omegas, analytic, rtol=5e-3)
    assert np.hypot(sim.state.u[0], sim.state.v[0]) < 1e-9  # on the rotation axis: no translation


def test_rigid_body_drag_torque_direction():
    """A floe at rest in a rotating ocean feels a torque of the ocean's sign; the
    radial-velocity formula of the peers would give none."""
    sim = single_floe_sim([*NO_FORCING, "ocean=rotation", "ocean.rate=1e-5"])
    sim.plugins[0].floesim_add_forces(state=sim.state, clock=sim.clock)
    assert sim.state.torque[0] > 0


def test_turning_angle_rotates_drag():
    sim = single_floe_sim([*NO_FORCING, "ocean.u=0.2", "drag.turning_angle=20"])
    sim.plugins[0].floesim_add_forces(state=sim.state, clock=sim.clock)
    angle = np.degrees(np.arctan2(sim.state.force_y[0], sim.state.force_x[0]))
    assert np.isclose(angle, 20.0, atol=1e-9)
    magnitude = np.hypot(sim.state.force_x[0], sim.state.force_y[0])
    assert np.isclose(magnitude, RHO_OCN * CD_OCN * 0.2**2 * 1e6, rtol=1e-12)


def test_coriolis_and_tilt_balance_for_geostrophic_drift():
    """Ice moving with a geostrophic ocean: Coriolis and tilt cancel, drag is zero."""
    f = 1.4e-4
    sim = single_floe_sim([*NO_FORCING, "ocean.u=0.1", "ocean.v=-0.05", f"drag.coriolis_parameter={f}",
                           "drag.sea_surface_tilt=true"], u=0.1, v=-0.05)
    sim.plugins[0].floesim_add_forces(state=sim.state, clock=sim.clock)
    assert abs(sim.state.force_x[0]) < 1e-9 and abs(sim.state.force_y[0]) < 1e-9


def test_inertial_oscillation_period():
    """Coriolis alone turns the velocity at rate f (inertial circle)."""
    f = 1.4e-4
    sim = single_floe_sim(["ocean=none", "atmos=none", f"drag.coriolis_parameter={f}", "run.dt=5",
                           "domain.x0=-1e7", "domain.x1=1e7", "domain.y0=-1e7", "domain.y1=1e7"], u=0.1)
    steps = int(round(np.pi / f / 5))  # half an inertial period
    sim.run(steps, progress=False)
    t = steps * 5
    assert np.isclose(sim.state.u[0], 0.1 * np.cos(f * t), atol=2e-4)
    assert np.isclose(sim.state.v[0], -0.1 * np.sin(f * t), atol=2e-4)


def test_ab2_second_order():
    """Halving dt cuts the trajectory error about 4x (against a fine reference)."""

    def run(dt, t_end=6000.0):
        sim = single_floe_sim([*NO_FORCING, "atmos=uniform", "atmos.u=15", "atmos.v=-5", "ocean=rotation",
                               "ocean.rate=1e-4", f"run.dt={dt}"], polygon=square(300, -200, 800), u=-0.3, omega=2e-4)
        sim.run(int(round(t_end / dt)), progress=False)
        s = sim.state
        return np.array([s.x[0], s.y[0], s.u[0] * 1e3, s.v[0] * 1e3, s.omega[0] * 1e6])

    ref = run(0.5)
    errors = [np.linalg.norm(run(dt) - ref) for dt in (40.0, 20.0, 10.0)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.4 < r < 4.6 for r in ratios), (errors, ratios)


def test_euler_first_step():
    """The first step is forward Euler: u1 = u0 + dt F/m exactly."""
    sim = single_floe_sim([*NO_FORCING, "ocean=none", "atmos=uniform", "atmos.u=10", "run.dt=10", "integrator=ab2"])
    sim.step()
    expected = 10 * RHO_AIR * CD_AIR * 100 * 1e6 / (RHO_ICE * 1.0 * 1e6)
    assert np.isclose(sim.state.u[0], expected, rtol=1e-12)
    assert sim.state.x[0] == 0.0  # Euler position update uses u0 = 0


def test_no_forcing_costs_nothing():
    sim = single_floe_sim(["ocean=none", "atmos=none"], u=0.1)
    sim.run(10, progress=False)
    assert sim.state.u[0] == 0.1 and sim.plugins[0]._q is None and sim.plugins[0].points_built == 0


def test_body_force_kernels_match_numpy():
    """The fused wind + Coriolis pass and the drag decay-rate maximum give the NumPy expressions' bits."""
    from floesim.plugins.drag import _body_forces, _max_decay_rate

    rng = np.random.default_rng(3)
    n = 500
    area, mass = rng.uniform(1e5, 1e7, n), rng.uniform(1e8, 1e10, n)
    u, v, omega = rng.normal(size=n) * 0.2, rng.normal(size=n) * 0.2, rng.normal(size=n) * 1e-4
    rmax, h = rng.uniform(100, 3000, n), rng.uniform(0.3, 3, n)
    fx0, fy0 = rng.normal(size=n) * 1e5, rng.normal(size=n) * 1e5
    fx0[:3] = -0.0
    for f in (0.0, 1.46e-4):
        wx, wy = 1.2 * 1.2e-3 * 10.0 * 10.0, -0.0
        fx, fy = fx0.copy(), fy0.copy()
        _body_forces(area, mass, u, v, wx, wy, f, fx, fy)
        rx, ry = fx0.copy(), fy0.copy()
        rx += area * wx
        ry += area * wy
        if f != 0.0:
            rx += mass * f * v
            ry -= mass * f * u
        assert fx.tobytes() == rx.tobytes() and fy.tobytes() == ry.tobytes()
    coef, rho = 2 * 1027.0 * 5.5e-3, 920.0
    ref = float((coef * (np.hypot(u, v) + np.abs(omega) * rmax) / (rho * h)).max())
    assert _max_decay_rate(u, v, omega, rmax, h, coef, rho) == ref
    u[7] = np.nan
    assert np.isnan(_max_decay_rate(u, v, omega, rmax, h, coef, rho))
