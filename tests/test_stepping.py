"""Time stepping: velocity Verlet, variable-step AB2, run.substeps=auto, and the
contact-stable bound validated against the measured instability onset."""

import math

import numpy as np
import pytest

import floesim
from conftest import square
from floesim.plugins.integrators import _ab2_step

WALLS = [f"domain.{s}.type=wall" for s in ("north", "south", "east", "west")]
NO_ENV = ["drag=none", "ocean=none", "atmos=none"]
BIG = ["domain.x0=-1e6", "domain.x1=1e6", "domain.y0=-1e6", "domain.y1=1e6"]


def sim_of(polygons, overrides, h=1.0, u=0.0, v=0.0, omega=0.0, output=False):
    cfg = floesim.compose(["floes.count=0", "run.substeps=1", *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add(polygons, h, u=u, v=v, omega=omega)
    return floesim.Simulation(cfg, state=state, output=output)


def collision_of(sim):
    return sim.plugins[[p.key for p in sim.plugins].index("collision")]


def head_on_half_period(L=1000.0, h=1.0, E=5e7, rho=920.0):
    """Two equal squares in edge contact: stiffness K L with K = E h / (2 L), reduced mass m/2."""
    return math.pi * math.sqrt((rho * h * L * L / 2) / (E * h / (2 * L) * L))


# ------------------------------------------------------------ integrators
def drift_position(integrator, dt, t_end=6000.0):
    """A spinning floe drifting in wind over a rotating ocean (smooth, velocity-dependent forcing)."""
    sim = sim_of([square(300, -200, 800)], ["collision=none", "atmos=uniform", "atmos.u=15", "atmos.v=-5",
                                             "ocean=rotation", "ocean.rate=1e-4", *BIG, *WALLS, f"run.dt={dt}",
                                             f"integrator={integrator}"], u=-0.3, omega=2e-4)
    sim.run(int(round(t_end / dt)), progress=False)
    return np.array([sim.state.x[0], sim.state.y[0], sim.state.u[0], sim.state.v[0]])


def test_verlet_is_second_order_for_forced_drift():
    ref = drift_position("verlet", 0.5)
    errors = [np.linalg.norm(drift_position("verlet", dt)[:2] - ref[:2]) for dt in (40.0, 20.0)]
    assert 3.5 < errors[0] / errors[1] < 4.5, errors  # halving dt quarters the error
    euler = np.linalg.norm(drift_position("symplectic_euler", 20.0)[:2] - ref[:2])
    assert errors[1] < euler / 10  # far better than the first-order symplectic Euler


def wall_bounces(integrator, dt, bounces=20):
    sim = sim_of([square(0, 0, 1000)], [*NO_ENV, "domain.x0=-1000", "domain.x1=1000", "domain.y0=-5000",
                                        "domain.y1=5000", *WALLS, "collision.friction=none", f"run.dt={dt}",
                                        f"integrator={integrator}"], u=0.3)
    ke0 = sim.state.kinetic_energy()
    sim.run(int(round(bounces * (1000 / 0.3) / dt)), progress=False)
    return sim.state.kinetic_energy() / ke0


def test_verlet_keeps_contact_energy_where_ab2_gains():
    T = math.pi * math.sqrt(920.0 * 1e6 / (5e7 * 1.0))  # half-period against a wall
    dt = T / 10
    assert abs(wall_bounces("verlet", dt) - 1) < 0.01
    assert wall_bounces("ab2", dt) > 1.2


def test_verlet_conserves_angular_momentum_in_an_oblique_collision():
    T = head_on_half_period()
    sim = sim_of([square(-520, 0, 1000), square(520, 300, 1000)],
                 [*NO_ENV, *BIG, *WALLS, "integrator=verlet", f"run.dt={T / 30}"], u=[0.5, -0.5], v=[0.05, 0.0])
    L0 = sim.state.angular_momentum()
    sim.run(400, progress=False)
    assert abs(sim.state.omega).max() > 1e-6
    assert abs(sim.state.angular_momentum() - L0) / abs(L0) < 1e-3


def ab2_oscillator(steps_of, variable=True):
    """x'' = −x integrated to t = 2 with the AB2 kernel on a step sequence h, 2h, h, 2h ..."""
    state = [np.array([v]) for v in (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)]  # x, y, alpha, u, v, omega
    x, y, alpha, u, v, omega = state
    offset = np.full((1, 3), np.nan)  # no history: the first step is forward Euler
    previous_velocity = np.full((1, 3), np.nan)
    one = np.ones(1)
    t, last = 0.0, None
    for h in steps_of:
        ratio = 1.0 if (last is None or not variable) else h / last
        _ab2_step(h, ratio, False, x, y, alpha, u, v, omega, -x.copy(), np.zeros(1), np.zeros(1), one, one,
                  offset, previous_velocity)
        t += h
        last = h
    return x[0], u[0], t


def test_variable_step_ab2_stays_second_order():
    errors, fixed_coefficients = [], []
    for n in (100, 200, 400):
        h = 2.0 / (1.5 * n)
        steps = [h if k % 2 == 0 else 2 * h for k in range(n)]
        x, u, t = ab2_oscillator(steps)
        errors.append(abs(x - math.cos(t)))
        xf, _, _ = ab2_oscillator(steps, variable=False)
        fixed_coefficients.append(abs(xf - math.cos(t)))
    assert 3.5 < errors[0] / errors[1] < 4.5 and 3.5 < errors[1] / errors[2] < 4.5, errors
    assert fixed_coefficients[2] > 10 * errors[2]  # constant 3/2, -1/2 weights on a varying step: first order


# --------------------------------------------------------- substeps=auto
def test_auto_substeps_keep_the_bound_and_land_on_output_times(tmp_path):
    """run.dt far above the contact bound: substeps=auto splits the steps that need it,
    the bound is never exceeded, the bounce keeps its energy, output times stay on the grid."""
    T = head_on_half_period()
    cfg = floesim.compose(["floes.count=0", *NO_ENV, *BIG, *WALLS, "collision.friction=none", "integrator=verlet",
                           f"run.dt={2 * T}", "run.substeps=auto", "output.every=3",
                           f"output.path={tmp_path / 'run.zarr'}"])
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(-520, 0, 1000), square(520, 0, 1000)], 1.0, u=[0.5, -0.5])
    sim = floesim.Simulation(cfg, state=state)
    ke0 = state.kinetic_energy()
    summary = sim.run(30, progress=False)
    col = collision_of(sim)
    assert col.unstable_dt_steps == 0 and col.force_steps == 30
    assert sim.substeps.largest > 10 and sim.substeps.total < 30 * sim.substeps.largest  # only contact steps split
    assert abs(state.kinetic_energy() - ke0) / ke0 < 0.01 and state.u[0] < 0
    assert sim.clock.time == 30 * 2 * T
    assert any(line.startswith("substeps auto:") for line in summary.notes)
    import xarray as xr

    ds = xr.open_zarr(tmp_path / "run.zarr", group="summary", consolidated=False)
    assert np.allclose(ds.time.values, np.arange(0, 31, 3) * 2 * T)
    assert ds["substeps_max"].values.max() == sim.substeps.largest
    assert ds["collision_unstable_dt_steps"].values[-1] == 0


def test_substeps_setting_is_checked():
    with pytest.raises(floesim.ConfigError, match="run.substeps"):
        sim_of([square(0, 0, 100)], ["run.substeps=fast"])
    with pytest.raises(floesim.ConfigError, match="run.substeps"):
        sim_of([square(0, 0, 100)], ["run.substeps=0"])


# ------------------------------------------------------------ the bound
def onset(integrator, overrides, polygons, dt_grid, **kw):
    """Smallest dt of the grid at which a frictionless bounce is unstable (KE gain > 50 % or runaway)."""
    for dt in dt_grid:
        sim = sim_of(polygons, [*NO_ENV, *BIG, *WALLS, "collision.friction=none", f"integrator={integrator}",
                                f"run.dt={dt}", "run.max_speed=50", *overrides], **kw)
        ke0 = sim.state.kinetic_energy()
        try:
            sim.run(int(4 * 1040 / 1.0 / dt) + 20, progress=False)
        except floesim.InstabilityError:
            return dt
        if sim.state.kinetic_energy() > 1.5 * ke0:
            return dt
    return math.inf


@pytest.mark.parametrize("offset", [0.0, 400.0])
def test_measured_instability_onset_matches_the_stable_bound(offset):
    """Sweep dt across the bound for a two-floe contact (head-on, and off-centre so the
    rotational effective mass matters).  Velocity Verlet is stable for ω dt < 2, so the onset
    should sit at (2 / C) times the reported bound C sqrt(m_eff / (K c)); found within 1.5x."""
    polygons = [square(-501, 0, 1000), square(501, offset, 1000)]
    probe = sim_of(polygons, [*NO_ENV, *BIG, *WALLS, "collision.friction=none"], u=[0.5, -0.5])
    for _ in range(3):  # into contact
        probe.step()
    probe.run(int(2.0 / probe.clock.dt), progress=False)
    bound = probe.stable_dt()
    safety = probe.config.collision.stable_dt_safety
    predicted = 2.0 / safety * bound
    grid = predicted * np.geomspace(0.4, 3.0, 23)
    measured = onset("verlet", [], polygons, grid, u=[0.5, -0.5])
    assert predicted / 1.5 <= measured <= 1.5 * predicted, (measured, predicted)
