"""Dynamic simplification of floe boundaries (paper 5.2).

Floes with more than ``max_vertices`` vertices — and, when ``tolerance`` > 0,
floes with a new shape that can lose vertices within ``tolerance`` metres —
are simplified by greedy top-down Douglas–Peucker
(:func:`floesim.simplify.douglas_peucker_rings`): vertices are kept in order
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
(:func:`floesim.simplify.restore_area`), so the area is unchanged to
round-off.  The restored ring is used only if it is a valid polygon and,
when the plain ring met ``tolerance``, its Hausdorff distance to the
original still does (checked with a rigorous upper bound,
:func:`floesim.simplify.hausdorff_bound`, O(n)); otherwise Douglas–Peucker
is rerun once at ``tolerance`` minus the offset's vertex shift, and failing
that the plain ring is used.
A plain ring that is not a valid polygon (possible for concave floes) is
refused: the floe keeps its shape, the refusal is counted and the shape is
not retried.

Conservation: the thickness becomes ``h' = m / (ρ A')`` so the mass is
unchanged, and the floe is reshaped with ``motion="conserve"``: the
centroid moves to the simplified polygon's centroid (by at most the
deviation), ``U' = U`` (the mass is the same) and the spin takes up the
change of orbital angular momentum, ``ω' = (I ω + m (c − c') × U) / I'``, so
momentum and angular momentum (spin + orbital about any fixed point) are
unchanged to round-off.  Plugin fields keep their values.

With a collision process, a simplified ring never overlaps the floe's
neighbours more than its shape does (overlap is contact energy): an
area-restored ring that would is replaced by the plain ring, a plain ring
that would is not used this call (:meth:`Simplification._no_new_overlap`).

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
from floesim.errors import ConfigError
from floesim.geometry import polygon_properties, to_world
from floesim.plugin import Plugin
from floesim.ragged import offsets_from_counts, replace_slices, take_slices
from floesim.simplify import douglas_peucker_rings, hausdorff_bound, restore_area

from . import neighbour_overlap
from .voronoi_split import row_polygons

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
    x: np.ndarray  # vertices of the new rings of the changed rings, flat
    y: np.ndarray
    offsets: np.ndarray  # per changed ring
    area_before_fix: np.ndarray  # m², area of each new ring (changed rings)
    hausdorff: np.ndarray  # m, upper bound of the Hausdorff distance new ↔ original (changed rings)
    area_restored: np.ndarray  # bool per changed ring: the area-preserving offset was used


def _attempt(px, py, offsets, area, max_vertices, ring_tolerance, tolerance, area_preserving,
             must_meet=None, cap=np.inf):
    """Douglas–Peucker at ``ring_tolerance`` (per ring), then the area-preserving offset where acceptable.

    A restored ring must stay within ``tolerance`` of the original where
    ``must_meet`` (default: where the plain ring met it), and always within ``cap``.
    """
    counts = np.diff(offsets)
    keep, deviation = douglas_peucker_rings(px, py, offsets, int(max_vertices), ring_tolerance, float(cap))
    kept = np.add.reduceat(keep.astype(np.int64), offsets[:-1])
    soff = offsets_from_counts(kept)
    sx, sy = px[keep], py[keep]
    valid = shapely.is_valid(_shapely_rings(sx, sy, soff))
    out = {"shorter": kept < counts, "valid": valid, "x": sx, "y": sy, "offsets": soff,
           "restored": np.zeros(counts.size, dtype=bool), "too_far": np.zeros(counts.size, dtype=bool),
           "shift": np.zeros(counts.size), "distance": deviation}
    if not area_preserving:
        return out
    qx, qy, _, shift, ok = restore_area(sx, sy, soff, area, np.maximum(deviation, tolerance))
    ok &= valid & out["shorter"]
    if ok.any():
        fixed = _shapely_rings(qx, qy, soff)
        ok &= shapely.is_valid(fixed)
        if must_meet is None:
            must_meet = deviation <= tolerance
        bound = hausdorff_bound(px, py, offsets, keep, qx, qy)
        too_far = ok & ((must_meet & (bound > tolerance)) | (bound > cap))
        ok &= ~too_far
        use = np.repeat(ok, kept)
        out.update(x=np.where(use, qx, sx), y=np.where(use, qy, sy), restored=ok, too_far=too_far, shift=shift,
                   distance=np.where(ok, bound, deviation))
    return out


def simplify_rings(px, py, offsets, area, *, max_vertices, tolerance, area_preserving=True,
                   max_hausdorff=np.inf) -> SimplifiedRings:
    """Simplify CCW rings (flat layout) to at most ``max_vertices`` vertices or within ``tolerance`` m.

    ``max_hausdorff`` (m) caps the deviation: rings keep more vertices than
    ``max_vertices`` rather than deviate more.

    ``area`` (m²) is each ring's area, the target of the area-preserving
    offset.  Where the restored ring would leave the tolerance, Douglas–
    Peucker is run once more at ``tolerance`` minus the offset's largest
    vertex shift, and that ring is taken if its restored form is acceptable.
    Pure geometry: no state, usable from benchmarks and tests.
    """
    n = offsets.size - 1
    first = _attempt(px, py, offsets, area, max_vertices, np.full(n, float(tolerance)), tolerance,
                     area_preserving, cap=max_hausdorff)
    fx, fy, foff = first["x"], first["y"], first["offsets"]
    restored, distance = first["restored"].copy(), first["distance"].copy()
    retry = np.flatnonzero(first["too_far"] & (first["shift"] < tolerance))
    if retry.size:
        idx, off = take_slices(offsets, retry)
        second = _attempt(px[idx], py[idx], off, area[retry], max_vertices,
                          tolerance - first["shift"][retry], tolerance, area_preserving,
                          must_meet=np.ones(retry.size, dtype=bool), cap=max_hausdorff)
        win = np.flatnonzero(second["restored"])
        if win.size:
            sidx, soff = take_slices(second["offsets"], win)
            index, foff = replace_slices(foff, retry[win], soff)
            fx = np.concatenate((fx, second["x"][sidx]))[index]
            fy = np.concatenate((fy, second["y"][sidx]))[index]
            restored[retry[win]] = True
            distance[retry[win]] = second["distance"][win]
    refused = first["shorter"] & ~first["valid"]
    changed = first["shorter"] & first["valid"]
    sel = np.flatnonzero(changed)
    idx, off = take_slices(foff, sel)
    fx, fy = fx[idx], fy[idx]
    new_area = polygon_properties(fx, fy, off)[0]
    return SimplifiedRings(changed, refused, fx, fy, off, new_area, distance[sel], restored[sel])


class Simplification(Plugin):
    """Douglas–Peucker simplification of floes with too many vertices, mass and momenta conserved."""

    @dataclass
    class Params:
        max_vertices: int = 30  # floes with more vertices are simplified to this many (or fewer)
        tolerance: float = 0.0  # m; > 0: also simplify any floe that can lose vertices within this
        area_preserving: bool = True  # restore the area by an edge offset before the thickness fix
        max_hausdorff: Optional[float] = None  # m; a cap: keep more than max_vertices rather than deviate more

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
        self.area_change = 0.0  # m², sum |A' - A| before the thickness fix
        self.mass_moved = 0.0  # kg, rho h |A' - A|: mass the thickness fix redistributes
        self.max_hausdorff = 0.0  # m
        self.offset_declined = 0  # area-preserving offsets replaced by the plain ring (contact)
        self.declined = 0  # simplifications not made (they would push into a neighbour)

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        neighbour_overlap.register(self, simulation)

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
        settled = state.shape_key[rows[~res.changed]]
        # Forget the keys of floes that no longer exist, so the memory stays bounded.
        alive = self._settled[np.isin(self._settled, state.shape_key)]
        self._settled = np.union1d(alive, settled)
        if res.refused.any():
            self.refused += int(res.refused.sum())
            log.debug("simplification refused (invalid polygon) for floes %s", state.id[rows[res.refused]].tolist())
        changed = rows[res.changed]
        if changed.size == 0:
            return changed
        rings = _world_rings(state, changed, res.x, res.y, res.offsets)
        area_new, hausdorff = res.area_before_fix.copy(), res.hausdorff.copy()
        keep = self._no_new_overlap(state, changed, rings, area_new, hausdorff, res.area_restored)
        changed, area_new, hausdorff = changed[keep], area_new[keep], hausdorff[keep]
        rings = [ring for ring, k in zip(rings, keep) if k]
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
        state.reshape(changed, rings, h=new_h, motion="conserve")
        return changed

    def _no_new_overlap(self, state, rows, rings, area_new, hausdorff, restored) -> np.ndarray:
        """Which simplified rings may replace floes ``rows``: those that overlap the
        floe's neighbours (floes, walls, coasts) no more than its shape does now.

        Overlap area is contact energy (``K A²/2c`` per region): a ring pushed
        into a neighbour creates it.  The area-preserving offset pushes every
        edge outward, also the edges in contact (and a fracture piece's cut
        edges into its siblings): in the ``ALL_PROCESSES`` set-up of
        ``tests/test_small_floes.py`` one call raised the overlap energy from
        1.8e12 to 1.7e13 J and pieces ran away.  A restored ring that adds
        overlap is replaced by the plain Douglas–Peucker ring (mass kept by
        the thickness fix); a ring that still adds overlap (a concave notch
        filled in) is not used this call (``simplification_declined``) and
        the floe is examined again at the next call.  ``rings``, ``area_new``
        and ``hausdorff`` are updated in place for the rows switched to the
        plain ring; returns a bool per row.
        """
        collision = neighbour_overlap.collision_of(self)
        keep = np.ones(rows.size, dtype=bool)
        if collision is None:
            return keep
        slack = 1e-9 * state.area[rows]
        # The plain Douglas–Peucker rings of the area-restored rows, in case the restored ring adds
        # overlap: measured with the current and the new shapes in one overlap-kernel call.
        p = self.params
        alt = np.flatnonzero(restored)
        plain_rings = []
        if alt.size:
            idx, off = take_slices(state.offsets, rows[alt])
            plain = simplify_rings(state.vx[idx], state.vy[idx], off, state.area[rows[alt]],
                                   max_vertices=p.max_vertices, tolerance=p.tolerance, area_preserving=False,
                                   max_hausdorff=self.cap)
            alt = alt[plain.changed]
            plain_rings = _world_rings(state, rows[alt], plain.x, plain.y, plain.offsets)
        measured = neighbour_overlap.overlap_areas(
            collision, state, np.concatenate((rows, rows, rows[alt])),
            np.concatenate((row_polygons(state, rows), _shapely(rings), _shapely(plain_rings))))
        now, after, plain_after = np.split(measured, [rows.size, 2 * rows.size])
        grew = after > now + slack
        # Restored rings that add overlap are replaced by their plain rings (where there is one).
        use = np.flatnonzero(grew[alt])
        if use.size:
            got = alt[use]
            for k, u in zip(got, use):
                rings[k] = plain_rings[u]
            area_new[got] = plain.area_before_fix[use]
            hausdorff[got] = plain.hausdorff[use]
            grew[got] = plain_after[use] > now[got] + slack[got]
            self.offset_declined += int(got.size)
        keep = ~grew
        self.declined += int(grew.sum())
        return keep

    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        k = self.key
        return {
            f"{k}_count": (float(self.count), {"units": "1", "long_name": "floes simplified"}),
            f"{k}_vertices_removed": (float(self.vertices_removed), {"units": "1", "long_name": "vertices removed"}),
            f"{k}_refused": (float(self.refused), {
                "units": "1", "long_name": "simplifications refused (result not a valid polygon)"}),
            f"{k}_area_change": (self.area_change, {
                "units": "m2", "long_name": "sum of |area change| of simplified floes before the thickness fix"}),
            f"{k}_mass": (self.mass_moved, {
                "units": "kg", "long_name": "mass redistributed within floes by the thickness fix"}),
            f"{k}_offset_declined": (float(self.offset_declined), {
                "units": "1", "long_name": "area-preserving offsets not used because they pushed into a neighbour"}),
            f"{k}_declined": (float(self.declined), {
                "units": "1", "long_name": "simplifications not made because they pushed into a neighbour"}),
            f"{k}_over_bound": (float(self.over_bound), {
                "units": "1", "long_name": "simplified floes left above max_vertices by max_hausdorff"}),
            f"{k}_max_hausdorff": (self.max_hausdorff, {
                "units": "m", "long_name": "largest Hausdorff distance (upper bound) simplified to original floe since start"}),
        }

