"""Overlap of new or reshaped floe shapes with their neighbours.

A contact's force is ``K A n`` (:mod:`.collision`): overlap area ``A`` is
stored elastic energy, about ``K A² / (2 c)`` per region.  A process that
changes shapes while floes touch (fracture, simplification) must not create
that energy out of nothing, so it asks here how much a candidate shape would
overlap the obstacles the collision process sees — other floes (periodic
images included), wall slabs and coasts — and can cut those overlaps out of
a shape.

The obstacles are those of the :class:`~floesim.engine.products.Contacts` product
the caller was handed (the contact process's walls and coasts; a caller
declares ``Need(Contacts, optional=True)``).  Without a contact process
overlaps exert no force: every function here is handed ``None`` and reports
none.

How (all on the polygons *now*, not on the contacts of the last force
phase, so a contact formed during the step's integration is seen):
:func:`contact_events` finds the candidate neighbours of each shape with the
broad phase (bounding circles grown to hold the candidate shape) and their
exact overlap areas with the contact overlap kernel
(:func:`floesim.geometry.overlap.overlap_regions`, numba) — one call for all.  Only
pairs of positive overlap are "events".  :func:`clip_to_neighbours` removes
them one neighbour at a time with the boundary tracer
(:func:`floesim.geometry.overlay_trace.overlay_rings`, ~1 µs per pair; rounds: the
k-th neighbour of every shape in round k), each round checked against the
exact overlap of the shape as cut so far; a shape the tracer cannot cut
(degenerate contact, a neighbour inside it, a shape falling apart) is cut by
GEOS with all its neighbours at once, as before (``shapely.difference`` with
their collection).  Shapes without an event are not touched at all.
"""

from __future__ import annotations

import numpy as np
import shapely

from floesim.geometry.broad_phase import candidate_pairs
from floesim.geometry.overlap import overlap_regions, polygons_from_rings
from floesim.geometry.overlay_trace import overlay_rings
from floesim.geometry.polygons import polygon_properties
from floesim.geometry.ragged import replace_slices, take_slices

from .shapes import rings_of, world_rings

# A traced cut is accepted if its area matches the exact overlap kernel's to this fraction
# of the shape's area (a tracer slip removes a whole region or more; round-off is ~1e-12).
TRACE_AREA_TOL = 1e-6


class Events:
    """Overlapping (shape, neighbour) pairs of :func:`contact_events`, sorted by shape.

    ``slot[e]``: index of the shape; ``other[e]``: index of the neighbour polygon in
    the flat list ``px, py, offsets`` (the neighbour floes at their current shape, then
    wall slabs and coasts), moved by ``shift_x[e], shift_y[e]`` (m; periodic images);
    ``area[e]``: overlap area (m²)."""

    def __init__(self, slot, other, shift_x, shift_y, area, px, py, offsets):
        order = np.argsort(slot, kind="stable")
        self.slot, self.other = slot[order], other[order]
        self.shift_x, self.shift_y, self.area = shift_x[order], shift_y[order], area[order]
        self.px, self.py, self.offsets = px, py, offsets

    def rings(self, events):
        """Flat world-frame rings ``(x, y, offsets)`` of the neighbours of ``events`` (shifted)."""
        index, off = take_slices(self.offsets, self.other[events])
        counts = np.diff(off)
        return (self.px[index] + np.repeat(self.shift_x[events], counts),
                self.py[index] + np.repeat(self.shift_y[events], counts), off)


def _reach(state, rows, x, y, offsets):
    """Radius about each row's centroid that holds its candidate ring (m)."""
    index = np.repeat(np.arange(len(rows)), np.diff(offsets))
    dist = np.hypot(x - state.x[rows][index], y - state.y[rows][index])
    reach = np.zeros(len(rows))
    np.maximum.at(reach, index, dist)
    return reach


class Neighbours:
    """Candidate neighbours of shapes standing in for floes (:func:`neighbours`).

    Entry ``e``: shape ``slot[e]`` and the polygon ``other[e]`` of the flat world-frame list
    ``px, py, offsets`` (neighbour floes at their current shape, then wall slabs and coasts),
    moved by ``shift_x[e], shift_y[e]`` (m; periodic images)."""

    def __init__(self, slot, other, shift_x, shift_y, px, py, offsets):
        self.slot, self.other, self.shift_x, self.shift_y = slot, other, shift_x, shift_y
        self.px, self.py, self.offsets = px, py, offsets


def neighbours(contacts, state, rows, x, y, offsets) -> Neighbours:
    """Every obstacle the contact process sees that may touch the candidate shapes — flat
    world-frame CCW rings ``x, y, offsets``, ring ``k`` standing in for floe ``rows[k]`` (rows
    may repeat): the floes whose bounding circles meet the circle that holds the shape (at their
    periodic images), and all wall slabs and coasts."""
    rows = np.asarray(rows, dtype=np.int64)
    m = rows.size
    d = contacts.obstacles.domain
    r = state.rmax.copy()
    np.maximum.at(r, rows, _reach(state, rows, x, y, offsets))
    cell = contacts.cell_size  # the contact process's broad-phase cell size (speed only)
    pi, pj, sx, sy = candidate_pairs(state.x, state.y, r, domain=(d.x0, d.x1, d.y0, d.y1),
                                     periodic_x=d.periodic_x, periodic_y=d.periodic_y, cell_size=cell)
    # A pair (i, j, s): floe j moved by s is near floe i (and i moved by -s near j).
    a = np.concatenate((pi, pj))
    b = np.concatenate((pj, pi))
    shift_x = np.concatenate((sx, -sx))
    shift_y = np.concatenate((sy, -sy))
    # Every slot of floe a (rows may repeat: several candidate shapes of one floe).
    order = np.argsort(rows, kind="stable")
    start = np.searchsorted(rows[order], a, side="left")
    count = np.searchsorted(rows[order], a, side="right") - start
    entry = np.repeat(np.arange(a.size), count)
    within = np.arange(entry.size) - np.repeat(np.cumsum(count) - count, count)
    k_slot = order[start[entry] + within]
    # Polygon list: the neighbour floes met (world frame), then obstacles.
    floes, k_other = np.unique(b[entry], return_inverse=True)
    k_sx, k_sy = shift_x[entry], shift_y[entry]
    fx, fy, foff = world_rings(state, floes)
    ox, oy, ooff = contacts.obstacles.rings()
    nb_x, nb_y = np.concatenate((fx, ox)), np.concatenate((fy, oy))
    nb_off = np.concatenate((foff, foff[-1] + ooff[1:]))
    n_obstacles = ooff.size - 1
    if n_obstacles:
        k_slot = np.concatenate((k_slot, np.repeat(np.arange(m), n_obstacles)))
        k_other = np.concatenate((k_other, np.tile(floes.size + np.arange(n_obstacles), m)))
        k_sx = np.concatenate((k_sx, np.zeros(m * n_obstacles)))
        k_sy = np.concatenate((k_sy, np.zeros(m * n_obstacles)))
    return Neighbours(k_slot, k_other, k_sx, k_sy, nb_x, nb_y, nb_off)


def contact_events(contacts, state, rows, x, y, offsets) -> Events:
    """Neighbours (floes at their periodic images, wall slabs, coasts) that overlap the
    candidate shapes — flat world-frame CCW rings ``x, y, offsets``, ring ``k`` standing
    in for floe ``rows[k]`` (rows may repeat) — with the exact overlap areas (one
    overlap-kernel call, on the candidate floes' polygons only)."""
    nb = neighbours(contacts, state, rows, x, y, offsets)
    n_nb = nb.offsets.size - 1
    regions = overlap_regions(np.concatenate((nb.px, x)), np.concatenate((nb.py, y)),
                              np.concatenate((nb.offsets, nb.offsets[-1] + offsets[1:])), n_nb + nb.slot, nb.other,
                              nb.shift_x, nb.shift_y)
    area = np.bincount(regions.pair, weights=regions.area, minlength=nb.slot.size)
    hit = area > 0
    return Events(nb.slot[hit], nb.other[hit], nb.shift_x[hit], nb.shift_y[hit], area[hit], nb.px, nb.py, nb.offsets)


def overlap_areas(contacts, state, rows, shapes):
    """Summed pairwise overlap area (m²) of each candidate shape ``shapes[k]`` (world
    frame, shapely, standing in for floe ``rows[k]``) with that floe's neighbours — the
    sum over contacts, as the forces add up.  Zeros without a contact process (``contacts`` None)."""
    if contacts is None or len(rows) == 0:
        return np.zeros(len(rows))
    ev = contact_events(contacts, state, rows, *rings_of(np.asarray(shapes, dtype=object)))
    return np.bincount(ev.slot, weights=ev.area, minlength=len(rows))


def clip_to_neighbours(contacts, state, rows, shapes, return_cut=False):
    """``shapes[k]`` minus every neighbour of floe ``rows[k]`` (world frame, shapely).

    Shapes with no overlap are returned as they are (the same objects);
    ``return_cut``: also a bool array, True where a shape had an overlap to cut."""
    shapes = np.asarray(shapes, dtype=object)
    out = shapes.copy()
    cut = np.zeros(len(rows), dtype=bool)
    if contacts is None or len(rows) == 0:
        return (out, cut) if return_cut else out
    x, y, off = rings_of(shapes)
    ev = contact_events(contacts, state, rows, x, y, off)
    cut[ev.slot] = True
    if ev.slot.size == 0:
        return (out, cut) if return_cut else out
    traced, failed, (x, y, off) = _trace_cuts(ev, len(rows), x, y, off)
    done = np.flatnonzero(traced & ~failed)
    if done.size:
        index, sub = take_slices(off, done)
        out[done] = polygons_from_rings(x[index], y[index], sub)
    rest = np.flatnonzero(failed)
    if rest.size:
        events = np.flatnonzero(failed[ev.slot])
        nb = polygons_from_rings(*ev.rings(events))
        cover = shapely.geometrycollections(nb, indices=np.searchsorted(rest, ev.slot[events]))
        out[rest] = shapely.difference(shapes[rest], cover)
    return (out, cut) if return_cut else out


def _trace_cuts(ev, m, x, y, off):
    """Cut the events' neighbours out of the rings ``x, y, off`` (``m`` of them) one round at a
    time with the boundary tracer.  Returns ``(traced, failed, rings)``: ``traced[k]`` ring ``k``
    was cut, ``failed[k]`` the tracer could not cut it (left to GEOS)."""
    first = np.searchsorted(ev.slot, ev.slot, side="left")
    rank = np.arange(ev.slot.size) - first
    traced = np.zeros(m, dtype=bool)
    failed = np.zeros(m, dtype=bool)
    for r in range(int(rank.max()) + 1):
        events = np.flatnonzero((rank == r) & ~failed[ev.slot])
        if events.size == 0:
            continue
        s = ev.slot[events]
        index, aoff = take_slices(off, s)
        ax, ay = x[index], y[index]
        bx, by, boff = ev.rings(events)
        if r:  # the shape as cut so far: its exact overlap with this neighbour now
            k = events.size
            both = overlap_regions(np.concatenate((ax, bx)), np.concatenate((ay, by)),
                                   np.concatenate((aoff, aoff[-1] + boff[1:])),
                                   np.arange(k), k + np.arange(k), 0.0, 0.0)
            overlap = np.bincount(both.pair, weights=both.area, minlength=k)
        else:
            overlap = ev.area[events]
        cap = 2 * (ax.size + bx.size) + 16
        out_x, out_y = np.empty(cap), np.empty(cap)
        ring_off, ring_event = np.zeros(cap + 1, dtype=np.int64), np.empty(cap, dtype=np.int64)
        ok = np.zeros(events.size, dtype=np.bool_)
        holed = np.zeros(events.size, dtype=np.bool_)  # (a neighbour inside the floe: left to GEOS below)
        n_rings = overlay_rings(ax, ay, aoff, bx, by, boff, out_x, out_y, ring_off, ring_event, ok, holed, False)
        ring_off, ring_event = ring_off[:n_rings + 1], ring_event[:n_rings]
        ring_area = polygon_properties(out_x, out_y, ring_off)[0] if n_rings else np.zeros(0)
        parts = np.bincount(ring_event, minlength=events.size)
        a_area = polygon_properties(ax, ay, aoff)[0]
        expected = a_area - overlap
        got = np.bincount(ring_event, weights=ring_area, minlength=events.size)
        good = ok & (parts == 1) & (np.abs(got - expected) <= TRACE_AREA_TOL * a_area)
        # Nothing left to remove (the overlap lay in a part already cut): the ring stays.
        untouched = overlap <= 0
        good &= ~untouched
        failed[s[~good & ~untouched]] = True
        if good.any():
            take = np.flatnonzero(good[ring_event])
            index, new_off = take_slices(ring_off, take)
            slots = s[ring_event[take]]
            splice, off = replace_slices(off, slots, new_off)
            x = np.concatenate((x, out_x[index]))[splice]
            y = np.concatenate((y, out_y[index]))[splice]
            traced[slots] = True
    return traced, failed, (x, y, off)
