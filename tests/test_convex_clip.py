"""The clipping helpers of the convex narrow phase against the reference kernels they shortcut."""

import numpy as np

from floesim.geometry.convex_clip import clipped_moments
from floesim.geometry.polygons import ring_moments


def _perimeter_l1(x, y):
    return float(np.sum(np.abs(np.roll(x, -1) - x) + np.abs(np.roll(y, -1) - y)))


def test_clipped_moments_bit_identical_to_ring_moments():
    """One pass, no modulo: the very numbers of ``ring_moments`` (and the L1 perimeter in edge order)."""
    rng = np.random.default_rng(7)
    for n in (3, 4, 5, 6, 7, 12, 40):
        for _ in range(200):
            ang = np.sort(rng.uniform(0, 2 * np.pi, n))
            rad = rng.uniform(0.5, 2.0, n) * 10 ** rng.uniform(-3, 4)
            x = rad * np.cos(ang) + rng.normal() * 1e3
            y = rad * np.sin(ang) + rng.normal() * 1e3
            buf_x = np.concatenate((x, rng.normal(size=5)))  # the clip buffers are longer than the ring
            buf_y = np.concatenate((y, rng.normal(size=5)))
            area, mx, my, per = clipped_moments(buf_x, buf_y, n)
            a, sx, sy, _, _, ox, oy = ring_moments(x, y, 0, n)
            assert area == a
            assert mx == a * ox + sx and my == a * oy + sy
            per_ref = 0.0
            for k in range(n):
                k1 = (k + 1) % n
                per_ref += abs(x[k1] - x[k]) + abs(y[k1] - y[k])
            assert per == per_ref
            assert np.isclose(per, _perimeter_l1(x, y))


def test_clipped_moments_zero_area():
    x = np.array([0.0, 1.0, 2.0])
    y = np.array([0.0, 1.0, 2.0])
    area, mx, my, per = clipped_moments(x, y, 3)
    assert area == 0.0 and mx == 0.0 and my == 0.0 and per == 8.0
