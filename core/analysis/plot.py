"""Pictures of a floesim run, from its output store alone (matplotlib, Agg backend).

==================  =========================================================
:func:`frame`       floes coloured by a field at one output time, periodic
                    copies across periodic sides, coasts, walls, ice velocity
                    arrows from ``/grid``
:func:`animate`     every output time as an MP4 (imageio-ffmpeg) or a GIF
:func:`fsd`         floe size distribution on the paper's axes (floes per km²
                    per size bin against L = √A, log–log) with its slope,
                    L⁻² and L⁻³ lines, and the slope through the run
:func:`itd`         ice thickness distribution at a few times with its gamma
                    fit; mean, mode and std through the run
:func:`stress`      floes' principal stresses against the Hibler ellipse,
                    coloured by whether they fracture
:func:`summary`     floe count, mass budget, kinetic energy through the run
==================  =========================================================

Each takes a store path or an open tree and an output file (PNG, or MP4/GIF
for :func:`animate`) and returns the path written.  The same functions are
the ``floesim-plot`` sub-commands.  Figure sizes are exact
(``figsize × dpi`` pixels): no tight bounding box.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

from floesim.analysis import statistics as analysis  # noqa: E402

OCEAN = "#16324f"
LAND = "#cdbf9f"
LAND_EDGE = "#5b4e36"
WALL = "#e8e8e8"

#: ``--color`` choices: (label, units, colormap, symmetric about 0)
COLOR_FIELDS = {
    "h": ("thickness", "m", "ice", False),
    "speed": ("speed", "m s$^{-1}$", "viridis", False),
    "stress": ("compressive stress $-(\\sigma_1+\\sigma_2)/2$", "kPa", "inferno", False),
    "stress_accumulated": ("accumulated compressive stress", "kPa", "inferno", False),
    "omega": ("angular velocity", "rad s$^{-1}$", "RdBu_r", True),
    "area": ("floe area", "km$^2$", "cividis", False),
}


def _colormap(name):
    """``ice``: bone without its near-black end (thin ice stays visible on the dark ocean)."""
    if name == "ice":
        from matplotlib.colors import ListedColormap

        return ListedColormap(plt.get_cmap("bone")(np.linspace(0.3, 1.0, 256)), name="ice")
    return plt.get_cmap(name)


def _tree(store):
    return analysis._tree(store)


def _format_time(seconds: float) -> str:
    if abs(seconds) < 2 * 3600:
        return f"{seconds / 60:.0f} min"
    if abs(seconds) < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.2f} d"


def _time_axis(times):
    """Times (s) in the unit a reader expects for the run's length, and the unit's label."""
    span = float(times[-1] - times[0]) if len(times) else 0.0
    if span > 2 * 86400:
        return np.asarray(times) / 86400.0, "time (days)"
    if span > 2 * 3600:
        return np.asarray(times) / 3600.0, "time (hours)"
    return np.asarray(times) / 60.0, "time (minutes)"


def _config(tree):
    from omegaconf import OmegaConf

    text = tree.attrs.get("config", "")
    return OmegaConf.create(text) if text else None


def _time_index(tree, time):
    n = tree["summary"].sizes["time"]
    index = int(time)
    if not -n <= index < n:
        raise IndexError(f"--time: output index {index} outside 0..{n - 1} (or -{n}..-1)")
    return index % n


def _floe_values(floes, color):
    """The per-floe colour values (in display units) of ``color``."""
    if color == "speed":
        return np.hypot(floes["u"].values, floes["v"].values)
    if color in ("stress", "stress_accumulated"):
        if color not in floes:
            raise KeyError(f"--color {color}: the store has no {color!r} (run with collision on)")
        st = floes[color].values
        # Contacts push: the trace is negative; show the pressure, positive in compression.
        return -0.5 * (st[:, 0, 0] + st[:, 1, 1]) / 1e3
    if color == "area":
        return floes["area"].values / 1e6
    if color not in floes:
        raise KeyError(f"--color {color}: not a /floes variable (choose from {', '.join(COLOR_FIELDS)} "
                       f"or a variable of the store)")
    return np.asarray(floes[color].values, dtype=float)


def _rings(floes):
    counts = np.asarray(floes["node_count"].values)
    xy = np.column_stack((floes["node_x"].values, floes["node_y"].values))
    return np.split(xy, np.cumsum(counts)[:-1]) if counts.size else []


class _FrameArtist:
    """Draws frames of one store on one figure (reused by :func:`animate`)."""

    def __init__(self, tree, *, color="h", arrows=True, figsize=None, dpi=100, clim=None, title=None):
        self.tree = tree
        self.color = color
        self.arrows = arrows
        self.cfg = _config(tree)
        dom = self.cfg.domain if self.cfg is not None else None
        if dom is None:
            x, y = tree["floes"]["node_x"].values, tree["floes"]["node_y"].values
            self.box = (float(x.min()), float(x.max()), float(y.min()), float(y.max()))
            self.sides = {}
        else:
            self.box = (float(dom.x0), float(dom.x1), float(dom.y0), float(dom.y1))
            self.sides = {s: (dom[s].type, float(dom[s].get("velocity", 0.0))) for s in ("north", "south", "east", "west")}
        self.periodic_x = self.sides.get("east", ("",))[0] == "periodic"
        self.periodic_y = self.sides.get("north", ("",))[0] == "periodic"
        self.coast = analysis_coast(tree)
        # Drawn as their union: a coast cut into tiles shows no seams.
        self.coast_rings = []
        if self.coast:
            import shapely

            land = shapely.get_parts(shapely.union_all(self.coast))
            self.coast_rings = [np.asarray(p.exterior.coords) * 1e-3 for p in land]
        label, units, cmap, symmetric = COLOR_FIELDS.get(color, (color, tree["floes"][color].attrs.get("units", "")
                                                                 if color in tree["floes"] else "", "viridis", False))
        self.label, self.units, self.cmap, self.symmetric = label, units, cmap, symmetric
        self.clim = clim
        self.title = title
        self.fig = plt.figure(figsize=figsize or frame_size(self.box), dpi=dpi, layout="constrained")
        self.ax = self.fig.add_subplot()
        self.cbar = None

    def color_limits(self):
        """Colour limits over the whole run (so an animation's colours mean the same throughout)."""
        if self.clim is not None:
            return self.clim
        values = _floe_values(self.tree["floes"].to_dataset(), self.color)
        values = values[np.isfinite(values)]
        if values.size == 0:
            return (0.0, 1.0)
        if self.symmetric:
            top = float(np.percentile(np.abs(values), 99)) or 1.0
            return (-top, top)
        lo, hi = float(values.min()), float(values.max())
        if self.color.startswith("stress"):
            lo, hi = min(lo, 0.0), float(np.percentile(values, 99))
        if self.color == "h" and hi - lo < 1e-9:
            lo, hi = 0.0, max(hi * 1.5, 1.0)
        return (lo, hi if hi > lo else lo + 1.0)

    def _wall_positions(self, time):
        x0, x1, y0, y1 = self.box
        v = {s: vel for s, (kind, vel) in self.sides.items() if kind == "moving"}
        return (x0 + v.get("west", 0.0) * time, x1 - v.get("east", 0.0) * time,
                y0 + v.get("south", 0.0) * time, y1 - v.get("north", 0.0) * time)

    def draw(self, index):
        from floesim.io.output import floes_at

        ax = self.ax
        ax.cla()
        tree = self.tree
        time = float(tree["summary"]["time"].values[index])
        floes = floes_at(tree, index)
        rings = _rings(floes)
        values = _floe_values(floes, self.color)
        x0, x1, y0, y1 = self.box
        W, H = x1 - x0, y1 - y0
        # Periodic copies: a floe reaching past a periodic side is drawn again on the other side.
        shifts = [(0.0, 0.0)]
        if self.periodic_x:
            shifts += [(W, 0.0), (-W, 0.0)]
        if self.periodic_y:
            shifts += [(dx, dy) for dx, _ in list(shifts) for dy in (H, -H)]
        polys, colours = [], []
        if rings:
            lo = np.array([r.min(axis=0) for r in rings])
            hi = np.array([r.max(axis=0) for r in rings])
            for dx, dy in shifts:
                seen = ((lo[:, 0] + dx < x1) & (hi[:, 0] + dx > x0) & (lo[:, 1] + dy < y1) & (hi[:, 1] + dy > y0))
                for k in np.flatnonzero(seen):
                    polys.append(rings[k] + (dx, dy))
                    colours.append(values[k])
        km = 1e-3
        ax.set_facecolor(OCEAN)
        vmin, vmax = self.color_limits()
        coll = PolyCollection([p * km for p in polys], array=np.asarray(colours, dtype=float), cmap=_colormap(self.cmap),
                              edgecolors="black", linewidths=0.3, zorder=2)
        coll.set_clim(vmin, vmax)
        ax.add_collection(coll)
        if self.coast:
            ax.add_collection(PolyCollection(self.coast_rings, facecolors=LAND, edgecolors=LAND_EDGE, linewidths=0.8,
                                             zorder=3))
        wx0, wx1, wy0, wy1 = self._wall_positions(time)
        pad = 0.02 * max(W, H)
        for side, (kind, _) in self.sides.items():
            seg = {"north": ((wx0, wy1), (wx1, wy1)), "south": ((wx0, wy0), (wx1, wy0)),
                   "east": ((wx1, wy0), (wx1, wy1)), "west": ((wx0, wy0), (wx0, wy1))}[side]
            (ax_, ay_), (bx_, by_) = seg
            style = {"wall": dict(color=WALL, lw=3.0, ls="-"), "moving": dict(color="#ffb000", lw=3.0, ls="-"),
                     "periodic": dict(color="#ff5a5a", lw=1.2, ls="--"), "open": dict(color="#8fb3d9", lw=0.8, ls=":")}[kind]
            ax.plot([ax_ * km, bx_ * km], [ay_ * km, by_ * km], zorder=4, solid_capstyle="butt", **style)
        if self.arrows and "grid" in tree.children and "u" in tree["grid"]:
            g = tree["grid"]
            u, v = g["u"].values[index], g["v"].values[index]
            gx, gy = np.meshgrid(g["x"].values, g["y"].values)
            ok = np.isfinite(u) & np.isfinite(v)
            if ok.any() and np.hypot(u[ok], v[ok]).max() > 0:
                # The fastest cell's arrow spans 0.9 of a cell: arrows never run into each other.
                cell = min(np.diff(g["x"].values[:2]).item() if g["x"].size > 1 else W,
                           np.diff(g["y"].values[:2]).item() if g["y"].size > 1 else H) * km
                fastest = float(np.hypot(u[ok], v[ok]).max())
                q = ax.quiver(gx[ok] * km, gy[ok] * km, u[ok], v[ok], color="white", edgecolor="black", linewidth=0.6,
                              zorder=5, width=0.004, angles="xy", scale_units="xy", scale=fastest / (0.9 * cell),
                              pivot="middle")
                ref = float(np.nanmax(np.hypot(u[ok], v[ok])))
                ax.quiverkey(q, 0.9, -0.075, ref, f"ice velocity {ref:.2g} m/s", labelpos="W", coordinates="axes",
                             color="black", fontproperties={"size": 8})
        # Periodic directions show exactly one period (the copies fill it); others a margin beyond the sides.
        px, py = (0.0 if self.periodic_x else pad), (0.0 if self.periodic_y else pad)
        ax.set_xlim((x0 - px) * km, (x1 + px) * km)
        ax.set_ylim((y0 - py) * km, (y1 + py) * km)
        ax.set_aspect("equal")
        ax.set_xlabel("x (km)")
        ax.set_ylabel("y (km)")
        title = self.title + "   " if self.title else ""
        ax.set_title(f"{title}t = {_format_time(time)}   ({len(rings)} floes)", loc="left", fontsize=10)
        if self.cbar is None:
            self.cbar = self.fig.colorbar(coll, ax=ax, shrink=0.8, pad=0.02)
            self.cbar.set_label(f"{self.label} ({self.units})" if self.units else self.label)
        else:
            self.cbar.update_normal(coll)
        return self.fig

    def rgb(self):
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()


def frame_size(box, long_side: float = 8.0):
    """Figure size (inches) for a domain ``(x0, x1, y0, y1)``: 8 × 8 for a square-ish one, else the
    long side ``long_side`` and room for the colour bar and labels."""
    aspect = (box[3] - box[2]) / (box[1] - box[0])
    if 0.8 <= aspect <= 1.25:
        return (long_side, long_side)
    if aspect > 1.25:
        return (round(long_side / aspect + 2.2, 1), long_side)
    return (long_side, round(long_side * aspect + 1.2, 1))


def analysis_coast(tree):
    """The store's ``/coast`` polygons (shapely), empty when it has none."""
    from floesim.io.output import floe_polygons

    if "coast" not in tree.children:
        return []
    return floe_polygons(tree["coast"].to_dataset())


def frame(store, output, *, time: int = -1, color: str = "h", arrows: bool = True, figsize=None,
          dpi: int = 100, clim=None, title=None) -> Path:
    """One output time as a PNG: floes coloured by ``color`` (:data:`COLOR_FIELDS` or any ``/floes`` variable).

    ``time`` is an output index (``-1``: the last); ``figsize`` (inches) defaults to
    :func:`frame_size` of the domain.  Walls are solid (moving
    walls amber, at their position at that time), periodic sides dashed, open
    sides dotted; arrows are the ``/grid`` mass-weighted ice velocity.
    """
    tree = _tree(store)
    artist = _FrameArtist(tree, color=color, arrows=arrows, figsize=figsize, dpi=dpi, clim=clim, title=title)
    artist.draw(_time_index(tree, time))
    artist.fig.savefig(output)
    plt.close(artist.fig)
    return Path(output)


def animate(store, output, *, color: str = "h", every: int = 1, fps: int = 10, arrows: bool = True,
            figsize=None, dpi: int = 100, progress: bool = True, title=None) -> Path:
    """Every ``every``-th output time as a video: MP4 (H.264, via imageio-ffmpeg) or GIF (Pillow).

    A ``.gif`` output, or an MP4 when imageio-ffmpeg is missing (then written
    next to it as ``.gif``, with a warning), gives a GIF.  Colour limits are
    those of the whole run.  Returns the path written.
    """
    import warnings

    tree = _tree(store)
    n = tree["summary"].sizes["time"]
    indices = list(range(0, n, max(int(every), 1)))
    artist = _FrameArtist(tree, color=color, arrows=arrows, figsize=figsize, dpi=dpi, title=title)
    artist.clim = artist.color_limits()
    output = Path(output)
    writer = None
    if output.suffix.lower() != ".gif":
        try:
            import imageio_ffmpeg
        except ImportError:
            warnings.warn("imageio-ffmpeg is not installed: writing a GIF instead of an MP4", stacklevel=2)
            output = output.with_suffix(".gif")
        else:
            writer = imageio_ffmpeg
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(indices), unit="frame", desc=f"floesim-plot animate {output.name}")
    images = []
    gen = None
    try:
        for k in indices:
            artist.draw(k)
            image = artist.rgb()
            if writer is not None:
                if gen is None:
                    h, w = image.shape[:2]
                    gen = writer.write_frames(str(output), (w, h), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                              macro_block_size=2, quality=7, ffmpeg_log_level="error")
                    gen.send(None)
                gen.send(np.ascontiguousarray(image))
            else:
                images.append(image)
            if bar is not None:
                bar.update(1)
    finally:
        if gen is not None:
            gen.close()
        if bar is not None:
            bar.close()
        plt.close(artist.fig)
    if writer is None:
        from PIL import Image

        frames = [Image.fromarray(im) for im in images]
        frames[0].save(output, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return output


def _reference_line(ax, x, y_at, x_at, exponent, **style):
    """``y = y_at (x / x_at)**exponent`` over ``x`` (a reference power law through one point)."""
    ax.loglog(x, y_at * (x / x_at) ** exponent, **style)


def fsd(store, output, *, time: int = -1, within=None, convention: str = "per_size", per_decade: int = 5,
        fit_min=None, figsize=(11.0, 4.5), dpi: int = 100, title=None) -> Path:
    """Floe size distribution on the paper's axes (Figures 12c, 14b) at output ``time``, and its slope
    through the run.

    Left: floes per km² of the region per size bin against ``L = sqrt(A)``
    (km), log–log (:func:`floesim.analysis.size_spectrum`): ``convention``
    ``per_size`` divides by the bin width (floes km⁻² km⁻¹, slope ``1 - 2
    alpha``, the paper's) and ``per_bin`` does not (floes km⁻² per log bin,
    slope ``2 - 2 alpha``); the least-squares slope over the bins from
    ``fit_min`` (default: the resolved size ``sqrt(small_floes.min_area)``),
    and ``L^-2`` and ``L^-3`` reference lines through the fit's middle.
    Right: that slope, and ``1 - 2 alpha`` from the maximum-likelihood
    area-pdf exponent ``alpha``, through the run, with the floe count.
    """
    if convention not in analysis.SIZE_CONVENTIONS:
        raise KeyError(f"--convention: one of {', '.join(analysis.SIZE_CONVENTIONS)}, got {convention!r}")
    tree = _tree(store)
    index = _time_index(tree, time)
    spec = analysis.size_spectrum(tree, index, within=within, per_decade=per_decade, fit_min=fit_min)
    series = analysis.size_spectrum_series(tree, within=within, per_decade=per_decade, fit_min=fit_min)
    per_size = convention == "per_size"
    density = spec.per_size if per_size else spec.per_bin
    slope = spec.slope if per_size else spec.slope_per_bin
    offset = 1.0 if per_size else 2.0  # slope of a pure power law = offset - 2 alpha
    fig, (ax, bx) = plt.subplots(1, 2, figsize=figsize, dpi=dpi, layout="constrained",
                                 gridspec_kw={"width_ratios": [1.1, 1]})
    t = float(tree["summary"]["time"].values[index])
    centres_km = spec.centres / 1e3
    ok = spec.counts > 0
    fit = ok & (spec.edges[:-1] >= spec.fit_min * (1 - 1e-12))
    if ok.any():
        ax.loglog(centres_km[ok], density[ok], "o", color="#1f77b4", ms=6, zorder=3,
                  label=f"{int(spec.counts.sum())} floes")
        if (ok & ~fit).any():
            ax.loglog(centres_km[ok & ~fit], density[ok & ~fit], "o", mfc="white", color="#1f77b4", ms=6, zorder=4,
                      label="below the fit range")
        if np.isfinite(slope):
            xs, ys = centres_km[fit], density[fit]
            intercept = np.mean(np.log10(ys) - slope * np.log10(xs))
            line = np.array([xs.min(), xs.max()])
            ax.loglog(line, 10 ** intercept * line ** slope, "-", color="#d62728", lw=2,
                      label=f"fit: slope {slope:.2f} ({spec.fit_bins} bins)")
            x_mid = 10 ** np.mean(np.log10(xs))
            y_mid = 10 ** (intercept + slope * np.log10(x_mid))
            span = np.array([xs.min() / 1.5, xs.max() * 1.5])
            for exponent, ls in ((-2, "--"), (-3, ":")):
                _reference_line(ax, span, y_mid, x_mid, exponent, color="black", lw=1.2, ls=ls,
                                label=f"$L^{{{exponent}}}$")
    if np.isfinite(spec.alpha.alpha):
        ax.plot([], [], " ", label=f"area pdf $\\alpha$ = {spec.alpha.alpha:.2f} ± {spec.alpha.sigma:.2f}\n"
                                   f"($\\to$ slope {offset - 2 * spec.alpha.alpha:.2f})")
    # Sizes as plain numbers at 1, 2, 5 × 10^k: readable over one decade or five.
    plain = matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}")
    ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(base=10, subs=(1.0,)))
    ax.xaxis.set_minor_locator(matplotlib.ticker.LogLocator(base=10, subs=(2.0, 5.0)))
    ax.xaxis.set_major_formatter(plain)
    ax.xaxis.set_minor_formatter(plain)
    ax.set_xlabel("floe size $L = \\sqrt{A}$ (km)")
    ax.set_ylabel("floes per km$^2$ per km of $L$ (km$^{-3}$)" if per_size else "floes per km$^2$ per size bin")
    region = "in the region" if within is not None else "in the domain"
    ax.set_title(f"{(title + '   ') if title else ''}FSD {region} at t = {_format_time(t)}", loc="left", fontsize=10)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    days, label = _time_axis(series.time.values)
    marker = "." if len(days) < 40 else None
    bx.plot(days, series.slope if per_size else series.slope_per_bin, color="#d62728", lw=1.5, marker=marker,
            label="least-squares slope")
    bx.plot(days, offset - 2 * series.alpha, color="#ff9896", lw=1.2, ls="--", marker=marker,
            label=f"{offset:.0f} $-$ 2$\\alpha$ (area-pdf MLE)")
    bx.set_xlabel(label)
    bx.set_ylabel("FSD slope on the left panel's axes", color="#d62728")
    bx.legend(fontsize=8, loc="upper left")
    cx = bx.twinx()
    cx.plot(days, series.floe_count, color="#1f77b4", lw=1.5)
    cx.set_ylabel("floes", color="#1f77b4")
    cx.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    bx.set_title("slope and floe count", loc="left", fontsize=10)
    bx.grid(True, alpha=0.3)
    fig.savefig(output)
    plt.close(fig)
    return Path(output)


def itd(store, output, *, bins=None, times: int = 5, within=None, figsize=(11.0, 4.5), dpi: int = 100,
        title=None) -> Path:
    """Ice thickness distribution ``g(h)`` (area-weighted) at ``times`` evenly spaced output
    times with the gamma fit of the last of them (paper Figure 14a), and the area-weighted
    mean, mode (fullest bin) and standard deviation through the run (Figure 14c)."""
    tree = _tree(store)
    ds = analysis.thickness_distribution(tree, bins=bins, within=within)
    n = ds.sizes["time"]
    picks = np.unique(np.linspace(0, n - 1, min(times, n)).round().astype(int))
    fig, (ax, bx) = plt.subplots(1, 2, figsize=figsize, dpi=dpi, layout="constrained")
    cmap = plt.get_cmap("viridis")
    edges = ds.h_edges.values
    for j, k in enumerate(picks):
        colour = cmap(j / max(len(picks) - 1, 1))
        ax.stairs(ds.g.values[k], edges, color=colour, lw=1.8, label=f"t = {_format_time(float(ds.time[k]))}")
    last = int(picks[-1])
    gamma = analysis.GammaFit(float(ds.gamma_shape[last]), float(ds.gamma_scale[last]))
    if np.isfinite(gamma.shape):
        hs = np.linspace(edges[0], edges[-1], 400)
        ax.plot(hs, gamma.pdf(hs), "--", color="black", lw=1.5,
                label=f"gamma fit (t = {_format_time(float(ds.time[last]))}):\n"
                      f"k = {gamma.shape:.2f}, $\\theta$ = {gamma.scale:.3g} m")
    ax.set_xlabel("thickness $h$ (m)")
    ax.set_ylabel("$g(h)$ (m$^{-1}$, area-weighted)")
    ax.set_title(f"{(title + '   ') if title else ''}ice thickness distribution", loc="left", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    days, label = _time_axis(ds.time.values)
    bx.plot(days, ds["mean"].values, color="#1f77b4", lw=2, label="mean")
    bx.plot(days, ds["mode"].values, color="#ff7f0e", lw=1.5, ls="--", label="mode (fullest bin)")
    bx.plot(days, ds["std"].values, color="#2ca02c", lw=1.5, label="standard deviation")
    bx.set_xlabel(label)
    bx.set_ylabel("thickness (m)")
    bx.set_title("area-weighted mean, mode and standard deviation", loc="left", fontsize=10)
    bx.legend(fontsize=8)
    bx.grid(True, alpha=0.3)
    fig.savefig(output)
    plt.close(fig)
    return Path(output)


def busiest_fracture_time(tree) -> int:
    """The output index followed by the most fracture links before the next output (the last index without any)."""
    times = np.asarray(tree["summary"]["time"].values, dtype=float)
    if "lineage" not in tree.children or times.size < 2:
        return times.size - 1
    lin = tree["lineage"].to_dataset()
    t = np.asarray(lin["time"].values, dtype=float)[np.asarray(lin["process"].values).astype(object) == "fracture"]
    counts = np.bincount(np.searchsorted(times, t, side="left") - 1, minlength=times.size)[:times.size]
    return int(np.argmax(counts)) if counts.max() > 0 else times.size - 1


def stress(store, output, *, time=None, within=None, figsize=(6.5, 6.0), dpi: int = 100, title=None) -> Path:
    """Floes' principal stresses against the Hibler yield curve (paper Figure 12a) at output ``time``.

    Red: floes that fracture before the next output time; blue: the others
    (:func:`floesim.analysis.floe_stresses`).  ``time`` None: the output time
    followed by the most fractures.  When every floe has the same strength
    ``P`` the axes are in kPa with the ellipse of that ``P``; otherwise each
    floe's stresses are divided by its own ``P`` and drawn against the ellipse
    of ``P = 1``.  Both axes are linear within twice the strength and
    logarithmic beyond (symlog), so the ellipse keeps its shape and floes far
    outside it stay in view.
    """
    tree = _tree(store)
    index = busiest_fracture_time(tree) if time is None else _time_index(tree, time)
    fs = analysis.floe_stresses(tree, index, within=within)
    P = fs.strength
    same = P.size > 0 and np.ptp(P) <= 1e-9 * np.abs(P).max()
    if same:
        scale, unit, P_draw = 1e-3, " (kPa)", float(P[0])
        s1, s2 = fs.sigma1 * scale, fs.sigma2 * scale
    else:
        scale, unit, P_draw = 1.0, " / P", 1.0
        with np.errstate(invalid="ignore", divide="ignore"):
            s1, s2 = fs.sigma1 / P, fs.sigma2 / P
    fig, ax = plt.subplots(figsize=figsize, dpi=dpi, layout="constrained")
    e1, e2 = analysis.hibler_ellipse(P_draw * scale if same else 1.0, fs.e)
    ax.plot(e1, e2, "--", color="black", lw=1.5,
            label=f"Hibler ellipse, e = {fs.e:g}" + (f", P = {P_draw / 1e3:.3g} kPa" if same else ""))
    calm = ~fs.fractures
    ax.plot(s1[calm], s2[calm], "o", color="#1f77b4", ms=4, alpha=0.7, label=f"no fracture ({int(calm.sum())})")
    ax.plot(s1[fs.fractures], s2[fs.fractures], "o", color="#d62728", ms=4, alpha=0.8,
            label=f"fracture before the next output ({int(fs.fractures.sum())})")
    # Linear within twice the strength (the ellipse undistorted), logarithmic beyond it, the same
    # on both axes: floes far outside the curve stay in view without shrinking it to a dot.
    reach = 2.0 * (P_draw * scale if same else 1.0)
    points = np.abs(np.concatenate([s1, s2, e1, e2]))
    top = float(np.nanmax(points[np.isfinite(points)])) * 1.3 if points.size else reach
    for axis in ("x", "y"):
        getattr(ax, f"set_{axis}scale")("symlog", linthresh=reach, linscale=1.5)
        getattr(ax, f"set_{axis}lim")(-max(top, reach), max(top, reach))
    ax.set_box_aspect(1)
    ax.axhline(0, color="grey", lw=0.6)
    ax.axvline(0, color="grey", lw=0.6)
    ax.set_xlabel(f"$\\sigma_1${unit}  (tension positive)")
    ax.set_ylabel(f"$\\sigma_2${unit}")
    ax.set_title(f"{(title + '   ') if title else ''}floe stresses at t = {_format_time(fs.time)}   "
                 f"(P* = {fs.P_star:.3g} N m$^{{-3}}$, C = {fs.C:g})", loc="left", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.savefig(output)
    plt.close(fig)
    return Path(output)


def summary(store, output, *, figsize=(11.0, 7.0), dpi: int = 100, title=None) -> Path:
    """The ``/summary`` time series: floe count, ice mass, kinetic energy and the mass budget residual."""
    tree = _tree(store)
    ds = analysis.summary_series(tree)
    t, label = _time_axis(ds.time.values)
    fig, axes = plt.subplots(2, 2, figsize=figsize, dpi=dpi, layout="constrained", sharex=True)
    a, b, c, d = axes.ravel()
    a.plot(t, ds.floe_count, color="#1f77b4", lw=2)
    a.set_ylabel("floes")
    a.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    a.set_title("floe count", loc="left", fontsize=10)
    b.plot(t, ds.total_mass / 1e12, color="#1f77b4", lw=2, label="living floes")
    if "exported_mass" in ds and float(np.nanmax(np.abs(ds.exported_mass))) > 0:
        b.plot(t, ds.exported_mass / 1e12, color="#ff7f0e", lw=1.5, label="exported (open sides)")
        b.plot(t, (ds.total_mass + ds.exported_mass) / 1e12, color="black", lw=1, ls="--", label="sum")
    b.set_ylabel("mass (Gt)")
    b.set_title("ice mass", loc="left", fontsize=10)
    b.legend(fontsize=8)
    c.plot(t, ds.kinetic_energy / 1e9, color="#9467bd", lw=2)
    c.set_ylabel("kinetic energy (GJ)")
    c.set_title("kinetic energy (translation + rotation)", loc="left", fontsize=10)
    if "mass_budget_residual" in ds:
        initial = float(ds.total_mass[0]) or 1.0
        d.plot(t, ds.mass_budget_residual / initial, color="#2ca02c", lw=1.5)
    d.set_ylabel("relative residual")
    d.set_title("mass budget: (living + exported + dissolved − grown) / initial − 1", loc="left", fontsize=10)
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    for ax in (c, d):
        ax.set_xlabel(label)
    if title:
        fig.suptitle(title)
    fig.savefig(output)
    plt.close(fig)
    return Path(output)


__all__ = ["frame", "animate", "fsd", "itd", "stress", "summary", "COLOR_FIELDS"]
