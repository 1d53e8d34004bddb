"""Step time with one thread, all threads and ``run.threads=null`` (chosen by timing), on a
quiet machine and beside busy processes.

Scene: the packed 1 000-floe box of ``bench_contacts.py`` (concentration 0.9, every floe in
contact, drag and 10 m/s wind, velocity Verlet, ``run.substeps=auto``, ``run.dt=1``).  Each
setting runs in its own process (``NUMBA_NUM_THREADS`` = the machine's cores): 30 warm-up
steps, then ``--steps`` steps timed whole (the automatic choice's probe steps included).
Settings are interleaved over ``--repeats`` rounds and each figure is the median over
rounds; the ratios are paired (per round).  ``--busy N`` starts N busy-looping processes
beside the runs (another job holding a core).

    python benchmarks/bench_threads.py [--steps 400] [--repeats 3] [--busy 0 1]

Prints a markdown table and writes benchmarks/results/threads.json.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from _common import machine_description, machine_line, write_json

CHILD = r'''
import sys, time
sys.path.insert(0, {bench!r})
import numba
from bench_contacts import packed_simulation
threads = {threads!r}
sim = packed_simulation(1000, dt=1.0, extra=["run.substeps=auto", f"run.threads={{threads}}"])
sim.run(30, progress=False)
t0 = time.perf_counter()
sim.run({steps}, progress=False)
print((time.perf_counter() - t0) / {steps} * 1e3)
'''


def step_ms(threads: str, steps: int) -> float:
    code = CHILD.format(bench=str(Path(__file__).parent), threads=threads, steps=steps)
    env = {**os.environ, "NUMBA_NUM_THREADS": str(os.cpu_count() or 1)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--busy", type=int, nargs="+", default=[0, 1])
    args = ap.parse_args()
    machine_before = os.getloadavg()
    most = os.cpu_count() or 1
    settings = ["1", str(most), "null"]
    rows = []
    for busy in args.busy:
        loops = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(busy)]
        try:
            rounds = [{s: step_ms(s, args.steps) for s in settings} for _ in range(args.repeats)]
        finally:
            for p in loops:
                p.kill()
        med = {s: statistics.median(r[s] for r in rounds) for s in settings}
        ratio = {s: statistics.median(r["1"] / r[s] for r in rounds) for s in settings}
        rows.append({"busy": busy, "ms_per_step": med, "speedup_over_one_thread": ratio, "rounds": rounds})
    print(f"| busy processes | 1 thread ms/step | {most} threads | run.threads=null | "
          f"{most} threads / 1 (paired) | null / 1 (paired) |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        m, q = r["ms_per_step"], r["speedup_over_one_thread"]
        print(f"| {r['busy']} | {m['1']:.2f} | {m[str(most)]:.2f} | {m['null']:.2f} | ×{q[str(most)]:.2f} | "
              f"×{q['null']:.2f} |")
    machine = machine_description()
    machine["loadavg_at_start"] = list(machine_before)
    print(machine_line(machine))
    write_json(str(Path(__file__).parent / "results" / "threads.json"),
               {"benchmark": "threads", "steps": args.steps, "repeats": args.repeats, "rows": rows}, machine)


if __name__ == "__main__":
    main()
