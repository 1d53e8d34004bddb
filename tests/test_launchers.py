"""Sweeps through Hydra's submitit launcher (the route to a cluster: submitit_slurm)."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import floesim

FLOESIM = str(Path(sys.executable).with_name("floesim"))
if not Path(FLOESIM).exists():
    FLOESIM = shutil.which("floesim") or FLOESIM


def test_submitit_local_two_job_sweep(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    sweep = tmp_path / "sweep"
    out = subprocess.run([FLOESIM, "-m", "hydra/launcher=submitit_local", "run.seed=1,2", "run.steps=5",
                          "floes.count=10", "output.every=5", f"hydra.sweep.dir={sweep}"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "Submitit 'local' sweep" in out.stdout + out.stderr
    stores = [sweep / str(job) / "floesim.zarr" for job in (0, 1)]
    trees = [floesim.open_output(s) for s in stores]
    for tree in trees:
        assert tree["summary"].sizes["time"] == 2
        assert int(tree["summary"]["floe_count"][-1]) == 10
    # Each job ran its own seed: different floe fields.
    x = [np.asarray(t["floes"]["x"].values[:10]) for t in trees]
    assert not np.allclose(x[0], x[1])
    assert "seed: 1" in trees[0].attrs["config"] and "seed: 2" in trees[1].attrs["config"]
    # submitit kept each job's log (where a cluster job's output goes).
    assert list((sweep / ".submitit").glob("*/*_log.out"))


def test_submitit_slurm_config_of_the_readme_composes(tmp_path):
    """The README's cluster launcher config composes into a Slurm launcher with its settings."""
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    conf = tmp_path / "myconf" / "hydra" / "launcher"
    conf.mkdir(parents=True)
    (conf / "cluster.yaml").write_text("defaults:\n  - submitit_slurm\npartition: normal\ntimeout_min: 240\n"
                                       "cpus_per_task: 1\nmem_gb: 4\narray_parallelism: 50\n")
    out = subprocess.run([FLOESIM, "--config-dir", str(tmp_path / "myconf"), "hydra/launcher=cluster", "--cfg", "hydra"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "SlurmLauncher" in out.stdout and "partition: normal" in out.stdout and "timeout_min: 240" in out.stdout
