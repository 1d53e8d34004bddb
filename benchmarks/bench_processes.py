"""Cost of the shape-changing processes (issue 8) and the simplification time-versus-error knob.

1. Step time of the packed 1 000-floe scene of ``bench_contacts.py`` (drag,
   contacts, AB2, periodic box) with contacts alone, and with fracture every
   100 steps (``run.dt`` 1 s for both; Mohr–Coulomb, weak ice ``sigma_c = 2e4`` Pa so floes do
   break), corner grinding every 10, simplification every 20 and small floes
   (``min_area`` 0.5 km²) on: mean step time over ``--steps`` steps each.
   Contacts alone are also timed on the final state of that run (same
   floes), since the processes leave more, smaller floes behind.
2. One fracture call splitting 100 floes of that scene (Voronoi pieces,
   state update), median of ``--repeats``.
3. Simplification of 400-vertex floes to ``max_vertices`` k: relative area
   change before the thickness fix, Hausdorff distance (m, shapely), and the
   overlap-kernel time per overlapping pair of such floes (the cost a
   simplified floe saves in every later contact step).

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
import shapely  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import RESULTS, call_times, machine_description, machine_line, write_json  # noqa: E402
from bench_contacts import packed_simulation  # noqa: E402

from floesim.overlap import overlap_regions, polygon_is_convex  # noqa: E402
from floesim.plugins.simplification import Simplification  # noqa: E402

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


def wavy(n, x0, radius=2000.0, rng=None):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = radius * (1 + 0.15 * np.cos(3 * t + rng.uniform(0, 6)) + 0.02 * rng.standard_normal(n))
    return np.column_stack((x0 + r * np.cos(t), r * np.sin(t)))


def simplification_table(bounds, n_floes=200, repeats=5):
    import floesim

    rng = np.random.default_rng(1)
    rows = []
    for k in (None, *bounds):
        state = floesim.FloeState(920.0)
        state.add([wavy(400, 6000.0 * i, rng=np.random.default_rng(i)) for i in range(n_floes)], 1.0)
        before = state.polygons()
        area0 = state.area.copy()
        err_area, err_h = 0.0, 0.0
        if k is not None:
            plug = Simplification(Simplification.Params(max_vertices=k, tolerance=1e9), key="simplification")
            plug.simplify(state, np.arange(state.n))
            after = state.polygons()
            err_area = float(np.max(np.abs(shapely.area(after) - area0) / area0))
            err_h = float(np.max(shapely.hausdorff_distance(before, after, densify=0.1)))
        # Overlap kernel on pairs (floe, a shifted and rotated copy): the per-contact cost.
        polys = state.polygons()
        shifted = [shapely.affinity.rotate(shapely.affinity.translate(p, 900.0, 400.0), 17.0) for p in polys]
        allp = polys + shifted
        rings = [np.asarray(p.exterior.coords)[:-1] for p in allp]
        px = np.concatenate([r[:, 0] for r in rings])
        py = np.concatenate([r[:, 1] for r in rings])
        off = np.concatenate([[0], np.cumsum([len(r) for r in rings])]).astype(np.int64)
        pi = np.arange(n_floes, dtype=np.int64)
        pj = pi + n_floes
        zeros = np.zeros(n_floes)
        convex = polygon_is_convex(px, py, off)
        times, _ = call_times(lambda: overlap_regions(px, py, off, pi, pj, zeros, zeros, is_convex=convex), repeats)
        rows.append({"max_vertices": k or 400, "vertices": int(np.diff(state.offsets).max()),
                     "max_rel_area_change": err_area, "max_hausdorff_m": err_h,
                     "overlap_us_per_pair": float(np.median(times)) / n_floes * 1e6})
    return rows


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
    table = simplification_table((100, 50, 30, 20, 12, 8))
    print("\n| max_vertices | max rel. area change (before h fix) | max Hausdorff (m, floes of r = 2 km) | "
          "overlap kernel (µs/pair) |\n|---|---|---|---|")
    for r in table:
        print(f"| {r['max_vertices']} | {r['max_rel_area_change']:.2e} | {r['max_hausdorff_m']:.1f} | "
              f"{r['overlap_us_per_pair']:.2f} |")
    write_json(os.path.join(RESULTS, "processes.json"),
               {"scene": scene, "fracture_call": call, "simplification": table}, machine)


if __name__ == "__main__":
    main()
