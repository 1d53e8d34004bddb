"""Minimum floe area and dissolved ice (paper 5.1).

Floes smaller than ``min_area`` (m²; paper: 2 km² Nares, 4 km² compression)
leave the floe arrays.  Their mass goes into ``dissolved_mass``, a field on
the Eulerian grid (the ``grid`` plugin's ``nx × ny`` cells and centres over
the initial domain): each floe's mass is spread over the cells it covers in
proportion to the exact polygon ∩ cell areas (:mod:`floesim.geometry.rasterize`),
renormalized so the whole mass lands in the grid (a floe entirely outside the
grid goes to the cell nearest its centroid).

``advect: ocean`` moves the dissolved mass with the ocean velocity by a
conservative first-order upwind finite-volume step (face velocities from the
ocean field at the face centres; sub-cycled so ``(|u|/dx + |v|/dy) dt <= 1``,
which keeps it positive).  Walls and moving walls pass no flux, periodic
sides wrap, and mass leaving through an open side is added to
``state.exported_mass``: the grid total changes only by that.  ``advect:
none`` holds it in place.

This plugin is the single owner of dissolved ice: fracture pieces and
ground-off corners below the minimum area stay floes until this process
(later in the pipeline) takes them, so nothing is dissolved twice.

Output: ``/grid/dissolved_mass`` (kg m⁻², time × y × x); ``/summary``:
``dissolved_mass`` (kg, grid total), ``small_floes_count`` and
``small_floes_mass`` (floes and kg dissolved, cumulative),
``dissolved_exported_mass`` (kg advected out through open sides).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

import floesim
from floesim.engine.plugin import Plugin
from floesim.engine.products import CellGrid, FloeSizeLimit, Need
from floesim.errors import ConfigError
from floesim.geometry.ragged import take_slices
from floesim.geometry.rasterize import polygon_cell_overlaps
from floesim.model.sub_resolution import SubResolutionIce
from floesim.params import param


ADVECTION = ("ocean", "none")


def deposit(px, py, offsets, x, y, mass, grid, periodic_x, periodic_y, floe_area=None):
    """Cell totals (flat ``ny * nx``) of floes spread over the cells they cover.

    Returns the masses (kg) and, with ``floe_area`` (m², one per floe), the
    areas (m²) the floes cover in each cell: each floe's share of a cell is
    its polygon ∩ cell area over its area inside the grid, so a floe's whole
    mass and area land in the grid (a floe entirely outside it goes to the
    cell nearest its centroid).
    """
    x0, x1, y0, y1, nx, ny = grid
    floe, cell, area, _, _ = polygon_cell_overlaps(px, py, offsets, grid, periodic_x, periodic_y)
    covered = np.zeros(mass.size)
    np.add.at(covered, floe, area)
    has = covered > 0
    share = area / covered[floe]
    outside = None
    if not has.all():
        ix = np.clip(((x[~has] - x0) / (x1 - x0) * nx).astype(np.int64), 0, nx - 1)
        iy = np.clip(((y[~has] - y0) / (y1 - y0) * ny).astype(np.int64), 0, ny - 1)
        outside = iy * nx + ix

    def spread(values):
        out = np.zeros(nx * ny)
        np.add.at(out, cell, values[floe] * share)
        if outside is not None:
            np.add.at(out, outside, values[~has])
        return out

    if floe_area is None:
        return spread(mass)
    return spread(mass), spread(np.asarray(floe_area, dtype=float))


def upwind_step(mass, u_face, v_face, dt, dx, dy, sides):
    """One conservative upwind step of cell masses ``(ny, nx)`` (kg).

    ``u_face`` ``(ny, nx + 1)`` and ``v_face`` ``(ny + 1, nx)`` are the face
    velocities (m/s); ``sides`` maps west/east/south/north to ``wall``,
    ``periodic`` or ``open``.  Returns ``(new_mass, mass_out)`` where
    ``mass_out`` left through open sides.  Requires ``(|u|/dx + |v|/dy) dt <= 1``.
    """
    u = u_face.copy()
    v = v_face.copy()
    for side, face in (("west", (slice(None), 0)), ("east", (slice(None), -1))):
        if sides[side] == "wall":
            u[face] = 0.0
    for side, face in (("south", (0, slice(None))), ("north", (-1, slice(None)))):
        if sides[side] == "wall":
            v[face] = 0.0
    if sides["west"] == "periodic":
        u[:, -1] = u[:, 0]
    if sides["south"] == "periodic":
        v[-1, :] = v[0, :]
    # Ghost cells: the wrapped neighbour on periodic sides, empty water elsewhere.
    gx = np.zeros((mass.shape[0], mass.shape[1] + 2))
    gx[:, 1:-1] = mass
    if sides["west"] == "periodic":
        gx[:, 0], gx[:, -1] = mass[:, -1], mass[:, 0]
    gy = np.zeros((mass.shape[0] + 2, mass.shape[1]))
    gy[1:-1] = mass
    if sides["south"] == "periodic":
        gy[0], gy[-1] = mass[-1], mass[0]
    fx = np.where(u > 0, u * gx[:, :-1], u * gx[:, 1:]) * (dt / dx)  # kg through each x face, +x
    fy = np.where(v > 0, v * gy[:-1], v * gy[1:]) * (dt / dy)
    new = mass + fx[:, :-1] - fx[:, 1:] + fy[:-1] - fy[1:]
    out = 0.0
    if sides["west"] == "open":
        out += float(-fx[:, 0][fx[:, 0] < 0].sum())
    if sides["east"] == "open":
        out += float(fx[:, -1][fx[:, -1] > 0].sum())
    if sides["south"] == "open":
        out += float(-fy[0][fy[0] < 0].sum())
    if sides["north"] == "open":
        out += float(fy[-1][fy[-1] > 0].sum())
    return new, out


class SmallFloes(Plugin):
    """Remove floes below the minimum area into a gridded dissolved-ice field."""

    # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize
    saved = ("last_time", "count", "exported", "mass_dissolved")

    provides = (FloeSizeLimit,)
    needs = (Need(CellGrid, optional=True),)  # the grid process's cells, when it runs

    def make_products(self, simulation):
        """:class:`~floesim.engine.products.FloeSizeLimit`: ``min_area``."""
        return {FloeSizeLimit: FloeSizeLimit(float(self.params.min_area))}

    @dataclass
    class Params:
        min_area: float = param(2e6, "m² (paper: 2 km² Nares, 4 km² compression)")
        advect: str = param("ocean", "ocean | none: how the dissolved ice moves")
        nx: Optional[int] = param(None, "grid cells along x; null: the grid plugin's (10 without one)")
        ny: Optional[int] = param(None, "grid cells along y; null: the grid plugin's (10 without one)")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        p = params
        if not p.min_area >= 0:
            raise ConfigError(f"min_area: must be >= 0 (m²), got {p.min_area}")
        if p.advect not in ADVECTION:
            raise ConfigError(f"advect: must be one of {ADVECTION}, got {p.advect!r}")
        for name in ("nx", "ny"):
            if getattr(p, name) is not None and getattr(p, name) < 1:
                raise ConfigError(f"{name}: must be >= 1, got {getattr(p, name)}")
        self.count = 0
        self.mass_dissolved = 0.0
        self.exported = 0.0

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        d = simulation.domain
        cells = simulation.products.get(self, CellGrid)
        nx, ny = self.params.nx, self.params.ny
        if cells is not None:
            gx, gy = cells.nx, cells.ny
            if (nx not in (None, gx)) or (ny not in (None, gy)):
                grid_key = simulation.products.provider_of(CellGrid).key
                raise ConfigError(f"{self.key}.nx, ny: {nx} x {ny} differ from the {grid_key} process's "
                                  f"{gx} x {gy}; dissolved mass shares its grid (leave them null)")
            nx, ny = gx, gy
        nx, ny = nx or 10, ny or 10
        self.grid = (d.x0, d.x1, d.y0, d.y1, nx, ny)
        self.dx, self.dy = d.width / nx, d.height / ny
        self.cell_area = self.dx * self.dy
        self.periodic = (d.periodic_x, d.periodic_y)
        self.sides = {s: ("wall" if getattr(d, s) in ("wall", "moving") else getattr(d, s))
                      for s in ("north", "south", "east", "west")}
        held = simulation.state.sub_resolution  # a restored or handed-in state keeps its ice
        if held is None:
            simulation.state.sub_resolution = SubResolutionIce(self.grid, simulation.state.ice_density)
        elif held.grid != tuple(self.grid):
            raise ConfigError(f"{self.key}: the state's sub-resolution ice lies on the grid {held.grid}, "
                              f"not this process's {self.grid}")
        xc = d.x0 + self.dx * (np.arange(nx) + 0.5)
        yc = d.y0 + self.dy * (np.arange(ny) + 0.5)
        self.ocean = None
        if self.params.advect == "ocean":
            self.ocean = simulation.forcing.ocean
            if self.ocean is None:
                raise ConfigError(f"{self.key}.advect: 'ocean' needs an ocean field (ocean=none); "
                                  f"use {self.key}.advect=none")
            xf = d.x0 + self.dx * np.arange(nx + 1)
            yf = d.y0 + self.dy * np.arange(ny + 1)
            self._xface = np.meshgrid(xf, yc)  # x faces: (ny, nx + 1)
            self._yface = np.meshgrid(xc, yf)  # y faces: (ny + 1, nx)
        self.last_time = simulation.clock.time
        if simulation.writer is not None and cells is None:
            simulation.writer.set_group_coords("grid", {
                "x": (xc, {"units": "m", "axis": "X", "long_name": "cell centre x"}),
                "y": (yc, {"units": "m", "axis": "Y", "long_name": "cell centre y"}),
            })

    # ------------------------------------------------------------ process
    @floesim.hookimpl
    def floesim_process(self, state, clock):
        elapsed = clock.time - self.last_time
        self.last_time = clock.time
        ice = state.sub_resolution
        if self.ocean is not None and elapsed > 0 and ice.mass.any():
            state.exported_mass += self.advect(ice, elapsed, clock.time)
        if state.n:
            small = np.flatnonzero(state.area < self.params.min_area)
            if small.size:
                self.dissolve(state, small)

    def dissolve(self, state, rows) -> None:
        """Move floes ``rows`` into the dissolved field and out of the state."""
        px, py = state.world_vertices()
        index, offsets = take_slices(state.offsets, rows)
        mass = state.mass[rows]
        cell_mass, cell_area = deposit(px[index], py[index], offsets, state.x[rows], state.y[rows], mass,
                                       self.grid, *self.periodic, floe_area=state.area[rows])
        state.sub_resolution.add(cell_mass, cell_area)
        self.count += rows.size
        self.mass_dissolved += float(mass.sum())
        state.remove(rows)

    def advect(self, ice, elapsed, time) -> float:
        """Advect the sub-resolution ice ``ice`` (its mass and area alike) over ``elapsed`` s;
        return the mass (kg) that left the grid."""
        uf, _ = self.ocean.velocity(*self._xface, time)
        _, vf = self.ocean.velocity(*self._yface, time)
        uf = np.broadcast_to(np.asarray(uf, dtype=float), self._xface[0].shape)
        vf = np.broadcast_to(np.asarray(vf, dtype=float), self._yface[0].shape)
        rate = np.max(np.abs(uf)) / self.dx + np.max(np.abs(vf)) / self.dy
        substeps = max(1, math.ceil(rate * elapsed))
        dt = elapsed / substeps
        left = 0.0
        mass, area = ice.mass, ice.area
        for _ in range(substeps):
            mass, out = upwind_step(mass, uf, vf, dt, self.dx, self.dy, self.sides)
            area, _ = upwind_step(area, uf, vf, dt, self.dx, self.dy, self.sides)
            left += out
        ice.set(mass, area)
        self.exported += left
        return left

    # ------------------------------------------------------------- output
    @floesim.hookimpl
    def floesim_diagnostics(self, state, clock):
        ice = state.sub_resolution
        return {
            "grid/dissolved_mass": (ice.mass / self.cell_area, {
                "units": "kg m-2", "long_name": "sub-resolution ice mass per unit area (floes below the minimum area)"}),
            "grid/sub_resolution_concentration": (ice.fraction(), {
                "units": "1", "long_name": "area fraction covered by sub-resolution ice"}),
            "grid/sub_resolution_thickness": (ice.thickness(), {
                "units": "m", "long_name": "mean thickness of the sub-resolution ice (NaN: none)"}),
        }

    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        ice = state.sub_resolution
        return {
            "dissolved_mass": (ice.total_mass(), {"units": "kg", "long_name": "sub-resolution ice mass on the grid"}),
            "sub_resolution_area": (ice.total_area(), {"units": "m2", "long_name": "area covered by sub-resolution ice"}),
            "sub_resolution_area_ridged": (ice.area_ridged, {
                "units": "m2", "long_name": "sub-resolution ice area turned into thickness where a cell was over-full "
                                            "(cumulative)"}),
            f"{self.key}_count": (self.count, {"units": "1", "long_name": "floes dissolved (cumulative)"}),
            f"{self.key}_mass": (self.mass_dissolved, {"units": "kg", "long_name": "mass dissolved (cumulative)"}),
            "dissolved_exported_mass": (self.exported, {"units": "kg",
                                                        "long_name": "dissolved mass advected out through open "
                                                                     "sides (cumulative, in exported_mass)"}),
        }
