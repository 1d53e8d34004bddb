"""Convex decomposition of simple polygons (ear clipping + Hertel-Mehlhorn).

Used by the narrow phase (:mod:`floesim.geometry.overlap`) for degenerate pairs with a
concave polygon: the pieces of both polygons are clipped pairwise and the
clipped pieces regrouped into regions (:mod:`floesim.geometry.region_assembly`).

A polygon is cleaned (exact duplicates and vertices turning by less than
1e-12 rad dropped), ear-clipped into triangles (every vertex is tested
against a candidate ear with a tolerance, so a vertex on a new diagonal
cannot make a T-junction between pieces), and triangles are merged across
diagonals while both ends stay strictly convex (Hertel-Mehlhorn): ~5.9
pieces, ~2.5 us for a 15-vertex star.  Pieces are *vertex indices* into the
flat vertex arrays, so they stay valid under rigid motions of the polygons
(:class:`floesim.geometry.shape_cache.ShapeCache` keeps them per floe shape).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

__all__ = ["Decomposition", "polygon_is_convex", "decompose_polygons", "decompose_kernel", "empty_decomposition"]

_CONVEX_TOL = 1e-12  # relative turn tolerance in polygon_is_convex
_CLEAN_SIN = 1e-12  # decomposition: drop vertices turning by less (nearly collinear)
_DEC_SIN = 1e-8  # decomposition: ears and merged pieces turn by more at each vertex
_DEC_NEAR = 1e-10  # decomposition: no vertex within this x edge length of an ear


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
def _cross3(px, py, a, b, c):
    return (px[b] - px[a]) * (py[c] - py[b]) - (py[b] - py[a]) * (px[c] - px[b])


@numba.njit(cache=True)
def _turn(px, py, a, b, c):
    """(cross, |ab|^2 |bc|^2) of the turn a -> b -> c."""
    e1x = px[b] - px[a]
    e1y = py[b] - py[a]
    e2x = px[c] - px[b]
    e2y = py[c] - py[b]
    return e1x * e2y - e1y * e2x, (e1x * e1x + e1y * e1y) * (e2x * e2x + e2y * e2y)


@numba.njit(cache=True)
def _strict_left(px, py, a, b, c):
    """a -> b -> c turns left by more than ~_DEC_SIN radians."""
    cr, l2 = _turn(px, py, a, b, c)
    return cr > 0.0 and cr * cr > _DEC_SIN * _DEC_SIN * l2


@numba.njit(cache=True)
def _near_tri(px, py, a, b, c, w):
    """w inside the CCW triangle (a, b, c), on it, or within _DEC_NEAR x edge
    length outside one of its edges."""
    xw = px[w]
    yw = py[w]
    ex = px[b] - px[a]
    ey = py[b] - py[a]
    if ex * (yw - py[a]) - ey * (xw - px[a]) < -_DEC_NEAR * (ex * ex + ey * ey):
        return False
    ex = px[c] - px[b]
    ey = py[c] - py[b]
    if ex * (yw - py[b]) - ey * (xw - px[b]) < -_DEC_NEAR * (ex * ex + ey * ey):
        return False
    ex = px[a] - px[c]
    ey = py[a] - py[c]
    if ex * (yw - py[c]) - ey * (xw - px[c]) < -_DEC_NEAR * (ex * ex + ey * ey):
        return False
    return True


@numba.njit(cache=True)
def decompose_kernel(px, py, offsets, conv, need):
    """Pieces of the polygons with need[k] (the others get no piece)."""
    npoly = offsets.shape[0] - 1
    maxn = 3
    np_ub = 0
    nv_ub = 0
    for k in range(npoly):
        n = offsets[k + 1] - offsets[k]
        if n > maxn:
            maxn = n
        if not need[k]:
            continue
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
    lx = np.empty(maxn)  # cleaned ring, coordinates relative to its polygon's first vertex
    ly = np.empty(maxn)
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
        if not need[k]:
            poff[k + 1] = npc
            continue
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
                cr, l2 = _turn(px, py, a, b, c)
                if dup or cr * cr <= _CLEAN_SIN * _CLEAN_SIN * l2:
                    for u in range(t, m - 1):
                        cl[u] = cl[u + 1]
                    m -= 1
                    changed = True
                else:
                    t += 1
        if m < 3:
            poff[k + 1] = npc
            continue
        # ---- ear clipping on positions 0..m-1 of cl (local coordinates lx, ly)
        for t in range(m):
            lx[t] = px[cl[t]] - px[s]
            ly[t] = py[cl[t]] - py[s]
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
                if _strict_left(lx, ly, p, vv, q):
                    ear = True
                    # triangle bbox, padded: cheap rejection of far vertices
                    pad = _DEC_NEAR * (
                        abs(lx[vv] - lx[p]) + abs(ly[vv] - ly[p]) + abs(lx[q] - lx[vv]) + abs(ly[q] - ly[vv])
                    )
                    tx0 = min(lx[p], lx[vv], lx[q]) - pad
                    tx1 = max(lx[p], lx[vv], lx[q]) + pad
                    ty0 = min(ly[p], ly[vv], ly[q]) - pad
                    ty1 = max(ly[p], ly[vv], ly[q]) + pad
                    w = nxt[q]
                    while w != p:
                        # every vertex is tested (not only reflex ones), with a
                        # tolerance: a vertex on or next to the new diagonal
                        # (collinear vertices, e.g. a comb's base line) would
                        # make a T-junction between pieces
                        xw = lx[w]
                        yw = ly[w]
                        if xw < tx0 or xw > tx1 or yw < ty0 or yw > ty1:
                            w = nxt[w]
                            continue
                        same = (
                            (xw == lx[p] and yw == ly[p])
                            or (xw == lx[vv] and yw == ly[vv])
                            or (xw == lx[q] and yw == ly[q])
                        )
                        if (not same) and _near_tri(lx, ly, p, vv, q, w):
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
                    c = _cross3(lx, ly, prv[w], w, nxt[w])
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
                    # strictly convex (by more than _DEC_SIN): pieces have no
                    # ~180-degree vertices, so a piece meets any line through one
                    # of its edges only near that edge (keeps the SH edge flags
                    # exact; see _clip)
                    if _strict_left(lx, ly, pu, u, xu) and _strict_left(lx, ly, yw, w, zw):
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


def decompose_polygons(px, py, offsets, is_convex=None) -> Decomposition:
    """Convex decomposition (ear clipping + Hertel-Mehlhorn) of every polygon.

    Convex polygons (``is_convex[k]``, computed if None) are one piece.
    Duplicated consecutive vertices and vertices of concave polygons where
    the boundary turns by less than 1e-12 rad are dropped first (the pieces
    cover the polygon up to that tolerance).  Every piece is strictly convex
    (turn > 1e-8 rad at each vertex).  Pieces reference vertex indices, so the result stays valid
    under rigid motions of the polygons.
    """
    px = np.ascontiguousarray(px, dtype=np.float64)
    py = np.ascontiguousarray(py, dtype=np.float64)
    offsets = np.ascontiguousarray(offsets, dtype=np.int64)
    if is_convex is None:
        is_convex = polygon_is_convex(px, py, offsets)
    conv = np.ascontiguousarray(is_convex, dtype=np.bool_)
    return Decomposition(*decompose_kernel(px, py, offsets, conv, np.ones(conv.shape[0], dtype=np.bool_)))


def empty_decomposition(npoly: int) -> Decomposition:
    """No pieces for any of ``npoly`` polygons."""
    return Decomposition(
        np.zeros(npoly + 1, np.int64), np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int8)
    )
