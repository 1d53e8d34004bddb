"""Tests of floesim.geometry.broad_phase against an O(N^2) brute-force reference."""

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from floesim.geometry import broad_phase as bp
from floesim.geometry.broad_phase import (
    brute_force_pairs,
    candidate_obstacle_pairs,
    candidate_pairs,
)


def as_set(out):
    pi, pj, sx, sy = out
    return set(zip(pi.tolist(), pj.tolist(), sx.tolist(), sy.tolist()))


def check_against_brute(x, y, r, dom, px, py, **kw):
    out = candidate_pairs(x, y, r, dom, px, py, **kw)
    pi, pj, sx, sy = out
    assert pi.dtype == np.int64 and pj.dtype == np.int64
    assert sx.dtype == np.float64 and sy.dtype == np.float64
    assert np.all(pi < pj)
    got = as_set(out)
    assert len(got) == pi.size, "duplicate (i, j, shift)"
    ref = as_set(brute_force_pairs(x, y, r, dom, px, py))
    assert got == ref
    if not px:
        assert np.all(sx == 0)
    if not py:
        assert np.all(sy == 0)
    return out


def random_case(rng, n, px, py, spread=1.0):
    L = rng.uniform(1.0, 50.0, 2)
    x = rng.uniform(0, L[0], n)
    y = rng.uniform(0, L[1], n)
    r = rng.lognormal(0.0, spread, n) * rng.uniform(0.02, 0.3) * min(L)
    if px:
        r = np.minimum(r, L[0] / 2)
    if py:
        r = np.minimum(r, L[1] / 2)
    return x, y, r, (0.0, L[0], 0.0, L[1])


@pytest.mark.parametrize("px,py", [(False, False), (True, False), (False, True), (True, True)])
def test_random_matches_brute_force(px, py):
    rng = np.random.default_rng(1234 + 2 * px + py)
    for trial in range(60):
        n = int(rng.integers(0, 120))
        x, y, r, dom = random_case(rng, n, px, py, spread=rng.uniform(0.1, 1.5))
        cs = None if trial % 3 == 0 else rng.uniform(0.02, 0.5) * min(dom[1], dom[3])
        check_against_brute(x, y, r, dom, px, py, cell_size=cs)


def test_very_unequal_radii():
    rng = np.random.default_rng(7)
    for px in (False, True):
        n = 300
        x = rng.uniform(0, 100, n)
        y = rng.uniform(0, 100, n)
        r = rng.uniform(0.05, 0.5, n)
        r[:5] = [49.0, 30.0, 20.0, 45.0, 10.0]  # a few giants among small floes
        check_against_brute(x, y, r, (0, 100, 0, 100), px, px)
        # cell size set by the small floes: giants span many cells
        check_against_brute(x, y, r, (0, 100, 0, 100), px, px, cell_size=0.7)


def test_all_floes_in_one_cell():
    rng = np.random.default_rng(3)
    x = rng.uniform(40, 41, 80)
    y = rng.uniform(40, 41, 80)
    r = rng.uniform(0.01, 0.3, 80)
    out = check_against_brute(x, y, r, (0, 100, 0, 100), False, False, cell_size=50.0)
    assert out[0].size > 0
    # one single cell for the whole domain, periodic too
    check_against_brute(x, y, r, (0, 100, 0, 100), True, True, cell_size=1000.0)


def test_empty_and_single():
    for px in (False, True):
        e = np.empty(0)
        out = candidate_pairs(e, e, e, (0, 1, 0, 1), px, px)
        assert all(a.size == 0 for a in out)
        assert out[0].dtype == np.int64 and out[2].dtype == np.float64
        out = candidate_pairs([0.5], [0.5], [0.2], (0, 1, 0, 1), px, px)
        assert all(a.size == 0 for a in out)
    out = candidate_obstacle_pairs([], [], [], [1.0], [1.0], [1.0], (0, 2, 0, 2))
    assert all(a.size == 0 for a in out)
    out = candidate_obstacle_pairs([1.0], [1.0], [1.0], [], [], [], (0, 2, 0, 2))
    assert all(a.size == 0 for a in out)


def test_floes_at_the_very_edge():
    L = 10.0
    eps = np.nextafter(L, 0.0)
    x = np.array([0.0, eps, 0.0, eps, 5.0, 5.0, 0.0, eps])
    y = np.array([0.0, 0.0, eps, eps, 0.0, eps, 5.0, 5.0])
    r = np.full(x.size, 0.6)
    for px in (False, True):
        for py in (False, True):
            out = check_against_brute(x, y, r, (0, L, 0, L), px, py)
            if px and py:
                # the four corner floes are mutual neighbours through the sides
                corners = {(a, b) for a, b, _, _ in as_set(out) if a < 4 and b < 4}
                assert corners == {(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)}
    # a domain not starting at the origin
    check_against_brute(x - 3.0, y + 7.0, r, (-3.0, L - 3.0, 7.0, L + 7.0), True, True)


def test_tiny_periodic_domain_direct_and_through_side():
    L = 10.0
    x = np.array([1.0, 6.0])
    y = np.array([1.0, 1.0])
    r = np.array([4.9, 4.9])
    got = as_set(candidate_pairs(x, y, r, (0, L, 0, 100), True, False))
    assert got == {(0, 1, 0.0, 0.0), (0, 1, -L, 0.0)}
    got = as_set(candidate_pairs(x, y, r, (0, L, 0, 100), True, False, cell_size=3.0))
    assert got == {(0, 1, 0.0, 0.0), (0, 1, -L, 0.0)}
    # both sides at once, in both directions, for many tiny random domains
    rng = np.random.default_rng(11)
    for _ in range(100):
        n = int(rng.integers(2, 12))
        L2 = rng.uniform(1, 3, 2)
        x = rng.uniform(0, L2[0], n)
        y = rng.uniform(0, L2[1], n)
        r = rng.uniform(0.1, 0.5, n) * min(L2)
        cs = rng.uniform(0.1, 2.0)
        check_against_brute(x, y, r, (0, L2[0], 0, L2[1]), True, True, cell_size=cs)


def test_floe_larger_than_half_periodic_domain():
    x = np.array([1.0, 5.0, 8.0])
    y = np.array([1.0, 5.0, 8.0])
    r = np.array([1.0, 5.5, 1.0])
    with pytest.raises(ValueError, match="floe 1 larger than half the periodic domain"):
        candidate_pairs(x, y, r, (0, 10, 0, 100), True, False)
    with pytest.raises(ValueError, match="floe 1 larger than half the periodic domain"):
        candidate_pairs(x, y, r, (0, 100, 0, 10), False, True)
    # exactly half: allowed (contact with its own image needs 2r > L)
    r[1] = 5.0
    check_against_brute(x, y, r, (0, 10, 0, 10), True, True)
    # non-periodic: no restriction
    r[1] = 50.0
    check_against_brute(x, y, r, (0, 10, 0, 10), False, False)


def test_invalid_input():
    with pytest.raises(ValueError):
        candidate_pairs([0.0, 1.0], [0.0], [1.0, 1.0], (0, 1, 0, 1))
    with pytest.raises(ValueError, match="finite"):
        candidate_pairs([0.0, np.nan], [0.0, 0.0], [1.0, 1.0], (0, 1, 0, 1))
    with pytest.raises(ValueError, match=">= 0"):
        candidate_pairs([0.0, 1.0], [0.0, 0.0], [1.0, -1.0], (0, 1, 0, 1))
    with pytest.raises(ValueError, match="domain"):
        candidate_pairs([0.0, 1.0], [0.0, 0.0], [1.0, 1.0], None, True)


def test_floes_outside_open_domain_and_default_domain():
    rng = np.random.default_rng(5)
    x = rng.uniform(-50, 150, 200)
    y = rng.uniform(-50, 150, 200)
    r = rng.uniform(0.5, 6, 200)
    check_against_brute(x, y, r, (0, 100, 0, 100), False, False)
    got = as_set(candidate_pairs(x, y, r))  # domain=None: box of the centres
    assert got == as_set(brute_force_pairs(x, y, r))


def test_sorted_output_and_max_cells():
    rng = np.random.default_rng(9)
    x, y, r, dom = random_case(rng, 300, True, True)
    pi, pj, sx, sy = candidate_pairs(x, y, r, dom, True, True, sort=True)
    keys = np.stack([pi, pj, sx, sy], 1)
    assert keys.shape[0] > 0
    assert np.all(np.lexsort((sy, sx, pj, pi)) == np.arange(pi.size))
    # tiny cells with a cap on the number of cells: same answer
    check_against_brute(x, y, r, dom, True, True, cell_size=1e-3, max_cells=50)


def test_zero_radius_and_coincident_centres():
    x = np.array([1.0, 1.0, 1.0, 2.0])
    y = np.array([1.0, 1.0, 1.0, 1.0])
    r = np.array([0.0, 0.0, 0.5, 0.5])
    got = as_set(candidate_pairs(x, y, r, (0, 4, 0, 4)))
    # circles touching exactly (distance == r_i + r_j) are not candidates
    assert got == {(0, 2, 0.0, 0.0), (1, 2, 0.0, 0.0)}
    check_against_brute(x, y, r, (0, 4, 0, 4), True, True)


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(
    data=st.lists(
        st.tuples(st.floats(0, 1, allow_nan=False), st.floats(0, 1, allow_nan=False),
                  st.floats(0, 0.5, allow_nan=False)),
        min_size=0, max_size=40),
    lx=st.floats(0.5, 20), ly=st.floats(0.5, 20),
    px=st.booleans(), py=st.booleans(),
    cs=st.one_of(st.none(), st.floats(0.05, 10)),
)
def test_hypothesis_matches_brute_force(data, lx, ly, px, py, cs):
    a = np.array(data, dtype=float).reshape(-1, 3)
    x = np.minimum(a[:, 0] * lx, np.nextafter(lx, 0))
    y = np.minimum(a[:, 1] * ly, np.nextafter(ly, 0))
    r = a[:, 2] * min(lx, ly)  # <= half of the smaller period
    check_against_brute(x, y, r, (0, lx, 0, ly), px, py, cell_size=cs)


# --------------------------------------------------------------------------
# obstacles
# --------------------------------------------------------------------------


def check_obstacles(x, y, r, ox, oy, orad, dom, px, py, **kw):
    out = candidate_obstacle_pairs(x, y, r, ox, oy, orad, dom, px, py, **kw)
    assert out[0].dtype == np.int64 and out[1].dtype == np.int64
    got = as_set(out)
    assert len(got) == out[0].size
    assert got == as_set(brute_force_pairs(x, y, r, dom, px, py, ox, oy, orad))
    return out


@pytest.mark.parametrize("px,py", [(False, False), (True, True), (True, False)])
def test_obstacles_match_brute_force(px, py):
    rng = np.random.default_rng(21 + px + 2 * py)
    for trial in range(40):
        n = int(rng.integers(0, 80))
        x, y, r, dom = random_case(rng, n, px, py)
        m = int(rng.integers(0, 12))
        L = min(dom[1], dom[3])
        ox = rng.uniform(-0.3 * dom[1], 1.3 * dom[1], m)  # may lie outside
        oy = rng.uniform(-0.3 * dom[3], 1.3 * dom[3], m)
        orad = rng.lognormal(-1.0, 1.0, m) * L  # may be larger than the domain
        cs = None if trial % 2 else rng.uniform(0.05, 0.5) * L
        check_obstacles(x, y, r, ox, oy, orad, dom, px, py, cell_size=cs)


def test_obstacle_shift_convention():
    # floe near the right side, obstacle near the left side, periodic in x
    out = candidate_obstacle_pairs([9.5], [5.0], [0.4], [0.2], [5.0], [0.4],
                                   (0, 10, 0, 10), True, False)
    assert as_set(out) == {(0, 0, 10.0, 0.0)}  # obstacle image at x = 10.2


def test_kernels_are_cached():
    kernels = [v for v in vars(bp).values() if isinstance(v, numba.core.registry.CPUDispatcher)]
    assert len(kernels) >= 4
    for k in kernels:
        assert k._cache.__class__.__name__ == "FunctionCache", k


def test_wrap_is_wrap_index_and_floor_division():
    """The grid build's one-division wrap gives the cell index and wrap count it replaced."""
    from floesim.geometry.broad_phase import _wrap
    from floesim.geometry.polygons import wrap_index

    for n in (1, 2, 3, 7, 17, 1000):
        for a in range(-3 * n - 2, 3 * n + 3):
            c, w = _wrap(a, n)
            assert (c, w) == (wrap_index(a, n), (a - wrap_index(a, n)) // n) == (a % n, a // n)
