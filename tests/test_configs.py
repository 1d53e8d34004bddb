"""Every shipped config composes and runs; gridded forcing from a file."""

from importlib.resources import files

import numpy as np
import pytest
import xarray as xr

import floesim

CONF = files("floesim.conf")
SCENES = sorted(p.name[:-5] for p in CONF.joinpath("scene").iterdir() if p.name.endswith(".yaml"))
GROUPS = {g: sorted(p.name[:-5] for p in CONF.joinpath(g).iterdir() if p.name.endswith(".yaml"))
          for g in ("drag", "collision", "integrator", "boundaries", "ocean", "atmos", "stress_history", "grid",
                    "fracture", "corner_grinding", "welding", "ridging", "thermo", "packing", "simplification",
                    "small_floes")}
OPTIONS = [(g, o) for g, opts in GROUPS.items() for o in opts if o != "gridded"]


@pytest.mark.parametrize("scene", SCENES)
def test_every_scene_runs(scene):
    sim = floesim.Simulation(floesim.compose([f"scene={scene}", "floes.count=30"]), output=False)
    sim.run(5, progress=False)
    assert sim.state.n > 0 and np.all(np.isfinite(sim.state.x))


# Options that need another process to run (welding while freezing needs thermodynamics).
COMPANIONS = {("welding", "default"): ["thermo=semtner"]}


@pytest.mark.parametrize("group, option", OPTIONS)
def test_every_group_option_runs(group, option):
    overrides = [f"{group}={option}", "floes.count=20", *COMPANIONS.get((group, option), [])]
    sim = floesim.Simulation(floesim.compose(overrides), output=False)
    sim.run(3, progress=False)
    assert np.all(np.isfinite(sim.state.u))


def test_gridded_forcing_matches_analytic_field(tmp_path):
    """A gyre field sampled on a grid and read back gives the same drag as the analytic field
    (to the bilinear interpolation error), and is time-interpolated linearly."""
    x = np.linspace(-50_000, 50_000, 201)
    y = np.linspace(-50_000, 50_000, 201)
    X, Y = np.meshgrid(x, y)
    from floesim.model.forcing import GyresField

    g = GyresField(speed=0.1, x0=-50_000, x1=50_000, y0=-50_000, y1=50_000)
    u, v = g.velocity(X, Y, 0.0)
    ds = xr.Dataset({"u": (("time", "y", "x"), np.stack([u, 2 * u])), "v": (("time", "y", "x"), np.stack([v, 2 * v]))},
                    coords={"x": x, "y": y, "time": [0.0, 1000.0]})
    path = tmp_path / "currents.nc"
    ds.to_netcdf(path, engine="scipy")
    # Walls: floes stay inside the grid (outside it the gridded field takes edge values).
    common = ["floes.count=40", "atmos=none", "collision=none"] + [f"domain.{s}.type=wall" for s in
                                                                    ("north", "south", "east", "west")]
    analytic = floesim.Simulation(floesim.compose([*common, "ocean=gyres"]), output=False)
    gridded = floesim.Simulation(floesim.compose([*common, "ocean=gridded", f"ocean.path={path}"]), output=False)
    for sim in (analytic, gridded):
        sim.state.force_x[:] = 0
        sim.plugins[0].floesim_add_forces(state=sim.state, clock=sim.clock)
    scale = np.abs(analytic.state.force_x).max()
    assert np.allclose(gridded.state.force_x, analytic.state.force_x, atol=2e-3 * scale)
    # Halfway in time the field is 1.5x: quadratic drag on floes at rest scales 2.25x.
    gridded.clock.time = 500.0
    gridded.state.force_x[:] = 0
    gridded.plugins[0].floesim_add_forces(state=gridded.state, clock=gridded.clock)
    assert np.allclose(gridded.state.force_x, 2.25 * analytic.state.force_x, atol=5e-3 * scale)


def test_gridded_forcing_errors_name_the_key(tmp_path):
    with pytest.raises(floesim.ConfigError, match="ocean.path"):
        floesim.Simulation(floesim.compose(["ocean=gridded", f"ocean.path={tmp_path / 'missing.nc'}"]), output=False)
    small = xr.Dataset({"u": (("y", "x"), np.zeros((2, 2))), "v": (("y", "x"), np.zeros((2, 2)))},
                       coords={"x": [0.0, 1.0], "y": [0.0, 1.0]})
    small.to_netcdf(tmp_path / "small.nc", engine="scipy")
    with pytest.raises(floesim.ConfigError, match="does not cover the domain"):
        floesim.Simulation(floesim.compose(["ocean=gridded", f"ocean.path={tmp_path / 'small.nc'}"]), output=False)
