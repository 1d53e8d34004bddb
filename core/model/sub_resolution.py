"""Sub-resolution ice: ice below the floe resolution, carried on a regular grid.

Floes smaller than the model's minimum floe area leave the floe arrays, but
their ice stays ice: :class:`SubResolutionIce` holds, per cell of a regular
``nx × ny`` grid over the initial domain, its **mass** (kg) and the
**area** (m²) it covers, so its thickness ``mass / (ρ area)`` and its area
fraction ``area / cell area`` are known.  The state carries one such field
as ``state.sub_resolution`` (``None`` when no process keeps one), so every
process reads the same ice: the processes that compute a concentration add
its area fraction, thermodynamics grows and melts it, and the mass budget
counts its mass.

A cell's sub-resolution ice covers at most the cell: area pushed beyond that
(by deposits or by converging advection) is turned into thickness, mass kept
(the continuum models' mechanical redistribution in its simplest form);
:attr:`SubResolutionIce.area_ridged` counts it (m², cumulative).

Mass (kg) and area (m²) are cell totals; fractions are of the cell's area.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SubResolutionIce", "regrid_totals"]


class SubResolutionIce:
    """Ice mass and covered area per cell of ``grid = (x0, x1, y0, y1, nx, ny)`` (m).

    Arrays are ``(ny, nx)``, row 0 the southern row.
    """

    def __init__(self, grid, ice_density: float):
        x0, x1, y0, y1, nx, ny = grid
        self.grid = (float(x0), float(x1), float(y0), float(y1), int(nx), int(ny))
        self.ice_density = float(ice_density)
        self.cell_area = (x1 - x0) / nx * ((y1 - y0) / ny)
        self.mass = np.zeros((ny, nx))  # kg
        self.area = np.zeros((ny, nx))  # m²
        self.area_ridged = 0.0  # m², area turned into thickness where a cell was over-full

    # ------------------------------------------------------------ reading
    def total_mass(self) -> float:
        """Sub-resolution ice mass on the grid (kg)."""
        return float(self.mass.sum())

    def total_area(self) -> float:
        """Area the sub-resolution ice covers (m²)."""
        return float(self.area.sum())

    def fraction(self) -> np.ndarray:
        """Area fraction (1) of each cell covered by sub-resolution ice, in [0, 1]."""
        return self.area / self.cell_area

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates ``(x, y)`` (m), each ``(ny, nx)``."""
        x0, x1, y0, y1, nx, ny = self.grid
        return np.meshgrid(x0 + (x1 - x0) / nx * (np.arange(nx) + 0.5), y0 + (y1 - y0) / ny * (np.arange(ny) + 0.5))

    def thickness(self) -> np.ndarray:
        """Mean thickness (m) of the sub-resolution ice of each cell; NaN where there is none."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.area > 0, self.mass / (self.ice_density * self.area), np.nan)

    # ------------------------------------------------------------ changing
    def add(self, mass, area) -> None:
        """Add cell totals of ice ``mass`` (kg) covering ``area`` (m²), arrays of the grid's shape."""
        self.mass += np.asarray(mass, dtype=float).reshape(self.mass.shape)
        self.area += np.asarray(area, dtype=float).reshape(self.area.shape)
        self.fill_to_cells()

    def set(self, mass, area) -> None:
        """Replace the cell totals (kg, m²), e.g. after advection."""
        self.mass = np.asarray(mass, dtype=float).reshape(self.mass.shape).copy()
        self.area = np.asarray(area, dtype=float).reshape(self.area.shape).copy()
        # Ice with no area (or area with no ice) left by round-off is nothing.
        empty = (self.mass <= 0) | (self.area <= 0)
        self.mass[empty] = 0.0
        self.area[empty] = 0.0
        self.fill_to_cells()

    def set_thickness(self, h) -> None:
        """Give each cell's ice thickness ``h`` (m, ``(ny, nx)``) at the area it covers; a cell
        whose ``h`` is 0 or NaN loses its ice."""
        h = np.asarray(h, dtype=float)
        keep = (self.area > 0) & (h > 0)
        self.mass = np.where(keep, self.ice_density * self.area * np.where(keep, h, 0.0), 0.0)
        self.area = np.where(keep, self.area, 0.0)

    def fill_to_cells(self) -> None:
        """Where a cell's ice covers more than the cell, turn the excess area into thickness."""
        over = self.area > self.cell_area
        if over.any():
            self.area_ridged += float((self.area[over] - self.cell_area).sum())
            self.area[over] = self.cell_area


def _axis_weights(a0, a1, n_from, b0, b1, n_to) -> np.ndarray:
    """``(n_to, n_from)`` fraction of each source interval lying in each target interval."""
    src = np.linspace(a0, a1, n_from + 1)
    dst = np.linspace(b0, b1, n_to + 1)
    lo = np.maximum(dst[:-1, None], src[None, :-1])
    hi = np.minimum(dst[1:, None], src[None, 1:])
    return np.clip(hi - lo, 0.0, None) / np.diff(src)[None, :]


def regrid_totals(values, grid_from, grid_to) -> np.ndarray:
    """Cell totals ``values`` (``(ny, nx)`` of ``grid_from``) on the cells of ``grid_to``.

    Each source cell's total is shared among the target cells in proportion to
    the overlap of the two rectangles (totals are kept where the grids cover
    the same box).  Grids are ``(x0, x1, y0, y1, nx, ny)`` (m).
    """
    ax0, ax1, ay0, ay1, anx, any_ = grid_from
    bx0, bx1, by0, by1, bnx, bny = grid_to
    if tuple(grid_from) == tuple(grid_to):
        return np.asarray(values, dtype=float).copy()
    wx = _axis_weights(ax0, ax1, int(anx), bx0, bx1, int(bnx))
    wy = _axis_weights(ay0, ay1, int(any_), by0, by1, int(bny))
    return wy @ np.asarray(values, dtype=float) @ wx.T
