"""Batched edits of floes by the growth processes (thermo, welding, ridging, packing).

TODO(fracture branch): the core is getting one ``FloeState`` method for in-place
shape/thickness changes and per-field inheritance rules on ``FieldSpec``.  When
they land on main, replace :func:`scale_thickness`, :func:`reshape_floes` and
:func:`inherit_fields` by them; every growth plugin edits floes only through
this module, so that switch happens here.

Rules (local until then):

* :func:`scale_thickness`: thickness changes in place; mass and moment of
  inertia scale with ``h``; velocity and spin are held (the mass change is
  the caller's to report).
* :func:`reshape_floes`: a floe's polygon (and thickness) changes in place;
  area, centroid, mass, inertia and ``rmax`` are recomputed, the rotation
  angle is kept, and the floe keeps the rigid-body motion it had:
  ``U' = U + ω ẑ × (X' − X)``, ``ω' = ω``.  When the removed part carries
  its own rigid-body momentum away (ridging), linear and angular momentum
  are exactly conserved by this rule.
* :func:`inherit_fields`: plugin fields of a floe made from others: tensors
  in Pa (stresses) are the mass-weighted mean of the parents'; every other
  field (AB2 history, ring buffers, counters) restarts from its fill value.
"""

from __future__ import annotations

import numpy as np
import shapely

from floesim.geometry import bounding_radius, polygon_properties


def scale_thickness(state, rows, h_new) -> None:
    """Set ``h`` of ``rows`` to ``h_new`` (m); mass and inertia scale with it."""
    rows = np.asarray(rows, dtype=np.int64)
    ratio = np.asarray(h_new, dtype=float) / state.h[rows]
    state.h[rows] = h_new
    state.mass[rows] *= ratio
    state.inertia[rows] *= ratio


def rings_of(polygons):
    """Exterior rings of single shapely polygons as flat CCW ``(x, y, offsets)`` (not closed)."""
    polygons = shapely.orient_polygons(np.asarray(polygons, dtype=object))
    rings = shapely.get_exterior_ring(polygons)
    counts = shapely.get_num_coordinates(rings) - 1
    xy = shapely.get_coordinates(rings)
    closing = np.cumsum(counts + 1) - 1
    keep = np.ones(xy.shape[0], dtype=bool)
    keep[closing] = False
    xy = xy[keep]
    offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    return np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), offsets


def polygon_moments(polygons):
    """Area (m²), centroid (m) and polar moment about the centroid (m⁴) of single polygons."""
    x, y, off = rings_of(polygons)
    return polygon_properties(x, y, off)


def reshape_floes(state, rows, polygons, h=None) -> None:
    """Give ``rows`` new world-frame polygons (single, valid, no holes) and optionally thickness.

    Keeps ids, rotation angle and rigid-body motion (module docstring); fresh
    shape keys.  One rebuild of the vertex arrays for the whole batch.
    """
    rows = np.asarray(rows, dtype=np.int64)
    if rows.size == 0:
        return
    order = np.argsort(rows)
    rows = rows[order]
    if np.any(np.diff(rows) == 0):
        raise ValueError("reshape_floes: a row given twice")
    polygons = np.asarray(polygons, dtype=object)[order]
    h_new = state.h[rows] if h is None else np.broadcast_to(np.asarray(h, dtype=float), rows.shape)[order]
    wx, wy, off = rings_of(polygons)
    area, cx, cy, polar = polygon_properties(wx, wy, off)
    counts = np.diff(off)
    ca, sa = np.cos(state.alpha[rows]), np.sin(state.alpha[rows])
    dxv, dyv = wx - np.repeat(cx, counts), wy - np.repeat(cy, counts)
    rc, rs = np.repeat(ca, counts), np.repeat(sa, counts)
    bx, by = rc * dxv + rs * dyv, -rs * dxv + rc * dyv
    # Rigid-body velocity of the old floe at the new centroid.
    omega = state.omega[rows]
    state.u[rows] -= omega * (cy - state.y[rows])
    state.v[rows] += omega * (cx - state.x[rows])
    state.x[rows], state.y[rows] = cx, cy
    state.h[rows] = h_new
    state.area[rows] = area
    state.mass[rows] = state.ice_density * h_new * area
    state.inertia[rows] = state.ice_density * h_new * polar
    state.rmax[rows] = bounding_radius(bx, by, off)
    # Rebuild the flat vertex arrays: unchanged floes copied, changed floes replaced.
    old_counts = np.diff(state.offsets)
    new_counts = old_counts.copy()
    new_counts[rows] = counts
    changed = np.zeros(state.n, dtype=bool)
    changed[rows] = True
    vx = np.empty(int(new_counts.sum()))
    vy = np.empty_like(vx)
    src = np.repeat(~changed, old_counts)
    dst = np.repeat(~changed, new_counts)
    vx[dst], vy[dst] = state.vx[src], state.vy[src]
    vx[~dst], vy[~dst] = bx, by
    state.vx, state.vy = vx, vy
    state.offsets = np.concatenate(([0], np.cumsum(new_counts))).astype(np.int64)
    state.shape_key[rows] = state.new_shape_keys(rows.size)
    state.topology_version += 1


def inherit_fields(state, new_rows, rows_a, rows_b, mass_a, mass_b) -> None:
    """Plugin fields of ``new_rows`` made from the two parents ``rows_a``, ``rows_b``.

    Rule in the module docstring; weights are the parents' masses (kg).  A
    child of a single parent passes it twice (or a zero weight).  Rows refer to
    the current state (parents not yet removed); vectorized over the batch.
    """
    new_rows = np.asarray(new_rows, dtype=np.int64)
    wa = np.asarray(mass_a, dtype=float)
    wb = np.asarray(mass_b, dtype=float)
    fa = wa / (wa + wb)
    for name, spec in state.specs.items():
        if spec.units != "Pa" or spec.dtype != "float64":
            continue
        arr = state.fields[name]
        shape = (-1,) + (1,) * (arr.ndim - 1)
        arr[new_rows] = fa.reshape(shape) * arr[rows_a] + (1 - fa).reshape(shape) * arr[rows_b]
