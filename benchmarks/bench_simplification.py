"""Simplification: shape error against the contact cost it saves (a time-versus-error knob).

Workload: ``--floes`` rough discs (radius 5 km, ``--vertices`` vertices, random
radial roughness ±30 m plus a 120 m five-lobed wave: the kind of ragged
boundary welding and ridging leave), each simplified to ``max_vertices`` in
{200, 100, 60, 40, 30, 20, 12} by the plugin's geometry
(:func:`floesim.plugins.simplification.simplify_rings`, tolerance 0 so the
bound decides), with and without the area-preserving offset.

Error, per floe, against the original polygon:

* relative area change before the thickness fix (what the thickness fix must
  absorb): plain Douglas–Peucker and area-preserving;
* discrete Hausdorff distance (shapely), m.

Cost saved: ``floesim.geometry.overlap.overlap_regions`` on pairs of overlapping floes
(the second translated by 1.9 radii in a random direction and rotated), both
simplified to the same count, convexity precomputed as the collision plugin
does; µs per pair, best of ``--repeat`` calls after a warm-up.  The
simplification call itself is timed too (it runs every ``every`` steps, the
overlap kernel every step).

Timings on a shared machine are disturbed by other work: rerun on a quiet
machine for figures to quote (the load average is recorded).

Prints a table and writes benchmarks/results/simplification.json.
Run:  python benchmarks/bench_simplification.py [--floes 200] [--vertices 400] [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import shapely  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import RESULTS, call_times, machine_description, machine_line, write_json  # noqa: E402

from floesim.geometry.overlap import overlap_regions, polygon_is_convex  # noqa: E402
from floesim.geometry.polygons import polygon_properties  # noqa: E402
from floesim.geometry.ragged import offsets_from_counts  # noqa: E402
from floesim.plugins.simplification import simplify_rings  # noqa: E402

COUNTS = (200, 100, 60, 40, 30, 20, 12)
RADIUS = 5000.0


def rough_discs(m, n, rng):
    """``m`` body-frame rough discs of ``n`` vertices (flat layout, CCW, centroid at the origin)."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    xs, ys = [], []
    for _ in range(m):
        r = RADIUS + 30.0 * rng.uniform(-1, 1, n) + 120.0 * np.sin(5 * t + rng.uniform(0, 2 * np.pi))
        x, y = r * np.cos(t), r * np.sin(t)
        xs.append(x - x.mean())
        ys.append(y - y.mean())
    px, py = np.concatenate(xs), np.concatenate(ys)
    offsets = offsets_from_counts(np.full(m, n))
    area, cx, cy, _ = polygon_properties(px, py, offsets)
    counts = np.diff(offsets)
    return px - np.repeat(cx, counts), py - np.repeat(cy, counts), offsets, area


def pair_layout(px, py, offsets, rng):
    """World vertices of floes paired (2k, 2k+1): the odd one rotated and moved 1.9 radii away."""
    m = offsets.size - 1
    counts = np.diff(offsets)
    angle = rng.uniform(0, 2 * np.pi, m)
    direction = rng.uniform(0, 2 * np.pi, m)
    dist = np.where(np.arange(m) % 2 == 1, 1.9 * RADIUS, 0.0)
    ca, sa = np.repeat(np.cos(angle), counts), np.repeat(np.sin(angle), counts)
    wx = ca * px - sa * py + np.repeat(dist * np.cos(direction), counts)
    wy = sa * px + ca * py + np.repeat(dist * np.sin(direction), counts)
    pairs = np.arange(0, m - 1, 2)
    return wx, wy, pairs, pairs + 1


def overlap_cost(px, py, offsets, rng, repeat):
    wx, wy, pi, pj = pair_layout(px, py, offsets, rng)
    convex = polygon_is_convex(px, py, offsets)
    ts, regions = call_times(lambda: overlap_regions(wx, wy, offsets, pi, pj, 0.0, 0.0, is_convex=convex),
                             repeat)
    return float(ts.min()) / pi.size * 1e6, regions.n_regions


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--floes", type=int, default=200)
    ap.add_argument("--vertices", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--out", default=os.path.join(RESULTS, "simplification.json"))
    args = ap.parse_args()
    machine = machine_description()
    print(machine_line(machine))
    rng = np.random.default_rng(0)
    px, py, off, area = rough_discs(args.floes, args.vertices, rng)
    originals = shapely.polygons(shapely.linearrings(np.column_stack((px, py)),
                                                     indices=np.repeat(np.arange(off.size - 1), np.diff(off))))
    base_us, _ = overlap_cost(px, py, off, np.random.default_rng(1), args.repeat)
    rows = [{"max_vertices": args.vertices, "overlap_us_per_pair": base_us, "speedup": 1.0}]
    print(f"{'vertices':>8} {'dA/A plain':>11} {'dA/A restored':>13} {'restored %':>10} {'Hausdorff m':>17} "
          f"{'H/R':>8} {'overlap us/pair':>15} {'speedup':>7} {'simplify us/floe':>16}")
    print(f"{args.vertices:>8} {'-':>11} {'-':>13} {'-':>10} {'-':>17} {'-':>8} {base_us:>15.2f} {1.0:>7.2f} {'-':>16}")
    for n in COUNTS:
        ts_plain, plain = call_times(lambda: simplify_rings(px, py, off, area, max_vertices=n, tolerance=0.0,
                                                            area_preserving=False), max(1, args.repeat // 2))
        ts_fix, fixed = call_times(lambda: simplify_rings(px, py, off, area, max_vertices=n, tolerance=0.0,
                                                          area_preserving=True), max(1, args.repeat // 2))
        dA_plain = np.abs(plain.area_before_fix - area[plain.changed]) / area[plain.changed]
        dA_fixed = np.abs(fixed.area_before_fix - area[fixed.changed]) / area[fixed.changed]
        hd = fixed.hausdorff
        us, _ = overlap_cost(fixed.x, fixed.y, fixed.offsets, np.random.default_rng(1), args.repeat)
        row = {"max_vertices": n, "floes_changed": int(fixed.changed.sum()), "refused": int(fixed.refused.sum()),
               "area_error_plain_mean": float(dA_plain.mean()), "area_error_plain_max": float(dA_plain.max()),
               "area_error_restored_mean": float(dA_fixed.mean()), "area_error_restored_max": float(dA_fixed.max()),
               "restored_fraction": float(fixed.area_restored.mean()),
               "hausdorff_mean_m": float(hd.mean()), "hausdorff_max_m": float(hd.max()),
               "hausdorff_plain_max_m": float(plain.hausdorff.max()),
               "overlap_us_per_pair": us, "speedup": base_us / us,
               "simplify_us_per_floe_plain": float(ts_plain.min()) / args.floes * 1e6,
               "simplify_us_per_floe_restored": float(ts_fix.min()) / args.floes * 1e6}
        rows.append(row)
        print(f"{n:>8} {row['area_error_plain_mean']:>11.1e} {row['area_error_restored_max']:>13.1e} "
              f"{100 * row['restored_fraction']:>10.0f} {row['hausdorff_mean_m']:>8.1f} / {row['hausdorff_max_m']:>6.1f} "
              f"{row['hausdorff_max_m'] / RADIUS:>8.1e} {us:>15.2f} {row['speedup']:>7.2f} "
              f"{row['simplify_us_per_floe_restored']:>16.0f}")
    write_json(args.out, {"benchmark": "simplification", "floes": args.floes, "vertices": args.vertices,
                          "radius_m": RADIUS, "rows": rows}, machine)


if __name__ == "__main__":
    main()
