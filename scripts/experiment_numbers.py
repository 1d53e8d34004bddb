"""The README's reproduction-table numbers for the compression sweep and the winter run.

    python scripts/experiment_numbers.py compression multirun/<date>/<time>   # the sweep directory
    python scripts/experiment_numbers.py compression a.zarr,b.zarr            # or its stores
    python scripts/experiment_numbers.py winter outputs/<date>/<time>/floesim.zarr
    python scripts/nares_fluxes.py outputs/<date>/<time>/floesim.zarr        # nares

Compression: per job, floe count (start, maximum and when, end), fractures and
small-floe removals, ice area (sum of floe areas) start -> end, domain-mean sigma_yy
from /grid (end and time mean).  Winter: per simulated day, floe count, FSD exponent
(fit_powerlaw of floe areas), area-weighted mean and std thickness and the ITD's modes.
Both print the mass budget residual (living + exported + dissolved - thermo - packing).
"""

import pathlib
import sys

import numpy as np

import floesim
from floesim.analysis import statistics as analysis

def budget_residual(summary):
    """Max relative drift of the mass budget (kg / kg): ``analysis.summary_series``' residual
    (living + exported + dissolved - thermo - packing) over the initial living mass."""
    return float(np.abs(summary.mass_budget_residual.values).max() / float(summary.total_mass[0]))


def ice_area(tree):
    """Sum of floe areas (m2) at every output time."""
    return np.bincount(analysis._time_index(tree), weights=tree["floes"]["area"].values,
                       minlength=tree["summary"].sizes["time"])


def mohr_coulomb_margin(tree, q=5.2, sigma_c=2.5e5, cap_pressure=20375.0):
    """Per floe at the last output: median sigma1/sigma2 of the accumulated stress (fracture's measure),
    the largest (q sigma1 - sigma2) / sigma_c (the Coulomb side: a floe fails above 1) and the largest
    mean compression over the cap's (-(sigma1 + sigma2)/2 / p_cap, likewise)."""
    from floesim.plugins.fracture import principal_stresses
    from floesim.plugins.fracture.criteria import MohrCoulomb

    last = floesim.floes_at(tree, -1)
    s1, s2 = principal_stresses(np.asarray(last.stress_accumulated.values, dtype=float).reshape(-1, 2, 2))
    both = (s1 < 0) & (s2 < 0)
    margin = (q * s1 - s2) / sigma_c
    cap = -(s1 + s2) / 2 / MohrCoulomb(q, sigma_c, cap_pressure).cap_pressure
    return (f"last output: {both.mean():.0%} of floes with both principal stresses compressive, median "
            f"sigma1/sigma2 {np.median(s1[both] / s2[both]):.2f}, median sigma1 {np.median(s1) / 1e3:.0f} kPa, "
            f"sigma2 {np.median(s2) / 1e3:.0f} kPa; max (q sigma1 - sigma2)/sigma_c {margin.max():.2f}, "
            f"max mean compression / cap {cap.max():.2f}")


def compression(sweep_dir):
    """``sweep_dir``: a multirun directory (jobs 0, 1, ... each with floesim.zarr) or a list of stores."""
    paths = sweep_dir.split(",") if sweep_dir.endswith(".zarr") else [
        job / "floesim.zarr" for job in sorted(p for p in pathlib.Path(sweep_dir).iterdir() if p.name.isdigit())]
    for path in paths:
        tree = floesim.open_output(path)
        s = analysis.summary_series(tree)
        E = float(tree.attrs["config"].split("E: ")[1].split()[0])
        n = s.floe_count.values
        area = ice_area(tree)
        syy = tree["grid"]["stress_yy"].mean(("x", "y")).values
        print(f"E = {E:.2g} Pa: t = 0..{s.time.values[-1]:.0f} s; floes {n[0]} -> max {n.max()} at "
              f"{s.time.values[n.argmax()]:.0f} s -> {n[-1]}; fractures {s.fracture_count.values[-1]:.0f}, "
              f"small floes removed {s.small_floes_count.values[-1]:.0f}; ice area {area[0] / 1e6:.1f} -> "
              f"{area[-1] / 1e6:.1f} km2; mean sigma_yy {syy[-1] / 1e3:.0f} kPa at the end, "
              f"{syy.mean() / 1e3:.0f} kPa time mean; budget residual {budget_residual(s):.1e}")
        fractured = s.fracture_count.values > 0
        first = f"{s.time.values[fractured.argmax()]:.0f} s" if fractured.any() else "none"
        print(f"    first fracture at {first}; dt above stable bound on {int(s.collision_unstable_dt_steps[-1])} of "
              f"{int(s.collision_force_steps[-1])} steps; sub-steps max {int(s.substeps_max.max())}; "
              f"kinetic energy at the end {float(s.kinetic_energy[-1]):.2e} J")
        print("    " + mohr_coulomb_margin(tree))


def winter(path):
    tree = floesim.open_output(path)
    s = analysis.summary_series(tree)
    itd = analysis.thickness_distribution(tree, bins=np.arange(0.0, 3.0001, 0.05))
    fsd = analysis.floe_size_distribution(tree)
    days = s.days.values
    picks = np.unique([np.searchsorted(days, d) for d in np.arange(0, days[-1] + 1e-9, 0.25)])
    for k in picks:
        g = itd.g.values[k]
        modes = [f"{itd.h.values[i]:.2f}" for i in range(1, g.size - 1)
                 if g[i] >= g[i - 1] and g[i] > g[i + 1] and itd.area_fraction.values[k, i] > 0.03]
        print(f"day {days[k]:.2f}: floes {int(s.floe_count[k])}, alpha {float(fsd.alpha[k]):.2f} ± "
              f"{float(fsd.sigma[k]):.2f} (x_min {float(fsd.x_min[k]) / 1e6:.1f} km2, n_tail {int(fsd.n_tail[k])}), "
              f"h mean {float(itd['mean'][k]):.3f} m std {float(itd['std'][k]):.3f} m, ITD modes (m) {modes}")
    print(f"budget residual {budget_residual(s):.1e}")
    conc = tree["grid"]["concentration"].mean(("x", "y")).values
    dissolved = s.dissolved_mass.values + s.dissolved_exported_mass.values
    for d in range(int(days[-1]) + 1):
        k = min(np.searchsorted(days, d), days.size - 1)
        print(f"day {days[k]:.2f}: concentration {conc[k]:.2f}, dissolved / (living + dissolved) mass "
              f"{dissolved[k] / (dissolved[k] + s.total_mass.values[k]):.0%}")
    counts = {name: int(s[name].values[-1]) for name in
              ("fracture_count", "ridging_count", "welding_count", "corner_grinding_count", "packing_floes_added",
               "small_floes_count", "ridging_refused_holes", "welding_refused_holes") if name in s}
    print(f"at day {days[-1]:.2f} ({int(s.iteration[-1])} steps): " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    print(f"dt above stable bound on {int(s.collision_unstable_dt_steps[-1])} of {int(s.collision_force_steps[-1])} "
          f"steps; deep contacts {int(s.collision_deep_contacts[-1])}")


if __name__ == "__main__":
    {"compression": compression, "winter": winter}[sys.argv[1]](sys.argv[2])
