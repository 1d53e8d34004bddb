"""Shapely polygons <-> floesim's flat vertex layout, for the interval processes.

Floe edits themselves go through the core (:meth:`FloeState.add` with
``parents=``, :meth:`FloeState.reshape`); this module only converts shapes
and measures them with the same kernel the core uses
(:func:`floesim.geometry.polygon_properties`), so a process's bookkeeping and
the state's agree to the last bit.
"""

from __future__ import annotations

import numpy as np
import shapely

from floesim.geometry import polygon_properties, to_world
from floesim.overlap import _shapely_polygons

# Overlay precision (m) of the fallback.  GEOS 3.14.1's floating overlay returns grossly
# wrong results for some adjacent polygons with nearly coincident vertices
# (libgeos/geos#1344; seen on packing pieces): snap-rounded overlay on a 1 nm grid is
# robust, moves vertices by at most 0.5 nm, and costs ~2.5x the floating overlay.
GRID_SIZE = 1e-9


def world_rings(state, rows):
    """World-frame vertices of the floes at ``rows`` (in that order) as flat ``(px, py, offsets)``
    (CCW, not closed); only their vertices are moved to the world frame."""
    rows = np.asarray(rows, dtype=np.int64)
    counts = np.diff(state.offsets)[rows]
    offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    vertex = np.repeat(state.offsets[rows] - offsets[:-1], counts) + np.arange(offsets[-1])
    px, py = np.empty(offsets[-1]), np.empty(offsets[-1])
    to_world(state.vx[vertex], state.vy[vertex], offsets, state.x[rows], state.y[rows], state.alpha[rows], px, py)
    return px, py, offsets


def floe_polygons(state, rows=None):
    """Floes (all, or those at ``rows``, in that order) as an array of shapely polygons in the
    world frame (vectorized).  With ``rows`` only their vertices are converted: an interval
    process acting on a few floes pays for those alone."""
    if rows is None:
        if state.n == 0:
            return np.zeros(0, dtype=object)
        px, py = state.world_vertices()
        return _shapely_polygons(px, py, state.offsets)
    if len(rows) == 0:
        return np.zeros(0, dtype=object)
    return _shapely_polygons(*world_rings(state, rows))


def translated(polygons, dx, dy):
    """Copies of ``polygons`` moved by per-polygon offsets ``dx, dy`` (m)."""
    counts = shapely.get_num_coordinates(polygons)
    shift = np.repeat(np.column_stack((np.broadcast_to(dx, counts.shape), np.broadcast_to(dy, counts.shape))),
                      counts, axis=0)
    return shapely.transform(polygons, lambda c: c + shift)


def rings_of(polygons):
    """Exterior rings of single shapely polygons as flat CCW ``(x, y, offsets)`` (not closed)."""
    polygons = shapely.orient_polygons(np.asarray(polygons, dtype=object))
    rings = shapely.get_exterior_ring(polygons)
    counts = shapely.get_num_coordinates(rings) - 1
    xy = shapely.get_coordinates(rings)
    keep = np.ones(xy.shape[0], dtype=bool)
    keep[np.cumsum(counts + 1) - 1] = False  # the closing vertex of each ring
    xy = xy[keep]
    offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    return np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), offsets


def polygon_moments(polygons):
    """Area (m²), centroid (m) and polar moment about the centroid (m⁴) of single polygons."""
    if len(polygons) == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0)
    x, y, off = rings_of(polygons)
    return polygon_properties(x, y, off)


def checked_overlay(operation, a, b, expected_area, rel_tol=1e-6):
    """``operation(a, b)`` (a vectorized shapely set operation), with every result whose
    area misses ``expected_area`` (m², known independently, e.g. from the overlap kernel)
    by more than ``rel_tol`` of the inputs' areas recomputed by snap-rounded overlay.

    Fast floating overlay where GEOS gets it right, the robust one where it does not.
    """
    out = operation(a, b)
    scale = shapely.area(a) + shapely.area(b)
    bad = ~(np.abs(shapely.area(out) - expected_area) <= rel_tol * scale)
    if bad.any():
        out = out.copy()
        out[bad] = operation(a[bad], b[bad], grid_size=GRID_SIZE)
    return out
