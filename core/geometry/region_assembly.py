"""Convex-piece path of the narrow phase: clipped pieces grouped into overlap regions.

For a degenerate pair with a concave polygon (touching or collinear
overlapping edges, a vertex on the other's edge, identical polygons...), the
convex pieces of both polygons (:mod:`floesim.geometry.convex_pieces`) are clipped
pairwise (bounding-box culled) with the flagged Sutherland-Hodgman clip
(:mod:`floesim.geometry.convex_clip`; its closed half-plane test handles every
coincidence without special cases).  Clipped pieces are grouped into
regions by union-find over pieces sharing an interior boundary segment of
positive length (an edge with neither flag, i.e. on a piece diagonal,
collinear with an oppositely directed one of another piece and overlapping
it); area and first moments are summed per region; crossing points are where
a region-boundary fragment of one kind (on i / on j / on both) ends and no
fragment of the same kind continues.  ~78 k pairs/s on star pairs when forced
(decomposition included), ~120 k pairs/s with a cached decomposition; per
pair (~15 piece clips): clipping ~5 us, grouping ~1.7 us, crossings and
output ~1 us.

:func:`write_region` writes one output row (shared by all three paths).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from floesim.geometry.convex_clip import boxes_apart, clip, clipped_moments, edge_sums, walk_crossings


@numba.njit(cache=True, inline="always", error_model="numpy")
def write_region(outf, outi, row, p, area, mx, my, ox, oy, cpx, cpy, ncp, enx, eny, ejx, ejy):
    """Row ``row``: pair, area, centroid (from moments ``mx, my`` about ``(ox, oy)``), the chord of the
    farthest-apart crossing points ``cpx, cpy[:ncp]`` (lexicographic order), edge-normal sums."""
    outi[row, 0] = p
    outi[row, 1] = ncp
    outf[row, 0] = area
    outf[row, 1] = mx / area + ox
    outf[row, 2] = my / area + oy
    if ncp >= 2:
        best = -1.0
        bi = 0
        bj = 1
        for a in range(ncp):
            for b in range(a + 1, ncp):
                dx = cpx[b] - cpx[a]
                dy = cpy[b] - cpy[a]
                d2 = dx * dx + dy * dy
                if d2 > best:
                    best = d2
                    bi = a
                    bj = b
        # canonical order: lexicographic in (x, y)
        if cpx[bj] < cpx[bi] or (cpx[bj] == cpx[bi] and cpy[bj] < cpy[bi]):
            t = bi
            bi = bj
            bj = t
        outf[row, 3] = cpx[bi] + ox
        outf[row, 4] = cpy[bi] + oy
        outf[row, 5] = cpx[bj] + ox
        outf[row, 6] = cpy[bj] + oy
        outf[row, 7] = math.sqrt(best)
    else:
        for f in range(3, 8):
            outf[row, f] = np.nan
    outf[row, 8] = enx
    outf[row, 9] = eny
    outf[row, 10] = ejx
    outf[row, 11] = ejy


@numba.njit(cache=True, error_model="numpy")
def _shared_segment(ax0, ay0, ux, uy, ln, bx0, by0, bx1, by1, tol):
    """Edge a (start, unit direction, length) and edge b are collinear within
    tol, oppositely directed, and overlap by more than tol."""
    rx0 = bx0 - ax0
    ry0 = by0 - ay0
    rx1 = bx1 - ax0
    ry1 = by1 - ay0
    if abs(ux * ry0 - uy * rx0) > tol or abs(ux * ry1 - uy * rx1) > tol:
        return False
    t0 = ux * rx0 + uy * ry0
    t1 = ux * rx1 + uy * ry1
    if t1 >= t0:
        return False
    lo = t1 if t1 > 0.0 else 0.0
    hi = t0 if t0 < ln else ln
    return hi - lo > tol


@numba.njit(cache=True, error_model="numpy")
def _find(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@numba.njit(cache=True, error_model="numpy")
def piece_scratch(scap, pcap):
    """Scratch of :func:`piece_regions`: ``scap`` clipped-piece vertices, ``pcap`` clipped pieces."""
    floats = (np.empty(scap), np.empty(scap), np.empty(scap), np.empty(scap), np.empty(scap), np.empty(scap),
              np.empty(scap), np.empty(scap), np.empty(scap), np.empty(scap), np.empty(scap), np.empty(scap),
              np.empty(scap))
    flags = (np.empty(scap, dtype=np.int8), np.empty(scap, dtype=np.int8))
    owners = (np.empty(scap, dtype=np.int64), np.empty(scap, dtype=np.int64))
    pieces = (np.empty(pcap), np.empty(pcap), np.empty(pcap), np.empty(pcap), np.empty(pcap), np.empty(pcap))
    boxes = (np.empty((pcap, 4)), np.empty((pcap, 4)))
    links = (np.zeros(pcap + 1, dtype=np.int64), np.empty(pcap + 1, dtype=np.int64),
             np.empty(pcap + 1, dtype=np.int64), np.empty(pcap + 1, dtype=np.int64))
    return floats, flags, owners, pieces, boxes, links


@numba.njit(cache=True, error_model="numpy")
def piece_regions(px, py, i, j, sx, sy, ox, oy, pbb, dpoff, dvoff, dvidx, dvbnd, qbb, tol_in, tol_flag, tol_adj,
                  min_area, p, outf, outi, out_n, W, K, dbuf, qx, qy, qk, cpx, cpy, scratch):
    """Regions of pair ``p`` (polygon i, polygon j shifted by ``(sx, sy)``) from their convex pieces.

    Coordinates are taken relative to ``(ox, oy)``.  Writes rows from ``out_n``
    on and returns how many; -1 if the output is too small for them (nothing
    written), -2 if ``scratch`` (:func:`piece_scratch`) is too small (the
    caller grows it and calls again).
    """
    floats, flags, owners, pieces, boxes, links = scratch
    st_x, st_y, e_x0, e_y0, e_x1, e_y1, e_ux, e_uy, e_ln, c_x, c_y, rcx, rcy = floats
    st_k, e_k = flags
    e_o, c_r = owners
    st_a, st_mx, st_my, r_a, r_mx, r_my = pieces
    r_n, st_bb = boxes
    st_off, parent, reg, ie_start = links
    scap = st_x.shape[0]
    pcap = st_a.shape[0]
    cap_out = outf.shape[0]
    nst = 0
    sused = 0
    for a in range(dpoff[i], dpoff[i + 1]):
        if boxes_apart(qbb, a, pbb, j, sx, sy):
            continue
        va = dvoff[a]
        na = dvoff[a + 1] - va
        if na < 3:
            continue
        for b in range(dpoff[j], dpoff[j + 1]):
            if boxes_apart(qbb, a, qbb, b, sx, sy):
                continue
            vb = dvoff[b]
            nb_ = dvoff[b + 1] - vb
            if nb_ < 3:
                continue
            for t in range(na):
                v = dvidx[va + t]
                W[0, t] = px[v] - ox
                W[1, t] = py[v] - oy
                K[0, t] = dvbnd[va + t]
            for t in range(nb_):
                v = dvidx[vb + t]
                qx[t] = px[v] + sx - ox
                qy[t] = py[v] + sy - oy
                qk[t] = 2 * dvbnd[vb + t]
            n_out, rb = clip(W, K, na, qx, qy, qk, nb_, dbuf, tol_in, tol_flag)
            if n_out < 3:
                continue
            rx = W[2 * rb]
            ry = W[2 * rb + 1]
            rk = K[rb]
            area, mx, my, per = clipped_moments(rx, ry, n_out)
            if not (area > 0.5 * tol_in * per):  # sliver (or NaN input)
                continue
            if sused + n_out > scap or nst + 1 > pcap:
                return -2  # the caller grows the scratch and retries the pair
            bx0 = np.inf
            by0 = np.inf
            bx1 = -np.inf
            by1 = -np.inf
            for t in range(n_out):
                x = rx[t]
                y = ry[t]
                st_x[sused + t] = x
                st_y[sused + t] = y
                st_k[sused + t] = rk[t]
                bx0 = min(bx0, x)
                by0 = min(by0, y)
                bx1 = max(bx1, x)
                by1 = max(by1, y)
            st_bb[nst, 0] = bx0 - tol_adj
            st_bb[nst, 1] = by0 - tol_adj
            st_bb[nst, 2] = bx1 + tol_adj
            st_bb[nst, 3] = by1 + tol_adj
            st_off[nst] = sused
            sused += n_out
            st_off[nst + 1] = sused
            st_a[nst] = area
            st_mx[nst] = mx
            st_my[nst] = my
            nst += 1
    if nst == 0:
        return 0
    if nst == 1:
        area = st_a[0]
        if not (area > min_area):
            return 0
        ncp = walk_crossings(st_x, st_y, st_k, sused, tol_adj, cpx, cpy)
        enx, eny, ejx, ejy = edge_sums(st_x, st_y, st_k, sused)
        if out_n >= cap_out:
            return -1
        write_region(outf, outi, out_n, p, area, st_mx[0], st_my[0], ox, oy, cpx, cpy, ncp, enx, eny, ejx, ejy)
        return 1

    # ---- union-find over pieces sharing an interior segment
    for q in range(nst):
        parent[q] = q
    ne = 0
    for q in range(nst):
        ie_start[q] = ne
        s0 = st_off[q]
        nq = st_off[q + 1] - s0
        for t in range(nq):
            if st_k[s0 + t] != 0:
                continue
            t1 = t + 1
            if t1 == nq:
                t1 = 0
            x0 = st_x[s0 + t]
            y0 = st_y[s0 + t]
            x1 = st_x[s0 + t1]
            y1 = st_y[s0 + t1]
            if abs(x1 - x0) + abs(y1 - y0) <= tol_adj:
                continue
            ln = math.sqrt((x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0))
            e_x0[ne] = x0
            e_y0[ne] = y0
            e_x1[ne] = x1
            e_y1[ne] = y1
            e_ux[ne] = (x1 - x0) / ln
            e_uy[ne] = (y1 - y0) / ln
            e_ln[ne] = ln
            e_o[ne] = q
            ne += 1
    ie_start[nst] = ne
    for q1 in range(nst):
        if ie_start[q1] == ie_start[q1 + 1]:
            continue
        for q2 in range(q1 + 1, nst):
            if ie_start[q2] == ie_start[q2 + 1]:
                continue
            if (
                st_bb[q1, 2] < st_bb[q2, 0]
                or st_bb[q2, 2] < st_bb[q1, 0]
                or st_bb[q1, 3] < st_bb[q2, 1]
                or st_bb[q2, 3] < st_bb[q1, 1]
            ):
                continue
            r1 = _find(parent, q1)
            r2 = _find(parent, q2)
            if r1 == r2:
                continue
            found = False
            for e1 in range(ie_start[q1], ie_start[q1 + 1]):
                ux = e_ux[e1]
                uy = e_uy[e1]
                for e2 in range(ie_start[q2], ie_start[q2 + 1]):
                    if ux * e_ux[e2] + uy * e_uy[e2] > -0.9:
                        continue
                    if _shared_segment(
                        e_x0[e1], e_y0[e1], ux, uy, e_ln[e1], e_x0[e2], e_y0[e2], e_x1[e2], e_y1[e2], tol_adj
                    ):
                        found = True
                        break
                if found:
                    break
            if found:
                if r1 < r2:
                    parent[r2] = r1
                else:
                    parent[r1] = r2
    nreg = 0
    for q in range(nst):
        r = _find(parent, q)
        if r == q:
            reg[q] = nreg
            r_a[nreg] = 0.0
            r_mx[nreg] = 0.0
            r_my[nreg] = 0.0
            r_n[nreg, 0] = 0.0
            r_n[nreg, 1] = 0.0
            r_n[nreg, 2] = 0.0
            r_n[nreg, 3] = 0.0
            nreg += 1
        else:
            reg[q] = reg[r]  # r < q, already numbered
    # ---- per-region sums and boundary fragments
    nf = 0
    for q in range(nst):
        r = reg[q]
        r_a[r] += st_a[q]
        r_mx[r] += st_mx[q]
        r_my[r] += st_my[q]
        s0 = st_off[q]
        nq = st_off[q + 1] - s0
        for t in range(nq):
            f = st_k[s0 + t]
            if f == 0:
                continue
            t1 = t + 1
            if t1 == nq:
                t1 = 0
            x0 = st_x[s0 + t]
            y0 = st_y[s0 + t]
            x1 = st_x[s0 + t1]
            y1 = st_y[s0 + t1]
            dx = x1 - x0
            dy = y1 - y0
            if f & 1:
                r_n[r, 0] += dy
                r_n[r, 1] -= dx
            if f & 2:
                r_n[r, 2] += dy
                r_n[r, 3] -= dx
            if abs(dx) + abs(dy) <= tol_adj:
                continue
            e_x0[nf] = x0
            e_y0[nf] = y0
            e_x1[nf] = x1
            e_y1[nf] = y1
            e_o[nf] = r
            e_k[nf] = f
            nf += 1
    # ---- crossing points: a fragment ends, no same-kind fragment continues
    tol_m = 4.0 * tol_adj
    ncr = 0
    for f1 in range(nf):
        xe = e_x1[f1]
        ye = e_y1[f1]
        r = e_o[f1]
        kf = e_k[f1]
        same = False
        diff = False
        for f2 in range(nf):
            if e_o[f2] != r or f2 == f1:
                continue
            if abs(e_x0[f2] - xe) <= tol_m and abs(e_y0[f2] - ye) <= tol_m:
                if e_k[f2] == kf:
                    same = True
                    break
                diff = True
        if diff and not same:
            c_x[ncr] = xe
            c_y[ncr] = ye
            c_r[ncr] = r
            ncr += 1
    # ---- emit regions
    nkeep = 0
    for r in range(nreg):
        if r_a[r] > min_area:
            nkeep += 1
    if out_n + nkeep > cap_out:
        return -1
    for r in range(nreg):
        if not (r_a[r] > min_area):
            continue
        ncp = 0
        for t in range(ncr):
            if c_r[t] == r:
                rcx[ncp] = c_x[t]
                rcy[ncp] = c_y[t]
                ncp += 1
        write_region(
            outf, outi, out_n, p, r_a[r], r_mx[r], r_my[r], ox, oy, rcx, rcy, ncp,
            r_n[r, 0], r_n[r, 1], r_n[r, 2], r_n[r, 3],
        )
        out_n += 1
    return nkeep
