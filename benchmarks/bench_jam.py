"""Whole-step time and peak memory of a jammed scene, as a user runs it, at 1 000 to 100 000 floes.

Scene (issue 22): Lloyd-relaxed Voronoi floes (``floes.relax=2``, mean area 4 km², 1 m thick)
filling a walled square box (``floes.concentration=1``: every cell kept, neighbours touching
along their shared edges), pressed against the east wall by a 10 m/s westerly wind over a still
ocean: every floe is in contact from the first step, and the wind keeps the pack pressed together.
The default contact model and stepping (velocity Verlet, ``run.substeps=auto``), ``run.dt=1``,
no grid and no output: the command line of one size is

    floesim integrator=verlet run.substeps=auto run.dt=1 atmos=westerly grid=none \\
        floes.count=1000 floes.concentration=1 floes.relax=2 \\
        domain.x0=0 domain.x1=63246 domain.y0=0 domain.y1=63246

Each size runs in its own process with ``NUMBA_NUM_THREADS=1`` (``--threads``): ``--spinup``
steps (compilation and the jam forming, untimed), then ``--steps`` steps timed whole
(``Simulation.run``, as the CLI steps).  Reported per size: ms per step (median over
``--repeats`` blocks), force evaluations per step (``run.substeps=auto``'s sub-steps), ms per
force evaluation, the peak resident memory of the process (``ru_maxrss``) and that after import
and compilation of an empty run (the code's share), and the scaling exponent of step time and of
memory against floe count (least squares on the logs).

    python benchmarks/bench_jam.py [--sizes 1000 16000 100000] [--steps 200] [--spinup 300] [--repeats 3]

Large sizes take minutes (scene generation included); ``--steps`` and ``--spinup`` are scaled
down for them (at least 10 and 50).  Prints a markdown table and writes
benchmarks/results/jam.json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from _common import machine_description, machine_line, write_json

MEAN_AREA = 4e6  # m², mean floe area

CHILD = r'''
import json, resource, sys, time
import numpy as np
import floesim
cfg = floesim.compose({overrides!r})
t0 = time.perf_counter()
sim = floesim.Simulation(cfg, output=False)
setup = time.perf_counter() - t0
rss_setup = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
sim.run({spinup}, progress=False)
blocks = []
evals = []
for _ in range({repeats}):
    s0 = sim.substeps.total
    t0 = time.perf_counter()
    sim.run({steps}, progress=False)
    blocks.append((time.perf_counter() - t0) / {steps})
    evals.append((sim.substeps.total - s0) / {steps})
print(json.dumps({{"floes": sim.state.n, "setup_s": setup, "step_s": blocks, "evals_per_step": evals,
                   "setup_peak_rss_kb": rss_setup, "peak_rss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}}))
'''

EMPTY = r'''
import resource
import floesim
cfg = floesim.compose({overrides!r})
sim = floesim.Simulation(cfg, output=False)
sim.run(5, progress=False)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
'''


def overrides(n: int, seed: int = 0) -> list[str]:
    """The CLI overrides of the jammed scene with ``n`` floes."""
    side = round(math.sqrt(n * MEAN_AREA))
    return ["integrator=verlet", "run.substeps=auto", "run.dt=1", "atmos=westerly", "ocean=uniform", "grid=none",
            *(f"domain.{edge}.type=wall" for edge in ("north", "south", "east", "west")),
            f"floes.count={n}", "floes.concentration=1", "floes.relax=2", f"run.seed={seed}",
            "domain.x0=0", f"domain.x1={side}", "domain.y0=0", f"domain.y1={side}"]


def run_child(code: str, threads: int) -> str:
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(f"child failed:\n{out.stderr[-3000:]}")
    return out.stdout.strip().splitlines()[-1]


def fit_exponent(x, y) -> float:
    return float(np.polyfit(np.log(x), np.log(y), 1)[0]) if len(x) > 1 else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 16000, 100000])
    ap.add_argument("--steps", type=int, default=200, help="timed steps per block at 1 000 floes")
    ap.add_argument("--spinup", type=int, default=300, help="untimed steps at 1 000 floes")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    machine = machine_description()
    machine["numba_threads"] = args.threads  # the children's count (this process only launches them)
    empty_kb = int(run_child(EMPTY.format(overrides=overrides(50)), args.threads))
    rows = []
    for n in args.sizes:
        scale = max(1.0, n / 1000) ** 0.5  # fewer steps on large scenes, keeping minutes per size
        steps = max(10, round(args.steps / scale))
        spinup = max(50, round(args.spinup / scale))
        code = CHILD.format(overrides=overrides(n), spinup=spinup, steps=steps, repeats=args.repeats)
        r = json.loads(run_child(code, args.threads))
        step = float(np.median(r["step_s"]))
        evals = float(np.median(r["evals_per_step"]))
        rows.append({"floes_requested": n, "floes": r["floes"], "steps": steps, "spinup": spinup,
                     "setup_s": r["setup_s"], "step_ms": step * 1e3, "step_ms_blocks": [s * 1e3 for s in r["step_s"]],
                     "evals_per_step": evals, "eval_ms": step * 1e3 / evals,
                     "peak_rss_mb": r["peak_rss_kb"] / 1024, "setup_peak_rss_mb": r["setup_peak_rss_kb"] / 1024,
                     "scene_rss_mb": (r["peak_rss_kb"] - empty_kb) / 1024,
                     "overrides": overrides(n)})
        print(f"{n} floes: {step * 1e3:.2f} ms/step", file=sys.stderr)
    n = [r["floes"] for r in rows]
    exponent_time = fit_exponent(n, [r["step_ms"] for r in rows])
    exponent_eval = fit_exponent(n, [r["eval_ms"] for r in rows])
    exponent_memory = fit_exponent(n, [r["scene_rss_mb"] for r in rows])
    print(machine_line(machine))
    print(f"# {args.threads} thread(s); the run without a scene (50 floes, compiled) peaks at {empty_kb / 1024:.0f} MB")
    print("| floes | ms/step | force evaluations/step | ms/evaluation | peak memory MB | scene's share MB | "
          "peak by the end of set-up MB | scene set-up s |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['floes']} | {r['step_ms']:.2f} | {r['evals_per_step']:.2f} | {r['eval_ms']:.2f} | "
              f"{r['peak_rss_mb']:.0f} | {r['scene_rss_mb']:.0f} | {r['setup_peak_rss_mb']:.0f} | "
              f"{r['setup_s']:.1f} |")
    print(f"scaling exponent: step time {exponent_time:.2f}, per force evaluation {exponent_eval:.2f}, "
          f"memory {exponent_memory:.2f}")
    largest = rows[-1]
    per_floe_mb = largest["scene_rss_mb"] / largest["floes"]
    fits_24gb = int((24 * 1024 - empty_kb / 1024) / per_floe_mb) if per_floe_mb > 0 else None
    if fits_24gb is None:
        print(f"memory per floe at {largest['floes']} floes: below what the process measures (the scene's share "
              f"is {largest['scene_rss_mb']:.0f} MB): run a larger size for the 24 GB estimate")
    else:
        eval_s = largest["eval_ms"] / largest["floes"] * fits_24gb / 1e3
        print(f"memory per floe at {largest['floes']} floes: {per_floe_mb * 1024:.1f} kB: about {fits_24gb:,} "
              f"floes fit in 24 GB, at about {eval_s:.0f} s per force evaluation")
    targets = {}
    for r in rows:
        limit = {1000: 2.0, 16000: 30.0}.get(r["floes_requested"])
        if limit is not None:
            targets[f"{r['floes_requested']} floes <= {limit} ms/step"] = r["step_ms"] <= limit
    if len(rows) > 1:
        targets["exponent of step time <= 1.1"] = exponent_time <= 1.1
    for k, v in targets.items():
        print(f"target {k}: {'met' if v else 'NOT met'}")
    write_json(str(Path(__file__).parent / "results" / "jam.json"),
               {"benchmark": "jam", "threads": args.threads, "repeats": args.repeats, "rows": rows,
                "memory_per_floe_kb": per_floe_mb * 1024, "floes_in_24gb": fits_24gb, "targets": targets,
                "empty_run_rss_mb": empty_kb / 1024, "exponent_step_time": exponent_time,
                "exponent_eval_time": exponent_eval, "exponent_memory": exponent_memory}, machine)


if __name__ == "__main__":
    main()
