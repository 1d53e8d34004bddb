"""Polygon property kernels over flat vertex arrays.

Layout used everywhere in floesim: all vertices of all polygons in two float64
arrays ``px, py`` (metres) and an int64 ``offsets`` array of length
``n_polygons + 1``; polygon ``k`` is ``px[offsets[k]:offsets[k + 1]]``,
counter-clockwise, not closed (the first vertex is not repeated).

Each kernel has a plain shapely/numpy reference in ``tests/test_geometry.py``.
"""

from __future__ import annotations

import numba
import numpy as np

from floesim.geometry.parallel import Launcher


@numba.njit(cache=True, error_model="numpy")
def ring_moments(px, py, start, stop):
    """Signed area and moments of the ring ``px, py[start:stop]`` (Green's theorem).

    Returns ``(area, sx, sy, sxx, syy, ox, oy)``: area (m², positive for a
    counter-clockwise ring), first moments ``∫∫ x dA, ∫∫ y dA`` (m³) and
    second moments ``∫∫ x² dA, ∫∫ y² dA`` (m⁴), all about the ring's first
    vertex ``(ox, oy)`` (shifting keeps round-off small far from the
    origin): the centroid is ``(ox + sx / area, oy + sy / area)``.  The one
    moments kernel of floesim: floe properties, overlap regions and
    grid-cell pieces all use it.
    """
    area = 0.0
    sx = 0.0
    sy = 0.0
    sxx = 0.0
    syy = 0.0
    n = stop - start
    # Shift by the first vertex: keeps round-off small for rings far from the origin.
    ox = px[start]
    oy = py[start]
    for k in range(n):
        x0 = px[start + k] - ox
        y0 = py[start + k] - oy
        k1 = start + (k + 1) % n
        x1 = px[k1] - ox
        y1 = py[k1] - oy
        cross = x0 * y1 - x1 * y0
        area += cross
        sx += (x0 + x1) * cross
        sy += (y0 + y1) * cross
        sxx += (x0 * x0 + x0 * x1 + x1 * x1) * cross
        syy += (y0 * y0 + y0 * y1 + y1 * y1) * cross
    area *= 0.5
    sx /= 6.0
    sy /= 6.0
    sxx /= 12.0
    syy /= 12.0
    return area, sx, sy, sxx, syy, ox, oy


@numba.njit(cache=True, error_model="numpy")
def polygon_properties(px, py, offsets):
    """Area (m²), centroid (m), polar second moment of area about the centroid (m⁴).

    The polar moment ``J = ∫∫ |r - X|² dA`` is exact for the polygon; a floe's
    moment of inertia is ``rho_ice * h * J``.  Returns four arrays of length
    ``len(offsets) - 1``.  Areas are signed: counter-clockwise rings are positive.
    """
    n = offsets.shape[0] - 1
    area = np.empty(n)
    cx = np.empty(n)
    cy = np.empty(n)
    polar = np.empty(n)
    for i in range(n):
        a, sx, sy, sxx, syy, ox, oy = ring_moments(px, py, offsets[i], offsets[i + 1])
        area[i] = a
        if a != 0.0:
            mx = sx / a
            my = sy / a
            cx[i] = ox + mx
            cy[i] = oy + my
            # Parallel-axis theorem from the first vertex to the centroid.
            polar[i] = sxx + syy - a * (mx * mx + my * my)
        else:
            cx[i] = ox
            cy[i] = oy
            polar[i] = 0.0
    return area, cx, cy, polar


@numba.njit(cache=True, error_model="numpy")
def bounding_radius(px, py, offsets):
    """Largest distance (m) from the origin of each polygon's frame to its vertices.

    Called on body-frame vertices (centroid at the origin) this is ``rmax``.
    """
    n = offsets.shape[0] - 1
    out = np.zeros(n)
    for i in range(n):
        best = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            d = px[k] * px[k] + py[k] * py[k]
            if d > best:
                best = d
        out[i] = np.sqrt(best)
    return out


_WORLD_CHUNK = 64  # polygons per parallel chunk of to_world
_WORLD_PARALLEL_MIN = 512  # polygons below which to_world runs serially


def to_world(px, py, offsets, x, y, alpha, out_x, out_y):
    """Rotate body-frame vertices by ``alpha`` (rad) and translate to ``(x, y)`` (m), into ``out_x, out_y``."""
    _TO_WORLD(offsets.shape[0] - 1, px, py, offsets, x, y, alpha, out_x, out_y)


@numba.njit(cache=True, error_model="numpy")
def _to_world(lo, hi, px, py, offsets, x, y, alpha, out_x, out_y):
    for i in range(lo, hi):
        c = np.cos(alpha[i])
        s = np.sin(alpha[i])
        for k in range(offsets[i], offsets[i + 1]):
            out_x[k] = x[i] + c * px[k] - s * py[k]
            out_y[k] = y[i] + s * px[k] + c * py[k]


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _to_world_chunks(n_chunks, px, py, offsets, x, y, alpha, out_x, out_y):
    n = offsets.shape[0] - 1
    for chunk in numba.prange(n_chunks):
        _to_world(chunk * _WORLD_CHUNK, min((chunk + 1) * _WORLD_CHUNK, n), px, py, offsets, x, y, alpha,
                  out_x, out_y)


_TO_WORLD = Launcher(serial_range=_to_world, parallel=_to_world_chunks, chunk=_WORLD_CHUNK,
                     min_items=_WORLD_PARALLEL_MIN)


@numba.njit(cache=True, error_model="numpy")
def wrap_index(a, n):
    """``a`` modulo ``n`` in ``[0, n)`` for negative ``a`` too (periodic cell indices)."""
    c = a % n
    if c < 0:
        c += n
    return c
