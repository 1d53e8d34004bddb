"""No lost output, honest errors: final record, checkpoint/restore of the store, partial
stores, stability guard, input rejected up front (issue 6)."""

import json
import pickle
import sys
import types

import numpy as np
import pytest
import shapely
import shapely.affinity
import zarr

import floesim
from floesim.errors import ConfigError, FloeError

from conftest import StepCounter as _Counter, square


class _Poison(floesim.Plugin):
    """Sets floe 0's position to NaN after step 3 (a model-state bug a kernel then meets)."""

    @floesim.hookimpl
    def floesim_process(self, state, clock):
        if clock.iteration == 3:
            state.x[0] = np.nan


_mod = types.ModuleType("reliability_plugins")
_mod.Counter, _mod.Poison = _Counter, _Poison
sys.modules["reliability_plugins"] = _mod


# ------------------------------------------------------------------ final record
def test_last_step_is_recorded(tmp_path):
    cfg = floesim.compose(["floes.count=10", "run.steps=100", "output.every=30", f"output.path={tmp_path / 'o.zarr'}"])
    sim = floesim.Simulation(cfg)
    sim.run(progress=False)
    tree = floesim.open_output(sim.output_path)
    summary = tree["summary"].to_dataset()
    assert summary.iteration.values.tolist() == [0, 30, 60, 90, 100]
    assert tree.attrs["final_time"] == float(summary.time[-1]) == 100 * cfg.run.dt
    assert np.array_equal(floesim.floes_at(tree, -1).x, sim.state.x)


# ---------------------------------------------------------------- checkpoints
def _restart_config(path, *extra):
    return floesim.compose(["floes.count=30", "floes.layout=packed", "floes.gap=0", "floes.relax=1", "run.steps=40",
                            "output.every=7", "output.buffer=2", f"output.path={path}",
                            "pipeline=[drag,collision,integrator,boundaries,stress_history,grid,counter]",
                            "+counter={_target_: reliability_plugins.Counter}", *extra])


def _store_contents(path):
    """Every array (data, dims, attrs) and every group's attrs of a store, by path."""
    root = zarr.open_group(str(path), mode="r", use_consolidated=False)
    out = {"/": {k: v for k, v in root.attrs.items() if k != "config"}}
    for gname, group in root.groups():
        out[gname] = dict(group.attrs)
        for aname, arr in group.arrays():
            out[f"{gname}/{aname}"] = (arr[...], tuple(arr.metadata.dimension_names or ()), dict(arr.attrs))
    return out


def test_restore_continues_the_same_store_identically(tmp_path):
    straight = floesim.Simulation(_restart_config(tmp_path / "straight.zarr"))
    straight.run(progress=False)
    # The interrupted run checkpoints at step 20, then goes on to step 30 before it "dies".
    first = floesim.Simulation(_restart_config(tmp_path / "resumed.zarr", "run.checkpoint_every=20"))
    first.run(30, progress=False)
    ckpt = tmp_path / "resumed.ckpt"
    assert ckpt.exists()
    assert floesim.open_output(tmp_path / "resumed.zarr")["summary"].iteration.values[-1] == 30
    resumed = floesim.Simulation.restore(ckpt)
    assert resumed.clock.iteration == 20 and resumed.output_path == (tmp_path / "resumed.zarr").resolve()
    summary = resumed.run(progress=False)  # run.steps is the total: 20 more steps
    assert summary.steps == 20 and resumed.clock.iteration == 40
    a, b = _store_contents(tmp_path / "straight.zarr"), _store_contents(tmp_path / "resumed.zarr")
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], tuple):
            assert np.array_equal(a[key][0], b[key][0], equal_nan=True), key
            assert a[key][1:] == b[key][1:], key
        else:
            assert a[key] == b[key], key
    tree = floesim.open_output(tmp_path / "resumed.zarr")
    assert tree["summary"].iteration.values.tolist() == [0, 7, 14, 21, 28, 35, 40]
    assert tree["grid"].sizes["time"] == 7 and "counted_steps" in tree["summary"]
    assert tree["summary"].counted_steps.values.tolist() == [0, 7, 14, 21, 28, 35, 40]
    assert (tree["floes"]["stress"].values != 0).any()  # contacts happened


def test_restore_to_a_new_store_leaves_the_original(tmp_path):
    first = floesim.Simulation(_restart_config(tmp_path / "a.zarr", "run.checkpoint_every=20", "run.steps=30"))
    first.run(progress=False)
    before = floesim.open_output(tmp_path / "a.zarr")["summary"].iteration.values.tolist()
    resumed = floesim.Simulation.restore(tmp_path / "a.ckpt", output_path=tmp_path / "b.zarr",
                                         overrides=["run.steps=40"])
    resumed.run(progress=False)
    assert floesim.open_output(tmp_path / "a.zarr")["summary"].iteration.values.tolist() == before == [0, 7, 14, 21, 28, 30]
    assert floesim.open_output(tmp_path / "b.zarr")["summary"].iteration.values.tolist() == [0, 7, 14, 21, 28, 35, 40]
    with pytest.raises(ConfigError, match="collision.E: a resumed run keeps its checkpoint's config"):
        floesim.Simulation.restore(tmp_path / "a.ckpt", overrides=["collision.E=1e9"])


def test_checkpoint_of_another_version_is_refused(tmp_path):
    sim = floesim.Simulation(floesim.compose(["floes.count=5"]), output=False)
    sim.run(2, progress=False)
    sim.checkpoint(tmp_path / "c.ckpt")
    with open(tmp_path / "c.ckpt", "rb") as fh:
        header, payload = pickle.load(fh), pickle.load(fh)
    header["floesim_version"] = "0.0.1"
    with open(tmp_path / "old.ckpt", "wb") as fh:
        pickle.dump(header, fh)
        pickle.dump(payload, fh)
    with pytest.raises(ConfigError, match=r"written by floesim 0\.0\.1, this is floesim " + floesim.__version__):
        floesim.Simulation.restore(tmp_path / "old.ckpt", output=False)
    with open(tmp_path / "older.ckpt", "wb") as fh:  # the format before the header: one pickle
        pickle.dump({"floesim_version": floesim.__version__, **payload}, fh)
    with pytest.raises(ConfigError, match="older.ckpt: a checkpoint of floesim .* in the format before"):
        floesim.Simulation.restore(tmp_path / "older.ckpt", output=False)
    with pytest.raises(ConfigError, match="run.resume: .* is continued by floesim.Simulation.restore"):
        floesim.Simulation(floesim.compose([f"run.resume={tmp_path / 'c.ckpt'}"]), output=False)
    (tmp_path / "junk.ckpt").write_bytes(b"not a pickle")
    with pytest.raises(ConfigError, match="junk.ckpt: .*checkpoint"):
        floesim.Simulation.restore(tmp_path / "junk.ckpt", output=False)


def _rewrite_checkpoint(src, dst, edit):
    with open(src, "rb") as fh:
        header, payload = pickle.load(fh), pickle.load(fh)
    edit(payload)
    with open(dst, "wb") as fh:
        pickle.dump(header, fh)
        pickle.dump(payload, fh)


def test_process_state_of_another_layout_is_refused(tmp_path):
    sim = floesim.Simulation(floesim.compose(["floes.count=5"]), output=False)
    sim.run(2, progress=False)
    sim.checkpoint(tmp_path / "c.ckpt")

    def bump(payload):
        payload["plugins"]["collision"]["version"] += 1
    _rewrite_checkpoint(tmp_path / "c.ckpt", tmp_path / "v.ckpt", bump)
    with pytest.raises(ConfigError, match=r"v.ckpt: process 'collision' saved state version 2, this .*Collision reads version 1"):
        floesim.Simulation.restore(tmp_path / "v.ckpt", output=False)

    def rename(payload):
        payload["plugins"]["collision"]["class"] = "my.Collision"
    _rewrite_checkpoint(tmp_path / "c.ckpt", tmp_path / "k.ckpt", rename)
    with pytest.raises(ConfigError, match=r"process 'collision' was my.Collision in the checkpoint"):
        floesim.Simulation.restore(tmp_path / "k.ckpt", output=False)

    def extra(payload):
        payload["plugins"]["collision"]["state"]["_private_cache"] = 1
    _rewrite_checkpoint(tmp_path / "c.ckpt", tmp_path / "x.ckpt", extra)
    with pytest.raises(ConfigError, match=r"collision: the checkpoint holds \['_private_cache'\]"):
        floesim.Simulation.restore(tmp_path / "x.ckpt", output=False)


def test_every_built_in_process_names_its_checkpoint_state():
    """Private attributes are free to change only if no built-in process falls back to saving
    all of them; what each saves exists on a built process."""
    from omegaconf import OmegaConf
    from floesim.engine.plugin import Plugin, available_plugins, resolve_plugin_class
    from floesim.plugins.toolkit import floe_contacts
    sim = floesim.Simulation(floesim.compose(["scene=winter", "floes.count=12", "packing=default",
                                              "small_floes=default", "simplification=default"]), output=False)
    built = {type(p): p for p in sim.plugins}
    for name in available_plugins():
        cls = resolve_plugin_class(name, OmegaConf.create({"plugin": name}))
        if issubclass(cls, Plugin) and cls is not floe_contacts.PairProcess:
            assert cls.saved is not None, f"{name}: {cls.__name__} saves every attribute"
            if cls in built:
                missing = [a for a in cls.saved if not hasattr(built[cls], a)]
                assert not missing, f"{name}: saves {missing}, which it does not have"


def test_checkpoint_is_atomic(tmp_path, monkeypatch):
    sim = floesim.Simulation(floesim.compose(["floes.count=5"]), output=False)
    sim.run(3, progress=False)
    path = tmp_path / "c.ckpt"
    sim.checkpoint(path)
    sim.run(2, progress=False)
    import floesim.engine.checkpoint as checkpoint

    real_dump = pickle.dump

    def dying_dump(obj, fh, **kw):  # the header goes out, then the run is "killed"
        if "state" in obj:
            fh.write(b"half a payload")
            raise KeyboardInterrupt
        real_dump(obj, fh, **kw)

    monkeypatch.setattr(checkpoint.pickle, "dump", dying_dump)
    with pytest.raises(KeyboardInterrupt):
        sim.checkpoint(path)
    monkeypatch.undo()
    assert floesim.Simulation.restore(path, output=False).clock.iteration == 3


# ------------------------------------------------------------- partial stores
def test_partial_store_reader_recovers_every_group(tmp_path):
    from floesim.io.output import _drop_consolidated_metadata

    cfg = floesim.compose(["floes.count=10", "run.steps=20", "output.every=10", "output.buffer=1",
                           f"output.path={tmp_path / 'o.zarr'}", "pipeline=[drag,collision,integrator,grid,counter]",
                           "+counter={_target_: reliability_plugins.Counter}"])
    floesim.Simulation(cfg).run(progress=False)
    path = tmp_path / "o.zarr"
    _drop_consolidated_metadata(path)  # as a run killed before closing
    root = zarr.open_group(str(path), mode="r+", use_consolidated=False)
    # Killed in the middle of the next flush: some arrays of /floes and /grid are one write ahead.
    root["floes"]["x"].append(np.zeros(10))
    root["grid"]["concentration"].append(np.zeros((1, 10, 10)))
    root["summary"]["counted_steps"].append(np.zeros(1))
    tree = floesim.open_output(path)
    assert tree["summary"].sizes["time"] == 3
    assert tree["grid"].sizes["time"] == 3 and tree["grid"]["concentration"].shape == (3, 10, 10)
    assert tree["floes"].sizes["record"] == 30 and tree["summary"].counted_steps.values.tolist() == [0, 10, 20]


# ------------------------------------------------------------ stability guard
@pytest.mark.parametrize("field, value", [("h", np.nan), ("h", 0.0), ("area", np.nan), ("mass", -1.0)])
def test_guard_checks_thickness_area_mass(field, value):
    sim = floesim.Simulation(floesim.compose(["floes.count=5", "ocean=none", "atmos=none"]), output=False)
    sim.state[field][2] = value
    with pytest.raises(floesim.InstabilityError, match="floe 2") as info:
        sim.step()
    assert info.value.floe_ids == [2]


def test_internal_error_is_reported_with_step_and_floe(tmp_path):
    cfg = floesim.compose(["floes.count=10", "output.every=1", f"output.path={tmp_path / 'o.zarr'}",
                           "pipeline=[drag,collision,integrator,boundaries,poison]",
                           "+poison={_target_: reliability_plugins.Poison}"])
    sim = floesim.Simulation(cfg)
    with pytest.raises(floesim.InstabilityError, match=r"internal error at step 4 .*non-finite floe\(s\) 0") as info:
        sim.run(10, progress=False)
    assert info.value.step == 4 and info.value.floe_ids == [0]
    assert not isinstance(info.value.__cause__, floesim.FloesimError)
    assert floesim.open_output(tmp_path / "o.zarr")["summary"].iteration.values.tolist() == [0, 1, 2, 3]


def test_walls_meeting_is_a_run_error():
    cfg = floesim.compose(["floes.count=0", "scene=compression", "domain.north.velocity=1000",
                           "domain.south.velocity=1000", "run.dt=10"])
    sim = floesim.Simulation(cfg, output=False)
    with pytest.raises(floesim.InstabilityError, match="moving walls met at step 5"):
        sim.run(10, progress=False)


# ------------------------------------------------------------ input checks
def _feature(poly, **props):
    return {"type": "Feature", "properties": props, "geometry": shapely.geometry.mapping(shapely.Polygon(poly))}


def _write(path, features):
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return path


@pytest.mark.parametrize("props, message", [
    ({"h": "1.0"}, "feature 1: property 'h' must be a number .*got str '1.0'"),
    ({"h": 1.0, "u": "fast"}, "feature 1: property 'u' must be a number"),
    ({"h": True}, "feature 1: property 'h' must be a number"),
    ({"h": None}, "feature 1: property 'h' must be a number"),
])
def test_geojson_property_types(tmp_path, props, message):
    path = _write(tmp_path / "f.geojson", [_feature(square(0, 0, 1000), h=1.0), _feature(square(3000, 0, 1000), **props)])
    with pytest.raises(FloeError, match=message) as info:
        floesim.Simulation(floesim.compose([f"floes.source={path}"]), output=False)
    assert "f.geojson" in str(info.value)


def test_missing_h_falls_back_and_says_so(tmp_path, caplog):
    path = _write(tmp_path / "f.geojson", [_feature(square(0, 0, 1000)), _feature(square(3000, 0, 1000), h=2.0),
                                           _feature(square(6000, 0, 1000))])
    with caplog.at_level("INFO", logger="floesim"):
        sim = floesim.Simulation(floesim.compose([f"floes.source={path}", "floes.h=0.7"]), output=False)
    assert np.allclose(sim.state.h, [0.7, 2.0, 0.7])
    notes = [r.message for r in caplog.records if "have no 'h'" in r.message]
    assert len(notes) == 1 and "2 of 3 features" in notes[0] and "floes.h = 0.7 m" in notes[0]


def test_degree_coordinates_warn(tmp_path, caplog):
    path = _write(tmp_path / "deg.geojson", [_feature([(-150, 70), (-149, 70), (-149, 71), (-150, 71)], h=1.0)])
    floesim.Simulation(floesim.compose([f"floes.source={path}"]), output=False)
    assert "look like longitude/latitude degrees" in caplog.text or "looks like longitude/latitude degrees" in caplog.text
    caplog.clear()
    path = _write(tmp_path / "m.geojson", [_feature(square(0, 0, 1000), h=1.0)])
    floesim.Simulation(floesim.compose([f"floes.source={path}"]), output=False)
    assert "degrees" not in caplog.text


WALLS = [f"domain.{s}.type=wall" for s in ("north", "south", "east", "west")]


def test_floes_outside_walls_rejected(tmp_path):
    outside = _write(tmp_path / "out.geojson", [_feature(square(0, 0, 1000), h=1.0),
                                                _feature(square(60_000, 0, 1000), h=1.0)])
    with pytest.raises(FloeError, match="out.geojson: feature 1: wholly beyond the east wall at 50000 m"):
        floesim.Simulation(floesim.compose([f"floes.source={outside}", *WALLS]), output=False)
    across = _write(tmp_path / "across.geojson", [_feature(square(0, 49_800, 1000), h=1.0)])
    with pytest.raises(FloeError, match="feature 0: partly beyond the north wall"):
        floesim.Simulation(floesim.compose([f"floes.source={across}", *WALLS]), output=False)
    floesim.Simulation(floesim.compose([f"floes.source={across}", *WALLS, "floes.allow_overlap=true"]), output=False)
    # Periodic and open sides have no wall: a floe across them is fine.
    floesim.Simulation(floesim.compose([f"floes.source={across}", "domain.north.type=open", "domain.south.type=open"]), output=False)


def test_pathological_initial_overlap_rejected(tmp_path):
    path = _write(tmp_path / "o.geojson", [_feature(square(0, 0, 1000), h=1.0), _feature(square(5000, 0, 1000), h=1.0),
                                           _feature(square(100, 0, 400), h=1.0)])
    with pytest.raises(FloeError, match=r"o.geojson: features overlap .* 0 and 2 \(100%\)"):
        floesim.Simulation(floesim.compose([f"floes.source={path}"]), output=False)
    sim = floesim.Simulation(floesim.compose([f"floes.source={path}", "floes.allow_overlap=true"]), output=False)
    assert sim.state.n == 3
    # A slight overlap (4 % of the smaller floe, released at 4.7 m/s) is an ordinary contact.
    slight = _write(tmp_path / "s.geojson", [_feature(square(0, 0, 1000), h=1.0), _feature(square(960, 0, 1000), h=1.0)])
    assert floesim.Simulation(floesim.compose([f"floes.source={slight}"]), output=False).state.n == 2
    # The threshold follows collision.pathological_fraction.
    with pytest.raises(FloeError, match="max_overlap_fraction = 0.03"):
        floesim.Simulation(floesim.compose([f"floes.source={slight}", "collision.pathological_fraction=0.03"]),
                           output=False)


def test_local_target_module_importable_from_working_directory(tmp_path, monkeypatch):
    (tmp_path / "my_local_tracer.py").write_text(
        "import floesim\n"
        "class Tracer(floesim.Plugin):\n"
        "    @floesim.hookimpl\n"
        "    def floesim_process(self, state, clock):\n"
        "        self.seen = clock.iteration\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    cfg = floesim.compose(["floes.count=3", "pipeline=[drag,integrator,tracer]", "+tracer={_target_: my_local_tracer.Tracer}"])
    sim = floesim.Simulation(cfg, output=False)
    sim.run(2, progress=False)
    assert sim.plugins[-1].seen == 2
    sys.modules.pop("my_local_tracer", None)


# ------------------------------------------------------------ packed layout
def test_packed_layout_touches_across_a_uniform_gap():
    from floesim.model.domain import Domain
    from floesim.model.floe_field import packed_voronoi_floes

    d = Domain(-50_000, 50_000, -50_000, 50_000, *("periodic",) * 4)
    gap = 20.0
    polys = [shapely.Polygon(p) for p in packed_voronoi_floes(200, 0.9, gap, d, np.random.default_rng(1), relax=2)]
    assert len(polys) == 200 and all(p.is_valid for p in polys)
    tree = shapely.STRtree(polys)
    i, j = tree.query(polys, predicate="dwithin", distance=2 * gap)
    keep = i < j
    dist = shapely.distance(np.asarray(polys)[i[keep]], np.asarray(polys)[j[keep]])
    # Neighbours face each other across exactly the gap: mitred inward offset of gap / 2 each.
    assert np.median(dist) == pytest.approx(gap, rel=1e-9) and dist.min() > gap * (1 - 1e-9)
    # Every floe has neighbours within the gap: contacts throughout once they move.
    neighbours = np.bincount(np.concatenate([i[keep], j[keep]]), minlength=200)
    assert neighbours.min() >= 2
    # Concentration: 200 of round(200 / 0.9) = 222 cells kept, less the gap band.
    c = sum(p.area for p in polys) / d.area
    assert 0.85 < c < 0.9 * 1.02


@pytest.mark.parametrize("count, steps, stressed", [(300, 200, 0.9), (1000, 100, 0.5)])
def test_default_scene_is_packed_and_collides(count, steps, stressed):
    sim = floesim.Simulation(floesim.compose([f"floes.count={count}"]), output=False)
    polys = np.asarray(sim.state.polygons())
    i, j = shapely.STRtree(polys).query(polys, predicate="dwithin", distance=1.0)
    keep = i < j
    neighbours = np.bincount(np.concatenate([i[keep], j[keep]]), minlength=count)
    assert neighbours.min() >= 1 and np.median(neighbours) >= 4  # every floe touches others
    for _ in range(steps):
        sim.step()
    carrying = (np.abs(sim.state.fields["stress"]).sum(axis=(1, 2)) > 0).mean()
    assert carrying >= stressed, carrying


# ------------------------------------------------------------ grid coverage
def _brute_force_coverage(polys, domain, nx, ny, periodic):
    """Per cell: area of (the union of every floe and its periodic copies) ∩ cell, by shapely directly."""
    W, H = domain[1] - domain[0], domain[3] - domain[2]
    shifts = [(dx, dy) for dx in ((-W, 0, W) if periodic else (0,)) for dy in ((-H, 0, H) if periodic else (0,))]
    union = shapely.union_all([shapely.affinity.translate(shapely.Polygon(p), dx, dy) for p in polys for dx, dy in shifts])
    out = np.zeros((ny, nx))
    dx, dy = W / nx, H / ny
    for iy in range(ny):
        for ix in range(nx):
            cell = shapely.box(domain[0] + ix * dx, domain[2] + iy * dy, domain[0] + (ix + 1) * dx,
                               domain[2] + (iy + 1) * dy)
            out[iy, ix] = union.intersection(cell).area / cell.area
    return out


@pytest.mark.parametrize("periodic", [False, True])
def test_grid_concentration_is_union_coverage(periodic):
    sides = [f"domain.{s}.type={'periodic' if periodic else 'wall'}" for s in ("north", "south", "east", "west")]
    cfg = floesim.compose(["floes.count=0", "grid.nx=2", "grid.ny=2", "domain.x0=0", "domain.x1=4000",
                           "domain.y0=0", "domain.y1=4000", *sides, "ocean=none", "atmos=none"])
    state = floesim.FloeState(920.0)
    # Two floes overlapping by 60 % through the east/west side (periodic) or in the interior,
    # and two that overlap inside one cell, covering all of it.
    polys = [square(3800, 2000, 1000), square(200 if periodic else 3400, 2000, 1000),
             square(1000, 1000, 2000), square(1050, 1000, 2000)]
    state.add(polys, 1.0)
    sim = floesim.Simulation(cfg, state=state, output=False)
    grid = sim.plugins[[p.key for p in sim.plugins].index("grid")]
    conc = grid.fields(sim.state)["concentration"][0]
    expected = _brute_force_coverage(polys, (0, 4000, 0, 4000), 2, 2, periodic)
    assert np.allclose(conc, expected, rtol=1e-9, atol=1e-12)
    assert conc[0, 0] == pytest.approx(1.0, abs=1e-12) and conc.max() <= 1.0 + 1e-12
    # concentration: sum is the old, fast field: floe areas, counted twice where they overlap.
    grid.params.concentration = "sum"
    assert grid.fields(sim.state)["concentration"][0][0, 0] > 1.9


def test_an_interrupt_inside_a_compiled_kernel_stops_the_run_as_an_interrupt(tmp_path):
    """A signal (Ctrl-C, SIGTERM) that lands while a numba kernel runs comes back as the SystemError
    "returned a result with an exception set", chained to the KeyboardInterrupt: the run stops as
    interrupted (the CLI then exits 130, naming the checkpoint), not as an internal error."""
    sim = floesim.Simulation(floesim.compose(["floes.count=5", f"output.path={tmp_path / 's.zarr'}"]))
    sim.run(2, progress=False)

    def interrupted_step():
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as signal:
            raise SystemError("CPUDispatcher(<function k>) returned a result with an exception set") from signal

    sim.step = interrupted_step
    with pytest.raises(KeyboardInterrupt):
        sim.run(3, progress=False)
    assert int(floesim.open_output(tmp_path / "s.zarr")["summary"].iteration[-1]) == 2

    def failing_step():
        raise SystemError("a kernel's own failure")

    sim2 = floesim.Simulation(floesim.compose(["floes.count=5"]), output=False)
    sim2.step = failing_step
    with pytest.raises(floesim.InstabilityError, match="internal error"):
        sim2.run(1, progress=False)
