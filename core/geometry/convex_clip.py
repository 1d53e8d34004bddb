"""Flagged Sutherland-Hodgman clipping of a ring by a convex ring.

The narrow phase (:mod:`floesim.geometry.overlap`) clips floe i (or a convex piece of
it) by the half-planes of floe j (or a piece of j).  Every output edge
carries two flag bits: bit 0 "lies on polygon i's boundary", bit 1 "lies on
polygon j's boundary"; edges on piece diagonals carry neither.  From the
flags come, in the same pass, the region's crossing points (flag changes
along the ring, :func:`walk_crossings`) and its boundary-normal sums
(:func:`edge_sums`).  Clip edges whose half-plane contains the running
bounding box are skipped; when a clip line cuts the (convex) ring in two
places the kept run is copied without per-vertex branching.  Measured
~0.9 M convex pairs/s on one core (a textbook area-only loop: ~1.7 M/s; the
rest is flags, crossing points, normals and tolerances).

Tolerances are relative to the pair scale ``S`` (see :mod:`floesim.geometry.overlap`).
"""

from __future__ import annotations

import numba
import numpy as np


# Relative tolerances (multiplied by the pair scale S).
TOL_IN = 4e-15  # closed half-plane test slack; sliver (mean width) threshold
TOL_FLAG = 4e-14  # "edge lies on the other polygon's boundary line"
TOL_ADJ = 1e-12  # shared-diagonal test, zero-length edges, point matching


@numba.njit(cache=True, error_model="numpy")
def boxes_apart(box_a, a, box_b, b, sx, sy):
    """Whether bounding box ``a`` of ``box_a`` and box ``b`` of ``box_b`` shifted by
    ``(sx, sy)`` are disjoint (rows are ``x0, y0, x1, y1``, m)."""
    return (box_a[a, 2] < box_b[b, 0] + sx or box_b[b, 2] + sx < box_a[a, 0]
            or box_a[a, 3] < box_b[b, 1] + sy or box_b[b, 3] + sy < box_a[a, 1])


@numba.njit(cache=True, error_model="numpy")
def clip(W, K, n, cx, cy, ck, m, dbuf, tol_in, tol_flag):
    """Clip the ring in buffer 0 by the convex CCW ring (cx, cy, ck)[:m].

    Buffers: ``W[2 b], W[2 b + 1]`` are x, y and ``K[b]`` the edge flags of
    buffer b (0 or 1); the subject is ``W[0:2, :n], K[0, :n]``.  Flags are
    bits of the edge starting at a vertex (bit 0: on polygon i's boundary,
    bit 1: on polygon j's boundary).  A kept subject edge whose both ends
    lie within ``tol_flag`` of a clip edge's line gets that clip edge's flag
    too (the clip ring must be strictly convex where its edges carry
    different flags, so that the line meets the ring only in that edge).
    Returns (n_out, b_out): the result is in buffer b_out.  Both buffers are
    overwritten.  (Two fixed buffers indexed by parity instead of swapping
    array variables: no reference counting in the loop.)
    """
    cap = W.shape[1]
    src = 0
    # bounding box of the running subject: lets whole clip edges be skipped
    xmin = W[0, 0]
    xmax = W[0, 0]
    ymin = W[1, 0]
    ymax = W[1, 0]
    for k in range(1, n):
        x = W[0, k]
        y = W[1, k]
        if x < xmin:
            xmin = x
        elif x > xmax:
            xmax = x
        if y < ymin:
            ymin = y
        elif y > ymax:
            ymax = y
    for c in range(m):
        c1 = c + 1
        if c1 == m:
            c1 = 0
        c0x = cx[c]
        c0y = cy[c]
        ex = cx[c1] - c0x
        ey = cy[c1] - c0y
        elen = abs(ex) + abs(ey)  # L1 length: tolerances are only fuzzy bounds
        if elen == 0.0:
            continue
        thr_in = tol_in * elen  # the signed distances below are scaled by |e|
        thr_fl = tol_flag * elen
        # min over the subject's bbox of the (scaled) signed distance
        dmin = ex * ((ymin if ex >= 0.0 else ymax) - c0y) - ey * ((xmax if ey >= 0.0 else xmin) - c0x)
        if dmin > thr_fl:
            continue  # subject strictly inside this half-plane, nothing to flag
        fb = ck[c]
        rx = 2 * src
        ry = rx + 1
        dst = 1 - src
        tx = 2 * dst
        ty = tx + 1
        n_in = 0
        n_tr = 0  # number of inside/outside transitions around the ring
        entry = 0
        prev_in = (ex * (W[ry, n - 1] - c0y) - ey * (W[rx, n - 1] - c0x)) >= -thr_in
        for k in range(n):
            d = ex * (W[ry, k] - c0y) - ey * (W[rx, k] - c0x)
            dbuf[k] = d
            cur_in = d >= -thr_in
            # branch-free bookkeeping (the in/out pattern is unpredictable)
            n_in += cur_in
            n_tr += cur_in != prev_in
            entry = k if (cur_in and not prev_in) else entry
            prev_in = cur_in
        if n_in == 0:
            return 0, src
        if n_in == n:
            if fb != 0:
                for k in range(n):
                    k1 = k + 1
                    if k1 == n:
                        k1 = 0
                    if abs(dbuf[k]) <= thr_fl and abs(dbuf[k1]) <= thr_fl:
                        K[src, k] = K[src, k] | fb
            continue
        if n_tr == 2 and n_in + 2 <= cap:
            # convex case: one contiguous run of inside vertices, starting at
            # `entry`: entry point, the run, exit point (branch-light path)
            kp = entry - 1 if entry > 0 else n - 1
            ds = dbuf[kp]
            de = dbuf[entry]
            t = ds / (ds - de)
            t = min(max(t, 0.0), 1.0)
            x = W[rx, kp] + t * (W[rx, entry] - W[rx, kp])
            y = W[ry, kp] + t * (W[ry, entry] - W[ry, kp])
            W[tx, 0] = x
            W[ty, 0] = y
            K[dst, 0] = K[src, kp]
            xmin = x
            xmax = x
            ymin = y
            ymax = y
            k = entry
            for r in range(n_in):
                k1 = k + 1
                if k1 == n:
                    k1 = 0
                x = W[rx, k]
                y = W[ry, k]
                lab = K[src, k]
                if fb != 0 and r + 1 < n_in and abs(dbuf[k]) <= thr_fl and abs(dbuf[k1]) <= thr_fl:
                    lab = lab | fb
                W[tx, r + 1] = x
                W[ty, r + 1] = y
                K[dst, r + 1] = lab
                xmin = min(xmin, x)
                xmax = max(xmax, x)
                ymin = min(ymin, y)
                ymax = max(ymax, y)
                k = k1
            # k is now the first outside vertex after the run; exit on (kl -> k)
            kl = k - 1 if k > 0 else n - 1
            ds = dbuf[kl]
            de = dbuf[k]
            t = ds / (ds - de)
            t = min(max(t, 0.0), 1.0)
            x = W[rx, kl] + t * (W[rx, k] - W[rx, kl])
            y = W[ry, kl] + t * (W[ry, k] - W[ry, kl])
            W[tx, n_in + 1] = x
            W[ty, n_in + 1] = y
            K[dst, n_in + 1] = fb
            xmin = min(xmin, x)
            xmax = max(xmax, x)
            ymin = min(ymin, y)
            ymax = max(ymax, y)
            n = n_in + 2
            src = dst
            continue
        # general case (rounding made the ring slightly non-convex)
        out = 0
        xmin = np.inf
        xmax = -np.inf
        ymin = np.inf
        ymax = -np.inf
        for k in range(n):
            k1 = k + 1
            if k1 == n:
                k1 = 0
            ds = dbuf[k]
            de = dbuf[k1]
            if ds >= -thr_in:
                if out + 1 >= cap:
                    break  # cannot happen for convex input; guard only
                lab = K[src, k]
                x = W[rx, k]
                y = W[ry, k]
                xmin = min(xmin, x)
                xmax = max(xmax, x)
                ymin = min(ymin, y)
                ymax = max(ymax, y)
                if de >= -thr_in:
                    if fb != 0 and abs(ds) <= thr_fl and abs(de) <= thr_fl:
                        lab = lab | fb
                    W[tx, out] = x
                    W[ty, out] = y
                    K[dst, out] = lab
                    out += 1
                else:
                    t = ds / (ds - de)
                    t = min(max(t, 0.0), 1.0)
                    W[tx, out] = x
                    W[ty, out] = y
                    K[dst, out] = lab
                    out += 1
                    x = x + t * (W[rx, k1] - x)
                    y = y + t * (W[ry, k1] - y)
                    W[tx, out] = x
                    W[ty, out] = y
                    K[dst, out] = fb
                    out += 1
                    xmin = min(xmin, x)
                    xmax = max(xmax, x)
                    ymin = min(ymin, y)
                    ymax = max(ymax, y)
            elif de >= -thr_in:
                if out >= cap:
                    break
                t = ds / (ds - de)
                t = min(max(t, 0.0), 1.0)
                x = W[rx, k] + t * (W[rx, k1] - W[rx, k])
                y = W[ry, k] + t * (W[ry, k1] - W[ry, k])
                W[tx, out] = x
                W[ty, out] = y
                K[dst, out] = K[src, k]
                out += 1
                xmin = min(xmin, x)
                xmax = max(xmax, x)
                ymin = min(ymin, y)
                ymax = max(ymax, y)
        n = out
        src = dst
        if n < 3:
            return 0, src
    return n, src


@numba.njit(cache=True, error_model="numpy")
def clipped_moments(x, y, n):
    """(area, area * cx, area * cy, L1 perimeter) of ring ``(x, y)[:n]``, in the frame of ``x, y``.

    The L1 perimeter feeds the sliver test (mean width 2 area / perimeter).
    The moments are :func:`floesim.geometry.polygons.ring_moments`' (the same operations in
    the same order, so the same numbers) in one pass with the perimeter and
    without its per-vertex modulo (the clipping's hot path)."""
    ox = x[0]
    oy = y[0]
    area = 0.0
    sx = 0.0
    sy = 0.0
    per = 0.0
    xa = x[0]
    ya = y[0]
    x0 = xa - ox
    y0 = ya - oy
    for k in range(n):
        k1 = k + 1
        if k1 == n:
            k1 = 0
        xb = x[k1]
        yb = y[k1]
        x1 = xb - ox
        y1 = yb - oy
        cross = x0 * y1 - x1 * y0
        area += cross
        sx += (x0 + x1) * cross
        sy += (y0 + y1) * cross
        per += abs(xb - xa) + abs(yb - ya)
        xa = xb
        ya = yb
        x0 = x1
        y0 = y1
    area *= 0.5
    sx /= 6.0
    sy /= 6.0
    if area != 0.0:
        return area, area * ox + sx, area * oy + sy, per
    return area, 0.0, 0.0, per


@numba.njit(cache=True, error_model="numpy")
def walk_crossings(x, y, k, n, tol_len, cpx, cpy):
    """Crossing points of one closed ring: vertices where the flag changes.

    Edges with flag 0 (interior diagonals) and edges shorter than tol_len
    (L1) are skipped.  Returns the number of points written to cpx, cpy.
    """
    first = -1
    for e in range(n):
        e1 = e + 1
        if e1 == n:
            e1 = 0
        if k[e] != 0 and abs(x[e1] - x[e]) + abs(y[e1] - y[e]) > tol_len:
            first = e
            break
    if first < 0:
        return 0
    cnt = 0
    prev = k[first]
    for s in range(1, n + 1):
        e = first + s
        if e >= n:
            e -= n
        e1 = e + 1
        if e1 == n:
            e1 = 0
        if k[e] == 0 or abs(x[e1] - x[e]) + abs(y[e1] - y[e]) <= tol_len:
            continue
        if k[e] != prev:
            if cnt < cpx.shape[0]:
                cpx[cnt] = x[e]
                cpy[cnt] = y[e]
                cnt += 1
            prev = k[e]
    return cnt


@numba.njit(cache=True, error_model="numpy")
def edge_sums(x, y, k, n):
    """Sums of (edge length x outward unit normal) over the ring's edges on i (bit 0) and on j (bit 1):
    ``(enx, eny, ejx, ejy)``."""
    enx = 0.0
    eny = 0.0
    ejx = 0.0
    ejy = 0.0
    for e in range(n):
        e1 = e + 1
        if e1 == n:
            e1 = 0
        f = k[e]
        if f == 0:
            continue
        dx = x[e1] - x[e]
        dy = y[e1] - y[e]
        if f & 1:
            enx += dy
            eny -= dx
        if f & 2:
            ejx += dy
            ejy -= dx
    return enx, eny, ejx, ejy
