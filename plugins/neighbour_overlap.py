"""Overlap of new or reshaped floe shapes with their neighbours (shapely 2, vectorized).

A contact's force is ``K A n`` (:mod:`.collision`): overlap area ``A`` is
stored elastic energy, about ``K A² / (2 c)`` per region.  A process that
changes shapes while floes touch (fracture, simplification) must not create
that energy out of nothing, so it asks here how much a candidate shape would
overlap the obstacles the collision process sees — other floes (periodic
images included), wall slabs and coasts — and can cut those overlaps out of
a shape.

The obstacles are those of the collision plugin the caller registered with
:func:`register` (kept outside the caller's ``__dict__``, so a checkpoint
does not pickle a copy of it).  Without a collision process overlaps exert
no force and every function here reports none.
"""

from __future__ import annotations

import weakref

import numpy as np
import shapely

from floesim.broad_phase import candidate_pairs

from .voronoi_split import row_polygons

_COLLISION = weakref.WeakKeyDictionary()


def register(plugin, simulation) -> None:
    """Remember the collision plugin of ``simulation`` (if any) for ``plugin``."""
    collision = next((p for p in simulation.plugins if p.key == "collision"), None)
    if collision is not None and hasattr(collision, "_walls"):
        _COLLISION[plugin] = collision


def collision_of(plugin):
    return _COLLISION.get(plugin)


def neighbours(collision, state, rows, reach):
    """Obstacles near floes ``rows``: ``(which, geoms)``, ``which[k]`` the index into
    ``rows`` whose bounding circle (radius ``reach``, m, per row) may touch the
    world-frame polygon ``geoms[k]`` (a floe other than the row itself, at its
    periodic image; a wall slab; a coast polygon)."""
    rows = np.asarray(rows, dtype=np.int64)
    d = collision.domain
    r = state.rmax.copy()
    r[rows] = np.maximum(r[rows], reach)
    pi, pj, sx, sy = candidate_pairs(state.x, state.y, r, domain=(d.x0, d.x1, d.y0, d.y1),
                                     periodic_x=d.periodic_x, periodic_y=d.periodic_y)
    slot = np.full(state.n, -1, dtype=np.int64)
    slot[rows] = np.arange(rows.size)
    # A pair (i, j, s): floe j moved by s is near floe i (and i moved by -s near j).
    a = np.concatenate((pi, pj))
    b = np.concatenate((pj, pi))
    shift_x = np.concatenate((sx, -sx))
    shift_y = np.concatenate((sy, -sy))
    keep = slot[a] >= 0
    a, b, shift_x, shift_y = a[keep], b[keep], shift_x[keep], shift_y[keep]
    which = [slot[a]]
    geoms = [_translate(row_polygons(state, b), shift_x, shift_y) if b.size else np.zeros(0, dtype=object)]
    slabs, _ = collision._walls()
    if slabs:
        boxes = shapely.box(*np.array([box for _, box in slabs], dtype=float).T)
        which.append(np.repeat(np.arange(rows.size), len(slabs)))
        geoms.append(np.tile(boxes, rows.size))
    offsets = collision.coast_offsets
    if len(offsets) > 1:
        counts = np.diff(offsets)
        rings = shapely.linearrings(np.column_stack((collision.coast_x, collision.coast_y)),
                                    indices=np.repeat(np.arange(counts.size), counts))
        coast = shapely.polygons(rings)
        which.append(np.repeat(np.arange(rows.size), counts.size))
        geoms.append(np.tile(coast, rows.size))
    return np.concatenate(which), np.concatenate(geoms)


def _translate(geoms, dx, dy):
    """Copies of the polygons moved by ``(dx[k], dy[k])`` each (one vectorized pass)."""
    index = shapely.get_coordinates(geoms, return_index=True)[1]
    shift = np.column_stack((dx[index], dy[index]))
    return shapely.transform(geoms, lambda coords: coords + shift)


def overlap_areas(collision, state, rows, shapes):
    """Summed pairwise overlap area (m²) of each candidate shape ``shapes[k]`` (world
    frame, standing in for floe ``rows[k]``) with that floe's neighbours — the
    sum over contacts, as the forces add up.  Zeros without a collision process."""
    shapes = np.asarray(shapes, dtype=object)
    if collision is None or len(rows) == 0:
        return np.zeros(len(rows))
    reach = _reach(state, rows, shapes)
    which, geoms = neighbours(collision, state, rows, reach)
    if which.size == 0:
        return np.zeros(len(rows))
    area = shapely.area(shapely.intersection(shapes[which], geoms))
    return np.bincount(which, weights=area, minlength=len(rows))


def clip_to_neighbours(collision, state, rows, shapes):
    """``shapes[k]`` minus every neighbour of floe ``rows[k]`` (world frame)."""
    shapes = np.asarray(shapes, dtype=object)
    if collision is None or len(rows) == 0:
        return shapes.copy()
    which, geoms = neighbours(collision, state, rows, _reach(state, rows, shapes))
    if which.size == 0:
        return shapes.copy()
    hit = np.flatnonzero(shapely.intersects(shapes[which], geoms))
    hit = hit[np.argsort(which[hit], kind="stable")]
    which, geoms = which[hit], geoms[hit]
    out = shapes.copy()
    touched = np.unique(which)
    if touched.size:
        slot = np.searchsorted(touched, which)
        cover = shapely.geometrycollections(geoms, indices=slot)
        out[touched] = shapely.difference(shapes[touched], cover)
    return out


def _reach(state, rows, shapes):
    """Radius about each row's centroid that holds its candidate shape (m)."""
    coords, index = shapely.get_coordinates(shapes, return_index=True)
    rows = np.asarray(rows, dtype=np.int64)
    dist = np.hypot(coords[:, 0] - state.x[rows][index], coords[:, 1] - state.y[rows][index])
    reach = np.zeros(len(rows))
    np.maximum.at(reach, index, dist)
    return reach
