"""Built-in fracture criteria (paper 4.1.2, Figure 5).

Stresses are tension positive, ``sigma1 >= sigma2`` (Pa); see
:class:`floesim.plugins.fracture.FractureCriterion`.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from floesim.engine.products import CellGrid, Need
from floesim.errors import ConfigError
from floesim.geometry.rasterize import cell_boxes, union_coverage
from floesim.model.sub_resolution import regrid_totals
from .criterion import FractureCriterion


def land_union(coast):
    """The union of the land polygons ``coast = (x, y, offsets)`` (m), or None without land."""
    if coast is None or len(coast[2]) < 2:
        return None
    x, y, offsets = coast
    return shapely.union_all([shapely.Polygon(np.column_stack((x[a:b], y[a:b])))
                              for a, b in zip(offsets[:-1], offsets[1:])])


def domain_concentration(state, ocean: float) -> float:
    """Ice concentration (1) of the domain: the area of all floes and of the sub-resolution ice
    over the ``ocean`` area (m²), at most 1 (overlapping floes count once at most)."""
    if not ocean:
        return 1.0
    ice = float(state.area.sum())
    if state.sub_resolution is not None:
        ice += state.sub_resolution.total_area()
    return min(1.0, ice / ocean)


def ocean_area(domain, coast) -> float:
    """Area (m²) of the domain box not covered by the land polygons ``coast = (x, y, offsets)``."""
    land = land_union(coast)
    if land is None:
        return domain.area
    return domain.area - shapely.intersection(land, shapely.box(domain.x0, domain.y0, domain.x1, domain.y1)).area


THICKNESS = ("mean", "own")
"""``Hibler(thickness=...)``: ``P`` from the mean thickness of all floes (the peers') or each floe's own."""

DEFAULT_CONCENTRATION_CELL = 10000.0
"""m: side of the concentration cells of ``concentration: local`` without the grid plugin."""


class Hibler(FractureCriterion):
    """Hibler's (1979) elliptical yield curve as a failure envelope.

    Strength ``P = P_star h exp(-C (1 - c))`` (Pa) from a thickness ``h``
    and the ice concentration ``c``.  ``P_star`` is in Pa per metre of
    thickness (N m⁻³): the floe stress of eq. 9 is already divided by the
    thickness, and both reference codes compare it with ``P* h`` directly.
    ``thickness``: ``"mean"`` (the default, as MATLAB SubZero and
    Subzero.jl): ``h`` is the mean thickness of all floes at the call, one
    strength for the whole pack; ``"own"``: each floe's own, so a thicker
    floe is stronger.  Defaults ``P_star = 2.25e5``, ``C = 20``: the peers'
    values (the paper's Tables 2 and 3 print 1e5 and 5e3).  With
    ``s_I = (sigma1 + sigma2) / 2`` and
    ``s_II = (sigma1 - sigma2) / 2`` the ellipse is::

        ((s_I + P/2) / (P/2))² + (s_II / (P / (2 e)))² = 1

    centred on isotropic compression ``-P/2``, through the origin (no
    tensile strength) and through ``-P``; a floe fails strictly outside it.

    ``concentration``:

    * a number in (0, 1]: fixed (1: ``P = P* h``, the paper's strength "for
      fully ice-covered regions"; MATLAB SubZero's main loop passes
      ``compactness = 1``);
    * ``None`` (the default): the ice concentration of the domain at each
      call, the area of all ice (floes and sub-resolution ice,
      ``state.sub_resolution``) over the ocean area (the domain minus the
      land of ``coast.source`` inside it), at most 1.  With ``C = 20`` a concentration of 0.8
      weakens the ice 50-fold, 0.2 (the Nares strait box) 10⁷-fold (README,
      "Where it disagrees");
    * ``"local"``: each floe's own ``c``, the compactness ``A`` of Hibler
      (1979) and of continuum models: the fraction of the *ocean* area of the
      Eulerian cell holding the floe's centroid that ice covers, at each call.
      The cells are the grid plugin's (``grid.nx × grid.ny`` over the initial
      domain) when it runs, else squares of side ``concentration_cell`` (m;
      default :data:`DEFAULT_CONCENTRATION_CELL` = 10 km), ``round(width /
      concentration_cell)`` by ``round(height / concentration_cell)`` of them
      (at least 1) tiling the initial domain; ``concentration_cell`` set
      overrides the grid plugin's cells.  A cell's ocean is the cell inside
      the current domain (moving walls) minus the land of ``coast.source``;
      the covered area is the union of the floes within that ocean
      (:func:`floesim.geometry.rasterize.union_coverage`: overlaps count once, ice
      lying on land is not counted, periodic ghosts are), plus the area of
      the sub-resolution ice in the cell (shared from its grid by rectangle
      overlap, :func:`floesim.model.sub_resolution.regrid_totals`), and ``c = covered /
      ocean`` clipped to [0, 1].  A centroid beyond a periodic side belongs to
      the wrapped cell; beyond a non-periodic side (open side, a floe pushed
      past a wall) to the nearest edge cell.  A cell with no ocean (all land,
      or ocean under 1e-9 of the cell) gives ``c = 1``: a floe whose centroid
      lies on land is confined by it as by ice.

      Only floes whose stress could go either way are looked up: the ellipse
      of strength ``P`` is ``P`` times that of strength 1, a convex set
      through the origin, so it grows with ``P`` and a floe failing at
      ``c = 1`` (``P* h``) fails at any ``c``, one holding at ``c = 0``
      (``P* h e^{-C}``) holds at any ``c``; the coverage is computed for the
      cells of the others only.
    """

    needs = (Need(CellGrid, optional=True),)  # concentration: local uses the grid process's cells

    def __init__(self, P_star=2.25e5, C=20.0, e=2.0, concentration=None, concentration_cell=None,
                 thickness="mean"):
        if thickness not in THICKNESS:
            raise ConfigError(f"thickness: must be one of {THICKNESS}, got {thickness!r}")
        self.thickness = thickness
        if not P_star > 0:
            raise ConfigError(f"P_star: must be positive (Pa per m of thickness), got {P_star}")
        if not e > 0:
            raise ConfigError(f"e: ellipse axis ratio must be positive, got {e}")
        if C < 0:
            raise ConfigError(f"C: must be >= 0, got {C}")
        number = isinstance(concentration, (int, float)) and not isinstance(concentration, bool)
        if not (concentration is None or concentration == "local" or (number and 0 < concentration <= 1)):
            raise ConfigError(f"concentration: must be in (0, 1], null (domain) or 'local', got {concentration!r}")
        if number:
            concentration = float(concentration)
        if concentration_cell is not None and not (isinstance(concentration_cell, (int, float))
                                                   and not isinstance(concentration_cell, bool)
                                                   and math.isfinite(concentration_cell) and concentration_cell > 0):
            raise ConfigError(f"concentration_cell: must be a positive length (m) or null, got {concentration_cell!r}")
        self.P_star, self.C, self.e = float(P_star), float(C), float(e)
        self.concentration = concentration
        self.concentration_cell = None if concentration_cell is None else float(concentration_cell)
        self._ocean_area = None
        self._grid = None

    def setup(self, simulation):
        self._ocean_area = ocean_area(simulation.domain, simulation.coast)
        if self.concentration == "local":
            d = simulation.domain
            if self.concentration_cell is None:
                grid = simulation.products.get(self, CellGrid)
                cells = (grid.nx, grid.ny) if grid is not None else None
            else:
                cells = None
            if cells is None:
                side = self.concentration_cell or DEFAULT_CONCENTRATION_CELL
                cells = (max(1, round(d.width / side)), max(1, round(d.height / side)))
            self.set_grid((d.x0, d.x1, d.y0, d.y1, *cells), simulation.domain, simulation.coast)

    def set_grid(self, grid, domain, coast=None):
        """Use the cells of ``grid = (x0, x1, y0, y1, nx, ny)`` (m) for ``concentration: local``.

        ``domain``: the :class:`~floesim.model.domain.Domain` (its sides say which
        directions are periodic; its current box bounds the cells' ocean);
        ``coast``: land polygons ``(x, y, offsets)`` or None.
        """
        self._grid = tuple(grid)
        self._domain = domain
        self._periodic = (domain.periodic_x, domain.periodic_y)
        self._cells = cell_boxes(self._grid)
        self._land = land_union(coast)
        self._box = None
        self._ocean_regions()

    def _ocean_regions(self):
        """Ocean part of every cell (cell ∩ current domain − land) and its area (m²), kept while the box stays."""
        d = self._domain
        box = (d.x0, d.y0, d.x1, d.y1)
        if box != self._box:
            regions = shapely.intersection(self._cells, shapely.box(*box))
            if self._land is not None:
                regions = shapely.difference(regions, self._land)
            self._regions, self._region_area, self._box = regions, shapely.area(regions), box
        return self._regions, self._region_area

    def cell_of(self, x, y) -> np.ndarray:
        """Flat cell index (row-major ``(ny, nx)``) of the points ``x, y`` (m): wrapped across
        periodic sides, clamped to the edge cells across the others."""
        x0, x1, y0, y1, nx, ny = self._grid
        ix = np.floor((np.asarray(x) - x0) / ((x1 - x0) / nx)).astype(np.int64)
        iy = np.floor((np.asarray(y) - y0) / ((y1 - y0) / ny)).astype(np.int64)
        ix = np.mod(ix, nx) if self._periodic[0] else np.clip(ix, 0, nx - 1)
        iy = np.mod(iy, ny) if self._periodic[1] else np.clip(iy, 0, ny - 1)
        return iy * nx + ix

    def local_concentration(self, state, rows=None) -> np.ndarray:
        """Ice concentration (1) of the ocean of the cell holding each floe's centroid.

        ``rows``: the floes asked about (default: all); the coverage is computed for their cells only.
        """
        if self._grid is None:
            raise RuntimeError("Hibler(concentration='local'): call setup(simulation) or set_grid(...) first")
        rows = np.arange(state.n) if rows is None else np.asarray(rows)
        cell = self.cell_of(state.x[rows], state.y[rows])
        need, where = np.unique(cell, return_inverse=True)
        regions, ocean = self._ocean_regions()
        px, py = state.world_vertices()
        covered = union_coverage(px, py, state.offsets, regions[need], self._grid[:4], *self._periodic)
        if state.sub_resolution is not None:
            ice = state.sub_resolution
            covered = covered + regrid_totals(ice.area, ice.grid, self._grid).ravel()[need]
        cell_area = self._cells_area()
        with np.errstate(invalid="ignore", divide="ignore"):
            c = np.where(ocean[need] > 1e-9 * cell_area, np.clip(covered / ocean[need], 0.0, 1.0), 1.0)
        return c[where]

    def _cells_area(self) -> float:
        x0, x1, y0, y1, nx, ny = self._grid
        return (x1 - x0) / nx * ((y1 - y0) / ny)

    def _concentration(self, state, rows=None):
        c = self.concentration
        if c == "local":
            return self.local_concentration(state, rows)
        if c is None:
            c = domain_concentration(state, self._ocean_area)
        return c

    def thickness_of(self, state) -> np.ndarray:
        """The thickness ``h`` (m) of each floe's strength: the mean of all floes' or its own."""
        if self.thickness == "mean":
            return np.full(state.n, float(state.h.mean()) if state.n else 0.0)
        return state.h

    def strength(self, state) -> np.ndarray:
        """``P`` (Pa) per floe."""
        c = self._concentration(state)
        h = self.thickness_of(state)
        if isinstance(c, np.ndarray):
            return self.P_star * h * np.exp(-self.C * (1.0 - c))
        return self.P_star * h * math.exp(-self.C * (1.0 - c))

    def _outside(self, P, sigma1, sigma2):
        half = 0.5 * P
        mean = 0.5 * (sigma1 + sigma2)
        shear = 0.5 * (sigma1 - sigma2)
        return ((mean + half) / half) ** 2 + (shear * self.e / half) ** 2 > 1.0

    def failed(self, state, sigma1, sigma2):
        if self.concentration != "local":
            return self._outside(self.strength(state), sigma1, sigma2)
        full = self.P_star * self.thickness_of(state)
        out = self._outside(full, sigma1, sigma2)  # fails at any c
        rows = np.flatnonzero(~out & self._outside(full * math.exp(-self.C), sigma1, sigma2))
        if rows.size:
            P = full[rows] * np.exp(-self.C * (1.0 - self.local_concentration(state, rows)))
            out[rows] = self._outside(P, sigma1[rows], sigma2[rows])
        return out


class MohrCoulomb(FractureCriterion):
    """Coulombic failure (Weiss & Schulson 2009; paper Figure 5), closed in compression as in
    both peers' Mohr's cone.

    In compressive principal stresses ``p1 = -sigma2 >= p2 = -sigma1`` the
    Coulomb envelope is ``p1 = q p2 + sigma_c``: a floe fails where
    ``q sigma1 - sigma2 > sigma_c`` (uniaxial tensile strength ``sigma_c / q``;
    the cone's apex is isotropic tension ``sigma_c / (q - 1)``).  MATLAB SubZero
    (``fracture.m``) and Subzero.jl (``MohrsConeFractureCriteria``) close the
    cone into a triangle in (sigma1, sigma2) space with the vertex
    ``(-Sig11, -(q Sig11 + sigma_c))`` and its mirror image, ``Sig11 =
    -3.375e4`` Pa: its third side is the cap ``sigma1 + sigma2 = -2 p_cap``,
    ``p_cap = ((1 + q) Sig11 + sigma_c) / 2`` = 20 375 Pa.  Here the cap is
    given by that mean compressive stress, ``cap_pressure`` (Pa; its default
    is the peers' triangle, and unlike ``Sig11`` it stays a cap when
    ``sigma_c`` changes): a floe also fails where ``-(sigma1 + sigma2)/2 >
    cap_pressure``, however it is confined (the uniaxial compressive strength
    is then ``min(sigma_c, 2 cap_pressure)``).  Without the cap
    (``cap_pressure=None``: the paper's equation alone) a confined floe never
    fails: a packed box under compression jams into an elastic solid storing
    the walls' work until a floe squeezed between two deep overlaps pops out
    (docs/notes/compression_runaway.md).
    """

    def __init__(self, q=5.2, sigma_c=2.5e5, cap_pressure=20375.0):
        if not q > 1:
            raise ConfigError(f"q: must be > 1 (the cone must close in tension), got {q}")
        if not sigma_c > 0:
            raise ConfigError(f"sigma_c: must be positive (Pa), got {sigma_c}")
        if cap_pressure is not None and not cap_pressure > 0:
            raise ConfigError(f"cap_pressure: the mean compressive stress of the cap must be positive (Pa) or null, "
                              f"got {cap_pressure}")
        self.q, self.sigma_c = float(q), float(sigma_c)
        self.cap_pressure = np.inf if cap_pressure is None else float(cap_pressure)

    def failed(self, state, sigma1, sigma2):
        return (self.q * sigma1 - sigma2 > self.sigma_c) | (sigma1 + sigma2 < -2.0 * self.cap_pressure)


CRITERIA = {"hibler": Hibler, "mohr_coulomb": MohrCoulomb}
