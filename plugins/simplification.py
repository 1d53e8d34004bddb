"""Polygon simplification of floes with too many vertices (paper 5.2).

Floes with more than ``max_vertices`` vertices are simplified by
Douglas–Peucker on the closed ring, run once per floe to give every vertex
its *significance* ``s``: the DP tolerance above which it would be dropped
(``s = min(d, s_parent)``, ``d`` its distance to the chord of the section in
which it is the farthest vertex; the ring is cut at vertex 0 and the vertex
farthest from it, which are always kept).  Dropping the vertices with
``s <= t`` is exactly DP at tolerance ``t``, and keeps every point of the old
ring within ``t`` of the new one and vice versa (Hausdorff distance ``<= t``).

Per floe the tolerance is the smallest that meets the bound, ``t`` = the
``(max_vertices + 1)``-th largest significance, unless that exceeds
``tolerance`` (m): then ``t = tolerance`` and the floe keeps more vertices
than the bound (counted as ``simplification_over_bound``).  Accuracy wins
over the vertex budget.  A result that is not a valid polygon (DP can make a
ring cross itself) leaves the floe unchanged (``simplification_skipped``).

Conservation: the thickness is rescaled ``h' = h A / A'`` so the mass is
unchanged; :meth:`FloeState.reshape` with ``motion="conserve"`` then keeps
momentum and angular momentum exactly (the centroid moves by a little; the
spin absorbs the change of orbital angular momentum, see its docstring).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

import floesim
from floesim.errors import ConfigError
from floesim.plugin import Plugin
from floesim.ragged import take_slices


@numba.njit(cache=True)
def _segment_distance(px, py, ax, ay, bx, by):
    dx = bx - ax
    dy = by - ay
    length2 = dx * dx + dy * dy
    t = 0.0
    if length2 > 0.0:
        t = ((px - ax) * dx + (py - ay) * dy) / length2
        t = min(1.0, max(0.0, t))
    ex = ax + t * dx - px
    ey = ay + t * dy - py
    return np.sqrt(ex * ex + ey * ey)


@numba.njit(cache=True)
def ring_significance(px, py, offsets):
    """Douglas–Peucker significance (m) of every vertex of every closed ring (anchors: ``inf``)."""
    out = np.zeros(px.shape[0])
    for f in range(offsets.shape[0] - 1):
        s = offsets[f]
        m = offsets[f + 1] - s
        if m < 3:
            for k in range(m):
                out[s + k] = np.inf
            continue
        far = 0
        best = -1.0
        for k in range(1, m):
            d = (px[s + k] - px[s]) ** 2 + (py[s + k] - py[s]) ** 2
            if d > best:
                best = d
                far = k
        out[s] = np.inf
        out[s + far] = np.inf
        # Sections (i, j) on the unrolled ring 0..m (index m is vertex 0 again).
        stack_i = np.empty(2 * m + 2, dtype=np.int64)
        stack_j = np.empty(2 * m + 2, dtype=np.int64)
        stack_s = np.empty(2 * m + 2)
        top = 0
        stack_i[0], stack_j[0], stack_s[0] = 0, far, np.inf
        stack_i[1], stack_j[1], stack_s[1] = far, m, np.inf
        top = 2
        while top > 0:
            top -= 1
            i, j, parent = stack_i[top], stack_j[top], stack_s[top]
            if j - i < 2:
                continue
            ai, bj = s + i % m, s + j % m
            k_best = i + 1
            d_best = -1.0
            for k in range(i + 1, j):
                d = _segment_distance(px[s + k], py[s + k], px[ai], py[ai], px[bj], py[bj])
                if d > d_best:
                    d_best = d
                    k_best = k
            sig = min(d_best, parent)
            out[s + k_best] = sig
            stack_i[top], stack_j[top], stack_s[top] = i, k_best, sig
            stack_i[top + 1], stack_j[top + 1], stack_s[top + 1] = k_best, j, sig
            top += 2
    return out


def simplify_rings(px, py, offsets, max_vertices: int, tolerance: float):
    """Keep-mask of vertices and the per-ring tolerance used (see the module docstring)."""
    sig = ring_significance(px, py, offsets)
    counts = np.diff(offsets)
    ring = np.repeat(np.arange(counts.size), counts)
    order = np.lexsort((-sig, ring))  # by ring, most significant first
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size) - np.repeat(offsets[:-1], counts)
    # The (max_vertices + 1)-th largest significance of each ring (0 if it has no more vertices).
    cut = np.zeros(counts.size)
    over = counts > max_vertices
    pick = order[(rank[order] == max_vertices)]
    cut[ring[pick]] = sig[pick]
    used = np.where(over, np.minimum(cut, tolerance), 0.0)
    keep = sig > used[ring]
    return keep, used


class Simplification(Plugin):
    """Douglas–Peucker simplification with a thickness fix (mass, momentum, angular momentum exact)."""

    @dataclass
    class Params:
        max_vertices: int = 30
        tolerance: float = 200.0  # m, largest Hausdorff distance allowed

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        if params.max_vertices < 4:
            raise ConfigError(f"max_vertices: must be >= 4, got {params.max_vertices}")
        if not params.tolerance > 0:
            raise ConfigError(f"tolerance: must be positive (m), got {params.tolerance}")
        self.count = 0
        self.removed = 0
        self.over_bound = 0
        self.skipped = 0
        self.area_change = 0.0

    @floesim.hookimpl
    def floesim_process(self, state, clock):
        rows = np.flatnonzero(np.diff(state.offsets) > self.params.max_vertices)
        if rows.size:
            self.simplify(state, rows)

    def simplify(self, state, rows):
        """Simplify floes ``rows``; return the rows actually changed."""
        import shapely

        rows = np.asarray(rows, dtype=np.int64)
        px, py = state.world_vertices()
        index, offsets = take_slices(state.offsets, rows)
        sx, sy = px[index], py[index]
        keep, _ = simplify_rings(sx, sy, offsets, self.params.max_vertices, self.params.tolerance)
        ring = np.repeat(np.arange(rows.size), np.diff(offsets))
        kept = np.bincount(ring[keep], minlength=rows.size)
        polys = shapely.polygons(shapely.linearrings(np.column_stack((sx[keep], sy[keep])), indices=ring[keep]))
        ok = (kept >= 3) & shapely.is_valid(polys) & (kept < np.diff(offsets))
        self.skipped += int(np.sum((kept < np.diff(offsets)) & ~ok))
        self.over_bound += int(np.sum(ok & (kept > self.params.max_vertices)))
        if not ok.any():
            return rows[:0]
        changed, polys = rows[ok], polys[ok]
        new_area = shapely.area(polys)
        self.area_change += float(np.abs(new_area - state.area[changed]).sum())
        h = state.h[changed] * state.area[changed] / new_area
        state.reshape(changed, list(polys), h=h, motion="conserve")
        self.count += changed.size
        self.removed += int((np.diff(offsets) - kept)[ok].sum())
        return changed

    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        k = self.key
        return {
            f"{k}_count": (self.count, {"units": "1", "long_name": "floe simplifications (cumulative)"}),
            f"{k}_vertices_removed": (self.removed, {"units": "1", "long_name": "vertices removed (cumulative)"}),
            f"{k}_area_change": (self.area_change, {"units": "m2", "long_name": "sum of |area change| before the "
                                                                               "thickness fix (cumulative)"}),
            f"{k}_over_bound": (self.over_bound, {"units": "1", "long_name": "simplified floes left above "
                                                                            "max_vertices by the tolerance"}),
            f"{k}_skipped": (self.skipped, {"units": "1", "long_name": "simplifications skipped (invalid ring)"}),
        }
