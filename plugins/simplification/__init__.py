"""Dynamic simplification of floe boundaries (paper 5.2).

Floes with more than ``max_vertices`` vertices — and, when ``tolerance`` > 0,
floes with a new shape that can lose vertices within ``tolerance`` metres —
are simplified by greedy top-down Douglas–Peucker
(:func:`floesim.geometry.simplify.douglas_peucker_rings`): vertices are kept in order
of deviation until the ring has ``max_vertices`` vertices or no dropped
vertex lies farther than ``tolerance`` from the simplified boundary.  So
``max_vertices`` is a hard bound (the cost knob) and ``tolerance`` the
accuracy at which simplification may stop early; when the bound wins, the
deviation exceeds ``tolerance`` and is reported (``simplification_max_hausdorff``).
``max_hausdorff`` (m, optional) reverses that priority: a floe is never
simplified farther than it from its shape, keeping more than
``max_vertices`` vertices if it must (counted in ``simplification_over_bound``).

``area_preserving: true`` (default) then offsets the simplified ring's
edges by one distance δ solved exactly from the area
(:func:`floesim.geometry.simplify.restore_area`), so the area is unchanged to
round-off.  The restored ring is used only if it is a valid polygon and,
when the plain ring met ``tolerance``, its Hausdorff distance to the
original still does (checked with a rigorous upper bound,
:func:`floesim.geometry.simplify.hausdorff_bound`, O(n)); otherwise Douglas–Peucker
is rerun at ``tolerance`` minus 1, 2, then 4 times the excess the offset (and
the centring below) added, and failing that the plain ring is used.
A plain ring that is not a valid polygon (possible for concave floes: a welded
floe's long arms) is refused and counted; a floe over ``max_vertices`` then
loses vertices one at a time instead, which keeps its ring simple (the
vertex removal below, ``simplification_refused_clipped``), any other keeps
its shape and is not retried until the shape changes.

Conservation: the thickness becomes ``h' = m / (ρ A')`` so the mass is
unchanged, and the simplified ring is translated so that its centroid is the
floe's (Douglas–Peucker and the offset move the area centroid; a uniform
floe's centroid is its centre of mass, which must stay).  The Hausdorff bound
includes that translation; where it takes a ring past ``tolerance`` (for a
ring that met it) or ``max_hausdorff``, Douglas–Peucker is rerun tighter
(:func:`simplify_rings`).  The floe is reshaped with ``motion="inelastic"``:
``U' = U`` and the spin angular momentum kept (``I'ω' = Iω``) where the
inertia does not fall; where it falls the spin energy is kept instead
(``I'ω' = Iω sqrt(I'/I)``: keeping ``Iω`` would raise the kinetic energy), and
the angular momentum given up is ``simplification_spin_removed`` (kg m²/s).
So momentum is exact, the centre of mass stays, angular momentum (spin +
orbital about any fixed point) is exact but for that cap, and kinetic energy
never rises.  Plugin fields keep their values.

With a collision process, a simplified ring never overlaps the floe's
neighbours more than its shape does (overlap is contact energy): an
area-restored ring that would is replaced by the plain ring on the centroid,
and that one, if it still would, by the plain ring where Douglas–Peucker left
it, which moves the centre of mass by its centroid shift (reported:
``simplification_off_centre``, ``simplification_com_shift`` and
``simplification_com_shift_max``, m).  A floe whose neighbours fill its
notches (packed ice: every Douglas–Peucker ring fills a notch) loses
vertices one at a time instead, least area first, a notch's vertex only
where the triangle it fills is open water
(:func:`floesim.geometry.simplify.ear_clip_rings`, in place): no new
overlap, cut corners and filled notches balancing the area where the water
allows, the rest made up by the thickness fix, the centre-of-mass shift
reported as above (``simplification_around_neighbours``).  So ``max_vertices``
holds in packed ice too; only a ring refused in every form (invalid, or
beyond ``max_hausdorff``) is not used this call
(:meth:`Simplification._no_new_overlap`).  Rules of all merges and shape
fixes: ``docs/merges.md``.

Only the floes that need it are touched: with ``tolerance`` = 0 only floes
over the bound are examined; with ``tolerance`` > 0 a floe whose shape was
examined and needed nothing (or was refused) is remembered by its
``shape_key`` and not examined again until its shape changes.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Optional

import numpy as np
import shapely

import floesim
from floesim.engine.plugin import Plugin
from floesim.engine.products import Contacts, Need
from floesim.errors import ConfigError
from floesim.geometry.polygons import polygon_properties, to_world
from floesim.geometry.ragged import offsets_from_counts, replace_slices, take_slices
from floesim.geometry.simplify import douglas_peucker_rings, ear_clip_rings, hausdorff_bound, no_neighbours, restore_area
from floesim.params import param

from floesim.plugins.toolkit import neighbour_overlap
from floesim.plugins.toolkit.voronoi_split import row_polygons

log = logging.getLogger("floesim.simplification")


def _shapely_rings(px, py, offsets):
    """Shapely polygons of flat rings (one per slice of ``offsets``)."""
    counts = np.diff(offsets)
    ring_of = np.repeat(np.arange(counts.size), counts)
    return shapely.polygons(shapely.linearrings(np.column_stack((px, py)), indices=ring_of))


def _world_rings(state, rows, bx, by, offsets):
    """World-frame vertex arrays (one per row) of body-frame rings about the rows' centroids."""
    wx, wy = np.empty_like(bx), np.empty_like(by)
    to_world(bx, by, offsets, state.x[rows], state.y[rows], state.alpha[rows], wx, wy)
    return [np.column_stack((wx[s:e], wy[s:e])) for s, e in zip(offsets[:-1], offsets[1:])]


def _slices_of(x, y, offsets, rows):
    """The rings ``rows`` of flat rings ``x, y, offsets``, flat: ``(x, y, offsets)``."""
    idx, off = take_slices(offsets, rows)
    return x[idx], y[idx], off


def _shapely(rings):
    """Shapely polygons of a list of vertex arrays."""
    if not rings:
        return np.zeros(0, dtype=object)
    counts = np.array([len(ring) for ring in rings])
    return _shapely_rings(*np.concatenate(rings).T, offsets_from_counts(counts))


@dataclass
class SimplifiedRings:
    """Outcome of :func:`simplify_rings` for the rings given (body frame, m)."""

    changed: np.ndarray  # bool per ring: a simpler valid ring was found
    refused: np.ndarray  # bool per ring: the simplified ring was not a valid polygon
    x: np.ndarray  # vertices of the new rings of the changed rings, flat, on the original centroids
    y: np.ndarray
    offsets: np.ndarray  # per changed ring
    area_before_fix: np.ndarray  # m², area of each new ring (changed rings)
    hausdorff: np.ndarray  # m, upper bound of the Hausdorff distance new ↔ original (changed rings)
    area_restored: np.ndarray  # bool per changed ring: the area-preserving offset was used
    shift_x: np.ndarray  # m, translation that put each new ring's centroid on the original's (changed rings)
    shift_y: np.ndarray
    hausdorff_in_place: np.ndarray  # m, the bound for the ring moved back by the shift (changed rings)


# Douglas–Peucker is rerun at the tolerance minus these multiples of the excess the offset and the
# translation added (each simplified ring's own centroid shift differs: one margin may not do).
RETRY_MARGINS = (1.0, 2.0, 4.0)


def _centred(x, y, offsets, cx, cy):
    """Rings ``x, y`` (flat) translated so that each has the centroid ``cx, cy`` (m); and the
    translations ``(dx, dy)`` (m, per ring)."""
    _, ax, ay, _ = polygon_properties(x, y, offsets)
    counts = np.diff(offsets)
    dx, dy = cx - ax, cy - ay
    return x + np.repeat(dx, counts), y + np.repeat(dy, counts), dx, dy


def _attempt(px, py, offsets, area, max_vertices, ring_tolerance, tolerance, area_preserving,
             must_meet=None, cap=np.inf, ring_cap=None):
    """Douglas–Peucker at ``ring_tolerance`` (per ring), then the area-preserving offset where acceptable;
    every ring translated onto the original's centroid.

    A ring must stay within ``tolerance`` of the original where ``must_meet``
    (default: where the plain ring met it), and always within ``cap``; a
    restored ring that does not is replaced by the plain one.  Returns a dict:
    the rings (``x, y, offsets``), their translations (``dx, dy``), the
    distance bound of each (``distance``: :func:`hausdorff_bound`, translation
    included; ``in_place``: without it), ``too_far`` (the ring chosen misses
    the tolerance or the cap), ``restore_too_far`` (a valid restored ring was
    dropped for its distance) and ``extra`` (m, how far the offset and the
    translation took the ring beyond Douglas–Peucker's deviation).
    ``ring_cap`` (m, default ``cap``) is the cap Douglas–Peucker refines to.
    """
    counts = np.diff(offsets)
    ring_cap = cap if ring_cap is None else ring_cap
    keep, deviation = douglas_peucker_rings(px, py, offsets, int(max_vertices), ring_tolerance, float(ring_cap))
    kept = np.add.reduceat(keep.astype(np.int64), offsets[:-1])
    soff = offsets_from_counts(kept)
    _, cx, cy, _ = polygon_properties(px, py, offsets)
    sx, sy, dx, dy = _centred(px[keep], py[keep], soff, cx, cy)
    valid = shapely.is_valid(_shapely_rings(sx, sy, soff))
    if must_meet is None:
        must_meet = deviation <= tolerance
    distance = hausdorff_bound(px, py, offsets, keep, sx, sy)
    out = {"shorter": kept < counts, "valid": valid, "x": sx, "y": sy, "offsets": soff, "dx": dx, "dy": dy,
           "restored": np.zeros(counts.size, dtype=bool), "restore_too_far": np.zeros(counts.size, dtype=bool),
           "distance": distance, "in_place": deviation, "extra": np.maximum(distance - deviation, 0.0)}
    if area_preserving:
        qx, qy, _, _, ok = restore_area(sx, sy, soff, area, np.maximum(deviation, tolerance))
        ok &= valid & out["shorter"]
        if ok.any():
            ok &= shapely.is_valid(_shapely_rings(qx, qy, soff))
            qx, qy, qdx, qdy = _centred(qx, qy, soff, cx, cy)
            qdx, qdy = dx + qdx, dy + qdy  # (restored from the centred plain ring)
            bound = hausdorff_bound(px, py, offsets, keep, qx, qy)
            too_far = ok & ((must_meet & (bound > tolerance)) | (bound > cap))
            ok &= ~too_far
            use = np.repeat(ok, kept)
            in_place = hausdorff_bound(px, py, offsets, keep, qx - np.repeat(qdx, kept), qy - np.repeat(qdy, kept))
            out.update(x=np.where(use, qx, sx), y=np.where(use, qy, sy), dx=np.where(ok, qdx, dx),
                       dy=np.where(ok, qdy, dy), restored=ok, restore_too_far=too_far,
                       distance=np.where(ok, bound, distance), in_place=np.where(ok, in_place, deviation),
                       extra=np.where(ok | too_far, np.maximum(bound - deviation, 0.0), out["extra"]))
    out["too_far"] = (must_meet & (out["distance"] > tolerance)) | (out["distance"] > cap)
    out["must_meet"] = must_meet
    return out


def simplify_rings(px, py, offsets, area, *, max_vertices, tolerance, area_preserving=True,
                   max_hausdorff=np.inf) -> SimplifiedRings:
    """Simplify CCW rings (flat layout) to at most ``max_vertices`` vertices or within ``tolerance`` m.

    ``max_hausdorff`` (m) caps the deviation: rings keep more vertices than
    ``max_vertices`` rather than deviate more.

    ``area`` (m²) is each ring's area, the target of the area-preserving
    offset.  Every simplified ring is translated so that its centroid is the
    original's (Douglas–Peucker and the offset move the centroid; a floe's
    centre of mass must stay); the Hausdorff bound includes that translation,
    and the translation and the bound without it are returned too.
    Where the offset or the translation takes a ring beyond the tolerance (for
    a ring whose Douglas–Peucker deviation met it) or the cap, Douglas–Peucker
    is run again at the tolerance (and the cap) minus 1, 2, then 4 times that
    excess, and a ring is taken if it is within them (and restored, where the
    first was within them only unrestored).  A ring still beyond the cap is
    not changed; one still beyond the tolerance is changed only if it had more
    than ``max_vertices`` vertices (the bound is hard, the tolerance is where
    simplification may stop early).
    Pure geometry: no state, usable from benchmarks and tests.
    """
    n = offsets.size - 1
    first = _attempt(px, py, offsets, area, max_vertices, np.full(n, float(tolerance)), tolerance,
                     area_preserving, cap=max_hausdorff)
    fx, fy, foff = first["x"], first["y"], first["offsets"]
    per_ring = {k: first[k].copy() for k in ("restored", "distance", "in_place", "dx", "dy", "too_far")}
    extra, must_meet = first["extra"], first["must_meet"]
    pending = first["too_far"] | first["restore_too_far"]
    for margin in RETRY_MARGINS:
        room = (~must_meet | (margin * extra < tolerance)) & (margin * extra < max_hausdorff)
        retry = np.flatnonzero(pending & room)
        if retry.size == 0:
            break
        idx, off = take_slices(offsets, retry)
        ring_tolerance = np.where(must_meet[retry], tolerance - margin * extra[retry], tolerance)
        again = _attempt(px[idx], py[idx], off, area[retry], max_vertices, ring_tolerance, tolerance,
                         area_preserving, must_meet=must_meet[retry], cap=max_hausdorff,
                         ring_cap=max_hausdorff - margin * extra[retry].max())
        better = again["shorter"] & again["valid"] & ~again["too_far"] & (
            per_ring["too_far"][retry] | again["restored"])
        win = np.flatnonzero(better)
        if win.size:
            sidx, soff = take_slices(again["offsets"], win)
            index, foff = replace_slices(foff, retry[win], soff)
            fx = np.concatenate((fx, again["x"][sidx]))[index]
            fy = np.concatenate((fy, again["y"][sidx]))[index]
            for k in ("restored", "distance", "in_place", "dx", "dy", "too_far"):
                per_ring[k][retry[win]] = again[k][win]
        # Rings within bounds and restored (or never restorable) are done; the others tighten further.
        pending[retry] = per_ring["too_far"][retry] | (~per_ring["restored"][retry] & first["restore_too_far"][retry])
    beyond_cap = per_ring["distance"] > max_hausdorff
    beyond_tolerance = per_ring["too_far"] & (np.diff(offsets) <= max_vertices)
    refused = first["shorter"] & ~first["valid"]
    changed = first["shorter"] & first["valid"] & ~beyond_cap & ~beyond_tolerance
    sel = np.flatnonzero(changed)
    idx, off = take_slices(foff, sel)
    fx, fy = fx[idx], fy[idx]
    new_area = polygon_properties(fx, fy, off)[0]
    return SimplifiedRings(changed, refused, fx, fy, off, new_area, per_ring["distance"][sel],
                           per_ring["restored"][sel], per_ring["dx"][sel], per_ring["dy"][sel],
                           per_ring["in_place"][sel])


class Simplification(Plugin):
    """Douglas–Peucker simplification of floes with too many vertices: mass and momentum exact, centre of
    mass kept (or the shift reported), no kinetic energy gained."""

    # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize
    saved = ("_settled", "area_change", "com_shift", "com_shift_max", "count", "around_neighbours", "declined", "mass_moved",
             "max_hausdorff", "off_centre", "offset_declined", "over_bound", "refused", "refused_clipped", "spin_removed",
             "vertices_removed")

    @dataclass
    class Params:
        max_vertices: int = param(30, "floes with more vertices are simplified to at most this many")
        tolerance: float = param(0.0, "m; > 0: also simplify any floe that can lose vertices within this distance")
        area_preserving: bool = param(True, "offset the edges so the area is unchanged before the thickness fix "
                                      "(false: only the thickness fix)")
        max_hausdorff: Optional[float] = param(None, "m, a cap: keep more than max_vertices rather than deviate "
                                               "farther (null: none)")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        if params.max_vertices < 3:
            raise ConfigError(f"max_vertices: a polygon needs at least 3 vertices, got {params.max_vertices}")
        if not params.tolerance >= 0:
            raise ConfigError(f"tolerance: must be >= 0 m, got {params.tolerance}")
        if params.max_hausdorff is not None and not params.max_hausdorff > 0:
            raise ConfigError(f"max_hausdorff: must be > 0 m or null, got {params.max_hausdorff}")
        self.cap = np.inf if params.max_hausdorff is None else float(params.max_hausdorff)
        self._settled = np.zeros(0, dtype=np.int64)  # shape keys examined that need nothing
        self.count = 0  # floes simplified
        self.over_bound = 0  # simplified floes left above max_vertices by max_hausdorff
        self.vertices_removed = 0
        self.refused = 0
        self.refused_clipped = 0  # refused floes over the bound brought to it vertex by vertex
        self.area_change = 0.0  # m², sum |A' - A| before the thickness fix
        self.mass_moved = 0.0  # kg, rho h |A' - A|: mass the thickness fix redistributes
        self.max_hausdorff = 0.0  # m
        self.offset_declined = 0  # area-preserving offsets replaced by the plain ring (contact)
        self.around_neighbours = 0  # floes simplified vertex by vertex around their neighbours (every other ring pushed in)
        self.declined = 0  # simplifications not made (every ring, even the one inside, was refused)
        self.off_centre = 0  # simplified floes whose centre of mass moved (a centred ring pushed into a neighbour)
        self.com_shift = 0.0  # m, sum of their centre-of-mass shifts
        self.com_shift_max = 0.0  # m
        self.spin_removed = 0.0  # kg m²/s, spin angular momentum given up (no energy gain)

    needs = (Need(Contacts, optional=True),)  # the obstacles a simplified ring must not push into

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        self.contacts = simulation.products.get(self, Contacts)

    @floesim.hookimpl
    def floesim_process(self, state, clock):
        p = self.params
        counts = np.diff(state.offsets)
        need = (counts > 3) if p.tolerance > 0 else (counts > p.max_vertices)
        rows = np.flatnonzero(need)
        # Shapes already examined (needing nothing, or refused) are not examined again.
        rows = rows[~np.isin(state.shape_key[rows], self._settled)]
        if rows.size:
            self.simplify(state, rows)

    def simplify(self, state, rows) -> np.ndarray:
        """Simplify floes ``rows`` where possible; return the rows changed."""
        p = self.params
        idx, off = take_slices(state.offsets, rows)
        res = simplify_rings(state.vx[idx], state.vy[idx], off, state.area[rows], max_vertices=p.max_vertices,
                             tolerance=p.tolerance, area_preserving=p.area_preserving, max_hausdorff=self.cap)
        # A floe over the bound whose Douglas–Peucker ring is not a valid polygon (welded floes with
        # long arms) loses vertices one at a time instead, which keeps the ring simple: the bound holds.
        clip = np.flatnonzero(res.refused & (np.diff(state.offsets)[rows] > p.max_vertices))
        clipped = np.zeros(rows.size, dtype=bool)
        if clip.size:
            ok, clip_rings, clip_area, clip_hausdorff, clip_shift = self._inner_rings(state, rows[clip])
            clipped[clip[ok]] = True
            clip_rings = [ring for ring, k in zip(clip_rings, ok) if k]
            clip_area, clip_hausdorff, clip_shift = clip_area[ok], clip_hausdorff[ok], clip_shift[ok]
            self.refused_clipped += int(ok.sum())
        settled = state.shape_key[rows[~res.changed & ~clipped]]
        # Forget the keys of floes that no longer exist, so the memory stays bounded.
        alive = self._settled[np.isin(self._settled, state.shape_key)]
        self._settled = np.union1d(alive, settled)
        if res.refused.any():
            self.refused += int(res.refused.sum())
            log.debug("simplification refused (invalid polygon) for floes %s", state.id[rows[res.refused]].tolist())
        changed = rows[res.changed]
        rings, area_new, hausdorff, shift = [], np.zeros(0), np.zeros(0), np.zeros(0)
        if changed.size:
            rings = _world_rings(state, changed, res.x, res.y, res.offsets)
            area_new, hausdorff = res.area_before_fix.copy(), res.hausdorff.copy()
            keep, shift = self._no_new_overlap(state, changed, rings, area_new, hausdorff, res)
            changed, area_new, hausdorff, shift = changed[keep], area_new[keep], hausdorff[keep], shift[keep]
            rings = [ring for ring, k in zip(rings, keep) if k]
        if clipped.any():
            changed = np.concatenate((changed, rows[clipped]))
            rings = rings + clip_rings
            area_new = np.concatenate((area_new, clip_area))
            hausdorff = np.concatenate((hausdorff, clip_hausdorff))
            shift = np.concatenate((shift, clip_shift))
        if changed.size == 0:
            return changed
        counts = np.array([len(ring) for ring in rings])
        dA = area_new - state.area[changed]
        new_h = state.mass[changed] / (state.ice_density * area_new)
        self.count += changed.size
        self.over_bound += int(np.sum(counts > p.max_vertices))
        self.vertices_removed += int(np.diff(state.offsets)[changed].sum() - counts.sum())
        self.area_change += float(np.abs(dA).sum())
        self.mass_moved += float((state.ice_density * state.h[changed] * np.abs(dA)).sum())
        self.max_hausdorff = max(self.max_hausdorff, float(hausdorff.max()))
        self.com_shift += float(shift.sum())
        self.com_shift_max = max(self.com_shift_max, float(shift.max()))
        spin = state.inertia[changed] * state.omega[changed]
        state.reshape(changed, rings, h=new_h, motion="inelastic")
        self.spin_removed += float(np.abs(spin - state.inertia[changed] * state.omega[changed]).sum())
        return changed

    def _no_new_overlap(self, state, rows, rings, area_new, hausdorff, res):
        """Which simplified rings may replace floes ``rows``: those that overlap the
        floe's neighbours (floes, walls, coasts) no more than its shape does now; and
        how far (m) each moves the floe's centre of mass.

        Overlap area is contact energy (``K A²/2c`` per region): a ring pushed
        into a neighbour creates it.  The area-preserving offset pushes every
        edge outward, also the edges in contact (and a fracture piece's cut
        edges into its siblings): in the ``ALL_PROCESSES`` set-up of
        ``tests/test_small_floes.py`` one call raised the overlap energy from
        1.8e12 to 1.7e13 J and pieces ran away.  The translation that keeps
        the centroid pushes one side outward too.  So the candidates, in
        order: the ring of :func:`simplify_rings` (``res``: restored where it
        could be, on the floe's centroid); for a restored one, the plain
        Douglas–Peucker ring on the centroid (mass kept by the thickness fix;
        ``simplification_offset_declined``); the plain ring where
        Douglas–Peucker left it, which moves the centre of mass by its
        centroid shift (``simplification_off_centre``); the floe's ring with
        vertices removed one by one, never into a neighbour (:meth:`_inner_rings`:
        it needs no overlap measurement; ``simplification_around_neighbours``); none (not used
        this call, ``simplification_declined``, examined again at the next
        call).  ``rings``, ``area_new`` and ``hausdorff``
        are updated in place for the rows switched; returns a bool per row and
        the centre-of-mass shift per row (m).
        """
        contacts = self.contacts
        keep = np.ones(rows.size, dtype=bool)
        shift = np.zeros(rows.size)
        if contacts is None:
            return keep, shift
        slack = 1e-9 * state.area[rows]
        # The plain Douglas–Peucker rings of the area-restored rows, on the centroid and in place,
        # and the in-place rings of the others: measured with the current and the new shapes in
        # one overlap-kernel call.
        p = self.params
        alt = np.flatnonzero(res.area_restored)
        plain_x, plain_y, plain_dx, plain_dy = res.x.copy(), res.y.copy(), res.shift_x.copy(), res.shift_y.copy()
        plain_area, plain_hd, plain_in_place = res.area_before_fix.copy(), res.hausdorff.copy(), \
            res.hausdorff_in_place.copy()
        has_plain = ~res.area_restored
        plain_off = res.offsets
        if alt.size:
            idx, off = take_slices(state.offsets, rows[alt])
            plain = simplify_rings(state.vx[idx], state.vy[idx], off, state.area[rows[alt]],
                                   max_vertices=p.max_vertices, tolerance=p.tolerance, area_preserving=False,
                                   max_hausdorff=self.cap)
            got = alt[plain.changed]
            has_plain[got] = True
            sidx, soff = take_slices(plain.offsets, np.arange(got.size))
            index, plain_off = replace_slices(res.offsets, got, soff)
            plain_x = np.concatenate((plain_x, plain.x[sidx]))[index]
            plain_y = np.concatenate((plain_y, plain.y[sidx]))[index]
            for target, value in ((plain_dx, plain.shift_x), (plain_dy, plain.shift_y),
                                  (plain_area, plain.area_before_fix), (plain_hd, plain.hausdorff),
                                  (plain_in_place, plain.hausdorff_in_place)):
                target[got] = value
            alt = got
        counts = np.diff(plain_off)
        with_plain = np.flatnonzero(has_plain)
        idx, off = take_slices(plain_off, with_plain)
        centred_rings = _world_rings(state, rows[alt], *_slices_of(plain_x, plain_y, plain_off, alt))
        in_place_rings = _world_rings(state, rows[with_plain], plain_x[idx] - np.repeat(plain_dx[with_plain],
                                                                                        counts[with_plain]),
                                      plain_y[idx] - np.repeat(plain_dy[with_plain], counts[with_plain]), off)
        measured = neighbour_overlap.overlap_areas(
            contacts, state, np.concatenate((rows, rows, rows[alt], rows[with_plain])),
            np.concatenate((row_polygons(state, rows), _shapely(rings), _shapely(centred_rings),
                            _shapely(in_place_rings))))
        now, after, centred_after, in_place_after = np.split(measured, np.cumsum([rows.size, rows.size, alt.size]))
        grew = after > now + slack
        # Restored rings that add overlap are replaced by their plain rings on the centroid.
        use = np.flatnonzero(grew[alt])
        if use.size:
            switched = alt[use]
            for k, u in zip(switched, use):
                rings[k] = centred_rings[u]
            area_new[switched] = plain_area[switched]
            hausdorff[switched] = plain_hd[switched]
            grew[switched] = centred_after[use] > now[switched] + slack[switched]
            self.offset_declined += int(switched.size)
        # Rings that still add overlap: the plain ring in place (the centre of mass moves).
        use = np.flatnonzero(grew[with_plain] & (in_place_after <= now[with_plain] + slack[with_plain]))
        if use.size:
            switched = with_plain[use]
            for k, u in zip(switched, use):
                rings[k] = in_place_rings[u]
            area_new[switched] = plain_area[switched]
            hausdorff[switched] = plain_in_place[switched]
            shift[switched] = np.hypot(plain_dx[switched], plain_dy[switched])
            grew[switched] = False
            self.off_centre += int(switched.size)
        # Rings that still add overlap: vertices removed one by one, never into a neighbour.
        use = np.flatnonzero(grew)
        if use.size:
            ok, inner_rings, inner_area, inner_hd, inner_shift = self._inner_rings(state, rows[use])
            for k, u in enumerate(use):
                if ok[k]:
                    rings[u] = inner_rings[k]
            switched = use[ok]
            area_new[switched] = inner_area[ok]
            hausdorff[switched] = inner_hd[ok]
            shift[switched] = inner_shift[ok]
            grew[switched] = False
            self.around_neighbours += int(switched.size)
        keep = ~grew
        self.declined += int(grew.sum())
        return keep, shift

    def _inner_rings(self, state, rows):
        """Rings of floes ``rows`` brought to ``max_vertices`` by removing vertices, least area first,
        a notch's vertex only where the triangle it fills is open water (:func:`ear_clip_rings`), in
        place: they overlap no neighbour more.  Returns per row whether the ring is usable (fewer
        vertices, valid, within ``max_hausdorff``), the rings (world frame), their areas (m²),
        Hausdorff bounds (m) and centre-of-mass shifts (m)."""
        idx, off = take_slices(state.offsets, rows)
        bx, by = state.vx[idx], state.vy[idx]
        wx, wy = np.empty_like(bx), np.empty_like(by)
        to_world(bx, by, off, state.x[rows], state.y[rows], state.alpha[rows], wx, wy)
        if self.contacts is None:  # no contact process: nothing to keep out of
            around = no_neighbours(rows.size)
        else:
            nb = neighbour_overlap.neighbours(self.contacts, state, rows, wx, wy, off)
            order = np.argsort(nb.slot, kind="stable")
            start = offsets_from_counts(np.bincount(nb.slot, minlength=rows.size))
            around = (nb.px, nb.py, nb.offsets, start, nb.other[order], nb.shift_x[order], nb.shift_y[order])
        keep = ear_clip_rings(wx, wy, off, int(self.params.max_vertices), self.cap, *around)
        kept = np.add.reduceat(keep.astype(np.int64), off[:-1])
        ix, iy, ioff = bx[keep], by[keep], offsets_from_counts(kept)
        area, cx, cy, _ = polygon_properties(ix, iy, ioff)
        distance = hausdorff_bound(bx, by, off, keep, ix, iy)
        ok = (kept < np.diff(off)) & (distance <= self.cap) & shapely.is_valid(_shapely_rings(ix, iy, ioff))
        return ok, _world_rings(state, rows, ix, iy, ioff), area, distance, np.hypot(cx, cy)

    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        k = self.key
        return {
            f"{k}_count": (float(self.count), {"units": "1", "long_name": "floes simplified"}),
            f"{k}_vertices_removed": (float(self.vertices_removed), {"units": "1", "long_name": "vertices removed"}),
            f"{k}_refused": (float(self.refused), {
                "units": "1", "long_name": "simplifications refused (result not a valid polygon)"}),
            f"{k}_refused_clipped": (float(self.refused_clipped), {
                "units": "1", "long_name": "refused floes over max_vertices simplified vertex by vertex instead"}),
            f"{k}_area_change": (self.area_change, {
                "units": "m2", "long_name": "sum of |area change| of simplified floes before the thickness fix"}),
            f"{k}_mass": (self.mass_moved, {
                "units": "kg", "long_name": "mass redistributed within floes by the thickness fix"}),
            f"{k}_offset_declined": (float(self.offset_declined), {
                "units": "1", "long_name": "area-preserving offsets not used because they pushed into a neighbour"}),
            f"{k}_around_neighbours": (float(self.around_neighbours), {
                "units": "1", "long_name": "floes simplified vertex by vertex around their neighbours because "
                                          "every Douglas-Peucker ring pushed into one"}),
            f"{k}_declined": (float(self.declined), {
                "units": "1", "long_name": "simplifications not made: every ring pushed into a neighbour and no "
                                          "vertex could go around them"}),
            f"{k}_over_bound": (float(self.over_bound), {
                "units": "1", "long_name": "simplified floes left above max_vertices by max_hausdorff"}),
            f"{k}_off_centre": (float(self.off_centre), {
                "units": "1", "long_name": "simplified floes whose centre of mass moved because the ring on their "
                                          "centroid pushed into a neighbour"}),
            f"{k}_com_shift": (self.com_shift, {
                "units": "m", "long_name": "cumulative centre-of-mass shift of simplified floes"}),
            f"{k}_com_shift_max": (self.com_shift_max, {
                "units": "m", "long_name": "largest centre-of-mass shift of a simplified floe"}),
            f"{k}_spin_removed": (self.spin_removed, {
                "units": "kg m2 s-1", "long_name": "cumulative spin angular momentum given up by simplified floes "
                                                   "whose inertia fell (no energy gain)"}),
            f"{k}_max_hausdorff": (self.max_hausdorff, {
                "units": "m", "long_name": "largest Hausdorff distance (upper bound) simplified to original floe since start"}),
        }

