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
are unchanged), found through the boxes of runs of :data:`CHUNK_EDGES`
consecutive edges (:func:`polygon_chunk_boxes`, once per call for all
polygons), so a pair costs what the edges near the contact cost, not
``ni x nj``.  Rings are read in place from the flat vertex arrays
(:func:`ring`: start, count, shift and origin; no copy per pair).  The
visited crossings are the region's crossing points; area, moments and
normal sums are accumulated along the way.  No crossing: one ring inside
the other (point-in-polygon, also culled by runs) or disjoint.

The tracer gives up (returns -1, the caller then uses convex pieces) on
anything degenerate: a crossing within 1e-9 (relative) of an edge end,
nearly parallel edges (|sin| < 1e-6) that are not clearly apart, an odd
number of crossings, or in/out not alternating.  0.43-0.56 M pairs/s on
random star-shaped 10-20-vertex pairs vs ~30 k pairs/s for batched shapely.
"""

from __future__ import annotations

import numba
import numpy as np

from floesim.geometry.parallel import Launcher
from floesim.geometry.region_assembly import write_region

_GH_EPS_T = 1e-9  # boundary tracing: intersection this close to an edge end -> degenerate
_GH_EPS_PAR = 1e-6  # boundary tracing: |sin| of edge angle below -> parallel, check separation
_POLY_CHUNK = 64  # polygons per parallel chunk of the run-box build (see floesim.geometry.parallel)
CHUNK_EDGES = 8  # edges per run box: the tracer culls whole runs of edges before single ones


@numba.njit(cache=True, inline="always", error_model="numpy")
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


@numba.njit(cache=True, inline="always", error_model="numpy")
def _acc_ring(acc, x, y, r, kind):
    """A whole ring (the region when one polygon lies inside the other) into ``acc``, its points
    relative to its first vertex (``acc[10:12]``), on polygon i (``kind`` 1) or j (2)."""
    for f in range(12):
        acc[f] = 0.0
    x0, y0 = _vertex(x, y, r, 0)
    acc[10] = x0
    acc[11] = y0
    n = r[1]
    for t in range(1, n + 1):
        xt, yt = _vertex(x, y, r, t if t < n else 0)
        _acc_point(acc, xt - x0, yt - y0, kind)


@numba.njit(cache=True, error_model="numpy")
def ring_chunk_boxes(x, y, s, n, cbb, c0):
    """Boxes of the ring ``x, y[s:s + n]``'s edges in runs of :data:`CHUNK_EDGES` (edge ``e`` joins
    vertices ``e`` and ``e + 1 mod n``): ``cbb[c0 + c] = (x0, y0, x1, y1)`` of run ``c``, in the
    ring's own frame.  Returns the number of runs, ``ceil(n / CHUNK_EDGES)``."""
    nc = (n + CHUNK_EDGES - 1) // CHUNK_EDGES
    for c in range(nc):
        e0 = c * CHUNK_EDGES
        e1 = min(n, e0 + CHUNK_EDGES)
        x0 = x[s + e0]
        y0 = y[s + e0]
        x1 = x0
        y1 = y0
        for e in range(e0 + 1, e1 + 1):
            t = s + (e if e < n else 0)
            x0 = min(x0, x[t])
            y0 = min(y0, y[t])
            x1 = max(x1, x[t])
            y1 = max(y1, y[t])
        cbb[c0 + c, 0] = x0
        cbb[c0 + c, 1] = y0
        cbb[c0 + c, 2] = x1
        cbb[c0 + c, 3] = y1
    return nc


@numba.njit(cache=True, error_model="numpy")
def chunk_offsets(offsets):
    """First chunk-box row of every polygon of a flat layout (``n_polygons + 1`` entries)."""
    npoly = offsets.shape[0] - 1
    coff = np.empty(npoly + 1, dtype=np.int64)
    coff[0] = 0
    for k in range(npoly):
        coff[k + 1] = coff[k] + (offsets[k + 1] - offsets[k] + CHUNK_EDGES - 1) // CHUNK_EDGES
    return coff


@numba.njit(cache=True, error_model="numpy")
def _chunk_box_rows(k0, k1, px, py, offsets, coff, cbb):
    for k in range(k0, k1):
        ring_chunk_boxes(px, py, offsets[k], offsets[k + 1] - offsets[k], cbb, coff[k])


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _chunk_box_chunks(n_chunks, px, py, offsets, coff, cbb):
    npoly = offsets.shape[0] - 1
    for c in numba.prange(n_chunks):
        _chunk_box_rows(c * _POLY_CHUNK, min(npoly, (c + 1) * _POLY_CHUNK), px, py, offsets, coff, cbb)


_CHUNK_BOXES = Launcher(serial_range=_chunk_box_rows, parallel=_chunk_box_chunks, chunk=_POLY_CHUNK)


def polygon_chunk_boxes(px, py, offsets):
    """``(coff, cbb)``: the edge-run boxes of every polygon (world frame), polygon ``k``'s in rows
    ``coff[k]:coff[k + 1]`` (see :func:`ring_chunk_boxes`); parallel over polygons."""
    coff = chunk_offsets(offsets)
    cbb = np.empty((coff[-1], 4))
    _CHUNK_BOXES(offsets.shape[0] - 1, px, py, offsets, coff, cbb)
    return coff, cbb


@numba.njit(cache=True, inline="always", error_model="numpy")
def _chunk_box(cbb, c, sx, sy, ox, oy, pad):
    """Run ``c``'s box shifted by ``(sx, sy)``, relative to ``(ox, oy)``, grown by ``pad``: the same
    floating-point operations as on the vertices, so it is exactly their box (rounding is monotone)."""
    return ((cbb[c, 0] + sx) - ox - pad, (cbb[c, 1] + sy) - oy - pad, (cbb[c, 2] + sx) - ox + pad,
            (cbb[c, 3] + sy) - oy + pad)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _ring_box(cbb, r, pad):
    """Box of ring ``r`` (a :func:`ring`) from its run boxes ``cbb`` (as :func:`_chunk_box`)."""
    s, n, c0, sx, sy, ox, oy = r
    x0 = np.inf
    y0 = np.inf
    x1 = -np.inf
    y1 = -np.inf
    for c in range(c0, c0 + (n + CHUNK_EDGES - 1) // CHUNK_EDGES):
        bx0, by0, bx1, by1 = _chunk_box(cbb, c, sx, sy, ox, oy, pad)
        x0 = min(x0, bx0)
        y0 = min(y0, by0)
        x1 = max(x1, bx1)
        y1 = max(y1, by1)
    return x0, y0, x1, y1


@numba.njit(cache=True, inline="always", error_model="numpy")
def _point_in_ring(x, y, rx, ry, cbb, r, pad):
    """Even-odd test of ``(x, y)`` against ring ``r`` (a :func:`ring` of ``rx, ry`` with run boxes
    ``cbb``), skipping the runs of edges that the ray towards +x cannot cross (``pad`` covers the
    rounding of the crossing abscissa)."""
    s, n, c0, sx, sy, ox, oy = r
    inside = False
    for c in range((n + CHUNK_EDGES - 1) // CHUNK_EDGES):
        bx0, by0, bx1, by1 = _chunk_box(cbb, c0 + c, sx, sy, ox, oy, 0.0)
        if y < by0 or y >= by1 or x > bx1 + pad:
            continue
        for e in range(c * CHUNK_EDGES, min(n, (c + 1) * CHUNK_EDGES)):
            x0, y0 = _vertex(rx, ry, r, e)
            x1, y1 = _vertex(rx, ry, r, e + 1 if e + 1 < n else 0)
            if (y0 > y) != (y1 > y):
                xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
                if x < xi:
                    inside = not inside
    return inside


@numba.njit(cache=True, inline="always", error_model="numpy")
def ring(s, n, c0, sx, sy, ox, oy):
    """A ring for the tracer (scalars only; the vertex and run-box arrays travel beside it, as
    tuples of arrays cost a reference count per array at every unpacking): vertices
    ``(x[s + t] + sx) - ox, (y[s + t] + sy) - oy`` for ``t < n`` (a polygon of a flat layout,
    shifted, relative to the pair's origin), its run boxes from row ``c0`` of the run-box array
    (unshifted frame of ``x, y``)."""
    return (s, n, c0, sx, sy, ox, oy)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _vertex(x, y, r, t):
    return (x[r[0] + t] + r[3]) - r[5], (y[r[0] + t] + r[4]) - r[6]


@numba.njit(cache=True)
def edge_scratch(maxv):
    """Scratch of :func:`find_crossings` for rings of up to ``maxv`` vertices."""
    nc = (maxv + CHUNK_EDGES - 1) // CHUNK_EDGES + 1
    return (np.empty((maxv, 4)), np.empty(maxv, dtype=np.int64), np.empty((nc, 2), dtype=np.int64),
            np.empty((nc, 4)), np.empty(nc, dtype=np.int64))


@numba.njit(cache=True, inline="always", error_model="numpy")
def find_crossings(ax, ay, acb, ra, bx, by, bcb, rb, tol_len, ebb, near_b, nbc, nbb, lst, ix_f, ix_i):
    """Crossings of the boundaries of rings ``ra`` (of ``ax, ay``, run boxes ``acb``) and ``rb``
    (of ``bx, by``, ``bcb``) (:func:`ring` tuples): ``ix_f[q] =
    (position along a, position along b, x, y)``, ``ix_i[q] = (edge of a, edge of b, 1 if a enters
    b here)``.

    Returns their number, -1 if anything is degenerate (see :func:`trace_regions`), -2 if the
    scratch is too small.  Only edges reaching into the other ring's bounding box (grown by
    ``tol_len``) are tested against each other, found through their runs' boxes (``ebb ... lst``:
    :func:`edge_scratch`), in ring order: the same crossings, found in the same order, as testing
    all ``ni x nj`` edge pairs, at a cost that grows with the edges near the contact rather than
    with the rings' sizes (a welded floe of hundreds of vertices touching a small one).
    """
    ni = ra[1]
    nj = rb[1]
    ca = ra[2]
    cb = rb[2]
    cap = ix_f.shape[0]
    ba_x0, ba_y0, ba_x1, ba_y1 = _ring_box(acb, ra, tol_len)
    bb_x0, bb_y0, bb_x1, bb_y1 = _ring_box(bcb, rb, tol_len)
    # b's edges reaching into a's grown box, grouped by run (runs kept with their grown boxes)
    n_near = 0
    m = 0
    for d in range((nj + CHUNK_EDGES - 1) // CHUNK_EDGES):
        x0, y0, x1, y1 = _chunk_box(bcb, cb + d, rb[3], rb[4], rb[5], rb[6], tol_len)
        if x0 > ba_x1 or x1 < ba_x0 or y0 > ba_y1 or y1 < ba_y0:
            continue
        lo = n_near
        for e in range(d * CHUNK_EDGES, min(nj, (d + 1) * CHUNK_EDGES)):
            xe0, ye0 = _vertex(bx, by, rb, e)
            xe1, ye1 = _vertex(bx, by, rb, e + 1 if e + 1 < nj else 0)
            ex0 = min(xe0, xe1) - tol_len
            ey0 = min(ye0, ye1) - tol_len
            ex1 = max(xe0, xe1) + tol_len
            ey1 = max(ye0, ye1) + tol_len
            if ex0 > ba_x1 or ex1 < ba_x0 or ey0 > ba_y1 or ey1 < ba_y0:
                continue
            near_b[n_near] = e
            ebb[n_near, 0] = ex0
            ebb[n_near, 1] = ey0
            ebb[n_near, 2] = ex1
            ebb[n_near, 3] = ey1
            n_near += 1
        if n_near > lo:
            nbc[m, 0] = lo
            nbc[m, 1] = n_near
            nbb[m, 0] = x0
            nbb[m, 1] = y0
            nbb[m, 2] = x1
            nbb[m, 3] = y1
            m += 1
    if m == 0:
        return 0
    eps = _GH_EPS_T
    k = 0
    for c in range((ni + CHUNK_EDGES - 1) // CHUNK_EDGES):
        # Every edge box of b lies in b's grown box: a run of a outside it meets none.
        cx0, cy0, cx1, cy1 = _chunk_box(acb, ca + c, ra[3], ra[4], ra[5], ra[6], 0.0)
        if cx0 > bb_x1 or cx1 < bb_x0 or cy0 > bb_y1 or cy1 < bb_y0:
            continue
        nl = 0
        for q in range(m):
            if not (nbb[q, 0] > cx1 or nbb[q, 2] < cx0 or nbb[q, 1] > cy1 or nbb[q, 3] < cy0):
                lst[nl] = q
                nl += 1
        for a in range(c * CHUNK_EDGES, min(ni, (c + 1) * CHUNK_EDGES)):
            x0, y0 = _vertex(ax, ay, ra, a)
            xa1_, ya1_ = _vertex(ax, ay, ra, a + 1 if a + 1 < ni else 0)
            rx = xa1_ - x0
            ry = ya1_ - y0
            xa0 = min(x0, xa1_)
            xa1 = max(x0, xa1_)
            ya0 = min(y0, ya1_)
            ya1 = max(y0, ya1_)
            if xa0 > bb_x1 or xa1 < bb_x0 or ya0 > bb_y1 or ya1 < bb_y0:
                continue
            rl = abs(rx) + abs(ry)
            for l in range(nl):
                g = lst[l]
                if nbb[g, 0] > xa1 or nbb[g, 2] < xa0 or nbb[g, 1] > ya1 or nbb[g, 3] < ya0:
                    continue
                for q in range(nbc[g, 0], nbc[g, 1]):
                    if ebb[q, 0] > xa1 or ebb[q, 2] < xa0 or ebb[q, 1] > ya1 or ebb[q, 3] < ya0:
                        continue
                    b = near_b[q]
                    xb0, yb0 = _vertex(bx, by, rb, b)
                    xb1, yb1 = _vertex(bx, by, rb, b + 1 if b + 1 < nj else 0)
                    sx = xb1 - xb0
                    sy = yb1 - yb0
                    qx = xb0 - x0
                    qy = yb0 - y0
                    den = rx * sy - ry * sx
                    if abs(den) <= _GH_EPS_PAR * rl * (abs(sx) + abs(sy)):
                        # (nearly) parallel: fine only if clearly apart
                        d0 = rx * qy - ry * qx
                        d1 = rx * (yb1 - y0) - ry * (xb1 - x0)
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


@numba.njit(cache=True, inline="always", error_model="numpy")
def trace_regions(ax, ay, acb, ra, bx, by, bcb, rb, tol_len, ebb, near_b, nbc, nbb, lst, ix_f, ix_i, ordA, ordB,
                  posA, posB, vis, rg, rc, cpx, cpy):
    """Overlap regions of rings ``ra`` and ``rb`` (:func:`ring` tuples of ``ax, ay`` and ``bx, by``,
    run boxes ``acb``, ``bcb``) by tracing their boundaries.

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
    k = find_crossings(ax, ay, acb, ra, bx, by, bcb, rb, tol_len, ebb, near_b, nbc, nbb, lst, ix_f, ix_i)
    if k < 0:
        return k
    if k == 0:
        # no boundary contact: one inside the other, or disjoint
        xa, ya = _vertex(ax, ay, ra, 0)
        xb, yb = _vertex(bx, by, rb, 0)
        if _point_in_ring(xa, ya, bx, by, bcb, rb, tol_len):
            _acc_ring(rg[0], ax, ay, ra, 1)
        elif _point_in_ring(xb, yb, ax, ay, acb, ra, tol_len):
            _acc_ring(rg[0], bx, by, rb, 2)
        else:
            return 0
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
            nx = _walk_leg(acc, cur, 0, ax, ay, ra, ordA, posA, k, ix_f, ix_i, xr, yr)  # along a, inside b
            if vis[nx] or ix_i[nx, 2] != 0:
                return -1
            vis[nx] = True
            cpx[ncp] = ix_f[nx, 2]
            cpy[ncp] = ix_f[nx, 3]
            ncp += 1
            cur = _walk_leg(acc, nx, 1, bx, by, rb, ordB, posB, k, ix_f, ix_i, xr, yr)  # along b, inside a
            if cur == s0:
                break
            steps += 1
            if vis[cur] or ix_i[cur, 2] == 0 or steps > k:
                return -1
        rc[nring, 1] = ncp
        nring += 1
    return nring


@numba.njit(cache=True, inline="always", error_model="numpy")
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


@numba.njit(cache=True, inline="always", error_model="numpy")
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


@numba.njit(cache=True, inline="always", error_model="numpy")
def _walk_leg(acc, cur, ring, rx, ry, r, order, pos, k, ix_f, ix_i, xr, yr):
    """One leg of a region ring: from crossing ``cur`` along ring ``ring`` (0: a, 1: b; ``r`` its
    :func:`ring` tuple, of ``rx, ry``) to the next crossing in that ring's ``order``.  The leg's
    vertices go into ``acc`` (relative to ``xr, yr``) as lying on that ring; returns the crossing
    reached."""
    n = r[1]
    nxt = order[pos[cur] + 1 if pos[cur] + 1 < k else 0]
    e = ix_i[cur, ring]
    if not (ix_i[nxt, ring] == e and ix_f[nxt, ring] > ix_f[cur, ring]):
        while True:
            e = e + 1 if e + 1 < n else 0
            vx, vy = _vertex(rx, ry, r, e)
            _acc_point(acc, vx - xr, vy - yr, ring + 1)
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


@numba.njit(cache=True, inline="always", error_model="numpy")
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
