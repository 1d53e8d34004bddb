"""Time stepping: velocity Verlet, variable-step AB2, run.substeps=auto, the contact-stable
bound validated against the measured instability onset, the messages of the stops on the
stepping path, and the energy of an elastic collision wherever in a step the contact begins."""

import math
import sys
import types

import numpy as np
import pytest

import floesim
from conftest import square
from floesim.model.clock import Clock, StableBound, Substeps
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
    assert any(line.startswith("substeps auto:") for line in summary.details)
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


# ------------------------------------------------ stops on the stepping path
def test_too_many_substeps_names_step_bound_floes_and_remedy():
    """n = ceil(10 s / (0.9 x 1 s)) = 12 sub-steps > 3: stop at the step being taken (8), naming
    the floes of the bound and what to change (run.dt <= 3 x 0.9 x 1 s = 2.7 s)."""
    subs = Substeps("auto", max_substeps=3, headroom=0.9)
    clock = Clock(time=70.0, iteration=7, dt=10.0)
    bound = StableBound(1.0, (12, 40), "collision: the contact of two floes", "lower collision.E")
    with pytest.raises(floesim.InstabilityError) as info:
        subs.choose(clock, lambda: bound)
    err = info.value
    assert (err.step, err.time, err.floe_ids) == (8, 70.0, [12, 40])
    text = str(err)
    for part in ("step 8 (t = 70 s)", "needs 12 sub-steps", "run.max_substeps = 3", "stable bound is 1 s",
                 "set by collision: the contact of two floes (floes 12, 40)", "within 0.9 s",
                 "raise run.max_substeps to 12 or more", "lower run.dt to 2.7 s or less", "or lower collision.E"):
        assert part in text, (part, text)
    assert subs.steps == 0  # the step was not taken
    # A plugin answering a bare number: the same stop, without floes.
    with pytest.raises(floesim.InstabilityError, match=r"stable bound is 1 s, and") as info:
        subs.choose(clock, lambda: 1.0)
    assert info.value.floe_ids == []
    with pytest.raises(floesim.InstabilityError, match=r"stable bound is 0 s set by floe 5, not a positive time"):
        subs.choose(clock, lambda: StableBound(0.0, (5,)))
    # NaN comes from a non-finite floe: one sub-step, and the instability guard names it after the step.
    assert subs.choose(clock, lambda: math.nan) == 1
    assert subs.choose(clock, lambda: StableBound(20.0)) == 1 and subs.choose(clock, lambda: None) == 1


def test_contact_bound_names_the_floes_that_set_it():
    """The collision plugin's bound is the smallest of the touching contacts, the pairs that may
    touch within the step and the walls, each naming its floes."""
    touching = sim_of([square(-499, 0, 1000), square(499, 0, 1000), square(5000, 0, 200)], [*NO_ENV, *BIG, *WALLS])
    limit = touching.stable_bound()
    assert limit.floe_ids == (0, 1) and "contact of two floes" in limit.cause and "collision.E" in limit.remedy
    assert limit.dt == touching.stable_dt() and 0 < limit.dt < math.inf
    closing = sim_of([square(-510, 0, 1000), square(510, 0, 1000)], [*NO_ENV, *BIG, *WALLS, "run.dt=100"],
                     u=[0.2, -0.2])
    limit = closing.stable_bound()
    assert limit.floe_ids == (0, 1) and "may touch within the step" in limit.cause
    wall = sim_of([square(0, 0, 1000)], [*NO_ENV, "domain.x0=-2000", "domain.x1=499", *WALLS])
    limit = wall.stable_bound()
    assert limit.floe_ids == (0,) and "contact with a wall" in limit.cause


def test_drag_bound_names_the_floe_that_sets_it():
    """Quadratic drag: 1 / lambda, lambda = 2 rho_o Cd |U| / (rho_i h); a 1 cm floe at 5 m/s has
    lambda = 2 x 1027 x 3e-3 x 5 / (920 x 0.01) = 3.35 /s, the 1 m floe beside it 100 times less."""
    sim = sim_of([square(-3000, 0, 1000), square(3000, 0, 1000)], ["collision=none", "atmos=none", "ocean=uniform",
                                                                   "ocean.u=0", "ocean.v=0", *BIG, "run.dt=10"],
                 h=[1.0, 0.01], u=[5.0, 5.0])
    limit = sim.stable_bound()
    rate = 2 * 1027.0 * 3e-3 * 5.0 / (920.0 * 0.01)
    assert limit.floe_ids == (1,) and math.isclose(limit.dt, 1 / rate, rel_tol=1e-12)
    assert "drag" in limit.cause and "ocean_drag_coefficient" in limit.remedy


@pytest.mark.parametrize("substeps, remedy", [("auto", "lower run.substeps_headroom (now 0.9)"),
                                              ("1", "lower run.dt or use run.substeps=auto")])
def test_bound_exceeded_message_fits_the_substep_setting(substeps, remedy):
    """collision.on_unstable_dt=error: under run.substeps=auto the message does not tell the user
    to turn on what is already on."""
    sim = sim_of([square(-499, 0, 1000), square(499, 0, 1000)],
                 [*NO_ENV, *BIG, *WALLS, f"run.substeps={substeps}", "collision.on_unstable_dt=error"])
    too_long = Clock(dt=50 * sim.stable_dt())  # a (sub-)step far above the bound, as a stiffening contact makes it
    with pytest.raises(floesim.InstabilityError, match="exceeds the contact-stable bound") as info:
        collision_of(sim).floesim_add_forces(state=sim.state, clock=too_long)
    assert remedy in str(info.value) and info.value.floe_ids == [0, 1]
    if substeps == "auto":
        assert "use run.substeps=auto" not in str(info.value)


@pytest.mark.parametrize("substeps, remedy", [("auto", "lower run.substeps_headroom (now 0.9)"),
                                              ("1", "lower run.dt or use run.substeps=auto")])
def test_instability_guard_message_fits_the_substep_setting(substeps, remedy):
    sim = sim_of([square(0, 0, 1000), square(5000, 0, 1000)], [*NO_ENV, *BIG, f"run.substeps={substeps}"],
                 u=[0.0, 50.0])
    with pytest.raises(floesim.InstabilityError, match="faster than run.max_speed") as info:
        sim.step()
    assert remedy in str(info.value) and info.value.floe_ids == [1] and info.value.step == 1
    if substeps == "auto":
        assert "use run.substeps=auto" not in str(info.value)


class _InvalidFloe(floesim.Plugin):
    """A process that makes an invalid floe (a bug) at step 2."""

    @floesim.hookimpl
    def floesim_process(self, state, clock):
        if clock.iteration == 2:
            state.add([square(0, 0, 100)], -1.0)


_plugins = types.ModuleType("stepping_plugins")
_plugins.InvalidFloe = _InvalidFloe
sys.modules["stepping_plugins"] = _plugins


def test_invalid_floe_made_mid_run_is_a_run_error(tmp_path):
    """A FloeError raised inside a step is the run stopping (exit 3, store kept), not an input error."""
    cfg = floesim.compose(["floes.count=5", "output.every=1", f"output.path={tmp_path / 'o.zarr'}",
                           "pipeline=[drag,collision,integrator,boundaries,bad]",
                           "+bad={_target_: stepping_plugins.InvalidFloe}"])
    sim = floesim.Simulation(cfg)
    with pytest.raises(floesim.InstabilityError, match=r"internal error at step 2 .*FloeError: .*thickness") as info:
        sim.run(5, progress=False)
    assert info.value.step == 2 and isinstance(info.value.__cause__, floesim.FloeError)
    assert floesim.open_output(tmp_path / "o.zarr")["summary"].iteration.values.tolist() == [0, 1]


# ---------------------------------------------------- contact onset energy
HEAD_ON = ["floes.count=0", "drag=none", "ocean=none", "atmos=none", "collision.mu=0", "run.progress=false"]


def head_on_energy_ratio(phase, overrides=(), L=4000.0, speed=0.2):
    """Kinetic energy after / before a frictionless head-on collision of two L squares (h 1 m,
    ±speed) with the default scene's stepping (velocity Verlet, run.substeps=auto, its run.dt).

    The initial gap is 4 sub-steps of closing plus ``phase`` of one, so the contact begins at that
    fraction of a sub-step (the sub-step: run.dt / run.substeps, run.dt where auto takes one)."""
    cfg = floesim.compose(["scene=default", *HEAD_ON, *overrides])
    substeps = 1 if cfg.run.substeps == "auto" else int(cfg.run.substeps)
    h = cfg.run.dt / substeps
    gap = 2 * speed * h * (4 + phase)
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(-(L + gap) / 2, 0, L), square((L + gap) / 2, 0, L)], 1.0, u=[speed, -speed])
    sim = floesim.Simulation(cfg, state=state, output=False)
    ke0 = state.kinetic_energy()
    T = head_on_half_period(L=L)
    sim.run(int((gap / (2 * speed) + T) / cfg.run.dt) + 4, progress=False)
    assert state.x[1] - state.x[0] > L and state.u[0] < 0  # apart again, rebounded
    return state.kinetic_energy() / ke0


PHASES = np.arange(6) / 6


def test_head_on_elastic_collision_returns_its_energy_for_any_onset_phase():
    """Default stepping (run.dt = 3 s: one sub-step, ω dt = 0.175): the energy after the bounce is
    the energy before to 1e-3 wherever in the step the contact begins (measured: |ΔE/E| <= 8.0e-5;
    without the onset weight of the contact force up to 1.6e-3 at these phases, within the bound
    (ω dt)²/4 = 7.6e-3 of velocity Verlet's onset and release error)."""
    cfg = floesim.compose(["scene=default"])
    assert (cfg.run.dt, cfg.run.substeps, cfg.integrator.plugin) == (3.0, "auto", "verlet")
    errors = [head_on_energy_ratio(p) - 1 for p in PHASES]
    assert max(map(abs, errors)) < 1e-3, errors


def test_head_on_energy_error_converges_at_least_at_second_order():
    """Worst onset phase of six, for run.substeps = 1, 2, 4 (sub-steps 3, 1.5, 0.75 s): each
    halving divides the energy error by more than 10 (measured 16.3 and 17.6, errors 8.0e-5,
    4.9e-6, 2.8e-7: fourth order, the onset weight makes the trapezoid impulse of a contact's
    first and last evaluation exact for a linearly growing overlap; second order would be 4;
    without the weight the errors are 1.6e-3, 5.4e-4, 2.2e-4, ratios 3.0 and 2.4)."""
    worst = [max(abs(head_on_energy_ratio(p, [f"run.substeps={n}"]) - 1) for p in PHASES) for n in (1, 2, 4)]
    assert worst[0] / worst[1] > 10 and worst[1] / worst[2] > 10, worst
