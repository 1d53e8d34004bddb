"""Benchmark of floesim.geometry.broad_phase.candidate_pairs on sea-ice-like floe fields.

Field: periodic Voronoi tessellation of points drawn with a log-normally
varying intensity (so floe sizes are roughly log-normal), each cell shrunk
about its centroid to a concentration of ~0.9; the bounding circle of every
shrunk cell (centroid, farthest vertex) is the broad-phase input.  Mean floe
spacing 1 km (domain side sqrt(N) km), both directions periodic.

Prints a table (time per call after compilation, candidate count) and writes
benchmarks/results/broad_phase.json.  Run:  python benchmarks/bench_broad_phase.py
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
from scipy.spatial import Voronoi

from floesim.geometry.broad_phase import candidate_pairs, choose_cell_size

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import RESULTS, call_times, machine_description, machine_line, write_json  # noqa: E402


def _intensity_field(rng, L, n_modes=24, sigma=0.8):
    k = rng.normal(size=(n_modes, 2)) * (2 * np.pi / L) * rng.uniform(2, 8, (n_modes, 1))
    # periodic wave numbers
    k = np.round(k * L / (2 * np.pi)) * (2 * np.pi / L)
    ph = rng.uniform(0, 2 * np.pi, n_modes)

    def f(x, y):
        g = np.cos(x[:, None] * k[:, 0] + y[:, None] * k[:, 1] + ph).sum(1)
        return np.exp(sigma * g / np.sqrt(n_modes / 2))

    return f


def ice_field(n, spacing=1000.0, concentration=0.9, seed=0):
    """Bounding circles (x, y, r) of ~n floes; returns x, y, r, domain."""
    rng = np.random.default_rng(seed)
    L = np.sqrt(n) * spacing
    f = _intensity_field(rng, L)
    pts = np.empty((0, 2))
    while len(pts) < n:
        cand = rng.uniform(0, L, (2 * n, 2))
        lam = f(cand[:, 0], cand[:, 1])
        keep = rng.uniform(0, lam.max(), len(cand)) < lam
        pts = np.vstack([pts, cand[keep]])
    pts = pts[:n]
    # 3x3 periodic copies so that every central cell is finite and correct
    offs = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)], float) * L
    allp = (pts[None, :, :] + offs[:, None, :]).reshape(-1, 2)
    vor = Voronoi(allp)
    centre = 4 * n  # offset (0, 0) is index 4 of offs
    s = np.sqrt(concentration)
    xs = np.empty(n)
    ys = np.empty(n)
    rs = np.empty(n)
    for k in range(n):
        reg = vor.regions[vor.point_region[centre + k]]
        v = vor.vertices[reg]
        xv, yv = v[:, 0], v[:, 1]
        # polygon centroid
        xn, yn = np.roll(xv, -1), np.roll(yv, -1)
        cr = xv * yn - xn * yv
        a = cr.sum() / 2
        cx = ((xv + xn) * cr).sum() / (6 * a)
        cy = ((yv + yn) * cr).sum() / (6 * a)
        xs[k] = cx % L
        ys[k] = cy % L
        rs[k] = s * np.sqrt(((xv - cx) ** 2 + (yv - cy) ** 2).max())
    return xs, ys, rs, (0.0, L, 0.0, L)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[1000, 4000, 16000, 64000])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--out", default=os.path.join(RESULTS, "broad_phase.json"))
    args = ap.parse_args(argv)

    machine = machine_description()
    print(machine_line(machine), flush=True)
    rows = []
    sizes = sorted(set(args.sizes) | {20000})
    for n in sizes:
        x, y, r, dom = ice_field(n, seed=n)
        for per in (True, False):
            fn = lambda: candidate_pairs(x, y, r, dom, per, per)  # noqa: E731
            ts, out = call_times(fn, args.repeat)  # first call compiles / warms
            rows.append(dict(
                n=int(n), periodic=per, time_ms_median=float(np.median(ts) * 1e3),
                time_ms_min=float(ts.min() * 1e3), candidates=int(out[0].size),
                candidates_per_floe=float(out[0].size / n),
                cell_size_m=float(choose_cell_size(r)),
                radius_median_m=float(np.median(r)),
                radius_p95_m=float(np.percentile(r, 95)),
                radius_max_m=float(r.max()),
            ))

    print(f"{'N':>7} {'periodic':>8} {'median ms':>10} {'min ms':>8} "
          f"{'candidates':>11} {'cand/N':>7} {'r_med m':>8} {'r_max m':>8}")
    for w in rows:
        print(f"{w['n']:7d} {str(w['periodic']):>8} {w['time_ms_median']:10.3f} "
              f"{w['time_ms_min']:8.3f} {w['candidates']:11d} "
              f"{w['candidates_per_floe']:7.2f} {w['radius_median_m']:8.1f} "
              f"{w['radius_max_m']:8.1f}")
    fits = {}
    for per in (True, False):
        sel = [w for w in rows if w["periodic"] == per and w["n"] in args.sizes]
        if len(sel) >= 2:
            ln = np.log([w["n"] for w in sel])
            lt = np.log([w["time_ms_min"] for w in sel])  # min: robust to load
            fits["periodic" if per else "open"] = float(np.polyfit(ln, lt, 1)[0])
    for k, v in fits.items():
        print(f"fitted scaling exponent of min time ~ N^p ({k}): p = {v:.3f}")

    res = dict(
        benchmark="broad_phase.candidate_pairs",
        field="periodic Voronoi, log-normal intensity, concentration 0.9, spacing 1 km",
        repeat=args.repeat, rows=rows, scaling_exponent=fits,
    )
    write_json(args.out, res, machine)


if __name__ == "__main__":
    main()
