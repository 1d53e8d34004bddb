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
Method, by job (one module each; measured on this machine, one core,
``benchmarks/bench_overlap.py`` -> ``benchmarks/results/overlap.json``)
-----------------------------------------------------------------------
* convex x convex (the usual case for floes): flagged Sutherland-Hodgman
  clipping of i by the half-planes of j, :mod:`floesim.geometry.convex_clip`
  (~0.9 M pairs/s vs ~51 k pairs/s for batched shapely).
* a pair with a concave polygon, generic: direct boundary tracing,
  :mod:`floesim.geometry.boundary_trace` (~0.5 M pairs/s vs ~30 k for shapely).
* degenerate pairs with a concave polygon (touching or collinear edges, a
  vertex on the other's edge, identical polygons...): the convex pieces of
  both polygons (:mod:`floesim.geometry.convex_pieces`) clipped pairwise and grouped
  into regions, :mod:`floesim.geometry.region_assembly` (~120 k pairs/s with a cached
  decomposition, e.g. :class:`floesim.geometry.shape_cache.ShapeCache`).
This module checks the input, dispatches each pair to its path and runs
chunks of pairs in parallel (:mod:`floesim.geometry.parallel`): rows come out in pair
order, bit-identical for any thread count.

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
NaN vertex meaningless (but finite) rows; no error is raised); passing
``is_convex=True`` for a concave polygon gives wrong results.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from floesim.geometry.boundary_trace import edge_scratch, polygon_chunk_boxes, ring, trace_regions, trace_scratch, write_traced
from floesim.geometry.convex_clip import TOL_ADJ, TOL_FLAG, TOL_IN, boxes_apart, clip, clipped_moments, edge_sums, walk_crossings
from floesim.geometry.convex_pieces import (Decomposition, decompose_kernel, decompose_polygons, empty_decomposition,
                            polygon_is_convex)
from floesim.geometry.parallel import Launcher
from floesim.geometry.region_assembly import piece_regions, piece_scratch, write_region

__all__ = [
    "OverlapRegions",
    "Decomposition",
    "overlap_regions",
    "polygon_is_convex",
    "decompose_polygons",
    "overlap_regions_shapely",
    "polygons_from_rings",
]

_NFIELDS_F = 12  # area cx cy x0 y0 x1 y1 chord enx eny ejx ejy
_CHUNK = 256  # pairs per parallel chunk (see floesim.geometry.parallel)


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


def _polygon_boxes(px, py, offsets):
    """``(boxes, maxv)``: the bounding box ``(x0, y0, x1, y1)`` of every polygon and the largest
    vertex count (at least 3), in one pass over the vertices (parallel over polygons)."""
    npoly = offsets.shape[0] - 1
    bb = np.empty((npoly, 4))
    return bb, max(3, int(_POLYGON_BOXES(npoly, px, py, offsets, bb)))


@numba.njit(cache=True, error_model="numpy")
def _polygon_box_rows(k0, k1, px, py, offsets, bb):
    """Boxes of polygons ``k0:k1`` into ``bb``; returns their largest vertex count."""
    maxv = 0
    for k in range(k0, k1):
        maxv = max(maxv, offsets[k + 1] - offsets[k])
        x0 = np.inf
        y0 = np.inf
        x1 = -np.inf
        y1 = -np.inf
        for v in range(offsets[k], offsets[k + 1]):
            x0 = min(x0, px[v])
            x1 = max(x1, px[v])
            y0 = min(y0, py[v])
            y1 = max(y1, py[v])
        bb[k, 0] = x0
        bb[k, 1] = y0
        bb[k, 2] = x1
        bb[k, 3] = y1
    return maxv


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _polygon_box_chunks(n_chunks, px, py, offsets, bb):
    """:func:`_polygon_box_rows` on chunks of ``_CHUNK`` polygons; returns the largest vertex count."""
    npoly = offsets.shape[0] - 1
    maxv = np.empty(n_chunks, dtype=np.int64)
    for c in numba.prange(n_chunks):
        maxv[c] = _polygon_box_rows(c * _CHUNK, min((c + 1) * _CHUNK, npoly), px, py, offsets, bb)
    return maxv.max()


_POLYGON_BOXES = Launcher(serial_range=_polygon_box_rows, parallel=_polygon_box_chunks, chunk=_CHUNK)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _write_box(bb, q, px, py, voff, vidx):
    """Row ``q`` of ``bb``: (x0, y0, x1, y1) of the vertices ``vidx[voff[q]:voff[q + 1]]``."""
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


@numba.njit(cache=True, error_model="numpy")
def _piece_bboxes(px, py, voff, vidx):
    npc = voff.shape[0] - 1
    bb = np.empty((npc, 4))
    for q in range(npc):
        _write_box(bb, q, px, py, voff, vidx)
    return bb


@numba.njit(cache=True, error_model="numpy")
def _overlap_kernel(
    px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, pbb,
    dpoff, dvoff, dvidx, dvbnd, qbb, coff, cbb, min_area, maxv, start, stop, outf, outi, out_n,
    use_trace, have_dec, pending,
):
    """Fill outf/outi from row out_n on, pairs start..stop-1; returns (next_pair, out_n).

    Stops early (next_pair < stop) when the output arrays are full; the
    caller grows them and calls again from next_pair.  Pairs with a concave
    polygon are first tried by boundary tracing (if use_trace); degenerate
    ones go to the convex-piece path, or, without a decomposition
    (have_dec False), are flagged in ``pending`` for a second call.
    ``maxv`` is the largest vertex count of any polygon.
    """
    cap_out = outf.shape[0]
    wcap = 4 * maxv + 16
    W = np.empty((4, wcap))  # two SH ping-pong buffers (x, y rows)
    K = np.empty((2, wcap), dtype=np.int8)
    dbuf = np.empty(wcap)
    qx = np.empty(maxv)
    qy = np.empty(maxv)
    qk = np.empty(maxv, dtype=np.int8)
    cpx = np.empty(wcap)
    cpy = np.empty(wcap)
    ebb, near_b, nbc, nbb, lst = edge_scratch(maxv)  # boundary tracing
    # Unpacked once, not per pair: every unpacking of a tuple of arrays costs a reference count per array.
    ix_f, ix_i, ord_a, ord_b, pos_a, pos_b, vis, rg, rc, gcx, gcy = trace_scratch(64)
    pscr = piece_scratch(256, 32)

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
        if boxes_apart(pbb, i, pbb, j, sx, sy):
            continue
        ox = px[si]
        oy = py[si]
        ext = max(
            pbb[i, 2] - pbb[i, 0], pbb[i, 3] - pbb[i, 1], pbb[j, 2] - pbb[j, 0], pbb[j, 3] - pbb[j, 1]
        )
        scale = ext + max(abs(ox), abs(oy)) + max(abs(sx), abs(sy))
        tol_in = TOL_IN * scale
        tol_flag = TOL_FLAG * scale
        tol_adj = TOL_ADJ * scale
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
            n_out, rb = clip(W, K, ni, qx, qy, qk, nj, dbuf, tol_in, tol_flag)
            if n_out < 3:
                continue
            rx = W[2 * rb]
            ry = W[2 * rb + 1]
            rk = K[rb]
            area, mx, my, per = clipped_moments(rx, ry, n_out)
            if not (area > 0.5 * tol_in * per and area > min_area):  # also drops NaN
                continue
            ncp = walk_crossings(rx, ry, rk, n_out, tol_adj, cpx, cpy)
            enx, eny, ejx, ejy = edge_sums(rx, ry, rk, n_out)
            if out_n >= cap_out:
                return p, out_n
            write_region(outf, outi, out_n, p, area, mx, my, ox, oy, cpx, cpy, ncp, enx, eny, ejx, ejy)
            out_n += 1
            continue

        if use_trace:
            # ---------------- generic pair: trace the two boundaries directly (relative to (ox, oy))
            ra = ring(si, ni, coff[i], 0.0, 0.0, ox, oy)
            rb = ring(sj, nj, coff[j], sx, sy, ox, oy)
            while True:
                nring = trace_regions(px, py, cbb, ra, px, py, cbb, rb, tol_adj, ebb, near_b, nbc, nbb, lst, ix_f,
                                      ix_i, ord_a, ord_b, pos_a, pos_b, vis, rg, rc, gcx, gcy)
                if nring != -2:
                    break
                ix_f, ix_i, ord_a, ord_b, pos_a, pos_b, vis, rg, rc, gcx, gcy = trace_scratch(2 * ix_f.shape[0])
            if nring >= 0:
                rows = write_traced(rg, rc, gcx, gcy, nring, tol_in, min_area, p, ox, oy, outf, outi, out_n)
                if rows < 0:
                    return p, out_n
                out_n += rows
                continue
        if not have_dec:
            pending[p] = True
            continue
        # ---------------- degenerate pair: convex pieces x convex pieces
        while True:
            rows = piece_regions(px, py, i, j, sx, sy, ox, oy, pbb, dpoff, dvoff, dvidx, dvbnd, qbb, tol_in,
                                 tol_flag, tol_adj, min_area, p, outf, outi, out_n, W, K, dbuf, qx, qy, qk, cpx, cpy,
                                 pscr)
            if rows != -2:
                break
            pscr = piece_scratch(2 * pscr[0][0].shape[0], 2 * pscr[3][0].shape[0])
        if rows < 0:
            return p, out_n
        out_n += rows
    return stop, out_n


# --------------------------------------------------------------------------
# Python launchers
# --------------------------------------------------------------------------


def _f64(a):
    return np.ascontiguousarray(a, dtype=np.float64)


def _i64(a):
    return np.ascontiguousarray(a, dtype=np.int64)


@numba.njit(cache=True, error_model="numpy")
def _indices_within(pair_i, pair_j, n):
    """Whether every pair index is in ``0 .. n - 1`` (one pass instead of four reductions)."""
    for k in range(pair_i.shape[0]):
        if pair_i[k] < 0 or pair_j[k] < 0 or pair_i[k] >= n or pair_j[k] >= n:
            return False
    return True


def _per_pair(a, n_pairs):
    """A scalar or per-pair shift as a contiguous float64 array of ``n_pairs``."""
    if isinstance(a, np.ndarray) and a.shape == (n_pairs,) and a.dtype == np.float64 and a.flags.c_contiguous:
        return a
    return _f64(np.broadcast_to(np.asarray(a, dtype=np.float64), (n_pairs,)))


_ROW_CHUNK = 1024  # rows per parallel chunk of the copy out of the kernel's blocks


@numba.njit(cache=True, error_model="numpy")
def _columns_range(lo, hi, first, row0, outf, outi, cols, pair, n_points):
    """Rows ``lo:hi`` of the packed output copied out of the kernel's row blocks, one array per field:
    block c's ``first[c + 1] - first[c]`` rows from row ``row0[c]`` are packed rows ``first[c]:first[c + 1]``."""
    if lo >= hi:
        return
    c = np.searchsorted(first, lo, side="right") - 1
    for d in range(lo, hi):
        while first[c + 1] <= d:  # past the end of block c (or an empty block)
            c += 1
        s = row0[c] + d - first[c]
        for f in range(outf.shape[1]):
            cols[f, d] = outf[s, f]
        pair[d] = outi[s, 0]
        n_points[d] = outi[s, 1]


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _columns_chunks(n_chunks, first, row0, outf, outi, cols, pair, n_points):
    n = first[first.shape[0] - 1]
    for c in numba.prange(n_chunks):
        _columns_range(c * _ROW_CHUNK, min((c + 1) * _ROW_CHUNK, n), first, row0, outf, outi, cols, pair, n_points)


_COLUMNS = Launcher(serial_range=_columns_range, parallel=_columns_chunks, chunk=_ROW_CHUNK)


def _columns(outf, outi, row0, rows):
    """The rows of the blocks (block c: ``rows[c]`` rows from ``row0[c]``), packed in block order, as one
    contiguous array per field (``cols[f]``) plus the pair and point-count columns."""
    first = np.zeros(rows.shape[0] + 1, np.int64)
    np.cumsum(rows, out=first[1:])
    n = int(first[-1])
    cols = np.empty((outf.shape[1], n))
    pair = np.empty(n, np.int64)
    n_points = np.empty(n, np.int64)
    _COLUMNS(n, first, row0, outf, outi, cols, pair, n_points)
    return cols, pair, n_points


def _packed(outf, outi, row0, rows):
    """The blocks' rows packed in block order (row form, for the degenerate-pair merge)."""
    keep = np.concatenate([np.arange(r0, r0 + r) for r0, r in zip(row0.tolist(), rows.tolist())])
    return outf[keep], outi[keep]


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _overlap_chunks(
    px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, pbb,
    dpoff, dvoff, dvidx, dvbnd, qbb, coff, cbb, min_area, maxv, row0, outf, outi, next_pair, rows,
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
            dpoff, dvoff, dvidx, dvbnd, qbb, coff, cbb, min_area, maxv, c * _CHUNK, stop, outf[r0:r1], outi[r0:r1], 0,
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


def _run_kernel(px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, boxes, dec, runs, min_area, use_trace,
                have_dec):
    """The narrow-phase kernel over all pairs, in parallel chunks of pairs when that pays
    (:data:`_PAIR_ROWS`); returns ``(outf, outi, row0, rows, pending)``: the output rows are blocks,
    block c ``rows[c]`` rows from row ``row0[c]``, in pair order.

    ``boxes``: :func:`_polygon_boxes`; ``runs``: the polygons' edge-run boxes ``(coff, cbb)`` for
    the boundary tracer.
    """
    n_pairs = pair_i.shape[0]
    dpoff, dvoff, dvidx, dvbnd = dec
    # Piece boxes are read only for pairs with a concave polygon.
    qbb = _piece_bboxes(px, py, dvoff, dvidx) if not conv.all() else np.empty((0, 4))
    pending = np.zeros(n_pairs, dtype=np.bool_)
    pbb, maxv = boxes
    args = (px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, pbb, dpoff, dvoff, dvidx, dvbnd, qbb, *runs,
            min_area, maxv)
    return _PAIR_ROWS(n_pairs, args, use_trace, have_dec, pending)


def _pair_rows_serial(lo, hi, args, use_trace, have_dec, pending):
    """Rows of pairs ``lo:hi`` in one thread, as one block (see :func:`_run_kernel`)."""
    outf, outi, n = _serial_rows(args, lo, hi, max(16, (hi - lo) + (hi - lo) // 8), use_trace, have_dec, pending)
    return outf, outi, np.zeros(1, np.int64), np.array([n], np.int64), pending


def _pair_rows_parallel(n_chunks, args, use_trace, have_dec, pending):
    """Rows of all pairs on ``n_chunks`` chunks of ``_CHUNK`` pairs, one block each (see :func:`_run_kernel`).

    A chunk whose block of rows fills up (a pair with many regions) finishes
    serially with growing buffers.
    """
    n_pairs = pending.shape[0]
    sizes = np.minimum(_CHUNK, n_pairs - _CHUNK * np.arange(n_chunks))
    row0 = np.zeros(n_chunks + 1, dtype=np.int64)
    np.cumsum(sizes + sizes // 8 + 8, out=row0[1:])
    outf = np.empty((row0[-1], _NFIELDS_F))
    outi = np.empty((row0[-1], 2), dtype=np.int64)
    next_pair = np.empty(n_chunks, dtype=np.int64)
    rows = np.empty(n_chunks, dtype=np.int64)
    _overlap_chunks(*args, row0, outf, outi, next_pair, rows, use_trace, have_dec, pending)
    stops = np.minimum(_CHUNK * (np.arange(n_chunks) + 1), n_pairs)
    if (next_pair >= stops).all():  # the usual case: every chunk's rows fitted its block
        return outf, outi, row0, rows, pending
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
    return outf, outi, np.zeros(1, np.int64), np.array([outf.shape[0]], np.int64), pending


_PAIR_ROWS = Launcher(serial_range=_pair_rows_serial, parallel=_pair_rows_parallel, chunk=_CHUNK)


def _extend_decomposition(dec, px, py, offsets, conv):
    """``dec`` (pieces of the first m polygons) completed with the pieces of polygons m.. ."""
    poff, voff, vidx, vbnd = dec
    m = poff.shape[0] - 1
    need = np.zeros(offsets.shape[0] - 1, dtype=np.bool_)
    need[m:] = True
    tail = decompose_kernel(px, py, offsets, conv, need)
    return (np.concatenate((poff, poff[-1] + tail[0][m + 1:])), np.concatenate((voff, voff[-1] + tail[1][1:])),
            np.concatenate((vidx, tail[2])), np.concatenate((vbnd, tail[3])))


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
    when needed (only for the polygons of such pairs) if None; one covering
    only the first polygons (e.g. the floes, from a
    :class:`floesim.geometry.shape_cache.ShapeCache`, with obstacles appended after
    them) is completed by decomposing the rest.
    """
    if method not in ("auto", "pieces"):
        raise ValueError("method must be 'auto' or 'pieces'")
    px = _f64(px)
    py = _f64(py)
    offsets = _i64(offsets)
    pair_i = _i64(pair_i)
    pair_j = _i64(pair_j)
    n_pairs = pair_i.shape[0]
    shift_x = _per_pair(shift_x, n_pairs)
    shift_y = _per_pair(shift_y, n_pairs)
    npoly = offsets.shape[0] - 1
    if pair_j.shape[0] != n_pairs:
        raise ValueError("pair_i and pair_j must have the same length")
    if n_pairs and not _indices_within(pair_i, pair_j, npoly):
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
    dec = tuple(np.ascontiguousarray(a) for a in decomposition) if have_dec else empty_decomposition(npoly)
    if dec[0].shape[0] > npoly + 1:
        raise ValueError("decomposition does not match offsets")
    if dec[0].shape[0] < npoly + 1:
        dec = _extend_decomposition(dec, px, py, offsets, conv)
    boxes = _polygon_boxes(px, py, offsets)
    # Edge-run boxes are read only by the tracer, for pairs with a concave polygon.
    runs = polygon_chunk_boxes(px, py, offsets) if use_trace and not conv.all() else \
        (np.zeros(npoly + 1, dtype=np.int64), np.empty((0, 4)))
    min_area = float(min_area)
    outf, outi, row0, rows, pending = _run_kernel(
        px, py, offsets, pair_i, pair_j, shift_x, shift_y, conv, boxes, dec, runs, min_area, use_trace, have_dec
    )
    if pending.any():
        outf, outi = _packed(outf, outi, row0, rows)
        n = outf.shape[0]
        # degenerate pairs: convex pieces of just the polygons involved
        idx = np.nonzero(pending)[0]
        need = np.zeros(npoly, dtype=np.bool_)
        need[pair_i[idx]] = True
        need[pair_j[idx]] = True
        dec2 = decompose_kernel(px, py, offsets, conv, need)
        of2, oi2 = _packed(*_run_kernel(
            px, py, offsets, pair_i[idx], pair_j[idx], shift_x[idx], shift_y[idx], conv, boxes, dec2, runs, min_area,
            False, True,
        )[:4])
        oi2[:, 0] = idx[oi2[:, 0]]
        outf = np.concatenate([outf, of2])
        outi = np.concatenate([outi, oi2])
        order = np.argsort(outi[:, 0], kind="stable")
        outf = outf[order]
        outi = outi[order]
        row0, rows = np.zeros(1, np.int64), np.array([outf.shape[0]], np.int64)
    cols, pair, n_points = _columns(outf, outi, row0, rows)
    return OverlapRegions(
        pair=pair,
        area=cols[0],
        cx=cols[1],
        cy=cols[2],
        n_points=n_points,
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
    polys = polygons_from_rings(px, py, offsets)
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


def polygons_from_rings(px, py, offsets):
    """Shapely polygons of flat rings: polygon ``k`` has the vertices ``px, py[offsets[k]:offsets[k + 1]]``
    (m, not closed; the ring is closed here), in one vectorized construction.  The layout is that of
    :class:`floesim.model.state.Rings` and of ``FloeState.world_vertices()`` with ``state.offsets``."""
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
