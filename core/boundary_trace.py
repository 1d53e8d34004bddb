"""Overlap regions of a generic pair of rings by tracing their boundaries (Greiner-Hormann style).

For a pair with a concave polygon, in general position (the usual case): all
edge-edge crossings (bounding-box culled) with their parameters along both
rings; sort along each ring; entries of a into b and exits alternate along
both rings; each unvisited entry starts a region ring: follow a to the next
crossing, then b to the next, ... back to the start (the intersection of two
simple polygons has no holes, so every traced ring is one region).  Both
legs are the same walk (:func:`_walk_leg`) with the roles of the rings
swapped.  Only edges reaching into the other ring's bounding box are
tested against each other (the same crossings in the same order: results
are unchanged), so a pair costs what the edges near the contact cost, not
``ni x nj``.  The visited crossings are the region's crossing points; area,
moments and normal sums are accumulated along the way.  No crossing: one
ring inside the other (point-in-polygon) or disjoint.

The tracer gives up (returns -1, the caller then uses convex pieces) on
anything degenerate: a crossing within 1e-9 (relative) of an edge end,
nearly parallel edges (|sin| < 1e-6) that are not clearly apart, an odd
number of crossings, or in/out not alternating.  0.43-0.56 M pairs/s on
random star-shaped 10-20-vertex pairs vs ~30 k pairs/s for batched shapely.
"""

from __future__ import annotations

import numba
import numpy as np

from .region_assembly import write_region

_GH_EPS_T = 1e-9  # boundary tracing: intersection this close to an edge end -> degenerate
_GH_EPS_PAR = 1e-6  # boundary tracing: |sin| of edge angle below -> parallel, check separation


@numba.njit(cache=True, error_model="numpy")
def _acc_point(acc, x, y, kind):
    """Append point (x, y) to the ring accumulated in acc (see _trace_regions);
    the segment from the previous point lies on polygon i (kind 1) or j (2)."""
    xp = acc[8]
    yp = acc[9]
    cr = xp * y - x * yp
    acc[0] += cr
    acc[1] += (xp + x) * cr
    acc[2] += (yp + y) * cr
    dx = x - xp
    dy = y - yp
    acc[3] += abs(dx) + abs(dy)
    if kind == 1:
        acc[4] += dy
        acc[5] -= dx
    else:
        acc[6] += dy
        acc[7] -= dx
    acc[8] = x
    acc[9] = y


@numba.njit(cache=True, error_model="numpy")
def _point_in_ring(x, y, rx, ry, n):
    inside = False
    for e in range(n):
        e1 = e + 1
        if e1 == n:
            e1 = 0
        y0 = ry[e]
        y1 = ry[e1]
        if (y0 > y) != (y1 > y):
            xi = rx[e] + (y - y0) * (rx[e1] - rx[e]) / (y1 - y0)
            if x < xi:
                inside = not inside
    return inside


@numba.njit(cache=True, error_model="numpy")
def _ring_box(x, y, n, pad):
    """Bounding box ``(x0, y0, x1, y1)`` of the first ``n`` points, grown by ``pad``."""
    x0 = np.inf
    y0 = np.inf
    x1 = -np.inf
    y1 = -np.inf
    for t in range(n):
        x0 = min(x0, x[t])
        y0 = min(y0, y[t])
        x1 = max(x1, x[t])
        y1 = max(y1, y[t])
    return x0 - pad, y0 - pad, x1 + pad, y1 + pad


@numba.njit(cache=True, error_model="numpy")
def find_crossings(ax, ay, ni, bx, by, nj, tol_len, ebb, near_b, ix_f, ix_i):
    """Crossings of the boundaries of rings a (ni) and b (nj): ``ix_f[q] = (position along a,
    position along b, x, y)``, ``ix_i[q] = (edge of a, edge of b, 1 if a enters b here)``.

    Returns their number, -1 if anything is degenerate (see :func:`trace_regions`), -2 if the
    scratch is too small.  Only edges reaching into the other ring's bounding box (grown by
    ``tol_len``) are tested against each other (``near_b``: scratch for the indices of b's), in
    ring order: the same crossings, found in the same order, as testing all ``ni x nj`` edge
    pairs, at a cost that grows with the edges near the contact rather than with the rings'
    sizes (a welded floe of hundreds of vertices touching a small one).
    """
    cap = ix_f.shape[0]
    ba_x0, ba_y0, ba_x1, ba_y1 = _ring_box(ax, ay, ni, tol_len)
    bb_x0, bb_y0, bb_x1, bb_y1 = _ring_box(bx, by, nj, tol_len)
    n_near = 0
    for e in range(nj):
        e1 = e + 1
        if e1 == nj:
            e1 = 0
        ebb[e, 0] = min(bx[e], bx[e1]) - tol_len
        ebb[e, 1] = min(by[e], by[e1]) - tol_len
        ebb[e, 2] = max(bx[e], bx[e1]) + tol_len
        ebb[e, 3] = max(by[e], by[e1]) + tol_len
        if not (ebb[e, 0] > ba_x1 or ebb[e, 2] < ba_x0 or ebb[e, 1] > ba_y1 or ebb[e, 3] < ba_y0):
            near_b[n_near] = e
            n_near += 1
    eps = _GH_EPS_T
    k = 0
    for a in range(ni):
        a1 = a + 1
        if a1 == ni:
            a1 = 0
        x0 = ax[a]
        y0 = ay[a]
        rx = ax[a1] - x0
        ry = ay[a1] - y0
        xa0 = min(x0, ax[a1])
        xa1 = max(x0, ax[a1])
        ya0 = min(y0, ay[a1])
        ya1 = max(y0, ay[a1])
        # Every edge box of b lies in b's grown box: an edge of a outside it meets none.
        if xa0 > bb_x1 or xa1 < bb_x0 or ya0 > bb_y1 or ya1 < bb_y0:
            continue
        rl = abs(rx) + abs(ry)
        for q in range(n_near):
            b = near_b[q]
            if ebb[b, 0] > xa1 or ebb[b, 2] < xa0 or ebb[b, 1] > ya1 or ebb[b, 3] < ya0:
                continue
            b1 = b + 1
            if b1 == nj:
                b1 = 0
            sx = bx[b1] - bx[b]
            sy = by[b1] - by[b]
            qx = bx[b] - x0
            qy = by[b] - y0
            den = rx * sy - ry * sx
            if abs(den) <= _GH_EPS_PAR * rl * (abs(sx) + abs(sy)):
                # (nearly) parallel: fine only if clearly apart
                d0 = rx * qy - ry * qx
                d1 = rx * (by[b1] - y0) - ry * (bx[b1] - x0)
                thr = tol_len * rl
                if (d0 > thr and d1 > thr) or (d0 < -thr and d1 < -thr):
                    continue
                return -1
            t = (qx * sy - qy * sx) / den
            u = (qx * ry - qy * rx) / den
            if t < -eps or t > 1.0 + eps or u < -eps or u > 1.0 + eps:
                continue
            if t < eps or t > 1.0 - eps or u < eps or u > 1.0 - eps:
                return -1
            if k >= cap:
                return -2
            ix_f[k, 0] = a + t  # position along ring a
            ix_f[k, 1] = b + u  # position along ring b
            ix_f[k, 2] = x0 + t * rx
            ix_f[k, 3] = y0 + t * ry
            ix_i[k, 0] = a
            ix_i[k, 1] = b
            ix_i[k, 2] = 1 if den < 0.0 else 0  # ring a enters ring b here
            k += 1
    return k


@numba.njit(cache=True, error_model="numpy")
def trace_regions(ax, ay, ni, bx, by, nj, tol_len, ebb, near_b, ix_f, ix_i, ordA, ordB, posA, posB, vis, rg, rc,
                  cpx, cpy):
    """Overlap regions of rings a (ni) and b (nj) by tracing their boundaries.

    For generic configurations only: returns -1 as soon as anything is
    degenerate (an intersection within _GH_EPS_T of an edge end, nearly
    parallel edges that are not clearly apart, inconsistent in/out order),
    and the caller then uses the convex-piece path.  Returns -2 if the
    scratch arrays are too small (caller grows them and retries), else the
    number of regions R: ``rg[r] = (2 area, 6 Sx, 6 Sy, L1 perimeter, enx,
    eny, ejx, ejy, ., ., ox, oy)`` (moments about the ring origin (ox, oy))
    and crossing points ``cpx, cpy[rc[r, 0]:rc[r, 1]]``.

    Crossings: :func:`find_crossings`.
    """
    rcap = rg.shape[0]
    k = find_crossings(ax, ay, ni, bx, by, nj, tol_len, ebb, near_b, ix_f, ix_i)
    if k < 0:
        return k
    if k == 0:
        # no boundary contact: one inside the other, or disjoint
        if _point_in_ring(ax[0], ay[0], bx, by, nj):
            src = 0
        elif _point_in_ring(bx[0], by[0], ax, ay, ni):
            src = 1
        else:
            return 0
        for f in range(12):
            rg[0, f] = 0.0
        if src == 0:
            rg[0, 10] = ax[0]
            rg[0, 11] = ay[0]
            rg[0, 8] = 0.0
            rg[0, 9] = 0.0
            for t in range(1, ni + 1):
                tt = t if t < ni else 0
                _acc_point(rg[0], ax[tt] - ax[0], ay[tt] - ay[0], 1)
        else:
            rg[0, 10] = bx[0]
            rg[0, 11] = by[0]
            for t in range(1, nj + 1):
                tt = t if t < nj else 0
                _acc_point(rg[0], bx[tt] - bx[0], by[tt] - by[0], 2)
        rc[0, 0] = 0
        rc[0, 1] = 0
        return 1
    if not order_crossings(ix_f, ix_i, k, ordA, ordB, posA, posB, vis):
        return -1
    # trace: from an entry of a into b, follow a to the next intersection (an
    # exit), then b to the next intersection (an entry), ... back to the start
    nring = 0
    ncp = 0
    for q0 in range(k):
        s0 = ordA[q0]
        if ix_i[s0, 2] == 0 or vis[s0]:
            continue
        if nring >= rcap:
            return -2
        acc = rg[nring]
        for f in range(12):
            acc[f] = 0.0
        xr = ix_f[s0, 2]
        yr = ix_f[s0, 3]
        acc[10] = xr
        acc[11] = yr
        rc[nring, 0] = ncp
        cur = s0
        steps = 0
        while True:
            vis[cur] = True
            cpx[ncp] = ix_f[cur, 2]
            cpy[ncp] = ix_f[cur, 3]
            ncp += 1
            nx = _walk_leg(acc, cur, 0, ax, ay, ni, ordA, posA, k, ix_f, ix_i, xr, yr)  # along a, inside b
            if vis[nx] or ix_i[nx, 2] != 0:
                return -1
            vis[nx] = True
            cpx[ncp] = ix_f[nx, 2]
            cpy[ncp] = ix_f[nx, 3]
            ncp += 1
            cur = _walk_leg(acc, nx, 1, bx, by, nj, ordB, posB, k, ix_f, ix_i, xr, yr)  # along b, inside a
            if cur == s0:
                break
            steps += 1
            if vis[cur] or ix_i[cur, 2] == 0 or steps > k:
                return -1
        rc[nring, 1] = ncp
        nring += 1
    return nring


@numba.njit(cache=True, error_model="numpy")
def order_crossings(ix_f, ix_i, k, ordA, ordB, posA, posB, vis):
    """The ``k`` crossings in order along each ring (``ordA``, ``ordB``; ``posA``, ``posB`` their
    ranks), none visited yet.  False unless entries and exits alternate along both rings (an
    odd count or a broken alternation is degenerate)."""
    if k & 1:
        return False
    _sort_along(ordA, ix_f, 0, k)
    _sort_along(ordB, ix_f, 1, k)
    for q in range(k):
        q1 = q + 1 if q + 1 < k else 0
        if ix_i[ordA[q], 2] == ix_i[ordA[q1], 2] or ix_i[ordB[q], 2] == ix_i[ordB[q1], 2]:
            return False
        posA[ordA[q]] = q
        posB[ordB[q]] = q
        vis[q] = False
    return True


@numba.njit(cache=True, error_model="numpy")
def _sort_along(order, ix_f, ring, k):
    """``order[:k]``: the crossings sorted by their position along ring ``ring`` (0: a, 1: b).
    Insertion sort: k is small."""
    for q in range(k):
        order[q] = q
    for q in range(1, k):
        v = order[q]
        key = ix_f[v, ring]
        r = q - 1
        while r >= 0 and ix_f[order[r], ring] > key:
            order[r + 1] = order[r]
            r -= 1
        order[r + 1] = v


@numba.njit(cache=True, error_model="numpy")
def _walk_leg(acc, cur, ring, rx, ry, n, order, pos, k, ix_f, ix_i, xr, yr):
    """One leg of a region ring: from crossing ``cur`` along ring ``ring`` (0: a, 1: b; its ``n``
    vertices ``rx, ry``) to the next crossing in that ring's ``order``.  The leg's vertices go into
    ``acc`` (relative to ``xr, yr``) as lying on that ring; returns the crossing reached."""
    nxt = order[pos[cur] + 1 if pos[cur] + 1 < k else 0]
    e = ix_i[cur, ring]
    if not (ix_i[nxt, ring] == e and ix_f[nxt, ring] > ix_f[cur, ring]):
        while True:
            e = e + 1 if e + 1 < n else 0
            _acc_point(acc, rx[e] - xr, ry[e] - yr, ring + 1)
            if e == ix_i[nxt, ring]:
                break
    _acc_point(acc, ix_f[nxt, 2] - xr, ix_f[nxt, 3] - yr, ring + 1)
    return nxt


@numba.njit(cache=True, error_model="numpy")
def trace_scratch(icap):
    """Scratch of :func:`trace_regions` for up to ``icap`` crossings (and regions)."""
    return (np.empty((icap, 4)), np.empty((icap, 3), dtype=np.int64), np.empty(icap, dtype=np.int64),
            np.empty(icap, dtype=np.int64), np.empty(icap, dtype=np.int64), np.empty(icap, dtype=np.int64),
            np.empty(icap, dtype=np.bool_), np.empty((icap, 12)), np.empty((icap, 2), dtype=np.int64),
            np.empty(icap), np.empty(icap))


@numba.njit(cache=True, error_model="numpy")
def write_traced(rg, rc, cpx, cpy, nring, tol_in, min_area, p, ox, oy, outf, outi, out_n):
    """Rows of the traced regions that are neither slivers nor below ``min_area``, from row
    ``out_n`` on; returns how many, or -1 (nothing written) if they do not fit."""
    nkeep = 0
    for r in range(nring):
        area = 0.5 * rg[r, 0]
        if area > 0.5 * tol_in * rg[r, 3] and area > min_area:
            nkeep += 1
    if out_n + nkeep > outf.shape[0]:
        return -1
    row = out_n
    for r in range(nring):
        area = 0.5 * rg[r, 0]
        if not (area > 0.5 * tol_in * rg[r, 3] and area > min_area):
            continue
        mx = area * rg[r, 10] + rg[r, 1] / 6.0
        my = area * rg[r, 11] + rg[r, 2] / 6.0
        c0 = rc[r, 0]
        c1 = rc[r, 1]
        write_region(outf, outi, row, p, area, mx, my, ox, oy, cpx[c0:c1], cpy[c0:c1], c1 - c0,
                     rg[r, 4], rg[r, 5], rg[r, 6], rg[r, 7])
        row += 1
    return nkeep
