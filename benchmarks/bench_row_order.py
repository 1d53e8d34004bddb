"""Step time with the floe rows in random order against Z-order (``run.sort_every``), paired.

The packed scene of ``bench_contacts.py`` (its floes created in random row
order) is built twice in one process: once with ``run.sort_every=0`` (rows
stay random) and once sorted (``run.sort_every=100 run.sort_min_floes=0``).
Rounds alternate the two and the thread counts (1, 2, 2, 1, ...), and each
figure is the median over rounds of the per-round ratio, so a drift of the
machine's speed between rounds cancels.

    python benchmarks/bench_row_order.py [--sizes 1000 4000 16000] [--rounds 10] [--steps 3] [--threads 1 2]

Prints a table and writes benchmarks/results/row_order.json.
"""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
if "--threads" not in sys.argv:  # the default 1 and 2 (with --threads, bench_contacts sets it at import)
    os.environ.setdefault("NUMBA_NUM_THREADS", "2")

import argparse  # noqa: E402
import logging  # noqa: E402
import time  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

from _common import RESULTS, machine_description, machine_line, write_json  # noqa: E402
from bench_contacts import packed_simulation  # noqa: E402

ORDERS = {"random": ("run.sort_every=0",), "z_order": ("run.sort_every=100", "run.sort_min_floes=0")}


def measure(n, rounds, steps, threads):
    sims = {name: packed_simulation(n, extra=extra) for name, extra in ORDERS.items()}
    for sim in sims.values():
        for t in threads:
            numba.set_num_threads(t)
            for _ in range(3):  # compile, sort, settle
                sim.step()
    times = {(name, t): [] for name in sims for t in threads}
    for r in range(rounds):
        for t in (threads if r % 2 == 0 else threads[::-1]):
            numba.set_num_threads(t)
            for name in (list(sims) if r % 2 == 0 else list(sims)[::-1]):
                t0 = time.perf_counter()
                for _ in range(steps):
                    sims[name].step()
                times[(name, t)].append((time.perf_counter() - t0) / steps * 1e3)
    rows = []
    for t in threads:
        ratio = np.array(times[("random", t)]) / np.array(times[("z_order", t)])
        rows.append({"floes": n, "threads": t, "random_ms": float(np.median(times[("random", t)])),
                     "z_order_ms": float(np.median(times[("z_order", t)])),
                     "speedup_paired": float(np.median(ratio)), "speedup_q25": float(np.percentile(ratio, 25)),
                     "speedup_q75": float(np.percentile(ratio, 75))})
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 16000])
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--steps", type=int, default=3, help="steps per round and order")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--output", default=os.path.join(RESULTS, "row_order.json"))
    args = ap.parse_args()
    logging.disable(logging.WARNING)
    machine = machine_description()
    print(machine_line(machine), flush=True)
    rows = []
    for n in args.sizes:
        rows.extend(measure(n, args.rounds, args.steps, args.threads))
    print("| floes | threads | random rows, ms/step | Z-order, ms/step | speed-up (paired median) | q25–q75 |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['floes']} | {r['threads']} | {r['random_ms']:.3g} | {r['z_order_ms']:.3g} | "
              f"×{r['speedup_paired']:.2f} | {r['speedup_q25']:.2f}–{r['speedup_q75']:.2f} |")
    write_json(args.output, {"benchmark": "row_order", "rounds": args.rounds, "steps": args.steps,
                             "threads": args.threads, "rows": rows}, machine)


if __name__ == "__main__":
    main()
