"""Statistics of a floesim run, computed from its output store alone.

Every function takes the :class:`xarray.DataTree` of :func:`floesim.open_output`
(or a store path) and works on the flat ``/floes`` record arrays at once
(output times are contiguous row ranges, see :mod:`floesim.output`), so it
costs one pass over the store whatever the number of output times.

* :func:`fit_powerlaw` — exponent of a power-law tail by maximum likelihood,
  ``x_min`` by the Kolmogorov–Smirnov criterion (Clauset, Shalizi & Newman 2009).
* :func:`floe_size_distribution` — that fit of floe areas at every output time,
  optionally for the floes whose centroid lies inside a polygon (e.g. a strait).
* :func:`thickness_distribution` — area-weighted ice thickness histogram, mean
  and standard deviation at every output time.
* :func:`gate_flux` — ice area and mass crossing a line segment, per unit time, by sign.
* :func:`summary_series` — the ``/summary`` time series with time in days and
  the mass budget.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

__all__ = ["PowerLawFit", "fit_powerlaw", "floe_size_distribution", "floe_sizes", "thickness_distribution",
           "gate_flux", "summary_series", "record_slices"]


# ---------------------------------------------------------------- power laws
@dataclass(frozen=True)
class PowerLawFit:
    """A continuous power-law tail ``p(x) = (alpha - 1) / x_min * (x / x_min)**(-alpha)`` for ``x >= x_min``.

    ``sigma`` is the standard error of ``alpha`` (``(alpha - 1) / sqrt(n_tail)``),
    ``ks_distance`` the Kolmogorov–Smirnov distance between the tail's empirical
    and fitted distribution functions, ``n_tail`` the number of values ``>= x_min``.
    """

    alpha: float
    sigma: float
    x_min: float
    n_tail: int
    ks_distance: float

    def pdf(self, x):
        """The fitted probability density (per unit of ``x``) of the tail, at ``x >= x_min``."""
        x = np.asarray(x, dtype=float)
        return (self.alpha - 1.0) / self.x_min * (x / self.x_min) ** (-self.alpha)


NAN_FIT = PowerLawFit(math.nan, math.nan, math.nan, 0, math.nan)


@numba.njit(cache=True)
def _ks_scan(x, log_x, candidates, min_tail):
    """For each candidate start index ``i`` of the sorted values ``x``: the MLE exponent
    of the tail ``x[i:]`` and its KS distance.  O(n) per candidate, no allocation."""
    n = x.size
    alphas = np.full(candidates.size, np.nan)
    distances = np.full(candidates.size, np.inf)
    # suffix[i] = sum(log x[i:])
    suffix = np.zeros(n + 1)
    for k in range(n - 1, -1, -1):
        suffix[k] = suffix[k + 1] + log_x[k]
    for c in range(candidates.size):
        i = candidates[c]
        m = n - i
        if m < min_tail:
            continue
        s = suffix[i] - m * log_x[i]
        if s <= 0.0:
            continue
        alpha = 1.0 + m / s
        alphas[c] = alpha
        d = 0.0
        for j in range(i, n):
            model = 1.0 - math.exp((1.0 - alpha) * (log_x[j] - log_x[i]))
            # The empirical CDF steps from (j - i)/m to (j - i + 1)/m at x[j]: the sup distance is at a step.
            d = max(d, abs((j - i + 1) / m - model), abs((j - i) / m - model))
        distances[c] = d
    return alphas, distances


def fit_powerlaw(values, *, x_min: float | None = None, min_tail: int = 10) -> PowerLawFit:
    """Fit a continuous power law ``pdf ∝ x**(-alpha)`` to the tail ``x >= x_min`` of ``values``.

    ``alpha`` is the maximum-likelihood estimate ``1 + n / Σ ln(x_i / x_min)``
    with standard error ``sigma = (alpha - 1) / sqrt(n)``; unless given,
    ``x_min`` is the data value that minimises the Kolmogorov–Smirnov distance
    between the tail and its fit (Clauset, Shalizi & Newman 2009, SIAM Rev. 51,
    eq. 3.1 and section 3.3), among values leaving at least ``min_tail`` points
    in the tail (shorter tails give KS distances that are small by chance).
    Non-finite and non-positive values are ignored.  Fewer than ``min_tail``
    usable values give a fit of NaNs.

    Floe sizes: pass areas for the area FSD (the paper's exponent ≈ 2 for
    Nares Strait, 3 for winter), ``sqrt(area)`` for the size-based one.
    """
    x = np.asarray(values, dtype=float).ravel()
    x = np.sort(x[np.isfinite(x) & (x > 0)])
    if min_tail < 2:
        raise ValueError(f"min_tail: must be >= 2, got {min_tail}")
    if x.size < min_tail:
        return NAN_FIT
    log_x = np.log(x)
    if x_min is not None:
        start = int(np.searchsorted(x, x_min, side="left"))
        if x.size - start < 2:
            return NAN_FIT
        candidates = np.array([start], dtype=np.int64)
        alphas, distances = _ks_scan(x, log_x, candidates, 2)
        best = 0
        x_min_used = float(x_min)
        # alpha of the given x_min (not the smallest value above it).
        m = x.size - start
        alpha = 1.0 + m / float(np.sum(log_x[start:] - math.log(x_min)))
    else:
        # The first index of every distinct value.
        candidates = np.flatnonzero(np.r_[True, x[1:] != x[:-1]]).astype(np.int64)
        alphas, distances = _ks_scan(x, log_x, candidates, min_tail)
        if not np.isfinite(distances).any():
            return NAN_FIT
        best = int(np.argmin(distances))
        start = int(candidates[best])
        x_min_used = float(x[start])
        m = x.size - start
        alpha = float(alphas[best])
    return PowerLawFit(alpha=float(alpha), sigma=float((alpha - 1.0) / math.sqrt(m)), x_min=x_min_used,
                       n_tail=int(m), ks_distance=float(distances[best]))


# ---------------------------------------------------------------- the store
def _tree(tree_or_path):
    from .output import open_output

    if isinstance(tree_or_path, (str, bytes)) or hasattr(tree_or_path, "__fspath__"):
        return open_output(tree_or_path)
    return tree_or_path


def record_slices(tree) -> tuple[np.ndarray, np.ndarray]:
    """``(start, count)`` of every output time's rows in ``/floes``."""
    summary = tree["summary"]
    return np.asarray(summary["record_start"].values, dtype=np.int64), np.asarray(summary["floe_count"].values,
                                                                                  dtype=np.int64)


def _time_index(tree) -> np.ndarray:
    """The output-time index of every ``/floes`` record."""
    start, count = record_slices(tree)
    return np.repeat(np.arange(start.size), count)


def _floe_column(tree, name) -> np.ndarray:
    start, count = record_slices(tree)
    stop = int(start[-1] + count[-1]) if start.size else 0
    return np.asarray(tree["floes"][name].values[:stop])


def within_polygon(within):
    """A region to count floes in: a shapely polygon, an ``(n, 2)`` vertex array (m), or a box
    ``[x0, x1, y0, y1]`` (m, the ``floes.region`` convention)."""
    import shapely

    if isinstance(within, shapely.Geometry):
        return within
    values = np.asarray(within, dtype=float)
    if values.shape == (4,):
        x0, x1, y0, y1 = values
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"within: a box is [x0, x1, y0, y1] with x1 > x0 and y1 > y0, got {list(values)}")
        return shapely.box(x0, y0, x1, y1)
    if values.ndim != 2 or values.shape[1] != 2 or values.shape[0] < 3:
        raise ValueError(f"within: a box [x0, x1, y0, y1] or (n >= 3, 2) vertices, got shape {values.shape}")
    return shapely.Polygon(values)


def _inside(polygon, x, y) -> np.ndarray:
    import shapely

    if polygon is None:
        return np.ones(x.shape, dtype=bool)
    if not isinstance(polygon, shapely.Geometry):
        polygon = within_polygon(polygon)
    return shapely.contains_xy(polygon, x, y)


def _times(tree) -> np.ndarray:
    return np.asarray(tree["summary"]["time"].values, dtype=float)


def floe_sizes(tree, index: int, *, within=None, variable: str = "area") -> np.ndarray:
    """Values of ``variable`` (default floe area, m²) of the floes at output time ``index``,
    those whose centroid lies inside ``within`` (a shapely polygon or an (n, 2) vertex array) if given."""
    tree = _tree(tree)
    start, count = record_slices(tree)
    rows = slice(int(start[index]), int(start[index] + count[index]))
    floes = tree["floes"]
    values = np.asarray(floes[variable].values[rows])
    keep = _inside(within, np.asarray(floes["x"].values[rows]), np.asarray(floes["y"].values[rows]))
    return values[keep]


def floe_size_distribution(tree, *, within=None, variable: str = "area", min_tail: int = 10):
    """The power-law fit of floe ``variable`` (default area, m²) at every output time.

    Returns an :class:`xarray.Dataset` on ``time`` with ``alpha`` (pdf ∝
    area^-alpha), ``sigma``, ``x_min``, ``n_tail``, ``ks_distance`` and
    ``floe_count`` (floes counted: inside ``within`` if given, see :func:`floe_sizes`).
    Times with fewer than ``min_tail`` floes hold NaN.
    """
    import xarray as xr

    tree = _tree(tree)
    values = _floe_column(tree, variable)
    inside = _inside(within, _floe_column(tree, "x"), _floe_column(tree, "y"))
    which = _time_index(tree)[inside]
    values = values[inside]
    n_time = _times(tree).size
    bounds = np.searchsorted(which, np.arange(n_time + 1))
    fits = [fit_powerlaw(values[bounds[k]:bounds[k + 1]], min_tail=min_tail) for k in range(n_time)]
    units = tree["floes"][variable].attrs.get("units", "")
    data = {
        "alpha": ([f.alpha for f in fits], {"units": "1", "long_name": f"power-law exponent of the {variable} pdf"}),
        "sigma": ([f.sigma for f in fits], {"units": "1", "long_name": "standard error of alpha"}),
        "x_min": ([f.x_min for f in fits], {"units": units, "long_name": f"lower bound of the power-law {variable} tail"}),
        "n_tail": ([f.n_tail for f in fits], {"units": "1", "long_name": "floes in the tail"}),
        "ks_distance": ([f.ks_distance for f in fits], {"units": "1", "long_name": "Kolmogorov-Smirnov distance"}),
        "floe_count": (np.diff(bounds), {"units": "1", "long_name": "floes counted"}),
    }
    return xr.Dataset({k: ("time", np.asarray(v), a) for k, (v, a) in data.items()},
                      coords={"time": ("time", _times(tree), {"units": "s", "long_name": "model time"})})


def thickness_distribution(tree, bins=None, *, within=None):
    """Area-weighted ice thickness distribution at every output time.

    ``bins``: thickness bin edges (m); default 40 equal bins from 0 to the
    largest thickness of the run.  Returns an :class:`xarray.Dataset` with
    ``g(time, h)`` (m⁻¹, the area fraction of ice per unit thickness: Σ g Δh = 1
    over the bins), ``area_fraction(time, h)``, ``mean`` and ``std`` (m,
    area-weighted, from the floes themselves, not the bins) and ``ice_area`` (m²).
    """
    import xarray as xr

    tree = _tree(tree)
    h = _floe_column(tree, "h")
    area = _floe_column(tree, "area")
    inside = _inside(within, _floe_column(tree, "x"), _floe_column(tree, "y"))
    which = _time_index(tree)
    h, area, which = h[inside], area[inside], which[inside]
    n_time = _times(tree).size
    if bins is None:
        top = float(h.max()) if h.size else 1.0
        bins = np.linspace(0.0, top * (1 + 1e-9) if top > 0 else 1.0, 41)
    bins = np.asarray(bins, dtype=float)
    hist, _, _ = np.histogram2d(which, h, bins=(np.arange(n_time + 1) - 0.5, bins), weights=area)
    ice_area = np.bincount(which, weights=area, minlength=n_time)
    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = hist / ice_area[:, None]
        mean = np.bincount(which, weights=area * h, minlength=n_time) / ice_area
        var = np.bincount(which, weights=area * (h - mean[which]) ** 2, minlength=n_time) / ice_area
    centres = 0.5 * (bins[1:] + bins[:-1])
    return xr.Dataset(
        {
            "g": (("time", "h"), fraction / np.diff(bins), {"units": "m-1", "long_name": "thickness distribution (area-weighted pdf)"}),
            "area_fraction": (("time", "h"), fraction, {"units": "1", "long_name": "fraction of ice area in the bin"}),
            "mean": ("time", mean, {"units": "m", "long_name": "area-weighted mean thickness"}),
            "std": ("time", np.sqrt(var), {"units": "m", "long_name": "area-weighted thickness standard deviation"}),
            "ice_area": ("time", ice_area, {"units": "m2", "long_name": "ice area counted"}),
        },
        coords={"time": ("time", _times(tree), {"units": "s", "long_name": "model time"}),
                "h": ("h", centres, {"units": "m", "long_name": "bin centre thickness"}),
                "h_edges": ("h_edge", bins, {"units": "m", "long_name": "bin edges"})},
    )


def _domain_periods(tree):
    """Periods (m) of the periodic directions of the run's domain (None when not periodic)."""
    from omegaconf import OmegaConf

    text = tree.attrs.get("config", "")
    if not text:
        return None, None
    dom = OmegaConf.create(text).get("domain") or {}
    px = dom.x1 - dom.x0 if dom.get("east", {}).get("type") == "periodic" else None
    py = dom.y1 - dom.y0 if dom.get("north", {}).get("type") == "periodic" else None
    return px, py


def gate_flux(tree, start, end):
    """Ice area and mass crossing the gate from ``start`` to ``end`` ((x, y), m) between output times.

    A floe crosses when the straight path of its centroid between two
    successive output times (matched by ``floe_id``; periodic jumps undone)
    cuts the segment.  Positive is the crossing towards the left of
    ``start → end`` (the direction of ``ẑ × (end − start)``): for a gate drawn
    west to east, northward.  A floe counts with its area and mass at the
    later time.  Floes created or removed between the two times (fracture,
    welding, open sides) are not seen, so output often enough that a floe
    does not cross and break between two records.

    Returns an :class:`xarray.Dataset` on the interval end ``time`` with
    ``area_flux_positive/negative`` (m² s⁻¹, both ≥ 0), ``mass_flux_positive/negative``
    (kg s⁻¹), ``net_area_flux``, ``net_mass_flux`` and their cumulative sums
    ``cumulative_area`` (m²), ``cumulative_mass`` (kg) from the first output.
    """
    import xarray as xr

    tree = _tree(tree)
    times = _times(tree)
    n_time = times.size
    start_xy = np.asarray(start, dtype=float)
    gate = np.asarray(end, dtype=float) - start_xy
    ids = _floe_column(tree, "floe_id")
    x, y = _floe_column(tree, "x"), _floe_column(tree, "y")
    area, mass = _floe_column(tree, "area"), _floe_column(tree, "mass")
    which = _time_index(tree)
    # Match every record of time k+1 with the same floe's record of time k.
    key_now = which.astype(np.int64)
    order = np.lexsort((key_now, ids))  # by id, then time
    ids_s, t_s = ids[order], which[order]
    follows = (ids_s[1:] == ids_s[:-1]) & (t_s[1:] == t_s[:-1] + 1)
    before, after = order[:-1][follows], order[1:][follows]
    dx, dy = x[after] - x[before], y[after] - y[before]
    period_x, period_y = _domain_periods(tree)
    if period_x:
        dx -= period_x * np.round(dx / period_x)
    if period_y:
        dy -= period_y * np.round(dy / period_y)
    # Segment intersection of p0 + s d with g0 + r g, s, r in [0, 1).
    px, py = x[before] - start_xy[0], y[before] - start_xy[1]
    denom = dx * gate[1] - dy * gate[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        s = (py * gate[0] - px * gate[1]) / denom
        r = (py * dx - px * dy) / denom
    crosses = (denom != 0) & (s >= 0) & (s < 1) & (r >= 0) & (r < 1)
    # cross(g, d) > 0: moving to the left of the gate.
    positive = crosses & (denom < 0)
    negative = crosses & (denom > 0)
    interval = which[after]
    dt = np.diff(times)

    def per_interval(mask, weights):
        sums = np.bincount(interval[mask], weights=weights[after][mask], minlength=n_time)[1:]
        with np.errstate(invalid="ignore", divide="ignore"):
            return sums / dt, sums

    apos, apos_sum = per_interval(positive, area)
    aneg, aneg_sum = per_interval(negative, area)
    mpos, mpos_sum = per_interval(positive, mass)
    mneg, mneg_sum = per_interval(negative, mass)
    attrs = lambda units, name: {"units": units, "long_name": name}  # noqa: E731
    return xr.Dataset(
        {
            "area_flux_positive": ("time", apos, attrs("m2 s-1", "ice area crossing to the left of the gate")),
            "area_flux_negative": ("time", aneg, attrs("m2 s-1", "ice area crossing to the right of the gate")),
            "mass_flux_positive": ("time", mpos, attrs("kg s-1", "ice mass crossing to the left of the gate")),
            "mass_flux_negative": ("time", mneg, attrs("kg s-1", "ice mass crossing to the right of the gate")),
            "net_area_flux": ("time", apos - aneg, attrs("m2 s-1", "net ice area flux, positive to the left")),
            "net_mass_flux": ("time", mpos - mneg, attrs("kg s-1", "net ice mass flux, positive to the left")),
            "cumulative_area": ("time", np.cumsum(apos_sum - aneg_sum), attrs("m2", "net ice area crossed since the start")),
            "cumulative_mass": ("time", np.cumsum(mpos_sum - mneg_sum), attrs("kg", "net ice mass crossed since the start")),
        },
        coords={"time": ("time", times[1:], {"units": "s", "long_name": "end of the interval"})},
        attrs={"gate_start": list(map(float, start_xy)), "gate_end": list(map(float, start_xy + gate))},
    )


#: ``/summary`` budget terms (kg, cumulative): ice that left the floes, and ice that the
#: thermodynamics and packing added (``thermo_mass_change`` is negative for melt).
#: ``dissolved_exported_mass`` is not a term of its own: it is part of ``exported_mass``.
BUDGET_SINKS = ("exported_mass", "dissolved_mass")
BUDGET_SOURCES = ("thermo_mass_change", "packing_mass")


def summary_series(tree):
    """The ``/summary`` time series with ``days`` (a coordinate) and the mass budget.

    Adds ``mass_budget_residual`` (kg): living mass plus every sink in the store
    (exported, dissolved) minus every source (thermodynamic
    change, packed new ice), minus its initial value — zero to rounding in any run,
    whatever processes gain or lose ice.
    """
    tree = _tree(tree)
    ds = tree["summary"].to_dataset()
    ds = ds.assign_coords(days=("time", np.asarray(ds.time.values, dtype=float) / 86400.0, {"units": "d"}))
    if "total_mass" in ds and ds.sizes.get("time", 0):
        total = ds.total_mass.copy()
        for name in BUDGET_SINKS:
            if name in ds:
                total = total + ds[name]
        for name in BUDGET_SOURCES:
            if name in ds:
                total = total - ds[name]
        ds["mass_budget_residual"] = (total - total.isel(time=0)).assign_attrs(
            units="kg", long_name="living + exported + dissolved - thermodynamic - packed mass, minus its initial value")
    return ds
