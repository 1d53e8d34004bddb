"""Numbers of a nares run for the README: floe count, FSD exponent, flux through the northern gate.

    python scripts/nares_fluxes.py outputs/<date>/<time>/floesim.zarr
"""

import sys

import numpy as np
import shapely

import floesim
from floesim import analysis

# Northern entrance of the strait (model metres, scene nares): across the channel at y = 200 km,
# drawn east to west so that southward (down-strait) crossings count positive.
GATE = ((-39e3, 200e3), (-96e3, 200e3))
# The strait south of the gate, for the FSD "inside the strait".
STRAIT = shapely.box(-175e3, -385e3, 175e3, 200e3)


def main(path):
    tree = floesim.open_output(path)
    summary = analysis.summary_series(tree)
    days = summary.days.values
    gate = analysis.gate_flux(tree, *GATE)
    daily = np.floor(gate.time.values / 86400.0).astype(int)
    per_day = np.bincount(daily, weights=gate.net_area_flux.values * np.diff(tree["summary"]["time"].values))
    fsd = analysis.fit_powerlaw(floesim.floes_at(tree, -1).area)
    inside = analysis.floe_size_distribution(tree, within=STRAIT).isel(time=-1)
    n = summary.floe_count.values
    print(f"run: {days[-1]:.2f} days, floes {n[0]} -> max {n.max()} (day {days[n.argmax()]:.1f}) -> {n[-1]}; "
          f"fractures {summary.fracture_count.values[-1]:.0f}, floes under A_min dissolved "
          f"{summary.small_floes_count.values[-1]:.0f}")
    print(f"contacts: dt above stable bound on {int(summary.collision_unstable_dt_steps[-1])} of "
          f"{int(summary.collision_force_steps[-1])} steps, deep contacts {int(summary.collision_deep_contacts[-1])}, "
          f"pathological {int(summary.collision_pathological_contacts[-1])}")
    dissolved = sum(summary[name].values[-1] for name in ("dissolved_mass", "dissolved_exported_mass") if name in summary)
    print(f"dissolved ice (pieces under A_min) at the end: {dissolved / summary.total_mass.values[0]:.0%} of the initial mass")
    full = analysis.floe_size_distribution(tree)
    for d in range(int(days[-1]) + 1):
        k = min(np.searchsorted(days, d), days.size - 1)
        print(f"  day {days[k]:.2f}: floes {n[k]}, alpha {float(full.alpha[k]):.2f} ± {float(full.sigma[k]):.2f} "
              f"(x_min {float(full.x_min[k]) / 1e6:.1f} km2, n_tail {int(full.n_tail[k])})")
    print(f"FSD (all floes, last time): alpha = {fsd.alpha:.2f} ± {fsd.sigma:.2f}, x_min = {fsd.x_min / 1e6:.0f} km2, "
          f"n_tail = {fsd.n_tail}")
    print(f"FSD inside the strait: {int(inside.floe_count)} floes, alpha = {float(inside.alpha):.2f}")
    print(f"northern gate: cumulative area {float(gate.cumulative_area[-1]) / 1e6:.0f} km2, "
          f"mass {float(gate.cumulative_mass[-1]) / 1e12:.3f} Gt")
    print("area flux per day (km2/day): " + ", ".join(f"{v / 1e6:.0f}" for v in per_day))
    peak = int(np.argmax(gate.net_area_flux.values))
    print(f"peak net area flux between outputs: {gate.net_area_flux.values[peak] * 86400 / 1e6:.0f} km2/day "
          f"(day {gate.time.values[peak] / 86400:.2f})")
    # Living + exported + dissolved (analysis.summary_series; dissolved ice gone through an open
    # side is part of exported_mass).
    residual = float(abs(summary.mass_budget_residual).max() / summary.total_mass[0])
    print(f"mass budget residual (relative): {residual:.1e}")


if __name__ == "__main__":
    main(sys.argv[1])
