"""Per-step wall time of the drift-only pipeline (drag + AB2 + boundaries, no output).

Scenes: a periodic Voronoi field of 1 000 and 10 000 floes (the default
scene, concentration 0.7) in a square domain of side ``sqrt(N) * spacing``
(spacing 2.2 km, so floes are ~1-3 km across: equivalent diameters
1.1-3.0 km from the 5th to the 95th percentile), 10 m/s uniform wind, with

* ``uniform``: a uniform 0.1 m/s ocean (quadrature points, no world points);
* ``gyres``:   the four-gyre ocean (non-uniform: world points and a field
  evaluation at every quadrature point every step),

for ``drag.quadrature`` gauss and monte_carlo at ``drag.points`` (100).

The time of one step is split into drag (the drag plugin's
``floesim_add_forces``), integration (the AB2 plugin's ``floesim_integrate``)
and the rest (zeroing accumulators, boundaries, instability guard, hook
dispatch).  Drag is further split into its point-set kernel (``_surface_drag``,
which evaluates the fields that have a kernel form itself; ``_ocean_drag`` in
older versions), world points (``_world_points``) and numpy field evaluation
(the field's ``velocity``, for fields without a kernel form), whichever the
plugin calls.  Plugin methods are timed by wrapping the pluggy hook
implementations, the helpers by wrapping the module attributes the hook looks
up (a perf_counter pair, ~0.1 us per call).  Each case warms up (numba compile or cache load, point
generation), then runs ``--repeats`` blocks of ``--steps`` steps; the table
gives the median over blocks of the mean per-step time.

With ``--experiments`` (default on) the 10 000-floe gyre case also times
alternative drag kernels compiled here (plugins/drag.py is not changed), to
show what a change to the plugin would buy.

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
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

import floesim  # noqa: E402
from floesim.plugins import drag as drag_module  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
TARGET_MS = 20.0  # drag + integration, 10 000 floes, 100 points, one core
TARGET_FLOES = 10_000

OCEANS = {
    "uniform": ["ocean=uniform", "ocean.u=0.1", "ocean.v=0.0"],
    "gyres": ["ocean=gyres", "ocean.speed=0.1"],
}


# ----------------------------------------------------------------- machine
def machine_description() -> dict:
    cpu = ""
    flags = []
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name") and not cpu:
                    cpu = line.split(":", 1)[1].strip()
                elif line.startswith("flags") and not flags:
                    have = set(line.split(":", 1)[1].split())
                    flags = [f for f in ("sse4_2", "avx", "avx2", "fma", "avx512f") if f in have]
    except OSError:
        pass
    cpu = cpu or platform.processor() or platform.machine()
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = None
    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return {
        "cpu_model": cpu, "cpu_flags": flags, "logical_cores": os.cpu_count(), "usable_cores": affinity,
        "python": platform.python_version(), "implementation": platform.python_implementation(),
        "numpy": np.__version__, "numba": numba.__version__, "llvmlite": _version("llvmlite"),
        "floesim": floesim.__version__, "platform": platform.platform(),
        "numba_num_threads": numba.config.NUMBA_NUM_THREADS, "numba_svml": bool(numba.config.USING_SVML),
        "loadavg_at_start": load, "git": _git_state(),
    }


def _git_state():
    """HEAD of the repo and whether the code (core/, plugins/, conf/) differs from it."""
    import subprocess

    root = os.path.dirname(HERE)
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "core", "plugins", "conf"], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.split("\n")
        return {"head": head or None, "modified_code": [line[3:] for line in dirty if line.strip()]}
    except (OSError, subprocess.SubprocessError):
        return None


def _version(name):
    try:
        from importlib.metadata import version

        return version(name)
    except Exception:
        return None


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


DRIFT_PIPELINE = ("drag", "integrator", "boundaries")


def other_processes() -> list[str]:
    """Processes of the default pipeline beyond drift (e.g. collision); the benchmark sets them to none."""
    return [key for key in floesim.compose([]).pipeline if key not in DRIFT_PIPELINE]


# Helpers of plugins/drag.py timed inside the drag hook, when the module has them:
# the point-set kernel (with the field evaluation, for fields it evaluates itself)
# and the world-point transform (for fields evaluated in numpy at the points).
SUB_TIMED = {"_surface_drag": "drag_kernel", "_ocean_drag": "drag_kernel", "_world_points": "world_points"}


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
    return row, sim


# ------------------------------------------------------- kernel experiments
def _fused_gyres_source():
    """World points + gyre velocity + quadratic drag in one pass (no temporaries)."""

    def fused(qx, qy, qw, qoffsets, x, y, alpha, u, v, omega, x0, y0, width, height, speed,
              coefficient, cos_turn, sin_turn, force_x, force_y, torque):
        kx = 2.0 * math.pi / width
        ky = 2.0 * math.pi / height
        psi0 = speed * height / (2.0 * math.pi)
        ax = psi0 * ky
        ay = psi0 * kx
        for i in range(u.shape[0]):
            c = math.cos(alpha[i])
            s = math.sin(alpha[i])
            fx = 0.0
            fy = 0.0
            t = 0.0
            for k in range(qoffsets[i], qoffsets[i + 1]):
                rx = c * qx[k] - s * qy[k]
                ry = s * qx[k] + c * qy[k]
                xi = kx * (x[i] + rx - x0)
                eta = ky * (y[i] + ry - y0)
                du = -ax * math.sin(xi) * math.cos(eta) - (u[i] - omega[i] * ry)
                dv = ay * math.cos(xi) * math.sin(eta) - (v[i] + omega[i] * rx)
                sp = coefficient * math.sqrt(du * du + dv * dv)
                tx = sp * (cos_turn * du - sin_turn * dv)
                ty = sp * (sin_turn * du + cos_turn * dv)
                w = qw[k]
                fx += w * tx
                fy += w * ty
                t += w * (rx * ty - ry * tx)
            force_x[i] += fx
            force_y[i] += fy
            torque[i] += t

    return fused


def _series_gyres_source():
    """As :func:`_fused_gyres_source`, but with 4 libm calls per floe instead of 4 per point.

    The gyre phase at a point is the centroid's plus ``d = 2 pi r / L`` with
    ``|d| <= 2 pi rmax / L`` (< 0.1 for km floes in 100 km gyres), so
    ``sin(a + d) = sin a cos d + cos a sin d`` with ``sin d``, ``cos d`` from
    their Taylor series to ``d**9``/``d**10`` (truncation < 1e-15 for
    ``|d| < 0.1``; a plugin would fall back to libm for larger ``|d|``).
    """

    def series(qx, qy, qw, qoffsets, x, y, alpha, u, v, omega, x0, y0, width, height, speed,
               coefficient, cos_turn, sin_turn, force_x, force_y, torque):
        kx = 2.0 * math.pi / width
        ky = 2.0 * math.pi / height
        psi0 = speed * height / (2.0 * math.pi)
        ax = psi0 * ky
        ay = psi0 * kx
        for i in range(u.shape[0]):
            c = math.cos(alpha[i])
            s = math.sin(alpha[i])
            xi0 = kx * (x[i] - x0)
            eta0 = ky * (y[i] - y0)
            sx0 = math.sin(xi0)
            cx0 = math.cos(xi0)
            sy0 = math.sin(eta0)
            cy0 = math.cos(eta0)
            ui = u[i]
            vi = v[i]
            om = omega[i]
            fx = 0.0
            fy = 0.0
            t = 0.0
            for k in range(qoffsets[i], qoffsets[i + 1]):
                rx = c * qx[k] - s * qy[k]
                ry = s * qx[k] + c * qy[k]
                d = kx * rx
                d2 = d * d
                e = ky * ry
                e2 = e * e
                sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0))))
                cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (1.0 - d2 / 90.0))))
                se = e * (1.0 - e2 / 6.0 * (1.0 - e2 / 20.0 * (1.0 - e2 / 42.0 * (1.0 - e2 / 72.0))))
                ce = 1.0 - e2 / 2.0 * (1.0 - e2 / 12.0 * (1.0 - e2 / 30.0 * (1.0 - e2 / 56.0 * (1.0 - e2 / 90.0))))
                sx = sx0 * cd + cx0 * sd
                cx = cx0 * cd - sx0 * sd
                sy = sy0 * ce + cy0 * se
                cy = cy0 * ce - sy0 * se
                du = -ax * sx * cy - (ui - om * ry)
                dv = ay * cx * sy - (vi + om * rx)
                sp = coefficient * math.sqrt(du * du + dv * dv)
                tx = sp * (cos_turn * du - sin_turn * dv)
                ty = sp * (sin_turn * du + cos_turn * dv)
                w = qw[k]
                fx += w * tx
                fy += w * ty
                t += w * (rx * ty - ry * tx)
            force_x[i] += fx
            force_y[i] += fy
            torque[i] += t

    return series


def kernel_experiments(sim, repeats=15):
    """Time the plugin's gyre drag path against alternatives on the same state.

    Only the ocean term (wind off).  ``plugin_*`` rows call the plugin's
    ``floesim_add_forces``; ``*_fastmath`` rows swap its kernel for a copy
    compiled with ``fastmath=True``; ``prototype_*`` rows are self-contained
    kernels of this file (world points + gyres + drag in one pass).
    """
    from floesim.plugins.forcing_fields import UniformField

    drag, state, clock = sim.plugins[0], sim.state, sim.clock
    p = drag.params
    ocean = drag.ocean
    qx, qy, qw, qoff = drag._points(state)
    coef = p.ocean_density * p.ocean_drag_coefficient

    def med(fn):
        fn()
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        return 1e3 * float(np.median(ts))

    def zeros():
        return np.zeros(state.n), np.zeros(state.n), np.zeros(state.n)

    def plugin_forces():
        state.force_x[:] = 0.0
        state.force_y[:] = 0.0
        state.torque[:] = 0.0
        drag.floesim_add_forces(state=state, clock=clock)
        return state.force_x.copy(), state.force_y.copy(), state.torque.copy()

    def rel_diff(out, ref):
        scale = max(np.abs(ref[0]).max(), np.abs(ref[1]).max())
        return {"max_rel_diff_force": float(max(np.abs(out[0] - ref[0]).max(), np.abs(out[1] - ref[1]).max()) / scale),
                "max_rel_diff_torque": float(np.abs(out[2] - ref[2]).max() / np.abs(ref[2]).max())}

    kernel_name = next((n for n in ("_surface_drag", "_ocean_drag") if hasattr(drag_module, n)), None)
    res = {"case": f"{state.n} floes, gyres ocean, {p.quadrature}, points={p.points} ({qx.size} points), wind off",
           "plugin_kernel": kernel_name}
    atmos, drag.atmos = drag.atmos, None
    try:
        for label, field in (("gyres", ocean), ("uniform", UniformField(0.1, 0.0))):
            drag.ocean = field
            ref = plugin_forces()
            res[f"plugin_{label}_ms"] = med(lambda: drag.floesim_add_forces(state=state, clock=clock))
            if kernel_name is not None:
                strict = getattr(drag_module, kernel_name)
                setattr(drag_module, kernel_name, numba.njit(fastmath=True)(strict.py_func))
                try:
                    res[f"plugin_{label}_fastmath_check"] = rel_diff(plugin_forces(), ref)
                    res[f"plugin_{label}_fastmath_ms"] = med(lambda: drag.floesim_add_forces(state=state, clock=clock))
                finally:
                    setattr(drag_module, kernel_name, strict)
            if label == "gyres":
                gyres_ref = ref
    finally:
        drag.ocean, drag.atmos = ocean, atmos

    args = (qx, qy, qw, qoff, state.x, state.y, state.alpha, state.u, state.v, state.omega,
            ocean.x0, ocean.y0, ocean.x1 - ocean.x0, ocean.y1 - ocean.y0, ocean.speed,
            coef, drag.cos_turn, drag.sin_turn)
    for name, fn in (("prototype_fused", numba.njit(_fused_gyres_source())),
                     ("prototype_fused_fastmath", numba.njit(fastmath=True)(_fused_gyres_source())),
                     ("prototype_series_fastmath", numba.njit(fastmath=True)(_series_gyres_source()))):
        out = zeros()
        fn(*args, *out)
        res[f"{name}_check"] = rel_diff(out, gyres_ref)
        res[f"{name}_ms"] = med(lambda: fn(*args, *zeros()))
    # For scale: one numpy sin over the gyre phases of all points (the field takes four libm calls a point).
    ca, sa = np.repeat(np.cos(state.alpha), np.diff(qoff)), np.repeat(np.sin(state.alpha), np.diff(qoff))
    wx = np.repeat(state.x, np.diff(qoff)) + ca * qx - sa * qy
    phase = 2 * np.pi * (wx - ocean.x0) / (ocean.x1 - ocean.x0)
    res["numpy_sin_all_points_ms"] = med(lambda: np.sin(phase))
    res["max_phase_step_rad"] = float(2 * np.pi * state.rmax.max() / min(ocean.x1 - ocean.x0, ocean.y1 - ocean.y0))
    res["ns_per_point"] = {k[:-3]: 1e6 * v / qx.size for k, v in res.items() if k.endswith("_ms")}
    return res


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
    ap.add_argument("--no-experiments", dest="experiments", action="store_false")
    ap.add_argument("--pin", type=int, default=None, help="pin the process to this CPU")
    ap.add_argument("--quick", action="store_true", help="1 000 floes, 3 blocks of 3 steps, no experiments")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "drift.json"))
    args = ap.parse_args(argv)
    if args.quick:
        args.counts, args.steps, args.repeats, args.experiments = [1000], 3, 3, False
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})

    machine = machine_description()
    print(f"# floesim drift benchmark — {machine['cpu_model']}, {machine['logical_cores']} cores, "
          f"python {machine['python']}, numpy {machine['numpy']}, numba {machine['numba']}, "
          f"NUMBA_NUM_THREADS={machine['numba_num_threads']}", flush=True)
    rows, experiments = [], None
    for n in args.counts:
        for ocean in args.oceans:
            for q in args.quadratures:
                row, sim = bench_case(n, q, args.points, ocean, spacing=args.spacing, dt=args.dt,
                                      warmup=args.warmup, steps=args.steps, repeats=args.repeats)
                rows.append(row)
                print(f"  {n:>6} floes  {ocean:<8} {q:<12} step {row['step_ms']:7.2f} ms  "
                      f"drag {row['drag_ms']:7.2f} ms  integrate {row['integrate_ms']:6.3f} ms", flush=True)
                if (args.experiments and ocean == "gyres" and q == "gauss" and n == max(args.counts)):
                    experiments = kernel_experiments(sim)
                del sim
    machine["loadavg_at_end"] = os.getloadavg()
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
    if experiments:
        e = experiments
        print(f"\nDrag kernel experiments ({e['case']}; plugin kernel {e['plugin_kernel']}):")
        for k, v in e.items():
            if k.endswith("_ms"):
                print(f"  {k:<40} {v:8.2f} ms  ({e['ns_per_point'][k[:-3]]:.1f} ns/point)")
        for k, v in e.items():
            if k.endswith("_check"):
                print(f"  {k[:-6]} vs plugin: max rel diff force {v['max_rel_diff_force']:.1e}, "
                      f"torque {v['max_rel_diff_torque']:.1e}")
    result = {
        "benchmark": "drift",
        "description": "per-step wall time of drag + ab2 + boundaries, no output; single thread",
        "settings": {"points": args.points, "spacing_m": args.spacing, "dt_s": args.dt, "warmup": args.warmup,
                     "steps_per_block": args.steps, "repeats": args.repeats, "concentration": 0.7,
                     "boundaries": "periodic (default scene)", "pipeline": list(DRIFT_PIPELINE),
                     "disabled_processes": other_processes(), "wind_m_s": 10.0, "uniform_ocean_m_s": 0.1,
                     "gyres_speed_m_s": 0.1, "statistic": "median over blocks of mean ms/step",
                     "command": " ".join([os.path.basename(sys.executable), *sys.argv])},
        "target": {"floes": TARGET_FLOES, "points": 100, "drag_plus_integrate_ms": TARGET_MS,
                   "met": {f"{r['ocean']}/{r['quadrature']}": r["target_met"] for r in target_rows}},
        "rows": rows,
        "kernel_experiments": experiments,
        "machine": machine,
    }
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(result, fh, indent=2)
    os.replace(tmp, args.out)
    print(f"\nwrote {args.out}")
    return result


if __name__ == "__main__":
    main()
