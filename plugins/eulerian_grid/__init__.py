"""Eulerian grid diagnostics (docs/physics/model.md section 7, paper 6.2).

At output steps only (no cost otherwise), floes are rasterized onto a
regular ``nx × ny`` grid over the initial domain by exact polygon ∩ cell
areas (:mod:`floesim.geometry.rasterize`, periodic sides wrapped), giving per cell:

==========================  =======  =============================================
``concentration``           1        sea-ice concentration: floes and sub-resolution ice, in [0, 1]
``resolved_concentration``  1        area of the union of the floes / cell area, in [0, 1] (to 1e-15)
``thickness``               m        floe volume / floe area (mean over the floes)
``u``, ``v``                m s-1    mass-weighted floe velocity
``mass``                    kg m-2   floe mass per unit area
``stress_xx/xy/yy``         Pa       volume-weighted floe stress (with a collision plugin)
==========================  =======  =============================================

written to the output group ``/grid`` with dims ``(time, y, x)`` and cell
centre coordinates ``x``, ``y``.  Cells without ice hold NaN for
thickness, velocity and stress.

Sub-resolution ice (``state.sub_resolution``, kept by ``small_floes`` on this
grid) counts in ``concentration``: resolved coverage plus its area fraction,
at most 1 (where floes have moved over a cell's sub-resolution ice the two
overlap; the sum is then capped at full cover).  Its own fields are written
by ``small_floes`` (``dissolved_mass``, ``sub_resolution_concentration``,
``sub_resolution_thickness``); ``thickness``, ``mass``, velocity and stress
are the floes'.

Floes in contact overlap a little, so the sum of floe areas in a cell can
exceed the cell (1.03 in the compression scene).  ``concentration`` is the
area the ice *covers*: the union of the floes (periodic ghosts included)
within each cell, by shapely (output steps only; 0.1–0.25 s per record at
300 floes and ~0.3 s at 1 000 on a loaded 2-core machine, against ~0.03 s
for the other fields).  ``concentration: sum`` reports the sum of floe areas
instead: fast, but above 1 where floes overlap.  Thickness, mass, velocity and stress stay sums
over floes (overlapping ice counted in each floe), so ``mass`` integrates
to the total mass exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

import floesim
from floesim.engine.plugin import Plugin
from floesim.engine.products import CellGrid
from floesim.errors import ConfigError
from floesim.geometry.rasterize import cell_boxes, cell_sums, polygon_cell_overlaps, union_coverage
from floesim.params import param


# Snap grid of the overlay: None is GEOS's floating overlay (it falls back to snapping
# by itself when noding fails); a fixed grid was 2x slower for the same result (1e-10).
COVERAGE_PRECISION = None


class EulerianGrid(Plugin):
    """Concentration, thickness, velocity and stress on a coarse grid."""

    saved = ()  # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize

    provides = (CellGrid,)

    @dataclass
    class Params:
        nx: int = param(10, "grid cells along x over the domain")
        ny: int = param(10, "grid cells along y over the domain")
        concentration: str = param("union", "union: area covered, in [0, 1] (shapely, output steps); "
                                   "sum: floe areas (fast, > 1 where floes overlap)")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        if params.nx < 1 or params.ny < 1:
            raise ConfigError(f"nx, ny: must be >= 1, got {params.nx} x {params.ny}")
        if params.concentration not in ("union", "sum"):
            raise ConfigError(f"concentration: must be 'union' or 'sum', got {params.concentration!r}")

    def make_products(self, simulation):
        """The cell layout (:class:`~floesim.engine.products.CellGrid`) other processes share."""
        return {CellGrid: CellGrid(self.params.nx, self.params.ny)}

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        d = simulation.domain
        self.grid = (d.x0, d.x1, d.y0, d.y1, self.params.nx, self.params.ny)
        self.periodic = (d.periodic_x, d.periodic_y)
        self.cell_area = (d.width / self.params.nx) * (d.height / self.params.ny)
        dx, dy = d.width / self.params.nx, d.height / self.params.ny
        self.x = d.x0 + dx * (np.arange(self.params.nx) + 0.5)
        self.y = d.y0 + dy * (np.arange(self.params.ny) + 0.5)
        if simulation.writer is not None:
            simulation.writer.set_group_coords("grid", {
                "x": (self.x, {"units": "m", "axis": "X", "long_name": "cell centre x"}),
                "y": (self.y, {"units": "m", "axis": "Y", "long_name": "cell centre y"}),
            })

    def fields(self, state):
        """The gridded fields as ``{name: ((ny, nx) array, attrs)}``."""
        shape = (self.params.ny, self.params.nx)
        n_cells = shape[0] * shape[1]
        px, py = state.world_vertices()
        floe, cell, area, _, _ = polygon_cell_overlaps(px, py, state.offsets, self.grid, *self.periodic)
        ice = cell_sums(floe, cell, area, None, n_cells)
        volume = cell_sums(floe, cell, area, state.h, n_cells)
        weight = state.h * state.ice_density
        mass = cell_sums(floe, cell, area, weight, n_cells)
        with np.errstate(invalid="ignore", divide="ignore"):
            union = self.params.concentration == "union"
            if union:
                resolved = self.coverage(px, py, state.offsets)
                resolved_name = "concentration of the floes (area covered by the union of floes)"
                total_name = "sea-ice concentration (area covered by the union of floes)"
            else:
                resolved = ice / self.cell_area
                resolved_name = total_name = "sum of floe areas / cell area (overlaps count twice)"
            total = resolved
            if state.sub_resolution is not None:
                total = resolved + state.sub_resolution.fraction().ravel()
                total_name = "sea-ice concentration: floes and sub-resolution ice"
                if union:
                    total, total_name = np.minimum(total, 1.0), total_name + ", at most 1"
            out = {
                "resolved_concentration": (resolved, "1", resolved_name),
                "concentration": (total, "1", total_name),
                "thickness": (np.where(ice > 0, volume / ice, np.nan), "m", "mean floe thickness over ice"),
                "mass": (mass / self.cell_area, "kg m-2", "ice mass per unit area"),
                "u": (np.where(mass > 0, cell_sums(floe, cell, area, weight * state.u, n_cells) / mass, np.nan),
                      "m s-1", "mass-weighted ice velocity, x"),
                "v": (np.where(mass > 0, cell_sums(floe, cell, area, weight * state.v, n_cells) / mass, np.nan),
                      "m s-1", "mass-weighted ice velocity, y"),
            }
            if "stress" in state.fields:
                st = state.fields["stress"]
                for name, (a, b) in (("stress_xx", (0, 0)), ("stress_xy", (0, 1)), ("stress_yy", (1, 1))):
                    s = cell_sums(floe, cell, area, state.h * st[:, a, b], n_cells)
                    out[name] = (np.where(volume > 0, s / volume, np.nan), "Pa", f"volume-weighted floe {name}")
        return {name: (values.reshape(shape), {"units": units, "long_name": long_name})
                for name, (values, units, long_name) in out.items()}

    def coverage(self, px, py, offsets) -> np.ndarray:
        """Fraction of each cell (flat, row-major ``(ny, nx)``) covered by the union of the floes.

        Floes (and ghost copies of those reaching across periodic sides) are clipped to
        the cells they meet, and the pieces of each cell are merged
        (:func:`floesim.geometry.rasterize.union_coverage`).
        """
        cells = cell_boxes(self.grid)
        covered = union_coverage(px, py, offsets, cells, self.grid[:4], *self.periodic, grid_size=COVERAGE_PRECISION)
        # Divided by each box's own (shapely) area, so a fully covered cell gives exactly 1.
        return covered / shapely.area(cells)

    @floesim.hookimpl
    def floesim_diagnostics(self, state, clock):
        return {f"grid/{name}": value for name, value in self.fields(state).items()}
