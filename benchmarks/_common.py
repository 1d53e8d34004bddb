"""Helpers shared by the benchmark scripts: machine description, JSON output, timing loops.

Not a benchmark.  The scripts are run as ``python benchmarks/bench_x.py``;
Python then puts ``benchmarks/`` first on ``sys.path``, so ``from _common
import ...`` finds this file (each script also inserts its own folder, so the
import works when a script is imported from elsewhere too).

Importing this module imports numpy and numba: a script that limits thread
counts through the environment must set them before importing it.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from importlib.metadata import PackageNotFoundError, version

import numba
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
REPO = os.path.dirname(HERE)

_CPU_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f")


# ----------------------------------------------------------------- machine
def _cpu() -> tuple[str, list[str]]:
    model, flags = "", []
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name") and not model:
                    model = line.split(":", 1)[1].strip()
                elif line.startswith("flags") and not flags:
                    have = set(line.split(":", 1)[1].split())
                    flags = [f for f in _CPU_FLAGS if f in have]
    except OSError:
        pass
    return model or platform.processor() or platform.machine(), flags


def _version(name: str) -> str | None:
    try:
        return version(name)
    except PackageNotFoundError:
        return None


def git_state() -> dict | None:
    """HEAD of the repository and the code files (core/, plugins/, conf/) that differ from it."""
    try:
        def git(*args):
            return subprocess.run(["git", *args], cwd=REPO, capture_output=True, text=True, timeout=10).stdout

        head = git("rev-parse", "HEAD").strip()
        dirty = git("status", "--porcelain", "--", "core", "plugins", "conf").split("\n")
        return {"head": head or None, "modified_code": [line[3:] for line in dirty if line.strip()]}
    except (OSError, subprocess.SubprocessError):
        return None


def machine_description() -> dict:
    """CPU, cores, load, library versions, numba threading and the git commit, for a results file."""
    model, flags = _cpu()
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = None
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    return {
        "cpu_model": model, "cpu_flags": flags, "logical_cores": os.cpu_count(), "usable_cores": usable,
        "python": platform.python_version(), "implementation": platform.python_implementation(),
        "numpy": np.__version__, "numba": numba.__version__, "llvmlite": _version("llvmlite"),
        "scipy": _version("scipy"), "shapely": _version("shapely"), "floesim": _version("floesim"),
        "platform": platform.platform(),
        "numba_num_threads": numba.config.NUMBA_NUM_THREADS, "numba_threads": numba.get_num_threads(),
        "numba_svml": bool(numba.config.USING_SVML),
        "loadavg_at_start": load, "git": git_state(),
    }


def machine_line(machine: dict) -> str:
    """One line for the top of a script's output."""
    git = machine.get("git") or {}
    head = (git.get("head") or "unknown")[:10]
    if git.get("modified_code"):
        head += " + uncommitted changes to " + ", ".join(git["modified_code"])
    load = machine.get("loadavg_at_start")
    load = "n/a" if load is None else " ".join(f"{v:.2f}" for v in load)
    return (f"# machine: {machine['cpu_model']}, {machine['logical_cores']} cores, python {machine['python']}, "
            f"numpy {machine['numpy']}, numba {machine['numba']} ({machine['numba_threads']} thread"
            f"{'s' if machine['numba_threads'] != 1 else ''}), git {head}, load {load}")


# ------------------------------------------------------------------ output
def write_json(path: str, result: dict, machine: dict) -> None:
    """Write ``result`` with the command line and ``machine`` (plus the load now) to ``path``.

    Folders are created; the write is atomic (a crash leaves the old file).
    """
    machine["loadavg_at_end"] = list(os.getloadavg())
    result = {**result, "command": " ".join([os.path.basename(sys.executable), *sys.argv]), "machine": machine}
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(result, fh, indent=2)
        fh.write("\n")
    os.replace(tmp, path)
    print(f"wrote {path}")


# ------------------------------------------------------------------ timing
def call_times(fn, repeats: int, warmup: int = 1):
    """Seconds of each of ``repeats`` calls of ``fn`` after ``warmup`` untimed calls, and the last result."""
    out = None
    for _ in range(warmup):
        out = fn()
    ts = np.empty(repeats)
    for k in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts[k] = time.perf_counter() - t0
    return ts, out


# ------------------------------------------------------------ drift scenes
DRIFT_PIPELINE = ("drag", "integrator", "boundaries")


def other_processes() -> list[str]:
    """Processes of the default pipeline beyond drift (e.g. collision); the drift benchmarks set them to none."""
    import floesim

    return [key for key in floesim.compose([]).pipeline if key not in DRIFT_PIPELINE]
