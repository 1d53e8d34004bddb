"""Per-step cost of packed scenes with contacts, and its scaling with threads.

Scene: a periodic box of N Lloyd-relaxed Voronoi floes (mean area 4 km²,
thickness 1 m), 10 % of them removed at random and the rest enlarged by
0.5 % about their centroids, so the concentration is ≈ 0.9 and neighbouring
floes overlap slightly: contacts are active from the first step.  Drag on
(a uniform current, or the four-gyre field with ``--ocean gyres``; 10 m/s
wind; 100 Gauss points per floe), collision on (the default spring
friction), the default scene's velocity Verlet and ``run.substeps=auto``
with ``run.dt = 2 s`` (contacts bound the step near 1 s, so a step takes
two force evaluations; ``--substeps 1`` with ``--dt 1`` measures one force
evaluation per step), periodic boundaries; no output.  The floes are
created in random row order; the run sorts them in Z-order on its first step
when the scene has ``run.sort_min_floes`` floes or more (2 000, so the
16 000-floe scene; ``--sort-every 0`` measures the unsorted rows).

Per-step time is split into broad phase, narrow phase (overlap regions),
contact forces (the force kernel and its bookkeeping), drag, integration and
the rest of the step; candidate pairs and contact regions are counted, and
the sub-steps per step (``substep_ms``: the step time per force evaluation);
the
scaling exponent is fitted on the whole step (one thread); and the
throughput of the contact pipeline is compared with the raw overlap
(clipping) kernel on the same candidate pairs.

Each thread count in ``--threads`` is measured ``--repeats`` times,
interleaved (1, 2, 1, 2, ...) so that a change of machine load hits all of
them alike; every figure is the median over repeats of the median over
``--steps`` calls.  The speed-up target is read from the *paired* speed-up
(per round, the first thread count's step time over this one's; the median
over rounds), which a drift of the machine's speed between rounds does not
bias.  After every round a perfectly parallel compute loop (the *ideal
kernel*) is timed at the same thread count: its speed-up is what this
machine gives two threads at that moment (on the 2-vCPU KVM of this project
it ranged 1.3-2.0 within minutes), and ``efficiency`` is the step's paired
speed-up over it.  The load average (``uptime``) before and after is in the
output: on a shared machine treat the figures as upper bounds and compare
per-kernel times rather than whole steps.

    python benchmarks/bench_contacts.py [--sizes 1000 4000 16000] [--steps 20] [--threads 1 2] [--repeats 3]
                                        [--substeps auto] [--dt 2] [--omp-wait default|passive]
                                        [--sort-every 100]

The quiet-machine measurement of the issue-7 targets (one-thread per force
evaluation, two-thread speed-up of the step):

    python benchmarks/bench_contacts.py --sizes 1000 16000 --threads 1 2 --repeats 5

On a loaded machine the wall-time speed-up says nothing; the column
``speedup_main_thread_estimate`` (one-thread process CPU over the main
thread's CPU in the multi-thread run: serial work plus its share of every
parallel region) estimates the quiet-machine speed-up when run with
``--omp-wait passive`` (spinning workers at barriers would be counted).

``--omp-wait passive`` sets ``OMP_WAIT_POLICY=passive`` before numba loads
its OpenMP pool: idle workers sleep at once instead of spinning, which a
loaded machine needs (spinning workers there take the cores the main thread
waits for) and which costs a wake-up per parallel region on a quiet one.

Prints markdown tables and writes benchmarks/results/contacts_<ocean>.json.
"""

from __future__ import annotations

import os
import sys


def _max_threads(argv) -> int:
    """Largest ``--threads`` value on the command line (numba reads NUMBA_NUM_THREADS at import)."""
    if "--threads" not in argv:
        return 1
    values = []
    for arg in argv[argv.index("--threads") + 1:]:
        if arg.startswith("-"):
            break
        values.append(int(arg))
    return max(values or [1])


def _option(argv, name, default=None):
    """Value of ``name value`` on the command line (read before numba starts its threads)."""
    return argv[argv.index(name) + 1] if name in argv and argv.index(name) + 1 < len(argv) else default


os.environ.setdefault("NUMBA_NUM_THREADS", str(_max_threads(sys.argv)))
if _option(sys.argv, "--omp-wait", "default") != "default":
    # libgomp reads it when numba first loads its OpenMP pool, i.e. before any parallel kernel.
    os.environ["OMP_WAIT_POLICY"] = _option(sys.argv, "--omp-wait")

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

import floesim  # noqa: E402
from floesim.geometry.broad_phase import candidate_pairs  # noqa: E402
from floesim.geometry.overlap import overlap_regions  # noqa: E402
from floesim.model.floe_field import voronoi_floes  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import RESULTS, machine_description, machine_line, write_json  # noqa: E402


def packed_simulation(n, seed=0, ocean="uniform", extra=(), dt=2.0):
    side = np.sqrt(n / 0.9 * 4e6)
    currents = ["ocean=gyres"] if ocean == "gyres" else ["ocean=uniform", "ocean.u=0.1", "ocean.v=-0.05"]
    cfg = floesim.compose([
        "floes.count=0", "domain.x0=0", f"domain.x1={side}", "domain.y0=0", f"domain.y1={side}",
        *currents, "atmos=westerly", f"run.dt={dt}", f"run.seed={seed}", "grid=none", "stress_history=exponential",
        *extra,
    ])
    from floesim.model.domain import Domain

    domain = Domain.from_config(floesim.engine.config.check_core(cfg).domain)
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


_CPU = {}  # label -> median process CPU seconds per call, filled by timed()
_MAIN = {}  # label -> median CPU seconds of the calling (main) thread per call


def timed(fn, repeats, label=None):
    """Median wall seconds of ``repeats`` calls (no warm-up: the scene is settled first) and the last result.

    The median process CPU time per call is kept in ``_CPU[label]``: on a loaded
    machine, CPU time of a one-thread run is far less disturbed than wall time
    (time the process waited for a core is not counted).
    """
    wall = np.empty(repeats)
    cpu = np.empty(repeats)
    main = np.empty(repeats)
    out = None
    for k in range(repeats):
        c0 = time.process_time()
        m0 = time.thread_time()
        t0 = time.perf_counter()
        out = fn()
        wall[k] = time.perf_counter() - t0
        cpu[k] = time.process_time() - c0
        main[k] = time.thread_time() - m0
    if label is not None:
        _CPU[label] = float(np.median(cpu))
        _MAIN[label] = float(np.median(main))
    return float(np.median(wall)), out


def measure(sim, steps, ocean):
    """Per-kernel medians of ``steps`` calls on the settled scene of ``sim`` (at the current thread count)."""
    n = sim.state.n
    state = sim.state
    plugins = {p.key: p for p in sim.plugins}
    drag, collision, integrator = plugins["drag"], plugins["collision"], plugins["integrator"]
    for _ in range(3):  # compile and settle
        sim.step()
    d = sim.domain
    box = (d.x0, d.x1, d.y0, d.y1)

    substeps0 = sim.substeps.total
    t_step, _ = timed(sim.step, steps, "step")
    substeps = (sim.substeps.total - substeps0) / steps
    t_broad, pairs = timed(lambda: candidate_pairs(state.x, state.y, state.rmax, domain=box, periodic_x=True,
                                                   periodic_y=True), steps, "broad")
    px, py = state.world_vertices()
    shapes = collision._shapes  # the collision plugin's per-floe cache, as in a step
    t_narrow, regions = timed(lambda: overlap_regions(px, py, state.offsets, *pairs, is_convex=shapes.is_convex,
                                                      decomposition=shapes.decomposition), steps, "narrow")

    def stable_only():
        collision._cached_contacts = None  # as at the start of a step: the floes have moved
        collision.floesim_stable_dt(state=state, clock=sim.clock)
        collision._cached_contacts = None

    def forces_only():
        state.force_x[:] = 0
        state.force_y[:] = 0
        state.torque[:] = 0
        collision.floesim_add_forces(state=state, clock=sim.clock)

    t_collision, _ = timed(forces_only, steps, "collision")
    t_stable, _ = timed(stable_only, steps, "stable_dt")
    t_drag, _ = timed(lambda: drag.floesim_add_forces(state=state, clock=sim.clock), steps, "drag")
    saved = {k: getattr(state, k).copy() for k in ("x", "y", "alpha", "u", "v", "omega")}
    history = {k: v.copy() for k, v in state.fields.items()}
    t_integrate, _ = timed(lambda: integrator.floesim_integrate(state=state, clock=sim.clock), steps, "integrate")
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
        "substeps": substeps,
        "substep_ms": 1e3 * t_step / substeps,
        "broad_ms": 1e3 * t_broad,
        "narrow_ms": 1e3 * t_narrow,
        "contact_forces_ms": 1e3 * t_forces,
        "drag_ms": 1e3 * t_drag,
        "stable_dt_extra_ms": 1e3 * max(t_stable - t_broad - t_narrow, 0.0),
        "integrate_ms": 1e3 * t_integrate,
        # Each sub-step runs collision, drag and integration; the rest of the step is the
        # stable-step query (approach bound, bound-only force pass) and the other phases.
        "other_ms": 1e3 * max(t_step - substeps * (t_collision + t_drag + t_integrate), 0.0),
        "step_cpu_ms": 1e3 * _CPU["step"],
        # The main thread's own CPU time: serial work plus its share of each parallel region
        # (not the time it waits at a barrier or for a core) — with passive OpenMP waiting, an
        # estimate of the quiet-machine step that load does not inflate.
        "step_main_thread_cpu_ms": 1e3 * _MAIN["step"],
        "substep_cpu_ms": 1e3 * _CPU["step"] / substeps,
        "broad_cpu_ms": 1e3 * _CPU["broad"],
        "narrow_cpu_ms": 1e3 * _CPU["narrow"],
        "contact_forces_cpu_ms": 1e3 * max(_CPU["collision"] - _CPU["broad"] - _CPU["narrow"], 0.0),
        "drag_cpu_ms": 1e3 * _CPU["drag"],
        "stable_dt_extra_cpu_ms": 1e3 * max(_CPU["stable_dt"] - _CPU["broad"] - _CPU["narrow"], 0.0),
        "integrate_cpu_ms": 1e3 * _CPU["integrate"],
        "other_cpu_ms": 1e3 * max(_CPU["step"] - substeps * (_CPU["collision"] + _CPU["drag"] + _CPU["integrate"]),
                                  0.0),
        "raw_clip_pairs_per_s": pairs[0].size / t_narrow,
        "pipeline_pairs_per_s": pairs[0].size / t_collision,
    }


COLS = ["step_ms", "substeps", "substep_ms", "broad_ms", "narrow_ms", "contact_forces_ms", "drag_ms", "integrate_ms",
        "stable_dt_extra_ms", "other_ms"]
CPU_COLS = ["step_cpu_ms", "substep_cpu_ms", "broad_cpu_ms", "narrow_cpu_ms", "contact_forces_cpu_ms", "drag_cpu_ms",
            "integrate_cpu_ms", "stable_dt_extra_cpu_ms", "other_cpu_ms"]


@numba.njit(parallel=True, cache=True)
def _ideal_kernel(seeds, reps):
    """A perfectly parallel, compute-bound loop (no shared data, equal work per item)."""
    out = np.empty(seeds.shape[0])
    for k in numba.prange(seeds.shape[0]):
        s = 0.0
        for r in range(reps):
            s += math.sin(seeds[k] + 1e-3 * r)
        out[k] = s
    return out


_IDEAL_SEEDS = np.linspace(0.0, 1.0, 256)


def ideal_ms():
    """Median wall ms of three calls of :func:`_ideal_kernel` (~5 ms on one thread): the machine's own
    two-thread ceiling, measured beside the step so that both see the same load."""
    _ideal_kernel(_IDEAL_SEEDS, 10)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        _ideal_kernel(_IDEAL_SEEDS, 2000)
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def measure_threads(n, steps, ocean, threads, repeats, substeps="auto", dt=2.0, sort_every=None):
    """Median over ``repeats`` interleaved rounds of :func:`measure` at each thread count, each round
    followed by :func:`ideal_ms` at the same thread count."""
    extra = (f"run.substeps={substeps}",) + (() if sort_every is None else (f"run.sort_every={sort_every}",))
    sim = packed_simulation(n, ocean=ocean, extra=extra, dt=dt)
    runs = {t: [] for t in threads}
    ideal = {t: [] for t in threads}
    for _ in range(repeats):
        for t in threads:
            numba.set_num_threads(t)
            runs[t].append(measure(sim, steps, ocean))
            ideal[t].append(ideal_ms())
    rows = []
    for t in threads:
        row = dict(runs[t][-1])
        for c in COLS + CPU_COLS + ["step_main_thread_cpu_ms", "raw_clip_pairs_per_s", "pipeline_pairs_per_s"]:
            row[c] = float(np.median([r[c] for r in runs[t]]))
        row["step_ms_min"] = float(min(r["step_ms"] for r in runs[t]))
        row["threads"] = t
        row["repeats"] = repeats
        row["ideal_ms"] = float(np.median(ideal[t]))
        # per round: the baseline's time of the same round over this one's (a drift of the machine's
        # speed between rounds cancels), then the median over rounds
        row["speedup_step_paired"] = float(np.median([a["step_ms"] / b["step_ms"]
                                                      for a, b in zip(runs[threads[0]], runs[t])]))
        row["speedup_ideal_paired"] = float(np.median(np.array(ideal[threads[0]]) / np.array(ideal[t])))
        rows.append(row)
    base = rows[0]
    for row in rows:
        row["speedup_step"] = base["step_ms"] / row["step_ms"]
        row["speedup_ideal"] = base["ideal_ms"] / row["ideal_ms"]
        row["efficiency"] = row["speedup_step_paired"] / row["speedup_ideal_paired"]
        row["speedup_min_step"] = base["step_ms_min"] / row["step_ms_min"]
        # one-thread process CPU over this run's main-thread CPU (see step_main_thread_cpu_ms)
        row["speedup_main_thread_estimate"] = base["step_cpu_ms"] / row["step_main_thread_cpu_ms"]
    return rows


def _threading_layer():
    """numba's threading layer (one tiny parallel kernel runs first, to load it)."""
    @numba.njit(parallel=True)
    def touch(a):
        for k in numba.prange(a.shape[0]):
            a[k] += 1.0
    touch(np.zeros(4))
    return numba.threading_layer()


def _cell(v):
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 16000])
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--threads", type=int, nargs="+", default=[1],
                    help="thread counts to measure (the first is the speed-up baseline)")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved rounds per thread count")
    ap.add_argument("--ocean", choices=["uniform", "gyres"], default="uniform",
                    help="uniform current (drag without field evaluation) or the four-gyre field")
    ap.add_argument("--substeps", default="auto", help="run.substeps (auto: split each step to the contact bound)")
    ap.add_argument("--dt", type=float, default=2.0, help="run.dt, s")
    ap.add_argument("--omp-wait", choices=["default", "passive", "active"], default="default",
                    help="OMP_WAIT_POLICY of numba's OpenMP workers: default (libgomp spins a while between "
                         "parallel regions), passive (sleep at once: for a shared, loaded machine)")
    ap.add_argument("--sort-every", type=int, default=None,
                    help="run.sort_every (default: the config's, 100; 0: keep the random row order)")
    ap.add_argument("--output", default=None, help="results file (default benchmarks/results/contacts_<ocean>.json)")
    args = ap.parse_args()
    machine = machine_description()
    numba.set_num_threads(1)
    machine["threading_layer"] = _threading_layer()
    machine["omp_wait_policy"] = os.environ.get("OMP_WAIT_POLICY", "unset")
    print(machine_line(machine), flush=True)
    rows = []
    for n in args.sizes:
        rows.extend(measure_threads(n, args.steps, args.ocean, args.threads, args.repeats, args.substeps, args.dt,
                                    args.sort_every))
    single = [r for r in rows if r["threads"] == args.threads[0]]
    logn = np.log([r["floes"] for r in single])
    exponent = (float(np.polyfit(logn, np.log([r["step_ms"] for r in single]), 1)[0]) if len(single) > 1
                else float("nan"))
    cols = ["floes", "threads", "candidates", "regions"] + COLS + ["raw_clip_pairs_per_s", "pipeline_pairs_per_s"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(_cell(r[c]) for c in cols) + " |")
    print("\nprocess CPU time per call, ms (one thread: the kernel cost without waiting for a core):")
    print("| floes | threads | " + " | ".join(CPU_COLS) + " |")
    print("|" + "---|" * (len(CPU_COLS) + 2))
    for r in rows:
        print(f"| {r['floes']} | {r['threads']} | " + " | ".join(_cell(r[c]) for c in CPU_COLS) + " |")
    print("\nthread scaling (step time, median and best of the repeats; the ideal kernel beside it):")
    print("| floes | threads | step ms | speed-up | paired speed-up | best step ms | best speed-up | "
          "ideal kernel ms | ideal speed-up (paired) | efficiency | main-thread CPU ms | estimate |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['floes']} | {r['threads']} | {r['step_ms']:.3g} | {r['speedup_step']:.2f} | "
              f"{r['speedup_step_paired']:.2f} | {r['step_ms_min']:.3g} | {r['speedup_min_step']:.2f} | "
              f"{r['ideal_ms']:.3g} | {r['speedup_ideal_paired']:.2f} | {r['efficiency']:.2f} | "
              f"{r['step_main_thread_cpu_ms']:.3g} | {r['speedup_main_thread_estimate']:.2f} |")
    print("(paired: median over rounds of the baseline's round time over this one's; ideal kernel: a perfectly\n"
          " parallel compute loop timed after each round, the machine's own ceiling under the same load;\n"
          " efficiency: paired step speed-up / paired ideal speed-up; estimate: one-thread process CPU /\n"
          " main-thread CPU of the run, meaningful with --omp-wait passive)")
    print(f"\nscaling exponent of the step time ({args.threads[0]} thread(s)): {exponent:.2f}")

    def pick(n, t):
        return next((r for r in rows if r["floes"] == n and r["threads"] == t), None)

    targets = {}
    for n, limit in ((1000, 2.0), (16000, 35.0)):
        r = pick(n, 1)
        if r is not None:
            targets[f"{n} floes, 1 thread <= {limit} ms"] = bool(r["step_ms"] <= limit)
            targets[f"{n} floes, 1 thread <= {limit} ms per force evaluation (CPU)"] = bool(
                r["substep_cpu_ms"] <= limit)
        r = pick(n, 2)
        if r is not None:
            targets[f"{n} floes, 2 threads >= 1.6x"] = bool(r["speedup_step_paired"] >= 1.6)
    targets["exponent <= 1.1"] = bool(exponent <= 1.1)
    print("targets:", targets)
    path = args.output or os.path.join(RESULTS, f"contacts_{args.ocean}.json")
    write_json(path, {"benchmark": "contacts", "ocean": args.ocean, "steps": args.steps, "threads": args.threads,
                      "repeats": args.repeats, "sort_every": args.sort_every, "rows": rows, "exponent": exponent,
                      "targets": targets}, machine)


if __name__ == "__main__":
    main()
