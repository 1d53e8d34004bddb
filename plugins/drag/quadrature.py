"""Surface-integral point sets over floes, in the body frame.

Two rules, both giving flat arrays ``qx, qy, qw`` (m, m, m²) with int64
``qoffsets`` (one slice per floe), the weights of each floe summing to its
area exactly:

* ``monte_carlo`` — the paper's method: ``points`` uniform random points
  inside the polygon (rejection sampling in its bounding box), each weighted
  ``area / points``.  Error ~ ``points**-0.5`` (about 5 % at 100 points).
  The sample is then shifted so its mean is the centroid exactly (without
  that, a uniform stress — uniform wind, a floe drifting in still water —
  would exert a spurious torque and spin the floe) and scaled by
  ``sqrt(P / (P - 1))`` so its second moment stays unbiased.
* ``gauss`` — deterministic: the polygon is fanned into triangles from its
  centroid, each split into ``k²`` similar sub-triangles, each integrated by
  the 3-point interior rule (barycentric (2/3, 1/6, 1/6), exact for
  quadratics) with signed weights (error ~ ``k**-3`` for smooth integrands;
  correct for concave floes because the signed fan cancels outside the
  polygon).  ``k`` is chosen so a floe gets about ``points`` points (at least
  three per polygon edge).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _put3(b1a, b2a, b1b, b2b, b1c, b2c, x1, y1, x2, y2, w, qx, qy, qw, q):
    """Degree-2 interior rule on the sub-triangle with barycentric corners a, b, c."""
    for t in range(3):
        if t == 0:
            b1 = (4.0 * b1a + b1b + b1c) / 6.0
            b2 = (4.0 * b2a + b2b + b2c) / 6.0
        elif t == 1:
            b1 = (b1a + 4.0 * b1b + b1c) / 6.0
            b2 = (b2a + 4.0 * b2b + b2c) / 6.0
        else:
            b1 = (b1a + b1b + 4.0 * b1c) / 6.0
            b2 = (b2a + b2b + 4.0 * b2c) / 6.0
        qx[q + t] = b1 * x1 + b2 * x2
        qy[q + t] = b1 * y1 + b2 * y2
        qw[q + t] = w
    return q + 3


@numba.njit(cache=True)
def _fan_points(vx, vy, offsets, ks, qoffsets, qx, qy, qw):
    n = offsets.shape[0] - 1
    for i in range(n):
        s, e = offsets[i], offsets[i + 1]
        m = e - s
        k = ks[i]
        q = qoffsets[i]
        for a in range(m):
            # Triangle (origin = centroid, p1, p2); barycentric grid of k² sub-triangles.
            x1, y1 = vx[s + a], vy[s + a]
            x2, y2 = vx[s + (a + 1) % m], vy[s + (a + 1) % m]
            w = 0.5 * (x1 * y2 - x2 * y1) / (k * k) / 3.0
            for r in range(k):
                for c in range(k - r):
                    # Upright sub-triangle, lattice corners (r, c), (r+1, c), (r, c+1).
                    q = _put3(r / k, c / k, (r + 1) / k, c / k, r / k, (c + 1) / k, x1, y1, x2, y2, w, qx, qy, qw, q)
                    if c < k - r - 1:
                        # Inverted sub-triangle (r+1, c), (r, c+1), (r+1, c+1).
                        q = _put3((r + 1) / k, c / k, r / k, (c + 1) / k, (r + 1) / k, (c + 1) / k,
                                  x1, y1, x2, y2, w, qx, qy, qw, q)


def gauss_points(vx, vy, offsets, points: int):
    """Deterministic fan/sub-triangle rule with about ``points`` points per floe."""
    counts = np.diff(offsets)
    ks = np.maximum(1, np.rint(np.sqrt(points / (3 * np.maximum(counts, 1))))).astype(np.int64)
    per_floe = 3 * counts * ks * ks
    qoffsets = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(per_floe, out=qoffsets[1:])
    total = int(qoffsets[-1])
    qx, qy, qw = np.empty(total), np.empty(total), np.empty(total)
    _fan_points(vx, vy, offsets, ks, qoffsets, qx, qy, qw)
    return qx, qy, qw, qoffsets


@numba.njit(cache=True)
def _inside(px, py, s, e, x, y):
    inside = False
    j = e - 1
    for i in range(s, e):
        if (py[i] > y) != (py[j] > y):
            xc = px[i] + (y - py[i]) * (px[j] - px[i]) / (py[j] - py[i])
            if x < xc:
                inside = not inside
        j = i
    return inside


@numba.njit(cache=True)
def _accept(vx, vy, offsets, rows, cand_x, cand_y, per_row, need, filled, qx, qy, qoffsets):
    for t in range(rows.shape[0]):
        i = rows[t]
        s, e = offsets[i], offsets[i + 1]
        for c in range(per_row):
            if filled[i] >= need:
                break
            x = cand_x[t, c]
            y = cand_y[t, c]
            if _inside(vx, vy, s, e, x, y):
                q = qoffsets[i] + filled[i]
                qx[q] = x
                qy[q] = y
                filled[i] += 1


def monte_carlo_points(vx, vy, offsets, points: int, rng: np.random.Generator, area):
    """``points`` uniform random points inside each floe, weights ``area / points``."""
    n = len(offsets) - 1
    qoffsets = np.arange(n + 1, dtype=np.int64) * points
    qx, qy = np.empty(n * points), np.empty(n * points)
    filled = np.zeros(n, dtype=np.int64)
    idx = np.repeat(np.arange(n), np.diff(offsets))
    xmin = np.full(n, np.inf)
    xmax = np.full(n, -np.inf)
    ymin, ymax = xmin.copy(), xmax.copy()
    np.minimum.at(xmin, idx, vx)
    np.maximum.at(xmax, idx, vx)
    np.minimum.at(ymin, idx, vy)
    np.maximum.at(ymax, idx, vy)
    rows = np.arange(n)
    while rows.size:
        per_row = 2 * points
        ux = rng.random((rows.size, per_row))
        uy = rng.random((rows.size, per_row))
        cand_x = xmin[rows, None] + ux * (xmax - xmin)[rows, None]
        cand_y = ymin[rows, None] + uy * (ymax - ymin)[rows, None]
        _accept(vx, vy, offsets, rows, cand_x, cand_y, per_row, points, filled, qx, qy, qoffsets)
        rows = rows[filled[rows] < points]
    # Match the first moment: body frame has the centroid at the origin.  Removing
    # the sample mean shrinks the sample's second moment by (P - 1)/P; rescale so
    # torques stay unbiased.
    inflate = np.sqrt(points / (points - 1)) if points > 1 else 1.0
    qx -= np.repeat(qx.reshape(n, points).mean(axis=1), points)
    qy -= np.repeat(qy.reshape(n, points).mean(axis=1), points)
    qx *= inflate
    qy *= inflate
    qw = np.repeat(np.asarray(area, dtype=np.float64) / points, points)
    return qx, qy, qw, qoffsets
