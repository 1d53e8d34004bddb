"""Cost of the shape-changing processes (issue 8).

1. Step time of the packed 1 000-floe scene of ``bench_contacts.py`` (drag,
   contacts, AB2, periodic box; ``run.dt`` 1 s) with contacts alone, and
   with fracture every 100 steps (Mohr–Coulomb, weak ice ``sigma_c = 2e4``
   Pa so floes do break), corner grinding every 10, simplification every 20
   and small floes (``min_area`` 0.5 km²) on.  The two runs' steps are
   interleaved in ``--chunks`` chunks (``_step_timing``) so that load changes
   hit both; per chunk, process CPU time and wall time per step are taken and
   the medians over chunks reported.  The step time of the run with processes
   is split in two:

   * **process overhead**: the time inside the four processes' hooks
     (their process phase, and corner grinding's contact copy in the force
     phase), per step, against contacts alone;
   * **changed scene**: fracture leaves more, smaller floes, which cost the
     other plugins (contacts, drag) more — physics, not overhead.  Measured
     as contacts alone on a copy of the final state, interleaved with
     contacts alone on the initial scene.
2. One fracture call splitting 100 floes of that scene (Voronoi pieces,
   state update), median of ``--repeats`` (wall and CPU).

Simplification's error against the overlap cost it saves is ``bench_simplification.py``.

Single thread.  Timings on a shared machine are noisy: re-run on a quiet one.

    python benchmarks/bench_processes.py [--steps 1000] [--chunks 10] [--repeats 7]

Prints markdown tables and writes benchmarks/results/processes.json.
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
from _common import RESULTS, machine_description, machine_line, write_json  # noqa: E402
from bench_contacts import packed_simulation  # noqa: E402
from _step_timing import changed_scene_cost, interleaved_steps, summary, time_hooks  # noqa: E402


PROCESSES = ["fracture=default", "fracture.every=100", "fracture.criterion=mohr_coulomb", "fracture.sigma_c=2e4",
             "corner_grinding=default", "corner_grinding.every=10",
             "simplification=default", "simplification.every=20",
             "small_floes=default", "small_floes.min_area=5e5", "small_floes.advect=none"]


STEP = ["run.dt=1"]  # within the contact-stable bound of fresh fracture pieces


KEYS = ["fracture", "corner_grinding", "simplification", "small_floes"]


def scene_costs(n, steps, chunks):
    sims = [packed_simulation(n, extra=STEP), packed_simulation(n, extra=[*STEP, *PROCESSES])]
    for sim in sims:
        for _ in range(3):
            sim.step()
    hooks = [None, time_hooks(sims[1], KEYS)]
    per_chunk = max(1, steps // chunks)
    base, full = interleaved_steps(sims, chunks, per_chunk, hooks)
    plugins = {p.key: p for p in sims[1].plugins}
    scene = changed_scene_cost(sims[0], sims[1], max(3, chunks // 2), per_chunk)
    return {"floes": n, "steps": per_chunk * chunks, "chunks": chunks,
            "contacts_only_cpu_s": summary(base["cpu"]), "contacts_only_wall_s": summary(base["wall"]),
            "all_processes_cpu_s": summary(full["cpu"]), "all_processes_wall_s": summary(full["wall"]),
            "rise_cpu": summary(full["cpu"] / base["cpu"] - 1.0), "rise_wall": summary(full["wall"] / base["wall"] - 1.0),
            "process_overhead_cpu_s": summary(full["hook_cpu"]),
            "process_overhead_cpu": summary(full["hook_cpu"] / base["cpu"]),
            "process_overhead_wall": summary(full["hook_wall"] / base["wall"]),
            "per_process_cpu_s": {k: float(np.mean(v)) for k, v in full["per_hook"].items()},
            "changed_scene": scene, "floes_at_end": sims[1].state.n,
            "fractured": plugins["fracture"].count, "corners_broken": plugins["corner_grinding"].count,
            "simplified": plugins["simplification"].count, "dissolved": plugins["small_floes"].count}


def fracture_call(n_split, repeats):
    sim = packed_simulation(1000, extra=PROCESSES)
    sim.step()
    frac = next(p for p in sim.plugins if p.key == "fracture")
    frozen = pickle.dumps(sim.state)
    rows = np.arange(n_split)

    def call():
        state = pickle.loads(frozen)
        t0, c0 = time.perf_counter(), time.process_time()
        frac.split(state, rows, 0.0)
        return time.perf_counter() - t0, time.process_time() - c0

    call()
    times = np.array([call() for _ in range(repeats)])
    return {"floes_split": n_split, "median_s": float(np.median(times[:, 0])), "min_s": float(times[:, 0].min()),
            "median_cpu_s": float(np.median(times[:, 1]))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--floes", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--chunks", type=int, default=10)  # 100-step chunks: every process due alike in each
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    machine = machine_description()
    print(machine_line(machine))
    sc = scene_costs(args.floes, args.steps, args.chunks)
    ch = sc["changed_scene"]
    ms = lambda d: f"{1e3 * d['median']:.2f}"  # noqa: E731
    pct = lambda d: f"{100 * d['median']:+.0f} %"  # noqa: E731
    print(f"\nmedians over {sc['chunks']} interleaved chunks of {sc['steps'] // sc['chunks']} steps, CPU (wall)\n"
          f"| floes | contacts only (ms/step) | with the processes (ms/step) | rise | inside the process hooks "
          f"(ms/step) | process overhead | contacts alone on the final state | changed scene |\n"
          f"|---|---|---|---|---|---|---|---|\n"
          f"| {sc['floes']} | {ms(sc['contacts_only_cpu_s'])} ({ms(sc['contacts_only_wall_s'])}) | "
          f"{ms(sc['all_processes_cpu_s'])} ({ms(sc['all_processes_wall_s'])}) | {pct(sc['rise_cpu'])} "
          f"({pct(sc['rise_wall'])}) | {ms(sc['process_overhead_cpu_s'])} | {pct(sc['process_overhead_cpu'])} "
          f"({pct(sc['process_overhead_wall'])}) | {ms(ch['final_state_cpu_s'])} ms, {ch['floes']} floes | "
          f"{100 * (ch['ratio_cpu']['median'] - 1):+.0f} % ({100 * (ch['ratio_wall']['median'] - 1):+.0f} %) |")
    print("per process (CPU ms/step, mean): " + ", ".join(f"{k} {1e3 * v:.3f}" for k, v in sc["per_process_cpu_s"].items()))
    print(f"(over {sc['steps']} steps: {sc['fractured']} floes fractured, {sc['corners_broken']} corners "
          f"broken, {sc['simplified']} simplifications, {sc['dissolved']} floes dissolved, "
          f"{sc['floes_at_end']} floes at the end)")
    call = fracture_call(100, args.repeats)
    print(f"\nfracture call splitting 100 floes: {1e3 * call['median_s']:.1f} ms (median wall), "
          f"{1e3 * call['min_s']:.1f} ms (min), {1e3 * call['median_cpu_s']:.1f} ms (median CPU)")
    write_json(os.path.join(RESULTS, "processes.json"),
               {"scene": sc, "fracture_call": call}, machine)


if __name__ == "__main__":
    main()
