"""Tests of floesim.geometry.overlap against shapely (areas, region counts, centroids,
crossing points, edge-normal sums) and on hand-made degenerate cases."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from floesim.geometry.overlap import (
    OverlapRegions,
    decompose_polygons,
    overlap_regions,
    overlap_regions_shapely,
    polygon_is_convex,
)

# 100 examples x 60 pairs = 6000 random pairs per property test (~3 s each on
# one core); FLOESIM_OVERLAP_EXAMPLES raises it for a longer local run.
N_EXAMPLES = int(os.environ.get("FLOESIM_OVERLAP_EXAMPLES", "100"))
HYP = settings(max_examples=N_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
PAIRS_PER_EXAMPLE = 60

# ---------------------------------------------------------------------------
# shape generators (unit size, centred near the origin, CCW)
# ---------------------------------------------------------------------------


def pack(polys):
    polys = [np.asarray(p, dtype=float) for p in polys]
    px = np.concatenate([p[:, 0] for p in polys])
    py = np.concatenate([p[:, 1] for p in polys])
    off = np.concatenate([[0], np.cumsum([len(p) for p in polys])]).astype(np.int64)
    return px, py, off


def square(x0, y0, w, h=None):
    h = w if h is None else h
    return np.array([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]], dtype=float)


def comb(teeth, tooth_w=1.0, gap_w=1.0, base=1.0, height=3.0):
    """Comb: base [0, W] x [0, base], teeth [x_k, x_k + tooth_w] x [base, height]."""
    xs = [k * (tooth_w + gap_w) for k in range(teeth)]
    W = xs[-1] + tooth_w
    pts = [(0.0, 0.0), (W, 0.0)]
    for k in reversed(range(teeth)):
        x0 = xs[k]
        x1 = x0 + tooth_w
        pts += [(x1, height), (x0, height)]
        if k > 0:
            pts += [(x0, base), (xs[k - 1] + tooth_w, base)]
    return np.array(pts, dtype=float)


def random_convex(rng, nmin=6, nmax=20):
    while True:
        n = int(rng.integers(nmin, nmax + 1))
        ang = rng.uniform(0, 2 * np.pi, 3 * n)
        r = rng.uniform(0.75, 1.0, 3 * n)
        pts = np.stack([r * np.cos(ang), r * np.sin(ang)], 1)
        v = pts[ConvexHull(pts).vertices]
        if len(v) >= 3:
            return v


def random_star(rng, nmin=6, nmax=20, rmin=0.25):
    n = int(rng.integers(nmin, nmax + 1))
    ang = (np.arange(n) + rng.uniform(0.05, 0.95, n)) * (2 * np.pi / n)
    r = rng.uniform(rmin, 1.0, n)
    return np.stack([r * np.cos(ang), r * np.sin(ang)], 1)


def random_L(rng):
    w, h = rng.uniform(1.0, 2.0, 2)
    t1 = rng.uniform(0.2, 0.7) * h
    t2 = rng.uniform(0.2, 0.7) * w
    P = np.array([(0, 0), (w, 0), (w, t1), (t2, t1), (t2, h), (0, h)], dtype=float)
    return (P - P.mean(0)) / max(w, h)


def random_U(rng):
    w, h = rng.uniform(1.0, 2.0, 2)
    t = rng.uniform(0.1, 0.4) * w
    b = rng.uniform(0.15, 0.6) * h
    P = np.array([(0, 0), (w, 0), (w, h), (w - t, h), (w - t, b), (t, b), (t, h), (0, h)], dtype=float)
    return (P - P.mean(0)) / max(w, h)


def random_comb(rng):
    teeth = int(rng.integers(2, 6))
    cuts = np.sort(rng.uniform(0, 1, 2 * teeth - 1))
    bounds = np.concatenate([[0.0], cuts, [1.0]])
    widths = np.diff(bounds) + 0.02
    xs = np.concatenate([[0.0], np.cumsum(widths)])
    base = rng.uniform(0.1, 0.5)
    height = rng.uniform(0.7, 1.5)
    pts = [(xs[0], 0.0), (xs[-1], 0.0)]
    for k in reversed(range(teeth)):
        x0, x1 = xs[2 * k], xs[2 * k + 1]
        pts += [(x1, height), (x0, height)]
        if k > 0:
            pts += [(x0, base), (xs[2 * k - 1], base)]
    P = np.array(pts, dtype=float)
    return (P - P.mean(0)) / xs[-1]


CONCAVE_MAKERS = (random_star, random_L, random_U, random_comb)


def rigid(rng, P, scale, origin):
    th = rng.uniform(0, 2 * np.pi)
    c, s = np.cos(th), np.sin(th)
    return (P @ np.array([[c, s], [-s, c]])) * scale + origin


def make_batch(rng, makers, scale, origin, n_pairs):
    polys = []
    for _ in range(n_pairs):
        a = rigid(rng, makers[rng.integers(len(makers))](rng), scale, origin)
        off = rng.uniform(-1.3, 1.3, 2) * scale
        b = rigid(rng, makers[rng.integers(len(makers))](rng), scale * rng.uniform(0.3, 1.3), origin + off)
        polys += [a, b]
    px, py, off = pack(polys)
    pi = np.arange(0, 2 * n_pairs, 2, dtype=np.int64)
    return px, py, off, pi, pi + 1


# ---------------------------------------------------------------------------
# shapely references
# ---------------------------------------------------------------------------


def shp_polys(px, py, off):
    out = []
    for k in range(len(off) - 1):
        c = np.stack([px[off[k] : off[k + 1]], py[off[k] : off[k + 1]]], 1)
        out.append(shapely.Polygon(c))
    return np.array(out, dtype=object)


def shp_regions(px, py, off, pi, pj, sx, sy, min_area):
    """Per pair: list of (area, cx, cy) of the intersection polygons, and the
    number of points where the boundaries cross (transversal crossings)."""
    P = shp_polys(px, py, off)
    gj = np.array(
        [shapely.affinity.translate(P[j], sx[k], sy[k]) for k, j in enumerate(pj)], dtype=object
    )
    gi = P[pi]
    inter = shapely.intersection(gi, gj)
    pts = shapely.intersection(shapely.boundary(gi), shapely.boundary(gj))
    regions, npts, n_all, crossings = [], [], [], []
    for g, q in zip(inter, pts):
        parts = shapely.get_parts(g)
        regions.append(
            [(p.area, p.centroid.x, p.centroid.y, p) for p in parts if p.geom_type == "Polygon" and p.area > min_area]
        )
        n_all.append(sum(1 for p in parts if p.geom_type == "Polygon" and p.area > 0))
        qp = shapely.get_parts(q)
        only_points = all(x.geom_type == "Point" for x in qp)
        npts.append(len(qp) if only_points else -1)
        crossings.append(shapely.get_coordinates(q) if only_points else None)
    return regions, npts, gi, gj, np.array(n_all), crossings


def edge_normal_reference(gi, gj):
    """sum over edges of polygon i of |edge ∩ j| * outward normal of i."""
    out = np.zeros((len(gi), 2))
    for k, (a, b) in enumerate(zip(gi, gj)):
        c = np.asarray(a.exterior.coords)
        segs = shapely.linestrings(np.stack([c[:-1], c[1:]], 1))
        lens = shapely.length(shapely.intersection(segs, b))
        d = c[1:] - c[:-1]
        nrm = np.stack([d[:, 1], -d[:, 0]], 1) / np.hypot(d[:, 0], d[:, 1])[:, None]
        out[k] = (lens[:, None] * nrm).sum(0)
    return out


def compare_with_shapely(px, py, off, pi, pj, sx, sy, scale, min_area, generic=True, is_convex=None, **kw):
    n_pairs = len(pi)
    sx = np.broadcast_to(np.asarray(sx, float), (n_pairs,))
    sy = np.broadcast_to(np.asarray(sy, float), (n_pairs,))
    r = overlap_regions(px, py, off, pi, pj, sx, sy, is_convex=is_convex, min_area=min_area, **kw)
    assert isinstance(r, OverlapRegions)
    assert np.all(np.diff(r.pair) >= 0)
    assert np.all(np.isfinite(r.area)) and np.all(r.area > min_area)
    assert np.all(np.isfinite(r.cx)) and np.all(np.isfinite(r.cy))
    ref, npts, gi, gj, n_all, crossings = shp_regions(px, py, off, pi, pj, sx, sy, min_area)
    area_scale = scale * scale
    n_checked_regions = 0
    for p in range(n_pairs):
        sel = np.nonzero(r.pair == p)[0]
        ref_p = ref[p]
        tot_ref = sum(x[0] for x in ref_p)
        tot = r.area[sel].sum()
        # total area: 1e-9 relative, absolute floor 1e-12 * scale**2 for near-empty
        # overlaps (+ min_area: a region at the threshold may be kept by one side only)
        assert abs(tot - tot_ref) <= 1e-9 * max(tot_ref, 1e-3 * area_scale) + 2 * min_area, (p, tot, tot_ref)
        # region count (skip the pair if a shapely region sits on the min_area edge)
        if any(abs(x[0] - min_area) <= 1e-6 * min_area for x in ref_p):
            continue
        assert len(sel) == len(ref_p), (p, r.area[sel], ref_p)
        if not ref_p:
            continue
        # match regions by nearest centroid
        rc = np.array([(x[1], x[2]) for x in ref_p])
        ra = np.array([x[0] for x in ref_p])
        mine = np.stack([r.cx[sel], r.cy[sel]], 1)
        d = np.hypot(*(mine[:, None, :] - rc[None, :, :]).transpose(2, 0, 1))
        nearest = d.argmin(1)
        assert len(set(nearest.tolist())) == len(sel)
        assert d[np.arange(len(sel)), nearest].max() <= 1e-6, d.min(1)
        assert np.allclose(r.area[sel], ra[nearest], rtol=1e-9, atol=1e-9 * area_scale)
        n_checked_regions += len(sel)
        if generic:
            # crossing points: same total as shapely's boundary ∩ boundary
            if npts[p] >= 0 and n_all[p] == len(sel):
                assert r.n_points[sel].sum() == npts[p], (p, r.n_points[sel], npts[p])
                # per region: the shapely crossing points on that region's boundary,
                # their number and their largest pairwise distance (= chord)
                for k, m in zip(sel, nearest):
                    c = crossings[p]
                    dist = shapely.distance(shapely.points(c), ref_p[m][3].boundary)
                    c = c[dist <= 1e-9 * scale]
                    assert len(c) == r.n_points[k]
                    if len(c) >= 2:
                        dd = np.hypot(*(c[:, None, :] - c[None, :, :]).transpose(2, 0, 1)).max()
                        assert math.isclose(r.chord[k], dd, rel_tol=1e-9, abs_tol=1e-9 * scale)
            for k in sel:
                # closed boundary: normals of both sides cancel
                assert abs(r.edge_nx[k] + r.edge_jx[k]) <= 1e-8 * scale
                assert abs(r.edge_ny[k] + r.edge_jy[k]) <= 1e-8 * scale
                if r.n_points[k] >= 2:
                    a = shapely.points([r.chord_x0[k], r.chord_x1[k]], [r.chord_y0[k], r.chord_y1[k]])
                    assert shapely.distance(a, shapely.boundary(gi[p])).max() <= 1e-9 * scale
                    assert shapely.distance(a, shapely.boundary(gj[p])).max() <= 1e-9 * scale
                    assert math.isclose(
                        r.chord[k],
                        math.hypot(r.chord_x1[k] - r.chord_x0[k], r.chord_y1[k] - r.chord_y0[k]),
                        rel_tol=1e-12,
                        abs_tol=1e-12 * scale,
                    )
                else:
                    assert np.isnan(r.chord[k]) and np.isnan(r.chord_x0[k])
    if generic:
        # edge-normal sums of polygon i per pair vs shapely (|edge ∩ j| * n_i)
        en = np.zeros((n_pairs, 2))
        np.add.at(en, r.pair, np.stack([r.edge_nx, r.edge_ny], 1))
        # (only pairs where no region fell below min_area)
        ok = n_all == np.bincount(r.pair, minlength=n_pairs)
        ref_n = edge_normal_reference(gi[ok], gj[ok])
        assert np.allclose(en[ok], ref_n, atol=1e-8 * scale, rtol=0)
    return r, n_checked_regions


scales = st.sampled_from([1.0, 1e2, 1e3, 1e4])
seeds = st.integers(0, 2**32 - 1)

# ---------------------------------------------------------------------------
# property tests vs shapely
# ---------------------------------------------------------------------------


@HYP
@given(seed=seeds, scale=scales, far=st.booleans())
def test_convex_pairs_vs_shapely(seed, scale, far):
    rng = np.random.default_rng(seed)
    origin = rng.uniform(-10, 10, 2) * scale if far else np.zeros(2)
    px, py, off, pi, pj = make_batch(rng, (random_convex,), scale, origin, PAIRS_PER_EXAMPLE)
    assert polygon_is_convex(px, py, off).all()
    _, n_regions = compare_with_shapely(px, py, off, pi, pj, 0.0, 0.0, scale, 1e-10 * scale**2)
    assert n_regions >= PAIRS_PER_EXAMPLE // 3  # most pairs overlap: the checks are not vacuous


@HYP
@given(seed=seeds, scale=scales, far=st.booleans(), method=st.sampled_from(["auto", "pieces"]))
def test_concave_pairs_vs_shapely(seed, scale, far, method):
    rng = np.random.default_rng(seed)
    origin = rng.uniform(-10, 10, 2) * scale if far else np.zeros(2)
    px, py, off, pi, pj = make_batch(rng, CONCAVE_MAKERS, scale, origin, PAIRS_PER_EXAMPLE)
    _, n_regions = compare_with_shapely(px, py, off, pi, pj, 0.0, 0.0, scale, 1e-10 * scale**2, method=method)
    assert n_regions >= PAIRS_PER_EXAMPLE // 3  # most pairs overlap: the checks are not vacuous


@HYP
@given(seed=seeds, scale=scales, method=st.sampled_from(["auto", "pieces"]))
def test_large_concave_floe_against_small_neighbours_vs_shapely(seed, scale, method):
    """A welded-like floe (a 120-400 vertex star) touched along its boundary by small floes:
    the tracer tests only the edges near each contact (box culling), the same regions."""
    rng = np.random.default_rng(seed)
    big = rigid(rng, random_star(rng, 120, 400, rmin=0.6), 10 * scale, np.zeros(2))
    polys = [big]
    for _ in range(PAIRS_PER_EXAMPLE):
        ang = rng.uniform(0, 2 * np.pi)
        at = rng.uniform(7.0, 10.5) * scale * np.array([np.cos(ang), np.sin(ang)])
        polys.append(rigid(rng, (random_star, random_convex, random_comb)[rng.integers(3)](rng), scale, at))
    px, py, off = pack(polys)
    pj = np.arange(1, PAIRS_PER_EXAMPLE + 1, dtype=np.int64)
    pi = np.zeros_like(pj)
    # both orders: the large ring as ring a and as ring b of the tracer
    pi, pj = np.concatenate((pi, pj)), np.concatenate((pj, pi))
    _, n_regions = compare_with_shapely(px, py, off, pi, pj, 0.0, 0.0, scale, 1e-10 * scale**2, method=method)
    assert n_regions >= PAIRS_PER_EXAMPLE // 2  # most small floes overlap the large one


@HYP
@given(seed=seeds, scale=scales, far=st.booleans())
def test_floes_inside_and_in_the_notches_of_a_large_floe_vs_shapely(seed, scale, far):
    """Small floes (stars of up to 40 vertices) dropped anywhere in the bounding box of a 120-400
    vertex star: inside it (no boundary crossing: the tracer's point-in-ring test, culled by runs of
    edges), in a notch (boxes overlap, polygons do not) or across its boundary; the large floe as
    ring a and as ring b, periodic shifts included."""
    rng = np.random.default_rng(seed)
    origin = rng.uniform(-10, 10, 2) * scale if far else np.zeros(2)
    big = rigid(rng, random_star(rng, 120, 400, rmin=0.5), 10 * scale, origin)
    polys = [big]
    for _ in range(PAIRS_PER_EXAMPLE):
        at = origin + rng.uniform(-9.0, 9.0, 2) * scale
        maker = (random_star, random_convex)[rng.integers(2)]
        P = random_star(rng, 9, 40) if maker is random_star else random_convex(rng)
        polys.append(rigid(rng, P, 0.5 * scale, at))
    px, py, off = pack(polys)
    shift = rng.uniform(-30, 30, 2) * scale
    # the small floes are stored shifted back by the periodic shift the pairs apply
    px[off[1]:] -= shift[0]
    py[off[1]:] -= shift[1]
    pj = np.arange(1, PAIRS_PER_EXAMPLE + 1, dtype=np.int64)
    pi = np.zeros_like(pj)
    r, n_regions = compare_with_shapely(px, py, off, pi, pj, shift[0], shift[1], scale, 1e-10 * scale**2)
    assert n_regions >= PAIRS_PER_EXAMPLE // 4  # inside or across: the checks are not vacuous
    px2, py2 = px.copy(), py.copy()  # the large floe as ring b: shift it, not the small ones
    px2[off[1]:] += shift[0]
    py2[off[1]:] += shift[1]
    px2[:off[1]] -= shift[0]
    py2[:off[1]] -= shift[1]
    compare_with_shapely(px2, py2, off, pj, pi, shift[0], shift[1], scale, 1e-10 * scale**2)


@HYP
@given(seed=seeds, scale=scales)
def test_mixed_pairs_vs_shapely(seed, scale):
    rng = np.random.default_rng(seed)
    makers = (random_convex, random_star, random_comb)
    px, py, off, pi, pj = make_batch(rng, makers, scale, np.zeros(2), PAIRS_PER_EXAMPLE)
    _, n_regions = compare_with_shapely(px, py, off, pi, pj, 0.0, 0.0, scale, 1e-10 * scale**2)
    assert n_regions >= PAIRS_PER_EXAMPLE // 3  # most pairs overlap: the checks are not vacuous


@HYP
@given(
    seed=seeds,
    scale=st.sampled_from([1.0, 64.0, 1024.0]),
    grid=st.sampled_from([1.0, 0.5, 0.25]),
    variant=st.sampled_from(["auto", "auto+decomposition", "pieces"]),
)
def test_grid_aligned_degenerate_vs_shapely(seed, scale, grid, variant):
    """Rectilinear shapes on a grid, 90-degree rotations, grid translations:
    collinear overlapping edges, vertices on edges, touching edges, identical
    copies everywhere.  Area, region count and centroids must match shapely."""
    rng = np.random.default_rng(seed)
    shapes = [
        square(0, 0, 2),
        square(0, 0, 3, 1),
        np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], float),  # L
        np.array([(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)], float),  # U
        comb(3),
        comb(2, tooth_w=1, gap_w=2, base=1, height=2),
    ]
    rots = [np.eye(2), np.array([[0, -1], [1, 0]]), -np.eye(2), np.array([[0, 1], [-1, 0]])]
    polys = []
    n_pairs = PAIRS_PER_EXAMPLE
    for _ in range(n_pairs):
        for _ab in range(2):
            S = shapes[rng.integers(len(shapes))]
            P = (S - np.round(S.mean(0))) @ rots[rng.integers(4)].T
            P = P + rng.integers(-2, 3, 2) * grid
            polys.append(P * scale)
    px, py, off = pack(polys)
    pi = np.arange(0, 2 * n_pairs, 2)
    kw = {"method": "pieces"} if variant == "pieces" else {}
    if variant == "auto+decomposition":  # degenerate pairs handled inside the first kernel call
        kw["decomposition"] = decompose_polygons(px, py, off)
    _, n_regions = compare_with_shapely(px, py, off, pi, pi + 1, 0.0, 0.0, scale, 0.0, generic=False, **kw)
    assert n_regions >= PAIRS_PER_EXAMPLE // 5  # many pairs overlap: the checks are not vacuous


@HYP
@given(seed=seeds, scale=st.sampled_from([1.0, 1e3]), method=st.sampled_from(["auto", "pieces"]))
def test_forced_general_path_matches_fast_path(seed, scale, method):
    """Convex pairs through boundary tracing ("auto") or the decomposition
    path ("pieces") give the same rows as the convex fast path."""
    rng = np.random.default_rng(seed)
    px, py, off, pi, pj = make_batch(rng, (random_convex,), scale, np.zeros(2), PAIRS_PER_EXAMPLE)
    a = overlap_regions(px, py, off, pi, pj, 0.0, 0.0)
    b = overlap_regions(px, py, off, pi, pj, 0.0, 0.0, is_convex=np.zeros(len(off) - 1, bool), method=method)
    assert np.array_equal(a.pair, b.pair)
    assert np.array_equal(a.n_points, b.n_points)
    for f in OverlapRegions._fields:
        if f in ("pair", "n_points") or f.startswith("chord_"):
            continue
        x, y = getattr(a, f), getattr(b, f)
        assert np.allclose(x, y, rtol=1e-12, atol=1e-12 * scale**2 if f == "area" else 1e-10 * scale, equal_nan=True), f
    # chord end points: same pair of points (order may flip for a near-vertical chord)
    pa = np.stack([a.chord_x0, a.chord_y0, a.chord_x1, a.chord_y1], 1)
    pb = np.stack([b.chord_x0, b.chord_y0, b.chord_x1, b.chord_y1], 1)
    same = np.isclose(pa, pb, atol=1e-10 * scale, equal_nan=True).all(1)
    swapped = np.isclose(pa, pb[:, [2, 3, 0, 1]], atol=1e-10 * scale, equal_nan=True).all(1)
    assert np.all(same | swapped)


# ---------------------------------------------------------------------------
# specific configurations
# ---------------------------------------------------------------------------


def one(a, b, sx=0.0, sy=0.0, **kw):
    px, py, off = pack([a, b])
    return overlap_regions(px, py, off, [0], [1], [sx], [sy], **kw)


@pytest.mark.parametrize("scale", [1.0, 1e2, 1e4])
def test_interlocking_combs_give_several_regions(scale):
    A = comb(4) * scale
    B = (comb(4) * -1.0 + [7.5, 4.0]) * scale  # rotated by 180 degrees, teeth interleaved
    r = one(A, B)
    s = shapely.intersection(shapely.Polygon(A), shapely.Polygon(B))
    parts = [p for p in shapely.get_parts(s) if p.area > 0]
    assert len(r.area) == len(parts) == 4
    assert math.isclose(r.area.sum(), s.area, rel_tol=1e-12)
    assert np.allclose(np.sort(r.cx), np.sort([p.centroid.x for p in parts]), atol=1e-9 * scale)
    assert np.all(r.n_points == 2)
    # each region is a 0.5 x 2 strip where a tooth of A overlaps a tooth of B
    assert np.allclose(r.area, 1.0 * scale**2, rtol=1e-12)
    # chords join the two crossing points (x_k + 1, 1) ... (x_k + 0.5, 3)
    assert np.allclose(r.chord, math.hypot(0.5, 2.0) * scale, rtol=1e-12)

    # two star-like combs rotated by random angles: still several regions, areas vs shapely
    rng = np.random.default_rng(3)
    for _ in range(20):
        A = rigid(rng, random_comb(rng), scale, np.zeros(2))
        B = rigid(rng, random_comb(rng), scale, rng.uniform(-0.3, 0.3, 2) * scale)
        r = one(A, B, min_area=1e-12 * scale**2)
        s = shapely.intersection(shapely.Polygon(A), shapely.Polygon(B))
        parts = [p for p in shapely.get_parts(s) if p.area > 1e-12 * scale**2]
        assert len(r.area) == len(parts)
        assert math.isclose(r.area.sum(), s.area, rel_tol=1e-9, abs_tol=1e-9 * scale**2)


@pytest.mark.parametrize("method", ["auto", "pieces"])
def test_many_crossings_generic(method):
    """Slightly rotated interlocking combs: no collinear edges, > 64 boundary
    crossings and many regions in one pair (scratch growth of both paths)."""
    th = 1e-3
    R = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])
    A = comb(40)
    B = (comb(40) * -1.0 + [2 * 40 - 1 + 0.5, 4.0]) @ R + [0.01, 0.003]
    r = one(A, B, method=method)
    s = shapely.intersection(shapely.Polygon(A), shapely.Polygon(B))
    parts = [p for p in shapely.get_parts(s) if p.area > 0]
    pts = shapely.get_coordinates(shapely.intersection(shapely.Polygon(A).boundary, shapely.Polygon(B).boundary))
    assert len(r.area) == len(parts) >= 35
    assert math.isclose(r.area.sum(), s.area, rel_tol=1e-12)
    assert r.n_points.sum() == len(pts) > 64
    for p in parts:
        assert np.hypot(r.cx - p.centroid.x, r.cy - p.centroid.y).min() < 1e-9


def test_many_regions_grow_output():
    """More regions than the initial output capacity (resume path)."""
    A = comb(25)
    B = comb(25) * -1.0 + [2 * 25 - 1 + 0.5, 4.0]
    polys = [A, B] * 4
    px, py, off = pack(polys)
    pi = np.array([0, 2, 4, 6, 1])
    pj = np.array([1, 3, 5, 7, 0])
    r = overlap_regions(px, py, off, pi, pj, 0.0, 0.0)
    assert np.array_equal(np.bincount(r.pair, minlength=5), [25, 25, 25, 25, 25])
    assert np.allclose(r.area, 1.0)


@pytest.mark.parametrize("L, scale", [(10.0, 1.0), (5e4, 1e2), (5e4, 1e3), (5e5, 1e4)])
def test_periodic_shift_equals_translated_copy(L, scale):
    """(A, B with shift s) == (A, B + s): vs shapely and vs our own unshifted call."""
    rng = np.random.default_rng(11)
    centre = np.array([0.1 * L, 0.2 * L])
    for _ in range(40):
        A = rigid(rng, random_star(rng), scale, centre)
        s = np.array([L, -L]) * rng.choice([-1.0, 1.0], 2)
        B = rigid(rng, random_comb(rng), scale, centre + rng.uniform(-1, 1, 2) * scale - s)
        r = one(A, B, s[0], s[1])
        ref = shapely.intersection(shapely.Polygon(A), shapely.Polygon(B + s))
        parts = [p for p in shapely.get_parts(ref) if p.area > 0]
        assert math.isclose(r.area.sum(), ref.area, rel_tol=1e-9, abs_tol=1e-12 * scale**2)
        assert len(r.area) == len(parts)
        for p in parts:
            d = np.hypot(r.cx - p.centroid.x, r.cy - p.centroid.y)
            assert d.min() <= 1e-6
        r2 = one(A, B + s)
        assert np.allclose(r.area, r2.area, rtol=1e-9, atol=1e-12 * scale**2)
        assert np.allclose(r.cx, r2.cx, atol=1e-6) and np.allclose(r.cy, r2.cy, atol=1e-6)
        assert np.array_equal(r.n_points, r2.n_points)
        assert np.allclose(r.chord, r2.chord, atol=1e-6, equal_nan=True)
        for f in ("edge_nx", "edge_ny", "edge_jx", "edge_jy"):
            assert np.allclose(getattr(r, f), getattr(r2, f), atol=1e-6)
    # the same polygon through a periodic shift (coordinates differ by round-off):
    # full overlap, one region, no crossing point, normals cancel
    for P in (random_star(rng), random_comb(rng), random_convex(rng)):
        A = rigid(rng, P, scale, centre)
        r = one(A, A - [L, 0.0], L, 0.0)
        assert len(r.area) == 1 and math.isclose(r.area[0], shapely.Polygon(A).area, rel_tol=1e-9)
        assert r.n_points.tolist() == [0]
        assert np.allclose([r.edge_nx[0], r.edge_ny[0], r.edge_jx[0], r.edge_jy[0]], 0.0, atol=1e-9 * scale)


@given(
    w1=st.floats(0.5, 2.0), h1=st.floats(0.5, 2.0), w2=st.floats(0.5, 2.0), h2=st.floats(0.5, 2.0),
    fx=st.floats(0.05, 0.95), fy=st.floats(0.05, 0.95), scale=scales,
)
@settings(max_examples=100, deadline=None)
def test_chord_of_overlapping_squares(w1, h1, w2, h2, fx, fy, scale):
    """B's lower-left corner inside A, B sticking out top-right: the crossing
    points are (xA1, yB0) and (xB0, yA1)."""
    A = square(0, 0, w1, h1) * scale
    x0, y0 = fx * w1 * scale, fy * h1 * scale
    B = square(x0, y0, (w1 + w2) * scale, (h1 + h2) * scale)
    r = one(A, B)
    assert len(r.area) == 1 and r.n_points[0] == 2
    xa1, ya1 = w1 * scale, h1 * scale
    assert math.isclose(r.area[0], (xa1 - x0) * (ya1 - y0), rel_tol=1e-12)
    assert math.isclose(r.chord[0], math.hypot(xa1 - x0, ya1 - y0), rel_tol=1e-12)
    # end points, in lexicographic order: (xB0, yA1) then (xA1, yB0)
    got = [r.chord_x0[0], r.chord_y0[0], r.chord_x1[0], r.chord_y1[0]]
    assert np.allclose(got, [x0, ya1, xa1, y0], rtol=0, atol=1e-12 * scale)
    # normals: A's part of the boundary faces +x/+y (towards B), B's faces -x/-y
    assert math.isclose(r.edge_nx[0], ya1 - y0, rel_tol=1e-12)
    assert math.isclose(r.edge_ny[0], xa1 - x0, rel_tol=1e-12)
    assert math.isclose(r.edge_jx[0], -(ya1 - y0), rel_tol=1e-12)
    assert math.isclose(r.edge_jy[0], -(xa1 - x0), rel_tol=1e-12)


def test_chord_unit_squares_exact():
    r = one(square(0, 0, 2), square(1, 1, 2))
    assert r.area.tolist() == [1.0]
    assert r.n_points.tolist() == [2]
    assert math.isclose(r.chord[0], math.sqrt(2.0))
    assert (r.edge_nx[0], r.edge_ny[0], r.edge_jx[0], r.edge_jy[0]) == (1.0, 1.0, -1.0, -1.0)
    # the normal of i's edges points from i towards j
    d = np.array([2.0 - 1.0, 2.0 - 1.0])
    assert np.dot([r.edge_nx[0], r.edge_ny[0]], d) > 0 > np.dot([r.edge_jx[0], r.edge_jy[0]], d)


# ---------------------------------------------------------------------------
# degenerate cases
# ---------------------------------------------------------------------------

L_SHAPE = np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], float)
U_SHAPE = np.array([(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)], float)


@pytest.mark.parametrize("general", [False, True])
@pytest.mark.parametrize("scale", [1.0, 1e3])
def test_degenerate_cases(general, scale):
    def run(a, b):
        a = np.asarray(a, float) * scale
        b = np.asarray(b, float) * scale
        kw = {"is_convex": np.zeros(2, bool)} if general else {}
        r = one(a, b, **kw)
        assert np.all(np.isfinite(r.area)) and np.all(r.area > 0)
        assert np.all(np.isfinite(r.cx)) and np.all(np.isfinite(r.edge_nx)) and np.all(np.isfinite(r.edge_jx))
        s = shapely.intersection(shapely.Polygon(a), shapely.Polygon(b))
        assert math.isclose(r.area.sum(), s.area, rel_tol=1e-12, abs_tol=1e-12 * scale**2)
        return r

    A2 = square(0, 0, 2)
    # touching along an edge / at a corner / no overlap: no region
    for b in (square(2, 0, 2), square(2, 2, 2), square(2, 0.5, 1), square(5, 5, 1), square(-1, 2, 4)):
        assert len(run(A2, b).area) == 0
    # concave touching: square in the notch of an L (edges touch), combs side by side
    assert len(run(L_SHAPE, square(1, 1, 1)).area) == 0
    assert len(run(comb(3), comb(3) + [5, 0]).area) == 0
    assert len(run(U_SHAPE, square(1, 1, 1, 2)).area) == 0
    # vertex of i lying on j's edge, boundary crossing there
    r = run([(1, 0.5), (2, 1), (3, 0.5), (3, 1.5), (1, 1.5)], A2)
    assert r.n_points.tolist() == [2] and math.isclose(r.chord[0], 0.5 * scale)
    assert math.isclose(r.area[0], 0.75 * scale**2)
    # vertex of j touching i's edge from inside (no crossing there)
    r = run(A2, [(1, 0.5), (2, 1), (1, 1.5)])
    assert r.n_points.tolist() == [0] and np.isnan(r.chord[0])
    # collinear overlapping edges
    r = run(A2, square(1, 0, 2, 2))
    assert r.area.tolist() == [2.0 * scale**2] and np.allclose([r.cx[0], r.cy[0]], [1.5 * scale, 1.0 * scale])
    # the region's edge x=2 is i's, x=1 is j's; y=0 and y=2 are on both
    assert np.allclose([r.edge_nx[0], r.edge_ny[0], r.edge_jx[0], r.edge_jy[0]], [2 * scale, 0, -2 * scale, 0])
    r = run(A2, square(1, 1, 2, 1))
    assert r.area.tolist() == [1.0 * scale**2]
    # one inside the other (both orders): no crossing point, chord NaN
    for a, b in ((square(0, 0, 4), square(1, 1, 1)), (square(1, 1, 1), square(0, 0, 4))):
        r = run(a, b)
        assert r.n_points.tolist() == [0] and np.isnan(r.chord[0]) and np.isnan(r.chord_x0[0])
        assert r.area.tolist() == [1.0 * scale**2]
    r = run(comb(3), square(-1, -1, 10))
    assert r.n_points.tolist() == [0] and math.isclose(r.area[0], 11 * scale**2)
    r = run(square(0, 1, 1, 2), comb(3))  # square filling a tooth exactly
    assert r.area.tolist() == [2.0 * scale**2]
    # identical polygons
    for P in (A2, L_SHAPE, U_SHAPE, comb(3), comb(2, 1, 2, 1, 2)):
        r = run(P, P)
        assert len(r.area) == 1 and r.n_points.tolist() == [0]
        assert np.allclose([r.edge_nx[0], r.edge_ny[0], r.edge_jx[0], r.edge_jy[0]], 0, atol=1e-12 * scale)
        c = shapely.Polygon(np.asarray(P) * scale).centroid
        assert np.allclose([r.cx[0], r.cy[0]], [c.x, c.y], atol=1e-12 * scale)
    # concave, shifted by exactly one tooth / partially: regions counted as shapely does
    for b, nreg in ((comb(3) + [2, 0], 1), (comb(3) + [0, 1], 3), (comb(3) + [1, 0], 1), (U_SHAPE + [0, 1], 2)):
        r = run(comb(3) if b.shape[0] == 12 else U_SHAPE, b)
        assert len(r.area) == nreg


def test_small_and_empty_polygons_do_not_crash():
    px, py, off = pack([square(0, 0, 1), [(0.5, 0.5), (2, 2)], square(0.2, 0.2, 1)])
    off = np.concatenate([off, [off[-1]]])  # an empty polygon at the end
    r = overlap_regions(px, py, off, [0, 1, 0, 3], [1, 0, 2, 0], 0.0, 0.0)
    assert r.pair.tolist() == [2]
    assert math.isclose(r.area[0], 0.64)


def test_min_area_and_no_pairs():
    r = one(square(0, 0, 2), square(1.9, 1.9, 2), min_area=0.02)
    assert len(r.area) == 0
    r = one(square(0, 0, 2), square(1.9, 1.9, 2), min_area=0.0)
    assert math.isclose(r.area[0], 0.01)
    px, py, off = pack([square(0, 0, 1)])
    r = overlap_regions(px, py, off, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0))
    assert len(r.area) == 0 and r.n_regions == 0


def test_polygon_is_convex():
    polys = [square(0, 0, 1), L_SHAPE, U_SHAPE, comb(3), np.array([(0, 0), (1, 0), (2, 0), (1, 1)], float)]
    px, py, off = pack(polys)
    assert polygon_is_convex(px, py, off).tolist() == [True, False, False, False, True]


@pytest.mark.parametrize("maker", CONCAVE_MAKERS)
def test_decomposition_pieces(maker):
    rng = np.random.default_rng(5)
    polys = [rigid(rng, maker(rng), 1e3, rng.uniform(-1e4, 1e4, 2)) for _ in range(100)]
    px, py, off = pack(polys)
    d = decompose_polygons(px, py, off)
    for k in range(len(polys)):
        total = 0.0
        n = off[k + 1] - off[k]
        for q in range(d.piece_offsets[k], d.piece_offsets[k + 1]):
            idx = d.vertex_index[d.vert_offsets[q] : d.vert_offsets[q + 1]]
            bnd = d.edge_on_boundary[d.vert_offsets[q] : d.vert_offsets[q + 1]]
            assert np.all((idx >= off[k]) & (idx < off[k + 1]))
            x, y = px[idx], py[idx]
            e = np.stack([np.roll(x, -1) - x, np.roll(y, -1) - y], 1)
            cr = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
            assert np.all(cr > 0), "pieces must be strictly convex"
            # boundary flags: the edge joins consecutive polygon vertices
            nxt = np.roll(idx, -1)
            assert np.array_equal(bnd == 1, (nxt - off[k]) == ((idx - off[k] + 1) % n))
            total += shapely.Polygon(np.stack([x, y], 1)).area
        assert math.isclose(total, shapely.Polygon(polys[k]).area, rel_tol=1e-12)
        assert d.piece_offsets[k + 1] - d.piece_offsets[k] <= n - 2


def test_decomposition_reused_after_rigid_motion():
    rng = np.random.default_rng(8)
    base = [random_star(rng) * 100 for _ in range(20)]
    px, py, off = pack(base)
    d = decompose_polygons(px, py, off)
    moved = [rigid(rng, P, 1.0, rng.uniform(-50, 50, 2)) for P in base]
    px2, py2, off2 = pack(moved)
    pi, pj = np.triu_indices(20, 1)
    a = overlap_regions(px2, py2, off2, pi, pj, 0.0, 0.0, decomposition=d)
    b = overlap_regions(px2, py2, off2, pi, pj, 0.0, 0.0)
    assert np.array_equal(a.pair, b.pair)
    assert np.allclose(a.area, b.area, rtol=1e-12)


def test_shapely_reference_helper():
    px, py, off = pack([comb(4), comb(4) * -1.0 + [7.5, 4.0]])
    pair, area, cx, cy = overlap_regions_shapely(px, py, off, [0], [1], 0.0, 0.0)
    assert len(area) == 4 and np.allclose(area, 1.0)
