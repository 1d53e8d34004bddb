"""The README's two plugin recipes, run as a user runs them: the code blocks copied into
``mypkg.py`` in a directory outside the checkout, each added by the one command the README
gives, with no ``PYTHONPATH``."""

import os
import re
import subprocess
from pathlib import Path

import numpy as np

import floesim
from test_cli import FLOESIM

README = Path(__file__).resolve().parents[1] / "README.md"


def _section(text, title):
    start = text.index(f"## {title}")
    end = text.index("\n## ", start + 1)
    return text[start:end]


def _recipe(title):
    """The python block and the one ``floesim …`` command of a README section."""
    section = _section(README.read_text(), title)
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    command = re.search(r"`(floesim [^`]+)`", section).group(1)
    return code, command


def _run(command, cwd, extra):
    # The README's shell words: single-quoted overrides stay whole.
    words = [w.strip("'") for w in re.findall(r"'[^']*'|\S+", command)][1:]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([FLOESIM, *words, *extra], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


def test_the_readme_process_and_criterion_recipes_run_from_a_user_directory(tmp_path):
    process_code, process_command = _recipe("Writing a plugin")
    criterion_code, criterion_command = _recipe("Writing a fracture criterion")
    assert "PYTHONPATH" not in process_command + criterion_command
    assert "pipeline=" not in process_command, "adding a process must not retype the pipeline"
    (tmp_path / "mypkg.py").write_text(process_code + "\n\n" + criterion_code)
    common = ["run.steps=6", "floes.count=20", "output.every=3"]

    out = _run(process_command, tmp_path, [*common, f"output.path={tmp_path / 'tracer.zarr'}", "-v"])
    assert out.returncode == 0, out.stderr
    order = re.findall(r"^  (\w+) ", out.stdout, re.M)
    assert order[order.index("integrator") + 1] == "tracer", out.stdout  # its place: after integrator
    assert {"collision", "grid"} <= set(order), "adding a process keeps the others"
    last = floesim.io.output.floes_at(floesim.open_output(tmp_path / "tracer.zarr"), -1)
    travelled = last.distance_travelled.values
    # scale 2 over 6 steps of 3 s: 2 Σ dt |U|, > 0 for drifting floes and below 2 * 18 s * the fastest
    # floe's speed (drag only accelerates the ice from rest here)
    assert travelled.size == 20 and np.all(travelled >= 0) and travelled.max() > 0
    assert travelled.max() <= 2 * 18.0 * np.hypot(last.u, last.v).values.max() * 1.5

    out = _run(criterion_command, tmp_path, [*common, f"output.path={tmp_path / 'criterion.zarr'}"])
    assert out.returncode == 0, out.stderr
    config = floesim.open_output(tmp_path / "criterion.zarr").attrs["config"]
    assert "mypkg.MaxShear" in config and "tau: 200000.0" in config
