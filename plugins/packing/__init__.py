"""Packing: new floes in open water (paper 3.2, eq. 1).

Per call, on a regular ``nx × ny`` grid over the initial domain (each cell
clipped to the current domain):

1. open water of a cell = cell − floes (periodic images included) − coasts,
   by shapely set operations; the cell's ice concentration is
   ``1 − open / cell area`` (exact) plus the area fraction of its
   sub-resolution ice (``state.sub_resolution``: ice, though not placed, so
   it lowers the area to fill, not the water the new floes are drawn in);
2. a cell below its ``target`` concentration (a scalar or an ``ny × nx``
   list of lists, row 0 the southern row) is filled: ``max(1, round(open /
   floe_area))`` points are drawn uniformly in its open water (by triangles) (the plugin's
   own random stream, ``simulation.rng_for("packing")``: the same seed gives
   the same floes), their Voronoi cells are clipped to the open water (so
   they overlap no floe, coast or each other), parts with holes are cut
   through each hole until none is left (floes have no holes), and the pieces
   are taken in random order, each one that still fits below the target
   (``floe_area`` sets the pieces' size, and they are made smaller where
   that is needed for one to fit: a cell never ends above its target, and
   within about one piece below it);
3. new floes get thickness ``h`` or, with ``h: null``, eq. 1
   ``h0 = sqrt(2 k Δt_pack (T_ocean − T_air) / (ρ_ice L))``, with ``Δt_pack``
   the model time since the previous call (the first: since the start) and
   ``T_air`` at the piece centroid, mid-interval; where the air is not
   freezing no ice forms; velocity the local ocean velocity (``velocity:
   ocean``; the ``ocean`` config, zero for ``ocean=none``) or zero, no spin.

Slivers (clipped along floe edges) would need a tiny contact time step:
pieces with ``4 π A / P² < min_roundness`` (default 0.2, about a 13:1
rectangle) are not created either.

Minimum area rule: a piece smaller than ``min_area`` is not created, and
no mass is booked for it anywhere (the ice it would have been never
existed: new ice is created, not moved, so dropping a piece cannot break the
mass budget); its water stays open for the next call.  The mass created is
``/summary/packing_mass`` (kg, cumulative), so
``total_mass + exported_mass (+ dissolved) − thermo_mass_change −
packing_mass`` is constant.

Cost: an interval process (paper: every 5 500 steps); shapely 2 vectorized
operations, a Python loop over grid cells (not floes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
import shapely

import floesim
from floesim.engine.plugin import Plugin
from floesim.errors import ConfigError
from floesim.geometry.overlap import polygons_from_rings
from floesim.model.sub_resolution import regrid_totals
from floesim.params import param

from floesim.plugins.toolkit.ice_growth import stefan_thickness
from floesim.plugins.toolkit.scalar_forcing import build_scalar
from floesim.plugins.toolkit.shapes import GRID_SIZE, floe_polygons, translated

VELOCITIES = ("ocean", "zero")


def world_polygons_with_images(state, domain):
    """Shapely polygons of all floes in the world frame plus their periodic images
    that reach into the domain; returns ``(polygons, source_row)``."""
    polys = floe_polygons(state)
    rows = np.arange(state.n)
    shifts = [(0.0, 0.0)]
    xs = [0.0] + ([domain.width, -domain.width] if domain.periodic_x else [])
    ys = [0.0] + ([domain.height, -domain.height] if domain.periodic_y else [])
    shifts = [(sx, sy) for sx in xs for sy in ys if (sx, sy) != (0.0, 0.0)]
    out, src = [polys], [rows]
    for sx, sy in shifts:
        cx, cy = state.x + sx, state.y + sy
        near = ((cx + state.rmax > domain.x0) & (cx - state.rmax < domain.x1)
                & (cy + state.rmax > domain.y0) & (cy - state.rmax < domain.y1))
        if near.any():
            out.append(translated(polys[near], sx, sy))
            src.append(rows[near])
    return np.concatenate(out), np.concatenate(src)


def cut_holes(polygons, max_rounds=32):
    """Single polygons without holes covering the given polygons: each polygon with a hole is
    cut along the horizontal line through the middle of its first hole's y-range (which
    crosses the hole's interior, so both halves hold a notch instead), repeated until no
    holes are left.  A polygon still holed after ``max_rounds`` cuts (a degenerate hole) is
    dropped: new ice not created books no mass."""
    polygons = np.asarray(polygons, dtype=object)
    done = []
    for _ in range(max_rounds):
        holed = shapely.get_num_interior_rings(polygons) > 0
        done.append(polygons[~holed])
        polygons = polygons[holed]
        if polygons.size == 0:
            break
        _, hy0, _, hy1 = shapely.bounds(shapely.get_interior_ring(polygons, 0)).T
        y = 0.5 * (hy0 + hy1)
        x0, y0, x1, y1 = shapely.bounds(polygons).T
        below = shapely.intersection(polygons, shapely.box(x0 - 1, y0 - 1, x1 + 1, y), grid_size=GRID_SIZE)
        above = shapely.intersection(polygons, shapely.box(x0 - 1, y, x1 + 1, y1 + 1), grid_size=GRID_SIZE)
        parts = shapely.get_parts(np.concatenate((below, above)))
        polygons = parts[(shapely.get_type_id(parts) == 3) & (shapely.area(parts) > 0)]
    return np.concatenate(done)


class Packing(Plugin):
    """New floes in open water up to a target concentration; ``packing=default``."""

    # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize
    saved = ("rng", "last_time", "floes_added", "mass_added")

    @dataclass
    class Params:
        target: Any = param(0.9, "1, concentration to reach: a scalar, or an ny x nx list of lists (row 0 = south)")
        nx: int = param(10, "grid cells along x over the domain")
        ny: int = param(10, "grid cells along y over the domain")
        h: Optional[float] = param(None, "m, new-floe thickness; null: eq. 1 from T_air and the time since the last call")
        T_air: Any = param(-20.0, "°C, air temperature (thermo's when thermo is on)", follows="thermo.T_air")
        T_ocean: float = param(-1.8, "°C, ocean temperature (thermo's when thermo is on)", follows="thermo.T_ocean")
        k: float = param(2.14, "W m⁻¹ K⁻¹, ice conductivity (thermo's when thermo is on)", follows="thermo.k")
        L: float = param(2.93e5, "J kg⁻¹, latent heat of freezing (thermo's when thermo is on)", follows="thermo.L")
        velocity: str = param("ocean", "ocean (local ocean velocity) | zero")
        floe_area: float = param(2.0e7, "m² of open water per Voronoi point (sets the new floes' size)")
        min_area: float = param(2.0e6, "m²; smaller pieces are not created (no mass booked)",
                                follows="small_floes.min_area")
        min_roundness: float = param(0.2, "1, 4 pi A / P² (1 disc, 0.785 square): slivers (a ~13:1 rectangle or "
                                     "thinner) are not created")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        p = params
        if p.nx < 1 or p.ny < 1:
            raise ConfigError(f"nx, ny: must be >= 1, got {p.nx} x {p.ny}")
        if p.velocity not in VELOCITIES:
            raise ConfigError(f"velocity: must be one of {VELOCITIES}, got {p.velocity!r}")
        if p.h is not None and not (math.isfinite(p.h) and p.h > 0):
            raise ConfigError(f"h: must be a positive thickness or null (eq. 1), got {p.h}")
        for name in ("k", "L", "floe_area"):
            if not getattr(p, name) > 0:
                raise ConfigError(f"{name}: must be positive, got {getattr(p, name)}")
        if not p.min_area >= 0:
            raise ConfigError(f"min_area: must be >= 0, got {p.min_area}")
        if not 0 <= p.min_roundness < 1:
            raise ConfigError(f"min_roundness: must be in [0, 1), got {p.min_roundness}")
        target = np.asarray(p.target, dtype=float)
        if target.ndim == 0:
            target = np.full((p.ny, p.nx), float(target))
        if target.shape != (p.ny, p.nx):
            raise ConfigError(f"target: a scalar or an ny x nx = {p.ny} x {p.nx} list of lists, got shape {target.shape}")
        if not np.all((target >= 0) & (target <= 1)):
            raise ConfigError("target: concentrations must be in [0, 1]")
        self.target = target.ravel()
        self.mass_added = 0.0
        self.floes_added = 0

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        d = simulation.domain
        self.domain = d
        self.rng = simulation.rng_for(self.key)
        self.air_temperature = build_scalar(self.params.T_air, f"{self.key}.T_air", d)
        self.ocean = simulation.forcing.ocean if self.params.velocity == "ocean" else None
        nx, ny = self.params.nx, self.params.ny
        self.grid = (d.x0, d.x1, d.y0, d.y1, nx, ny)
        gx = np.linspace(d.x0, d.x1, nx + 1)
        gy = np.linspace(d.y0, d.y1, ny + 1)
        X0, Y0 = np.meshgrid(gx[:-1], gy[:-1])
        X1, Y1 = np.meshgrid(gx[1:], gy[1:])
        self.cells = shapely.box(X0.ravel(), Y0.ravel(), X1.ravel(), Y1.ravel())  # row-major: iy * nx + ix
        cx, cy, coff = simulation.coast
        self.coast = polygons_from_rings(cx, cy, coff) if coff.size > 1 else np.zeros(0, dtype=object)
        self.last_time = simulation.clock.time

    # ------------------------------------------------------------ geometry
    def open_water(self, state):
        """Per grid cell: ``(cell ∩ domain, open water)`` as shapely arrays (row-major cells)."""
        cells = shapely.intersection(self.cells, self.domain.box())
        obstacles, _ = world_polygons_with_images(state, self.domain)
        obstacles = np.concatenate((obstacles, self.coast))
        open_water = cells.copy()
        if obstacles.size:
            tree = shapely.STRtree(obstacles)
            cell_idx, obs_idx = tree.query(cells, predicate="intersects")
            if cell_idx.size:
                starts = np.flatnonzero(np.r_[True, cell_idx[1:] != cell_idx[:-1]])
                groups = np.split(obs_idx, starts[1:])
                for c, group in zip(cell_idx[starts], groups):
                    open_water[c] = shapely.difference(cells[c], shapely.union_all(obstacles[group], grid_size=GRID_SIZE),
                                                       grid_size=GRID_SIZE)
        return cells, open_water

    def _pieces(self, cell, water, deficit):
        """New-floe polygons for one cell: Voronoi pieces of the open water, chosen to meet ``deficit`` (m²)."""
        open_area = water.area
        # Pieces of about floe_area, and small enough (about half the deficit) that one fits in it,
        # but none below min_area.
        fits = math.ceil(2.0 * open_area / deficit)
        most = max(1, int(open_area // max(self.params.min_area, 1.0)))
        n_points = max(1, int(round(open_area / self.params.floe_area)), min(fits, most))
        points = self._points_in(water, n_points)
        if points.shape[0] < 2:
            pieces = np.array([water], dtype=object)
        else:
            vor = shapely.get_parts(shapely.voronoi_polygons(shapely.multipoints(points), extend_to=cell))
            pieces = shapely.intersection(vor, water, grid_size=GRID_SIZE)
        parts = shapely.get_parts(pieces)
        parts = parts[(shapely.get_type_id(parts) == 3) & (shapely.area(parts) > 0)]
        parts = cut_holes(parts)
        area = shapely.area(parts)
        roundness = 4 * np.pi * area / np.maximum(shapely.length(parts), 1e-300) ** 2
        parts = parts[(area >= self.params.min_area) & (roundness >= self.params.min_roundness)]
        if parts.size == 0:
            return parts
        parts = parts[self.rng.permutation(parts.size)]
        areas = shapely.area(parts)
        chosen = np.zeros(parts.size, dtype=bool)
        filled = 0.0
        for k in range(parts.size):
            if filled + areas[k] <= deficit:
                chosen[k] = True
                filled += areas[k]
        return parts[chosen]

    def _points_in(self, water, n_points):
        """``n_points`` uniform random points in a polygonal region: a constrained Delaunay
        triangulation, triangles drawn by area, uniform barycentric points (no rejection, so
        thin open water between floes costs no more than a square of it)."""
        tris = shapely.get_parts(shapely.constrained_delaunay_triangles(water))
        area = shapely.area(tris)
        if tris.size == 0 or not area.sum() > 0:
            return np.zeros((0, 2))
        corners = shapely.get_coordinates(shapely.get_exterior_ring(tris)).reshape(-1, 4, 2)[:, :3]
        pick = self.rng.choice(tris.size, size=n_points, p=area / area.sum())
        r1, r2 = self.rng.random(n_points), self.rng.random(n_points)
        s = np.sqrt(r1)[:, None]
        a, b, c = corners[pick, 0], corners[pick, 1], corners[pick, 2]
        return (1 - s) * a + s * (1 - r2[:, None]) * b + s * r2[:, None] * c

    def sub_resolution_area(self, state) -> np.ndarray | float:
        """Area (m², flat per packing cell) of the sub-resolution ice in each cell: it is ice, so it
        is not open water to fill (spread evenly over its own grid's cells, shared by rectangle overlap)."""
        ice = state.sub_resolution
        if ice is None:
            return 0.0
        return regrid_totals(ice.area, ice.grid, self.grid).ravel()

    # ------------------------------------------------------------ process
    @floesim.hookimpl
    def floesim_process(self, state, clock):
        interval = clock.time - self.last_time
        self.last_time = clock.time
        p = self.params
        cells, water = self.open_water(state)
        cell_area = shapely.area(cells)
        open_area = shapely.area(water)
        deficit = self.target * cell_area - (cell_area - open_area) - self.sub_resolution_area(state)
        new = []
        for c in np.flatnonzero((deficit > 0) & (open_area > 0)):
            new.append(self._pieces(cells[c], water[c], deficit[c]))
        polys = np.concatenate(new) if new else np.zeros(0, dtype=object)
        if polys.size == 0:
            return
        centroid = shapely.get_coordinates(shapely.centroid(polys))
        if p.h is not None:
            h = np.full(polys.size, float(p.h))
        else:
            t_mid = clock.time - 0.5 * interval
            delta = p.T_ocean - self.air_temperature.at(centroid[:, 0], centroid[:, 1], t_mid)
            freezing = (delta > 0) & (interval > 0)
            polys, centroid, delta = polys[freezing], centroid[freezing], delta[freezing]
            h = new_ice_thickness(delta, interval, p.k, state.ice_density, p.L)
            if polys.size == 0:
                return
        u = v = 0.0
        if self.ocean is not None:
            u, v = self.ocean.velocity(centroid[:, 0], centroid[:, 1], clock.time)
        ids = state.add(list(polys), h, u=u, v=v, time=clock.time, process=self.key)
        rows = np.arange(state.n - ids.size, state.n)
        self.mass_added += float(state.mass[rows].sum())
        self.floes_added += int(ids.size)

    # --------------------------------------------------------------- output
    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        return {
            "packing_mass": (self.mass_added, {"units": "kg", "long_name": "cumulative mass of new ice floes"}),
            "packing_floes_added": (float(self.floes_added), {"units": "1",
                                                              "long_name": "cumulative count of new ice floes"}),
        }


def new_ice_thickness(delta_t_air, interval, k, ice_density, latent_heat):
    """Eq. 1: ``sqrt(2 k interval (T_ocean − T_air) / (ρ_ice L))`` (m) — Stefan growth from zero."""
    return stefan_thickness(0.0, delta_t_air, interval, k, ice_density, latent_heat)
