"""Set difference ``a − b`` and union ``a ∪ b`` of pairs of simple polygons by tracing their boundaries.

For ridging (a loser minus the winner's overlap) and welding (the union of
two touching floes): the crossings of the two boundaries
(:func:`floesim.geometry.boundary_trace.find_crossings`, box-culled), sorted along
both rings.  Difference: each unvisited *exit* of a from b starts a ring:
follow a forward (outside b) to the next crossing, an entry, then b
*backward* (inside a) to the previous crossing along b, the next exit, ...
back to the start.  Every ring is one part of the difference,
counter-clockwise (a is, and b's interior is to its right when walked
backward); b's boundary is one closed curve that crosses a's, so the parts
have no holes.  No crossing: a inside b gives no part (all of a is removed).
Union: from an entry of a into b, follow b forward (outside a) to the next
crossing, an exit, then a forward (outside b) to the next entry, ...; one
ring that visits every crossing is the union, any further ring a hole (and so
is a ring that comes out clockwise: the union lies to the left of every
boundary ring traced this way, so the outer one is counter-clockwise and the
holes clockwise).

A result with a hole — a difference with b inside a, a union of several
rings — is flagged (``holed[e]``) and not written: floes carry no holes, so
welding and ridging refuse such events without asking GEOS for the holed
polygon.  Anything else is left to the caller (``ok[e]`` False; it then uses
GEOS): a degenerate pair (as for the overlap tracer: a crossing within 1e-9
of an edge end, nearly parallel touching edges, an odd count or a broken
in/out alternation), disjoint rings (nothing removed), a union without
crossings, a ring of non-positive area, or output that does not fit.  About 1 µs per pair of
6-10-vertex polygons against ~16 µs for GEOS's ``difference``/``union``.
"""

from __future__ import annotations

import numba
import numpy as np

from floesim.geometry.boundary_trace import (CHUNK_EDGES, _point_in_ring, edge_scratch, find_crossings, order_crossings, ring,
                             ring_chunk_boxes, trace_scratch)
from floesim.geometry.convex_clip import TOL_ADJ


@numba.njit(cache=True)
def _ring_area2(x, y, n):
    """Twice the signed area of the ring ``x, y[:n]``."""
    s = 0.0
    for t in range(n):
        t1 = t + 1 if t + 1 < n else 0
        s += x[t] * y[t1] - x[t1] * y[t]
    return s


@numba.njit(cache=True)
def _leg_forward(x, y, n, ring, cur, nxt, ix_f, ix_i, out_x, out_y, v):
    """Crossing ``cur``, then ring ``ring`` (0: a, 1: b; ``x, y[:n]``) forward up to crossing ``nxt``
    (exclusive), into ``out`` from ``v``; returns the next free slot."""
    out_x[v] = ix_f[cur, 2]
    out_y[v] = ix_f[cur, 3]
    v += 1
    e = ix_i[cur, ring]
    if not (ix_i[nxt, ring] == e and ix_f[nxt, ring] > ix_f[cur, ring]):
        while True:
            e = e + 1 if e + 1 < n else 0
            out_x[v] = x[e]
            out_y[v] = y[e]
            v += 1
            if e == ix_i[nxt, ring]:
                break
    return v


@numba.njit(cache=True)
def _leg_backward(x, y, n, cur, prv, ix_f, ix_i, out_x, out_y, v):
    """Crossing ``cur``, then ring b (``x, y[:n]``) backward down to crossing ``prv`` (exclusive)."""
    out_x[v] = ix_f[cur, 2]
    out_y[v] = ix_f[cur, 3]
    v += 1
    e = ix_i[cur, 1]
    last = ix_i[prv, 1] + 1 if ix_i[prv, 1] + 1 < n else 0
    if not (ix_i[prv, 1] == e and ix_f[prv, 1] < ix_f[cur, 1]):
        while True:
            out_x[v] = x[e]
            out_y[v] = y[e]
            v += 1
            if e == last:
                break
            e = e - 1 if e > 0 else n - 1
    return v


@numba.njit(cache=True)
def _trace_one(ax, ay, ni, bx, by, nj, tol, cba, cbb, escr, scr, ox, oy, out_x, out_y, start, ring_off, n_rings,
               ring_event, event, union):
    """Rings of ``a − b`` (or ``a ∪ b`` if ``union``; a, b relative to ``(ox, oy)``) from vertex
    ``start`` and ring ``n_rings`` on.

    Returns ``(status, vertices used, rings written)``: status 1 traced, 2 the result has a hole
    (a union of several rings; a difference with b inside a: nothing written), 0 left to the
    caller, -2 scratch too small."""
    ix_f, ix_i, ord_a, ord_b, pos_a, pos_b, vis, _rg, _rc, _cx, _cy = scr
    ring_chunk_boxes(ax, ay, 0, ni, cba, 0)
    ring_chunk_boxes(bx, by, 0, nj, cbb, 0)
    ra = ring(0, ni, 0, 0.0, 0.0, 0.0, 0.0)
    rb = ring(0, nj, 0, 0.0, 0.0, 0.0, 0.0)
    ebb, near_b, nbc, nbb, lst = escr
    k = find_crossings(ax, ay, cba, ra, bx, by, cbb, rb, tol, ebb, near_b, nbc, nbb, lst, ix_f, ix_i)
    if k == -2:
        return -2, 0, 0
    if k < 0:
        return 0, 0, 0
    if k == 0:
        if not union:
            if _point_in_ring(ax[0], ay[0], bx, by, cbb, rb, tol):
                return 1, 0, 0  # a inside b: no part left
            if _point_in_ring(bx[0], by[0], ax, ay, cba, ra, tol):
                return 2, 0, 0  # b inside a: a hole
        return 0, 0, 0  # disjoint, or a union without crossings
    if not order_crossings(ix_f, ix_i, k, ord_a, ord_b, pos_a, pos_b, vis):
        return 0, 0, 0
    cap_v = out_x.shape[0]
    cap_r = ring_event.shape[0]
    # difference: from an exit of a from b, a forward then b backward; union: from an entry, b then a forward
    first = 1 if union else 0
    v = start
    r = n_rings
    for q0 in range(k):
        s0 = ord_a[q0]
        if ix_i[s0, 2] != first or vis[s0]:
            continue
        if union and r > n_rings:
            return 2, 0, 0  # a union of several rings has a hole
        if r >= cap_r:
            return 0, 0, 0
        ring_start = v
        cur = s0
        steps = 0
        while True:
            vis[cur] = True
            if v + ni + nj + 4 > cap_v:
                return 0, 0, 0
            if union:
                nxt = ord_b[pos_b[cur] + 1 if pos_b[cur] + 1 < k else 0]
                if vis[nxt] or ix_i[nxt, 2] != 0:
                    return 0, 0, 0
                v = _leg_forward(bx, by, nj, 1, cur, nxt, ix_f, ix_i, out_x, out_y, v)
                vis[nxt] = True
                after = ord_a[pos_a[nxt] + 1 if pos_a[nxt] + 1 < k else 0]
                if ix_i[after, 2] != 1:
                    return 0, 0, 0
                v = _leg_forward(ax, ay, ni, 0, nxt, after, ix_f, ix_i, out_x, out_y, v)
            else:
                nxt = ord_a[pos_a[cur] + 1 if pos_a[cur] + 1 < k else 0]
                if vis[nxt] or ix_i[nxt, 2] != 1:
                    return 0, 0, 0
                v = _leg_forward(ax, ay, ni, 0, cur, nxt, ix_f, ix_i, out_x, out_y, v)
                vis[nxt] = True
                after = ord_b[pos_b[nxt] - 1 if pos_b[nxt] > 0 else k - 1]
                if ix_i[after, 2] != 0:
                    return 0, 0, 0
                v = _leg_backward(bx, by, nj, nxt, after, ix_f, ix_i, out_x, out_y, v)
            cur = after
            if cur == s0:
                break
            steps += 1
            if vis[cur] or steps > k:
                return 0, 0, 0
        area2 = _ring_area2(out_x[ring_start:v], out_y[ring_start:v], v - ring_start)
        if union and area2 < 0.0:
            return 2, 0, 0  # a union's boundary ring traced clockwise is a hole (the union lies to its left)
        if not area2 > 0.0:
            return 0, 0, 0
        ring_off[r + 1] = v
        ring_event[r] = event
        r += 1
    if union:
        for q in range(k):
            if not vis[q]:
                return 2, 0, 0  # crossings left over: more rings (holes)
    for t in range(start, v):
        out_x[t] += ox
        out_y[t] += oy
    return 1, v - start, r - n_rings


@numba.njit(cache=True)
def overlay_rings(ax, ay, aoff, bx, by, boff, out_x, out_y, ring_off, ring_event, ok, holed, union):
    """Parts of ``a_e − b_e`` (``union``: the single ring of ``a_e ∪ b_e``) for every pair ``e``
    (world-frame rings ``a_e``, ``b_e``: CCW, not closed, flat with offsets ``aoff``, ``boff``).

    Writes the parts' rings into ``out_x, out_y`` (ring ``r`` is
    ``ring_off[r]:ring_off[r + 1]``, of pair ``ring_event[r]``), ``ok[e]``
    (False: left to the caller, see the module docstring) and ``holed[e]``
    (the result is known to have a hole: a union of several rings, or a
    difference with b inside a; ``ok[e]`` is False, no ring written).  Returns
    the number of rings.
    """
    m = aoff.shape[0] - 1
    maxv = 3
    for e in range(m):
        maxv = max(maxv, aoff[e + 1] - aoff[e], boff[e + 1] - boff[e])
    gax = np.empty(maxv)
    gay = np.empty(maxv)
    gbx = np.empty(maxv)
    gby = np.empty(maxv)
    escr = edge_scratch(maxv)
    cba = np.empty(((maxv + CHUNK_EDGES - 1) // CHUNK_EDGES, 4))
    cbb = np.empty_like(cba)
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
        holed[e] = False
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
            status, used, rings = _trace_one(gax, gay, ni, gbx, gby, nj, tol, cba, cbb, escr, scr, ox, oy, out_x,
                                             out_y, v, ring_off, r, ring_event, e, union)
            if status != -2:
                break
            scr = trace_scratch(2 * scr[0].shape[0])
        if status == 1:
            ok[e] = True
            v += used
            r += rings
        holed[e] = status == 2
    return r
