"""ShapeCache: per-floe convexity, convex pieces and cell size, rebuilt only for changed floes."""

import numpy as np

import floesim
from floesim.geometry.broad_phase import choose_cell_size
from floesim.geometry.overlap import decompose_polygons, overlap_regions, polygon_is_convex
from floesim.geometry.shape_cache import ShapeCache


def star(cx, cy, r, k=7, seed=0):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 2 * np.pi, 2 * k))
    rad = np.where(np.arange(2 * k) % 2 == 0, r, 0.45 * r) * rng.uniform(0.9, 1.1, 2 * k)
    return np.c_[cx + rad * np.cos(t), cy + rad * np.sin(t)]


def square(cx, cy, s):
    return np.array([[cx, cy], [cx + s, cy], [cx + s, cy + s], [cx, cy + s]], float)


def assert_same(dec, ref):
    for a, b in zip(dec, ref):
        assert a.dtype == b.dtype and np.array_equal(a, b)


def test_pieces_follow_the_floes_and_only_new_shapes_are_rebuilt():
    state = floesim.FloeState(920.0)
    state.add([star(0, 0, 1000, seed=k) if k % 2 else square(3000 * k, 0, 800) for k in range(10)], 1.0)
    cache = ShapeCache()
    cache.update(state.vx, state.vy, state.offsets, state.shape_key, state.rmax)
    assert cache.rebuilt == 10
    assert np.array_equal(cache.is_convex, polygon_is_convex(state.vx, state.vy, state.offsets))
    assert_same(cache.decomposition, decompose_polygons(state.vx, state.vy, state.offsets))
    assert cache.cell_size == choose_cell_size(state.rmax)
    # An unchanged state (moved floes) costs nothing.
    state.x += 5.0
    cache.update(state.vx, state.vy, state.offsets, state.shape_key, state.rmax)
    assert cache.rebuilt == 10
    # Remove three floes, add two: only the two new ones are decomposed, the others' pieces move.
    state.remove([1, 4, 8])
    state.add([star(9e3, 9e3, 700, seed=42), square(-5e3, 0, 300)], 1.0)
    cache.update(state.vx, state.vy, state.offsets, state.shape_key, state.rmax)
    assert cache.rebuilt == 12
    assert np.array_equal(cache.is_convex, polygon_is_convex(state.vx, state.vy, state.offsets))
    assert_same(cache.decomposition, decompose_polygons(state.vx, state.vy, state.offsets))
    assert cache.cell_size == choose_cell_size(state.rmax)


def test_cached_pieces_give_the_same_regions_with_obstacles_appended():
    """A decomposition of the floes only (obstacles appended after them) is completed by overlap_regions."""
    a = star(0, 0, 1000, seed=1)
    b = a + [600.0, 0.0]  # same shape shifted: many degenerate (touching, collinear) configurations
    wall = np.array([[-3000, -3000], [3000, -3000], [3000, -800], [-3000, -800]], float)
    polys = [a, b, a + [0.0, 0.0]]
    state = floesim.FloeState(920.0)
    state.add(polys, 1.0)
    cache = ShapeCache()
    cache.update(state.vx, state.vy, state.offsets, state.shape_key, state.rmax)
    px, py = state.world_vertices()
    px = np.r_[px, wall[:, 0]]
    py = np.r_[py, wall[:, 1]]
    offsets = np.r_[state.offsets, state.offsets[-1] + 4]
    pi, pj = np.array([0, 0, 1, 0, 1]), np.array([1, 2, 2, 3, 3])
    conv = np.r_[cache.is_convex, True]
    got = overlap_regions(px, py, offsets, pi, pj, 0.0, 0.0, is_convex=conv, decomposition=cache.decomposition)
    ref = overlap_regions(px, py, offsets, pi, pj, 0.0, 0.0, is_convex=conv, method="pieces")
    assert np.array_equal(got.pair, ref.pair)
    assert np.allclose(got.area, ref.area, rtol=1e-12) and np.allclose(got.cx, ref.cx, rtol=1e-12)
