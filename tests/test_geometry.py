"""Polygon kernels against shapely and closed forms."""

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from floesim.geometry.polygons import bounding_radius, polygon_properties, to_world


def flat(polys):
    rings = [np.asarray(p.exterior.coords)[:-1] for p in polys]
    offsets = np.concatenate(([0], np.cumsum([len(r) for r in rings]))).astype(np.int64)
    xy = np.concatenate(rings)
    return xy[:, 0].copy(), xy[:, 1].copy(), offsets


def polar_moment_reference(poly):
    """∫∫|r - c|² dA by a constrained triangulation (GEOS) and exact triangle moments."""
    c = np.array(poly.centroid.coords[0])
    total = 0.0
    for tri in shapely.constrained_delaunay_triangles(poly).geoms:
        p = np.asarray(tri.exterior.coords)[:3] - c
        d1, d2 = p[1] - p[0], p[2] - p[0]
        a = abs(d1[0] * d2[1] - d1[1] * d2[0]) / 2
        # ∫∫|r|² over a triangle = A/6 (Σ|p_i|² + Σ_{i<j} p_i·p_j)
        s = sum(p[i] @ p[i] for i in range(3)) + p[0] @ p[1] + p[1] @ p[2] + p[0] @ p[2]
        total += a / 6 * s
    return total


def test_rectangle_closed_form():
    a, b = 3000.0, 1200.0
    poly = shapely.box(1e5, -2e5, 1e5 + a, -2e5 + b)
    area, cx, cy, polar = polygon_properties(*flat([poly]))
    assert np.isclose(area[0], a * b, rtol=1e-12)
    assert np.isclose(cx[0], 1e5 + a / 2, rtol=1e-12) and np.isclose(cy[0], -2e5 + b / 2, rtol=1e-12)
    assert np.isclose(polar[0], a * b * (a * a + b * b) / 12, rtol=1e-10)


def test_l_shape_closed_form():
    # L = 2x2 square minus the 1x1 upper-right square.
    poly = shapely.Polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])
    area, cx, cy, polar = polygon_properties(*flat([poly]))
    assert np.isclose(area[0], 3.0)
    assert np.isclose(cx[0], 5 / 6) and np.isclose(cy[0], 5 / 6)
    # Three unit squares with centres (.5,.5), (1.5,.5), (.5,1.5): each 1/6 + d² about the centroid.
    centres = np.array([[0.5, 0.5], [1.5, 0.5], [0.5, 1.5]])
    expected = sum(1 / 6 + np.sum((c - 5 / 6) ** 2) for c in centres)
    assert np.isclose(polar[0], expected, rtol=1e-12)


def random_polygon(seed, concave):
    rng = np.random.default_rng(seed)
    n = rng.integers(3, 25)
    if concave:
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        r = rng.uniform(0.3, 1.0, n) * 10 ** rng.uniform(1, 4)
        p = shapely.Polygon(np.column_stack((r * np.cos(ang), r * np.sin(ang))))
    else:
        p = shapely.MultiPoint(rng.normal(size=(n + 3, 2)) * 10 ** rng.uniform(1, 4)).convex_hull
    p = shapely.affinity.translate(p, *rng.uniform(-1e5, 1e5, 2))
    return shapely.orient_polygons(p) if p.is_valid and p.area > 0 else None


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_random_polygons_match_shapely(seed, concave):
    poly = random_polygon(seed, concave)
    if poly is None:
        return
    area, cx, cy, polar = polygon_properties(*flat([poly]))
    scale = np.sqrt(poly.area)
    assert np.isclose(area[0], poly.area, rtol=1e-9)
    assert abs(cx[0] - poly.centroid.x) < 1e-8 * scale + 1e-9 * abs(poly.centroid.x)
    assert abs(cy[0] - poly.centroid.y) < 1e-8 * scale + 1e-9 * abs(poly.centroid.y)
    assert np.isclose(polar[0], polar_moment_reference(poly), rtol=1e-7)


def test_bounding_radius_and_world_transform():
    poly = shapely.Polygon([(0, 0), (4, 0), (4, 1), (1, 1), (1, 3), (0, 3)])
    px, py, off = flat([poly])
    area, cx, cy, _ = polygon_properties(px, py, off)
    bx, by = px - cx[0], py - cy[0]
    r = bounding_radius(bx, by, off)
    assert np.isclose(r[0], np.max(np.hypot(bx, by)))
    wx, wy = np.empty_like(bx), np.empty_like(by)
    to_world(bx, by, off, np.array([10.0]), np.array([-5.0]), np.array([np.pi / 3]), wx, wy)
    ref = shapely.affinity.rotate(shapely.affinity.translate(poly, -cx[0] + 10, -cy[0] - 5), 60, origin=(10, -5))
    assert np.allclose(np.column_stack((wx, wy)), np.asarray(ref.exterior.coords)[:-1], atol=1e-9)
