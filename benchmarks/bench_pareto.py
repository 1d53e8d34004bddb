"""Time against error: the cost and the error of every knob a user can turn, and their Pareto front.

Two cases, each run from a baseline (the scene's own settings) with one knob
changed at a time, plus a few combined cheap candidates, and compared with a
converged reference of the same case:

(a) ``gyres`` — the packed periodic scene of ``bench_contacts.py``
    (``packed_simulation``: ``--floes`` Lloyd-relaxed Voronoi floes at
    concentration ≈ 0.9, slightly overlapping, four-gyre ocean 0.1 m/s,
    10 m/s westerly wind, drag on, spring friction, AB2, dt = 2 s) run for
    ``--hours`` simulated hours.  Metrics:

    * **position error** — RMS over floes of the distance between a floe's
      centroid and the reference's at the end (the difference taken modulo
      the periodic box, floes matched by id), divided by the RMS
      displacement of the reference's floes from their start;
    * **stress error** — relative error of the domain-mean contact
      pressure at the end: ``p = -Σ A h (σxx + σyy) / 2 / Σ A h`` over
      floes (``σ`` the floe contact stress of the collision plugin,
      volume-weighted as ``/grid``'s stress fields are).

(b) ``compression`` — ``scene=compression`` (200 packed floes, walls moving
    in at 0.1 m/s, Verlet, ``run.substeps=auto``, dt = 2.5 s, Mohr–Coulomb
    fracture and small-floe removal on) run for ``--seconds`` simulated
    seconds.  Fracture changes the floe set, so positions are not compared;
    metrics are the relative errors at the end of

    * **σyy** — the domain-mean ``Σ A h σyy / Σ A h`` over floes;
    * **kinetic energy** — translational plus rotational, ``Σ (m U² + I ω²) / 2``.

    The scene's fracture schedule ``every: 100`` (steps) is given as the
    same interval in model time, ``every: 250s``, for every setting: with a
    step count, halving dt would also halve the interval between fracture
    calls, and the dt rows would measure a change of the fracture model
    rather than the integration error.

(c) ``compression_intact`` — the same scene and metrics with ``fracture=none``:
    the floe set is the same in every run, so the error of the integration
    itself is measurable (with fracture, which floes break and how many
    pieces survive changes with dt: (b)'s reference does not converge).

A setting's **error** is the larger of its case's two relative errors; its
**cost** is the process CPU time of the stepping loop per simulated hour on
one thread (``NUMBA_NUM_THREADS=1``; time spent waiting for a core on a
loaded machine is not counted), with the wall time beside it.  Building the
scene is not timed, and every setting is first run on a small version of its
scene so numba's compile and cache loading are not timed either.  A setting
that goes unstable (``InstabilityError``) is listed as such.

**Reference**: the finest settings — ``--ref-dt`` (0.25 s for both cases),
one sub-step, 400 Gauss points per floe, the scene's integrator, friction
law and stress history, no simplification.  Its convergence is shown by a
second run at half its dt: the table reports both errors of that run
against the reference (a converged reference changes by far less than 1 %).
The reference's errors against itself are zero by construction (the test
checks it).

**Pareto front**: a setting is on the front when no other setting is both
cheaper and at most as wrong.  The report names, per case, the cheapest
setting within 1 % of the reference (in both metrics, and in each alone),
and where the baseline stands.  Where the reference itself is not converged
to 1 % in a metric (its half-dt run differs by more: compression after
fractures, whose outcome — which floes break, how many pieces survive —
changes with dt), 1 % cannot be resolved; the **floor** of a metric is the
larger of 1 % and that half-dt change, and "≤ floor" marks the settings
indistinguishable from the reference at that resolution.

Budget.  At 1 000 floes one force evaluation (drag + contacts + integration)
costs ~4.5 ms CPU on the shared machine under load (a 2-s baseline step
under ``substeps=auto`` takes two), so the reference at 0.25 s (400 points)
costs ~120 s of CPU per simulated hour and its half-dt check ~245 s: the
issue's six hours would take ~37 min for these two runs alone.  The default is therefore 1 000 floes
for 1 h (``--hours 6`` runs the full horizon), and the whole script takes
≈ 20 min of CPU at the defaults (the two cases can run as two processes,
``--cases gyres`` and ``--cases compression``, merged with ``--combine``).
``--quick`` is a smoke run (a few knobs, 100 floes for 15 min, compression
for 1 000 s; ~1 min of CPU).

    NUMBA_NUM_THREADS=1 python benchmarks/bench_pareto.py [--quick] [--floes 1000] [--hours 1]
        [--seconds 10000] [--cases gyres compression compression_intact] [--ref-dt 0.25] [--out FILE]
    python benchmarks/bench_pareto.py --combine a.json b.json   # merge per-case runs into --out

Prints a markdown table per case and writes ``benchmarks/results/pareto.json``
(``pareto_quick.json`` with ``--quick``)
and ``benchmarks/results/pareto.png`` (error against cost, log-log, one panel
per case, the front joined, the 1 % line drawn).
"""

from __future__ import annotations

import os
import sys

if __name__ == "__main__":
    # One thread for the cost column; numba reads this at import.  Only as a script: a test importing
    # this module must not change the thread count of its own process or of the runs it starts.
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import floesim  # noqa: E402
from _common import RESULTS, machine_description, machine_line, write_json  # noqa: E402
_threads = os.environ.get("NUMBA_NUM_THREADS")
from bench_contacts import packed_simulation  # noqa: E402  (sets NUMBA_NUM_THREADS if unset)

if __name__ != "__main__":  # imported (a test): leave the importer's thread setting as it was
    if _threads is None:
        os.environ.pop("NUMBA_NUM_THREADS", None)
    else:
        os.environ["NUMBA_NUM_THREADS"] = _threads
from floesim.errors import InstabilityError  # noqa: E402

TOLERANCE = 0.01  # "within 1 % of the reference"
REF_POINTS = 400  # Gauss points per floe of the reference


# ----------------------------------------------------------------- settings
@dataclass(frozen=True)
class Setting:
    """One row: a label, the knob it varies (``baseline``, ``combined``, ...) and its config overrides."""

    label: str
    knob: str
    overrides: tuple[str, ...] = ()


def _settings(rows):
    return [Setting(label, knob, tuple(over)) for label, knob, over in rows]


# Case (a): baseline = packed_simulation's settings, i.e. the default scene's (verlet, run.substeps=auto,
# gauss 100, spring friction) with dt = 2 s and stress_history=exponential.  Under substeps=auto a step is
# split to the contact-stable bound (~1.3 s here, collision.stable_dt_safety = 0.3), so the "dt" rows fix
# run.substeps=1 and the auto rows vary the outer step and the safety factor.
GYRES_SETTINGS = _settings([
    ("baseline (dt 2 s auto, verlet, gauss 100)", "baseline", []),
    ("dt 0.5 s fixed", "dt", ["run.dt=0.5", "run.substeps=1"]),
    ("dt 1 s fixed", "dt", ["run.dt=1", "run.substeps=1"]),
    ("dt 2 s fixed", "dt", ["run.dt=2", "run.substeps=1"]),
    ("dt 4 s auto", "substeps", ["run.dt=4"]),
    ("dt 10 s auto", "substeps", ["run.dt=10"]),
    ("dt 2 s auto, safety 0.15", "substeps", ["collision.stable_dt_safety=0.15"]),
    ("dt 2 s auto, safety 0.6", "substeps", ["collision.stable_dt_safety=0.6"]),
    ("dt 4 s, 4 sub-steps", "substeps", ["run.dt=4", "run.substeps=4"]),
    ("ab2", "integrator", ["integrator=ab2"]),
    ("symplectic_euler", "integrator", ["integrator=symplectic_euler"]),
    ("gauss 20 points", "quadrature", ["drag.points=20"]),
    ("gauss 400 points", "quadrature", ["drag.points=400"]),
    ("monte_carlo 100 points", "quadrature", ["drag.quadrature=monte_carlo"]),
    ("friction paper", "friction", ["collision.friction=paper"]),
    ("friction capped", "friction", ["collision.friction=capped"]),
    ("friction none", "friction", ["collision.friction=none"]),
    ("stress_history none", "stress_history", ["stress_history=none"]),
    ("stress_history moving_average", "stress_history", ["stress_history=moving_average"]),
    ("simplification tolerance 10 m", "simplification", ["simplification=default", "simplification.tolerance=10"]),
    ("simplification tolerance 100 m", "simplification",
     ["simplification=default", "simplification.tolerance=100"]),
    ("dt 10 s auto, gauss 20, no stress_history", "combined",
     ["run.dt=10", "drag.points=20", "stress_history=none"]),
    ("dt 10 s auto, safety 0.6, gauss 20, no stress_history", "combined",
     ["run.dt=10", "collision.stable_dt_safety=0.6", "drag.points=20", "stress_history=none"]),
])

# Case (b): baseline = scene=compression (dt 2.5 s auto, verlet, gauss 100, spring, exponential); the
# contact bound is ~3 s here, so auto rarely splits a 2.5-s step.
COMPRESSION_SETTINGS = _settings([
    ("baseline (dt 2.5 s auto, verlet, gauss 100)", "baseline", []),
    ("dt 0.5 s fixed", "dt", ["run.dt=0.5", "run.substeps=1"]),
    ("dt 1.25 s fixed", "dt", ["run.dt=1.25", "run.substeps=1"]),
    ("dt 2.5 s fixed", "dt", ["run.substeps=1"]),
    ("dt 5 s auto", "substeps", ["run.dt=5"]),
    ("dt 10 s auto", "substeps", ["run.dt=10"]),
    ("dt 2.5 s auto, safety 0.15", "substeps", ["collision.stable_dt_safety=0.15"]),
    ("dt 2.5 s auto, safety 0.6", "substeps", ["collision.stable_dt_safety=0.6"]),
    ("dt 5 s, 2 sub-steps", "substeps", ["run.dt=5", "run.substeps=2"]),
    ("ab2", "integrator", ["integrator=ab2"]),
    ("symplectic_euler", "integrator", ["integrator=symplectic_euler"]),
    ("gauss 20 points", "quadrature", ["drag.points=20"]),
    ("monte_carlo 100 points", "quadrature", ["drag.quadrature=monte_carlo"]),
    ("friction paper", "friction", ["collision.friction=paper"]),
    ("friction capped", "friction", ["collision.friction=capped"]),
    ("friction none", "friction", ["collision.friction=none"]),
    ("stress_history none (fracture on instantaneous stress)", "stress_history",
     ["stress_history=none", "fracture.stress=instantaneous"]),
    ("stress_history moving_average", "stress_history", ["stress_history=moving_average"]),
    ("simplification tolerance 10 m", "simplification", ["simplification=default", "simplification.tolerance=10"]),
    ("simplification tolerance 100 m", "simplification",
     ["simplification=default", "simplification.tolerance=100"]),
    ("dt 5 s auto, gauss 20", "combined", ["run.dt=5", "drag.points=20"]),
    ("dt 10 s auto, gauss 20, no stress_history", "combined",
     ["run.dt=10", "drag.points=20", "stress_history=none", "fracture.stress=instantaneous"]),
])

# Case (c): the compression scene without fracture (and so without small-floe removal's effect): the same
# floe set in every run, so the integration error is measurable (with fracture, which floes break changes
# with dt and the reference does not converge: case (b)'s floor).
INTACT_SETTINGS = [Setting(s.label.replace(" (fracture on instantaneous stress)", ""), s.knob,
                           tuple(o for o in s.overrides if not o.startswith("fracture.")))
                   for s in COMPRESSION_SETTINGS]

QUICK_KNOBS = ("baseline", "dt", "integrator", "combined")


# -------------------------------------------------------------------- cases
def wrap(d, period):
    """``d`` moved into [-period/2, period/2) (periodic-aware difference); ``period`` None: unchanged."""
    return d if period is None else d - period * np.round(d / period)


def volume_mean(state, values):
    """Volume-weighted (A h) mean over floes of ``values``."""
    w = state.area * state.h
    return float(np.sum(w * values) / np.sum(w))


def relative(value, ref):
    """|value - ref| / |ref| (0 when both are 0)."""
    if value == ref:
        return 0.0
    return abs(value - ref) / abs(ref) if ref != 0 else math.inf


@dataclass
class Case:
    """A scene, its horizon, its metrics and its settings."""

    name: str
    horizon: float  # s of model time
    reference: tuple[str, ...]
    settings: list[Setting]
    floes: int | None = None  # packed scene size (gyres only)
    metric_names: tuple[str, str] = ("", "")
    extra: tuple[str, ...] = field(default_factory=tuple)  # overrides of every setting

    def build(self, overrides, small=False) -> floesim.Simulation:
        overrides = [*self.extra, *overrides]
        if self.name == "gyres":
            return packed_simulation(40 if small else self.floes, ocean="gyres", extra=overrides)
        if small:
            overrides.append("floes.count=40")
        cfg = floesim.compose(["scene=compression", *overrides])
        return floesim.Simulation(cfg, output=False)

    def measure(self, sim, start) -> dict:
        """The end-of-run quantities the errors compare (``start``: the floes' initial centroids by id)."""
        s = sim.state
        if self.name == "gyres":
            st = s.fields["stress"]
            order = np.argsort(s.id)
            return {"id": s.id[order], "x": s.x[order], "y": s.y[order],
                    "x0": start["x"], "y0": start["y"],
                    "pressure": -volume_mean(s, 0.5 * (st[:, 0, 0] + st[:, 1, 1])),
                    "period": (sim.domain.width if sim.domain.periodic_x else None,
                               sim.domain.height if sim.domain.periodic_y else None)}
        return {"sigma_yy": volume_mean(s, s.fields["stress"][:, 1, 1]), "kinetic_energy": s.kinetic_energy(),
                "floes": int(s.n)}

    def errors(self, m, ref) -> dict:
        """The two relative errors of measurement ``m`` against ``ref`` and their maximum."""
        if self.name == "gyres":
            if not np.array_equal(m["id"], ref["id"]):
                raise ValueError("gyres: the floe sets differ (a floe was added or removed)")
            px, py = ref["period"]
            dx, dy = wrap(m["x"] - ref["x"], px), wrap(m["y"] - ref["y"], py)
            rms_error = math.sqrt(float(np.mean(dx * dx + dy * dy)))
            sx, sy = wrap(ref["x"] - ref["x0"], px), wrap(ref["y"] - ref["y0"], py)
            rms_displacement = math.sqrt(float(np.mean(sx * sx + sy * sy)))
            out = {"position": rms_error / rms_displacement, "stress": relative(m["pressure"], ref["pressure"])}
        else:
            out = {"sigma_yy": relative(m["sigma_yy"], ref["sigma_yy"]),
                   "kinetic_energy": relative(m["kinetic_energy"], ref["kinetic_energy"])}
        out["error"] = max(out.values())
        return out

    def summary(self, m) -> dict:
        """The scalars of a measurement worth keeping in the JSON."""
        if self.name == "gyres":
            px, py = m["period"]
            sx, sy = wrap(m["x"] - m["x0"], px), wrap(m["y"] - m["y0"], py)
            return {"pressure_pa": m["pressure"], "rms_displacement_m": math.sqrt(float(np.mean(sx * sx + sy * sy)))}
        return {"sigma_yy_pa": m["sigma_yy"], "kinetic_energy_j": m["kinetic_energy"], "floes_end": m["floes"]}


def make_cases(floes=1000, hours=1.0, seconds=10000.0, ref_dt=0.25, quick=False):
    gyres_ref = (f"run.dt={ref_dt}", "run.substeps=1", f"drag.points={REF_POINTS}")
    compression_ref = (f"run.dt={ref_dt}", "run.substeps=1", f"drag.points={REF_POINTS}")
    cases = [
        Case("gyres", hours * 3600.0, gyres_ref, GYRES_SETTINGS, floes=floes, metric_names=("position", "stress")),
        Case("compression", seconds, compression_ref, COMPRESSION_SETTINGS, metric_names=("sigma_yy", "kinetic_energy"),
             extra=("fracture.every=250s",)),
        Case("compression_intact", seconds, compression_ref, INTACT_SETTINGS,
             metric_names=("sigma_yy", "kinetic_energy"), extra=("fracture=none",)),
    ]
    if quick:
        for case in cases:
            case.settings = [s for s in case.settings if s.knob in QUICK_KNOBS]
    return cases


# ------------------------------------------------------------------ running
def run_setting(case: Case, overrides, horizon=None) -> dict:
    """Run ``case`` with ``overrides`` to its horizon; cost (CPU and wall s per simulated hour) and measurement.

    Only the stepping loop is timed.  An unstable run returns ``{"unstable": message}``.
    """
    horizon = case.horizon if horizon is None else horizon
    sim = case.build(overrides)
    dt = sim.clock.dt
    steps = int(round(horizon / dt))
    if abs(steps * dt - horizon) > 1e-9 * horizon:
        raise ValueError(f"{case.name}: run.dt = {dt} s does not divide the horizon {horizon} s")
    order = np.argsort(sim.state.id)
    start = {"x": sim.state.x[order].copy(), "y": sim.state.y[order].copy()}
    c0, t0 = time.process_time(), time.perf_counter()
    try:
        for _ in range(steps):
            sim.step()
    except InstabilityError as err:
        return {"unstable": str(err).split("[")[0].strip(), "dt": dt}
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    hours = horizon / 3600.0
    substeps_total = sim.substeps.total if sim.substeps.auto else steps * sim.substeps.fixed
    return {"dt": dt, "steps": steps, "substeps_total": substeps_total,
            "cpu_s_per_hour": cpu / hours, "wall_s_per_hour": wall / hours, "cpu_s": cpu, "wall_s": wall,
            "measurement": case.measure(sim, start)}


def warm_up(case: Case, overrides) -> None:
    """Run a small version of the scene with ``overrides`` (numba compile / cache loads, untimed)."""
    sim = case.build(overrides, small=True)
    try:
        for _ in range(max(2, int(round(300.0 / sim.clock.dt)))):
            sim.step()
    except InstabilityError:
        pass


def pareto_front(costs, errors) -> list[bool]:
    """True for each point that no other point beats: cheaper (or equal) and no more wrong, one strictly."""
    n = len(costs)
    front = []
    for i in range(n):
        beaten = any(costs[j] <= costs[i] and errors[j] <= errors[i] and (costs[j] < costs[i] or errors[j] < errors[i])
                     for j in range(n) if j != i)
        front.append(not beaten and math.isfinite(errors[i]))
    return front


def run_case(case: Case, log=print) -> dict:
    """Reference, its half-dt check, then every setting; rows with errors, front and the 1 % verdict."""
    ref_dt = float(case.reference[0].split("=")[1])
    half = (f"run.dt={ref_dt / 2}",) + case.reference[1:]
    for over in [case.reference] + [s.overrides for s in case.settings]:
        warm_up(case, over)
    ref = run_setting(case, case.reference)
    if "unstable" in ref:
        raise RuntimeError(f"{case.name}: the reference went unstable: {ref['unstable']}")
    log(f"# {case.name}: reference dt {ref_dt} s: {ref['cpu_s']:.1f} s CPU")
    check = run_setting(case, half)
    if "unstable" in check:
        raise RuntimeError(f"{case.name}: the half-dt reference went unstable: {check['unstable']}")
    convergence = case.errors(check["measurement"], ref["measurement"])
    log(f"# {case.name}: half-dt check: " + ", ".join(f"{k} {v:.2e}" for k, v in convergence.items()))
    rows = []
    for s in case.settings:
        r = run_setting(case, s.overrides)
        row = {"label": s.label, "knob": s.knob, "overrides": list(s.overrides), "dt": r["dt"]}
        if "unstable" in r:
            row.update({"unstable": r["unstable"], "error": math.inf, "cpu_s_per_hour": math.inf,
                        "wall_s_per_hour": math.inf})
        else:
            row.update({k: r[k] for k in ("steps", "substeps_total", "cpu_s_per_hour", "wall_s_per_hour")})
            row.update(case.errors(r["measurement"], ref["measurement"]))
            row.update(case.summary(r["measurement"]))
        rows.append(row)
        log(f"#   {s.label}: " + ("unstable" if "unstable" in row else
                                  f"{row['cpu_s_per_hour']:.1f} s CPU/h, error {row['error']:.2e}"))
    costs = [r["cpu_s_per_hour"] for r in rows]
    front = pareto_front(costs, [r["error"] for r in rows])
    # The reference's own uncertainty: a metric that changes by more than 1 % when the reference's dt is
    # halved (compression after fracture) cannot resolve 1 %; "within floor" accepts that much.
    floors = {m: max(TOLERANCE, convergence[m]) for m in case.metric_names}
    for r, f in zip(rows, front):
        r["pareto"] = f
        r["within_tolerance"] = r["error"] <= TOLERANCE
        r["within_floor"] = all(r.get(m, math.inf) <= floors[m] for m in case.metric_names)

    def cheapest(metric):
        ok = [r for r in rows if r.get(metric, math.inf) <= TOLERANCE]
        return min(ok, key=lambda r: r["cpu_s_per_hour"])["label"] if ok else None

    return {
        "case": case.name, "horizon_s": case.horizon, "floes": case.floes, "metrics": list(case.metric_names),
        "extra_overrides": list(case.extra),
        "reference": {"overrides": list(case.reference), "cpu_s_per_hour": ref["cpu_s_per_hour"],
                      "wall_s_per_hour": ref["wall_s_per_hour"], **case.summary(ref["measurement"])},
        "half_dt_check": {"overrides": list(half), "cpu_s_per_hour": check["cpu_s_per_hour"], **convergence,
                          **case.summary(check["measurement"])},
        "floors": floors,
        "cheapest_within_floor": min((r for r in rows if r["within_floor"]), key=lambda r: r["cpu_s_per_hour"],
                                     default={"label": None})["label"],
        "rows": rows, "cheapest_within_tolerance": cheapest("error"),
        "cheapest_within_tolerance_by_metric": {m: cheapest(m) for m in case.metric_names},
        "baseline_within_tolerance": (bool(rows[0]["within_tolerance"])
                                      if rows and rows[0]["knob"] == "baseline" else None),
    }


# ------------------------------------------------------------------- output
def _e(v):
    return "—" if v is None else ("inf" if not math.isfinite(v) else f"{v:.1e}")


def markdown(result: dict) -> str:
    a, b = result["metrics"]
    floes = result["case"] == "compression"  # fracture: the floe count at the end tells runs apart
    head = "| floes at end " if floes else ""
    lines = [f"| setting | knob | dt s | CPU s / sim h | wall s / sim h | {a} error | {b} error {head}| front | ≤ 1 % | ≤ floor |",
             "|---|---|---|---|---|---|---|---" + ("|---" if floes else "") + "|---|---|"]
    ref, chk = result["reference"], result["half_dt_check"]

    def count(r):
        return f"{r['floes_end']} | " if floes else ""

    lines.append(f"| reference ({', '.join(ref['overrides'])}) | — | {ref['overrides'][0].split('=')[1]} | "
                 f"{ref['cpu_s_per_hour']:.3g} | {ref['wall_s_per_hour']:.3g} | 0 | 0 | {count(ref)}| | |")
    lines.append(f"| reference at dt/2 (convergence check) | — | {chk['overrides'][0].split('=')[1]} | "
                 f"{chk['cpu_s_per_hour']:.3g} | | {_e(chk[a])} | {_e(chk[b])} | {count(chk)}| | |")
    for r in result["rows"]:
        if "unstable" in r:
            lines.append(f"| {r['label']} | {r['knob']} | {r['dt']:g} | unstable | | | | {'| ' if floes else ''}| | |")
            continue
        lines.append(f"| {r['label']} | {r['knob']} | {r['dt']:g} | {r['cpu_s_per_hour']:.3g} | "
                     f"{r['wall_s_per_hour']:.3g} | {_e(r[a])} | {_e(r[b])} | {count(r)}{'●' if r['pareto'] else ''} | "
                     f"{'yes' if r['within_tolerance'] else 'no'} | {'yes' if r['within_floor'] else 'no'} |")
    return "\n".join(lines)


def plot(results: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, len(results), figsize=(7.5 * len(results), 6.5), squeeze=False)
    for ax, res in zip(axes[0], results):
        rows = [r for r in res["rows"] if "unstable" not in r]
        floor = 1e-7
        knobs = sorted({r["knob"] for r in rows})
        colors = {k: plt.cm.tab10(i % 10) for i, k in enumerate(knobs)}
        for r in rows:
            y = max(r["error"], floor)
            ax.scatter(r["cpu_s_per_hour"], y, color=colors[r["knob"]], s=60 if r["pareto"] else 30,
                       edgecolor="k" if r["pareto"] else "none", zorder=3)
            ax.annotate(r["label"], (r["cpu_s_per_hour"], y), fontsize=6.5, xytext=(4, 2), textcoords="offset points")
        front = sorted((r for r in rows if r["pareto"]), key=lambda r: r["cpu_s_per_hour"])
        ax.step([r["cpu_s_per_hour"] for r in front], [max(r["error"], floor) for r in front], where="post",
                color="k", lw=1, zorder=2, label="Pareto front")
        ax.axhline(TOLERANCE, color="r", ls="--", lw=0.8, label="1 % of the reference")
        ref, chk = res["reference"], res["half_dt_check"]
        ax.axvline(ref["cpu_s_per_hour"], color="grey", ls=":", lw=0.8, label="reference cost")
        ax.scatter([chk["cpu_s_per_hour"]], [max(chk["error"], floor)], marker="*", color="grey", s=80,
                   label="reference at dt/2 (vs reference)")
        for k in knobs:
            ax.scatter([], [], color=colors[k], label=k)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU s per simulated hour (one thread)")
        ax.set_ylabel(f"max relative error ({' , '.join(res['metrics'])})")
        title = (f"{res['case']}: {res['floes']} floes, {res['horizon_s'] / 3600:g} h" if res["case"] == "gyres"
                 else f"{res['case']}: {res['horizon_s']:g} s")
        ax.set_title(title)
        ax.grid(True, which="both", lw=0.3)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.legend(fontsize=7, loc="best", framealpha=0.8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"wrote {path}")


def report(res: dict) -> None:
    """Print a case's table and verdicts."""
    print(f"\n## {res['case']}\n")
    print(markdown(res))
    by_metric = "; ".join(f"in {m} alone: {v}" for m, v in res["cheapest_within_tolerance_by_metric"].items())
    print(f"\ncheapest within 1 % in both: {res['cheapest_within_tolerance']}; {by_metric}; "
          f"baseline within 1 %: {res['baseline_within_tolerance']}; cheapest within the floor "
          f"(max of 1 % and the half-dt change, per metric: "
          f"{', '.join(f'{m} {v:.1e}' for m, v in res['floors'].items())}): {res['cheapest_within_floor']}\n")


def combine(paths, out) -> None:
    """Merge the cases of several results files (e.g. the two cases run in parallel) into ``out``."""
    import json

    results, runs = [], []
    for path in paths:
        with open(path) as fh:
            data = json.load(fh)
        results.extend(data["cases"])
        runs.append({k: data[k] for k in ("command", "machine", "total_cpu_s", "total_wall_s")})
    for res in results:
        report(res)
    machine = runs[0]["machine"]
    write_json(out, {"cases": results, "tolerance": TOLERANCE, "runs": runs,
                     "total_cpu_s": sum(r["total_cpu_s"] for r in runs), "quick": False}, machine)
    plot(results, os.path.splitext(out)[0] + ".png")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: few knobs, 100 floes for 15 min, compression for 1 000 s")
    ap.add_argument("--floes", type=int, default=None, help="packed gyre scene size (default 1000; quick 100)")
    ap.add_argument("--hours", type=float, default=None, help="gyre scene horizon (default 1; quick 0.25)")
    ap.add_argument("--seconds", type=float, default=None, help="compression horizon (default 10000; quick 1000)")
    ap.add_argument("--ref-dt", type=float, default=0.25, help="reference time step, s")
    ap.add_argument("--cases", nargs="+", default=["gyres", "compression", "compression_intact"],
                    choices=["gyres", "compression", "compression_intact"])
    ap.add_argument("--out", default=None, help="results file (default results/pareto.json; quick: pareto_quick.json)")
    ap.add_argument("--combine", nargs="+", metavar="JSON",
                    help="run nothing: merge the cases of these results files into --out (tables and plot)")
    args = ap.parse_args(argv)
    if args.out is None:
        args.out = os.path.join(RESULTS, "pareto_quick.json" if args.quick else "pareto.json")
    if args.combine:
        return combine(args.combine, args.out)
    floes = args.floes or (100 if args.quick else 1000)
    hours = args.hours or (0.25 if args.quick else 1.0)
    seconds = args.seconds or (1000.0 if args.quick else 10000.0)
    machine = machine_description()
    print(machine_line(machine))
    c0, t0 = time.process_time(), time.perf_counter()
    results = []
    for case in make_cases(floes, hours, seconds, args.ref_dt, quick=args.quick):
        if case.name not in args.cases:
            continue
        res = run_case(case)
        results.append(res)
        report(res)
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    print(f"# total: {cpu:.0f} s CPU, {wall:.0f} s wall; load {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    write_json(args.out, {"cases": results, "tolerance": TOLERANCE, "total_cpu_s": cpu, "total_wall_s": wall,
                          "quick": args.quick}, machine)
    plot(results, os.path.splitext(args.out)[0] + ".png")


if __name__ == "__main__":
    main()
