"""Benchmark of floesim.geometry.overlap.overlap_regions (numba) against batched shapely.

Workloads (single thread, all pairs overlapping): random pairs of polygons of
10-20 vertices and ~1 km size, the second translated by up to 0.8 size from
the first and both randomly rotated:

* convex-convex: convex hulls of random points in an annulus;
* concave-concave: star-shaped polygons with random radii in [0.3, 1];
* degenerate: grid-aligned rectilinear L/U/comb shapes (6-12 vertices)
  shifted by whole grid steps (collinear and touching edges everywhere),
  the worst case for the default method.

Timed (best of ``--repeat`` calls, after a warm-up call):

* ``numba``: ``overlap_regions`` as a caller would use it (default
  ``method="auto"``, convexity test included; concave pairs by boundary
  tracing, degenerate ones by convex pieces);
* ``pieces``: concave pairs forced through the convex-decomposition path
  (``method="pieces"``), decomposition included / precomputed (``+cached``;
  rigid floes can reuse it every step);
* ``shapely``: ``shapely.intersection`` on geometry arrays, explode
  multipolygons, area and centroid (no crossing points / normals), with the
  geometry construction timed separately;
* (convex only) a textbook area-only Sutherland-Hodgman loop, as a floor
  for what the flags / crossing points / normals / tolerances cost.

Numba compile time is reported separately: the cold compile is measured in a
subprocess with an empty ``NUMBA_CACHE_DIR``; the "warm start" is the first
call in a fresh process that loads the kernels from the on-disk cache
(``cache=True``).

Prints a table and writes benchmarks/results/overlap.json.
Run:  python benchmarks/bench_overlap.py  [--pairs 20000] [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numba  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import RESULTS, call_times, machine_description, machine_line, write_json  # noqa: E402


def convex_polygon(rng, nmin=10, nmax=20):
    while True:
        n = int(rng.integers(nmin, nmax + 1))
        ang = rng.uniform(0, 2 * np.pi, 3 * n)
        r = rng.uniform(0.7, 1.0, 3 * n)
        pts = np.stack([r * np.cos(ang), r * np.sin(ang)], 1)
        v = pts[ConvexHull(pts).vertices]
        if nmin <= len(v) <= nmax:
            return v


def star_polygon(rng, nmin=10, nmax=20, rmin=0.3):
    n = int(rng.integers(nmin, nmax + 1))
    ang = (np.arange(n) + rng.uniform(0.05, 0.95, n)) * (2 * np.pi / n)
    r = rng.uniform(rmin, 1.0, n)
    return np.stack([r * np.cos(ang), r * np.sin(ang)], 1)


def grid_shapes():
    """Rectilinear shapes on a unit grid (L, U, combs), ~3 x 3 units."""
    def comb(teeth):
        pts = [(0, 0), (2 * teeth - 1, 0)]
        for k in reversed(range(teeth)):
            pts += [(2 * k + 1, 3), (2 * k, 3)]
            if k > 0:
                pts += [(2 * k, 1), (2 * k - 1, 1)]
        return np.array(pts, float)
    return [
        np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], float) * 1.5,
        np.array([(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)], float),
        comb(2),
        comb(3) * 0.75,
    ]


def make_pairs(kind, n_pairs, scale=1000.0, seed=0):
    rng = np.random.default_rng(seed)
    if kind == "degenerate":
        # grid-aligned rectilinear shapes moved by whole grid steps: collinear
        # edges, vertices on edges, touching everywhere (worst case: every
        # pair goes to the convex-piece path)
        shapes = grid_shapes()
        rots = [np.eye(2), np.array([[0, -1], [1, 0]]), -np.eye(2), np.array([[0, 1], [-1, 0]])]
        polys = []
        for _ in range(n_pairs):
            for k in range(2):
                P = shapes[rng.integers(len(shapes))] @ rots[rng.integers(4)].T
                P = (P + (rng.integers(-2, 2, 2) * 0.25 if k else 0.0)) * (scale / 3) + 2.0e4
                polys.append(P)
        return _packed_pairs(polys)
    maker = convex_polygon if kind == "convex" else star_polygon
    polys = []
    origin = np.array([2.0e4, -3.0e4])  # world coordinates away from 0
    for _ in range(n_pairs):
        for k in range(2):
            th = rng.uniform(0, 2 * np.pi)
            c, s = np.cos(th), np.sin(th)
            P = maker(rng) @ np.array([[c, s], [-s, c]]) * scale + origin
            if k:
                P = P + rng.uniform(-0.8, 0.8, 2) * scale
            polys.append(P)
    return _packed_pairs(polys)


def _packed_pairs(polys):
    """Flat vertex arrays and offsets of ``polys``, and the pairs (0, 1), (2, 3), ..."""
    px = np.concatenate([p[:, 0] for p in polys])
    py = np.concatenate([p[:, 1] for p in polys])
    off = np.concatenate([[0], np.cumsum([len(p) for p in polys])]).astype(np.int64)
    pi = np.arange(0, len(polys), 2, dtype=np.int64)
    return px, py, off, pi, pi + 1


@numba.njit(cache=True)
def plain_sh_area(px, py, off, pi, pj):
    """Reference only: textbook Sutherland-Hodgman, area only (no flags,
    crossing points, normals, tolerances or bounding-box tests)."""
    maxn = 3
    for k in range(off.shape[0] - 1):
        maxn = max(maxn, off[k + 1] - off[k])
    cap = 4 * maxn + 8
    ax = np.empty(cap)
    ay = np.empty(cap)
    bx = np.empty(cap)
    by = np.empty(cap)
    out = np.zeros(pi.shape[0])
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        n = off[i + 1] - off[i]
        ox = px[off[i]]
        oy = py[off[i]]
        for t in range(n):
            ax[t] = px[off[i] + t] - ox
            ay[t] = py[off[i] + t] - oy
        m = off[j + 1] - off[j]
        for c in range(m):
            c0 = off[j] + c
            c1 = off[j] + (c + 1) % m
            x0 = px[c0] - ox
            y0 = py[c0] - oy
            ex = px[c1] - px[c0]
            ey = py[c1] - py[c0]
            k = 0
            for t in range(n):
                t1 = t + 1 if t + 1 < n else 0
                ds = ex * (ay[t] - y0) - ey * (ax[t] - x0)
                de = ex * (ay[t1] - y0) - ey * (ax[t1] - x0)
                if ds >= 0.0:
                    bx[k] = ax[t]
                    by[k] = ay[t]
                    k += 1
                if (ds >= 0.0) != (de >= 0.0):
                    u = ds / (ds - de)
                    bx[k] = ax[t] + u * (ax[t1] - ax[t])
                    by[k] = ay[t] + u * (ay[t1] - ay[t])
                    k += 1
            n = k
            for t in range(n):
                ax[t] = bx[t]
                ay[t] = by[t]
            if n < 3:
                n = 0
                break
        a = 0.0
        for t in range(n):
            t1 = t + 1 if t + 1 < n else 0
            a += ax[t] * ay[t1] - ax[t1] * ay[t]
        out[p] = 0.5 * a
    return out


def best_time(fn, repeat):
    """Best and median seconds of ``repeat`` calls after a warm-up call."""
    ts, _ = call_times(fn, repeat)
    return float(ts.min()), float(np.median(ts))


_FIRST_CALL = r"""
import time, numpy as np
t0 = time.perf_counter()
from floesim.geometry.overlap import overlap_regions
t1 = time.perf_counter()
U = (np.array([0, 3, 3, 2, 2, 1, 1, 0.]), np.array([0, 0, 3, 3, 1, 1, 3, 3.]))
px = np.concatenate([[0, 2, 2, 0.], [1, 3, 3, 1.], U[0]])
py = np.concatenate([[0, 0, 2, 2.], [1, 1, 3, 3.], U[1]])
off = np.array([0, 4, 8, 16])
r = overlap_regions(px, py, off, [0, 2], [1, 0], 0.0, 0.0)
t2 = time.perf_counter()
r = overlap_regions(px, py, off, [0, 2], [1, 0], 0.0, 0.0)
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def first_call_times(cache_dir=None):
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", _FIRST_CALL], env=env, capture_output=True, text=True)
    if out.returncode:
        raise RuntimeError(out.stderr)
    imp, first, second = map(float, out.stdout.split())
    return dict(import_s=imp, first_call_s=first, second_call_s=second)


def main(argv=None):
    from floesim.geometry.overlap import (
        decompose_polygons,
        overlap_regions,
        overlap_regions_shapely,
        polygon_is_convex,
    )
    from floesim.geometry.overlap import _polygon_boxes, _run_kernel, polygons_from_rings

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--no-compile", action="store_true", help="skip the cold-compile subprocess")
    ap.add_argument("--out", default=os.path.join(RESULTS, "overlap.json"))
    args = ap.parse_args(argv)

    machine = machine_description()
    print(machine_line(machine), flush=True)
    compile_info = {}
    if not args.no_compile:
        with tempfile.TemporaryDirectory() as d:
            compile_info["cold_empty_cache"] = first_call_times(d)  # compiles and fills d
            compile_info["warm_from_cache"] = first_call_times(d)  # loads from d
    rows = []
    for kind in ("convex", "concave", "degenerate"):
        px, py, off, pi, pj = make_pairs(kind, args.pairs, seed={"convex": 1, "concave": 2}.get(kind, 3))
        n = len(pi)
        conv = polygon_is_convex(px, py, off)
        assert conv.all() if kind == "convex" else (~conv).mean() > 0.95
        dec = decompose_polygons(px, py, off, conv)
        r = overlap_regions(px, py, off, pi, pj, 0.0, 0.0)
        t_nb, t_nb_med = best_time(lambda: overlap_regions(px, py, off, pi, pj, 0.0, 0.0), args.repeat)
        t_pc, _ = best_time(lambda: overlap_regions(px, py, off, pi, pj, 0.0, 0.0, method="pieces"), args.repeat)
        t_nbd, _ = best_time(
            lambda: overlap_regions(px, py, off, pi, pj, 0.0, 0.0, is_convex=conv, decomposition=dec, method="pieces"),
            args.repeat,
        )
        rp = overlap_regions(px, py, off, pi, pj, 0.0, 0.0, method="pieces")
        # same regions (their order within a pair may differ between methods)
        o1 = np.lexsort((r.area, r.pair))
        o2 = np.lexsort((rp.area, rp.pair))
        assert np.array_equal(rp.pair[o2], r.pair[o1]) and np.allclose(rp.area[o2], r.area[o1], rtol=1e-9)
        # pairs that the boundary tracing hands to the piece path (degenerate)
        empty = (np.zeros(len(off), np.int64), np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int8))
        runs = (np.zeros(len(off), np.int64), np.empty((0, 4)))  # (no run boxes: pairs are convex or traced
        if not conv.all():                                       # through them, as in overlap_regions)
            from floesim.geometry.boundary_trace import polygon_chunk_boxes
            runs = polygon_chunk_boxes(px, py, off)
        pending = _run_kernel(px, py, off, pi, pj, np.zeros(n), np.zeros(n), conv, _polygon_boxes(px, py, off),
                              empty, runs, 0.0, True, False)[4]
        t_dec, _ = best_time(lambda: decompose_polygons(px, py, off, conv), args.repeat)
        t_build, _ = best_time(lambda: polygons_from_rings(px, py, off), max(2, args.repeat // 2))
        polys = polygons_from_rings(px, py, off)
        gi, gj = polys[pi], polys[pj]

        def shp():
            inter = shapely.intersection(gi, gj)
            parts, idx = shapely.get_parts(inter, return_index=True)
            keep = shapely.get_type_id(parts) == 3
            parts = parts[keep]
            return idx[keep], shapely.area(parts), shapely.get_coordinates(shapely.centroid(parts))

        t_shp, t_shp_med = best_time(shp, max(2, args.repeat // 2))
        t_plain = None
        if kind == "convex":
            t_plain, _ = best_time(lambda: plain_sh_area(px, py, off, pi, pj), args.repeat)
            a_plain = plain_sh_area(px, py, off, pi, pj)
            assert np.allclose(a_plain, np.bincount(r.pair, r.area, minlength=n), rtol=1e-9)
        # consistency of the two
        si, sa, _, _ = overlap_regions_shapely(px, py, off, pi, pj, 0.0, 0.0)
        a_nb = np.bincount(r.pair, r.area, minlength=n)
        a_sh = np.bincount(si, sa, minlength=n)
        rel = float(np.max(np.abs(a_nb - a_sh) / np.maximum(a_sh, 1e-3 * 1e6)))
        pieces = (len(dec.vert_offsets) - 1) / (len(off) - 1)
        row = dict(
            kind=kind,
            pairs=n,
            mean_vertices=float(np.diff(off).mean()),
            convex_pieces_per_polygon=float(pieces),
            regions=int(r.area.size),
            pairs_with_several_regions=int(np.sum(np.bincount(r.pair, minlength=n) > 1)),
            numba_pairs_per_s=n / t_nb,
            numba_median_pairs_per_s=n / t_nb_med,
            pieces_pairs_per_s=n / t_pc,
            pieces_cached_decomposition_pairs_per_s=n / t_nbd,
            degenerate_fallback_fraction=float(pending.mean()),
            decomposition_s=t_dec,
            shapely_pairs_per_s=n / t_shp,
            shapely_median_pairs_per_s=n / t_shp_med,
            shapely_incl_construction_pairs_per_s=n / (t_shp + t_build),
            shapely_construction_s=t_build,
            speedup_vs_shapely=t_shp / t_nb,
            plain_sh_area_only_pairs_per_s=(n / t_plain) if t_plain else None,
            max_rel_area_diff_vs_shapely=rel,
        )
        rows.append(row)

    print(f"single thread, {args.pairs} overlapping pairs per kind, best of {args.repeat}")
    if compile_info:
        c, w = compile_info["cold_empty_cache"], compile_info["warm_from_cache"]
        print(f"numba first call: cold compile {c['first_call_s']:.2f} s (import {c['import_s']:.2f} s); "
              f"from cache {w['first_call_s']:.3f} s (import {w['import_s']:.2f} s)")
    hdr = (f"{'kind':>8} {'verts':>6} {'numba pairs/s':>14} {'pieces':>9} {'+cached':>9} "
           f"{'shapely pairs/s':>16} {'shp+build':>10} {'speedup':>8} {'fallback':>9} {'max rel dA':>11}")
    print(hdr)
    for w in rows:
        print(f"{w['kind']:>8} {w['mean_vertices']:6.1f} {w['numba_pairs_per_s']:14,.0f} "
              f"{w['pieces_pairs_per_s']:9,.0f} {w['pieces_cached_decomposition_pairs_per_s']:9,.0f} "
              f"{w['shapely_pairs_per_s']:16,.0f} {w['shapely_incl_construction_pairs_per_s']:10,.0f} "
              f"{w['speedup_vs_shapely']:8.1f} {w['degenerate_fallback_fraction']:9.1e} "
              f"{w['max_rel_area_diff_vs_shapely']:11.1e}")
    print("numba: default method='auto'; pieces: method='pieces' (convex decomposition), +cached: with a "
          "precomputed decomposition; speedup: numba vs shapely (construction excluded); fallback: fraction of "
          "pairs handed from boundary tracing to the piece path")

    for w in rows:
        if w["plain_sh_area_only_pairs_per_s"]:
            print(f"reference, textbook SH area only ({w['kind']}): "
                  f"{w['plain_sh_area_only_pairs_per_s']:,.0f} pairs/s")
    res = dict(
        benchmark="overlap.overlap_regions vs batched shapely",
        workload="random overlapping pairs, 10-20 vertices, ~1 km, world coords ~3e4 m; "
        "convex hulls / star-shaped concave / grid-aligned rectilinear (degenerate)",
        repeat=args.repeat,
        threads=1,
        compile=compile_info,
        rows=rows,
    )
    write_json(args.out, res, machine)


if __name__ == "__main__":
    main()
