"""Shapely polygons <-> floesim's flat vertex layout, for the interval processes.

Floe edits themselves go through the core (:meth:`FloeState.add` with
``parents=``, :meth:`FloeState.reshape`); this module only converts shapes
and measures them with the same kernel the core uses
(:func:`floesim.geometry.polygons.polygon_properties`), so a process's bookkeeping and
the state's agree to the last bit.
"""

from __future__ import annotations

import numpy as np
import shapely

from floesim.geometry.overlap import polygons_from_rings
from floesim.geometry.overlay_trace import overlay_rings
from floesim.geometry.polygons import polygon_properties, to_world
from floesim.geometry.ragged import offsets_from_counts
from floesim.model.state import Rings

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
        return polygons_from_rings(px, py, state.offsets)
    if len(rows) == 0:
        return np.zeros(0, dtype=object)
    return polygons_from_rings(*world_rings(state, rows))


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


def traced_overlay(state, rows_a, rows_b, dx, dy, expected_area, union=False, rel_tol=1e-6):
    """Polygon parts of ``a − b`` (``union``: ``a ∪ b``) for floes ``a = rows_a[e]`` and
    ``b = rows_b[e]`` translated by ``dx[e], dy[e]`` (m), as ``(parts, event, holed)``: parts a
    :class:`floesim.Rings` (counter-clockwise) sorted by event, and per event whether the result
    has a hole (then it has no parts here when the tracer found the hole; the exterior of GEOS's
    holed polygon when GEOS did).

    The boundary tracer (:func:`floesim.geometry.overlay_trace.overlay_rings`) where it applies and its
    parts' area matches ``expected_area`` (m², known independently: the overlap kernel's) to
    ``rel_tol`` of the two floes' areas; GEOS (:func:`checked_overlay`) for the rest (degenerate
    contacts; no contact), its polygon parts of positive area.
    """
    m = len(rows_a)
    ax, ay, aoff = world_rings(state, rows_a)
    bx, by, boff = world_rings(state, rows_b)
    b_count = np.diff(boff)
    bx, by = bx + np.repeat(dx, b_count), by + np.repeat(dy, b_count)
    cap = 2 * (ax.size + bx.size) + 16
    out_x, out_y = np.empty(cap), np.empty(cap)
    ring_off, ring_event = np.zeros(cap + 1, dtype=np.int64), np.empty(cap, dtype=np.int64)
    ok = np.zeros(m, dtype=np.bool_)
    holed = np.zeros(m, dtype=np.bool_)
    n_rings = overlay_rings(ax, ay, aoff, bx, by, boff, out_x, out_y, ring_off, ring_event, ok, holed, union)
    ring_off, ring_event = ring_off[:n_rings + 1], ring_event[:n_rings]
    ring_area = polygon_properties(out_x, out_y, ring_off)[0] if n_rings else np.zeros(0)
    traced_area = np.bincount(ring_event, weights=ring_area, minlength=m)
    ok &= np.abs(traced_area - expected_area) <= rel_tol * (state.area[rows_a] + state.area[rows_b])
    keep = ok[ring_event]
    counts = np.diff(ring_off)
    vertex = np.repeat(keep, counts)
    xs, ys = [out_x[:ring_off[-1]][vertex]], [out_y[:ring_off[-1]][vertex]]
    part_counts, events = [counts[keep]], [ring_event[keep]]
    rest = np.flatnonzero(~ok & ~holed)
    if rest.size:
        a = floe_polygons(state, rows_a[rest])
        b = translated(floe_polygons(state, rows_b[rest]), dx[rest], dy[rest])
        geos = checked_overlay(shapely.union if union else shapely.difference, a, b, expected_area[rest])
        g_parts, g_event = shapely.get_parts(geos, return_index=True)
        polygon = (shapely.get_type_id(g_parts) == 3) & (shapely.area(g_parts) > 0)
        g_parts, g_event = g_parts[polygon], rest[g_event[polygon]]
        holed[g_event[shapely.get_num_interior_rings(g_parts) > 0]] = True
        if g_parts.size:
            gx, gy, g_off = rings_of(g_parts)
            xs.append(gx)
            ys.append(gy)
            part_counts.append(np.diff(g_off))
            events.append(g_event)
    event = np.concatenate(events)
    parts = Rings(np.concatenate(xs), np.concatenate(ys), offsets_from_counts(np.concatenate(part_counts)))
    order = np.argsort(event, kind="stable")
    return parts.take(order), event[order], holed
