"""Integrators against each other: contact energy and drift accuracy per step size.

Four measures, for ``ab2``, ``symplectic_euler`` and ``verlet``:

* contact energy: a frictionless 1 km floe bouncing 20 times between two
  walls (no drag); kinetic energy after / before, for steps T/60 … T/5 of the
  contact half-period T — an exact integrator gives 1;
* drift accuracy: a floe spinning and drifting in wind over a rotating ocean
  for 6000 s; position error against a dt = 0.5 s AB2 reference;
* packed-box energy drift: 60 frictionless floes packed in a walled 20 km box,
  no drag, given random velocities; relative change of kinetic + elastic
  energy per simulated day (over 6 h), dt = 4 s and 1 s;
* angular momentum: relative change of total angular momentum after an
  oblique collision with (spring) friction at dt = T/30;
* contact onset: kinetic energy after / before a frictionless collision of
  two 4 km squares (h 1 m, ±0.2 m/s) with the default scene's stepping
  (velocity Verlet, ``run.substeps=auto``), head-on and offset by half a side
  (the floes spin off with 78 % of the energy in rotation), over eight onset
  phases (the initial gap shifted by eighths of the closing in one
  ``run.dt``), at ``run.dt`` 3 s (the default scene's) and 4.6 s (the
  contact's sub-step then at 0.9 of its bound), for each
  ``run.substeps_headroom`` in 0.225, 0.45, 0.9 (the default); then the worst
  phase's error for ``run.substeps`` 1 … 16 and its order of convergence.
  The offset case's error is taken from its converged value (``run.substeps``
  64): the contact force between two rotating floes is not exactly
  conservative (a loss of 2.6e-3 of the energy at E = 5e7 Pa, scaling as the
  penetration, 1/sqrt(E)), which no step size changes.

    python benchmarks/bench_integrators.py            # everything, writes the results file
    python benchmarks/bench_integrators.py --onset    # the contact-onset tables only (prints, writes nothing)

Prints markdown tables and writes benchmarks/results/integrators.json.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402

import floesim  # noqa: E402
from _common import machine_description, machine_line, write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "integrators.json"
INTEGRATORS = ("ab2", "symplectic_euler", "verlet")
WALLS = [f"domain.{s}.type=wall" for s in ("north", "south", "east", "west")]


def square(cx, cy, side):
    h = side / 2
    return np.array([[cx - h, cy - h], [cx + h, cy - h], [cx + h, cy + h], [cx - h, cy + h]])


def contact_half_period(L=1000.0, h=1.0, E=5e7, rho=920.0):
    """Half-period of a square floe in edge contact with a wall: k = E h / L * L, m = rho h L²."""
    return np.pi * np.sqrt(rho * h * L * L / (E * h))


def simulation(overrides, polygon, **kw):
    cfg = floesim.compose(["floes.count=0", "run.progress=false", *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add([polygon], 1.0, **kw)
    return floesim.Simulation(cfg, state=state, output=False)


def bounce_energy(integrator, dt, bounces=20):
    sim = simulation(["drag=none", "ocean=none", "atmos=none", "domain.x0=-1000", "domain.x1=1000", "domain.y0=-5000",
                      "domain.y1=5000", *WALLS, "collision.friction=none", "collision.stable_dt_safety=10",
                      "run.substeps=1", f"run.dt={dt}", f"integrator={integrator}"], square(0, 0, 1000), u=0.3)
    ke0 = sim.state.kinetic_energy()
    try:
        sim.run(int(round(bounces * (1000 / 0.3) / dt)))
    except floesim.InstabilityError as err:
        return f"unstable at t = {err.time:.0f} s"
    return sim.state.kinetic_energy() / ke0


def drift_position(integrator, dt, t_end=6000.0):
    sim = simulation(["collision=none", "atmos=uniform", "atmos.u=15", "atmos.v=-5", "ocean=rotation",
                      "ocean.rate=1e-4", "domain.x0=-1e6", "domain.x1=1e6", "domain.y0=-1e6", "domain.y1=1e6",
                      *WALLS, "run.substeps=1", f"run.dt={dt}", f"integrator={integrator}"], square(300, -200, 800), u=-0.3, omega=2e-4)
    sim.run(int(round(t_end / dt)))
    return np.array([sim.state.x[0], sim.state.y[0]])


def packed_box_energy_drift(integrator, dt, hours=6.0):
    """Relative drift of kinetic plus elastic (overlap) energy per day in a frictionless packed box."""
    cfg = floesim.compose(["floes.count=60", "floes.concentration=0.9", "floes.relax=3", "domain.x0=0",
                           "domain.x1=20000", "domain.y0=0", "domain.y1=20000", *WALLS, "drag=none", "ocean=none",
                           "atmos=none", "collision.friction=none", "run.substeps=1", "run.progress=false",
                           f"run.dt={dt}", f"integrator={integrator}", "run.seed=4"])
    sim = floesim.Simulation(cfg, output=False)
    rng = np.random.default_rng(1)
    sim.state.u[:] = rng.normal(0, 0.05, sim.state.n)
    sim.state.v[:] = rng.normal(0, 0.05, sim.state.n)
    col = sim.plugins[[p.key for p in sim.plugins].index("collision")]

    def energy():
        regions, pairs = col._find_contacts(sim.state)[:2]
        # Elastic energy of an overlap region: K A^2 / (2 c) (the work of F = K A over depth A / c).
        i, j = pairs[0][regions.pair], pairs[1][regions.pair]
        s = sim.state
        n = s.n
        ri = np.sqrt(s.area[i])
        floe_j = j < n
        jj = np.where(floe_j, j, 0)
        K = np.where(floe_j, col.params.E * s.h[i] * s.h[jj] / (s.h[i] * np.sqrt(s.area[jj]) + s.h[jj] * ri),
                     col.params.E * s.h[i] / ri)
        c = np.where(regions.chord > 0, regions.chord, np.sqrt(regions.area))
        return s.kinetic_energy() + float(np.sum(K * regions.area ** 2 / (2 * c)))

    e0 = energy()
    try:
        sim.run(int(round(hours * 3600 / dt)))
    except floesim.InstabilityError as err:
        return f"unstable at t = {err.time:.0f} s"
    return (energy() - e0) / e0 * 24 / hours


def oblique_angular_momentum(integrator):
    T = np.pi * np.sqrt((920.0 * 1e6 / 2) / (5e7 / 2000 * 1000))
    cfg = floesim.compose(["floes.count=0", "drag=none", "ocean=none", "atmos=none", "domain.x0=-1e6", "domain.x1=1e6",
                           "domain.y0=-1e6", "domain.y1=1e6", *WALLS, "collision.friction=spring", "run.substeps=1",
                           "run.progress=false", f"run.dt={T / 30}", f"integrator={integrator}"])
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(-520, 0, 1000), square(520, 300, 1000)], 1.0, u=[0.5, -0.5], v=[0.05, 0.0])
    sim = floesim.Simulation(cfg, state=state, output=False)
    L0 = state.angular_momentum()
    sim.run(400)
    return abs(state.angular_momentum() - L0) / abs(L0)


ONSET_SIDE, ONSET_SPEED = 4000.0, 0.2  # m, m/s (each floe)
ONSET_OFFSET = {"head_on": 0.0, "offset": 2000.0}  # m, lateral offset of the second floe
ONSET_PHASES = np.arange(8) / 8
ONSET_DTS = (3.0, 4.6)  # s: the default scene's run.dt; one whose contact sub-step is 0.9 of the bound
HEADROOMS = (0.225, 0.45, 0.9)  # 0.9: the default
CONVERGENCE_SUBSTEPS = (1, 2, 4, 8, 16)


def onset_collision(offset, phase, overrides=(), dt=3.0, phase_of=None):
    """Kinetic energy after / before, and the largest |ω| after, of a frictionless collision of two
    ONSET_SIDE squares closing at 2 ONSET_SPEED, the second offset by ``offset`` (m) across the
    line of approach; the default scene's stepping with ``overrides``.  The initial gap is 4 steps
    of closing plus ``phase`` of ``phase_of`` (s, default ``dt``) of closing; the run ends once the
    contact has ended."""
    L, speed = ONSET_SIDE, ONSET_SPEED
    cfg = floesim.compose(["scene=default", "floes.count=0", "drag=none", "ocean=none", "atmos=none",
                           "collision.mu=0", "run.progress=false", f"run.dt={dt}", *overrides])
    gap = 2 * speed * (4 * dt + phase * (phase_of or dt))
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(-(L + gap) / 2, 0, L), square((L + gap) / 2, offset, L)], 1.0, u=[speed, -speed])
    sim = floesim.Simulation(cfg, state=state, output=False)
    col = sim.plugins[[p.key for p in sim.plugins].index("collision")]
    ke0 = state.kinetic_energy()
    touched = False
    for _ in range(int(2000 / dt)):
        sim.step()
        touching = col.contacts.any
        if touched and not touching:
            break
        touched |= touching
    else:
        raise RuntimeError("the contact did not end within 2000 s")
    return state.kinetic_energy() / ke0, float(np.abs(state.omega).max()), sim.substeps.largest


def onset_tables():
    """The contact-onset sweep (see the module docstring), as a dict for the results file."""
    reference = {case: onset_collision(off, 0.0, ["run.substeps=64"])[0] for case, off in ONSET_OFFSET.items()}
    sweep = []
    for case, offset in ONSET_OFFSET.items():
        for dt in ONSET_DTS:
            for headroom in HEADROOMS:
                runs = [onset_collision(offset, p, [f"run.substeps_headroom={headroom}"], dt=dt) for p in ONSET_PHASES]
                errors = [r[0] - reference[case] for r in runs]
                sweep.append({"case": case, "run_dt_s": dt, "headroom": headroom,
                              "substeps_max": max(r[2] for r in runs), "omega_after": runs[0][1],
                              "energy_ratio": [r[0] for r in runs], "energy_error": errors,
                              "max_abs_error": max(map(abs, errors))})
    convergence = []
    for case, offset in ONSET_OFFSET.items():
        previous = None
        for n in CONVERGENCE_SUBSTEPS:
            h = 3.0 / n
            errors = [onset_collision(offset, p, [f"run.substeps={n}"], phase_of=h)[0] - reference[case]
                      for p in ONSET_PHASES]
            worst = max(map(abs, errors))
            order = None if previous is None or worst == 0 else float(np.log2(previous / worst))
            convergence.append({"case": case, "substep_s": h, "omega_dt": h * contact_frequency(), "worst_abs_error": worst,
                                "order": order})
            previous = worst
    return {"converged_energy_ratio": reference, "phases": ONSET_PHASES.tolist(), "sweep": sweep,
            "convergence": convergence}


def contact_frequency(L=ONSET_SIDE, h=1.0, E=5e7, rho=920.0):
    """ω of the head-on edge contact: stiffness K L, K = E h / (2 L), reduced mass rho h L² / 2 (rad/s)."""
    return float(np.sqrt((E * h / (2 * L) * L) / (rho * h * L * L / 2)))


def print_onset(onset):
    ref = onset["converged_energy_ratio"]
    print(f"\ncontact onset: energy after / before minus its converged value ({ref['head_on'] - 1:+.1e} head-on, "
          f"{ref['offset'] - 1:+.2e} offset: the model's, at run.substeps=64), by onset phase (eighths of the "
          f"closing in one run.dt):\n")
    phases = " | ".join(f"{p:g}" for p in onset["phases"])
    print(f"| case | run.dt (s) | headroom | sub-steps (max) | {phases} | max abs |")
    print("|---" * (5 + len(onset["phases"])) + "|")
    for r in onset["sweep"]:
        cells = " | ".join(f"{e:+.1e}" for e in r["energy_error"])
        print(f"| {r['case']} | {r['run_dt_s']:g} | {r['headroom']:g}{' (default)' if r['headroom'] == 0.9 else ''} | "
              f"{r['substeps_max']} | {cells} | {r['max_abs_error']:.1e} |")
    print("\nconvergence: worst of the eight onset phases (of the sub-step) for run.substeps = 1 ... 16 at run.dt = 3 s:\n")
    print("| case | sub-step (s) | ω h | worst abs error | order |\n|---|---|---|---|---|")
    for r in onset["convergence"]:
        order = "" if r["order"] is None else f"{r['order']:.2f}"
        print(f"| {r['case']} | {r['substep_s']:g} | {r['omega_dt']:.3f} | {r['worst_abs_error']:.2e} | {order} |")


def main():
    if "--onset" in sys.argv[1:]:
        print_onset(onset_tables())
        return
    machine = machine_description()
    print(machine_line(machine))
    T = contact_half_period()
    rows = []
    for frac in (60, 30, 15, 10, 5):
        row = {"dt_over_T": 1 / frac, "dt_s": T / frac}
        for integ in INTEGRATORS:
            row[f"{integ}_energy_ratio"] = bounce_energy(integ, T / frac)
        rows.append(row)
    ref = drift_position("ab2", 0.5)
    drift = []
    for dt in (40.0, 20.0, 10.0):
        row = {"dt_s": dt}
        for integ in INTEGRATORS:
            row[f"{integ}_position_error_m"] = float(np.linalg.norm(drift_position(integ, dt) - ref))
        drift.append(row)
    packed = []
    for dt in (4.0, 1.0):
        row = {"dt_s": dt}
        for integ in INTEGRATORS:
            row[f"{integ}_energy_drift_per_day"] = packed_box_energy_drift(integ, dt)
        packed.append(row)
    angular = {integ: oblique_angular_momentum(integ) for integ in INTEGRATORS}
    print(f"\ncontact energy after 20 wall bounces (half-period T = {T:.1f} s):\n")
    head = " | ".join(INTEGRATORS)
    rule = "|---" * (len(INTEGRATORS) + 1) + "|"

    def cell(v, fmt):
        return v if isinstance(v, str) else format(v, fmt)

    print(f"| dt / T | {head} |\n{rule}")
    for r in rows:
        cells = " | ".join(cell(r[f"{i}_energy_ratio"], ".4f") for i in INTEGRATORS)
        print(f"| 1/{round(1 / r['dt_over_T'])} | {cells} |")
    print("\ndrift position error after 6000 s (m):\n")
    print(f"| dt (s) | {head} |\n{rule}")
    for r in drift:
        print(f"| {r['dt_s']:g} | " + " | ".join(f"{r[f'{i}_position_error_m']:.3g}" for i in INTEGRATORS) + " |")
    print("\npacked frictionless box (60 floes): energy drift per day:\n")
    print(f"| dt (s) | {head} |\n{rule}")
    for r in packed:
        print(f"| {r['dt_s']:g} | " + " | ".join(cell(r[f"{i}_energy_drift_per_day"], "+.2%") for i in INTEGRATORS) + " |")
    print("\noblique collision with spring friction, dt = T/30: |dL/L| = "
          + ", ".join(f"{i} {angular[i]:.2e}" for i in INTEGRATORS))
    onset = onset_tables()
    print_onset(onset)
    write_json(str(RESULTS), {"benchmark": "integrators", "contact_energy": rows, "drift": drift,
                              "packed_box_energy_drift_per_day": packed, "oblique_angular_momentum": angular,
                              "contact_onset": onset}, machine)


if __name__ == "__main__":
    main()
