"""Per-step cost of packed scenes with contacts (issue: contacts benchmark).

Scene: a periodic box of N Lloyd-relaxed Voronoi floes (mean area 4 km²,
thickness 1 m), 10 % of them removed at random and the rest enlarged by
0.5 % about their centroids, so the concentration is ≈ 0.9 and neighbouring
floes overlap slightly: contacts are active from the first step.  Drag on
(a uniform current, or the four-gyre field with ``--ocean gyres``; 10 m/s
wind; 100 Gauss points per floe), collision on (paper
friction), AB2, periodic boundaries; no output.

Per-step time is split into broad phase, narrow phase (overlap regions),
contact forces (the force kernel and its bookkeeping), drag, integration and
the rest of the step; candidate pairs and contact regions are counted; the
scaling exponent is fitted on the whole step; and the throughput of the
contact pipeline is compared with the raw overlap (clipping) kernel on the
same candidate pairs.  Single thread.

    python benchmarks/bench_contacts.py [--sizes 1000 4000 16000] [--steps 20]

Prints a markdown table and writes benchmarks/results/contacts_<ocean>.json.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402

import floesim  # noqa: E402
from floesim.broad_phase import candidate_pairs  # noqa: E402
from floesim.floe_field import voronoi_floes  # noqa: E402
from floesim.overlap import overlap_regions, polygon_is_convex  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import RESULTS, call_times, machine_description, machine_line, write_json  # noqa: E402


def packed_simulation(n, seed=0, ocean="uniform", extra=()):
    side = np.sqrt(n / 0.9 * 4e6)
    currents = ["ocean=gyres"] if ocean == "gyres" else ["ocean=uniform", "ocean.u=0.1", "ocean.v=-0.05"]
    cfg = floesim.compose([
        "floes.count=0", "domain.x0=0", f"domain.x1={side}", "domain.y0=0", f"domain.y1={side}",
        *currents, "atmos=westerly", "run.dt=2", f"run.seed={seed}", "grid=none", "stress_history=exponential",
        *extra,
    ])
    from floesim.domain import Domain

    domain = Domain.from_config(floesim.config.check_core(cfg).domain)
    rng = np.random.default_rng(seed)
    cells = voronoi_floes(int(round(n / 0.9)), 1.0, domain, rng, relax=2)
    keep = rng.permutation(len(cells))[:n]
    polys = []
    for k in keep:
        c = cells[k].mean(axis=0)
        polys.append((cells[k] - c) * 1.005 + c)
    state = floesim.FloeState(920.0)
    state.add(polys, 1.0)
    return floesim.Simulation(cfg, state=state, output=False)


def timed(fn, repeats):
    """Median seconds of ``repeats`` calls (no warm-up: the scene is settled first) and the last result."""
    times, out = call_times(fn, repeats, warmup=0)
    return float(np.median(times)), out


def measure(n, steps, ocean):
    sim = packed_simulation(n, ocean=ocean)
    state = sim.state
    plugins = {p.key: p for p in sim.plugins}
    drag, collision, integrator = plugins["drag"], plugins["collision"], plugins["integrator"]
    for _ in range(3):  # compile and settle
        sim.step()
    d = sim.domain
    box = (d.x0, d.x1, d.y0, d.y1)

    t_step, _ = timed(sim.step, steps)
    t_broad, pairs = timed(lambda: candidate_pairs(state.x, state.y, state.rmax, domain=box, periodic_x=True,
                                                   periodic_y=True), steps)
    px, py = state.world_vertices()
    convex = polygon_is_convex(state.vx, state.vy, state.offsets)
    t_narrow, regions = timed(lambda: overlap_regions(px, py, state.offsets, *pairs, is_convex=convex), steps)

    def forces_only():
        state.force_x[:] = 0
        state.force_y[:] = 0
        state.torque[:] = 0
        collision.floesim_add_forces(state=state, clock=sim.clock)

    t_collision, _ = timed(forces_only, steps)
    t_drag, _ = timed(lambda: drag.floesim_add_forces(state=state, clock=sim.clock), steps)
    saved = {k: getattr(state, k).copy() for k in ("x", "y", "alpha", "u", "v", "omega")}
    history = {k: v.copy() for k, v in state.fields.items()}
    t_integrate, _ = timed(lambda: integrator.floesim_integrate(state=state, clock=sim.clock), steps)
    for k, v in saved.items():
        getattr(state, k)[:] = v
    for k, v in history.items():
        state.fields[k][:] = v
    t_forces = max(t_collision - t_broad - t_narrow, 0.0)
    return {
        "floes": n,
        "ocean": ocean,
        "candidates": int(pairs[0].size),
        "regions": int(regions.n_regions),
        "step_ms": 1e3 * t_step,
        "broad_ms": 1e3 * t_broad,
        "narrow_ms": 1e3 * t_narrow,
        "contact_forces_ms": 1e3 * t_forces,
        "drag_ms": 1e3 * t_drag,
        "integrate_ms": 1e3 * t_integrate,
        "other_ms": 1e3 * max(t_step - t_collision - t_drag - t_integrate, 0.0),
        "raw_clip_pairs_per_s": pairs[0].size / t_narrow,
        "pipeline_pairs_per_s": pairs[0].size / t_collision,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 16000])
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--ocean", choices=["uniform", "gyres"], default="uniform",
                    help="uniform current (drag without field evaluation) or the four-gyre field")
    args = ap.parse_args()
    machine = machine_description()
    print(machine_line(machine), flush=True)
    rows = [measure(n, args.steps, args.ocean) for n in args.sizes]
    logn = np.log([r["floes"] for r in rows])
    exponent = float(np.polyfit(logn, np.log([r["step_ms"] for r in rows]), 1)[0]) if len(rows) > 1 else float("nan")
    cols = ["floes", "candidates", "regions", "step_ms", "broad_ms", "narrow_ms", "contact_forces_ms", "drag_ms",
            "integrate_ms", "other_ms", "raw_clip_pairs_per_s", "pipeline_pairs_per_s"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(f"{r[c]:.3g}" if isinstance(r[c], float) else str(r[c]) for c in cols) + " |")
    print(f"\nscaling exponent of the step time: {exponent:.2f}")
    targets = {"1000 floes < 4 ms": rows[0]["step_ms"] < 4 if rows[0]["floes"] == 1000 else None,
               "16000 floes < 80 ms": next((r["step_ms"] < 80 for r in rows if r["floes"] == 16000), None),
               "exponent <= 1.1": exponent <= 1.1}
    print("targets:", targets)
    write_json(os.path.join(RESULTS, f"contacts_{args.ocean}.json"),
               {"benchmark": "contacts", "ocean": args.ocean, "steps": args.steps, "rows": rows,
                "exponent": exponent, "targets": targets}, machine)


if __name__ == "__main__":
    main()
