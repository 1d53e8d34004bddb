"""Splitting floes into Voronoi pieces that tile them exactly (shapely 2, vectorized).

For each floe, ``pieces`` seed points are drawn uniformly inside it
(rejection sampling in its bounding box); the Voronoi cells of the seeds,
extended past the floe's envelope, are clipped to the floe.  A cell clipped
by a concave floe may fall apart into several polygons: each becomes a
piece of its own.  The pieces tile the floe: their union is the floe and
their areas sum to its area up to the round-off of the clipping (~1e-15
relative).

The clipping: Voronoi cell ``k`` is the intersection of the half-planes
``|x − s_k| <= |x − s_j|`` (``j != k``), so the piece is the floe clipped by
those half-planes in turn (Sutherland–Hodgman, :func:`_clip_cells`, numba,
all floes in one call).  Clipping a simple polygon by a line that crosses
its boundary at most twice leaves one simple polygon; a floe where some cut
line crosses its (partly clipped) boundary more often — a concave floe whose
cell may fall apart — is split by GEOS instead (``shapely.voronoi_polygons``
extended past the floe's envelope, intersected with the floe), as is a floe
with a vertex within ``NEAR_LINE`` (1 µm) of a line that cuts it, where
round-off could fold the cut.
"""

from __future__ import annotations

import numba
import numpy as np
import shapely

from floesim.geometry.overlap import polygons_from_rings
from floesim.geometry.ragged import take_slices

# m: a floe with a vertex closer than this to one of its cut lines is split by GEOS (see _clip_cells).
NEAR_LINE = 1e-6


def row_polygons(state, rows) -> np.ndarray:
    """World-frame shapely polygons of floes ``rows`` (one vectorized construction)."""
    px, py = state.world_vertices()
    index, offsets = take_slices(state.offsets, rows)
    ring_of = np.repeat(np.arange(len(rows)), np.diff(offsets))
    rings = shapely.linearrings(np.column_stack((px[index], py[index])), indices=ring_of)
    return shapely.polygons(rings)


def seed_points(polygons, pieces: int, rng: np.random.Generator):
    """``pieces`` uniform random points inside each polygon: arrays ``(n, pieces)`` of x and y."""
    n = len(polygons)
    xmin, ymin, xmax, ymax = shapely.bounds(polygons).T
    sx, sy = np.empty((n, pieces)), np.empty((n, pieces))
    filled = np.zeros(n, dtype=np.int64)
    todo = np.arange(n)
    while todo.size:
        draws = 2 * pieces
        cx = xmin[todo, None] + rng.random((todo.size, draws)) * (xmax - xmin)[todo, None]
        cy = ymin[todo, None] + rng.random((todo.size, draws)) * (ymax - ymin)[todo, None]
        inside = shapely.contains_xy(polygons[todo, None], cx, cy)
        # Keep accepted candidates in draw order, up to the number still needed.
        rank = np.cumsum(inside, axis=1) - 1 + filled[todo, None]
        take = inside & (rank < pieces)
        r, c = np.nonzero(take)
        sx[todo[r], rank[r, c]] = cx[r, c]
        sy[todo[r], rank[r, c]] = cy[r, c]
        filled[todo] += take.sum(axis=1)
        todo = todo[filled[todo] < pieces]
    return sx, sy


@numba.njit(cache=True)
def _clip_cells(px, py, offsets, sx, sy, near_line, out_x, out_y, out_off, multi):
    """Ring of polygon ``f`` (``px, py[offsets[f]:offsets[f + 1]]``, CCW) ∩ Voronoi cell of seed
    ``k`` among seeds ``sx[f], sy[f]`` (all its seeds), for every ``f`` and ``k``, by
    Sutherland–Hodgman against the bisector half-planes.

    Cell ``f * p + k`` is ``out_x, out_y[out_off[c]:out_off[c + 1]]`` (empty: no overlap);
    ``multi[f]``: some cut line crossed a ring of ``f`` more than twice (the cell may be in
    several parts), or crossed it with a vertex within ``near_line`` (m) of the line (round-off
    could fold the cut): the caller splits ``f`` otherwise.  Else every cell is one simple
    polygon: each cut keeps the ring's part strictly on one side of a line that crosses it
    twice, joined by the chord between the crossings.  Coordinates are taken relative to
    the polygon's first vertex.  ``out_x`` must hold ``sum(p * (n_f + 2 (p - 1)))`` vertices."""
    n_poly = offsets.shape[0] - 1
    p = sx.shape[1]
    maxn = 3
    for f in range(n_poly):
        maxn = max(maxn, offsets[f + 1] - offsets[f])
    cap = 2 * (maxn + 2 * p) + 2  # a ring has <= maxn + 2 (p - 1) vertices; one clip at most doubles it
    ax = np.empty(cap)
    ay = np.empty(cap)
    bx = np.empty(cap)
    by = np.empty(cap)
    v = 0
    out_off[0] = 0
    for f in range(n_poly):
        s0 = offsets[f]
        n0 = offsets[f + 1] - s0
        ox = px[s0]
        oy = py[s0]
        multi[f] = False
        for k in range(p):
            c = f * p + k
            n = n0
            for t in range(n):
                ax[t] = px[s0 + t] - ox
                ay[t] = py[s0 + t] - oy
            for j in range(p):
                if j == k or n == 0:
                    continue
                dx = sx[f, j] - sx[f, k]
                dy = sy[f, j] - sy[f, k]
                mx = 0.5 * (sx[f, j] + sx[f, k]) - ox
                my = 0.5 * (sy[f, j] + sy[f, k]) - oy
                m = 0
                crossings = 0
                near = near_line * np.hypot(dx, dy)  # |g| below this: a vertex within near_line of the line
                close = False
                gp = (ax[n - 1] - mx) * dx + (ay[n - 1] - my) * dy
                for t in range(n):
                    t0 = t - 1 if t > 0 else n - 1
                    gq = (ax[t] - mx) * dx + (ay[t] - my) * dy
                    if abs(gq) < near:
                        close = True
                    if (gp <= 0.0) != (gq <= 0.0):
                        w = gp / (gp - gq)
                        bx[m] = ax[t0] + w * (ax[t] - ax[t0])
                        by[m] = ay[t0] + w * (ay[t] - ay[t0])
                        m += 1
                        crossings += 1
                    if gq <= 0.0:
                        bx[m] = ax[t]
                        by[m] = ay[t]
                        m += 1
                    gp = gq
                if crossings > 2 or (crossings and close):
                    multi[f] = True
                    m = 0
                n = m if m >= 3 else 0
                for t in range(n):
                    ax[t] = bx[t]
                    ay[t] = by[t]
            for t in range(n):
                out_x[v + t] = ax[t] + ox
                out_y[v + t] = ay[t] + oy
            v += n
            out_off[c + 1] = v
    return v


def _geos_pieces(polygons, sx, sy):
    """GEOS Voronoi cells (extended past each polygon's envelope) clipped to the polygons:
    ``(pieces, parent)``, zero-area and non-polygon parts dropped."""
    seeds = shapely.multipoints(np.stack((sx, sy), axis=-1))
    xmin, ymin, xmax, ymax = shapely.bounds(polygons).T
    pad = np.maximum(xmax - xmin, ymax - ymin)
    frame = shapely.box(xmin - pad, ymin - pad, xmax + pad, ymax + pad)
    diagrams = shapely.voronoi_polygons(seeds, extend_to=frame)
    cells, parent = shapely.get_parts(diagrams, return_index=True)
    clipped = shapely.intersection(cells, polygons[parent])
    parts, which = shapely.get_parts(clipped, return_index=True)
    parent = parent[which]
    keep = (shapely.get_type_id(parts) == shapely.GeometryType.POLYGON) & (shapely.area(parts) > 0)
    return parts[keep], parent[keep]


def voronoi_pieces(polygons, pieces: int, rng: np.random.Generator):
    """Split each polygon into Voronoi pieces; return ``(pieces, parent)``.

    ``pieces``: array of shapely polygons; ``parent[k]``: index into
    ``polygons`` of the polygon piece ``k`` came from.  Pieces of zero area
    (degenerate clipping output) are dropped: they carry no mass.
    """
    polygons = np.asarray(polygons, dtype=object)
    n = len(polygons)
    if n == 0 or pieces < 2:
        return polygons.copy(), np.arange(n)
    sx, sy = seed_points(polygons, pieces, rng)
    coords, index = shapely.get_coordinates(shapely.get_exterior_ring(shapely.orient_polygons(polygons)),
                                            return_index=True)
    counts = np.bincount(index, minlength=n) - 1  # rings are closed
    keep = np.ones(index.size, dtype=bool)
    keep[np.cumsum(counts + 1) - 1] = False
    coords = coords[keep]
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    size = int(pieces * (coords.shape[0] + n * 2 * pieces))
    out_x, out_y = np.empty(size), np.empty(size)
    out_off = np.zeros(n * pieces + 1, dtype=np.int64)
    multi = np.zeros(n, dtype=np.bool_)
    _clip_cells(np.ascontiguousarray(coords[:, 0]), np.ascontiguousarray(coords[:, 1]), offsets, sx, sy,
                NEAR_LINE, out_x, out_y, out_off, multi)
    cell_parent = np.repeat(np.arange(n), pieces)
    keep = (np.diff(out_off) >= 3) & ~multi[cell_parent]
    cells = np.empty(n * pieces, dtype=object)
    if keep.any():
        index, sub = take_slices(out_off, np.flatnonzero(keep))
        cells[keep] = polygons_from_rings(out_x[index], out_y[index], sub)
        keep[keep] &= shapely.area(cells[keep]) > 0
    bad = multi
    parts, parent = [cells[keep]], [cell_parent[keep]]
    redo = np.flatnonzero(bad)
    if redo.size:
        g_parts, g_parent = _geos_pieces(polygons[redo], sx[redo], sy[redo])
        parts.append(g_parts)
        parent.append(redo[g_parent])
    parts, parent = np.concatenate(parts), np.concatenate(parent)
    order = np.argsort(parent, kind="stable")
    return parts[order], parent[order]
