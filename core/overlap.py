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
is_convex=None, min_area=0.0, decomposition=None, method="auto")
-> OverlapRegions``
    One row per connected overlap *region* (two concave polygons can overlap
    in several disjoint regions).  Rows are ordered by pair index.
``polygon_is_convex(px, py, offsets) -> bool array`` (njit)
``decompose_polygons(px, py, offsets, is_convex=None) -> Decomposition``
    Convex pieces of every polygon as *vertex indices*; they are invariant
    under rigid motions, so a caller whose floes move rigidly can compute
    them once and pass ``decomposition=`` on every step (only used for
    degenerate concave pairs with the default method).
``overlap_regions_shapely(...)``: batched shapely reference (tests, bench).

Fields of :class:`OverlapRegions` (flat arrays, one entry per region)
----------------------------------------------------------------------
``pair``       int64, index into the pair list.
``area``       m², > ``min_area``.
``cx, cy``     region centroid, world frame (that of polygon i; polygon j is
               the one translated by the shift).  Points below likewise.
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
               region that are farthest apart (NaN if ``n_points < 2``),
               ordered lexicographically: x0 < x1, or x0 == x1 and y0 <= y1.
``chord``      their distance (NaN if ``n_points < 2``).
``edge_nx, edge_ny``  sum over the region's boundary edges lying on polygon
               i's boundary of (edge length x outward unit normal of i).
``edge_jx, edge_jy``  the same for edges on polygon j's boundary (normal of j).
               An edge lying on both boundaries counts in both sums.  When no
               edge lies on both, ``edge_n + edge_j = 0`` (closed boundary).

Method and why (measured on this machine, one core, numba 0.68, shapely 2.2,
``benchmarks/bench_overlap.py`` -> ``benchmarks/results/overlap.json``; random
overlapping pairs of 10-20-vertex, ~1 km polygons at world coordinates ~3e4 m)
--------------------------------------------------------------------------
* convex x convex: Sutherland-Hodgman (SH) clipping of i by the half-planes
  of j, each output edge carrying two flag bits (lies on i's boundary / on
  j's boundary).  The flags give the edge-normal sums and the crossing
  points (flag changes along the clipped ring) in the same pass.  Clip edges
  whose half-plane contains the running bounding box are skipped; when a
  clip line cuts the (convex) ring in two places the kept run is copied
  without per-vertex branching.  ~0.9 M pairs/s (1.0 M with ``is_convex``
  given) vs ~51 k pairs/s for batched shapely (``shapely.intersection`` on
  geometry arrays, explode, area + centroid only, construction not
  counted): ~18x.  A textbook area-only SH loop does ~1.7 M pairs/s on the
  same pairs; the rest is the flags, crossing points, normals, tolerances.
  (Boundary tracing, below, does ~0.7 M pairs/s on these convex pairs.)
* a pair with a concave polygon, generic (the usual case): direct boundary
  tracing in the manner of Greiner-Hormann.  All edge-edge crossings
  (bounding-box culled) with their parameters along both rings; sort along
  each ring; entries of i into j and exits alternate along both rings; each
  unvisited entry starts a region ring: follow i to the next crossing, then
  j to the next, ... back to the start (the intersection of two simple
  polygons has no holes, so every traced ring is one region).  The visited
  crossings are the region's crossing points; area, moments and normal sums
  are accumulated along the way.  No crossing: one ring inside the other
  (point-in-polygon) or disjoint.  The tracer gives up (-> next item) on
  anything degenerate: a crossing within 1e-9 (relative) of an edge end,
  nearly parallel edges (|sin| < 1e-6) that are not clearly apart, an odd
  number of crossings or in/out not alternating.
  0.43-0.56 M pairs/s (over runs on a shared machine) on random
  star-shaped 10-20-vertex pairs (none degenerate) vs ~30 k pairs/s for
  batched shapely: 14-18x.
* degenerate pairs with a concave polygon (touching or collinear
  overlapping edges, a vertex on the other's edge, identical polygons...):
  convex decomposition.  The polygons involved are decomposed (ear
  clipping, then Hertel-Mehlhorn merging into strictly convex pieces; ~5.9
  pieces, ~2.5 us for a 15-vertex star) and piece x piece (bounding-box
  culled) is clipped with the flagged SH; clipped pieces are grouped into
  regions by union-find over pieces sharing an interior boundary segment of
  positive length (an edge with neither flag, i.e. on a piece diagonal,
  collinear with an oppositely directed one of another piece and
  overlapping it); area and first moments are summed per region; crossing
  points are where a region-boundary fragment of one kind (on i / on j /
  on both) ends and no fragment of the same kind continues.  SH with a
  closed half-plane test handles every coincidence without special cases.
  ~78 k pairs/s on the star pairs when forced (``method="pieces"``,
  decomposition included), ~120 k pairs/s with a cached decomposition:
  2.6x / 4x shapely; this path was the first implementation and is kept as
  the robust fallback.  Per pair (~15 piece clips): clipping ~5 us,
  grouping ~1.7 us, crossings and output ~1 us.  Grid-aligned L/U/comb
  pairs (6-12 vertices, 40 % of them degenerate): ~0.47 M pairs/s with the
  default method vs ~66 k pairs/s for shapely.

Robustness conventions
----------------------
All tolerances are relative to ``S = pair extent + |world coordinates| +
|shift|``: a vertex within ``4e-15 S`` of a clip line counts as inside; a
clipped piece whose mean width (2 area / L1 perimeter) is below about that
is a degenerate sliver and dropped (so polygons that only touch give no
region, never a NaN); a kept edge within ``4e-14 S`` of a boundary line of
the other polygon is flagged as lying on it; pieces sharing a diagonal are
matched within ``1e-12 S``.  Areas are exact to ~``1e-14 S x perimeter``
(test: 1e-9 relative vs shapely).  Polygons with fewer than 3 vertices
give no regions.  In degenerate configurations the crossing points follow
the definition above: a stretch where the two boundaries coincide adds its
two end points (e.g. two equal-height overlapping rectangles: 4 points).

Limitations: polygons must be simple and counter-clockwise (a clockwise
polygon gives no or wrong regions, a self-intersecting one wrong areas, a
NaN vertex meaningless (but finite) rows; no error is raised); passing ``is_convex=True`` for a
concave polygon gives wrong results.  The kernels are serial (one thread); pairs are independent, so a
caller may split the pair list across processes.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from .parallel import parallel_chunks

__all__ = [
    "OverlapRegions",
    "Decomposition",
    "overlap_regions",
    "polygon_is_convex",
    "decompose_polygons",
    "overlap_regions_shapely",
]

# Relative tolerances (multiplied by the pair scale S, see module docstring).
_TOL_IN = 4e-15  # closed half-plane test slack; sliver (mean width) threshold
_TOL_FLAG = 4e-14  # "edge lies on the other polygon's boundary line"
_TOL_ADJ = 1e-12  # shared-diagonal test, zero-length edges, point matching
_CONVEX_TOL = 1e-12  # relative turn tolerance in polygon_is_convex
_CLEAN_SIN = 1e-12  # decomposition: drop vertices turning by less (nearly collinear)
_DEC_SIN = 1e-8  # decomposition: ears and merged pieces turn by more at each vertex
_DEC_NEAR = 1e-10  # decomposition: no vertex within this x edge length of an ear
_GH_EPS_T = 1e-9  # boundary tracing: intersection this close to an edge end -> degenerate
_GH_EPS_PAR = 1e-6  # boundary tracing: |sin| of edge angle below -> parallel, check separation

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


def _poly_bboxes(px, py, offsets):
    """Bounding boxes of whole polygons: each is its own single piece."""
    return _piece_bboxes(px, py, offsets, np.arange(px.shape[0], dtype=np.int64))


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
def _decompose_kernel(px, py, offsets, conv, need):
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


# --------------------------------------------------------------------------
# Flagged Sutherland-Hodgman clipping
# --------------------------------------------------------------------------


@numba.njit(cache=True)
def _clip(W, K, n, cx, cy, ck, m, dbuf, tol_in, tol_flag):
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


@numba.njit(cache=True)
def _area_moments(x, y, n):
    """(area, area*cx, area*cy, L1 perimeter) of ring (x, y)[:n], frame of x, y."""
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
        per += abs(xb - xa) + abs(yb - ya)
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


@numba.njit(cache=True)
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
def _grow_f2(a, n):
    b = np.empty((n, a.shape[1]), dtype=np.float64)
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
# Direct boundary tracing for generic pairs (Greiner-Hormann style)
# --------------------------------------------------------------------------


@numba.njit(cache=True)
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


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def _trace_regions(ax, ay, ni, bx, by, nj, tol_len, ebb, ix_f, ix_i, ordA, ordB, posA, posB, vis, rg, rc, cpx, cpy):
    """Overlap regions of rings a (ni) and b (nj) by tracing their boundaries.

    For generic configurations only: returns -1 as soon as anything is
    degenerate (an intersection within _GH_EPS_T of an edge end, nearly
    parallel edges that are not clearly apart, inconsistent in/out order),
    and the caller then uses the convex-piece path.  Returns -2 if the
    scratch arrays are too small (caller grows them and retries), else the
    number of regions R: ``rg[r] = (2 area, 6 Sx, 6 Sy, L1 perimeter, enx,
    eny, ejx, ejy, ., ., ox, oy)`` (moments about the ring origin (ox, oy))
    and crossing points ``cpx, cpy[rc[r, 0]:rc[r, 1]]``.
    """
    cap = ix_f.shape[0]
    rcap = rg.shape[0]
    for e in range(nj):
        e1 = e + 1
        if e1 == nj:
            e1 = 0
        ebb[e, 0] = min(bx[e], bx[e1]) - tol_len
        ebb[e, 1] = min(by[e], by[e1]) - tol_len
        ebb[e, 2] = max(bx[e], bx[e1]) + tol_len
        ebb[e, 3] = max(by[e], by[e1]) + tol_len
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
        rl = abs(rx) + abs(ry)
        for b in range(nj):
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
    if k & 1:
        return -1
    # order of the intersections along each ring (insertion sort, k is small)
    for q in range(k):
        ordA[q] = q
        ordB[q] = q
    for q in range(1, k):
        v = ordA[q]
        key = ix_f[v, 0]
        r = q - 1
        while r >= 0 and ix_f[ordA[r], 0] > key:
            ordA[r + 1] = ordA[r]
            r -= 1
        ordA[r + 1] = v
        v = ordB[q]
        key = ix_f[v, 1]
        r = q - 1
        while r >= 0 and ix_f[ordB[r], 1] > key:
            ordB[r + 1] = ordB[r]
            r -= 1
        ordB[r + 1] = v
    for q in range(k):
        q1 = q + 1 if q + 1 < k else 0
        if ix_i[ordA[q], 2] == ix_i[ordA[q1], 2] or ix_i[ordB[q], 2] == ix_i[ordB[q1], 2]:
            return -1  # entries and exits must alternate along both rings
        posA[ordA[q]] = q
        posB[ordB[q]] = q
        vis[q] = False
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
            # along ring a (inside b)
            nx = ordA[posA[cur] + 1 if posA[cur] + 1 < k else 0]
            e = ix_i[cur, 0]
            if not (ix_i[nx, 0] == e and ix_f[nx, 0] > ix_f[cur, 0]):
                while True:
                    e = e + 1 if e + 1 < ni else 0
                    _acc_point(acc, ax[e] - xr, ay[e] - yr, 1)
                    if e == ix_i[nx, 0]:
                        break
            _acc_point(acc, ix_f[nx, 2] - xr, ix_f[nx, 3] - yr, 1)
            if vis[nx] or ix_i[nx, 2] != 0:
                return -1
            vis[nx] = True
            cpx[ncp] = ix_f[nx, 2]
            cpy[ncp] = ix_f[nx, 3]
            ncp += 1
            # along ring b (inside a)
            nb = ordB[posB[nx] + 1 if posB[nx] + 1 < k else 0]
            e = ix_i[nx, 1]
            if not (ix_i[nb, 1] == e and ix_f[nb, 1] > ix_f[nx, 1]):
                while True:
                    e = e + 1 if e + 1 < nj else 0
                    _acc_point(acc, bx[e] - xr, by[e] - yr, 2)
                    if e == ix_i[nb, 1]:
                        break
            _acc_point(acc, ix_f[nb, 2] - xr, ix_f[nb, 3] - yr, 2)
            cur = nb
            if cur == s0:
                break
            steps += 1
            if vis[cur] or ix_i[cur, 2] == 0 or steps > k:
                return -1
        rc[nring, 1] = ncp
        nring += 1
    return nring


# --------------------------------------------------------------------------
# Main kernel
# --------------------------------------------------------------------------


@numba.njit(cache=True)
def _overlap_kernel(
    px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, pbb,
    dpoff, dvoff, dvidx, dvbnd, qbb, min_area, start, stop, outf, outi, out_n,
    use_trace, have_dec, pending,
):
    """Fill outf/outi from row out_n on, pairs start..stop-1; returns (next_pair, out_n).

    Stops early (next_pair < stop) when the output arrays are full; the
    caller grows them and calls again from next_pair.  Pairs with a concave
    polygon are first tried by boundary tracing (if use_trace); degenerate
    ones go to the convex-piece path, or, without a decomposition
    (have_dec False), are flagged in ``pending`` for a second call.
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
    W = np.empty((4, wcap))  # two SH ping-pong buffers (x, y rows)
    K = np.empty((2, wcap), dtype=np.int8)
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
    e_ux = np.empty(scap)
    e_uy = np.empty(scap)
    e_ln = np.empty(scap)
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
    st_bb = np.empty((pcap, 4))  # piece bounding boxes (+ tol_adj)
    ie_start = np.empty(pcap + 1, dtype=np.int64)  # interior edges of piece q
    rcx = np.empty(scap)
    rcy = np.empty(scap)
    # boundary-tracing scratch (grown on demand)
    gax = np.empty(maxv)
    gay = np.empty(maxv)
    gbx = np.empty(maxv)
    gby = np.empty(maxv)
    ebb = np.empty((maxv, 4))
    icap = 64
    ix_f = np.empty((icap, 4))
    ix_i = np.empty((icap, 3), dtype=np.int64)
    ordA = np.empty(icap, dtype=np.int64)
    ordB = np.empty(icap, dtype=np.int64)
    posA = np.empty(icap, dtype=np.int64)
    posB = np.empty(icap, dtype=np.int64)
    vis = np.empty(icap, dtype=np.bool_)
    rg = np.empty((icap, 12))
    rc = np.empty((icap, 2), dtype=np.int64)
    gcx = np.empty(icap)
    gcy = np.empty(icap)

    for p in range(start, stop):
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
                W[0, t] = px[si + t] - ox
                W[1, t] = py[si + t] - oy
                K[0, t] = 1
            for t in range(nj):
                qx[t] = px[sj + t] + sx - ox
                qy[t] = py[sj + t] + sy - oy
                qk[t] = 2
            n_out, rb = _clip(W, K, ni, qx, qy, qk, nj, dbuf, tol_in, tol_flag)
            if n_out < 3:
                continue
            rx = W[2 * rb]
            ry = W[2 * rb + 1]
            rk = K[rb]
            area, mx, my, per = _area_moments(rx, ry, n_out)
            if not (area > 0.5 * tol_in * per and area > min_area):  # also drops NaN
                continue
            ncp = _walk_crossings(rx, ry, rk, n_out, tol_adj, cpx, cpy)
            enx, eny, ejx, ejy = _edge_sums(rx, ry, rk, n_out)
            if out_n >= cap_out:
                return p, out_n
            _write_region(outf, outi, out_n, p, area, mx, my, ox, oy, cpx, cpy, ncp, enx, eny, ejx, ejy)
            out_n += 1
            continue

        if use_trace:
            # ---------------- generic pair: trace the two boundaries directly
            for t in range(ni):
                gax[t] = px[si + t] - ox
                gay[t] = py[si + t] - oy
            for t in range(nj):
                gbx[t] = px[sj + t] + sx - ox
                gby[t] = py[sj + t] + sy - oy
            while True:
                nring = _trace_regions(
                    gax, gay, ni, gbx, gby, nj, tol_adj, ebb, ix_f, ix_i, ordA, ordB, posA, posB, vis, rg, rc, gcx, gcy
                )
                if nring != -2:
                    break
                icap *= 2
                ix_f = np.empty((icap, 4))
                ix_i = np.empty((icap, 3), dtype=np.int64)
                ordA = np.empty(icap, dtype=np.int64)
                ordB = np.empty(icap, dtype=np.int64)
                posA = np.empty(icap, dtype=np.int64)
                posB = np.empty(icap, dtype=np.int64)
                vis = np.empty(icap, dtype=np.bool_)
                rg = np.empty((icap, 12))
                rc = np.empty((icap, 2), dtype=np.int64)
                gcx = np.empty(icap)
                gcy = np.empty(icap)
            if nring >= 0:
                nkeep = 0
                for r in range(nring):
                    area = 0.5 * rg[r, 0]
                    if area > 0.5 * tol_in * rg[r, 3] and area > min_area:
                        nkeep += 1
                if out_n + nkeep > cap_out:
                    return p, out_n
                for r in range(nring):
                    area = 0.5 * rg[r, 0]
                    if not (area > 0.5 * tol_in * rg[r, 3] and area > min_area):
                        continue
                    mx = area * rg[r, 10] + rg[r, 1] / 6.0
                    my = area * rg[r, 11] + rg[r, 2] / 6.0
                    c0 = rc[r, 0]
                    c1 = rc[r, 1]
                    _write_region(
                        outf, outi, out_n, p, area, mx, my, ox, oy, gcx[c0:c1], gcy[c0:c1], c1 - c0,
                        rg[r, 4], rg[r, 5], rg[r, 6], rg[r, 7],
                    )
                    out_n += 1
                continue
        if not have_dec:
            pending[p] = True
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
                    W[0, t] = px[v] - ox
                    W[1, t] = py[v] - oy
                    K[0, t] = dvbnd[va + t]
                for t in range(nb_):
                    v = dvidx[vb + t]
                    qx[t] = px[v] + sx - ox
                    qy[t] = py[v] + sy - oy
                    qk[t] = 2 * dvbnd[vb + t]
                n_out, rb = _clip(W, K, na, qx, qy, qk, nb_, dbuf, tol_in, tol_flag)
                if n_out < 3:
                    continue
                rx = W[2 * rb]
                ry = W[2 * rb + 1]
                rk = K[rb]
                area, mx, my, per = _area_moments(rx, ry, n_out)
                if not (area > 0.5 * tol_in * per):  # sliver (or NaN input)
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
                    e_ux = np.empty(ncap)
                    e_uy = np.empty(ncap)
                    e_ln = np.empty(ncap)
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
                    st_bb = _grow_f2(st_bb, ncap)
                    ie_start = np.empty(ncap + 1, dtype=np.int64)
                    pcap = ncap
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
            continue
        if nst == 1:
            area = st_a[0]
            if not (area > min_area):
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
            return p, out_n
        for r in range(nreg):
            if not (r_a[r] > min_area):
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
    return stop, out_n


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
    Duplicated consecutive vertices and vertices of concave polygons where
    the boundary turns by less than 1e-12 rad are dropped first (the pieces
    cover the polygon up to that tolerance).  Every piece is strictly convex
    (turn > 1e-8 rad at each vertex).  Pieces reference vertex indices, so the result stays valid
    under rigid motions of the polygons.
    """
    px = _f64(px)
    py = _f64(py)
    offsets = _i64(offsets)
    if is_convex is None:
        is_convex = polygon_is_convex(px, py, offsets)
    conv = np.ascontiguousarray(is_convex, dtype=np.bool_)
    return Decomposition(*_decompose_kernel(px, py, offsets, conv, np.ones(conv.shape[0], dtype=np.bool_)))


def _empty_decomposition(npoly):
    return Decomposition(
        np.zeros(npoly + 1, np.int64), np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int8)
    )


# Pairs per parallel chunk: each chunk clips its pairs into its own block of output rows.
_CHUNK = 256  # pairs per parallel chunk (see floesim.parallel)


@numba.njit(cache=True, parallel=True)
def _overlap_chunks(
    px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, pbb,
    dpoff, dvoff, dvidx, dvbnd, qbb, min_area, row0, outf, outi, next_pair, rows,
    use_trace, have_dec, pending,
):
    """Chunk c (pairs ``c * _CHUNK ...``) fills rows ``row0[c]:row0[c + 1]``;
    ``next_pair[c]`` < the chunk's end if its block filled up, ``rows[c]`` the rows written.
    Every chunk writes only its own rows and pairs: any thread count gives the same arrays."""
    n_pairs = pair_i.shape[0]
    for c in numba.prange(next_pair.shape[0]):
        stop = min((c + 1) * _CHUNK, n_pairs)
        r0 = row0[c]
        r1 = row0[c + 1]
        next_pair[c], rows[c] = _overlap_kernel(
            px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, pbb,
            dpoff, dvoff, dvidx, dvbnd, qbb, min_area, c * _CHUNK, stop, outf[r0:r1], outi[r0:r1], 0,
            use_trace, have_dec, pending,
        )


def _serial_rows(args, start, stop, cap, use_trace, have_dec, pending):
    """Rows of pairs ``start:stop`` in one thread, growing the output as needed: (outf, outi, n_rows)."""
    outf = np.empty((cap, _NFIELDS_F))
    outi = np.empty((cap, 2), dtype=np.int64)
    n = 0
    while True:
        start, n = _overlap_kernel(*args, start, stop, outf, outi, n, use_trace, have_dec, pending)
        if start >= stop:
            return outf, outi, n
        cap *= 2
        of = np.empty((cap, _NFIELDS_F))
        oi = np.empty((cap, 2), dtype=np.int64)
        of[:n] = outf[:n]
        oi[:n] = outi[:n]
        outf, outi = of, oi


def _run_kernel(px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, pbb, dec, min_area, use_trace, have_dec):
    """Parallel kernel launch over chunks of pairs; returns (outf, outi, n_rows, pending).

    Rows come out in pair order.  A chunk whose block of rows fills up (a pair
    with many regions) finishes serially with growing buffers.
    """
    n_pairs = pair_i.shape[0]
    dpoff, dvoff, dvidx, dvbnd = dec
    qbb = _piece_bboxes(px, py, dvoff, dvidx)
    pending = np.zeros(n_pairs, dtype=np.bool_)
    args = (px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, pbb, dpoff, dvoff, dvidx, dvbnd, qbb, min_area)
    n_chunks = parallel_chunks(n_pairs, _CHUNK)
    if n_chunks == 0:
        outf, outi, n = _serial_rows(args, 0, n_pairs, max(16, n_pairs + n_pairs // 8), use_trace, have_dec, pending)
        return outf, outi, n, pending
    sizes = np.minimum(_CHUNK, n_pairs - _CHUNK * np.arange(n_chunks))
    row0 = np.zeros(n_chunks + 1, dtype=np.int64)
    np.cumsum(sizes + sizes // 8 + 8, out=row0[1:])
    outf = np.empty((row0[-1], _NFIELDS_F))
    outi = np.empty((row0[-1], 2), dtype=np.int64)
    next_pair = np.empty(n_chunks, dtype=np.int64)
    rows = np.empty(n_chunks, dtype=np.int64)
    _overlap_chunks(*args, row0, outf, outi, next_pair, rows, use_trace, have_dec, pending)
    stops = np.minimum(_CHUNK * (np.arange(n_chunks) + 1), n_pairs)
    parts_f, parts_i = [], []
    for c in range(n_chunks):
        parts_f.append(outf[row0[c]:row0[c] + rows[c]])
        parts_i.append(outi[row0[c]:row0[c] + rows[c]])
        if next_pair[c] < stops[c]:
            of, oi, n = _serial_rows(args, next_pair[c], stops[c], 2 * (row0[c + 1] - row0[c]), use_trace, have_dec,
                                     pending)
            parts_f.append(of[:n])
            parts_i.append(oi[:n])
    outf = np.concatenate(parts_f)
    outi = np.concatenate(parts_i)
    return outf, outi, outf.shape[0], pending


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
    method="auto",
) -> OverlapRegions:
    """Overlap regions of polygon pairs (i, j + shift); see module docstring.

    ``shift_x, shift_y`` may be arrays (one per pair) or scalars.
    ``is_convex`` (bool per polygon) selects the convex fast path; it is
    computed with :func:`polygon_is_convex` if None.  Regions with area <=
    ``min_area`` are dropped.  Pairs with a concave polygon: ``method="auto"``
    traces the two boundaries directly and uses the convex decomposition only
    for degenerate pairs (touching / collinear edges, vertex on an edge, ...);
    ``method="pieces"`` always uses the decomposition.  ``decomposition``
    (from :func:`decompose_polygons` on the same vertex layout) is computed
    when needed (only for the polygons of such pairs) if None.
    """
    if method not in ("auto", "pieces"):
        raise ValueError("method must be 'auto' or 'pieces'")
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
    use_trace = method == "auto"
    if decomposition is None and not use_trace and n_pairs and not (conv[pair_i].all() and conv[pair_j].all()):
        decomposition = decompose_polygons(px, py, offsets, conv)
    have_dec = decomposition is not None
    dec = tuple(np.ascontiguousarray(a) for a in decomposition) if have_dec else _empty_decomposition(npoly)
    if dec[0].shape[0] != npoly + 1:
        raise ValueError("decomposition does not match offsets")
    pbb = _poly_bboxes(px, py, offsets)
    min_area = float(min_area)
    outf, outi, n, pending = _run_kernel(
        px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, pbb, dec, min_area, use_trace, have_dec
    )
    if pending.any():
        # degenerate pairs: convex pieces of just the polygons involved
        idx = np.nonzero(pending)[0]
        need = np.zeros(npoly, dtype=np.bool_)
        need[pair_i[idx]] = True
        need[pair_j[idx]] = True
        dec2 = _decompose_kernel(px, py, offsets, conv, need)
        of2, oi2, n2, _ = _run_kernel(
            px, py, offsets, pair_i[idx], pair_j[idx], shift_x[idx], shift_y[idx], conv, pbb, dec2, min_area,
            False, True,
        )
        oi2 = oi2[:n2].copy()
        oi2[:, 0] = idx[oi2[:, 0]]
        outf = np.concatenate([outf[:n], of2[:n2]])
        outi = np.concatenate([outi[:n], oi2])
        order = np.argsort(outi[:, 0], kind="stable")
        outf = outf[order]
        outi = outi[order]
        n = n + n2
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
    """New geometries: geoms[k] translated by (sx[k], sy[k])."""
    import shapely

    counts = shapely.get_num_coordinates(geoms)
    d = np.repeat(np.stack([sx, sy], axis=1), counts, axis=0)
    return shapely.transform(geoms, lambda c: c + d)
