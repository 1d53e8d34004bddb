"""Per-step wall time of the drift-only pipeline (drag + AB2 + boundaries, no output).

Scenes: a periodic Voronoi field of 1 000 and 10 000 floes (the default
scene, concentration 0.7) in a square domain of side ``sqrt(N) * spacing``
(spacing 2.2 km, so floes are ~1-3 km across: equivalent diameters
1.1-3.0 km from the 5th to the 95th percentile), 10 m/s uniform wind, with

* ``uniform``: a uniform 0.1 m/s ocean (the drag plugin's one-pass
  ``_uniform_drag`` path: no field evaluation);
* ``gyres``:   the four-gyre ocean (non-uniform: the field at every
  quadrature point every step, evaluated inside the kernel with its trig
  expanded about each floe's centroid, ``floesim.model.forcing.field_fill``),

for ``drag.quadrature`` gauss and monte_carlo at ``drag.points`` (100).

The time of one step is split into drag (the drag plugin's
``floesim_add_forces``), integration (the AB2 plugin's ``floesim_integrate``)
and the rest (zeroing accumulators, boundaries, instability guard, hook
dispatch).  Drag is further split into its point-set kernel
(``_surface_drag``, which includes ``_uniform_drag`` and the in-kernel field
evaluation; ``_ocean_drag`` in older versions), world points
(``to_world``) and numpy field evaluation (the field's ``velocity``),
whichever the plugin calls: the last two are used only for fields without a
kernel form, so they are zero for both oceans here.  Plugin methods are
timed by wrapping the pluggy hook implementations, the helpers by wrapping
the module attributes the hook looks up (a perf_counter pair, ~0.1 us per
call).  Each case warms up (numba compile or cache load, point generation),
then runs ``--repeats`` blocks of ``--steps`` steps; the table gives the
median over blocks of the mean per-step time, and for drag + integration
also the fastest block.  A case whose block times spread by more than 25 %
is flagged noisy (something else competed for the core): rerun it.

Single thread: NUMBA_NUM_THREADS=1 (and the BLAS/OpenMP thread counts) are
set before numpy/numba are imported.  Run::

    python benchmarks/bench_drift.py                # full, ~1-2 min
    python benchmarks/bench_drift.py --quick        # fewer steps, 1 000 floes only

Prints a markdown table and writes benchmarks/results/drift.json.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import floesim  # noqa: E402
from floesim.plugins import drag as drag_module  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import (DRIFT_PIPELINE, RESULTS, machine_description, machine_line,  # noqa: E402
                     other_processes, write_json)

TARGET_MS = 20.0  # drag + integration, 10 000 floes, 100 points, one core
TARGET_FLOES = 10_000

OCEANS = {
    "uniform": ["ocean=uniform", "ocean.u=0.1", "ocean.v=0.0"],
    "gyres": ["ocean=gyres", "ocean.speed=0.1"],
}


# ----------------------------------------------------------------- timing
class Timers:
    """Accumulated seconds per label; ``wrap`` returns a timed callable."""

    def __init__(self):
        self.total = {}

    def wrap(self, label, fn):
        total = self.total
        total.setdefault(label, 0.0)
        clock = time.perf_counter

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                total[label] += clock() - t0

        timed.__wrapped__ = fn
        return timed

    def reset(self):
        for k in self.total:
            self.total[k] = 0.0

    def snapshot(self):
        return dict(self.total)


def wrap_hook(sim, hook_name, plugin_key, timers, label):
    """Time one plugin's implementation of one hook, as pluggy calls it."""
    hook = getattr(sim.pm.hook, hook_name)
    for impl in hook.get_hookimpls():
        if impl.plugin_name == plugin_key:
            impl.function = timers.wrap(label, impl.function)
            return
    raise RuntimeError(f"{plugin_key} has no {hook_name}")


# Helpers of plugins/drag/__init__.py timed inside the drag hook, when the module has them:
# the point-set kernel (with the field evaluation, for fields it evaluates itself)
# and the world-point transform (for fields evaluated in numpy at the points).
SUB_TIMED = {"_surface_drag": "drag_kernel", "to_world": "world_points"}


def scene_overrides(n, quadrature, points, ocean, spacing, dt):
    half = 0.5 * math.sqrt(n) * spacing
    return [*(f"{key}=none" for key in other_processes()),
            f"floes.count={n}", f"drag.quadrature={quadrature}", f"drag.points={points}",
            "atmos=uniform", "atmos.u=10.0", "atmos.v=0.0", *OCEANS[ocean],
            f"domain.x0={-half}", f"domain.x1={half}", f"domain.y0={-half}", f"domain.y1={half}",
            f"run.dt={dt}", "run.progress=false"]


def bench_case(n, quadrature, points, ocean, *, spacing, dt, warmup, steps, repeats):
    cfg = floesim.compose(scene_overrides(n, quadrature, points, ocean, spacing, dt))
    t0 = time.perf_counter()
    sim = floesim.Simulation(cfg, output=False)
    build_s = time.perf_counter() - t0
    keys = [p.key for p in sim.plugins]
    assert keys == list(DRIFT_PIPELINE), keys
    drag = sim.plugins[0]
    state = sim.state

    # One-time cost at a topology change: the body-frame point set.
    t0 = time.perf_counter()
    qx, _, _, qoff = drag._points(state)
    points_setup_ms = 1e3 * (time.perf_counter() - t0)
    t0 = time.perf_counter()
    drag._cache_version = None
    drag._points(state)
    points_setup_ms = min(points_setup_ms, 1e3 * (time.perf_counter() - t0))

    timers = Timers()
    wrap_hook(sim, "floesim_add_forces", "drag", timers, "drag")
    wrap_hook(sim, "floesim_integrate", "integrator", timers, "integrate")
    wrap_hook(sim, "floesim_constrain", "boundaries", timers, "boundaries")
    # Sub-timers inside the drag hook: module-level helpers are looked up at call time,
    # so wrapping the module attributes times them as the hook calls them.
    saved = {name: getattr(drag_module, name) for name in SUB_TIMED if hasattr(drag_module, name)}
    try:
        for name, fn in saved.items():
            setattr(drag_module, name, timers.wrap(SUB_TIMED[name], fn))
        if drag.ocean is not None:
            drag.ocean.velocity = timers.wrap("ocean_field", drag.ocean.velocity)
        if drag.atmos is not None:
            drag.atmos.velocity = timers.wrap("atmos_field", drag.atmos.velocity)
        step = timers.wrap("step", sim.step)

        for _ in range(warmup):
            step()
        blocks = []
        for _ in range(repeats):
            timers.reset()
            for _ in range(steps):
                step()
            blocks.append({k: 1e3 * v / steps for k, v in timers.snapshot().items()})
    finally:
        for name, fn in saved.items():
            setattr(drag_module, name, fn)

    med = {k: float(np.median([b[k] for b in blocks])) for k in blocks[0]}
    low = {k: float(np.min([b[k] for b in blocks])) for k in blocks[0]}
    rest = float(np.median([b["step"] - b["drag"] - b["integrate"] for b in blocks]))
    drag_other = float(np.median([b["drag"] - b.get("world_points", 0) - b.get("ocean_field", 0)
                                  - b.get("atmos_field", 0) - b.get("drag_kernel", 0) for b in blocks]))
    speed = np.hypot(state.u, state.v)
    eq_diam = 2 * np.sqrt(state.area / np.pi)
    drag_int = float(np.median([b["drag"] + b["integrate"] for b in blocks]))
    row = {
        "floes": int(state.n), "ocean": ocean, "quadrature": quadrature, "points": points,
        "points_total": int(qoff[-1]), "points_per_floe": float(qoff[-1]) / state.n,
        "vertices_per_floe": float(np.diff(state.offsets).mean()),
        "floe_diameter_m_p5_p50_p95": [float(v) for v in np.percentile(eq_diam, [5, 50, 95])],
        "domain_side_m": math.sqrt(n) * spacing,
        "build_s": build_s, "points_setup_ms": points_setup_ms,
        "step_ms": med["step"], "drag_ms": med["drag"], "integrate_ms": med["integrate"],
        "rest_ms": rest, "boundaries_ms": med["boundaries"],
        "drag_world_points_ms": med.get("world_points", 0.0), "drag_ocean_field_ms": med.get("ocean_field", 0.0),
        "drag_atmos_field_ms": med.get("atmos_field", 0.0), "drag_kernel_ms": med.get("drag_kernel", 0.0),
        "drag_other_ms": drag_other,
        "drag_plus_integrate_ms": drag_int,
        "step_ms_min": low["step"], "drag_ms_min": low["drag"],
        "drag_plus_integrate_ms_min": float(min(b["drag"] + b["integrate"] for b in blocks)),
        # Blocks spread by more than 25 %: something else competed for the core.
        "noisy": bool(max(b["step"] for b in blocks) > 1.25 * low["step"]),
        "blocks_ms": blocks,
        "mean_speed_m_s_at_end": float(speed.mean()), "model_time_s_at_end": sim.clock.time,
    }
    if state.n == TARGET_FLOES and points == 100:
        row["target_ms"] = TARGET_MS
        row["target_met"] = drag_int < TARGET_MS
    return row


# ------------------------------------------------------------------ report
def markdown(rows) -> str:
    head = ("| floes | ocean | quadrature | pts/floe | drag ms | ↳ kernel | ↳ world pts | ↳ numpy field | "
            "integrate ms | rest ms | step ms | drag+int ms (min) | points setup ms | < 20 ms? |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    # drag + integration: median over blocks, and in brackets the fastest block.
    for r in rows:
        met = "" if "target_met" not in r else ("yes" if r["target_met"] else "**no**")
        lines.append(
            f"| {r['floes']} | {r['ocean']} | {r['quadrature']} | {r['points_per_floe']:.0f} | {r['drag_ms']:.2f} | "
            f"{r['drag_kernel_ms']:.2f} | {r['drag_world_points_ms']:.2f} | {r['drag_ocean_field_ms']:.2f} | "
            f"{r['integrate_ms']:.3f} | {r['rest_ms']:.2f} | {r['step_ms']:.2f} | {r['drag_plus_integrate_ms']:.2f} "
            f"({r['drag_plus_integrate_ms_min']:.2f}) | "
            f"{r['points_setup_ms']:.1f} | {met} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--quadratures", nargs="+", default=["gauss", "monte_carlo"])
    ap.add_argument("--oceans", nargs="+", default=["uniform", "gyres"], choices=sorted(OCEANS))
    ap.add_argument("--points", type=int, default=100)
    ap.add_argument("--spacing", type=float, default=2200.0, help="domain side / sqrt(floes) (m)")
    ap.add_argument("--dt", type=float, default=10.0)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--steps", type=int, default=10, help="steps per timed block")
    ap.add_argument("--repeats", type=int, default=7, help="timed blocks (median reported)")
    ap.add_argument("--pin", type=int, default=None, help="pin the process to this CPU")
    ap.add_argument("--quick", action="store_true", help="1 000 floes, 3 blocks of 3 steps")
    ap.add_argument("--out", default=os.path.join(RESULTS, "drift.json"))
    args = ap.parse_args(argv)
    if args.quick:
        args.counts, args.steps, args.repeats = [1000], 3, 3
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})

    machine = machine_description()
    print("# floesim drift benchmark")
    print(machine_line(machine), flush=True)
    rows = []
    for n in args.counts:
        for ocean in args.oceans:
            for q in args.quadratures:
                row = bench_case(n, q, args.points, ocean, spacing=args.spacing, dt=args.dt,
                                 warmup=args.warmup, steps=args.steps, repeats=args.repeats)
                rows.append(row)
                print(f"  {n:>6} floes  {ocean:<8} {q:<12} step {row['step_ms']:7.2f} ms  "
                      f"drag {row['drag_ms']:7.2f} ms  integrate {row['integrate_ms']:6.3f} ms", flush=True)
    table = markdown(rows)
    print()
    print(table)
    for r in rows:
        if r["noisy"]:
            print(f"\nwarning: {r['floes']} floes {r['ocean']} {r['quadrature']}: block times "
                  f"{min(b['step'] for b in r['blocks_ms']):.2f}-{max(b['step'] for b in r['blocks_ms']):.2f} ms "
                  f"(median {r['step_ms']:.2f}); another process competed for the CPU, rerun for clean numbers")
    target_rows = [r for r in rows if "target_met" in r]
    if target_rows:
        print(f"\nTarget: drag + integration < {TARGET_MS:g} ms/step for {TARGET_FLOES} floes x {args.points} points:")
        for r in target_rows:
            print(f"  {r['ocean']:<8} {r['quadrature']:<12} {r['drag_plus_integrate_ms']:7.2f} ms  "
                  f"{'met' if r['target_met'] else 'NOT met'}")
    result = {
        "benchmark": "drift",
        "description": "per-step wall time of drag + ab2 + boundaries, no output; single thread",
        "settings": {"points": args.points, "spacing_m": args.spacing, "dt_s": args.dt, "warmup": args.warmup,
                     "steps_per_block": args.steps, "repeats": args.repeats, "concentration": 0.7,
                     "boundaries": "periodic (default scene)", "pipeline": list(DRIFT_PIPELINE),
                     "disabled_processes": other_processes(), "wind_m_s": 10.0, "uniform_ocean_m_s": 0.1,
                     "gyres_speed_m_s": 0.1, "statistic": "median over blocks of mean ms/step"},
        "target": {"floes": TARGET_FLOES, "points": 100, "drag_plus_integrate_ms": TARGET_MS,
                   "met": {f"{r['ocean']}/{r['quadrature']}": r["target_met"] for r in target_rows}},
        "rows": rows,
    }
    print()
    write_json(args.out, result, machine)
    return result


if __name__ == "__main__":
    main()
