"""Exact polygon / grid-cell overlap areas for Lagrangian -> Eulerian transfer.

The Eulerian grid is regular: ``grid = (x0, x1, y0, y1, nx, ny)`` (metres,
cells ``dx = (x1 - x0) / nx`` by ``dy = (y1 - y0) / ny``).  Cell ``(ix, iy)``
is ``[x0 + ix dx, x0 + (ix+1) dx] x [y0 + iy dy, y0 + (iy+1) dy]`` and has the
flat index ``cell = iy * nx + ix`` (row-major, i.e. a field of ``n_cells =
nx * ny`` values reshapes to ``(ny, nx)``).

Polygons (floes) are given in the world frame as flat ``px, py`` (metres) with
``offsets`` (int64, ``n + 1`` entries): polygon ``k`` has the vertices
``offsets[k] : offsets[k+1]``, not closed (the first vertex is not repeated).
Polygons may be concave (no holes, no self-intersection).  Either orientation
is accepted (the sign is normalised; CCW is the project convention).

:func:`polygon_cell_overlaps` clips every polygon against the cells of its
bounding box, exactly: first against each column slab of the box, then each
non-empty strip against the row slabs of the strip's own y-range
(Sutherland-Hodgman against an axis-aligned slab; for a concave subject the
result may contain zero-width "bridges", which leave the area and first
moments exact).  In a periodic direction the parts of a polygon beyond the
domain are wrapped back in (cells are taken modulo ``nx`` / ``ny``, piece
centroids are shifted back into the domain); in a non-periodic direction
they are ignored.
"""

from __future__ import annotations

import numba
import numpy as np
import shapely

from floesim.geometry.parallel import Launcher
from floesim.geometry.polygons import ring_moments, wrap_index

__all__ = ["polygon_cell_overlaps", "cell_sums", "cell_area", "cell_boxes", "union_coverage"]


# ---------------------------------------------------------------------------
# kernels
# ---------------------------------------------------------------------------


@numba.njit(cache=True, error_model="numpy")
def _clip(xin, yin, n, xout, yout, axis, val, keep_ge):
    """Sutherland-Hodgman clip of polygon (xin, yin)[:n] against the half-plane
    ``coord >= val`` (keep_ge) or ``coord <= val``, coord = x (axis 0) or y.
    Writes the result into (xout, yout) and returns its vertex count.  Points
    created on the clipping line get the coordinate ``val`` exactly."""
    m = 0
    if n == 0:
        return 0
    sx = xin[n - 1]
    sy = yin[n - 1]
    sc = sx if axis == 0 else sy
    s_in = sc >= val if keep_ge else sc <= val
    for k in range(n):
        ex = xin[k]
        ey = yin[k]
        ec = ex if axis == 0 else ey
        e_in = ec >= val if keep_ge else ec <= val
        if e_in != s_in:
            t = (val - sc) / (ec - sc)
            if axis == 0:
                xout[m] = val
                yout[m] = sy + t * (ey - sy)
            else:
                xout[m] = sx + t * (ex - sx)
                yout[m] = val
            m += 1
        if e_in:
            xout[m] = ex
            yout[m] = ey
            m += 1
        sx = ex
        sy = ey
        sc = ec
        s_in = e_in
    return m


@numba.njit(cache=True, error_model="numpy")
def _area_centroid(xs, ys, n):
    """Signed area and centroid of polygon ``(xs, ys)[:n]`` (0 and the first vertex if degenerate)."""
    if n < 3:
        return 0.0, 0.0, 0.0
    a, sx, sy, _, _, ox, oy = ring_moments(xs, ys, 0, n)
    if a == 0.0:
        return 0.0, ox, oy
    return a, ox + sx / a, oy + sy / a


@numba.njit(cache=True, error_model="numpy")
def _spans(px, py, offsets, x0, y0, dx, dy, nx, ny, per_x, per_y):
    """Per-polygon column / row spans (unwrapped if periodic, clipped to the
    grid otherwise; empty span: lo > hi), local buffer widths and row bound."""
    n = offsets.shape[0] - 1
    ulo = np.empty(n, np.int64)
    uhi = np.empty(n, np.int64)
    vlo = np.empty(n, np.int64)
    vhi = np.empty(n, np.int64)
    bound = np.zeros(n + 1, np.int64)
    for k in range(n):
        s = offsets[k]
        e = offsets[k + 1]
        if e - s < 3:
            ulo[k] = 0
            uhi[k] = -1
            vlo[k] = 0
            vhi[k] = -1
            continue
        xmin = px[s]
        xmax = px[s]
        ymin = py[s]
        ymax = py[s]
        for q in range(s + 1, e):
            xmin = min(xmin, px[q])
            xmax = max(xmax, px[q])
            ymin = min(ymin, py[q])
            ymax = max(ymax, py[q])
        a = np.floor((xmin - x0) / dx)
        b = np.floor((xmax - x0) / dx)
        c = np.floor((ymin - y0) / dy)
        d = np.floor((ymax - y0) / dy)
        if not per_x:
            a = max(a, 0.0)
            b = min(b, nx - 1.0)
        if not per_y:
            c = max(c, 0.0)
            d = min(d, ny - 1.0)
        if a > b or c > d:
            ulo[k] = 0
            uhi[k] = -1
            vlo[k] = 0
            vhi[k] = -1
            continue
        ulo[k] = np.int64(a)
        uhi[k] = np.int64(b)
        vlo[k] = np.int64(c)
        vhi[k] = np.int64(d)
        wx = min(uhi[k] - ulo[k] + 1, nx)
        wy = min(vhi[k] - vlo[k] + 1, ny)
        bound[k + 1] = wx * wy
    for k in range(n):
        bound[k + 1] += bound[k]
    return ulo, uhi, vlo, vhi, bound


_CHUNK = 128  # polygons per parallel chunk (see floesim.geometry.parallel)


def _overlaps(px, py, offsets, x0, y0, dx, dy, nx, ny, per_x, per_y, lx, ly, min_area):
    """Launcher: per-polygon spans and row bounds, the clipping (parallel over
    chunks of polygons when that pays), then compaction in polygon order."""
    n = offsets.shape[0] - 1
    ulo, uhi, vlo, vhi, bound = _spans(px, py, offsets, x0, y0, dx, dy, nx, ny, per_x, per_y)
    total = bound[n]
    o_f = np.empty(total, np.int64)
    o_c = np.empty(total, np.int64)
    o_a = np.empty(total, np.float64)
    o_x = np.empty(total, np.float64)
    o_y = np.empty(total, np.float64)
    count = np.zeros(n, np.int64)
    args = (px, py, offsets, x0, y0, dx, dy, nx, ny, per_x, per_y, lx, ly, min_area, ulo, uhi, vlo, vhi, bound,
            o_f, o_c, o_a, o_x, o_y, count)
    _OVERLAPS(n, *args)
    return _compact(bound, count, o_f, o_c, o_a, o_x, o_y)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _overlaps_chunks(n_chunks, px, py, offsets, x0, y0, dx, dy, nx, ny, per_x, per_y, lx, ly, min_area,
                     ulo, uhi, vlo, vhi, bound, o_f, o_c, o_a, o_x, o_y, count):
    n = offsets.shape[0] - 1
    for chunk in numba.prange(n_chunks):
        _overlaps_range(chunk * _CHUNK, min((chunk + 1) * _CHUNK, n), px, py, offsets, x0, y0, dx, dy, nx, ny,
                        per_x, per_y, lx, ly, min_area, ulo, uhi, vlo, vhi, bound, o_f, o_c, o_a, o_x, o_y, count)


@numba.njit(cache=True, error_model="numpy")
def _compact(bound, count, o_f, o_c, o_a, o_x, o_y):
    """Rows of every polygon moved down to follow the previous polygon's (in place)."""
    m = 0
    for k in range(count.shape[0]):
        s = bound[k]
        for q in range(count[k]):
            o_f[m] = o_f[s + q]
            o_c[m] = o_c[s + q]
            o_a[m] = o_a[s + q]
            o_x[m] = o_x[s + q]
            o_y[m] = o_y[s + q]
            m += 1
    return m, o_f, o_c, o_a, o_x, o_y


@numba.njit(cache=True, error_model="numpy")
def _overlaps_range(lo, hi, px, py, offsets, x0, y0, dx, dy, nx, ny, per_x, per_y, lx, ly, min_area,
                    ulo, uhi, vlo, vhi, bound, o_f, o_c, o_a, o_x, o_y, count):
    """Clip polygons ``lo:hi``; polygon k writes its ``count[k]`` rows from row ``bound[k]`` on."""
    # work buffers, sized for the largest polygon / box
    vmax = 3
    bmax = 1
    for k in range(lo, hi):
        vmax = max(vmax, offsets[k + 1] - offsets[k])
        bmax = max(bmax, bound[k + 1] - bound[k])
    nbuf = 6 * vmax + 16  # SH output <= 1.5 x input per half-plane
    px_loc = np.empty(nbuf)
    py_loc = np.empty(nbuf)
    t1x = np.empty(nbuf)
    t1y = np.empty(nbuf)
    sxb = np.empty(nbuf)
    syb = np.empty(nbuf)
    t2x = np.empty(nbuf)
    t2y = np.empty(nbuf)
    cx_b = np.empty(nbuf)
    cy_b = np.empty(nbuf)
    acc_a = np.zeros(bmax)
    acc_x = np.zeros(bmax)
    acc_y = np.zeros(bmax)
    for k in range(lo, hi):
        m = bound[k]
        if ulo[k] > uhi[k]:
            continue
        s = offsets[k]
        nv = offsets[k + 1] - s
        # polygon relative to the grid origin
        pxmin = np.inf
        pxmax = -np.inf
        for q in range(nv):
            px_loc[q] = px[s + q] - x0
            py_loc[q] = py[s + q] - y0
            pxmin = min(pxmin, px_loc[q])
            pxmax = max(pxmax, px_loc[q])
        a_tot, _, _ = _area_centroid(px_loc, py_loc, nv)
        if a_tot == 0.0:
            continue
        sgn = 1.0 if a_tot > 0.0 else -1.0
        spanx = uhi[k] - ulo[k] + 1
        spany = vhi[k] - vlo[k] + 1
        # local accumulation buffer; if the box spans more than a period the
        # local index is the wrapped cell index, else the offset in the box
        wrapx = spanx > nx
        wrapy = spany > ny
        wx = nx if wrapx else spanx
        wy = ny if wrapy else spany
        for q in range(wx * wy):
            acc_a[q] = 0.0
            acc_x[q] = 0.0
            acc_y[q] = 0.0
        for u in range(ulo[k], uhi[k] + 1):
            xa = u * dx
            xb = (u + 1) * dx
            if pxmin >= xa and pxmax <= xb:  # polygon inside the column
                stx = px_loc
                sty = py_loc
                ns = nv
            else:
                n1 = _clip(px_loc, py_loc, nv, t1x, t1y, 0, xa, True)
                ns = _clip(t1x, t1y, n1, sxb, syb, 0, xb, False)
                stx = sxb
                sty = syb
            if ns < 3:
                continue
            # rows under this strip only
            ymin = sty[0]
            ymax = sty[0]
            for q in range(1, ns):
                ymin = min(ymin, sty[q])
                ymax = max(ymax, sty[q])
            v0 = max(vlo[k], np.int64(np.floor(ymin / dy)))
            v1 = min(vhi[k], np.int64(np.floor(ymax / dy)))
            ix = wrap_index(u, nx) if per_x else u
            shx = (u - ix) // nx * lx if per_x else 0.0
            lxi = ix if wrapx else u - ulo[k]
            for v in range(v0, v1 + 1):
                ya = v * dy
                yb = (v + 1) * dy
                if ymin >= ya and ymax <= yb:  # strip inside the row
                    a, cx, cy = _area_centroid(stx, sty, ns)
                else:
                    n2 = _clip(stx, sty, ns, t2x, t2y, 1, ya, True)
                    nc = _clip(t2x, t2y, n2, cx_b, cy_b, 1, yb, False)
                    if nc < 3:
                        continue
                    a, cx, cy = _area_centroid(cx_b, cy_b, nc)
                a *= sgn
                if a <= 0.0:
                    continue
                iy = wrap_index(v, ny) if per_y else v
                shy = (v - iy) // ny * ly if per_y else 0.0
                lyi = iy if wrapy else v - vlo[k]
                q = lyi * wx + lxi
                acc_a[q] += a
                acc_x[q] += a * (cx - shx)
                acc_y[q] += a * (cy - shy)
        for lyi in range(wy):
            iy = lyi if wrapy else (wrap_index(vlo[k] + lyi, ny) if per_y else vlo[k] + lyi)
            for lxi in range(wx):
                q = lyi * wx + lxi
                a = acc_a[q]
                if a > min_area:
                    ix = lxi if wrapx else (wrap_index(ulo[k] + lxi, nx) if per_x
                                            else ulo[k] + lxi)
                    o_f[m] = k
                    o_c[m] = iy * nx + ix
                    o_a[m] = a
                    o_x[m] = x0 + acc_x[q] / a
                    o_y[m] = y0 + acc_y[q] / a
                    m += 1
        count[k] = m - bound[k]


_OVERLAPS = Launcher(serial_range=_overlaps_range, parallel=_overlaps_chunks, chunk=_CHUNK)


@numba.njit(cache=True, error_model="numpy")
def _cell_sums(floe_index, cell_index, area, values, n_cells):
    out = np.zeros(n_cells)
    for p in range(floe_index.shape[0]):
        out[cell_index[p]] += area[p] * values[floe_index[p]]
    return out


@numba.njit(cache=True, error_model="numpy")
def _cell_sums_area(cell_index, area, n_cells):
    out = np.zeros(n_cells)
    for p in range(cell_index.shape[0]):
        out[cell_index[p]] += area[p]
    return out


# ---------------------------------------------------------------------------
# Python launchers
# ---------------------------------------------------------------------------


def _parse_grid(grid):
    x0, x1, y0, y1, nx, ny = grid
    x0, x1, y0, y1 = float(x0), float(x1), float(y0), float(y1)
    if int(nx) != nx or int(ny) != ny or nx < 1 or ny < 1:
        raise ValueError("grid nx, ny must be positive integers")
    nx, ny = int(nx), int(ny)
    if not (x1 > x0 and y1 > y0):
        raise ValueError("grid must satisfy x1 > x0 and y1 > y0")
    return x0, x1, y0, y1, nx, ny


def cell_area(grid):
    """Area of one grid cell (m^2) of ``grid = (x0, x1, y0, y1, nx, ny)``."""
    x0, x1, y0, y1, nx, ny = _parse_grid(grid)
    return (x1 - x0) / nx * ((y1 - y0) / ny)


def polygon_cell_overlaps(px, py, offsets, grid, periodic_x=False,
                          periodic_y=False, rel_tol=1e-12):
    """Exact overlap of polygons with the cells of a regular grid.

    Parameters
    ----------
    px, py : (V,) float arrays, metres
        Vertices of all polygons, world frame, concatenated.
    offsets : (n + 1,) int array
        Polygon ``k`` is ``px[offsets[k]:offsets[k+1]]`` (not closed; CCW by
        convention, CW accepted; concave allowed, no holes).  Polygons with
        fewer than 3 vertices or zero area give no rows.
    grid : (x0, x1, y0, y1, nx, ny)
        Grid extent (metres) and number of cells.
    periodic_x, periodic_y : bool
        Wrap the parts of polygons beyond the grid back in (period ``x1 - x0``
        resp. ``y1 - y0``).  Otherwise those parts are ignored.
    rel_tol : float
        Pieces with area ``<= rel_tol * cell_area`` are dropped (round-off
        slivers where a polygon only touches a cell along a grid line).

    Returns
    -------
    floe_index : (M,) int64
        Polygon index of every piece.
    cell_index : (M,) int64
        Flat cell index ``iy * nx + ix`` (fields reshape to ``(ny, nx)``).
    area : (M,) float64, m^2
        Area of polygon ∩ cell (> 0).  Exactly one row per (polygon, cell);
        rows are grouped by polygon, in increasing polygon order.
    cx, cy : (M,) float64, metres
        Centroid of that piece (inside the cell, i.e. in the domain also in
        periodic directions).
    """
    x0, x1, y0, y1, nx, ny = _parse_grid(grid)
    px = np.ascontiguousarray(px, dtype=np.float64)
    py = np.ascontiguousarray(py, dtype=np.float64)
    offsets = np.ascontiguousarray(offsets, dtype=np.int64)
    if px.ndim != 1 or px.shape != py.shape:
        raise ValueError("px, py must be 1-D arrays of equal length")
    if offsets.ndim != 1 or offsets.size < 1:
        raise ValueError("offsets must be a 1-D array of n + 1 entries")
    if offsets[0] != 0 or offsets[-1] != px.size or np.any(np.diff(offsets) < 0):
        raise ValueError("offsets must start at 0, be non-decreasing and end at len(px)")
    if px.size and not (np.isfinite(px).all() and np.isfinite(py).all()):
        raise ValueError("polygon vertices must be finite")
    dx = (x1 - x0) / nx
    dy = (y1 - y0) / ny
    m, f, c, a, cx, cy = _overlaps(
        px, py, offsets, x0, y0, dx, dy, nx, ny, bool(periodic_x),
        bool(periodic_y), x1 - x0, y1 - y0, float(rel_tol) * dx * dy)
    return f[:m], c[:m], a[:m], cx[:m], cy[:m]


def cell_sums(floe_index, cell_index, area, values=None, n_cells=None):
    """Per-cell sum over pieces of ``area * values[floe_index]``.

    ``values`` (per polygon, any unit U) gives a field in U m^2 per cell;
    ``values=None`` sums the areas (m^2).  Dividing by :func:`cell_area`
    gives e.g. the concentration (``values=None``) or, with ``values =
    thickness * density``, the mass per unit area; a mass-weighted velocity is
    ``cell_sums(..., m_per_area * u) / cell_sums(..., m_per_area)``.
    ``n_cells`` (= nx * ny) is required.  ``values`` may also be 2-D
    ``(n_polygons, k)``, giving an ``(n_cells, k)`` result.
    """
    if n_cells is None:
        raise ValueError("n_cells is required")
    floe_index = np.ascontiguousarray(floe_index, dtype=np.int64)
    cell_index = np.ascontiguousarray(cell_index, dtype=np.int64)
    area = np.ascontiguousarray(area, dtype=np.float64)
    if not (floe_index.shape == cell_index.shape == area.shape):
        raise ValueError("floe_index, cell_index, area must have the same length")
    if cell_index.size and (cell_index.min() < 0 or cell_index.max() >= n_cells):
        raise ValueError("cell_index out of range [0, n_cells)")
    if values is None:
        return _cell_sums_area(cell_index, area, int(n_cells))
    values = np.asarray(values, dtype=np.float64)
    if floe_index.size and floe_index.max() >= values.shape[0]:
        raise ValueError("floe_index out of range of values")
    if values.ndim == 1:
        return _cell_sums(floe_index, cell_index, area,
                          np.ascontiguousarray(values), int(n_cells))
    if values.ndim == 2:
        return np.stack([_cell_sums(floe_index, cell_index, area,
                                    np.ascontiguousarray(values[:, j]), int(n_cells))
                         for j in range(values.shape[1])], axis=1)
    raise ValueError("values must be 1-D or 2-D")


# ---------------------------------------------------------------------------
# covered area (union of the polygons, overlaps counted once)
# ---------------------------------------------------------------------------


def cell_boxes(grid) -> np.ndarray:
    """The cells of ``grid = (x0, x1, y0, y1, nx, ny)`` as shapely boxes, flat row-major ``(ny, nx)``."""
    x0, x1, y0, y1, nx, ny = _parse_grid(grid)
    ex = np.linspace(x0, x1, nx + 1)
    ey = np.linspace(y0, y1, ny + 1)
    return shapely.box(*np.meshgrid(ex[:-1], ey[:-1]), *np.meshgrid(ex[1:], ey[1:])).ravel()


def union_coverage(px, py, offsets, regions, extent, periodic_x=False, periodic_y=False,
                   grid_size=None) -> np.ndarray:
    """Area (m²) of each of ``regions`` covered by the union of the polygons.

    ``px, py, offsets``: the polygons as in :func:`polygon_cell_overlaps`
    (world frame, m).  ``regions``: shapely polygons (grid cells from
    :func:`cell_boxes`, or any part of them, e.g. a cell minus land).
    ``extent = (x0, x1, y0, y1)`` (m) is the periodic box: in a periodic
    direction, ghost copies of the polygons reaching across a side are moved
    back in by one period, so ice beyond a side covers the cells at the other.
    Overlapping polygons count once.  The polygons are clipped to the regions
    they meet and the pieces of each region merged: one small union per region
    is about twice as fast as one union of the whole field (a loop over the
    regions that hold ice; ~1 ms per region of a few floes).  ``grid_size`` is
    GEOS's snap grid (None: floating overlay).  Regions without ice give 0.
    """
    x0, x1, y0, y1 = (float(v) for v in extent)
    regions = np.asarray(regions, dtype=object)
    out = np.zeros(regions.size)
    offsets = np.asarray(offsets, dtype=np.int64)
    n = offsets.size - 1
    if n == 0 or regions.size == 0:
        return out
    counts = np.diff(offsets)
    closed = np.insert(np.arange(px.size), offsets[1:], offsets[:-1])
    ring_offsets = np.concatenate(([0], np.cumsum(counts + 1)))
    coords = np.column_stack((px[closed], py[closed]))
    polys = shapely.from_ragged_array(shapely.GeometryType.POLYGON, coords, (ring_offsets, np.arange(n + 1)))
    pieces = [polys]
    bounds = shapely.bounds(polys)
    width, height = x1 - x0, y1 - y0
    sx = (-width, 0.0, width) if periodic_x else (0.0,)
    sy = (-height, 0.0, height) if periodic_y else (0.0,)
    for dx in sx:
        for dy in sy:
            if dx == 0.0 and dy == 0.0:
                continue
            # Ghost copies of polygons reaching across a periodic side, moved back into the box.
            hit = ((bounds[:, 2] + dx > x0) & (bounds[:, 0] + dx < x1)
                   & (bounds[:, 3] + dy > y0) & (bounds[:, 1] + dy < y1))
            if hit.any():
                pieces.append(shapely.transform(polys[hit], lambda c, dx=dx, dy=dy: c + (dx, dy)))
    pieces = np.concatenate(pieces)
    region, piece = shapely.STRtree(pieces).query(regions, predicate="intersects")
    order = np.argsort(region, kind="stable")
    region, clipped = region[order], shapely.intersection(pieces[piece[order]], regions[region[order]],
                                                          grid_size=grid_size)
    starts = np.searchsorted(region, np.arange(regions.size + 1))
    for k in np.flatnonzero(np.diff(starts)):  # a loop over regions, not floes
        out[k] = shapely.area(shapely.union_all(clipped[starts[k]:starts[k + 1]], grid_size=grid_size))
    return out
