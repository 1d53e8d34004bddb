"""The Zarr output store: schema, CF geometry, round trip, crash safety."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

import floesim
from floesim.errors import ConfigError


@pytest.fixture
def finished_run(tmp_path):
    cfg = floesim.compose(["floes.count=30", "run.steps=40", "output.every=10", "output.buffer=2",
                           f"output.path={tmp_path / 'run.zarr'}"])
    sim = floesim.Simulation(cfg)
    states = []
    # Keep what the state was at every output step, to compare with the store.
    original = sim.write_output

    def spy():
        original()
        s = sim.state
        states.append({"x": s.x.copy(), "u": s.u.copy(), "id": s.id.copy(), "polys": s.polygons(), "t": sim.clock.time})

    sim.write_output = spy
    sim.run(progress=False)
    return sim, states


def test_store_schema_and_units(finished_run):
    sim, states = finished_run
    tree = xr.open_datatree(sim.output_path, engine="zarr")
    floes = tree["floes"].to_dataset()
    for name in ("time", "floe_id", "x", "y", "u", "v", "omega", "alpha", "h", "area", "mass"):
        assert name in floes and floes[name].dims == ("record",)
    assert floes.x.attrs["units"] == "m" and floes.u.attrs["units"] == "m s-1" and floes.mass.attrs["units"] == "kg"
    assert tree.attrs["Conventions"] == "CF-1.8" and tree.attrs["floesim_version"] == floesim.__version__
    assert floes.sizes["record"] == 30 * 5
    assert tree["summary"].sizes["time"] == 5


def test_round_trip_matches_state(finished_run):
    sim, states = finished_run
    tree = floesim.open_output(sim.output_path)
    assert len(states) == 5
    for k, snap in enumerate(states):
        rec = floesim.floes_at(tree, k)
        assert np.all(rec.time == snap["t"])
        assert np.array_equal(rec.floe_id, snap["id"]) and np.array_equal(rec.x, snap["x"])
        assert np.array_equal(rec.u, snap["u"])
        polys = floesim.floe_polygons(rec)
        assert all(p.equals_exact(q, 1e-9) or p.normalize().equals_exact(q.normalize(), 1e-9)
                   for p, q in zip(polys, snap["polys"]))


def test_cf_geometry_decodes_with_cf_xarray(finished_run):
    import cf_xarray.geometry as cfgeom

    sim, _ = finished_run
    tree = floesim.open_output(sim.output_path)
    floes = tree["floes"].to_dataset()
    ds = floes[["node_count", "node_x", "node_y", "geometry_container"]].set_coords(["node_x", "node_y"])
    polys = cfgeom.cf_to_shapely(ds).values
    areas = np.array([p.area for p in polys])
    assert np.allclose(areas, floes.area.values, rtol=1e-9)


def test_summary_conserves_mass_without_processes(finished_run):
    sim, _ = finished_run
    s = floesim.open_output(sim.output_path)["summary"].to_dataset()
    assert np.allclose(s.total_mass, s.total_mass[0], rtol=1e-14)
    assert np.array_equal(s.iteration, [0, 10, 20, 30, 40])


def test_existing_store_kept_unless_overwrite(tmp_path):
    """By default a second run at the same output.path is refused and the first store kept."""
    path = tmp_path / "keep.zarr"
    floesim.Simulation(floesim.compose(["floes.count=5", f"output.path={path}"])).run(1, progress=False)
    with pytest.raises(ConfigError, match="output.overwrite=true"):
        floesim.Simulation(floesim.compose(["floes.count=5", f"output.path={path}"]))
    assert floesim.open_output(path)["summary"].sizes["time"] == 2  # steps 0 and 1 (the last step)
    floesim.Simulation(floesim.compose(["floes.count=5", f"output.path={path}", "output.overwrite=true"])).run(
        3, progress=False)
    assert floesim.open_output(path)["summary"].sizes["time"] == 2  # steps 0 and 3: replaced


def test_killed_run_leaves_readable_store(tmp_path):
    path = tmp_path / "killed.zarr"
    code = ("import floesim; cfg = floesim.compose(['floes.count=300', 'output.every=1', 'output.buffer=5', "
            f"'output.path={path}', 'run.steps=1000000']); floesim.Simulation(cfg).run(progress=False)")
    proc = subprocess.Popen([sys.executable, "-c", code])
    deadline = time.time() + 120
    summary_time = path / "summary" / "time" / "zarr.json"
    try:
        while time.time() < deadline:
            if summary_time.exists() and b'"shape": [\n    0' not in summary_time.read_bytes():
                import zarr

                if zarr.open_array(str(path / "summary" / "time"), mode="r").shape[0] >= 25:  # the other summary arrays may lag by one buffer
                    break
            time.sleep(0.2)
        else:
            pytest.fail("run wrote nothing in time")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    tree = floesim.open_output(path)
    s = tree["summary"].to_dataset()
    n = s.sizes["time"]
    assert n >= 20
    floes = tree["floes"].to_dataset()
    assert floes.sizes["record"] == int(s.record_start[-1] + s.floe_count[-1]) == 300 * n
    last = floesim.floes_at(tree, n - 1)
    assert np.allclose([p.area for p in floesim.floe_polygons(last)], last.area, rtol=1e-9)
    assert os.path.exists(path / "zarr.json")


def test_plugin_summary_scalars_are_stored(tmp_path):
    cfg = floesim.compose(["floes.count=10", "run.steps=30", "output.every=10", "output.buffer=2",
                           f"output.path={tmp_path / 'run.zarr'}", "pipeline=[drag,integrator,counter]",
                           "+counter={_target_: conftest.StepCounter}"])
    sim = floesim.Simulation(cfg)
    sim.run(progress=False)
    summary = floesim.open_output(sim.output_path)["summary"].to_dataset()
    assert summary.counted_steps.dims == ("time",) and summary.counted_steps.attrs["units"] == "1"
    assert np.array_equal(summary.counted_steps.values, summary.iteration.values)
