"""The GEOS-free simplicity proof of polygon rings (floesim.geometry.ring_check) and FloeState's use of it.

Soundness: a ring proven simple must be one GEOS accepts, with the orientation GEOS gives it
(tested on small-integer rings, which are full of touching vertices, collinear overlaps and
self-intersections).  Usefulness: ordinary floe outlines are proven simple, so GEOS is left
with the doubtful ones only.  And FloeState's rings are the same to the bit as GEOS's path.
"""

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from floesim.errors import FloeError
from floesim.geometry.ragged import offsets_from_counts
from floesim.geometry.ring_check import DOUBTFUL, SIMPLE_CCW, SIMPLE_CW, reverse_rings, ring_status
from floesim.model.state import _as_rings, _geos_rings


def status_of(xy):
    xy = np.asarray(xy, dtype=np.float64)
    return int(ring_status(np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]),
                           np.array([0, len(xy)], dtype=np.int64))[0])


grid_rings = st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=3, max_size=10)


@settings(max_examples=3000, deadline=None)
@given(grid_rings, st.floats(-1e5, 1e5), st.sampled_from([1e-3, 1.0, 1e3]))
def test_a_ring_proven_simple_is_valid_for_geos_with_its_orientation(points, offset, scale):
    xy = np.array(points, dtype=np.float64) * scale + offset
    status = status_of(xy)
    if status == DOUBTFUL:
        return
    polygon = shapely.Polygon(xy)
    assert shapely.is_valid(polygon), (xy.tolist(), shapely.is_valid_reason(polygon))
    assert polygon.area > 0
    ccw = shapely.orient_polygons(polygon).exterior.coords[:-1] == [tuple(p) for p in xy]
    assert (status == SIMPLE_CCW) == ccw


@pytest.mark.parametrize("xy", [
    [(0, 0), (2, 0), (0, 2), (2, 2)],  # bow tie
    [(0, 0), (2, 0), (2, 2), (1, 0), (0, 2)],  # a vertex touching a non-adjacent edge
    [(0, 0), (4, 0), (4, 2), (2, 2), (2, 0.0), (0, 2)],  # two edges overlapping along a line
    [(0, 0), (2, 0), (3, 0), (1, 0), (1, 2)],  # a spike folding back on its own line
    [(0, 0), (4, 0), (2, 0), (0, 3)],  # a spike folding back, its end on the first edge
    [(0, 0), (2, 0), (2, 0), (2, 2)],  # a zero-length edge
    [(0, 0), (1, 1), (2, 2)],  # no area
])
def test_degenerate_rings_are_left_to_geos(xy):
    assert status_of(xy) == DOUBTFUL


def test_a_vertex_within_round_off_of_an_edge_is_doubtful_and_one_clear_of_it_is_not():
    # A notch whose tip comes within d of the opposite (slightly tilted) edge of a 10 km ring.
    # (Edges whose boxes are apart are apart, however close: the tilt makes the boxes overlap.)
    def notched(d):
        return [(0, 0), (1e4, 1e-6), (1e4, 1e4), (6e3, 1e4), (5e3, 5e-7 + d), (4e3, 1e4), (0, 1e4)]
    assert status_of(notched(1e-9)) == DOUBTFUL
    assert status_of(notched(1e-3)) == SIMPLE_CCW
    assert shapely.is_valid(shapely.Polygon(notched(1e-3)))


def floe_outline(rng, n, cx, cy, radius):
    angle = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = radius * (1 + 0.3 * rng.random(n))
    return np.column_stack((cx + r * np.cos(angle), cy + r * np.sin(angle)))


def test_floe_outlines_and_voronoi_cells_are_proven_simple_in_both_orientations():
    rng = np.random.default_rng(3)
    rings = [floe_outline(rng, int(n), *rng.uniform(-5e4, 5e4, 2), rng.uniform(10, 1e4))
             for n in rng.integers(3, 400, 200)]
    cells = shapely.get_parts(shapely.voronoi_polygons(shapely.MultiPoint(rng.uniform(0, 1e5, (300, 2)))))
    rings += [np.array(c.exterior.coords[:-1]) for c in cells]
    for xy in rings:
        assert status_of(xy) == SIMPLE_CCW if shapely.Polygon(xy).exterior.is_ccw else SIMPLE_CW
        assert status_of(xy[::-1]) != DOUBTFUL


def test_reverse_rings_flips_like_geos_keeping_the_first_vertex():
    rng = np.random.default_rng(4)
    rings = [floe_outline(rng, n, 0.0, 0.0, 1e3)[::-1] for n in (3, 4, 17)]
    x, y = (np.concatenate([r[:, k] for r in rings]) for k in (0, 1))
    offsets = offsets_from_counts([len(r) for r in rings])
    reverse_rings(x, y, offsets, np.array([0, 1, 2]))
    for k, r in enumerate(rings):
        oriented = np.array(shapely.orient_polygons(shapely.Polygon(r)).exterior.coords[:-1])
        assert np.array_equal(np.column_stack((x, y))[offsets[k]:offsets[k + 1]], oriented)


def test_state_rings_equal_the_geos_path_to_the_bit():
    rng = np.random.default_rng(5)
    polygons = []
    for n in rng.integers(3, 200, 300):
        xy = floe_outline(rng, int(n), *rng.uniform(-5e4, 5e4, 2), rng.uniform(10, 1e4))
        xy = xy[::-1] if rng.random() < 0.5 else xy
        polygons.append(shapely.Polygon(xy) if rng.random() < 0.5 else xy)
    geoms = np.array([p if isinstance(p, shapely.Polygon) else shapely.Polygon(p) for p in polygons], dtype=object)
    fast = _as_rings(polygons)
    reference = _geos_rings(geoms, [str(k) for k in range(len(polygons))])
    for a, b in zip(fast, reference):
        assert a.dtype == b.dtype and np.array_equal(a, b)


def test_doubtful_rings_get_geos_verdict_and_the_floes_name():
    square = [(0, 0), (10, 0), (10, 10), (0, 10)]
    closed = [*square, (0, 0)]  # a closing vertex: doubtful here, valid for GEOS
    wx, wy, counts = _as_rings([np.array(square, float), np.array(closed, float)])
    assert counts.tolist() == [4, 4] and np.array_equal(wx[:4], wx[4:]) and np.array_equal(wy[:4], wy[4:])
    with pytest.raises(FloeError, match=r"floe 1: invalid polygon \(Self-intersection"):
        _as_rings([np.array(square, float), np.array([(0, 0), (2, 0), (0, 2), (2, 2)], float)])
    with pytest.raises(FloeError, match="floe 0: polygons with holes are not supported"):
        _as_rings([shapely.Polygon(square, holes=[[(4, 4), (6, 4), (6, 6)]])])
    with pytest.raises(FloeError, match=r"floe 0: invalid polygon \(empty\)"):
        _as_rings([shapely.Polygon()])


def test_floes_from_rings_equal_floes_from_vertex_lists():
    import floesim

    rng = np.random.default_rng(6)
    outlines = [floe_outline(rng, n, x, 0.0, 800.0) for n, x in ((5, 0.0), (40, 3e3), (9, 6e3))]
    outlines[1] = outlines[1][::-1]  # clockwise: made counter-clockwise either way
    rings = floesim.Rings(np.concatenate([o[:, 0] for o in outlines]), np.concatenate([o[:, 1] for o in outlines]),
                          offsets_from_counts([len(o) for o in outlines]))
    x_before = rings.x.copy()
    a, b = floesim.FloeState(917.0), floesim.FloeState(917.0)
    a.add(outlines, 1.0, u=0.1)
    b.add(rings, 1.0, u=0.1)
    assert np.array_equal(rings.x, x_before)  # the caller's arrays are not changed
    for name in ("vx", "vy", "offsets", "x", "y", "area", "mass", "inertia", "rmax", "u"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    smaller = [0.5 * (o - o.mean(axis=0)) + o.mean(axis=0) for o in outlines[:2]]
    a.reshape([0, 1], smaller, motion="rigid")
    b.reshape([0, 1], floesim.Rings(*(np.concatenate([o[:, k] for o in smaller]) for k in (0, 1)),
                                    offsets_from_counts([len(o) for o in smaller])), motion="rigid")
    for name in ("vx", "vy", "offsets", "x", "y", "area", "inertia"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_bad_rings_are_named():
    import floesim

    state = floesim.FloeState(917.0)
    x = np.array([0.0, 1, 1, 0, 0, 1])
    y = np.array([0.0, 0, 1, 1, 0, 0])
    with pytest.raises(FloeError, match="floe 1: a polygon needs n>=3 vertices, got 2"):
        state.add(floesim.Rings(x, y, np.array([0, 4, 6])), 1.0)
    y[5] = np.nan
    with pytest.raises(FloeError, match="floe 1: polygon has non-finite vertices"):
        state.add(floesim.Rings(x, y, np.array([0, 3, 6])), 1.0)
    with pytest.raises(FloeError, match="Rings: offsets"):
        state.add(floesim.Rings(x, y, np.array([0, 3, 7])), 1.0)
    bow_tie = floesim.Rings(np.array([0.0, 2, 0, 2]), np.array([0.0, 0, 2, 2]), np.array([0, 4]))
    with pytest.raises(FloeError, match=r"floe 0: invalid polygon \(Self-intersection"):
        state.add(bow_tie, 1.0)
    assert state.n == 0
