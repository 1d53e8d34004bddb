"""Cost of the growth processes: thermodynamics, packing, welding, ridging/rafting.

Scene: the packed periodic box of ``bench_contacts.py`` (N Lloyd-relaxed
Voronoi floes of mean area 4 km², concentration ≈ 0.9, neighbours
overlapping slightly; uniform current, 10 m/s wind, paper friction, AB2),
settled for a few steps.

1. Per-call cost of each process at N = 1 000 and 10 000 floes: the
   process's ``floesim_process`` on a fresh copy of the settled state
   (processes mutate it), median of ``--repeats`` calls; beside it one
   contact evaluation (``collision.floesim_add_forces``) for scale.
   Settings: ``thermo=semtner`` (freezing, uniform), ``packing`` to target
   0.95 on a 10 × 10 grid with h = 0.5 m, ``welding`` ``when: always`` with
   the paper's P_heat, ``ridging`` with the paper's probabilities.
2. The mean step time of the 1 000-floe scene with all four processes at
   the paper's winter intervals (Table 3: thermo every step, welding every
   25, ridging every 10 (no interval in the paper), packing every 5 500 —
   never due in a short run, so its per-call cost / 5 500 is added as its
   amortized share) against the same scene with contacts alone; the two
   runs' steps are interleaved in chunks so that load changes hit both.

Timings on a shared machine are noisy (other jobs load the cores): compare
runs made under the same load; the load average is in the JSON.  Single thread.

    python benchmarks/bench_growth.py [--sizes 1000 10000] [--repeats 3] [--steps 200]

Prints a markdown table and writes benchmarks/results/growth.json.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import copy  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import RESULTS, machine_description, machine_line, write_json  # noqa: E402
from bench_contacts import packed_simulation  # noqa: E402

PROCESSES = {
    "thermo": ["thermo=semtner", "thermo.T_air=-20"],
    "packing": ["packing=default", "packing.target=0.95", "packing.h=0.5"],
    "welding": ["welding=default", "welding.when=always"],
    "ridging": ["ridging=default"],
}
WINTER = ["thermo=semtner", "thermo.every=1", "welding=default", "welding.every=25", "ridging=default",
          "ridging.every=10", "packing=default", "packing.every=5500"]


def per_call(n, repeats):
    extra = [o for opts in PROCESSES.values() for o in opts]
    sim = packed_simulation(n, extra=extra)
    for _ in range(3):
        sim.step()
    plugins = {p.key: p for p in sim.plugins}
    out = {"floes": n}
    state0 = sim.state
    times = []
    for _ in range(repeats):
        state = copy.deepcopy(state0)
        t0 = time.perf_counter()
        plugins["collision"].floesim_add_forces(state=state, clock=sim.clock)
        times.append(time.perf_counter() - t0)
    out["contacts_s"] = float(np.median(times))
    for key in PROCESSES:
        plugin = plugins[key]
        times, changed = [], []
        for r in range(repeats + 1):  # the first call compiles / warms caches
            state = copy.deepcopy(state0)
            if key in ("thermo", "packing"):
                plugin.last_time = sim.clock.time - 2.0 * 100
            t0 = time.perf_counter()
            plugin.floesim_process(state=state, clock=sim.clock)
            if r:
                times.append(time.perf_counter() - t0)
                changed.append(state.n - state0.n)
        out[f"{key}_s"] = float(np.median(times))
        out[f"{key}_floe_change"] = int(changed[-1])
    return out


def step_times(n, steps, variants, chunks=10):
    """Mean step time (s) of each scene variant, the variants' steps interleaved in
    ``chunks`` rounds so that a change of machine load hits them alike."""
    sims = [packed_simulation(n, extra=extra) for extra in variants]
    for sim in sims:
        for _ in range(3):
            sim.step()
    total = np.zeros(len(sims))
    per_chunk = max(1, steps // chunks)
    for _ in range(chunks):
        for k, sim in enumerate(sims):
            t0 = time.perf_counter()
            for _ in range(per_chunk):
                sim.step()
            total[k] += time.perf_counter() - t0
    return total / (per_chunk * chunks)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=200)
    args = ap.parse_args(argv)
    machine = machine_description()
    print(machine_line(machine))
    rows = [per_call(n, args.repeats) for n in args.sizes]
    print("\n| floes | contacts (1 call) | thermo | packing | welding | ridging |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['floes']} | {1e3 * r['contacts_s']:.1f} ms | {1e3 * r['thermo_s']:.2f} ms | "
              f"{1e3 * r['packing_s']:.0f} ms (+{r['packing_floe_change']} floes) | {1e3 * r['welding_s']:.1f} ms "
              f"({r['welding_floe_change']:+d}) | {1e3 * r['ridging_s']:.1f} ms ({r['ridging_floe_change']:+d}) |")
    base, full = step_times(1000, args.steps, [[], WINTER])
    packing_share = next(r["packing_s"] for r in rows if r["floes"] == min(args.sizes)) / 5500
    ratio = (full + packing_share) / base
    print(f"\n1000 floes, mean step: contacts alone {1e3 * base:.2f} ms; all processes at winter intervals "
          f"{1e3 * full:.2f} ms + packing amortized {1e3 * packing_share:.3f} ms -> ratio {ratio:.2f}")
    write_json(os.path.join(RESULTS, "growth.json"),
               {"per_call": rows, "step_1000": {"contacts_alone_s": base, "all_processes_s": full,
                                                "packing_amortized_s": packing_share, "ratio": ratio,
                                                "steps": args.steps}}, machine)


if __name__ == "__main__":
    main()
