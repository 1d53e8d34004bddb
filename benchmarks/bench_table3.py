"""Cost of all of Table 3's processes against contacts alone, on the winter scene at 1 000 floes.

Two runs of ``floesim scene=winter floes.count=1000`` (the winter experiment's configuration
and intervals in simulated time: fracture every 750 s, corner grinding and ridging/rafting
every 100 s, welding every 250 s, simplification every 200 s, thermodynamics and small floes
every step, packing every 55 000 s; ``run.dt=10``, velocity Verlet, ``run.substeps=auto``),
built as the command line builds them, no output:

* **all processes**: the scene as shipped;
* **contacts alone**: the same with every process group of Table 3 set to ``none``
  (drag, collision, integration, boundaries, stress history and the grid remain).

Their steps are interleaved in ``--chunks`` chunks of ``--chunk`` steps (150 steps = 1 500 s:
two fracture calls, 15 of corner grinding and of ridging, 6 of welding, 7 of simplification per
chunk), after ``--warmup`` untimed steps of each (compilation).  Packing falls due once in 5 500
steps, so it is timed apart: ``--repeats`` calls on a copy of the final state, the median
divided by its interval in steps is its share per step.  Reported, per step and as the median
over chunks of the per-chunk ratio (process CPU time, which another job's load inflates less
than wall time; wall in brackets):

* **ratio**: the step with all processes over contacts alone — the figure of the target
  (≤ ×1.3), packing's share added;
* **inside the process hooks**: the processes' own work (hook time of every Table 3 plugin),
  per process, against contacts alone;
* the rest of the difference is the changed scene (more, smaller floes after fracture;
  thicker ice after growth) costing the contact step more.

    python benchmarks/bench_table3.py [--floes 1000] [--chunk 150] [--chunks 6] [--warmup 20] [--repeats 5]

One thread (``NUMBA_NUM_THREADS=1``).  Prints markdown tables and writes
benchmarks/results/table3.json.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import pickle  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import floesim  # noqa: E402
from _common import RESULTS, machine_description, machine_line, write_json  # noqa: E402
from _step_timing import interleaved_steps, summary, time_hooks  # noqa: E402

TABLE3 = ["fracture", "corner_grinding", "welding", "ridging", "thermo", "packing", "simplification", "small_floes"]


def simulations(floes: int):
    scene = ["scene=winter", f"floes.count={floes}"]
    full = floesim.Simulation(floesim.compose(scene), output=False)
    base = floesim.Simulation(floesim.compose([*scene, *(f"{k}=none" for k in TABLE3)]), output=False)
    return base, full


def packing_call(sim, repeats: int):
    """Median CPU and wall seconds of one packing call on copies of ``sim``'s state, and its interval in steps."""
    packing = next(p for p in sim.plugins if p.key == "packing")
    frozen = pickle.dumps(sim.state)
    times = []
    for _ in range(repeats + 1):
        state = pickle.loads(frozen)
        w, c = time.perf_counter(), time.process_time()
        packing.floesim_process(state=state, clock=sim.clock)
        times.append((time.process_time() - c, time.perf_counter() - w))
    cpu, wall = np.median(np.array(times[1:]), axis=0)
    every = sim.schedules["packing"]
    steps = getattr(every, "n", None) or round(float(every.seconds) / sim.clock.dt)
    return {"cpu_s": float(cpu), "wall_s": float(wall), "every_steps": int(steps)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--floes", type=int, default=1000)
    ap.add_argument("--chunk", type=int, default=150)
    ap.add_argument("--chunks", type=int, default=6)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    machine = machine_description()
    base, full = simulations(args.floes)
    for sim in (base, full):
        sim.run(args.warmup, progress=False)
    hooks = time_hooks(full, TABLE3)
    b, f = interleaved_steps([base, full], args.chunks, args.chunk, [None, hooks])
    pack = packing_call(full, args.repeats)
    pack_cpu, pack_wall = pack["cpu_s"] / pack["every_steps"], pack["wall_s"] / pack["every_steps"]
    ratio_cpu = summary((f["cpu"] + pack_cpu) / b["cpu"])
    ratio_wall = summary((f["wall"] + pack_wall) / b["wall"])
    overhead_cpu = summary((f["hook_cpu"] + pack_cpu) / b["cpu"])
    per_process = {k: float(np.median(v / b["cpu"])) for k, v in f["per_hook"].items()}
    per_process["packing"] = float(np.median(pack_cpu / b["cpu"]))
    counts = {p.key: getattr(p, "count", None) for p in full.plugins if p.key in TABLE3}
    evals = {"contacts_alone": base.substeps.total / max(base.substeps.steps, 1),
             "all_processes": full.substeps.total / max(full.substeps.steps, 1)}
    ms = lambda d: f"{1e3 * d['median']:.2f}"  # noqa: E731
    print(machine_line(machine))
    print(f"\nwinter scene, {args.floes} floes; medians over {args.chunks} interleaved chunks of {args.chunk} steps "
          f"(CPU, wall in brackets)\n"
          "| contacts alone ms/step | all processes ms/step | ratio | inside the process hooks | "
          "floes at the end | force evaluations/step (alone, all) |\n|---|---|---|---|---|---|\n"
          f"| {ms(summary(b['cpu']))} ({ms(summary(b['wall']))}) | {ms(summary(f['cpu']))} ({ms(summary(f['wall']))}) "
          f"| ×{ratio_cpu['median']:.2f} (×{ratio_wall['median']:.2f}) | ×{1 + overhead_cpu['median']:.2f} | "
          f"{base.state.n}, {full.state.n} | {evals['contacts_alone']:.2f}, {evals['all_processes']:.2f} |")
    print("per process, CPU share of the contacts-alone step: "
          + ", ".join(f"{k} {100 * v:.1f} %" for k, v in per_process.items()))
    print(f"packing: {1e3 * pack['cpu_s']:.1f} ms per call, every {pack['every_steps']} steps")
    print(f"target all of Table 3 <= x1.3 contacts alone: {'met' if ratio_cpu['median'] <= 1.3 else 'NOT met'}")
    write_json(os.path.join(RESULTS, "table3.json"),
               {"benchmark": "table3", "floes": args.floes, "chunk": args.chunk, "chunks": args.chunks,
                "contacts_alone_cpu_s": summary(b["cpu"]), "contacts_alone_wall_s": summary(b["wall"]),
                "all_processes_cpu_s": summary(f["cpu"]), "all_processes_wall_s": summary(f["wall"]),
                "ratio_cpu": ratio_cpu, "ratio_wall": ratio_wall, "process_hooks_over_contacts_cpu": overhead_cpu,
                "per_process_share_cpu": per_process, "packing_call": pack,
                "gc_cpu_s_per_step": float(np.mean(f["gc_cpu"])),
                "floes_at_end": {"contacts_alone": base.state.n, "all_processes": full.state.n},
                "force_evaluations_per_step": evals, "process_counts": counts,
                "target_met": ratio_cpu["median"] <= 1.3}, machine)


if __name__ == "__main__":
    main()
