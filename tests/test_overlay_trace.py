"""The traced set difference a − b (ridging's loser minus the winner) and union a ∪ b (welding) against GEOS."""

import numpy as np
import pytest
import shapely

from floesim.geometry.overlap import polygons_from_rings
from floesim.geometry.overlay_trace import overlay_rings


def star(rng, n, radius, centre, rmin=0.3):
    ang = (np.arange(n) + rng.uniform(0.05, 0.95, n)) * (2 * np.pi / n)
    r = radius * rng.uniform(rmin, 1.0, n)
    return np.column_stack((centre[0] + r * np.cos(ang), centre[1] + r * np.sin(ang)))


def flat(polys):
    xy = np.concatenate(polys)
    off = np.concatenate(([0], np.cumsum([len(p) for p in polys]))).astype(np.int64)
    return np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), off


def traced(a_polys, b_polys, union=False):
    ax, ay, aoff = flat(a_polys)
    bx, by, boff = flat(b_polys)
    cap = 2 * (ax.size + bx.size) + 16
    out_x, out_y = np.empty(cap), np.empty(cap)
    ring_off, ring_event = np.zeros(cap, dtype=np.int64), np.empty(cap, dtype=np.int64)
    ok = np.zeros(len(a_polys), dtype=np.bool_)
    holed = np.zeros(len(a_polys), dtype=np.bool_)
    n = overlay_rings(ax, ay, aoff, bx, by, boff, out_x, out_y, ring_off, ring_event, ok, holed, union)
    end = ring_off[n]
    parts = polygons_from_rings(out_x[:end], out_y[:end], ring_off[:n + 1]) if n else np.zeros(0, dtype=object)
    return parts, ring_event[:n], ok, holed


@pytest.mark.parametrize("seed, scale, origin", [(0, 1.0, 0.0), (1, 1e3, 0.0), (2, 1e4, 3e5), (3, 2e3, -1e6)])
def test_difference_of_star_pairs_equals_geos(seed, scale, origin):
    rng = np.random.default_rng(seed)
    a, b = [], []
    for _ in range(300):
        centre = origin + rng.uniform(-1, 1, 2) * scale
        a.append(star(rng, int(rng.integers(3, 40)), scale, centre))
        b.append(star(rng, int(rng.integers(3, 40)), scale * rng.uniform(0.3, 1.5),
                      centre + rng.uniform(-1.5, 1.5, 2) * scale))
    parts, event, ok, holed = traced(a, b)
    geos = shapely.difference(polygons_from_rings(*flat(a)), polygons_from_rings(*flat(b)))
    assert ok.sum() >= 150  # the others are disjoint or holed: the comparison is not vacuous
    assert shapely.is_valid(parts).all() and (shapely.get_num_interior_rings(parts) == 0).all()
    area = np.bincount(event, weights=shapely.area(parts), minlength=len(a))
    a_area = shapely.area(polygons_from_rings(*flat(a)))
    for e in np.flatnonzero(ok):
        mine = parts[event == e]
        ref = [p for p in shapely.get_parts(geos[e]) if p.area > 0]
        assert len(mine) == len(ref), e
        assert abs(area[e] - geos[e].area) <= 1e-12 * a_area[e], e
        if mine.size:
            union = shapely.union_all(mine)
            assert shapely.symmetric_difference(union, geos[e]).area <= 1e-9 * a_area[e], e
    # Flagged holed: GEOS's difference has a hole there (b inside a; none may occur in this draw, see
    # test_inside_outside_and_degenerate_pairs), and nothing was written.
    assert not (holed & ok).any() and not np.isin(np.flatnonzero(holed), event).any()
    assert (shapely.get_num_interior_rings(geos[holed]) > 0).all()
    # Pairs left to GEOS are the disjoint ones, and degenerate ones (none here).
    left = ~ok & ~holed
    holed_or_same = shapely.get_num_interior_rings(geos[left]) + np.isclose(shapely.area(geos[left]), a_area[left],
                                                                            rtol=1e-12)
    assert np.all(holed_or_same > 0)


def test_inside_outside_and_degenerate_pairs():
    big = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], dtype=float)
    small = np.array([[4, 4], [6, 4], [6, 6], [4, 6]], dtype=float)
    far = small + 100.0
    bite = np.array([[8, 4], [12, 4], [12, 6], [8, 6]], dtype=float)
    shared_edge = np.array([[10, 0], [20, 0], [20, 10], [10, 10]], dtype=float)
    parts, event, ok, holed = traced([small, big, big, big, big], [big, small, far, bite, shared_edge])
    # a inside b: nothing left, traced; b inside a: a hole, flagged; disjoint: left to the caller
    assert ok.tolist() == [True, False, False, True, False]
    assert holed.tolist() == [False, True, False, False, False]
    assert event.tolist() == [3]
    assert np.isclose(parts[0].area, 100 - 4, rtol=1e-14)
    assert shapely.equals(parts[0], shapely.difference(shapely.Polygon(big), shapely.Polygon(bite)))


def test_difference_that_splits_the_loser_gives_its_parts_counter_clockwise():
    loser = np.array([[0, 0], [10, 0], [10, 2], [0, 2]], dtype=float)
    bar = np.array([[4, -1], [6, -1], [6, 3], [4, 3]], dtype=float) + [0.1, 0.05]
    parts, event, ok, holed = traced([loser], [bar])
    assert ok[0] and event.tolist() == [0, 0]
    assert np.allclose(np.sort(shapely.area(parts)), [7.8, 8.2], rtol=1e-13)
    assert all(shapely.Polygon(p.exterior).exterior.is_ccw for p in parts)


def star_pairs(seed, scale, origin, n=300):
    rng = np.random.default_rng(seed)
    a, b = [], []
    for _ in range(n):
        centre = origin + rng.uniform(-1, 1, 2) * scale
        a.append(star(rng, int(rng.integers(3, 40)), scale, centre))
        b.append(star(rng, int(rng.integers(3, 40)), scale * rng.uniform(0.3, 1.5),
                      centre + rng.uniform(-1.5, 1.5, 2) * scale))
    return a, b


@pytest.mark.parametrize("seed, scale, origin", [(4, 1.0, 0.0), (5, 1e3, 0.0), (6, 1e4, 3e5)])
def test_union_of_star_pairs_equals_geos(seed, scale, origin):
    a, b = star_pairs(seed, scale, origin)
    parts, event, ok, holed = traced(a, b, union=True)
    geos = shapely.union(polygons_from_rings(*flat(a)), polygons_from_rings(*flat(b)))
    assert ok.sum() >= 100  # the comparison is not vacuous
    assert np.array_equal(event, np.flatnonzero(ok))  # one ring per traced union
    assert shapely.is_valid(parts).all()
    for part, e in zip(parts, event):
        assert geos[e].geom_type == "Polygon" and len(geos[e].interiors) == 0, e
        assert abs(part.area - geos[e].area) <= 1e-12 * geos[e].area, e
        assert shapely.symmetric_difference(part, geos[e]).area <= 1e-9 * geos[e].area, e
    # Flagged holed (several boundary rings): GEOS's union has a hole, and nothing was written.
    assert holed.any() and not (holed & ok).any()
    assert (shapely.get_num_interior_rings(geos[holed]) > 0).all()
    # Left to GEOS: disjoint pairs (two polygons) and one polygon inside the other; every union with
    # a hole is flagged (whichever ring the tracer met first: the outer one or a hole).
    a_area, b_area = shapely.area(polygons_from_rings(*flat(a))), shapely.area(polygons_from_rings(*flat(b)))
    left = np.flatnonzero(~ok & ~holed)
    reason = ((shapely.get_type_id(geos[left]) != 3)
              | np.isclose(shapely.area(geos[left]), np.maximum(a_area[left], b_area[left]), rtol=1e-12))
    assert reason.all()
    assert not (shapely.get_num_interior_rings(geos[left]) > 0).any()
