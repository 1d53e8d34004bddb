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
  oblique collision with (spring) friction at dt = T/30.

    python benchmarks/bench_integrators.py

Prints a markdown table and writes benchmarks/results/integrators.json.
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
        sim.pm.hook.floesim_add_forces  # contacts of the current state
        regions, pairs, _ = col._find_contacts(sim.state)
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


def main():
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
    write_json(str(RESULTS), {"benchmark": "integrators", "contact_energy": rows, "drift": drift,
                              "packed_box_energy_drift_per_day": packed, "oblique_angular_momentum": angular},
               machine)


if __name__ == "__main__":
    main()
