"""Statistics of a floesim run, computed from its output store alone.

Every function takes the :class:`xarray.DataTree` of :func:`floesim.open_output`
(or a store path) and works on the flat ``/floes`` record arrays at once
(output times are contiguous row ranges, see :mod:`floesim.io.output`), so it
costs one pass over the store whatever the number of output times.

* :func:`fit_powerlaw` — exponent of a power-law tail by maximum likelihood,
  ``x_min`` by the Kolmogorov–Smirnov criterion (Clauset, Shalizi & Newman 2009).
* :func:`floe_size_distribution` — that fit of floe areas at every output time,
  optionally for the floes whose centroid lies inside a polygon (e.g. a strait).
* :func:`thickness_distribution` — area-weighted ice thickness histogram, mean
  and standard deviation at every output time.
* :func:`size_spectrum` — floes per km² per size bin against ``L = sqrt(A)``, the paper's
  FSD axes, with the fitted slope in both conventions (per unit size, per log bin)
  and the area-pdf exponent.
* :func:`fit_gamma` — gamma fit of the area-weighted thickness distribution.
* :func:`floe_stresses` — floes' principal stresses, their Hibler strength and
  whether they fracture before the next output (paper Figure 12a), with
  :func:`hibler_ellipse` for the yield curve.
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
           "gate_flux", "summary_series", "record_slices", "SizeSpectrum", "size_bins", "spectrum_of", "size_spectrum",
           "size_spectrum_series", "region_area", "resolved_size", "GammaFit", "fit_gamma", "thickness_gamma",
           "FloeStresses", "floe_stresses", "hibler_ellipse"]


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
        # A tail of (to rounding) equal values has no exponent.
        if s <= 1e-9 * m:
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
    from floesim.io.output import open_output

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
    area-weighted, from the floes themselves, not the bins), ``mode`` (m, the
    centre of the fullest bin), ``gamma_shape`` and ``gamma_scale`` (the
    area-weighted maximum-likelihood gamma fit, :func:`fit_gamma`; paper
    Figure 14a) and ``ice_area`` (m²).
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
    # The fullest bin's centre (NaN without ice), and the area-weighted gamma fit at every time.
    mode = np.where(ice_area > 0, centres[np.argmax(hist, axis=1)], np.nan)
    bounds = np.searchsorted(which, np.arange(n_time + 1))
    gammas = [fit_gamma(h[bounds[k]:bounds[k + 1]], area[bounds[k]:bounds[k + 1]]) for k in range(n_time)]
    return xr.Dataset(
        {
            "mode": ("time", mode, {"units": "m", "long_name": "thickness of the fullest bin (centre)"}),
            "gamma_shape": ("time", np.array([g.shape for g in gammas]),
                            {"units": "1", "long_name": "shape k of the area-weighted gamma fit (maximum likelihood)"}),
            "gamma_scale": ("time", np.array([g.scale for g in gammas]),
                            {"units": "m", "long_name": "scale theta of the area-weighted gamma fit"}),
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


# ---------------------------------------------------------------- figures on the paper's axes
#: ``convention`` of :func:`size_spectrum`: what the ordinate counts.
SIZE_CONVENTIONS = ("per_size", "per_bin")


@dataclass(frozen=True)
class SizeSpectrum:
    """Floe number density against floe size ``L = sqrt(A)`` on log-spaced bins (paper Figures 12c, 14b).

    ``edges`` (m, ``n + 1``) and ``centres`` (m, geometric means of the edges) of the
    ``L`` bins; ``counts`` (floes per bin); ``region_area`` (m², the ocean the floes
    were counted in); ``per_bin`` = counts / region area (floes km⁻² in each bin);
    ``per_size`` = ``per_bin`` / bin width (floes km⁻² per km of ``L``, km⁻³).
    ``slope`` and ``slope_per_bin``: least-squares slopes of ``log10 per_size`` and
    ``log10 per_bin`` against ``log10 centres`` over the populated bins whose lower
    edge is at least ``fit_min`` (m); ``fit_bins`` of them (NaN below two).
    ``alpha``: the maximum-likelihood area-pdf exponent of the same floes
    (:func:`fit_powerlaw` on their areas, ``p(A) ∝ A^-alpha``).
    """

    edges: np.ndarray
    centres: np.ndarray
    counts: np.ndarray
    region_area: float
    per_bin: np.ndarray
    per_size: np.ndarray
    slope: float
    slope_per_bin: float
    fit_bins: int
    fit_min: float
    alpha: PowerLawFit

    @property
    def slope_from_alpha(self) -> float:
        """``1 - 2 alpha``: the ``per_size`` slope a pure power law ``p(A) ∝ A^-alpha`` has."""
        return 1.0 - 2.0 * self.alpha.alpha


def size_bins(sizes, bins=None, *, per_decade: int = 5) -> np.ndarray:
    """Log-spaced floe-size bin edges (m).

    ``bins``: an array of edges (used as given), an integer (that many bins
    spaced evenly in ``log L`` from the smallest to the largest size), or None:
    edges at ``10**(k / per_decade)`` m from the power below the smallest size
    to the one above the largest (the same edges at every output time, so
    spectra of a run compare bin for bin).
    """
    if bins is not None and np.ndim(bins) == 1:
        edges = np.asarray(bins, dtype=float)
        if edges.size < 2 or not (np.all(np.diff(edges) > 0) and edges[0] > 0):
            raise ValueError("bins: increasing positive edges (m), at least two")
        return edges
    sizes = np.asarray(sizes, dtype=float)
    sizes = sizes[np.isfinite(sizes) & (sizes > 0)]
    if sizes.size == 0:
        return np.array([1.0, 10.0 ** (1.0 / per_decade)])
    lo, hi = np.log10(sizes.min()), np.log10(sizes.max())
    if bins is not None:
        n = int(bins)
        if n < 1:
            raise ValueError(f"bins: at least 1, got {n}")
        pad = 1e-9 * max(hi - lo, 1.0)
        return np.logspace(lo - pad, hi + pad, n + 1)
    k0 = math.floor(lo * per_decade + 1e-12)
    k1 = math.floor(hi * per_decade + 1e-12) + 1
    return 10.0 ** (np.arange(k0, k1 + 1) / per_decade)


def _loglog_slope(x, y) -> float:
    """Least-squares slope of ``log10 y`` on ``log10 x`` (NaN for fewer than two points)."""
    if x.size < 2:
        return math.nan
    return float(np.polyfit(np.log10(x), np.log10(y), 1)[0])


def spectrum_of(areas, region_area: float, *, bins=None, per_decade: int = 5, fit_min: float = 0.0,
                min_tail: int = 10) -> SizeSpectrum:
    """The :class:`SizeSpectrum` of floe ``areas`` (m²) counted in ``region_area`` (m²)."""
    areas = np.asarray(areas, dtype=float)
    areas = areas[np.isfinite(areas) & (areas > 0)]
    sizes = np.sqrt(areas)
    edges = size_bins(sizes, bins, per_decade=per_decade)
    counts = np.histogram(sizes, bins=edges)[0]
    km2 = region_area / 1e6
    per_bin = counts / km2
    per_size = per_bin / (np.diff(edges) / 1e3)
    centres = np.sqrt(edges[1:] * edges[:-1])
    fit = (counts > 0) & (edges[:-1] >= fit_min * (1 - 1e-12))
    return SizeSpectrum(edges=edges, centres=centres, counts=counts, region_area=float(region_area),
                        per_bin=per_bin, per_size=per_size,
                        slope=_loglog_slope(centres[fit], per_size[fit]),
                        slope_per_bin=_loglog_slope(centres[fit], per_bin[fit]), fit_bins=int(fit.sum()),
                        fit_min=float(fit_min), alpha=fit_powerlaw(areas, min_tail=min_tail))


def _config_node(tree):
    from omegaconf import OmegaConf

    text = tree.attrs.get("config", "")
    return OmegaConf.create(text) if text else None


def resolved_size(tree) -> float:
    """``sqrt(small_floes.min_area)`` (m) of the run's config, 0 without the small-floes process."""
    cfg = _config_node(tree)
    small = cfg.get("small_floes") if cfg is not None else None
    if small is None or small.get("plugin", "none") == "none":
        return 0.0
    return math.sqrt(float(small.get("min_area", 0.0) or 0.0))


def _domain_box(cfg, time: float):
    """The domain box ``(x0, x1, y0, y1)`` (m) at ``time``: moving walls at their position then."""
    dom = cfg.domain
    box = [float(dom.x0), float(dom.x1), float(dom.y0), float(dom.y1)]
    for k, side, sign in ((0, "west", 1), (1, "east", -1), (2, "south", 1), (3, "north", -1)):
        if dom[side].type == "moving":
            box[k] += sign * float(dom[side].get("velocity", 0.0)) * time
    return box


def region_area(tree, index: int = -1, within=None) -> float:
    """Ocean area (m²) floes are counted in at output ``index``: ``within`` (a region as in
    :func:`within_polygon`) or the domain box then (moving walls moved), minus the store's ``/coast``."""
    import shapely

    tree = _tree(tree)
    if within is not None:
        region = within_polygon(within)
    else:
        cfg = _config_node(tree)
        if cfg is None or cfg.get("domain") is None:
            raise ValueError("region_area: the store has no config with a domain; pass within=")
        x0, x1, y0, y1 = _domain_box(cfg, float(_times(tree)[index]))
        region = shapely.box(x0, y0, x1, y1)
    if "coast" in tree.children:
        from floesim.io.output import floe_polygons

        land = floe_polygons(tree["coast"].to_dataset())
        if len(land):
            region = shapely.difference(region, shapely.union_all(land))
    return float(region.area)


def size_spectrum(tree, index: int = -1, *, bins=None, per_decade: int = 5, within=None, fit_min=None,
                  min_tail: int = 10) -> SizeSpectrum:
    """Floe size spectrum at output ``index`` on the paper's axes (Figures 12c and 14b).

    The paper plots "the number of floes in a particular size bin per square
    kilometre" against the floe size ``L = sqrt(A)`` on log–log axes with an
    ``L^-3`` (winter) or ``L^-2`` reference line, and converts an area-pdf
    exponent to a size slope as ``1 - 2 alpha`` (section 7.2: area exponents
    (-2, -1.65) "translate to" size slopes (-3, -2.3), Denton & Timmermans 2021).
    That is the slope of the number density *per unit size*: for ``p(A) ∝
    A^-alpha``, ``n(L) = p(A) dA/dL ∝ L^(1 - 2 alpha)``; counts per logarithmic
    bin go as ``L^(2 - 2 alpha)``.  Neither reference code ships this figure
    (MATLAB SubZero's ``plotting/plot_basic*.m`` and the winter case's
    ``plotting/`` draw floes only; Subzero.jl's ``src/plotting.jl`` draws floes
    only), so the binning here follows the paper's text: log-spaced bins
    (:func:`size_bins`, default 5 per decade), counts divided by the region's
    ocean area in km² (:func:`region_area`: ``within`` or the domain, minus
    land) and, for ``per_size``, by the bin width in km — whose slope is
    ``1 - 2 alpha``, the paper's convention, and is the same as counts in
    equal-width bins.  ``per_bin`` (floes km⁻² per log bin, slope ``2 - 2
    alpha``) is reported beside it.

    ``fit_min`` (m): the fitted slopes use bins whose lower edge is at least
    this size; default :func:`resolved_size` (floes below the minimum area are
    short-lived fracture pieces, paper Figure 14b).  Slopes are unweighted
    least squares of ``log10`` density on ``log10`` bin centre over the
    populated bins.
    """
    tree = _tree(tree)
    n = _times(tree).size
    index = int(index) % n
    areas = floe_sizes(tree, index, within=within)
    fit_min = resolved_size(tree) if fit_min is None else float(fit_min)
    return spectrum_of(areas, region_area(tree, index, within), bins=bins, per_decade=per_decade, fit_min=fit_min,
                       min_tail=min_tail)


def size_spectrum_series(tree, *, within=None, per_decade: int = 5, fit_min=None, min_tail: int = 10):
    """The size slopes (both conventions) and the area-pdf exponent at every output time.

    An :class:`xarray.Dataset` on ``time``: ``slope`` (``per_size``, the paper's
    convention), ``slope_per_bin``, ``alpha`` (area pdf), ``floe_count`` and
    ``region_area`` (m²); see :func:`size_spectrum`.
    """
    import xarray as xr

    tree = _tree(tree)
    times = _times(tree)
    areas = _floe_column(tree, "area")
    inside = _inside(within, _floe_column(tree, "x"), _floe_column(tree, "y"))
    which = _time_index(tree)[inside]
    areas = areas[inside]
    bounds = np.searchsorted(which, np.arange(times.size + 1))
    fit_min = resolved_size(tree) if fit_min is None else float(fit_min)
    spectra = [spectrum_of(areas[bounds[k]:bounds[k + 1]], region_area(tree, k, within), per_decade=per_decade,
                           fit_min=fit_min, min_tail=min_tail) for k in range(times.size)]
    data = {
        "slope": ([s.slope for s in spectra], "1", "log-log slope of floes per km2 per km of size against size"),
        "slope_per_bin": ([s.slope_per_bin for s in spectra], "1",
                          "log-log slope of floes per km2 per log bin against size"),
        "alpha": ([s.alpha.alpha for s in spectra], "1", "power-law exponent of the area pdf"),
        "floe_count": (np.diff(bounds), "1", "floes counted"),
        "region_area": ([s.region_area for s in spectra], "m2", "ocean area counted in"),
    }
    return xr.Dataset({k: ("time", np.asarray(v), {"units": u, "long_name": name}) for k, (v, u, name) in data.items()},
                      coords={"time": ("time", times, {"units": "s", "long_name": "model time"})},
                      attrs={"fit_min": fit_min, "per_decade": per_decade})


@dataclass(frozen=True)
class GammaFit:
    """A gamma distribution ``g(h) = h^(k-1) exp(-h/theta) / (Gamma(k) theta^k)`` of thickness (m).

    ``shape`` ``k`` (1), ``scale`` ``theta`` (m); ``mean = k theta``, ``std =
    sqrt(k) theta`` and ``mode = (k - 1) theta`` (0 for ``k <= 1``) are those of
    the fitted distribution.
    """

    shape: float
    scale: float

    @property
    def mean(self) -> float:
        return self.shape * self.scale

    @property
    def std(self) -> float:
        return math.sqrt(self.shape) * self.scale

    @property
    def mode(self) -> float:
        return max(self.shape - 1.0, 0.0) * self.scale

    def pdf(self, h):
        """The density (m⁻¹) at thicknesses ``h`` (m)."""
        h = np.asarray(h, dtype=float)
        k, theta = self.shape, self.scale
        with np.errstate(divide="ignore", invalid="ignore"):
            logp = (k - 1.0) * np.log(h) - h / theta - math.lgamma(k) - k * math.log(theta)
        return np.where(h > 0, np.exp(logp), 0.0)


NAN_GAMMA = GammaFit(math.nan, math.nan)


def fit_gamma(h, weights=None, *, method: str = "mle") -> GammaFit:
    """Fit a gamma distribution to thicknesses ``h`` (m), each weighted by ``weights`` (e.g. floe area).

    ``method="mle"``: weighted maximum likelihood.  With ``m`` the weighted mean
    of ``h`` and ``s = ln m - <ln h>`` (weighted), the shape solves ``ln k -
    psi(k) = s`` (Newton's method from Minka's 2002 start ``(3 - s + sqrt((s -
    3)² + 24 s)) / (12 s)``, to 1e-12 relative), and ``theta = m / k``.
    ``method="moments"``: ``k = m² / var``, ``theta = var / m``.  The ITD is
    area-weighted (the area fraction of ice in each thickness), so pass the floe
    areas as weights.  Non-finite, non-positive thicknesses and zero weights are
    ignored; fewer than two distinct values give NaNs.
    """
    from scipy.special import digamma, polygamma

    h = np.asarray(h, dtype=float).ravel()
    w = np.ones_like(h) if weights is None else np.broadcast_to(np.asarray(weights, dtype=float), h.shape).ravel()
    ok = np.isfinite(h) & (h > 0) & np.isfinite(w) & (w > 0)
    h, w = h[ok], w[ok]
    if h.size < 2 or np.ptp(h) <= 1e-12 * h.max():
        return NAN_GAMMA
    w = w / w.sum()
    mean = float(np.dot(w, h))
    if method == "moments":
        var = float(np.dot(w, (h - mean) ** 2))
        return GammaFit(mean * mean / var, var / mean)
    if method != "mle":
        raise ValueError(f"method: 'mle' or 'moments', got {method!r}")
    s = math.log(mean) - float(np.dot(w, np.log(h)))
    k = (3.0 - s + math.sqrt((s - 3.0) ** 2 + 24.0 * s)) / (12.0 * s)
    for _ in range(100):
        step = (math.log(k) - float(digamma(k)) - s) / (1.0 / k - float(polygamma(1, k)))
        k_new = k - step
        if k_new <= 0:
            k_new = 0.5 * k
        if abs(k_new - k) <= 1e-12 * k:
            k = k_new
            break
        k = k_new
    return GammaFit(float(k), mean / float(k))


def thickness_gamma(tree, index: int = -1, *, within=None, method: str = "mle") -> GammaFit:
    """The area-weighted gamma fit (:func:`fit_gamma`) of the floe thicknesses at output ``index``."""
    tree = _tree(tree)
    index = int(index) % _times(tree).size
    return fit_gamma(floe_sizes(tree, index, within=within, variable="h"),
                     floe_sizes(tree, index, within=within, variable="area"), method=method)


def hibler_ellipse(P: float, e: float = 2.0, n: int = 361):
    """Points ``(sigma1, sigma2)`` (Pa, tension positive) of Hibler's elliptical yield curve of strength ``P`` (Pa).

    In ``s_I = (sigma1 + sigma2) / 2``, ``s_II = (sigma1 - sigma2) / 2`` the
    curve is ``((s_I + P/2) / (P/2))² + (s_II / (P / (2 e)))² = 1``
    (:class:`floesim.plugins.fracture.criteria.Hibler`): ``s_I = -P/2 (1 - cos t)``,
    ``s_II = P/(2e) sin t`` for ``t`` in ``[0, 2 pi]``.  It passes through the
    origin and through ``(-P, -P)``; its half with ``s_II >= 0`` is the part where
    ``sigma1 >= sigma2``.
    """
    t = np.linspace(0.0, 2.0 * np.pi, int(n))
    s_i = -0.5 * P * (1.0 - np.cos(t))
    s_ii = 0.5 * P / e * np.sin(t)
    return s_i + s_ii, s_i - s_ii


@dataclass(frozen=True)
class FloeStresses:
    """Principal stresses of the floes at one output time and whether each fractures (paper Figure 12a).

    ``floe_id``; ``sigma1 >= sigma2`` (Pa, tension positive) of the stress the
    fracture criterion reads (``stress_accumulated`` or ``stress``, from
    ``fracture.stress``); ``strength`` ``P`` (Pa) per floe; ``outside``: the
    point lies outside the ellipse of its ``P`` (``e`` from the config);
    ``fractures``: the floe is a parent of a fracture piece made after this
    output time and no later than the next one (``/lineage``; the last output
    time has no next one: all False).  ``P_star``, ``C``, ``e`` are the run's
    criterion parameters; ``field`` the stress variable read; ``strength_source``
    ``"stored"`` (``/floes`` ``fracture_strength``, the criterion's own ``P``)
    or ``"config"`` (recomputed, see :func:`floe_stresses`).
    """

    time: float
    floe_id: np.ndarray
    sigma1: np.ndarray
    sigma2: np.ndarray
    strength: np.ndarray
    outside: np.ndarray
    fractures: np.ndarray
    P_star: float
    C: float
    e: float
    field: str
    strength_source: str


def _fracture_config(tree):
    cfg = _config_node(tree)
    frac = cfg.get("fracture") if cfg is not None else None
    if frac is None or frac.get("plugin", "none") == "none":
        raise KeyError("the run has no fracture process (fracture=none): no yield curve to draw")
    criterion = frac.get("criterion", "hibler")
    if criterion != "hibler":
        raise KeyError(f"fracture.criterion is {criterion!r}: the yield-curve figure draws the Hibler ellipse only")
    return cfg, frac


def _strength_from_config(tree, cfg, frac, index, h, area) -> np.ndarray:
    """``P = P* h exp(-C (1 - c))`` (Pa) per floe from the stored config: ``h`` the floe's own
    thickness, or the mean of all floes' when ``fracture.thickness`` is ``mean``; ``c`` the
    configured concentration, or, when null (or ``local``, which the store cannot
    recompute), the floe area over the domain's ocean area at that time, at most 1 (the store
    holds no sub-resolution area per time: runs with small_floes read the stored strength)."""
    c = frac.get("concentration", None)
    if not isinstance(c, (int, float)) or isinstance(c, bool):
        c = min(1.0, float(area.sum()) / region_area(tree, index))
    thickness = h
    if frac.get("thickness", "own") == "mean" and h.size:
        thickness = np.full(h.shape, float(h.mean()))
    return float(frac.P_star) * thickness * math.exp(-float(frac.C) * (1.0 - float(c)))


def floe_stresses(tree, index: int = -1, *, within=None) -> FloeStresses:
    """The floes' principal stresses at output ``index`` against their Hibler strength (paper Figure 12a).

    The criterion's parameters (``P_star``, ``C``, ``e``, the stress it reads)
    come from the run's stored config.  ``P`` per floe is the stored
    ``fracture_strength`` (what the criterion computed at that output time)
    when the store has it, else recomputed from the config
    (``_strength_from_config``).  Raises ``KeyError`` when the run has no
    Hibler fracture or the stress variable is not in the store.
    """
    from floesim.io.output import floes_at

    tree = _tree(tree)
    times = _times(tree)
    index = int(index) % times.size
    cfg, frac = _fracture_config(tree)
    field = {"accumulated": "stress_accumulated", "instantaneous": "stress"}[frac.get("stress", "accumulated")]
    floes = floes_at(tree, index)
    if field not in floes:
        raise KeyError(f"the store has no /floes {field!r} (the stress fracture.stress={frac.get('stress')} reads)")
    keep = _inside(within, np.asarray(floes["x"].values), np.asarray(floes["y"].values))
    st = np.asarray(floes[field].values, dtype=float)
    a, d, b = st[:, 0, 0], st[:, 1, 1], 0.5 * (st[:, 0, 1] + st[:, 1, 0])
    mean, radius = 0.5 * (a + d), np.hypot(0.5 * (a - d), b)
    key = "fracture_strength"
    if key in floes:
        P, source = np.asarray(floes[key].values, dtype=float), "stored"
    else:
        P = _strength_from_config(tree, cfg, frac, index, np.asarray(floes["h"].values, dtype=float),
                                  np.asarray(floes["area"].values, dtype=float))
        source = "config"
    e = float(frac.get("e", 2.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        outside = ((mean + 0.5 * P) / (0.5 * P)) ** 2 + (radius * e / (0.5 * P)) ** 2 > 1.0
    ids = np.asarray(floes["floe_id"].values, dtype=np.int64)
    fractures = np.zeros(ids.size, dtype=bool)
    if index + 1 < times.size and "lineage" in tree.children:
        lin = tree["lineage"].to_dataset()
        t = np.asarray(lin["time"].values, dtype=float)
        process = np.asarray(lin["process"].values).astype(object)
        recent = (t > times[index]) & (t <= times[index + 1]) & (process == "fracture")
        fractures = np.isin(ids, np.asarray(lin["parent"].values, dtype=np.int64)[recent])
    return FloeStresses(time=float(times[index]), floe_id=ids[keep], sigma1=(mean + radius)[keep],
                        sigma2=(mean - radius)[keep], strength=P[keep], outside=outside[keep],
                        fractures=fractures[keep], P_star=float(frac.P_star), C=float(frac.C), e=e, field=field,
                        strength_source=source)
