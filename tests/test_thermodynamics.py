"""Semtner zero-layer thermodynamics: Stefan's law, flux melt, lateral melt, mass budget, forcing forms."""

import numpy as np
import pytest
import shapely
import xarray as xr

import floesim
from conftest import square
from floesim.errors import ConfigError

RHO, K, L = 920.0, 2.14, 2.93e5
# Processes off except thermo: the floes sit still, only their thickness changes.
QUIET = ["drag=none", "collision=none", "stress_history=none", "thermo=semtner", "run.dt=10"]


def sim_with(floes, overrides, h=0.5, **kw):
    cfg = floesim.compose(["floes.count=0", *QUIET, *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add(floes, h, **kw)
    return floesim.Simulation(cfg, state=state, output=False)


@pytest.mark.parametrize("every", [1, 7, 50])
def test_single_floe_follows_stefan_law_for_any_call_interval(every):
    h0, t_air = 0.3, -25.0
    sim = sim_with([square(0, 0, 2000)], [f"thermo.every={every}", f"thermo.T_air={t_air}"], h=h0)
    steps = 350
    area, polar_per_h = sim.state.area[0], sim.state.inertia[0] / sim.state.h[0]
    sim.run(steps, progress=False)
    t = steps * 10.0
    exact = np.sqrt(h0**2 + 2 * K * (-1.8 - t_air) * t / (RHO * L))
    assert abs(sim.state.h[0] / exact - 1) < 1e-10
    assert np.isclose(sim.state.mass[0], RHO * exact * area, rtol=1e-10)
    assert np.isclose(sim.state.inertia[0], polar_per_h * exact, rtol=1e-10)


def test_melt_removes_flux_dt_over_rho_l_per_call():
    flux, every, dt = 80.0, 30, 10.0
    sim = sim_with([square(0, 0, 2000), square(5000, 0, 1000)], [f"thermo.every={every}", "thermo.T_air=2.0",
                                                               f"thermo.heat_flux={flux}"], h=[1.0, 0.7])
    h_start = sim.state.h.copy()
    for call in range(1, 4):
        sim.run(every, progress=False)
        expected = h_start - call * flux * every * dt / (RHO * L)
        assert np.allclose(sim.state.h, expected, rtol=1e-12, atol=0)


def test_floes_below_h_min_melt_and_the_budget_closes(tmp_path):
    """T_air swings through freezing; floes of several thicknesses grow, melt, and the
    thinnest vanish: total mass - thermo_mass_change stays constant."""
    cfg = floesim.compose(["floes.count=40", "floes.h=0.3", "floes.h_std=0.2", *QUIET, "thermo.every=5",
                           "thermo.T_air='-2 + 8 * sin(2 * pi * t / 3000)'", "thermo.heat_flux=300",
                           "thermo.h_min=0.1", f"output.path={tmp_path / 't.zarr'}", "output.every=20"])
    sim = floesim.Simulation(cfg)
    n0 = sim.state.n
    sim.run(600, progress=False)
    s = floesim.open_output(sim.output_path)["summary"].to_dataset()
    budget = s.total_mass - s.thermo_mass_change
    assert float(s.thermo_melted_floes[-1]) > 0 and sim.state.n == n0 - int(s.thermo_melted_floes[-1])
    assert np.abs(budget - budget[0]).max() <= 1e-12 * float(budget[0])
    assert float(s.thermo_mass_change.min()) < 0 < float(np.abs(s.thermo_mass_change.diff("time")).max())


def test_linear_table_integrates_exactly():
    """A table linear in time: the mid-interval evaluation gives the exact integral of ΔT."""
    sim = sim_with([square(0, 0, 1000)], ["thermo.every=9", "thermo.T_air={times: [0, 10000], values: [-10, -30]}"],
                   h=0.2)
    sim.run(900, progress=False)
    t = 9000.0
    integral = ((-1.8 + 10) + (-1.8 + 10 + 20 * t / 10000)) / 2 * t
    assert abs(sim.state.h[0] / np.sqrt(0.04 + 2 * K * integral / (RHO * L)) - 1) < 1e-10


def test_gridded_air_temperature(tmp_path):
    x = np.linspace(-50_000, 50_000, 11)
    y = np.linspace(-50_000, 50_000, 5)
    t_air = np.broadcast_to(-10 - 20 * (x - x[0]) / 100_000, (5, 11))  # -10 °C west .. -30 °C east
    path = tmp_path / "tair.nc"
    xr.Dataset({"T_air": (("y", "x"), t_air)}, coords={"x": x, "y": y}).to_netcdf(path, engine="scipy")
    sim = sim_with([square(-30_000, 0, 1000), square(20_000, 0, 1000)],
                   [f"thermo.T_air={{path: {path}, variable: T_air}}"], h=0.2)
    sim.run(100, progress=False)
    local = -10 - 20 * (np.array([-30_000, 20_000]) + 50_000) / 100_000
    assert np.allclose(sim.state.h, np.sqrt(0.04 + 2 * K * (-1.8 - local) * 1000 / (RHO * L)), rtol=1e-10)


def test_lateral_melt_shrinks_the_polygon():
    sim = sim_with([square(0, 0, 1000)], ["thermo.T_air=1.0", "thermo.lateral_melt_rate=0.01"], h=1.0)
    sim.run(10, progress=False)
    side = 1000 - 2 * 0.01 * 100
    assert np.isclose(sim.state.area[0], side**2, rtol=1e-12)
    assert shapely.equals_exact(sim.state.polygons()[0].normalize(), shapely.box(-side / 2, -side / 2, side / 2,
                                                                                 side / 2).normalize(), 1e-6)
    assert np.isclose(sim.state.mass[0], RHO * side**2, rtol=1e-12)


def test_lateral_melt_splits_a_dumbbell_into_two_floes():
    dumbbell = np.array([[0, 0], [1000, 0], [1000, 450], [1200, 450], [1200, 0], [2200, 0], [2200, 1000],
                         [1200, 1000], [1200, 550], [1000, 550], [1000, 1000], [0, 1000]], dtype=float)
    sim = sim_with([dumbbell], ["thermo.T_air=1.0", "thermo.lateral_melt_rate=1.0"], h=1.0, omega=1e-4)
    p_before = sim.state.polygons()[0]
    sim.run(6, progress=False)  # retreat 60 m > half the 100 m neck
    assert sim.state.n == 2
    expected = p_before.buffer(-60, join_style="mitre")
    assert np.isclose(sim.state.area.sum(), expected.area, rtol=1e-12)
    assert np.allclose(sim.state.omega, 1e-4)
    assert sorted(sim.state.lineage.parents_of(int(sim.state.id.max()))) == [0]


def test_bad_expression_names_the_key():
    with pytest.raises(ConfigError, match="thermo.T_air"):
        sim_with([square(0, 0, 1000)], ["thermo.T_air='-20 +* t'"])
    with pytest.raises(ConfigError, match="thermo.T_air"):
        sim_with([square(0, 0, 1000)], ["thermo.T_air={times: [0, 1], value: [1, 2]}"])


def test_thermo_is_free_when_off():
    sim = floesim.Simulation(floesim.compose(["floes.count=10"]), output=False)
    assert "thermo" not in [p.key for p in sim.plugins]
