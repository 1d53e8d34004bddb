"""Eulerian grid diagnostics and accumulated-stress parameterizations."""

import numpy as np
import pytest
import shapely

import floesim
from conftest import square

WALLS = [f"domain.{s}.type=wall" for s in ("north", "south", "east", "west")]


def test_grid_matches_shapely_cell_areas():
    cfg = floesim.compose(["floes.count=60", "floes.concentration=0.8", "grid.nx=7", "grid.ny=5", *WALLS,
                           "floes.h_std=0.3"])
    sim = floesim.Simulation(cfg, output=False)
    grid = sim.plugins[[p.key for p in sim.plugins].index("grid")]
    fields = grid.fields(sim.state)
    d = sim.domain
    dx, dy = d.width / 7, d.height / 5
    polys = sim.state.polygons()
    conc = np.zeros((5, 7))
    vol = np.zeros((5, 7))
    for iy in range(5):
        for ix in range(7):
            cell = shapely.box(d.x0 + ix * dx, d.y0 + iy * dy, d.x0 + (ix + 1) * dx, d.y0 + (iy + 1) * dy)
            a = np.array([p.intersection(cell).area for p in polys])
            conc[iy, ix] = a.sum() / cell.area
            vol[iy, ix] = (a * sim.state.h).sum()
    assert np.allclose(fields["concentration"][0], conc, rtol=1e-9, atol=1e-12)
    with np.errstate(invalid="ignore"):
        assert np.allclose(fields["thickness"][0], vol / (conc * dx * dy), rtol=1e-9, equal_nan=True)
    total = np.nansum(fields["mass"][0]) * dx * dy
    assert np.isclose(total, sim.state.total_mass(), rtol=1e-12)


def test_grid_velocity_is_mass_weighted(tmp_path):
    cfg = floesim.compose(["floes.count=0", "grid.nx=1", "grid.ny=1", "domain.x0=0", "domain.x1=4000",
                           "domain.y0=0", "domain.y1=4000", *WALLS, "ocean=none", "atmos=none",
                           f"output.path={tmp_path / 'g.zarr'}", "output.every=1"])
    state = floesim.FloeState(920.0)
    state.add([square(1000, 1000, 1000), square(3000, 3000, 1000)], [1.0, 3.0], u=[0.4, 0.0], v=[0.0, 0.2])
    sim = floesim.Simulation(cfg, state=state)
    sim.run(1, progress=False)
    g = floesim.open_output(sim.output_path)["grid"].to_dataset()
    assert g.concentration.dims == ("time", "y", "x") and g.x.attrs["units"] == "m"
    assert np.isclose(float(g.u[0, 0, 0]), 0.4 * 1 / 4, rtol=1e-12)
    assert np.isclose(float(g.v[0, 0, 0]), 0.2 * 3 / 4, rtol=1e-12)
    assert np.isclose(float(g.thickness[0, 0, 0]), 2.0) and np.isclose(float(g.concentration[0, 0, 0]), 2e6 / 16e6)


def test_grid_conserves_periodic_mass():
    sim = floesim.Simulation(floesim.compose(["floes.count=80", "grid.nx=4", "grid.ny=3"]), output=False)
    grid = sim.plugins[[p.key for p in sim.plugins].index("grid")]
    for _ in range(30):
        sim.step()
    f = grid.fields(sim.state)
    cell = sim.domain.area / 12
    assert np.isclose(f["mass"][0].sum() * cell, sim.state.total_mass(), rtol=1e-12)


@pytest.mark.parametrize("choice", ["exponential", "moving_average"])
def test_accumulated_stress_of_constant_squeeze(choice):
    """A floe squeezed steadily between walls: the accumulated stress tends to the instantaneous one."""
    extra = ["stress_history.window=50"] if choice == "moving_average" else ["stress_history.timescale=null",
                                                                                          "stress_history.rate=0.2"]
    cfg = floesim.compose(["floes.count=0", "drag=none", "ocean=none", "atmos=none", "integrator=none",
                           "domain.x0=-495", "domain.x1=495", "domain.y0=-5000", "domain.y1=5000", *WALLS,
                           f"stress_history={choice}", *extra])
    state = floesim.FloeState(920.0)
    state.add([square(0, 0, 1000)], 1.0)
    sim = floesim.Simulation(cfg, state=state, output=False)
    history = []
    for _ in range(12):
        sim.step()
        history.append(sim.state.fields["stress_accumulated"][0, 0, 0])
    inst = sim.state.fields["stress"][0, 0, 0]
    history = np.array(history)
    if choice == "exponential":
        expected = inst * (1 - 0.8 ** np.arange(1, 13))
    else:
        expected = inst * np.minimum(np.arange(1, 13), 5) / np.minimum(np.arange(1, 13), 5)
    assert np.allclose(history, expected, rtol=1e-12)


def _squeezed_floe(dt, *extra):
    """A floe wider than the gap between fixed walls, nothing moving: a constant contact stress."""
    cfg = floesim.compose(["floes.count=0", "drag=none", "ocean=none", "atmos=none", "integrator=none",
                           "domain.x0=-495", "domain.x1=495", "domain.y0=-5000", "domain.y1=5000", *WALLS,
                           "stress_history=exponential", f"run.dt={dt}", *extra])
    state = floesim.FloeState(920.0)
    state.add([square(0, 0, 1000)], 1.0)
    return floesim.Simulation(cfg, state=state, output=False)


@pytest.mark.parametrize("dt", [0.5, 2.0, 5.0])
def test_exponential_stress_memory_is_a_timescale_not_a_step_count(dt):
    """Constant stress: S(t) = sigma (1 - exp(-t / tau)) to 1e-12 at t = 60 s whatever dt (the default
    timescale); the per-step rate (Subzero.jl) instead depends on dt."""
    tau = 11.2
    sim = _squeezed_floe(dt, f"stress_history.timescale={tau}")
    for _ in range(int(round(60 / dt))):
        sim.step()
    inst = sim.state.fields["stress"][0, 0, 0]
    assert abs(inst) > 0
    got = sim.state.fields["stress_accumulated"][0, 0, 0]
    assert got == pytest.approx(inst * -np.expm1(-60 / tau), rel=1e-12)
    per_step = _squeezed_floe(dt, "stress_history.timescale=null")
    for _ in range(int(round(60 / dt))):
        per_step.step()
    assert per_step.state.fields["stress_accumulated"][0, 0, 0] == pytest.approx(
        inst * (1 - 0.8 ** round(60 / dt)), rel=1e-12)


def test_exponential_stress_rejects_a_bad_timescale():
    with pytest.raises(floesim.ConfigError, match="timescale"):
        _squeezed_floe(1.0, "stress_history.timescale=-3")


def test_moving_average_window_exact():
    """Ring-buffer mean equals the mean of the last N instantaneous values (35 s at 5 s: 7 steps)."""
    cfg = floesim.compose(["floes.count=30", "floes.concentration=1.0", "stress_history=moving_average",
                           "stress_history.window=35", "atmos.u=20", "run.dt=5", *WALLS])
    sim = floesim.Simulation(cfg, output=False)
    record = []
    for _ in range(20):
        sim.step()
        record.append(sim.state.fields["stress"].copy())
    expected = np.mean(record[-7:], axis=0)
    assert np.abs(expected).max() > 0
    assert np.allclose(sim.state.fields["stress_accumulated"], expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize("dt, steps", [(10.0, 1000), (5.0, 2000), (3.0, 3333), (15000.0, 1)])
def test_moving_average_window_is_simulated_time(dt, steps):
    """MATLAB's 1 000 steps of 10 s are 10 000 s: halving run.dt doubles the steps averaged."""
    cfg = floesim.compose(["floes.count=30", "stress_history=moving_average", "stress_history.window=10000",
                           f"run.dt={dt}", "run.substeps=auto"])
    sim = floesim.Simulation(cfg, output=False)
    plugin = next(p for p in sim.plugins if p.key == "stress_history")
    assert plugin.steps == steps and sim.state.fields["stress_ring"].shape[1] == steps


def test_moving_average_window_below_half_a_step_is_an_error():
    with pytest.raises(floesim.ConfigError, match="stress_history.window"):
        floesim.Simulation(floesim.compose(["floes.count=30", "stress_history=moving_average",
                                            "stress_history.window=4", "run.dt=10"]), output=False)


def test_stress_history_without_collision_is_inert(caplog):
    sim = floesim.Simulation(floesim.compose(["floes.count=5", "collision=none"]), output=False)
    sim.run(3, progress=False)
    assert "no contact stress" in caplog.text
