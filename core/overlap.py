"""Narrow-phase contact geometry: exact overlap regions of pairs of simple polygons.

Layout (as everywhere in floesim): all vertices of all polygons in float64
arrays ``px, py`` (metres, world frame) and int64 ``offsets`` of length
``n_polygons + 1``; polygon ``k`` is ``px[offsets[k]:offsets[k + 1]]``,
counter-clockwise, not closed, simple (convex or concave, no holes).  A pair
list is int64 ``pair_i, pair_j`` plus float64 ``shift_x, shift_y``: the
translation added to every vertex of polygon ``j`` for that pair (periodic
ghost copies; usually 0).

Entry points
------------
``overlap_regions(px, py, offsets, pair_i, pair_j, shift_x, shift_y,
is_convex=None, min_area=0.0, decomposition=None) -> OverlapRegions``
    One row per connected overlap *region* (two concave polygons can overlap
    in several disjoint regions).  Rows are ordered by pair index.
``polygon_is_convex(px, py, offsets) -> bool array`` (njit)
``decompose_polygons(px, py, offsets, is_convex=None) -> Decomposition``
    Convex pieces of every polygon as *vertex indices*; they are invariant
    under rigid motions, so a caller whose floes move rigidly can compute
    them once and pass ``decomposition=`` on every step.

Fields of :class:`OverlapRegions` (flat arrays, one entry per region)
----------------------------------------------------------------------
``pair``       int64, index into the pair list.
``area``       m², > ``min_area``.
``cx, cy``     region centroid (world frame, i.e. in polygon i's frame).
``n_points``   int64, number of *crossing points* of the region: vertices of
               the region's boundary at which the boundary switches from
               running along polygon i's boundary to running along polygon
               j's boundary (or to/from a stretch lying on both, collinear
               overlapping edges).  A transversal crossing of the two
               boundaries counts once, a vertex lying on the other polygon's
               edge counts once, a point where the boundaries only touch
               (no switch) does not count.  One polygon inside the other, or
               identical polygons: 0.
``chord_x0, chord_y0, chord_x1, chord_y1``  the two crossing points of the
               region that are farthest apart (NaN if ``n_points < 2``).
``chord``      their distance (NaN if ``n_points < 2``).
``edge_nx, edge_ny``  sum over the region's boundary edges lying on polygon
               i's boundary of (edge length x outward unit normal of i).
``edge_jx, edge_jy``  the same for edges on polygon j's boundary (normal of j).
               An edge lying on both boundaries counts in both sums.  When no
               edge lies on both, ``edge_n + edge_j = 0`` (closed boundary).

Method and why (measured on this machine, one core, numba 0.68, shapely 2.2;
see ``benchmarks/bench_overlap.py`` / ``benchmarks/results/overlap.json``)
--------------------------------------------------------------------------
* convex x convex: Sutherland-Hodgman (SH) clipping of i by the half-planes
  of j, each output edge carrying two flag bits (lies on i's boundary / on
  j's boundary).  The flags give the edge-normal sums and the crossing
  points (flag changes along the clipped ring) in the same pass.
  Measured ~2.2 M pairs/s for overlapping 10-20-vertex pairs (more when many
  pairs do not overlap: bounding-box rejection), versus ~33 k pairs/s for
  batched shapely (``shapely.intersection`` on geometry arrays + explode +
  area/centroid only, geometry construction not counted): ~65x.
* any pair with a concave polygon: each polygon is decomposed once per call
  into convex pieces (ear-clipping triangulation merged by Hertel-Mehlhorn,
  typically 3-6 pieces for a 15-vertex floe); piece x piece is clipped with
  the same flagged SH (with bounding-box culling); clipped pieces are grouped
  into regions by union-find over pieces that share an interior boundary
  segment of positive length (an edge carrying neither flag, i.e. a piece
  diagonal, collinear with an oppositely directed one of another piece, with
  overlapping extents); area and first moments are summed per region;
  crossing points are found where a boundary fragment of one kind ends and
  no fragment of the same kind continues from that point.
  Measured ~110 k pairs/s for overlapping random star-shaped 10-20-vertex
  pairs, versus ~25 k pairs/s for batched shapely: ~4x (and shapely does
  not give crossing points or normals).
  A numba Greiner-Hormann/Weiler-Atherton clipper was not written: its
  degenerate cases (vertex on edge, collinear overlapping edges, identical
  polygons) need symbolic perturbation or special-case labelling, whereas
  SH on convex pieces handles all of them with one closed-half-plane test;
  the decomposition cost is paid once per polygon per call, not per pair.

Robustness conventions
----------------------
All tolerances are relative to ``S = pair extent + |world coordinates|``:
a vertex within ``1e-14 S`` of a clip line counts as inside; a clipped
piece whose mean width (2 area / perimeter) is below ``1e-14 S`` is a
degenerate sliver and dropped (so touching polygons give no region, never
NaN); edges within ``1e-13 S`` of a boundary line of the other polygon are
flagged as lying on it.  Areas are therefore exact to ~``1e-14 S x
perimeter``.  Polygons with fewer than 3 vertices give no regions.
Limitations: polygons must be simple and counter-clockwise (a clockwise or
self-intersecting polygon gives wrong areas, no error is raised); passing
``is_convex=True`` for a concave polygon gives wrong results.  The kernel is
serial (one thread); pairs are independent, so callers may split the pair
list across processes.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

__all__ = [
    "OverlapRegions",
    "Decomposition",
    "overlap_regions",
    "polygon_is_convex",
    "decompose_polygons",
    "overlap_regions_shapely",
]

# Relative tolerances (multiplied by the pair scale S, see module docstring).
_TOL_IN = 1e-14  # closed half-plane test slack; sliver (mean width) threshold
_TOL_FLAG = 1e-13  # "edge lies on the other polygon's boundary line"
_TOL_ADJ = 1e-12  # shared-diagonal test, zero-length edges, point matching
_CONVEX_TOL = 1e-12  # relative turn tolerance in polygon_is_convex

_NFIELDS_F = 12  # area cx cy x0 y0 x1 y1 chord enx eny ejx ejy


class OverlapRegions(NamedTuple):
    """One entry per overlap region (see module docstring for conventions)."""

    pair: np.ndarray
    area: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    n_points: np.ndarray
    chord_x0: np.ndarray
    chord_y0: np.ndarray
    chord_x1: np.ndarray
    chord_y1: np.ndarray
    chord: np.ndarray
    edge_nx: np.ndarray
    edge_ny: np.ndarray
    edge_jx: np.ndarray
    edge_jy: np.ndarray

    @property
    def n_regions(self) -> int:
        return int(self.pair.shape[0])


class Decomposition(NamedTuple):
    """Convex pieces of polygons, as indices into the global vertex arrays.

    Polygon ``k`` has pieces ``piece_offsets[k]:piece_offsets[k+1]``; piece
    ``q`` has vertices ``vertex_index[vert_offsets[q]:vert_offsets[q+1]]``
    (CCW); ``edge_on_boundary[t] == 1`` iff the piece edge starting at entry
    ``t`` lies on the polygon boundary (0: a diagonal).  A convex polygon is
    one piece made of all its vertices.
    """

    piece_offsets: np.ndarray
    vert_offsets: np.ndarray
    vertex_index: np.ndarray
    edge_on_boundary: np.ndarray


# --------------------------------------------------------------------------
# Convexity, bounding boxes
# --------------------------------------------------------------------------


@numba.njit(cache=True)
def polygon_is_convex(px, py, offsets):
    """True where polygon k is convex (all turns left, collinear vertices allowed).

    Polygons with fewer than 4 vertices are reported convex.  A 180-degree
    spike (edge folding back on itself) makes a polygon non-convex.
    """
    npoly = offsets.shape[0] - 1
    out = np.ones(npoly, dtype=np.bool_)
    for k in range(npoly):
        s = offsets[k]
        n = offsets[k + 1] - s
        if n < 4:
            continue
        for a in range(n):
            i0 = s + (a - 1 + n) % n
            i1 = s + a
            i2 = s + (a + 1) % n
            e1x = px[i1] - px[i0]
            e1y = py[i1] - py[i0]
            e2x = px[i2] - px[i1]
            e2y = py[i2] - py[i1]
            c = e1x * e2y - e1y * e2x
            tol = _CONVEX_TOL * (abs(e1x) + abs(e1y)) * (abs(e2x) + abs(e2y))
            if c < -tol or (c <= tol and e1x * e2x + e1y * e2y < 0.0):
                out[k] = False
                break
    return out


@numba.njit(cache=True)
def _poly_bboxes(px, py, offsets):
    npoly = offsets.shape[0] - 1
    bb = np.empty((npoly, 4))
    for k in range(npoly):
        x0 = np.inf
        y0 = np.inf
        x1 = -np.inf
        y1 = -np.inf
        for v in range(offsets[k], offsets[k + 1]):
            x = px[v]
            y = py[v]
            if x < x0:
                x0 = x
            if x > x1:
                x1 = x
            if y < y0:
                y0 = y
            if y > y1:
                y1 = y
        bb[k, 0] = x0
        bb[k, 1] = y0
        bb[k, 2] = x1
        bb[k, 3] = y1
    return bb


@numba.njit(cache=True)
def _piece_bboxes(px, py, voff, vidx):
    npc = voff.shape[0] - 1
    bb = np.empty((npc, 4))
    for q in range(npc):
        x0 = np.inf
        y0 = np.inf
        x1 = -np.inf
        y1 = -np.inf
        for t in range(voff[q], voff[q + 1]):
            v = vidx[t]
            x = px[v]
            y = py[v]
            if x < x0:
                x0 = x
            if x > x1:
                x1 = x
            if y < y0:
                y0 = y
            if y > y1:
                y1 = y
        bb[q, 0] = x0
        bb[q, 1] = y0
        bb[q, 2] = x1
        bb[q, 3] = y1
    return bb


# --------------------------------------------------------------------------
# Convex decomposition (ear clipping + Hertel-Mehlhorn)
# --------------------------------------------------------------------------


@numba.njit(cache=True)
def _cross3(px, py, a, b, c):
    return (px[b] - px[a]) * (py[c] - py[b]) - (py[b] - py[a]) * (px[c] - px[b])


@numba.njit(cache=True)
def _in_tri(px, py, a, b, c, w):
    """w inside or on the CCW triangle (a, b, c)."""
    xw = px[w]
    yw = py[w]
    if (px[b] - px[a]) * (yw - py[a]) - (py[b] - py[a]) * (xw - px[a]) < 0.0:
        return False
    if (px[c] - px[b]) * (yw - py[b]) - (py[c] - py[b]) * (xw - px[b]) < 0.0:
        return False
    if (px[a] - px[c]) * (yw - py[c]) - (py[a] - py[c]) * (xw - px[c]) < 0.0:
        return False
    return True


@numba.njit(cache=True)
def _decompose_kernel(px, py, offsets, conv):
    npoly = offsets.shape[0] - 1
    maxn = 3
    np_ub = 0
    nv_ub = 0
    for k in range(npoly):
        n = offsets[k + 1] - offsets[k]
        if n > maxn:
            maxn = n
        if conv[k]:
            np_ub += 1
            nv_ub += n
        else:
            np_ub += max(n - 2, 1)
            nv_ub += 3 * max(n - 2, 1)
    poff = np.zeros(npoly + 1, dtype=np.int64)
    voff = np.zeros(np_ub + 1, dtype=np.int64)
    vidx = np.empty(nv_ub, dtype=np.int64)
    vbnd = np.empty(nv_ub, dtype=np.int8)

    # scratch
    cl = np.empty(maxn, dtype=np.int64)  # cleaned ring: global vertex ids
    prv = np.empty(maxn, dtype=np.int64)
    nxt = np.empty(maxn, dtype=np.int64)
    nbf = np.empty(maxn, dtype=np.int8)
    ntmax = max(maxn - 2, 1)
    PV = np.empty((ntmax, maxn), dtype=np.int64)  # positions in cl
    PF = np.empty((ntmax, maxn), dtype=np.int8)
    PC = np.zeros(ntmax, dtype=np.int64)
    alive = np.zeros(ntmax, dtype=np.bool_)
    owner = np.full((maxn, maxn), -1, dtype=np.int64)
    tmpV = np.empty(maxn, dtype=np.int64)
    tmpF = np.empty(maxn, dtype=np.int8)

    npc = 0
    nvt = 0
    for k in range(npoly):
        s = offsets[k]
        n = offsets[k + 1] - s
        if conv[k]:
            for t in range(n):
                vidx[nvt] = s + t
                vbnd[nvt] = 1
                nvt += 1
            npc += 1
            voff[npc] = nvt
            poff[k + 1] = npc
            continue
        # ---- clean: drop exact duplicates and exactly collinear vertices
        m = n
        for t in range(n):
            cl[t] = s + t
        changed = True
        while changed and m >= 3:
            changed = False
            t = 0
            while t < m and m >= 3:
                a = cl[(t - 1 + m) % m]
                b = cl[t]
                c = cl[(t + 1) % m]
                dup = px[a] == px[b] and py[a] == py[b]
                if dup or _cross3(px, py, a, b, c) == 0.0:
                    for u in range(t, m - 1):
                        cl[u] = cl[u + 1]
                    m -= 1
                    changed = True
                else:
                    t += 1
        if m < 3:
            poff[k + 1] = npc
            continue
        # ---- ear clipping on positions 0..m-1 of cl
        for t in range(m):
            prv[t] = (t - 1 + m) % m
            nxt[t] = (t + 1) % m
            nbf[t] = 1
        for t in range(m - 2):
            alive[t] = False
        for a in range(m):
            for b in range(m):
                owner[a, b] = -1
        ntri = 0
        rem = m
        v = 0
        while rem > 3:
            found = False
            vv = v
            for _it in range(rem):
                p = prv[vv]
                q = nxt[vv]
                if _cross3(px, py, cl[p], cl[vv], cl[q]) > 0.0:
                    ear = True
                    w = nxt[q]
                    while w != p:
                        gw = cl[w]
                        same = (
                            (px[gw] == px[cl[p]] and py[gw] == py[cl[p]])
                            or (px[gw] == px[cl[vv]] and py[gw] == py[cl[vv]])
                            or (px[gw] == px[cl[q]] and py[gw] == py[cl[q]])
                        )
                        if (not same) and _in_tri(px, py, cl[p], cl[vv], cl[q], gw):
                            ear = False
                            break
                        w = nxt[w]
                    if ear:
                        found = True
                        break
                vv = nxt[vv]
            if not found:
                # numerical trouble (or non-simple input): take the most convex vertex
                best = -np.inf
                w = v
                vv = v
                for _it in range(rem):
                    c = _cross3(px, py, cl[prv[w]], cl[w], cl[nxt[w]])
                    if c > best:
                        best = c
                        vv = w
                    w = nxt[w]
            p = prv[vv]
            q = nxt[vv]
            PV[ntri, 0] = p
            PV[ntri, 1] = vv
            PV[ntri, 2] = q
            PF[ntri, 0] = nbf[p]
            PF[ntri, 1] = nbf[vv]
            PF[ntri, 2] = 0
            PC[ntri] = 3
            alive[ntri] = True
            ntri += 1
            nxt[p] = q
            prv[q] = p
            nbf[p] = 0
            rem -= 1
            v = q
        a0 = v
        a1 = nxt[a0]
        a2 = nxt[a1]
        PV[ntri, 0] = a0
        PV[ntri, 1] = a1
        PV[ntri, 2] = a2
        PF[ntri, 0] = nbf[a0]
        PF[ntri, 1] = nbf[a1]
        PF[ntri, 2] = nbf[a2]
        PC[ntri] = 3
        alive[ntri] = True
        ntri += 1
        # ---- Hertel-Mehlhorn: remove diagonals that keep both ends convex
        for t in range(ntri):
            for e in range(3):
                if PF[t, e] == 0:
                    owner[PV[t, e], PV[t, (e + 1) % 3]] = t
        merged_any = True
        while merged_any:
            merged_any = False
            for a in range(ntri):
                if not alive[a]:
                    continue
                e = 0
                while e < PC[a]:
                    na = PC[a]
                    if PF[a, e] != 0:
                        e += 1
                        continue
                    u = PV[a, e]
                    w = PV[a, (e + 1) % na]
                    b = owner[w, u]
                    if b < 0 or b == a or not alive[b]:
                        e += 1
                        continue
                    nbv = PC[b]
                    eb = -1
                    for t in range(nbv):
                        if PV[b, t] == w and PV[b, (t + 1) % nbv] == u:
                            eb = t
                            break
                    if eb < 0:
                        e += 1
                        continue
                    # convexity at u: prev(u) in a, u, next(u) in b
                    pu = PV[a, (e - 1 + na) % na]
                    xu = PV[b, (eb + 2) % nbv]
                    # at w: prev(w) in b, w, next(w) in a
                    yw = PV[b, (eb - 1 + nbv) % nbv]
                    zw = PV[a, (e + 2) % na]
                    # strictly convex: pieces never have 180-degree vertices, so a
                    # piece meets any line through one of its edges only in that
                    # edge (keeps the SH edge flags exact; see _clip)
                    if (
                        _cross3(px, py, cl[pu], cl[u], cl[xu]) > 0.0
                        and _cross3(px, py, cl[yw], cl[w], cl[zw]) > 0.0
                    ):
                        cnt = 0
                        for t in range(na):
                            pos = (e + 1 + t) % na  # starts at w, ends at u
                            tmpV[cnt] = PV[a, pos]
                            tmpF[cnt] = PF[a, pos]
                            cnt += 1
                        tmpF[cnt - 1] = PF[b, (eb + 1) % nbv]  # edge u -> next(u) in b
                        for t in range(nbv - 2):
                            pos = (eb + 2 + t) % nbv
                            tmpV[cnt] = PV[b, pos]
                            tmpF[cnt] = PF[b, pos]
                            cnt += 1
                        for t in range(cnt):
                            PV[a, t] = tmpV[t]
                            PF[a, t] = tmpF[t]
                        PC[a] = cnt
                        alive[b] = False
                        owner[u, w] = -1
                        owner[w, u] = -1
                        for t in range(cnt):
                            if PF[a, t] == 0:
                                owner[PV[a, t], PV[a, (t + 1) % cnt]] = a
                        merged_any = True
                        e = 0
                        continue
                    e += 1
        for t in range(ntri):
            if not alive[t]:
                continue
            for e in range(PC[t]):
                vidx[nvt] = cl[PV[t, e]]
                vbnd[nvt] = PF[t, e]
                nvt += 1
            npc += 1
            voff[npc] = nvt
        poff[k + 1] = npc
    return poff, voff[: npc + 1].copy(), vidx[:nvt].copy(), vbnd[:nvt].copy()


# --------------------------------------------------------------------------
# Flagged Sutherland-Hodgman clipping
# --------------------------------------------------------------------------


@numba.njit(cache=True)
def _clip(ax, ay, ak, n, bx, by, bk, cx, cy, ck, m, dbuf, tol_in, tol_flag):
    """Clip ring (ax, ay, ak)[:n] by the convex CCW ring (cx, cy, ck)[:m].

    ``ak[k]`` / ``ck[c]`` are flag bits of the edge starting at vertex k / c
    (bit 0: on polygon i's boundary, bit 1: on polygon j's boundary).  The
    result is in the a-buffers or, if the second return value is True, in
    the b-buffers.  Returns (n_out, in_b).
    """
    cap = ax.shape[0]
    in_b = False
    sx = ax
    sy = ay
    sk = ak
    tx = bx
    ty = by
    tk = bk
    for c in range(m):
        c1 = c + 1
        if c1 == m:
            c1 = 0
        c0x = cx[c]
        c0y = cy[c]
        ex = cx[c1] - c0x
        ey = cy[c1] - c0y
        elen = math.sqrt(ex * ex + ey * ey)
        if elen == 0.0:
            continue
        inv = 1.0 / elen
        fb = ck[c]
        n_in = 0
        for k in range(n):
            d = (ex * (sy[k] - c0y) - ey * (sx[k] - c0x)) * inv
            dbuf[k] = d
            if d >= -tol_in:
                n_in += 1
        if n_in == 0:
            return 0, in_b
        if n_in == n:
            if fb != 0:
                for k in range(n):
                    k1 = k + 1
                    if k1 == n:
                        k1 = 0
                    if abs(dbuf[k]) <= tol_flag and abs(dbuf[k1]) <= tol_flag:
                        sk[k] = sk[k] | fb
            continue
        out = 0
        for k in range(n):
            k1 = k + 1
            if k1 == n:
                k1 = 0
            ds = dbuf[k]
            de = dbuf[k1]
            if ds >= -tol_in:
                lab = sk[k]
                if de >= -tol_in:
                    if fb != 0 and abs(ds) <= tol_flag and abs(de) <= tol_flag:
                        lab = lab | fb
                    if out < cap:
                        tx[out] = sx[k]
                        ty[out] = sy[k]
                        tk[out] = lab
                        out += 1
                else:
                    t = ds / (ds - de)
                    if t < 0.0:
                        t = 0.0
                    elif t > 1.0:
                        t = 1.0
                    if out + 1 < cap:
                        tx[out] = sx[k]
                        ty[out] = sy[k]
                        tk[out] = lab
                        out += 1
                        tx[out] = sx[k] + t * (sx[k1] - sx[k])
                        ty[out] = sy[k] + t * (sy[k1] - sy[k])
                        tk[out] = fb
                        out += 1
            elif de >= -tol_in:
                t = ds / (ds - de)
                if t < 0.0:
                    t = 0.0
                elif t > 1.0:
                    t = 1.0
                if out < cap:
                    tx[out] = sx[k] + t * (sx[k1] - sx[k])
                    ty[out] = sy[k] + t * (sy[k1] - sy[k])
                    tk[out] = sk[k]
                    out += 1
        n = out
        if n < 3:
            return 0, in_b
        # swap buffers
        in_b = not in_b
        ux = sx
        uy = sy
        uk = sk
        sx = tx
        sy = ty
        sk = tk
        tx = ux
        ty = uy
        tk = uk
    return n, in_b


@numba.njit(cache=True)
def _area_moments(x, y, n):
    """(area, area*cx, area*cy, perimeter) of ring (x, y)[:n], frame of x, y."""
    x0 = x[0]
    y0 = y[0]
    a2 = 0.0
    sx = 0.0
    sy = 0.0
    per = 0.0
    for k in range(n):
        k1 = k + 1
        if k1 == n:
            k1 = 0
        xa = x[k] - x0
        ya = y[k] - y0
        xb = x[k1] - x0
        yb = y[k1] - y0
        cr = xa * yb - xb * ya
        a2 += cr
        sx += (xa + xb) * cr
        sy += (ya + yb) * cr
        per += math.sqrt((xb - xa) * (xb - xa) + (yb - ya) * (yb - ya))
    area = 0.5 * a2
    if a2 != 0.0:
        return area, area * x0 + sx / 6.0, area * y0 + sy / 6.0, per
    return area, 0.0, 0.0, per


@numba.njit(cache=True)
def _walk_crossings(x, y, k, n, tol_len, cpx, cpy):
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


@numba.njit(cache=True)
def _edge_sums(x, y, k, n):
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


@numba.njit(cache=True)
def _write_region(outf, outi, row, p, area, mx, my, ox, oy, cpx, cpy, ncp, enx, eny, ejx, ejy):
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


@numba.njit(cache=True)
def _shared_segment(ax0, ay0, ax1, ay1, bx0, by0, bx1, by1, tol):
    """Edges a and b are collinear (within tol), opposite, overlapping > tol."""
    dx = ax1 - ax0
    dy = ay1 - ay0
    ln = math.sqrt(dx * dx + dy * dy)
    if ln <= tol:
        return False
    ux = dx / ln
    uy = dy / ln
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


@numba.njit(cache=True)
def _find(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@numba.njit(cache=True)
def _grow_f1(a, n):
    b = np.empty(n, dtype=np.float64)
    b[: a.shape[0]] = a
    return b


@numba.njit(cache=True)
def _grow_i1(a, n):
    b = np.empty(n, dtype=np.int64)
    b[: a.shape[0]] = a
    return b


@numba.njit(cache=True)
def _grow_b1(a, n):
    b = np.empty(n, dtype=np.int8)
    b[: a.shape[0]] = a
    return b


# --------------------------------------------------------------------------
# Main kernel
# --------------------------------------------------------------------------


@numba.njit(cache=True)
def _overlap_kernel(
    px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, pbb,
    dpoff, dvoff, dvidx, dvbnd, qbb, min_area, start, outf, outi, out_n,
):
    """Fill outf/outi from row out_n on, pairs start.. ; returns (next_pair, out_n).

    Stops early (next_pair < n_pairs) when the output arrays are full; the
    caller grows them and calls again from next_pair.
    """
    n_pairs = pair_i.shape[0]
    cap_out = outf.shape[0]
    npoly = offsets.shape[0] - 1
    maxv = 3
    for k in range(npoly):
        nk = offsets[k + 1] - offsets[k]
        if nk > maxv:
            maxv = nk
    wcap = 4 * maxv + 16
    ax = np.empty(wcap)
    ay = np.empty(wcap)
    ak = np.empty(wcap, dtype=np.int8)
    bx = np.empty(wcap)
    by = np.empty(wcap)
    bk = np.empty(wcap, dtype=np.int8)
    dbuf = np.empty(wcap)
    qx = np.empty(maxv)
    qy = np.empty(maxv)
    qk = np.empty(maxv, dtype=np.int8)
    cpx = np.empty(wcap)
    cpy = np.empty(wcap)
    # per-pair store of clipped pieces (general path), grown on demand
    scap = 256
    st_x = np.empty(scap)
    st_y = np.empty(scap)
    st_k = np.empty(scap, dtype=np.int8)
    e_x0 = np.empty(scap)  # edge scratch (interior edges / fragments)
    e_y0 = np.empty(scap)
    e_x1 = np.empty(scap)
    e_y1 = np.empty(scap)
    e_o = np.empty(scap, dtype=np.int64)  # owner piece / region
    e_k = np.empty(scap, dtype=np.int8)
    c_x = np.empty(scap)  # crossing points of a pair
    c_y = np.empty(scap)
    c_r = np.empty(scap, dtype=np.int64)
    pcap = 32
    st_off = np.zeros(pcap + 1, dtype=np.int64)
    st_a = np.empty(pcap)
    st_mx = np.empty(pcap)
    st_my = np.empty(pcap)
    parent = np.empty(pcap, dtype=np.int64)
    reg = np.empty(pcap, dtype=np.int64)
    r_a = np.empty(pcap)
    r_mx = np.empty(pcap)
    r_my = np.empty(pcap)
    r_n = np.empty((pcap, 4))
    rcx = np.empty(scap)
    rcy = np.empty(scap)

    for p in range(start, n_pairs):
        i = pair_i[p]
        j = pair_j[p]
        sx = shift_x[p]
        sy = shift_y[p]
        si = offsets[i]
        ni = offsets[i + 1] - si
        sj = offsets[j]
        nj = offsets[j + 1] - sj
        if ni < 3 or nj < 3:
            continue
        # bounding boxes (j shifted)
        if (
            pbb[i, 2] < pbb[j, 0] + sx
            or pbb[j, 2] + sx < pbb[i, 0]
            or pbb[i, 3] < pbb[j, 1] + sy
            or pbb[j, 3] + sy < pbb[i, 1]
        ):
            continue
        ox = px[si]
        oy = py[si]
        ext = max(
            pbb[i, 2] - pbb[i, 0], pbb[i, 3] - pbb[i, 1], pbb[j, 2] - pbb[j, 0], pbb[j, 3] - pbb[j, 1]
        )
        scale = ext + max(abs(ox), abs(oy)) + max(abs(sx), abs(sy))
        tol_in = _TOL_IN * scale
        tol_flag = _TOL_FLAG * scale
        tol_adj = _TOL_ADJ * scale

        if conv[i] and conv[j]:
            # ---------------- convex x convex fast path
            for t in range(ni):
                ax[t] = px[si + t] - ox
                ay[t] = py[si + t] - oy
                ak[t] = 1
            for t in range(nj):
                qx[t] = px[sj + t] + sx - ox
                qy[t] = py[sj + t] + sy - oy
                qk[t] = 2
            n_out, in_b = _clip(ax, ay, ak, ni, bx, by, bk, qx, qy, qk, nj, dbuf, tol_in, tol_flag)
            if n_out < 3:
                continue
            if in_b:
                rx = bx
                ry = by
                rk = bk
            else:
                rx = ax
                ry = ay
                rk = ak
            area, mx, my, per = _area_moments(rx, ry, n_out)
            if area <= 0.5 * tol_in * per or area <= min_area:
                continue
            ncp = _walk_crossings(rx, ry, rk, n_out, tol_adj, cpx, cpy)
            enx, eny, ejx, ejy = _edge_sums(rx, ry, rk, n_out)
            if out_n >= cap_out:
                return p, out_n
            _write_region(outf, outi, out_n, p, area, mx, my, ox, oy, cpx, cpy, ncp, enx, eny, ejx, ejy)
            out_n += 1
            continue

        # ---------------- general path: convex pieces x convex pieces
        nst = 0
        sused = 0
        for a in range(dpoff[i], dpoff[i + 1]):
            if (
                qbb[a, 2] < pbb[j, 0] + sx
                or pbb[j, 2] + sx < qbb[a, 0]
                or qbb[a, 3] < pbb[j, 1] + sy
                or pbb[j, 3] + sy < qbb[a, 1]
            ):
                continue
            va = dvoff[a]
            na = dvoff[a + 1] - va
            if na < 3:
                continue
            for b in range(dpoff[j], dpoff[j + 1]):
                if (
                    qbb[a, 2] < qbb[b, 0] + sx
                    or qbb[b, 2] + sx < qbb[a, 0]
                    or qbb[a, 3] < qbb[b, 1] + sy
                    or qbb[b, 3] + sy < qbb[a, 1]
                ):
                    continue
                vb = dvoff[b]
                nb_ = dvoff[b + 1] - vb
                if nb_ < 3:
                    continue
                for t in range(na):
                    v = dvidx[va + t]
                    ax[t] = px[v] - ox
                    ay[t] = py[v] - oy
                    ak[t] = dvbnd[va + t]
                for t in range(nb_):
                    v = dvidx[vb + t]
                    qx[t] = px[v] + sx - ox
                    qy[t] = py[v] + sy - oy
                    qk[t] = 2 * dvbnd[vb + t]
                n_out, in_b = _clip(ax, ay, ak, na, bx, by, bk, qx, qy, qk, nb_, dbuf, tol_in, tol_flag)
                if n_out < 3:
                    continue
                if in_b:
                    rx = bx
                    ry = by
                    rk = bk
                else:
                    rx = ax
                    ry = ay
                    rk = ak
                area, mx, my, per = _area_moments(rx, ry, n_out)
                if area <= 0.5 * tol_in * per:
                    continue
                # store the piece
                if sused + n_out > scap:
                    ncap = 2 * (sused + n_out)
                    st_x = _grow_f1(st_x, ncap)
                    st_y = _grow_f1(st_y, ncap)
                    st_k = _grow_b1(st_k, ncap)
                    e_x0 = np.empty(ncap)
                    e_y0 = np.empty(ncap)
                    e_x1 = np.empty(ncap)
                    e_y1 = np.empty(ncap)
                    e_o = np.empty(ncap, dtype=np.int64)
                    e_k = np.empty(ncap, dtype=np.int8)
                    c_x = np.empty(ncap)
                    c_y = np.empty(ncap)
                    c_r = np.empty(ncap, dtype=np.int64)
                    rcx = np.empty(ncap)
                    rcy = np.empty(ncap)
                    scap = ncap
                if nst + 1 > pcap:
                    ncap = 2 * pcap
                    st_off = _grow_i1(st_off, ncap + 1)
                    st_a = _grow_f1(st_a, ncap)
                    st_mx = _grow_f1(st_mx, ncap)
                    st_my = _grow_f1(st_my, ncap)
                    parent = np.empty(ncap, dtype=np.int64)
                    reg = np.empty(ncap, dtype=np.int64)
                    r_a = np.empty(ncap)
                    r_mx = np.empty(ncap)
                    r_my = np.empty(ncap)
                    r_n = np.empty((ncap, 4))
                    pcap = ncap
                for t in range(n_out):
                    st_x[sused + t] = rx[t]
                    st_y[sused + t] = ry[t]
                    st_k[sused + t] = rk[t]
                st_off[nst] = sused
                sused += n_out
                st_off[nst + 1] = sused
                st_a[nst] = area
                st_mx[nst] = mx
                st_my[nst] = my
                nst += 1
        if nst == 0:
            continue
        if nst == 1:
            area = st_a[0]
            if area <= min_area:
                continue
            ncp = _walk_crossings(st_x, st_y, st_k, sused, tol_adj, cpx, cpy)
            enx, eny, ejx, ejy = _edge_sums(st_x, st_y, st_k, sused)
            if out_n >= cap_out:
                return p, out_n
            _write_region(outf, outi, out_n, p, area, st_mx[0], st_my[0], ox, oy, cpx, cpy, ncp, enx, eny, ejx, ejy)
            out_n += 1
            continue

        # ---- union-find over pieces sharing an interior segment
        for q in range(nst):
            parent[q] = q
        ne = 0
        for q in range(nst):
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
                e_x0[ne] = x0
                e_y0[ne] = y0
                e_x1[ne] = x1
                e_y1[ne] = y1
                e_o[ne] = q
                ne += 1
        for e1 in range(ne):
            q1 = e_o[e1]
            for e2 in range(e1 + 1, ne):
                q2 = e_o[e2]
                if q1 == q2:
                    continue
                r1 = _find(parent, q1)
                r2 = _find(parent, q2)
                if r1 == r2:
                    continue
                if _shared_segment(
                    e_x0[e1], e_y0[e1], e_x1[e1], e_y1[e1], e_x0[e2], e_y0[e2], e_x1[e2], e_y1[e2], tol_adj
                ):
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
            return p, out_n
        for r in range(nreg):
            if r_a[r] <= min_area:
                continue
            ncp = 0
            for t in range(ncr):
                if c_r[t] == r:
                    rcx[ncp] = c_x[t]
                    rcy[ncp] = c_y[t]
                    ncp += 1
            _write_region(
                outf, outi, out_n, p, r_a[r], r_mx[r], r_my[r], ox, oy, rcx, rcy, ncp,
                r_n[r, 0], r_n[r, 1], r_n[r, 2], r_n[r, 3],
            )
            out_n += 1
    return n_pairs, out_n


# --------------------------------------------------------------------------
# Python launchers
# --------------------------------------------------------------------------


def _f64(a):
    return np.ascontiguousarray(a, dtype=np.float64)


def _i64(a):
    return np.ascontiguousarray(a, dtype=np.int64)


def decompose_polygons(px, py, offsets, is_convex=None) -> Decomposition:
    """Convex decomposition (ear clipping + Hertel-Mehlhorn) of every polygon.

    Convex polygons (``is_convex[k]``, computed if None) are one piece.
    Exactly duplicated consecutive vertices and exactly collinear vertices
    of concave polygons are dropped first (the pieces still cover the same
    region).  Pieces reference vertex indices, so the result stays valid
    under rigid motions of the polygons.
    """
    px = _f64(px)
    py = _f64(py)
    offsets = _i64(offsets)
    if is_convex is None:
        is_convex = polygon_is_convex(px, py, offsets)
    conv = np.ascontiguousarray(is_convex, dtype=np.bool_)
    return Decomposition(*_decompose_kernel(px, py, offsets, conv))


def _empty_decomposition(npoly):
    return Decomposition(
        np.zeros(npoly + 1, np.int64), np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int8)
    )


def overlap_regions(
    px,
    py,
    offsets,
    pair_i,
    pair_j,
    shift_x,
    shift_y,
    is_convex=None,
    min_area=0.0,
    decomposition=None,
) -> OverlapRegions:
    """Overlap regions of polygon pairs (i, j + shift); see module docstring.

    ``shift_x, shift_y`` may be arrays (one per pair) or scalars.
    ``is_convex`` (bool per polygon) selects the convex fast path; it is
    computed with :func:`polygon_is_convex` if None.  ``decomposition`` (from
    :func:`decompose_polygons` on the same vertex layout) is computed if None
    and only needed when a pair involves a concave polygon.  Regions with
    area <= ``min_area`` are dropped.
    """
    px = _f64(px)
    py = _f64(py)
    offsets = _i64(offsets)
    pair_i = _i64(pair_i)
    pair_j = _i64(pair_j)
    n_pairs = pair_i.shape[0]
    shift_x = _f64(np.broadcast_to(np.asarray(shift_x, dtype=np.float64), (n_pairs,)))
    shift_y = _f64(np.broadcast_to(np.asarray(shift_y, dtype=np.float64), (n_pairs,)))
    npoly = offsets.shape[0] - 1
    if pair_j.shape[0] != n_pairs:
        raise ValueError("pair_i and pair_j must have the same length")
    if n_pairs and (min(pair_i.min(), pair_j.min()) < 0 or max(pair_i.max(), pair_j.max()) >= npoly):
        raise IndexError("pair index out of range")
    if is_convex is None:
        conv = polygon_is_convex(px, py, offsets)
    else:
        conv = np.ascontiguousarray(is_convex, dtype=np.bool_)
        if conv.shape != (npoly,):
            raise ValueError("is_convex must have one entry per polygon")
    if decomposition is None:
        if n_pairs and not (conv[pair_i].all() and conv[pair_j].all()):
            decomposition = decompose_polygons(px, py, offsets, conv)
        else:
            decomposition = _empty_decomposition(npoly)
    dpoff, dvoff, dvidx, dvbnd = (np.ascontiguousarray(a) for a in decomposition)
    if dpoff.shape[0] != npoly + 1:
        raise ValueError("decomposition does not match offsets")
    pbb = _poly_bboxes(px, py, offsets)
    qbb = _piece_bboxes(px, py, dvoff, dvidx)
    cap = max(16, n_pairs + n_pairs // 8)
    outf = np.empty((cap, _NFIELDS_F))
    outi = np.empty((cap, 2), dtype=np.int64)
    start = 0
    n = 0
    while True:
        start, n = _overlap_kernel(
            px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, pbb,
            dpoff, dvoff, dvidx, dvbnd, qbb, float(min_area), start, outf, outi, n,
        )
        if start >= n_pairs:
            break
        cap *= 2
        of = np.empty((cap, _NFIELDS_F))
        oi = np.empty((cap, 2), dtype=np.int64)
        of[:n] = outf[:n]
        oi[:n] = outi[:n]
        outf, outi = of, oi
    cols = [np.ascontiguousarray(outf[:n, f]) for f in range(_NFIELDS_F)]
    return OverlapRegions(
        pair=outi[:n, 0].copy(),
        area=cols[0],
        cx=cols[1],
        cy=cols[2],
        n_points=outi[:n, 1].copy(),
        chord_x0=cols[3],
        chord_y0=cols[4],
        chord_x1=cols[5],
        chord_y1=cols[6],
        chord=cols[7],
        edge_nx=cols[8],
        edge_ny=cols[9],
        edge_jx=cols[10],
        edge_jy=cols[11],
    )


def overlap_regions_shapely(px, py, offsets, pair_i, pair_j, shift_x, shift_y, min_area=0.0):
    """Batched shapely reference: (pair, area, cx, cy) per overlap region.

    ``shapely.intersection`` on geometry arrays, then multipolygons and
    collections exploded into polygons with area > ``min_area``.  Used by
    the tests and the benchmark; no crossing points or normals.
    """
    import shapely

    px = np.asarray(px, dtype=np.float64)
    py = np.asarray(py, dtype=np.float64)
    offsets = np.asarray(offsets, dtype=np.int64)
    pair_i = np.asarray(pair_i, dtype=np.int64)
    pair_j = np.asarray(pair_j, dtype=np.int64)
    n_pairs = pair_i.shape[0]
    sx = np.broadcast_to(np.asarray(shift_x, dtype=np.float64), (n_pairs,))
    sy = np.broadcast_to(np.asarray(shift_y, dtype=np.float64), (n_pairs,))
    polys = _shapely_polygons(px, py, offsets)
    gi = polys[pair_i]
    gj = polys[pair_j]
    moved = (sx != 0) | (sy != 0)
    if moved.any():
        gj = gj.copy()
        idx = np.nonzero(moved)[0]
        gj[idx] = _shapely_translate(gj[idx], sx[idx], sy[idx])
    inter = shapely.intersection(gi, gj)
    parts, index = shapely.get_parts(inter, return_index=True)
    area = shapely.area(parts)
    keep = (shapely.get_type_id(parts) == 3) & (area > min_area)
    parts = parts[keep]
    c = shapely.get_coordinates(shapely.centroid(parts))
    return index[keep], area[keep], c[:, 0].copy(), c[:, 1].copy()


def _shapely_polygons(px, py, offsets):
    import shapely

    n = np.diff(offsets)
    npoly = n.shape[0]
    # close the rings
    tot = px.shape[0] + npoly
    idx = np.arange(tot) - np.repeat(np.arange(npoly), n + 1)
    last = np.cumsum(n + 1) - 1
    idx[last] = offsets[:-1]
    coords = np.stack([px[idx], py[idx]], axis=1)
    ring_index = np.repeat(np.arange(npoly), n + 1)
    rings = shapely.linearrings(coords, indices=ring_index)
    return shapely.polygons(rings)


def _shapely_translate(geoms, sx, sy):
    import shapely

    coords, index = shapely.get_coordinates(geoms, return_index=True), None
    counts = shapely.get_num_coordinates(geoms)
    coords = coords + np.repeat(np.stack([sx, sy], axis=1), counts, axis=0)
    return shapely.set_coordinates(geoms.copy(), coords)
