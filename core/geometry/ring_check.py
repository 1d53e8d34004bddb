"""Proving polygon rings simple without GEOS, so that only doubtful rings pay for ``is_valid``.

:func:`ring_status` classifies each ring of a flat layout (vertices not
closed) as *proven simple* — no two non-adjacent edges meet, no edge has zero
length, non-zero area — or *doubtful*.  (A zero-length edge, or two
consecutive edges folding back onto each other, need no test of their own:
the edges on either side then meet, or the ring has no area.)  The test is
conservative: an edge pair counts as disjoint only when one segment lies
strictly on one side of the other's line by more than a floating-point error
bound (``TOLERANCE`` times the product of the lengths involved, far above the
round-off of a determinant of exact inputs), so near-touching vertices,
collinear overlaps and real self-intersections are all doubtful and go to
GEOS, whose verdict (and error message) stands.  A ring proven simple is one
GEOS accepts as a polygon shell.

Edges are grouped in runs of ``RUN`` consecutive edges; the runs' boxes are
swept in order of their smallest x, and edges are compared only within pairs
of runs whose boxes overlap (about O(n) work for a floe outline, whose runs
overlap only their neighbours').
"""

from __future__ import annotations

import numba
import numpy as np

SIMPLE_CCW = 0  # proven simple, counter-clockwise
SIMPLE_CW = 1  # proven simple, clockwise (reverse it)
DOUBTFUL = 2  # let GEOS decide

# Relative error bound of an orientation determinant, far above double round-off (~1e-15):
# a vertex within 1e-12 of an edge's length of that edge's line is "touching" (doubtful).
TOLERANCE = 1e-12
RUN = 8  # edges per box of the sweep


@numba.njit(cache=True, error_model="numpy")
def ring_status(px, py, offsets):
    """Per ring ``k`` (vertices ``offsets[k]:offsets[k+1]`` of ``px, py``, m, not closed):
    ``SIMPLE_CCW``, ``SIMPLE_CW`` or ``DOUBTFUL`` (see the module docstring)."""
    n_rings = offsets.shape[0] - 1
    status = np.empty(n_rings, np.int8)
    for k in range(n_rings):
        status[k] = _one_ring(px, py, offsets[k], offsets[k + 1])
    return status


@numba.njit(cache=True, error_model="numpy")
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@numba.njit(cache=True, error_model="numpy")
def _clearly_one_side(ax, ay, bx, by, cx, cy, dx, dy):
    """Whether ``c`` and ``d`` lie strictly on one side of line ``ab``, beyond the error bound."""
    length = abs(bx - ax) + abs(by - ay)
    o1 = _orient(ax, ay, bx, by, cx, cy)
    o2 = _orient(ax, ay, bx, by, dx, dy)
    t1 = TOLERANCE * length * (abs(cx - ax) + abs(cy - ay))
    t2 = TOLERANCE * length * (abs(dx - ax) + abs(dy - ay))
    return (o1 > t1 and o2 > t2) or (o1 < -t1 and o2 < -t2)


@numba.njit(cache=True, error_model="numpy")
def _one_ring(px, py, start, stop):
    n = stop - start
    if n < 3:
        return DOUBTFUL
    # The predicates use the given coordinates (differences of exact inputs round once, so the
    # bound holds); the area's sign uses coordinates relative to the first vertex (less cancellation).
    x = px[start:stop]
    y = py[start:stop]
    area2 = 0.0
    for a in range(n):
        b = a + 1 if a + 1 < n else 0
        area2 += (x[a] - x[0]) * (y[b] - y[0]) - (x[b] - x[0]) * (y[a] - y[0])
    if not abs(area2) > 0.0:
        return DOUBTFUL
    if n > 3:
        # Boxes of runs of RUN consecutive edges, swept in order of their smallest x; edge pairs
        # are tested only within runs whose boxes overlap.
        n_runs = (n + RUN - 1) // RUN
        box = np.empty((n_runs, 4))
        for r in range(n_runs):
            x0, x1, y0, y1 = np.inf, -np.inf, np.inf, -np.inf
            for a in range(r * RUN, min(n, r * RUN + RUN + 1)):  # the run's vertices and its last edge's end
                v = a if a < n else 0
                x0, x1 = min(x0, x[v]), max(x1, x[v])
                y0, y1 = min(y0, y[v]), max(y1, y[v])
            box[r, 0], box[r, 1], box[r, 2], box[r, 3] = x0, x1, y0, y1
        order = np.argsort(box[:, 0])
        for p in range(n_runs):
            r = order[p]
            for q in range(p, n_runs):
                s = order[q]
                if box[s, 0] > box[r, 1]:  # (exact comparisons: boxes apart, segments apart)
                    break
                if box[s, 2] > box[r, 3] or box[s, 3] < box[r, 2]:
                    continue
                if _runs_cross(x, y, n, r, s):
                    return DOUBTFUL
    return SIMPLE_CCW if area2 > 0.0 else SIMPLE_CW


@numba.njit(cache=True, error_model="numpy")
def _runs_cross(x, y, n, r, s):
    """Whether an edge of run ``r`` and a non-adjacent edge of run ``s`` may meet (``r == s``:
    pairs within the run)."""
    for a in range(r * RUN, min(n, r * RUN + RUN)):
        b = a + 1 if a + 1 < n else 0
        xa0, xa1 = min(x[a], x[b]), max(x[a], x[b])
        ya0, ya1 = min(y[a], y[b]), max(y[a], y[b])
        first = a + 1 if r == s else s * RUN
        for c in range(first, min(n, s * RUN + RUN)):
            gap = abs(a - c)
            if gap <= 1 or gap == n - 1:  # the same or adjacent edges (they meet at their vertex)
                continue
            d = c + 1 if c + 1 < n else 0
            if min(x[c], x[d]) > xa1 or max(x[c], x[d]) < xa0 or min(y[c], y[d]) > ya1 or max(y[c], y[d]) < ya0:
                continue
            if not (_clearly_one_side(x[a], y[a], x[b], y[b], x[c], y[c], x[d], y[d])
                    or _clearly_one_side(x[c], y[c], x[d], y[d], x[a], y[a], x[b], y[b])):
                return True
    return False


@numba.njit(cache=True)
def reverse_rings(px, py, offsets, rows):
    """Reverse the rings ``rows`` in place keeping each one's first vertex (GEOS's orientation
    flip of a closed ring, closing vertex dropped): ``v0, v1, …, v_{n-1}`` → ``v0, v_{n-1}, …, v1``."""
    for k in rows:
        lo, hi = offsets[k] + 1, offsets[k + 1] - 1
        while lo < hi:
            px[lo], px[hi] = px[hi], px[lo]
            py[lo], py[hi] = py[hi], py[lo]
            lo += 1
            hi -= 1
