"""Set difference ``a − b`` of pairs of simple polygons by tracing their boundaries.

For ridging (a loser minus the winner's overlap) on the floes of a step: the
crossings of the two boundaries (:func:`floesim.boundary_trace.find_crossings`,
box-culled), sorted along both rings; each unvisited *exit* of a from b
starts a ring of the difference: follow a forward (outside b) to the next
crossing, an entry, then b *backward* (inside a) to the previous crossing
along b, the next exit, ... back to the start.  Every ring is one part of
the difference, counter-clockwise (a is, and b's interior is to its right
when walked backward); b's boundary is one closed curve that crosses a's, so
the parts have no holes.  No crossing: a inside b gives no part (all of a is
removed).

Anything else is left to the caller (``ok[e]`` False; it then uses GEOS): a
degenerate pair (as for the overlap tracer: a crossing within 1e-9 of an
edge end, nearly parallel touching edges, an odd count or a broken in/out
alternation), b inside a (the difference would have a hole), disjoint rings
(nothing removed), a ring of non-positive area, or output that does not fit.
About 1 µs per pair of 6-10-vertex polygons against ~16 µs for GEOS's
``difference``.
"""

from __future__ import annotations

import numba
import numpy as np

from .boundary_trace import _point_in_ring, find_crossings, order_crossings, trace_scratch
from .convex_clip import TOL_ADJ


@numba.njit(cache=True)
def _ring_area2(x, y, n):
    """Twice the signed area of the ring ``x, y[:n]``."""
    s = 0.0
    for t in range(n):
        t1 = t + 1 if t + 1 < n else 0
        s += x[t] * y[t1] - x[t1] * y[t]
    return s


@numba.njit(cache=True)
def _trace_one(ax, ay, ni, bx, by, nj, tol, ebb, near_b, scr, ox, oy, out_x, out_y, start, ring_off, n_rings,
               ring_event, event):
    """Rings of ``a − b`` (a, b relative to ``(ox, oy)``) from vertex ``start`` and ring ``n_rings`` on.

    Returns ``(status, vertices used, rings written)``: status 1 traced, 0 left to the caller,
    -2 scratch too small."""
    ix_f, ix_i, ord_a, ord_b, pos_a, pos_b, vis, _rg, _rc, _cx, _cy = scr
    k = find_crossings(ax, ay, ni, bx, by, nj, tol, ebb, near_b, ix_f, ix_i)
    if k == -2:
        return -2, 0, 0
    if k < 0:
        return 0, 0, 0
    if k == 0:
        if _point_in_ring(ax[0], ay[0], bx, by, nj):
            return 1, 0, 0  # a inside b: no part left
        return 0, 0, 0  # b inside a (a hole) or disjoint
    if not order_crossings(ix_f, ix_i, k, ord_a, ord_b, pos_a, pos_b, vis):
        return 0, 0, 0
    cap_v = out_x.shape[0]
    cap_r = ring_event.shape[0]
    v = start
    r = n_rings
    for q0 in range(k):
        s0 = ord_a[q0]
        if ix_i[s0, 2] != 0 or vis[s0]:
            continue
        if r >= cap_r:
            return 0, 0, 0
        ring_start = v
        cur = s0
        steps = 0
        while True:
            # crossing cur (an exit of a from b), then a forward to the next crossing along a
            vis[cur] = True
            nxt = ord_a[pos_a[cur] + 1 if pos_a[cur] + 1 < k else 0]
            if vis[nxt] or ix_i[nxt, 2] != 1:
                return 0, 0, 0
            if v + ni + 2 > cap_v:
                return 0, 0, 0
            out_x[v] = ix_f[cur, 2]
            out_y[v] = ix_f[cur, 3]
            v += 1
            e = ix_i[cur, 0]
            if not (ix_i[nxt, 0] == e and ix_f[nxt, 0] > ix_f[cur, 0]):
                while True:
                    e = e + 1 if e + 1 < ni else 0
                    out_x[v] = ax[e]
                    out_y[v] = ay[e]
                    v += 1
                    if e == ix_i[nxt, 0]:
                        break
            # crossing nxt (an entry), then b backward to the previous crossing along b
            vis[nxt] = True
            prv = ord_b[pos_b[nxt] - 1 if pos_b[nxt] > 0 else k - 1]
            if ix_i[prv, 2] != 0:
                return 0, 0, 0
            if v + nj + 2 > cap_v:
                return 0, 0, 0
            out_x[v] = ix_f[nxt, 2]
            out_y[v] = ix_f[nxt, 3]
            v += 1
            e = ix_i[nxt, 1]
            last = ix_i[prv, 1] + 1 if ix_i[prv, 1] + 1 < nj else 0
            if not (ix_i[prv, 1] == e and ix_f[prv, 1] < ix_f[nxt, 1]):
                while True:
                    out_x[v] = bx[e]
                    out_y[v] = by[e]
                    v += 1
                    if e == last:
                        break
                    e = e - 1 if e > 0 else nj - 1
            cur = prv
            if cur == s0:
                break
            steps += 1
            if vis[cur] or steps > k:
                return 0, 0, 0
        if not _ring_area2(out_x[ring_start:v], out_y[ring_start:v], v - ring_start) > 0.0:
            return 0, 0, 0
        ring_off[r + 1] = v
        ring_event[r] = event
        r += 1
    for t in range(start, v):
        out_x[t] += ox
        out_y[t] += oy
    return 1, v - start, r - n_rings


@numba.njit(cache=True)
def difference_rings(ax, ay, aoff, bx, by, boff, out_x, out_y, ring_off, ring_event, ok):
    """Parts of ``a_e − b_e`` for every pair ``e`` (world-frame rings ``a_e``, ``b_e``: CCW, not
    closed, flat with offsets ``aoff``, ``boff``).

    Writes the parts' rings into ``out_x, out_y`` (ring ``r`` is
    ``ring_off[r]:ring_off[r + 1]``, of pair ``ring_event[r]``) and ``ok[e]``
    (False: left to the caller, see the module docstring).  Returns the
    number of rings.
    """
    m = aoff.shape[0] - 1
    maxv = 3
    for e in range(m):
        maxv = max(maxv, aoff[e + 1] - aoff[e], boff[e + 1] - boff[e])
    gax = np.empty(maxv)
    gay = np.empty(maxv)
    gbx = np.empty(maxv)
    gby = np.empty(maxv)
    ebb = np.empty((maxv, 4))
    near_b = np.empty(maxv, dtype=np.int64)
    scr = trace_scratch(64)
    ring_off[0] = 0
    v = 0
    r = 0
    for e in range(m):
        sa = aoff[e]
        ni = aoff[e + 1] - sa
        sb = boff[e]
        nj = boff[e + 1] - sb
        ok[e] = False
        if ni < 3 or nj < 3:
            continue
        ox = ax[sa]
        oy = ay[sa]
        x0 = np.inf
        y0 = np.inf
        x1 = -np.inf
        y1 = -np.inf
        for t in range(ni):
            gax[t] = ax[sa + t] - ox
            gay[t] = ay[sa + t] - oy
        for t in range(nj):
            gbx[t] = bx[sb + t] - ox
            gby[t] = by[sb + t] - oy
        for t in range(ni):
            x0 = min(x0, gax[t])
            x1 = max(x1, gax[t])
            y0 = min(y0, gay[t])
            y1 = max(y1, gay[t])
        for t in range(nj):
            x0 = min(x0, gbx[t])
            x1 = max(x1, gbx[t])
            y0 = min(y0, gby[t])
            y1 = max(y1, gby[t])
        # the overlap tracer's tolerance, relative to the pair's extent and position
        tol = TOL_ADJ * (max(x1 - x0, y1 - y0) + max(abs(ox), abs(oy)))
        while True:
            status, used, rings = _trace_one(gax, gay, ni, gbx, gby, nj, tol, ebb, near_b, scr, ox, oy, out_x, out_y,
                                             v, ring_off, r, ring_event, e)
            if status != -2:
                break
            scr = trace_scratch(2 * scr[0].shape[0])
        if status == 1:
            ok[e] = True
            v += used
            r += rings
    return r
