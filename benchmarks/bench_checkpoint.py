"""Checkpoint and output costs of the default scene (packed floes, contacts, grid).

For 300, 1 000 and 4 000 floes, after 50 steps: checkpoint file size, time to
write it (atomic: write, fsync, rename) and to restore it (``Simulation.restore``,
continuing the store), and the time of one output record (diagnostics included) and of its flush, against
the cost of a step.  The default ``output.flush_seconds`` (10 s) bounds what a
killed run loses; this shows what a flush costs next to it.

    python benchmarks/bench_checkpoint.py [--counts 300 1000]

Prints a markdown table and writes benchmarks/results/checkpoint.json.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402

import floesim  # noqa: E402
from _common import call_times, machine_description, machine_line, write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "checkpoint.json"


def measure(count: int, workdir: Path, repeats: int = 5) -> dict:
    store = workdir / f"c{count}.zarr"
    cfg = floesim.compose([f"floes.count={count}", f"output.path={store}", "output.every=1000000"])
    sim = floesim.Simulation(cfg)
    sim.write_output()
    sim.writer.flush()
    step_times, _ = call_times(sim.step, repeats=20, warmup=30)
    ckpt = workdir / f"c{count}.ckpt"
    write_times, _ = call_times(lambda: sim.checkpoint(ckpt), repeats=repeats)
    size = ckpt.stat().st_size

    record_times, flush_times = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.write_output()  # diagnostics (grid coverage included) and the snapshot
        t1 = time.perf_counter()
        sim.writer.flush()  # the zarr appends
        record_times.append(t1 - t0)
        flush_times.append(time.perf_counter() - t1)
    sim.close()
    restore_times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        resumed = floesim.Simulation.restore(ckpt)
        restore_times.append(time.perf_counter() - t0)
        resumed.writer.close()
    return {
        "floes": count, "checkpoint_bytes": size, "checkpoint_write_s": float(np.median(write_times)),
        "restore_s": float(np.median(restore_times)), "record_s": float(np.median(record_times)),
        "flush_s": float(np.median(flush_times)),
        "step_s": float(np.median(step_times)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[300, 1000, 4000])
    args = parser.parse_args()
    machine = machine_description()
    print(machine_line(machine))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for count in args.counts:
            rows.append(measure(count, Path(tmp)))
    print("| floes | checkpoint | write ms | restore ms | record ms | flush ms | step ms |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['floes']} | {r['checkpoint_bytes'] / 1e6:.2f} MB | {1e3 * r['checkpoint_write_s']:.1f} | "
              f"{1e3 * r['restore_s']:.0f} | {1e3 * r['record_s']:.0f} | {1e3 * r['flush_s']:.0f} | "
              f"{1e3 * r['step_s']:.2f} |")
    write_json(str(RESULTS), {"rows": rows}, machine)


if __name__ == "__main__":
    main()
