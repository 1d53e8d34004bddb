"""Overlapping floe pairs for the interval processes that act on contacts (welding, ridging).

The collision plugin finds the same pairs before integration each step; these
processes run after it, on the moved floes, so they recompute the pairs
(broad phase + exact overlap areas, the same core kernels) when they are due.
"""

from __future__ import annotations

import numba
import numpy as np

from floesim.broad_phase import candidate_pairs
from floesim.overlap import overlap_regions, polygon_is_convex


def overlapping_pairs(state, domain):
    """Floe pairs that overlap now: ``(i, j, shift_x, shift_y, overlap_area)``.

    ``i < j``; floe ``j`` translated by ``(shift_x, shift_y)`` (m; periodic
    images, else 0) is the copy that overlaps ``i``; ``overlap_area`` (m²) is the
    total over all overlap regions of the pair.
    """
    empty = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros(0)
    if state.n < 2:
        return empty
    px, py = state.world_vertices()
    pi, pj, sx, sy = candidate_pairs(state.x, state.y, state.rmax, domain=(domain.x0, domain.x1, domain.y0, domain.y1),
                                     periodic_x=domain.periodic_x, periodic_y=domain.periodic_y)
    if pi.size == 0:
        return empty
    convex = polygon_is_convex(state.vx, state.vy, state.offsets)
    regions = overlap_regions(px, py, state.offsets, pi, pj, sx, sy, is_convex=convex)
    area = np.bincount(regions.pair, weights=regions.area, minlength=pi.size)
    keep = area > 0
    return pi[keep], pj[keep], sx[keep], sy[keep], area[keep]


@numba.njit(cache=True)
def greedy_matching(order, pair_i, pair_j, n_floes):
    """Pairs taken in ``order`` (indices), skipping any pair with a floe already taken:
    each floe in at most one pair.  Returns a bool mask over the pairs."""
    used = np.zeros(n_floes, dtype=np.bool_)
    take = np.zeros(pair_i.shape[0], dtype=np.bool_)
    for k in order:
        a = pair_i[k]
        b = pair_j[k]
        if not used[a] and not used[b]:
            used[a] = True
            used[b] = True
            take[k] = True
    return take
