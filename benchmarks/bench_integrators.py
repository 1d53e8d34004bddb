"""Integrators against each other: contact energy and drift accuracy per step size.

Two measures, for ``ab2`` and ``symplectic_euler``:

* contact energy: a frictionless 1 km floe bouncing 20 times between two
  walls (no drag); kinetic energy after / before, for steps T/60 … T/5 of the
  contact half-period T — an exact integrator gives 1;
* drift accuracy: a floe spinning and drifting in wind over a rotating ocean
  for 6000 s; position error against a dt = 0.5 s AB2 reference.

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
INTEGRATORS = ("ab2", "symplectic_euler")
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
                      f"run.dt={dt}", f"integrator={integrator}"], square(0, 0, 1000), u=0.3)
    ke0 = sim.state.kinetic_energy()
    try:
        sim.run(int(round(bounces * (1000 / 0.3) / dt)))
    except floesim.InstabilityError as err:
        return f"unstable at t = {err.time:.0f} s"
    return sim.state.kinetic_energy() / ke0


def drift_position(integrator, dt, t_end=6000.0):
    sim = simulation(["collision=none", "atmos=uniform", "atmos.u=15", "atmos.v=-5", "ocean=rotation",
                      "ocean.rate=1e-4", "domain.x0=-1e6", "domain.x1=1e6", "domain.y0=-1e6", "domain.y1=1e6",
                      *WALLS, f"run.dt={dt}", f"integrator={integrator}"], square(300, -200, 800), u=-0.3, omega=2e-4)
    sim.run(int(round(t_end / dt)))
    return np.array([sim.state.x[0], sim.state.y[0]])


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
    print(f"\ncontact energy after 20 wall bounces (half-period T = {T:.1f} s):\n")
    print("| dt / T | ab2 KE ratio | symplectic_euler KE ratio |\n|---|---|---|")
    for r in rows:
        cells = [v if isinstance(v, str) else f"{v:.4f}" for v in (r["ab2_energy_ratio"], r["symplectic_euler_energy_ratio"])]
        print(f"| 1/{round(1 / r['dt_over_T'])} | {cells[0]} | {cells[1]} |")
    print("\ndrift position error after 6000 s (m):\n")
    print("| dt (s) | ab2 | symplectic_euler |\n|---|---|---|")
    for r in drift:
        print(f"| {r['dt_s']:g} | {r['ab2_position_error_m']:.3g} | {r['symplectic_euler_position_error_m']:.3g} |")
    write_json(str(RESULTS), {"benchmark": "integrators", "contact_energy": rows, "drift": drift}, machine)


if __name__ == "__main__":
    main()
