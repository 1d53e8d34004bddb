"""The floesim console script (a Hydra app)."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import floesim

# The console script of the environment running the tests (installed by `pip install`).
FLOESIM = str(Path(sys.executable).with_name("floesim"))
if not Path(FLOESIM).exists():
    FLOESIM = shutil.which("floesim") or FLOESIM


def run(args, cwd):
    return subprocess.run([FLOESIM, *args], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_cli_runs_and_reports_output(tmp_path):
    out = run(["run.steps=20", "floes.count=20", "output.every=10"], tmp_path)
    assert out.returncode == 0, out.stderr
    m = re.search(r"floesim: 20 steps, 20 floes, .* output: (\S+)", out.stdout)
    assert m, out.stdout
    path = Path(m.group(1))
    assert path.is_dir() and str(path).startswith(str(tmp_path / "outputs"))
    assert floesim.open_output(path)["summary"].sizes["time"] == 3
    assert "pipeline" in out.stdout and "drag" in out.stdout
    assert "Warning" not in out.stderr and "warn" not in out.stderr.lower(), out.stderr


def test_cli_error_names_key(tmp_path):
    out = run(["run.dt=-5"], tmp_path)
    assert out.returncode == 2
    assert "floesim: error: run.dt:" in out.stderr


def test_cli_instability_exit_code_keeps_output(tmp_path):
    out = run(["floes.count=5", "atmos.u=1e5", "run.max_speed=2", "output.every=1",
               f"output.path={tmp_path / 'x.zarr'}"], tmp_path)
    assert out.returncode == 3 and "unstable at step" in out.stderr
    assert floesim.open_output(tmp_path / "x.zarr")["summary"].sizes["time"] >= 1


def test_cli_multirun_sweep(tmp_path):
    out = run(["-m", "run.seed=1,2", "run.steps=5", "floes.count=10"], tmp_path)
    assert out.returncode == 0, out.stderr
    stores = sorted(tmp_path.glob("multirun/*/*/*/floesim.zarr"))
    assert len(stores) == 2
    a, b = (floesim.open_output(s)["floes"].to_dataset().x.values for s in stores)
    assert (a != b).any()
