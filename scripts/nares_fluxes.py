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
    print(f"run: {days[-1]:.2f} days, floes {int(summary.floe_count[0])} -> {int(summary.floe_count[-1])}")
    print(f"FSD (all floes, last time): alpha = {fsd.alpha:.2f} ± {fsd.sigma:.2f}, x_min = {fsd.x_min / 1e6:.0f} km2, "
          f"n_tail = {fsd.n_tail}")
    print(f"FSD inside the strait: {int(inside.floe_count)} floes, alpha = {float(inside.alpha):.2f}")
    print(f"northern gate: cumulative area {float(gate.cumulative_area[-1]) / 1e6:.0f} km2, "
          f"mass {float(gate.cumulative_mass[-1]) / 1e12:.3f} Gt")
    print("area flux per day (km2/day): " + ", ".join(f"{v / 1e6:.0f}" for v in per_day))
    # Living + exported + dissolved (held on the grid or gone through an open side).
    budget = summary.total_mass + summary.exported_mass
    for name in ("dissolved_mass", "dissolved_exported_mass"):
        if name in summary:
            budget = budget + summary[name]
    print(f"mass budget residual (relative): {float(abs(budget - budget[0]).max() / budget[0]):.1e}")


if __name__ == "__main__":
    main(sys.argv[1])
