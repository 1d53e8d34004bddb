"""Broad-phase contact detection: candidate floe pairs from bounding circles.

Every floe is represented by its bounding circle (centre ``x, y`` and radius
``r``, all in metres).  Two floes are a *candidate pair* when their circles
overlap strictly: ``|c_i - (c_j + shift)| < r_i + r_j``.

Algorithm (all inside ``numba.njit(cache=True)`` kernels, no Python loop over
floes or pairs):

1. Choose a uniform cell size ``h`` (default: ``2 * q``-th percentile of the
   radii, estimated on a strided sample, enlarged if needed so that the grid
   has at most ``~4 N`` cells).  A floe's axis-aligned bounding box
   ``[x-r, x+r] x [y-r, y+r]`` is inserted into *every* cell it covers, so
   floes much larger than ``h`` are handled exactly (they are simply stored in
   many cells).
2. Counting sort of the (floe, cell) entries into cells: one counting pass,
   a prefix sum and one filling pass (flat arrays only).
3. Pairs of entries sharing a cell are tested.  A pair is accepted in only
   one cell, the one holding the lower-left corner of the intersection of the
   two bounding boxes (the "reference point" rule, evaluated in integer cell
   coordinates so it is exact); hence every pair is reported exactly once and
   no de-duplication pass is needed.  The entries of a cell are bucketed by
   whether their box *starts* in the cell (in x, in y), so only the entry
   pairs that can satisfy the rule are visited at all.

Periodic directions use *unwrapped* integer cell coordinates: a floe whose box
sticks out of the domain by ``m`` periods is stored in the wrapped cell with
the wrap count remembered, and two entries of the same wrapped cell give the
periodic image shift ``(u_i - u_j) / n_cells * L``.  This also covers tiny
domains (only one or two cells per period), in which a pair may be in contact
both directly and through a side, or through both sides: each distinct
``(i, j, shift)`` is reported once.

Conventions for the returned pairs: ``pair_i < pair_j`` (int64), and
``(shift_x, shift_y)`` (float64, metres, multiples of the periods ``Lx = x1 -
x0``, ``Ly = y1 - y0``; always 0 in non-periodic directions) is the vector to
*add to floe j's position* to get the image of j that touches floe i.  The
order of the pairs is deterministic (given the input) but otherwise
unspecified; pass ``sort=True`` to get them sorted by ``(i, j, shift_x,
shift_y)``.

Static obstacles (e.g. bounding circles of coast polygons) are handled by the
separate function :func:`candidate_obstacle_pairs`, which returns
``(floe_index, obstacle_index, shift_x, shift_y)`` with the shift to add to the
*obstacle's* position.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from floesim.geometry.parallel import Launcher

__all__ = [
    "candidate_pairs",
    "candidate_obstacle_pairs",
    "choose_cell_size",
    "brute_force_pairs",
]

# relative inflation of the order-independent pre-test (the exact test in
# canonical order follows, so results do not depend on it as long as it
# exceeds the rounding error)
_PRE = 1.0 + 1e-6


@numba.njit(cache=True, inline="always", error_model="numpy")
def _wrap(a, n):
    """``(a mod n, floor(a / n))`` for ``n > 0``: a periodic cell index in ``[0, n)`` and its wrap count
    (:func:`floesim.geometry.polygons.wrap_index` and the count from one floor division; none when ``0 <= a < n``,
    the usual box inside the domain).  Integer division is the slowest step of the grid build."""
    if a >= 0 and a < n:
        return a, 0
    w = a // n
    return a - w * n, w


# ---------------------------------------------------------------------------
# kernels
# ---------------------------------------------------------------------------


@numba.njit(cache=True, error_model="numpy")
def _spans(x, y, r, x0, y0, inv_hx, inv_hy, ncx, ncy, per_x, per_y):
    """Integer cell span [lo, hi] of every bounding box (unwrapped if periodic,
    clamped to the grid otherwise)."""
    n = x.shape[0]
    lox = np.empty(n, np.int64)
    hix = np.empty(n, np.int64)
    loy = np.empty(n, np.int64)
    hiy = np.empty(n, np.int64)
    # clamp in floating point before the integer conversion (robust to floes
    # far outside a non-periodic grid); periodic directions are unwrapped
    bx = 1e18 if per_x else ncx - 1.0
    by = 1e18 if per_y else ncy - 1.0
    ax = -1e18 if per_x else 0.0
    ay = -1e18 if per_y else 0.0
    for i in range(n):
        lox[i] = np.int64(min(max(np.floor((x[i] - r[i] - x0) * inv_hx), ax), bx))
        hix[i] = np.int64(min(max(np.floor((x[i] + r[i] - x0) * inv_hx), ax), bx))
        loy[i] = np.int64(min(max(np.floor((y[i] - r[i] - y0) * inv_hy), ay), by))
        hiy[i] = np.int64(min(max(np.floor((y[i] + r[i] - y0) * inv_hy), ay), by))
    return lox, hix, loy, hiy


@numba.njit(cache=True, error_model="numpy")
def _build_grid(x, y, r, lox, hix, loy, hiy, ncx, ncy, lx, ly):
    """Counting sort of (floe, cell) entries (two passes + prefix sum).

    Every cell is split into 4 buckets by the entry's ``flag`` (bit 0: the
    box's lower x edge lies in this cell, bit 1: same for y); bucket
    ``4 * cell + flag`` holds entries ``start[b] : start[b + 1]``, with
    ascending floe index inside a bucket.  Per-entry arrays are stored
    contiguously for locality: ``ent`` (floe index, int32), ``ex, ey``
    (position of the entry's periodic image, ``x - wx * lx``), ``er`` (radius)
    and ``ewx, ewy`` (int32 periodic wrap count of the entry: unwrapped cell =
    wrapped cell + wrap * n_cells; 0 in non-periodic directions)."""
    n = lox.shape[0]
    nb = 4 * ncx * ncy
    start = np.zeros(nb + 1, np.int64)
    for i in range(n):
        cy = _wrap(loy[i], ncy)[0]
        cx0 = _wrap(lox[i], ncx)[0]
        for uy in range(loy[i], hiy[i] + 1):
            cx = cx0
            fy = 2 if uy == loy[i] else 0
            for ux in range(lox[i], hix[i] + 1):
                f = fy + (1 if ux == lox[i] else 0)
                start[4 * (cy * ncx + cx) + f + 1] += 1
                cx += 1
                if cx == ncx:
                    cx = 0
            cy += 1
            if cy == ncy:
                cy = 0
    for k in range(nb):
        start[k + 1] += start[k]
    total = start[nb]
    ent = np.empty(total, np.int32)
    ex = np.empty(total, np.float64)
    ey = np.empty(total, np.float64)
    er = np.empty(total, np.float64)
    ewx = np.empty(total, np.int32)
    ewy = np.empty(total, np.int32)
    fill = start[:nb].copy()
    for i in range(n):
        cy, wy = _wrap(loy[i], ncy)
        cx0, wx0 = _wrap(lox[i], ncx)
        xi = x[i]
        yi = y[i]
        ri = r[i]
        for uy in range(loy[i], hiy[i] + 1):
            cx = cx0
            wx = wx0
            fy = 2 if uy == loy[i] else 0
            for ux in range(lox[i], hix[i] + 1):
                f = fy + (1 if ux == lox[i] else 0)
                bk = 4 * (cy * ncx + cx) + f
                k = fill[bk]
                ent[k] = i
                ex[k] = xi - wx * lx
                ey[k] = yi - wy * ly
                er[k] = ri
                ewx[k] = wx
                ewy[k] = wy
                fill[bk] = k + 1
                cx += 1
                if cx == ncx:
                    cx = 0
                    wx += 1
            cy += 1
            if cy == ncy:
                cy = 0
                wy += 1
    return start, ent, ex, ey, er, ewx, ewy


_GRID_RANGES = 4  # floe ranges of the parallel grid build (see _build_grid_chunks)
_GRID_PARALLEL_MIN = 1024  # floes below which the grid is built serially


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _build_grid_chunks(n_ranges, x, y, r, lox, hix, loy, hiy, ncx, ncy, lx, ly):
    """:func:`_build_grid` with the counting and filling passes on ``n_ranges`` equal ranges of floes.

    Range c counts its entries per bucket in its own row of ``counts`` (zeroed
    by the thread that fills it); the prefix sum over buckets, and within a
    bucket over ranges in range order, gives every range its own write cursor
    per bucket, so each bucket holds range 0's floes, then range 1's ...:
    ascending floe index, exactly the sequential build's arrays whatever the
    number of ranges or threads.  The ranges are few (``counts`` has a row of
    ``4 ncx ncy`` buckets each: with one row per 256 floes it took 10 MB at
    16 000 floes and the build ran 4x slower than the sequential one).
    """
    n = lox.shape[0]
    nb = 4 * ncx * ncy
    size = (n + n_ranges - 1) // n_ranges
    counts = np.empty((n_ranges, nb), np.int64)
    for c in numba.prange(n_ranges):
        row = counts[c]
        row[:] = 0
        for i in range(c * size, min((c + 1) * size, n)):
            cy = _wrap(loy[i], ncy)[0]
            cx0 = _wrap(lox[i], ncx)[0]
            for uy in range(loy[i], hiy[i] + 1):
                cx = cx0
                fy = 2 if uy == loy[i] else 0
                for ux in range(lox[i], hix[i] + 1):
                    f = fy + (1 if ux == lox[i] else 0)
                    row[4 * (cy * ncx + cx) + f] += 1
                    cx += 1
                    if cx == ncx:
                        cx = 0
                cy += 1
                if cy == ncy:
                    cy = 0
    start = np.empty(nb + 1, np.int64)
    k = 0
    for b in range(nb):
        start[b] = k
        for c in range(n_ranges):
            m = counts[c, b]
            counts[c, b] = k  # becomes range c's write cursor in bucket b
            k += m
    start[nb] = k
    ent = np.empty(k, np.int32)
    ex = np.empty(k, np.float64)
    ey = np.empty(k, np.float64)
    er = np.empty(k, np.float64)
    ewx = np.empty(k, np.int32)
    ewy = np.empty(k, np.int32)
    for c in numba.prange(n_ranges):
        row = counts[c]
        for i in range(c * size, min((c + 1) * size, n)):
            cy, wy = _wrap(loy[i], ncy)
            cx0, wx0 = _wrap(lox[i], ncx)
            xi = x[i]
            yi = y[i]
            ri = r[i]
            for uy in range(loy[i], hiy[i] + 1):
                cx = cx0
                wx = wx0
                fy = 2 if uy == loy[i] else 0
                for ux in range(lox[i], hix[i] + 1):
                    f = fy + (1 if ux == lox[i] else 0)
                    bk = 4 * (cy * ncx + cx) + f
                    e = row[bk]
                    ent[e] = i
                    ex[e] = xi - wx * lx
                    ey[e] = yi - wy * ly
                    er[e] = ri
                    ewx[e] = wx
                    ewy[e] = wy
                    row[bk] = e + 1
                    cx += 1
                    if cx == ncx:
                        cx = 0
                        wx += 1
                cy += 1
                if cy == ncy:
                    cy = 0
                    wy += 1
    return start, ent, ex, ey, er, ewx, ewy


_FLOE_GRID = Launcher(serial=_build_grid, parallel=_build_grid_chunks, ranges=_GRID_RANGES,
                     min_items=_GRID_PARALLEL_MIN)


def _floe_grid(x, y, r, lox, hix, loy, hiy, ncx, ncy, lx, ly):
    """The floes' grid (:func:`_build_grid`), on ``_GRID_RANGES`` floe ranges in parallel when that pays."""
    return _FLOE_GRID(x.shape[0], x, y, r, lox, hix, loy, hiy, ncx, ncy, lx, ly)


@numba.njit(cache=True, error_model="numpy")
def _self_pairs(c_lo, c_hi, x, y, start, ent, ex, ey, er, ewx, ewy, lx, ly, pi, pj, sx, sy, row0, cap):
    """All (i < j, shift) with overlapping circles, each reported once.

    Two entries of one cell are a pair only in the cell that holds the lower
    left corner of the intersection of their boxes (exact integer rule): in
    the canonical frame of the cell max(lo_p, lo_q) == cell in x and in y,
    i.e. flags (f_p | f_q) == 3.  With the flag buckets this means: pairs
    inside bucket 3, bucket 3 x buckets 0-2, and bucket 1 x bucket 2.

    Cells ``c_lo:c_hi``; fills at most ``cap`` pairs into the output arrays
    from row ``row0`` on and returns the true count ``m``: the caller reruns
    with ``cap >= m`` if ``m > cap``.  (Growing arrays, or passing them to a
    helper, inside the loop costs numba reference counting per iteration:
    ~10x slower.)"""
    m = 0
    for c in range(c_lo, c_hi):
        s0 = start[4 * c]
        s1 = start[4 * c + 1]
        s2 = start[4 * c + 2]
        s3 = start[4 * c + 3]
        e = start[4 * c + 4]
        for blk in range(3):
            if blk == 0:  # bucket 3 with itself
                pa, pb, qa, qb = s3, e, s3, e
            elif blk == 1:  # bucket 3 x buckets 0, 1, 2
                pa, pb, qa, qb = s3, e, s0, s3
            else:  # bucket 1 x bucket 2
                pa, pb, qa, qb = s1, s2, s2, s3
            for p0 in range(pa, pb):
                q_start = p0 + 1 if blk == 0 else qa
                for q0 in range(q_start, qb):
                    # cheap order-independent pre-test, slightly inflated ...
                    dx = ex[q0] - ex[p0]
                    dy = ey[q0] - ey[p0]
                    rr = er[p0] + er[q0]
                    if dx * dx + dy * dy >= rr * rr * _PRE:
                        continue
                    # ... then the exact test in canonical order (p: lower index)
                    if ent[p0] <= ent[q0]:
                        p = p0
                        q = q0
                    else:
                        p = q0
                        q = p0
                    a = np.int64(ent[p])
                    b = np.int64(ent[q])
                    if a == b:
                        continue  # two images of one floe (tiny periodic domain)
                    shx = (ewx[p] - ewx[q]) * lx
                    shy = (ewy[p] - ewy[q]) * ly
                    dx = x[b] + shx - x[a]
                    dy = y[b] + shy - y[a]
                    if dx * dx + dy * dy < rr * rr:
                        if m < cap:
                            pi[row0 + m] = a
                            pj[row0 + m] = b
                            sx[row0 + m] = shx
                            sy[row0 + m] = shy
                        m += 1
    return m


_CELL_CHUNK = 16  # grid cells per parallel chunk of the pair search (see floesim.geometry.parallel)
_CELL_PARALLEL_MIN = 128  # cells below which the pair search runs serially


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _self_pairs_chunks(n_chunks, x, y, start, ent, ex, ey, er, ewx, ewy, lx, ly, pi, pj, sx, sy, row0, count):
    """Chunk c (cells ``c * _CELL_CHUNK ...``) fills rows ``row0[c]:row0[c + 1]``; ``count[c]`` its true count."""
    ncells = (start.shape[0] - 1) // 4
    for c in numba.prange(n_chunks):
        count[c] = _self_pairs(c * _CELL_CHUNK, min((c + 1) * _CELL_CHUNK, ncells), x, y, start, ent, ex, ey, er,
                               ewx, ewy, lx, ly, pi, pj, sx, sy, row0[c], row0[c + 1] - row0[c])


@numba.njit(cache=True, error_model="numpy")
def _cross_pairs(x, y, r, lox, hix, loy, hiy, ox, oy, start, ent, ex, ey, er,
                 ewx, ewy, ncx, ncy, lx, ly, cap):
    """(floe, obstacle, shift) with overlapping circles, each reported once.
    The grid holds the obstacles; every floe visits the cells of its box.
    Fills at most ``cap`` pairs and returns the true count ``m`` with the
    (length ``cap``) output arrays; rerun with ``cap = m`` if ``m > cap``."""
    n = x.shape[0]
    pi = np.empty(cap, np.int64)
    pj = np.empty(cap, np.int64)
    sx = np.empty(cap, np.float64)
    sy = np.empty(cap, np.float64)
    m = 0
    for i in range(n):
        cy, wy = _wrap(loy[i], ncy)
        cx0, wx0 = _wrap(lox[i], ncx)
        for uy in range(loy[i], hiy[i] + 1):
            fy = 2 if uy == loy[i] else 0
            cx = cx0
            wx = wx0
            for ux in range(lox[i], hix[i] + 1):
                f = fy | (1 if ux == lox[i] else 0)
                c = cy * ncx + cx
                for fq in range(4):
                    if (f | fq) != 3:
                        continue
                    for q in range(start[4 * c + fq], start[4 * c + fq + 1]):
                        shx = (wx - ewx[q]) * lx
                        shy = (wy - ewy[q]) * ly
                        j = ent[q]
                        dx = ox[j] + shx - x[i]
                        dy = oy[j] + shy - y[i]
                        rr = r[i] + er[q]
                        if dx * dx + dy * dy < rr * rr:
                            if m < cap:
                                pi[m] = i
                                pj[m] = j
                                sx[m] = shx
                                sy[m] = shy
                            m += 1
                cx += 1
                if cx == ncx:
                    cx = 0
                    wx += 1
            cy += 1
            if cy == ncy:
                cy = 0
                wy += 1
    return m, pi, pj, sx, sy


# ---------------------------------------------------------------------------
# Python launchers
# ---------------------------------------------------------------------------


def _as_f64(a, name):
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array")
    return a


@numba.njit(cache=True, error_model="numpy")
def _circles_valid(x, y, r):
    """Largest radius if every centre and radius is finite and every radius >= 0, else -1
    (one pass instead of five NumPy reductions; the caller then names the fault)."""
    big = 0.0
    for i in range(x.shape[0]):
        if not (math.isfinite(x[i]) and math.isfinite(y[i]) and math.isfinite(r[i]) and r[i] >= 0.0):
            return -1.0
        if r[i] > big:
            big = r[i]
    return big


def _check_circles(x, y, r, what="floe"):
    x = _as_f64(x, "x")
    y = _as_f64(y, "y")
    r = _as_f64(r, "r")
    if not (x.shape == y.shape == r.shape):
        raise ValueError(f"{what} x, y, r must have the same length")
    if x.size and _circles_valid(x, y, r) < 0:
        if not (np.isfinite(x).all() and np.isfinite(y).all() and np.isfinite(r).all()):
            raise ValueError(f"{what} x, y, r must be finite")
        if (r < 0).any():
            raise ValueError(f"{what} radii must be >= 0 (first negative: index "
                             f"{int(np.argmax(r < 0))})")
    return x, y, r


def choose_cell_size(r, percentile=95.0, factor=1.0, sample=4096):
    """Default grid cell size (metres): ``factor * 2 * percentile(r)``.

    The percentile is estimated on a strided sample of at most ``sample``
    radii (O(1) cost).  Circles larger than the cell are inserted into every
    cell they cover, so the choice only affects speed, never the result."""
    r = np.asarray(r, dtype=np.float64)
    if r.size == 0:
        return 1.0
    step = max(1, r.size // sample)
    rq = float(np.percentile(r[::step], percentile))
    if not rq > 0.0:
        rq = float(r.max())
    return 2.0 * factor * rq if rq > 0 else 1.0


def _grid_geometry(x, y, r, domain, periodic_x, periodic_y, cell_size, max_cells):
    n = x.size
    if domain is None:
        if periodic_x or periodic_y:
            raise ValueError("a periodic direction needs an explicit domain")
        if n:
            x0, x1 = float(np.min(x)), float(np.max(x))
            y0, y1 = float(np.min(y)), float(np.max(y))
        else:
            x0 = x1 = y0 = y1 = 0.0
    else:
        x0, x1, y0, y1 = (float(v) for v in domain)
    lx_ = x1 - x0
    ly_ = y1 - y0
    if periodic_x and not lx_ > 0:
        raise ValueError("periodic x needs x1 > x0")
    if periodic_y and not ly_ > 0:
        raise ValueError("periodic y needs y1 > y0")
    if not (lx_ >= 0 and ly_ >= 0):
        raise ValueError("domain must be (x0, x1, y0, y1) with x1 >= x0, y1 >= y0")
    h = float(cell_size) if cell_size is not None else choose_cell_size(r)
    if not h > 0:
        raise ValueError("cell_size must be > 0")
    if max_cells is None:
        max_cells = 4 * n + 64
    # enlarge h until the grid is small enough (memory / empty-cell scans)
    h = max(h, lx_ / max_cells, ly_ / max_cells)
    if (lx_ / h) * (ly_ / h) > max_cells:
        h = np.sqrt(lx_ * ly_ / max_cells)
    while True:
        ncx = max(1, int(np.floor(lx_ / h))) if periodic_x else max(1, int(np.ceil(lx_ / h)))
        ncy = max(1, int(np.floor(ly_ / h))) if periodic_y else max(1, int(np.ceil(ly_ / h)))
        if ncx * ncy <= max_cells:
            break
        h *= np.sqrt(ncx * ncy / max_cells) * 1.01
    hx = lx_ / ncx if periodic_x else h
    hy = ly_ / ncy if periodic_y else h
    return x0, y0, lx_, ly_, ncx, ncy, 1.0 / hx, 1.0 / hy


def _check_periodic_size(r, lx_, ly_, periodic_x, periodic_y):
    if not (periodic_x or periodic_y) or r.size == 0:
        return
    big = 2.0 * float(r.max())
    for per, L in ((periodic_x, lx_), (periodic_y, ly_)):
        if per and big > L:
            bad = np.flatnonzero(2.0 * r > L)
            if bad.size:
                raise ValueError(
                    f"floe {int(bad[0])} larger than half the periodic domain "
                    f"(radius {r[bad[0]]:g} m, period {L:g} m)")


def _run_capped(kernel, args, cap):
    m, pi, pj, sx, sy = kernel(*args, cap)
    if m > cap:
        m, pi, pj, sx, sy = kernel(*args, m)
    if m == pi.size:
        return pi, pj, sx, sy
    # views into the (slightly larger) buffers: cheaper than copying
    return pi[:m], pj[:m], sx[:m], sy[:m]


def _sorted(pi, pj, sx, sy):
    if pi.size > 1:
        o = np.lexsort((sy, sx, pj, pi))
        return pi[o], pj[o], sx[o], sy[o]
    return pi, pj, sx, sy


def candidate_pairs(x, y, r, domain=None, periodic_x=False, periodic_y=False,
                    cell_size=None, max_cells=None, sort=False):
    """Candidate contact pairs of floes from their bounding circles.

    Parameters
    ----------
    x, y, r : (N,) float arrays, metres
        Bounding-circle centres and radii (``r >= 0``).  In periodic
        directions the centres are expected inside the domain (wrapped);
        they are not required to be, the shifts are always relative to the
        given positions.
    domain : (x0, x1, y0, y1), metres, optional
        Domain box.  Required for periodic directions (the periods are
        ``Lx = x1 - x0``, ``Ly = y1 - y0``).  In non-periodic directions it only
        sets the grid extent (floes outside it are still handled correctly, in
        the boundary cells); ``None`` uses the bounding box of the centres.
    periodic_x, periodic_y : bool
        Periodic boundary in x / y.
    cell_size : float, metres, optional
        Grid cell size; default :func:`choose_cell_size` (2 x 95th percentile
        radius).  Affects speed only.
    max_cells : int, optional
        Upper bound on the number of grid cells (default ``4 N + 64``); the
        cell size is enlarged to respect it.
    sort : bool
        Sort the output by ``(i, j, shift_x, shift_y)``.

    Returns
    -------
    pair_i, pair_j : (M,) int64, with ``pair_i < pair_j``
    shift_x, shift_y : (M,) float64, metres
        Add ``(shift_x, shift_y)`` to floe ``j``'s position to obtain the
        periodic image touching floe ``i``; 0 in non-periodic directions.
        Each pair satisfies ``|c_i - (c_j + shift)| < r_i + r_j`` and every
        distinct ``(i, j, shift)`` with that property is reported once.

    Raises
    ------
    ValueError
        "floe K larger than half the periodic domain" if ``2 r_K > L`` in a
        periodic direction (a floe would touch its own image).
    """
    x, y, r = _check_circles(x, y, r)
    x0, y0, lx_, ly_, ncx, ncy, ihx, ihy = _grid_geometry(
        x, y, r, domain, periodic_x, periodic_y, cell_size, max_cells)
    _check_periodic_size(r, lx_, ly_, periodic_x, periodic_y)
    if x.size < 2:
        e = np.empty(0, np.int64)
        f = np.empty(0, np.float64)
        return e, e.copy(), f, f.copy()
    lox, hix, loy, hiy = _spans(x, y, r, x0, y0, ihx, ihy, ncx, ncy,
                                bool(periodic_x), bool(periodic_y))
    lxp = lx_ if periodic_x else 0.0
    lyp = ly_ if periodic_y else 0.0
    grid = _floe_grid(x, y, r, lox, hix, loy, hiy, ncx, ncy, lxp, lyp)
    out = _find_self_pairs(x, y, grid, lxp, lyp)
    return _sorted(*out) if sort else out


def _pair_buffers(cap):
    return np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap, np.float64), np.empty(cap, np.float64)


@numba.njit(cache=True, error_model="numpy")
def _chunk_rows(start, n_chunks):
    """Row blocks of the parallel pair search: chunk c gets ``3 entries + 16`` rows from ``row0[c]``."""
    ncells = (start.shape[0] - 1) // 4
    row0 = np.zeros(n_chunks + 1, np.int64)
    for c in range(n_chunks):
        lo = min(c * _CELL_CHUNK, ncells)
        hi = min((c + 1) * _CELL_CHUNK, ncells)
        row0[c + 1] = row0[c] + 3 * (start[4 * hi] - start[4 * lo]) + 16
    return row0


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _compact_pairs(pi, pj, sx, sy, row0, count):
    """The chunks' blocks of pairs concatenated in chunk order (every block fitted; chunks copy in parallel)."""
    n_chunks = count.shape[0]
    dest = np.zeros(n_chunks + 1, np.int64)
    for c in range(n_chunks):
        dest[c + 1] = dest[c] + count[c]
    m = dest[n_chunks]
    oi = np.empty(m, np.int64)
    oj = np.empty(m, np.int64)
    ox = np.empty(m, np.float64)
    oy = np.empty(m, np.float64)
    for c in numba.prange(n_chunks):
        k = dest[c]
        for t in range(row0[c], row0[c] + count[c]):
            oi[k] = pi[t]
            oj[k] = pj[t]
            ox[k] = sx[t]
            oy[k] = sy[t]
            k += 1
    return oi, oj, ox, oy


def _find_self_pairs(x, y, grid, lxp, lyp):
    """Pairs of the grid in cell order, parallel over chunks of cells when that pays (:data:`_SELF_PAIRS`)."""
    return _SELF_PAIRS((grid[0].shape[0] - 1) // 4, x, y, grid, lxp, lyp)


def _self_pairs_serial(lo, hi, x, y, grid, lxp, lyp):
    """Pairs of cells ``lo:hi`` in one pass (rerun with the exact size if the first guess is short)."""
    tail = (x, y) + grid + (lxp, lyp)
    cap = 6 * x.size + 64
    out = _pair_buffers(cap)
    m = _self_pairs(lo, hi, *tail, *out, 0, cap)
    if m > cap:
        out = _pair_buffers(m)
        _self_pairs(lo, hi, *tail, *out, 0, m)
    return tuple(a[:m] for a in out) if m < out[0].size else out


def _self_pairs_parallel(n_chunks, x, y, grid, lxp, lyp):
    """Pairs of the grid on ``n_chunks`` chunks of cells.

    Each chunk writes a block of rows sized from its entry count; a chunk that
    finds more pairs than its block holds is rerun alone with the exact size.
    The blocks are concatenated in cell order: the same pairs in the same
    order for any thread count.
    """
    start = grid[0]
    ncells = (start.shape[0] - 1) // 4
    tail = (x, y) + grid + (lxp, lyp)
    row0 = _chunk_rows(start, n_chunks)
    out = _pair_buffers(row0[-1])
    count = np.empty(n_chunks, np.int64)
    _self_pairs_chunks(n_chunks, *tail, *out, row0, count)
    if (count <= np.diff(row0)).all():
        return _compact_pairs(*out, row0, count)
    bounds = np.minimum(np.arange(n_chunks + 1) * _CELL_CHUNK, ncells)
    parts = []
    for c in range(n_chunks):
        if count[c] <= row0[c + 1] - row0[c]:
            parts.append(tuple(a[row0[c]:row0[c] + count[c]] for a in out))
        else:
            redo = _pair_buffers(count[c])
            _self_pairs(bounds[c], bounds[c + 1], *tail, *redo, 0, count[c])
            parts.append(redo)
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(4))


_SELF_PAIRS = Launcher(serial_range=_self_pairs_serial, parallel=_self_pairs_parallel, chunk=_CELL_CHUNK,
                       min_items=_CELL_PARALLEL_MIN)


def candidate_obstacle_pairs(x, y, r, ox, oy, orad, domain=None,
                             periodic_x=False, periodic_y=False,
                             cell_size=None, max_cells=None, sort=False):
    """Candidate floe-obstacle pairs from bounding circles.

    ``x, y, r`` are the floes' bounding circles and ``ox, oy, orad`` the static
    obstacles' (e.g. coast polygons'), all in metres.  Obstacles may be much
    larger than floes and their centres may lie outside the domain; they are
    inserted into every grid cell their box covers (in periodic directions
    every periodic image that reaches the domain), so keep them local — a
    circle spanning many periods is stored many times.  Other parameters as
    in :func:`candidate_pairs` (the cell size defaults to the floe-based one).

    Returns
    -------
    floe_index, obstacle_index : (M,) int64
    shift_x, shift_y : (M,) float64, metres
        Add ``(shift_x, shift_y)`` to the *obstacle's* position to get the
        image touching the floe.  Each distinct (floe, obstacle, shift) with
        ``|c_floe - (c_obs + shift)| < r_floe + r_obs`` is reported once.
    """
    x, y, r = _check_circles(x, y, r)
    ox, oy, orad = _check_circles(ox, oy, orad, what="obstacle")
    if domain is None and not (periodic_x or periodic_y) and x.size:
        domain = (float(x.min()), float(x.max()), float(y.min()), float(y.max()))
    x0, y0, lx_, ly_, ncx, ncy, ihx, ihy = _grid_geometry(
        x, y, r, domain, periodic_x, periodic_y, cell_size,
        max_cells if max_cells is not None else 4 * (x.size + ox.size) + 64)
    _check_periodic_size(r, lx_, ly_, periodic_x, periodic_y)
    if x.size == 0 or ox.size == 0:
        e = np.empty(0, np.int64)
        f = np.empty(0, np.float64)
        return e, e.copy(), f, f.copy()
    px_, py_ = bool(periodic_x), bool(periodic_y)
    lox, hix, loy, hiy = _spans(x, y, r, x0, y0, ihx, ihy, ncx, ncy, px_, py_)
    olox, ohix, oloy, ohiy = _spans(ox, oy, orad, x0, y0, ihx, ihy, ncx, ncy, px_, py_)
    lxp = lx_ if periodic_x else 0.0
    lyp = ly_ if periodic_y else 0.0
    grid = _build_grid(ox, oy, orad, olox, ohix, oloy, ohiy, ncx, ncy, lxp, lyp)
    out = _run_capped(_cross_pairs, (x, y, r, lox, hix, loy, hiy, ox, oy) + grid
                      + (ncx, ncy, lxp, lyp), 2 * x.size + 64)
    return _sorted(*out) if sort else out


def brute_force_pairs(x, y, r, domain=None, periodic_x=False, periodic_y=False,
                      ox=None, oy=None, orad=None):
    """O(N^2) NumPy reference (for tests / debugging only).

    Without obstacles returns the same as :func:`candidate_pairs` (sorted);
    with ``ox, oy, orad`` the same as :func:`candidate_obstacle_pairs`.
    All image shifts that can possibly give a contact are examined."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    r = np.asarray(r, float)
    obst = ox is not None
    if obst:
        bx, by, br = (np.asarray(a, float) for a in (ox, oy, orad))
    else:
        bx, by, br = x, y, r
    if domain is not None:
        lx_ = domain[1] - domain[0]
        ly_ = domain[3] - domain[2]
    def _kmax(a, b, ra, rb, L):
        if a.size == 0 or b.size == 0:
            return 0
        reach = (max(a.max(), b.max()) - min(a.min(), b.min()) + ra.max() + rb.max())
        return int(np.ceil(reach / L)) + 1

    kx_ = _kmax(x, bx, r, br, lx_) if periodic_x else 0
    ky_ = _kmax(y, by, r, br, ly_) if periodic_y else 0
    kxs = range(-kx_, kx_ + 1)
    kys = range(-ky_, ky_ + 1)
    out = []
    ii, jj = np.meshgrid(np.arange(x.size), np.arange(bx.size), indexing="ij")
    keep = np.ones(ii.shape, bool) if obst else ii < jj
    for kx in kxs:
        for ky in kys:
            shx = kx * lx_ if periodic_x else 0.0
            shy = ky * ly_ if periodic_y else 0.0
            dx = bx[None, :] + shx - x[:, None]
            dy = by[None, :] + shy - y[:, None]
            rr = r[:, None] + br[None, :]
            hit = keep & (dx * dx + dy * dy < rr * rr)
            a, b = np.nonzero(hit)
            out.append((a, b, np.full(a.size, float(shx)), np.full(a.size, float(shy))))
    pi = np.concatenate([o[0] for o in out]).astype(np.int64)
    pj = np.concatenate([o[1] for o in out]).astype(np.int64)
    sx = np.concatenate([o[2] for o in out])
    sy = np.concatenate([o[3] for o in out])
    return _sorted(pi, pj, sx, sy)
