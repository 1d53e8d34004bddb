"""What a new user meets first: bad input gives exit 2 and a message naming file, feature and vertex."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import floesim
from floesim.errors import FloeError

SQUARE = [[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0], [0.0, 1000.0], [0.0, 0.0]]


def collection(ring):
    feature = {"type": "Feature", "properties": {"h": 1.0}, "geometry": {"type": "Polygon", "coordinates": [ring]}}
    return {"type": "FeatureCollection", "features": [feature]}


@pytest.mark.parametrize("ring, message", [
    ([[float("nan"), 0.0], *SQUARE[1:4], [float("nan"), 0.0]], "feature 0: vertex 0 is not finite"),
    ([*SQUARE[:2], [1000.0, float("inf")], *SQUARE[3:]], "feature 0: vertex 2 is not finite"),
    ([*SQUARE[:2], ["1000", 1000.0], *SQUARE[3:]], "feature 0: vertex 2 must be"),
    ([*SQUARE[:2], [1000.0], *SQUARE[3:]], "feature 0: vertex 2 must be"),
    (SQUARE[:3], "at least 3 vertices"),
])
def test_bad_vertex_names_file_feature_and_vertex(tmp_path, ring, message):
    path = tmp_path / "floes.geojson"
    path.write_text(json.dumps(collection(ring)))  # json writes NaN/Infinity tokens, which its reader accepts
    with pytest.raises(FloeError, match=message) as info:
        floesim.Simulation(floesim.compose([f"floes.source={path}"]), output=False)
    assert "floes.geojson" in str(info.value)


def test_nan_vertex_from_the_cli_exits_2_without_a_traceback(tmp_path):
    path = tmp_path / "floes.geojson"
    path.write_text(json.dumps(collection([[float("nan"), 0.0], *SQUARE[1:4], [float("nan"), 0.0]])))
    floesim_cli = str(Path(sys.executable).with_name("floesim"))
    out = subprocess.run([floesim_cli, f"floes.source={path}", "run.steps=1", f"output.path={tmp_path / 's.zarr'}"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out.stderr
    assert "vertex 0 is not finite" in out.stderr and "Traceback" not in out.stderr


def test_floe_polygons_of_a_record_subset(tmp_path):
    """Records selected without their nodes raise; records= selects them with their nodes."""
    import numpy as np
    import shapely

    cfg = floesim.compose(["floes.count=12", "run.steps=4", "output.every=2", f"output.path={tmp_path / 's.zarr'}"])
    floesim.Simulation(cfg).run(progress=False)
    tree = floesim.open_output(tmp_path / "s.zarr")
    floes = tree["floes"].to_dataset()
    everything = floesim.floe_polygons(floes)
    pick = np.array([3, 17, 30])
    with pytest.raises(ValueError, match="records="):
        floesim.floe_polygons(floes.isel(record=pick))
    chosen = floesim.floe_polygons(floes, records=pick)
    for k, poly in zip(pick, chosen):
        assert poly.equals(everything[k])
        assert abs(shapely.area(poly) - float(floes.area[k])) <= 1e-6 * float(floes.area[k])


def test_packing_never_fills_a_cell_past_its_target():
    """A new floe's area at least the cell's open water (floe_area = the cell): the cell still
    ends at or below its target, not full."""
    import shapely

    cfg = floesim.compose(["floes.count=0", "drag=none", "collision=none", "stress_history=none",
                           "packing=default", "packing.every=1", "packing.h=0.3", "packing.nx=2", "packing.ny=2",
                           "packing.target=0.8", "packing.floe_area=2.5e9", "packing.min_area=1e6"])
    sim = floesim.Simulation(cfg, output=False)
    sim.step()
    polys = sim.state.polygons()
    cells = [shapely.box(x0, y0, x0 + 50_000, y0 + 50_000) for x0 in (-50_000, 0) for y0 in (-50_000, 0)]
    for cell in cells:
        conc = sum(p.intersection(cell).area for p in polys) / cell.area
        assert 0.3 <= conc <= 0.8 + 1e-9, conc


def test_second_cli_run_at_the_same_path_exits_2_and_keeps_the_store(tmp_path):
    floesim_cli = str(Path(sys.executable).with_name("floesim"))
    args = [floesim_cli, "floes.count=5", "run.steps=2", f"output.path={tmp_path / 's.zarr'}"]
    first = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    second = subprocess.run([*args[:2], "run.steps=4", args[3]], cwd=tmp_path, capture_output=True, text=True,
                            timeout=300)
    assert second.returncode == 2 and "output.overwrite=true" in second.stderr, second.stderr
    assert int(floesim.open_output(tmp_path / "s.zarr")["summary"].iteration[-1]) == 2


@pytest.mark.parametrize("override, message", [
    ("run.dt=[1", "run.dt: cannot parse the value '[1'"),
    ("floes.h=1,", "floes.h: cannot parse the value '1,'"),
])
def test_unparsable_override_names_its_key(override, message):
    with pytest.raises(floesim.ConfigError, match=re.escape(message)):
        floesim.compose(["run.steps=3", override])


def test_missing_launcher_says_which_extra_installs_it():
    with pytest.raises(floesim.ConfigError, match=re.escape('pip install ".[launchers]"')):
        floesim.compose(["hydra/launcher=joblib"])


def test_instability_with_substeps_auto_does_not_suggest_turning_it_on():
    """The default scene sub-steps automatically: an unstable run names the knob that is left."""
    from floesim.errors import InstabilityError

    sim = floesim.Simulation(floesim.compose(["floes.count=5", "atmos.u=1e5", "run.max_speed=2"]), output=False)
    assert sim.substeps.auto
    with pytest.raises(InstabilityError) as info:
        sim.run(20, progress=False)
    assert "use run.substeps=auto" not in str(info.value) and "run.substeps_headroom" in str(info.value)


def two_squares(tmp_path, overlap):
    """Two 1 km squares side by side, overlapping by ``overlap`` of a square's area (GeoJSON path)."""
    shift = 1000.0 * (1 - overlap)
    ring = [[shift + x, y] for x, y in SQUARE]
    path = tmp_path / f"squares{overlap:g}.geojson"
    features = [collection(r)["features"][0] for r in (SQUARE, ring)]
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return path


def test_a_start_whose_overlap_would_blow_up_exits_2_naming_the_floes(tmp_path):
    """Two floes overlapping by 36 %: refused (exit 2) before anything is written, naming the floes,
    the overlap and the way to accept it; the run itself stopped at step 1 or 2 at > 10 m/s."""
    path = two_squares(tmp_path, 0.36)
    floesim_cli = str(Path(sys.executable).with_name("floesim"))
    out = subprocess.run([floesim_cli, f"floes.source={path}", "run.steps=5", f"output.path={tmp_path / 's.zarr'}"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out.stderr
    assert "features 0 and 1 overlap by 36%" in out.stderr and "floes.allow_overlap=true" in out.stderr, out.stderr
    assert "run.max_speed = 10 m/s" in out.stderr and "Traceback" not in out.stderr
    sim = floesim.Simulation(floesim.compose([f"floes.source={path}", "floes.allow_overlap=true"]), output=False)
    assert sim.state.n == 2


def test_start_refused_exactly_when_the_release_would_pass_max_speed(tmp_path):
    """8 % overlap without drag: the floes' peak speed, simulated, is the energy estimate's
    (d / s) sqrt(E / rho) / 2 = 9.33 m/s within 1 %; a start is refused with run.max_speed 2 % below
    that peak and accepted 2 % above it."""
    import numpy as np

    path = two_squares(tmp_path, 0.08)
    base = [f"floes.source={path}", "drag=none"]
    sim = floesim.Simulation(floesim.compose([*base, "floes.allow_overlap=true", "run.max_speed=100"]), output=False)
    peak = 0.0
    for _ in range(60):
        sim.step()
        peak = max(peak, float(np.hypot(sim.state.u, sim.state.v).max()))
    assert peak == pytest.approx(0.08 * np.sqrt(5e7 / 920) / 2, rel=0.01)
    with pytest.raises(FloeError, match="features 0 and 1 overlap by 8%"):
        floesim.Simulation(floesim.compose([*base, f"run.max_speed={0.98 * peak}"]), output=False)
    assert floesim.Simulation(floesim.compose([*base, f"run.max_speed={1.02 * peak}"]), output=False).state.n == 2


def test_a_refused_cli_start_leaves_nothing_in_the_working_directory(tmp_path):
    """welding=default needs thermodynamics: exit 2, and neither a store nor Hydra's
    outputs/<date>/<time>/ with its log is left."""
    floesim_cli = str(Path(sys.executable).with_name("floesim"))
    out = subprocess.run([floesim_cli, "welding=default", "floes.count=5", "run.steps=1"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 2 and "thermo" in out.stderr, out.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_refused_start_keeps_the_store_it_would_replace(tmp_path):
    store = tmp_path / "s.zarr"
    floesim.Simulation(floesim.compose(["floes.count=5", "run.steps=2", f"output.path={store}"])).run(progress=False)
    with pytest.raises(floesim.ConfigError, match="welding.when"):
        floesim.Simulation(floesim.compose(["floes.count=5", "welding=default", f"output.path={store}",
                                            "output.overwrite=true"]))
    assert int(floesim.open_output(store)["summary"].iteration[-1]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.zarr"]


def test_a_failed_resume_leaves_no_copy_of_the_store(tmp_path):
    import numba

    sim = floesim.Simulation(floesim.compose(["floes.count=5", "run.steps=2", f"output.path={tmp_path / 'a.zarr'}"]))
    sim.run(progress=False)
    sim.checkpoint(tmp_path / "a.ckpt")
    too_many = f"run.threads={numba.config.NUMBA_NUM_THREADS + 1}"
    with pytest.raises(floesim.ConfigError, match="run.threads"):
        floesim.Simulation.restore(tmp_path / "a.ckpt", output_path=tmp_path / "b.zarr", overrides=[too_many])
    assert not (tmp_path / "b.zarr").exists()


def _step_of(path):
    import pickle

    with open(path, "rb") as fh:
        return pickle.load(fh)["step"]


def test_a_run_checkpoints_by_wall_time_by_default(tmp_path):
    """run.checkpoint_wall (600 s by default) checkpoints without run.checkpoint_every; each new
    checkpoint keeps the one before as .prev."""
    assert floesim.compose([]).run.checkpoint_wall == 600 and floesim.compose([]).run.checkpoint_every == 0
    base = ["floes.count=5", "run.steps=3", f"output.path={tmp_path / 's.zarr'}"]
    floesim.Simulation(floesim.compose([*base, "run.checkpoint_wall=0"])).run(progress=False)
    assert not (tmp_path / "s.ckpt").exists()
    sim = floesim.Simulation(floesim.compose([*base, "run.checkpoint_wall=1e-9", "output.overwrite=true"]))
    sim.run(progress=False)
    assert _step_of(tmp_path / "s.ckpt") == 3 and _step_of(tmp_path / "s.ckpt.prev") == 2
    assert sim.last_checkpoint == (tmp_path / "s.ckpt", 3)


def test_a_resumed_run_keeps_its_checkpoint_until_a_newer_one_is_complete(tmp_path, monkeypatch):
    import pickle

    import floesim.engine.checkpoint as checkpoint

    cfg = floesim.compose(["floes.count=5", "run.steps=3", f"output.path={tmp_path / 's.zarr'}",
                           "run.checkpoint_every=3", "run.checkpoint_wall=0"])
    floesim.Simulation(cfg).run(progress=False)
    ckpt = tmp_path / "s.ckpt"
    original = ckpt.read_bytes()
    real_dump = pickle.dump

    def dying_dump(obj, fh, **kw):  # the resumed run is killed while writing its first checkpoint
        if "state" in obj:
            fh.write(b"half a payload")
            raise KeyboardInterrupt
        real_dump(obj, fh, **kw)

    resumed = floesim.Simulation.restore(ckpt, overrides=["run.steps=5", "run.checkpoint_wall=1e-9"])
    assert resumed.last_checkpoint == (ckpt, 3)
    monkeypatch.setattr(checkpoint.pickle, "dump", dying_dump)
    with pytest.raises(KeyboardInterrupt):
        resumed.run(progress=False)
    monkeypatch.undo()
    assert ckpt.read_bytes() == original
    # Resumed again, to step 4: its one new checkpoint replaces the file, the original is kept as .prev.
    floesim.Simulation.restore(ckpt, overrides=["run.steps=4", "run.checkpoint_wall=1e-9"]).run(progress=False)
    assert _step_of(ckpt) == 4 and (tmp_path / "s.ckpt.prev").read_bytes() == original


def test_the_cli_prints_the_command_that_continues_a_run(tmp_path):
    """At the end of a run the CLI names its checkpoint and the exact command; that command runs on."""
    import shlex

    floesim_cli = str(Path(sys.executable).with_name("floesim"))
    out = subprocess.run([floesim_cli, "floes.count=5", "run.steps=3", "run.checkpoint_wall=1e-9",
                          f"output.path={tmp_path / 's.zarr'}"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    m = re.search(r"floesim: checkpoint of step 3: \S+; to run on, e.g. to step 6: (floesim .*)$", out.stdout, re.M)
    assert m, out.stdout
    command = shlex.split(m.group(1))
    assert command[1] == f"run.resume={tmp_path / 's.ckpt'}"
    again = subprocess.run([floesim_cli, *command[1:]], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert int(floesim.open_output(tmp_path / "s.zarr")["summary"].iteration[-1]) == 6


def test_a_terminated_cli_run_names_its_checkpoint(tmp_path):
    """SIGTERM (a scheduler's kill): exit 130, the store flushed, the newest checkpoint and the
    command that resumes it on stderr."""
    import signal
    import time

    floesim_cli = str(Path(sys.executable).with_name("floesim"))
    proc = subprocess.Popen([floesim_cli, "floes.count=5", "run.steps=100000000", "run.checkpoint_wall=0.2",
                             f"output.path={tmp_path / 's.zarr'}"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not (tmp_path / "s.ckpt").exists() and time.time() < deadline:
            time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert f"resume with: floesim run.resume={tmp_path / 's.ckpt'}" in err and "Traceback" not in err, err


def test_a_run_prints_one_line_at_its_start_and_one_at_its_end(tmp_path):
    """No pipeline table, no sub-step counts, nothing on stderr; -v (anywhere on the line) adds the table."""
    floesim_cli = str(Path(sys.executable).with_name("floesim"))
    args = [floesim_cli, "floes.count=5", "run.steps=3"]
    out = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stderr == "", out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == 2, out.stdout
    assert re.fullmatch(r"floesim: scene default, 5 floes, 6 processes, 3 steps of 3 s \(auto sub-steps\) -> "
                        r"outputs/[\d-]+/[\d-]+/floesim\.zarr", lines[0]), lines[0]
    assert lines[1].startswith("floesim: 3 steps, 5 floes, ")
    verbose = subprocess.run([*args, "-v"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert verbose.returncode == 0, verbose.stderr
    assert "floesim pipeline (6 processes" in verbose.stdout and "substeps auto:" in verbose.stdout
    table = [line for line in verbose.stdout.splitlines() if line.startswith("  ") and "Interval(" in line]
    assert len(table) == 6 and len({line.index("IterationInterval") for line in table}) == 1  # aligned columns
