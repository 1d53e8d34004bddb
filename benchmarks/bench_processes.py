"""Cost of the shape-changing processes (issue 8).

1. Step time of the packed 1 000-floe scene of ``bench_contacts.py`` (drag,
   contacts, AB2, periodic box) with contacts alone, and with fracture every
   100 steps (``run.dt`` 1 s for both; Mohr–Coulomb, weak ice ``sigma_c = 2e4`` Pa so floes do
   break), corner grinding every 10, simplification every 20 and small floes
   (``min_area`` 0.5 km²) on: mean step time over ``--steps`` steps each.
   Contacts alone are also timed on the final state of that run (same
   floes), since the processes leave more, smaller floes behind.
2. One fracture call splitting 100 floes of that scene (Voronoi pieces,
   state update), median of ``--repeats``.

Simplification's error against the overlap cost it saves is ``bench_simplification.py``.

Single thread.  Timings on a shared machine are noisy: re-run on a quiet one.

    python benchmarks/bench_processes.py [--steps 300] [--repeats 5]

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


PROCESSES = ["fracture=default", "fracture.every=100", "fracture.criterion=mohr_coulomb", "fracture.sigma_c=2e4",
             "corner_grinding=default", "corner_grinding.every=10",
             "simplification=default", "simplification.every=20",
             "small_floes=default", "small_floes.min_area=5e5", "small_floes.advect=none"]


def mean_step(sim, steps):
    for _ in range(3):
        sim.step()
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    return (time.perf_counter() - t0) / steps


STEP = ["run.dt=1"]  # within the contact-stable bound of fresh fracture pieces


def scene_costs(n, steps):
    base = packed_simulation(n, extra=STEP)
    t_base = mean_step(base, steps)
    full = packed_simulation(n, extra=[*STEP, *PROCESSES])
    t_full = mean_step(full, steps)
    plugins = {p.key: p for p in full.plugins}
    # Contacts alone on the final state of the full run: the same floes, no shape-changing process.
    import floesim

    same = floesim.Simulation(base.config, state=pickle.loads(pickle.dumps(full.state)), output=False)
    t_same = mean_step(same, steps // 3)
    return {"floes": n, "steps": steps, "contacts_only_s": t_base, "all_processes_s": t_full,
            "rise": t_full / t_base - 1.0, "floes_at_end": full.state.n,
            "contacts_only_final_state_s": t_same,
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
        t0 = time.perf_counter()
        frac.split(state, rows, 0.0)
        return time.perf_counter() - t0

    call()
    times = np.array([call() for _ in range(repeats)])
    return {"floes_split": n_split, "median_s": float(np.median(times)), "min_s": float(times.min())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--floes", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    machine = machine_description()
    print(machine_line(machine))
    scene = scene_costs(args.floes, args.steps)
    print(f"\n| floes | contacts only (ms/step) | + fracture/grinding/simplification/small floes (ms/step) | rise |"
          f"\n|---|---|---|---|\n| {scene['floes']} | {1e3 * scene['contacts_only_s']:.2f} | "
          f"{1e3 * scene['all_processes_s']:.2f} | {100 * scene['rise']:+.0f} % |")
    print(f"contacts alone on the {scene['floes_at_end']} floes of the final state: "
          f"{1e3 * scene['contacts_only_final_state_s']:.2f} ms/step")
    print(f"(over {scene['steps']} steps: {scene['fractured']} floes fractured, {scene['corners_broken']} corners "
          f"broken, {scene['simplified']} simplifications, {scene['dissolved']} floes dissolved, "
          f"{scene['floes_at_end']} floes at the end)")
    call = fracture_call(100, args.repeats)
    print(f"\nfracture call splitting 100 floes: {1e3 * call['median_s']:.1f} ms (median), "
          f"{1e3 * call['min_s']:.1f} ms (min)")
    write_json(os.path.join(RESULTS, "processes.json"),
               {"scene": scene, "fracture_call": call}, machine)


if __name__ == "__main__":
    main()
