"""Surface-integral point sets of drag against exact polygon moments.

``gauss`` is exact for quadratics: its weights sum to the area and its first
and second moments are the polygon's (shoelace formulas), to 1e-12, for a
concave floe.  ``monte_carlo`` weights sum to the area exactly, its points are
centred on the centroid exactly, and its second
moment is unbiased: over 2 000 samples of 100 points the mean polar moment is
the polygon's within 0.3 % (a fixed seed; the ``(P − 1)/P`` shrinkage that
centring would leave uncorrected is 1 %).
"""

import numpy as np
import pytest

from floesim.plugins.drag.quadrature import gauss_points, monte_carlo_points

# A concave (L-shaped with a slanted edge) floe in its body frame (centroid at the origin below).
RING = np.array([[0.0, 0.0], [3000.0, 0.0], [3000.0, 1000.0], [1200.0, 1400.0], [1000.0, 2500.0], [0.0, 2000.0]])


def moments(ring):
    """Area, centroid and second moments ∫∫x², ∫∫xy, ∫∫y² about the centroid (shoelace)."""
    x, y = ring[:, 0], ring[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    area = cross.sum() / 2
    cx = ((x + x1) * cross).sum() / (6 * area)
    cy = ((y + y1) * cross).sum() / (6 * area)
    ixx = ((x * x + x * x1 + x1 * x1) * cross).sum() / 12 - area * cx * cx
    iyy = ((y * y + y * y1 + y1 * y1) * cross).sum() / 12 - area * cy * cy
    ixy = ((x * y1 + 2 * x * y + 2 * x1 * y1 + x1 * y) * cross).sum() / 24 - area * cx * cy
    return area, cx, cy, ixx, ixy, iyy


def body_ring():
    area, cx, cy, *_ = moments(RING)
    return RING - [cx, cy]


@pytest.mark.parametrize("points", [12, 100, 400])
def test_gauss_points_integrate_quadratics_exactly(points):
    ring = body_ring()
    area, _, _, ixx, ixy, iyy = moments(ring)
    qx, qy, qw, off = gauss_points(ring[:, 0].copy(), ring[:, 1].copy(), np.array([0, len(ring)]), points)
    assert off[-1] == qx.size and qx.size >= 3 * len(ring)
    assert qw.sum() == pytest.approx(area, rel=1e-12)
    scale = area * np.sqrt(area)
    assert abs((qw * qx).sum()) < 1e-12 * scale and abs((qw * qy).sum()) < 1e-12 * scale
    assert (qw * qx * qx).sum() == pytest.approx(ixx, rel=1e-12)
    assert (qw * qx * qy).sum() == pytest.approx(ixy, rel=1e-12)
    assert (qw * qy * qy).sum() == pytest.approx(iyy, rel=1e-12)


def test_monte_carlo_points_weights_centring_and_unbiased_second_moment():
    ring = body_ring()
    area, _, _, ixx, _, iyy = moments(ring)
    copies, points = 2000, 100
    vx = np.tile(ring[:, 0], copies)
    vy = np.tile(ring[:, 1], copies)
    off = np.arange(copies + 1) * len(ring)
    rng = np.random.default_rng(11)
    qx, qy, qw, qoff = monte_carlo_points(vx, vy, off, points, rng, np.full(copies, area))
    assert np.array_equal(qoff, np.arange(copies + 1) * points)
    w = qw.reshape(copies, points)
    assert np.allclose(w.sum(axis=1), area, rtol=1e-14)
    x, y = qx.reshape(copies, points), qy.reshape(copies, points)
    assert np.abs(x.mean(axis=1)).max() < 1e-9 and np.abs(y.mean(axis=1)).max() < 1e-9
    polar = (w * (x * x + y * y)).sum(axis=1)
    assert polar.mean() == pytest.approx(ixx + iyy, rel=3e-3)
