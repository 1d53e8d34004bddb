"""Splitting floes into Voronoi pieces that tile them exactly (shapely 2, vectorized).

For each floe, ``pieces`` seed points are drawn uniformly inside it
(rejection sampling in its bounding box); the Voronoi cells of the seeds,
extended past the floe's envelope, are clipped to the floe.  A cell clipped
by a concave floe may fall apart into several polygons: each becomes a
piece of its own.  The pieces tile the floe: their union is the floe and
their areas sum to its area up to the round-off of the clipping (~1e-15
relative).
"""

from __future__ import annotations

import numpy as np
import shapely

from floesim.ragged import take_slices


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
