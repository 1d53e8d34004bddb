"""Tests of floesim.geometry.rasterize against shapely."""

import numba
import numpy as np
import pytest
from shapely.affinity import translate
from shapely.geometry import Polygon, box

from floesim.geometry import rasterize as rz
from floesim.geometry.rasterize import cell_area, cell_sums, polygon_cell_overlaps


def star(rng, cx, cy, R, nv):
    """Random star-shaped (generally concave) simple polygon, CCW."""
    ang = np.sort(rng.uniform(0, 2 * np.pi, nv))
    while np.diff(np.r_[ang, ang[0] + 2 * np.pi]).max() >= np.pi:  # keep it simple
        ang = np.sort(rng.uniform(0, 2 * np.pi, nv))
    rad = R * rng.uniform(0.25, 1.0, nv)
    return cx + rad * np.cos(ang), cy + rad * np.sin(ang)


def pack(polys):
    px = np.concatenate([p[0] for p in polys]) if polys else np.empty(0)
    py = np.concatenate([p[1] for p in polys]) if polys else np.empty(0)
    off = np.concatenate([[0], np.cumsum([len(p[0]) for p in polys])]).astype(np.int64)
    return px, py, off


def cells_dense(f, c, a, k, n_cells):
    out = np.zeros(n_cells)
    np.add.at(out, c[f == k], a[f == k])
    return out


def cell_boxes(grid):
    x0, x1, y0, y1, nx, ny = grid
    dx = (x1 - x0) / nx
    dy = (y1 - y0) / ny
    return [box(x0 + ix * dx, y0 + iy * dy, x0 + (ix + 1) * dx, y0 + (iy + 1) * dy)
            for iy in range(ny) for ix in range(nx)]


def check_rows(f, c, a, cx, cy, grid):
    assert f.dtype == np.int64 and c.dtype == np.int64
    assert a.dtype == cx.dtype == cy.dtype == np.float64
    assert np.all(a > 0)
    assert np.all(np.diff(f) >= 0)  # grouped by polygon
    keys = f * (grid[4] * grid[5]) + c
    assert np.unique(keys).size == keys.size  # one row per (polygon, cell)
    # centroids inside their cell
    x0, x1, y0, y1, nx, ny = grid
    dx = (x1 - x0) / nx
    dy = (y1 - y0) / ny
    ix = c % nx
    iy = c // nx
    tol = 1e-9 * max(dx, dy)
    assert np.all(cx >= x0 + ix * dx - tol) and np.all(cx <= x0 + (ix + 1) * dx + tol)
    assert np.all(cy >= y0 + iy * dy - tol) and np.all(cy <= y0 + (iy + 1) * dy + tol)


def test_polygon_areas_match_shapely():
    rng = np.random.default_rng(0)
    grid = (-5.0, 15.0, 3.0, 20.0, 23, 19)
    polys = []
    for k in range(150):
        R = rng.uniform(0.05, 3.0)
        x, y = star(rng, rng.uniform(-2, 12), rng.uniform(6, 17), R, int(rng.integers(3, 40)))
        if k % 4 == 0:
            x, y = x[::-1], y[::-1]  # CW accepted too
        polys.append((x, y))
    px, py, off = pack(polys)
    f, c, a, cx, cy = polygon_cell_overlaps(px, py, off, grid)
    check_rows(f, c, a, cx, cy, grid)
    sums = np.bincount(f, weights=a, minlength=len(polys))
    for k, (x, y) in enumerate(polys):
        P = Polygon(np.c_[x, y])
        assert P.is_valid
        assert sums[k] == pytest.approx(P.area, rel=1e-9, abs=0)
        # area-weighted centroid of the pieces = polygon centroid
        s = f == k
        assert np.sum(a[s] * cx[s]) / sums[k] == pytest.approx(P.centroid.x, abs=1e-9)
        assert np.sum(a[s] * cy[s]) / sums[k] == pytest.approx(P.centroid.y, abs=1e-9)


def test_cell_areas_match_shapely_intersection():
    rng = np.random.default_rng(1)
    grid = (0.0, 10.0, 0.0, 8.0, 11, 7)
    boxes = cell_boxes(grid)
    ca = cell_area(grid)
    polys = [star(rng, rng.uniform(-1, 11), rng.uniform(-1, 9), rng.uniform(0.3, 4.0),
                  int(rng.integers(3, 25))) for _ in range(25)]
    px, py, off = pack(polys)
    f, c, a, cx, cy = polygon_cell_overlaps(px, py, off, grid)
    check_rows(f, c, a, cx, cy, grid)
    for k, (x, y) in enumerate(polys):
        P = Polygon(np.c_[x, y])
        dense = cells_dense(f, c, a, k, len(boxes))
        ref = np.array([P.intersection(b).area for b in boxes])
        # every cell, including the ones without a row, and the part outside
        # the (non-periodic) grid is ignored
        np.testing.assert_allclose(dense, ref, rtol=0, atol=1e-9 * ca)
        s = np.flatnonzero(f == k)
        for row in s:
            piece = P.intersection(boxes[c[row]])
            assert cx[row] == pytest.approx(piece.centroid.x, abs=1e-9)
            assert cy[row] == pytest.approx(piece.centroid.y, abs=1e-9)


def test_vertices_on_grid_lines_and_comb():
    grid = (0.0, 6.0, 0.0, 4.0, 6, 4)
    # axis-aligned 2 x 3 block exactly on grid lines: exactly 6 full cells
    x = np.array([1.0, 3.0, 3.0, 1.0])
    y = np.array([0.0, 0.0, 3.0, 3.0])
    # concave comb with teeth along grid lines, collinear vertices included
    xc = np.array([0.0, 6.0, 6.0, 5.0, 5.0, 4.0, 4.0, 3.0, 3.0, 2.0, 2.0, 1.0, 1.0, 0.5, 0.0])
    yc = np.array([0.0, 0.0, 4.0, 4.0, 1.0, 1.0, 4.0, 4.0, 1.0, 1.0, 4.0, 4.0, 1.0, 1.0, 1.0])
    px, py, off = pack([(x, y), (xc, yc)])
    f, c, a, cx, cy = polygon_cell_overlaps(px, py, off, grid)
    check_rows(f, c, a, cx, cy, grid)
    s = f == 0
    assert sorted(c[s].tolist()) == [1, 2, 7, 8, 13, 14]
    np.testing.assert_allclose(a[s], 1.0, rtol=1e-12)
    boxes = cell_boxes(grid)
    P = Polygon(np.c_[xc, yc])
    assert P.is_valid
    ref = np.array([P.intersection(b).area for b in boxes])
    np.testing.assert_allclose(cells_dense(f, c, a, 1, 24), ref, atol=1e-12)
    assert np.count_nonzero(f == 1) == np.count_nonzero(ref > 1e-12)


def test_polygon_exactly_one_cell_concentration_one():
    grid = (100.0, 200.0, -50.0, 50.0, 10, 10)
    # cell (ix=3, iy=6): [130, 140] x [10, 20]
    x = np.array([130.0, 140.0, 140.0, 130.0])
    y = np.array([10.0, 10.0, 20.0, 20.0])
    for per in (False, True):
        f, c, a, cx, cy = polygon_cell_overlaps(x, y, [0, 4], grid, per, per)
        assert c.tolist() == [6 * 10 + 3]
        conc = cell_sums(f, c, a, None, 100) / cell_area(grid)
        assert conc[63] == pytest.approx(1.0, rel=1e-12)
        assert np.count_nonzero(conc) == 1
        conc2 = cell_sums(f, c, a, np.ones(1), 100) / cell_area(grid)
        np.testing.assert_array_equal(conc, conc2)
        assert cx[0] == pytest.approx(135.0) and cy[0] == pytest.approx(15.0)


def periodic_reference(P, grid, px_, py_):
    """Per-cell area of a polygon wrapped into a periodic grid (shapely)."""
    x0, x1, y0, y1, nx, ny = grid
    Lx, Ly = x1 - x0, y1 - y0
    kx = range(-2, 3) if px_ else (0,)
    ky = range(-2, 3) if py_ else (0,)
    boxes = cell_boxes(grid)
    ref = np.zeros(len(boxes))
    for i in kx:
        for j in ky:
            Q = translate(P, i * Lx, j * Ly)
            ref += np.array([Q.intersection(b).area for b in boxes])
    return ref


@pytest.mark.parametrize("px_,py_", [(True, False), (False, True), (True, True)])
def test_periodic_wrap_conserves_area(px_, py_):
    rng = np.random.default_rng(2 + px_ + 2 * py_)
    grid = (0.0, 10.0, 0.0, 6.0, 9, 5)
    boxes = cell_boxes(grid)
    ca = cell_area(grid)
    # polygons straddling sides and corners, one wider than the period in x
    centres = [(0.2, 3.0), (9.9, 3.0), (5.0, 0.1), (5.0, 5.8), (0.1, 0.1), (9.7, 5.9)]
    polys = [star(rng, cxx, cyy, rng.uniform(1.0, 2.9), int(rng.integers(5, 30)))
             for cxx, cyy in centres]
    wide = (np.array([-1.5, 11.2, 11.2, 6.0, 4.0, -1.5]), np.array([2.0, 2.0, 3.5, 2.6, 3.5, 3.5]))
    polys.append(wide)
    px, py, off = pack(polys)
    f, c, a, cx, cy = polygon_cell_overlaps(px, py, off, grid, px_, py_)
    check_rows(f, c, a, cx, cy, grid)
    for k, (x, y) in enumerate(polys):
        P = Polygon(np.c_[x, y])
        assert P.is_valid
        dense = cells_dense(f, c, a, k, len(boxes))
        ref = periodic_reference(P, grid, px_, py_)
        np.testing.assert_allclose(dense, ref, rtol=0, atol=1e-9 * ca)
        if px_ and py_:
            assert dense.sum() == pytest.approx(P.area, rel=1e-9)
        # area-weighted piece centroids wrap back to the polygon's centroid
        if k == 0 and px_:
            s = f == k
            ux = np.where(cx[s] > 5.0, cx[s] - 10.0, cx[s])  # polygon 0 is at x ~ 0
            cover = P.intersection(box(-10, 0 if not py_ else -10, 20, 6 if not py_ else 20))
            assert np.sum(a[s] * ux) / a[s].sum() == pytest.approx(cover.centroid.x, abs=1e-9)


def test_periodic_polygon_spanning_more_than_a_period():
    # a strip wider than the domain in x overlaps its own images: one row per
    # (polygon, cell), areas summed over the images
    grid = (0.0, 4.0, 0.0, 4.0, 4, 4)
    x = np.array([-0.5, 9.25, 9.25, -0.5])
    y = np.array([1.0, 1.0, 1.5, 1.5])
    f, c, a, cx, cy = polygon_cell_overlaps(x, y, [0, 4], grid, True, False)
    check_rows(f, c, a, cx, cy, grid)
    assert a.sum() == pytest.approx(9.75 * 0.5, rel=1e-12)
    ref = periodic_reference(Polygon(np.c_[x, y]), grid, True, False)
    np.testing.assert_allclose(cells_dense(f, c, a, 0, 16), ref, atol=1e-12)


def test_outside_and_degenerate_polygons():
    grid = (0.0, 1.0, 0.0, 1.0, 4, 4)
    tri_out = (np.array([2.0, 3.0, 2.5]), np.array([2.0, 2.0, 3.0]))   # outside
    seg = (np.array([0.1, 0.9]), np.array([0.1, 0.9]))                 # 2 vertices
    flat = (np.array([0.1, 0.5, 0.9]), np.array([0.1, 0.5, 0.9]))      # zero area
    sq = (np.array([0.1, 0.2, 0.2, 0.1]), np.array([0.1, 0.1, 0.2, 0.2]))
    px, py, off = pack([tri_out, seg, flat, sq])
    f, c, a, cx, cy = polygon_cell_overlaps(px, py, off, grid)
    assert f.tolist() == [3] and c.tolist() == [0]
    assert a[0] == pytest.approx(0.01)
    # outside, but periodic: wrapped in
    f, c, a, cx, cy = polygon_cell_overlaps(px, py, off, grid, True, True)
    assert set(f.tolist()) == {0, 3}
    assert a[f == 0].sum() == pytest.approx(0.5)
    # empty input
    out = polygon_cell_overlaps(np.empty(0), np.empty(0), [0], grid)
    assert all(o.size == 0 for o in out)
    assert cell_sums(*out[:3], None, 16).tolist() == [0.0] * 16
    with pytest.raises(ValueError):
        polygon_cell_overlaps(px, py, off[:-1], grid)
    with pytest.raises(ValueError):
        polygon_cell_overlaps(px, py, off, (0, 1, 0, 1, 0, 4))


def test_cell_sums_weighted_fields():
    rng = np.random.default_rng(4)
    grid = (0.0, 20.0, 0.0, 20.0, 8, 8)
    polys = [star(rng, rng.uniform(2, 18), rng.uniform(2, 18), rng.uniform(0.5, 3), 12)
             for _ in range(30)]
    px, py, off = pack(polys)
    f, c, a, cx, cy = polygon_cell_overlaps(px, py, off, grid)
    n = grid[4] * grid[5]
    mass = rng.uniform(1, 2, 30)          # kg m^-2
    u = rng.normal(size=30)               # m s^-1
    m_cell = cell_sums(f, c, a, mass, n)
    mu_cell = cell_sums(f, c, a, mass * u, n)
    ref_m = np.zeros(n)
    ref_mu = np.zeros(n)
    np.add.at(ref_m, c, a * mass[f])
    np.add.at(ref_mu, c, a * mass[f] * u[f])
    np.testing.assert_allclose(m_cell, ref_m, rtol=1e-12)
    np.testing.assert_allclose(mu_cell, ref_mu, rtol=1e-12)
    two = cell_sums(f, c, a, np.c_[mass, mass * u], n)
    assert two.shape == (n, 2)
    np.testing.assert_allclose(two[:, 1], mu_cell, rtol=1e-12)
    total = sum(Polygon(np.c_[x, y]).area for x, y in polys)
    assert cell_sums(f, c, a, None, n).sum() == pytest.approx(total, rel=1e-9)


def test_kernels_are_cached():
    kernels = [v for v in vars(rz).values() if isinstance(v, numba.core.registry.CPUDispatcher)]
    assert len(kernels) >= 5
    for k in kernels:
        assert k._cache.__class__.__name__ == "FunctionCache", k
