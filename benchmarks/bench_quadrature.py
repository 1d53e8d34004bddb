"""Error against cost of the two drag surface-integral rules (gauss, monte_carlo).

One floe — a Voronoi cell, an elongated 6:1 rectangle or a concave L whose
centroid lies outside it — translating (u, v) = (0.05, -0.03) m/s, rotating
(omega = 3e-5 rad/s, angle 0.6 rad), in a non-uniform ocean:

* ``gyres``:    the four-gyre field of the default scene (0.1 m/s, 100 km
  domain) — smooth on the floe scale;
* ``rotation``: a 1e-4 rad/s eddy centred 0.5 km from the floe centroid, so
  the ice-ocean velocity difference vanishes inside the floe and the
  integrand ``|du| du`` has a kink there (a hard case for any rule).

Ocean drag force and torque come from the drag plugin itself
(``floesim_add_forces`` of a ``DragPlugin`` built with each quadrature and
``points``; wind and Coriolis off), at points in {10, 30, 100, 300, 1000}.
``gauss`` is plugins/drag/quadrature.py's rule: the polygon fanned from its
centroid, each fan triangle split into k² sub-triangles, each integrated by
the degree-2 three-point interior rule (3 m k² points for m vertices, k
chosen to come near ``points``; the "actual" column gives the count).
The reference is gauss at very high point counts (its convergence is
printed), cross-checked by an independent rule written here: a constrained
Delaunay triangulation of the polygon with a Duffy-transformed Gauss-Legendre
product rule on each triangle, with the stress evaluated in numpy.

Monte Carlo errors are statistics over ``--samples`` independent point sets
(each copy of the floe draws its own): root mean square, 90th percentile, and
the bias of the mean (with the noise it would have for unbiased points,
RMS / sqrt(samples)).  Times are per floe, from batches of ``--samples``
identical floes: ``setup`` is the point-set construction (once per topology
change), ``eval`` one ``floesim_add_forces`` (world points, ocean field and
kernel; once per step).

Single thread (NUMBA_NUM_THREADS=1).  Run::

    python benchmarks/bench_quadrature.py           # ~30 s
    python benchmarks/bench_quadrature.py --quick   # fewer samples

Prints markdown tables and writes benchmarks/results/quadrature.json.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402
import shapely  # noqa: E402

import floesim  # noqa: E402
from floesim.model.domain import Domain  # noqa: E402
from floesim.model.floe_field import voronoi_floes  # noqa: E402
from floesim.plugins.drag import DragPlugin  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import RESULTS, call_times, machine_description, machine_line, other_processes, write_json  # noqa: E402

POINTS = (10, 30, 100, 300, 1000)
REFERENCE_POINTS = (10_000, 40_000, 160_000)
CENTROID = (-20_000.0, 15_000.0)  # m, in the default 100 km domain
KINEMATICS = {"u": 0.05, "v": -0.03, "omega": 3e-5, "alpha": 0.6}
EDDY_OFFSET = (300.0, -400.0)  # m, eddy centre relative to the floe centroid
EDDY_RATE = 1e-4  # rad/s


# ------------------------------------------------------------------ shapes
def _centred(xy):
    """Vertices about the centroid, counter-clockwise."""
    xy = np.asarray(xy, dtype=float)
    poly = shapely.Polygon(xy)
    if not poly.exterior.is_ccw:
        xy = xy[::-1].copy()
    return xy - np.asarray(poly.centroid.coords[0])


def shapes() -> dict:
    """Body shapes (vertices about the centroid, m)."""
    rng = np.random.default_rng(3)
    dom = Domain(-50e3, 50e3, -50e3, 50e3)
    cells = voronoi_floes(200, 0.7, dom, rng)
    areas = np.array([shapely.Polygon(c).area for c in cells])
    nv = np.array([len(c) for c in cells])
    # The 6-vertex cell of median area among interior (unclipped) cells, scaled to 4 km².
    interior = [k for k, c in enumerate(cells) if nv[k] == 6 and np.all(np.abs(c) < 45e3)]
    k = interior[int(np.argsort(areas[interior])[len(interior) // 2])]
    cell = _centred(cells[k]) * math.sqrt(4e6 / areas[k])
    rect = _centred([[0, 0], [4900, 0], [4900, 816.0], [0, 816.0]])  # 6:1, 4 km²
    ell = _centred([[0, 0], [3000, 0], [3000, 1000], [1000, 1000], [1000, 3000], [0, 3000]])  # 5 km²
    return {"voronoi": cell, "elongated": rect, "L": ell}


def world_polygon(body):
    a = KINEMATICS["alpha"]
    c, s = math.cos(a), math.sin(a)
    return np.column_stack((CENTROID[0] + c * body[:, 0] - s * body[:, 1],
                            CENTROID[1] + s * body[:, 0] + c * body[:, 1]))


OCEANS = {
    "gyres": ["ocean=gyres", "ocean.speed=0.1"],
    "rotation": ["ocean=rotation", f"ocean.rate={EDDY_RATE}", f"ocean.x_center={CENTROID[0] + EDDY_OFFSET[0]}",
                 f"ocean.y_center={CENTROID[1] + EDDY_OFFSET[1]}"],
}


def make_sim(ocean):
    cfg = floesim.compose([*(f"{key}=none" for key in other_processes()), "floes.count=0", "atmos=none",
                           "drag.coriolis_parameter=0.0",
                           "drag.turning_angle=0.0", *OCEANS[ocean]])
    return floesim.Simulation(cfg, output=False)


def make_state(sim, body, copies):
    state = floesim.FloeState(sim.core.ice.density)
    poly = world_polygon(body)
    state.add([poly] * copies, 1.0, u=KINEMATICS["u"], v=KINEMATICS["v"], omega=KINEMATICS["omega"],
              alpha=KINEMATICS["alpha"])
    return state


def make_plugin(sim, quadrature, points, seed=0):
    plugin = DragPlugin(DragPlugin.Params(quadrature=quadrature, points=points, coriolis_parameter=0.0,
                                          turning_angle=0.0), key="drag")
    plugin.floesim_initialize(simulation=sim)
    plugin.rng = np.random.default_rng(seed)
    return plugin


def drag_of(plugin, state, clock):
    state.force_x[:] = 0.0
    state.force_y[:] = 0.0
    state.torque[:] = 0.0
    plugin.floesim_add_forces(state=state, clock=clock)
    return state.force_x.copy(), state.force_y.copy(), state.torque.copy()


# -------------------------------------------------- independent reference
def duffy_reference(sim, body, n):
    """Force and torque by CDT triangles x (n x n) Duffy Gauss-Legendre, stress in numpy."""
    p = sim.plugins[0].params
    ocean = sim.plugins[0].ocean
    coef = p.ocean_density * p.ocean_drag_coefficient
    poly = shapely.Polygon(world_polygon(body))
    tris = [np.asarray(t.exterior.coords)[:3] for t in shapely.constrained_delaunay_triangles(poly).geoms]
    g, w = np.polynomial.legendre.leggauss(n)
    g, w = 0.5 * (g + 1.0), 0.5 * w
    U, V = np.meshgrid(g, g, indexing="ij")
    W = np.outer(w, w)
    X, Y = CENTROID
    u, v, om = KINEMATICS["u"], KINEMATICS["v"], KINEMATICS["omega"]
    F = np.zeros(2)
    T = 0.0
    area = 0.0
    for a, b, c in tris:
        # (s, t) in [0,1]^2 -> a + s (b - a) + s t (c - b); |J| = 2 A s.
        px = a[0] + U * (b[0] - a[0]) + U * V * (c[0] - b[0])
        py = a[1] + U * (b[1] - a[1]) + U * V * (c[1] - b[1])
        A = 0.5 * abs((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]))
        wt = (2 * A * U * W).ravel()
        px, py = px.ravel(), py.ravel()
        ou, ov = ocean.velocity(px, py, 0.0)
        rx, ry = px - X, py - Y
        du = ou - (u - om * ry)
        dv = ov - (v + om * rx)
        sp = np.hypot(du, dv)
        tx, ty = coef * sp * du, coef * sp * dv
        F += (wt @ tx, wt @ ty)
        T += wt @ (rx * ty - ry * tx)
        area += wt.sum()
    assert abs(area - poly.area) < 1e-9 * poly.area
    return F, T


def reference(sim, body):
    levels = []
    state = make_state(sim, body, 1)
    for pts in REFERENCE_POINTS:
        plugin = make_plugin(sim, "gauss", pts)
        fx, fy, t = drag_of(plugin, state, sim.clock)
        levels.append({"points": pts, "points_actual": int(plugin._q[3][1]), "force": [float(fx[0]), float(fy[0])],
                       "torque": float(t[0])})
    F = np.array(levels[-1]["force"])
    T = levels[-1]["torque"]
    for lv in levels:
        lv["rel_diff_force_vs_finest"] = float(np.linalg.norm(np.array(lv["force"]) - F) / np.linalg.norm(F))
        lv["rel_diff_torque_vs_finest"] = float(abs(lv["torque"] - T) / abs(T))
    coarse = levels[-2]
    # k doubles between the last two levels.  Assuming only second order in k (the levels printed
    # show ~k^-4 for these cases): error(finest) <= diff / 3, an overestimate.
    est_f = coarse["rel_diff_force_vs_finest"] / 3
    est_t = coarse["rel_diff_torque_vs_finest"] / 3
    checks = {}
    for n in (80, 160):
        Fd, Td = duffy_reference(sim, body, n)
        checks[f"duffy_gl_{n}"] = {"force": Fd.tolist(), "torque": float(Td),
                                   "rel_diff_force": float(np.linalg.norm(Fd - F) / np.linalg.norm(F)),
                                   "rel_diff_torque": float(abs(Td - T) / abs(T))}
    return {"force": F.tolist(), "torque": T, "levels": levels,
            "estimated_rel_error_force": est_f, "estimated_rel_error_torque": est_t,
            "independent_check": checks}


# ------------------------------------------------------------------ timing
def median_time(fn, repeats):
    return float(np.median(call_times(fn, repeats)[0]))


def measure(sim, body, quadrature, points, ref, samples, repeats):
    state = make_state(sim, body, samples)
    plugin = make_plugin(sim, quadrature, points, seed=12345 + points)
    fx, fy, t = drag_of(plugin, state, sim.clock)
    _, _, _, qoff = plugin._q
    F = np.array(ref["force"])
    T = ref["torque"]
    ef = np.hypot(fx - F[0], fy - F[1]) / np.linalg.norm(F)
    et = np.abs(t - T) / abs(T)
    bias_f = float(np.hypot(fx.mean() - F[0], fy.mean() - F[1]) / np.linalg.norm(F))
    bias_t = float(abs(t.mean() - T) / abs(T))

    def setup():
        plugin._cache_version = None
        plugin._points(state)

    t_setup = median_time(setup, repeats)
    t_eval = median_time(lambda: plugin.floesim_add_forces(state=state, clock=sim.clock), repeats)
    return {
        "quadrature": quadrature, "points": points, "points_actual": int(qoff[1] - qoff[0]),
        "rel_err_force_rms": float(np.sqrt(np.mean(ef**2))), "rel_err_force_p90": float(np.percentile(ef, 90)),
        "rel_err_torque_rms": float(np.sqrt(np.mean(et**2))), "rel_err_torque_p90": float(np.percentile(et, 90)),
        "rel_bias_force": bias_f, "rel_bias_torque": bias_t, "samples": samples,
        "deterministic": bool(np.ptp(fx) == 0 and np.ptp(t) == 0),
        "setup_us_per_floe": 1e6 * t_setup / samples, "eval_us_per_floe": 1e6 * t_eval / samples,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, nargs="+", default=list(POINTS))
    ap.add_argument("--samples", type=int, default=1000, help="floe copies: Monte Carlo samples and timing batch")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="200 samples, 3 repeats")
    ap.add_argument("--out", default=os.path.join(RESULTS, "quadrature.json"))
    args = ap.parse_args(argv)
    if args.quick:
        args.samples, args.repeats = 200, 3

    machine = machine_description()
    print("# floesim quadrature benchmark")
    print(machine_line(machine), flush=True)
    bodies = shapes()
    cases = []
    for ocean in OCEANS:
        sim = make_sim(ocean)
        for name, body in bodies.items():
            poly = shapely.Polygon(body)
            ref = reference(sim, body)
            rows = [measure(sim, body, q, p, ref, args.samples, args.repeats)
                    for q in ("gauss", "monte_carlo") for p in args.points]
            cases.append({"ocean": ocean, "shape": name, "vertices": len(body), "area_m2": poly.area,
                          "rmax_m": float(np.hypot(body[:, 0], body[:, 1]).max()),
                          "centroid_inside": bool(poly.contains(shapely.Point(0.0, 0.0))),
                          "reference": ref, "rows": rows})
            print(f"  {ocean:<8} {name:<9} |F| = {np.linalg.norm(ref['force']):.4g} N, T = {ref['torque']:.4g} N m",
                  flush=True)

    print("\n## Reference (gauss, very high points): convergence and independent check\n")
    print("| ocean | shape | rel. change F, T: 10k→160k pts | 40k→160k pts | est. error of reference F, T | "
          "vs CDT+Duffy-GL(160²/tri) F, T |")
    print("|---|---|---|---|---|---|")
    for c in cases:
        r = c["reference"]
        lv = r["levels"]
        d = r["independent_check"]["duffy_gl_160"]
        print(f"| {c['ocean']} | {c['shape']} | {lv[0]['rel_diff_force_vs_finest']:.1e}, "
              f"{lv[0]['rel_diff_torque_vs_finest']:.1e} | {lv[1]['rel_diff_force_vs_finest']:.1e}, "
              f"{lv[1]['rel_diff_torque_vs_finest']:.1e} | {r['estimated_rel_error_force']:.0e}, "
              f"{r['estimated_rel_error_torque']:.0e} | {d['rel_diff_force']:.1e}, {d['rel_diff_torque']:.1e} |")

    print("\n## Relative error and cost per floe (monte_carlo: RMS over samples)\n")
    print("| ocean | shape | rule | points | actual | err F | err T | MC bias F, T (noise) | "
          "setup µs/floe | eval µs/floe |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for c in cases:
        for r in c["rows"]:
            bias = "" if r["deterministic"] else (
                f"{r['rel_bias_force']:.0e}, {r['rel_bias_torque']:.0e} "
                f"({r['rel_err_force_rms'] / math.sqrt(r['samples']):.0e}, "
                f"{r['rel_err_torque_rms'] / math.sqrt(r['samples']):.0e})")
            print(f"| {c['ocean']} | {c['shape']} | {r['quadrature']} | {r['points']} | {r['points_actual']} | "
                  f"{r['rel_err_force_rms']:.1e} | {r['rel_err_torque_rms']:.1e} | {bias} | "
                  f"{r['setup_us_per_floe']:.2f} | {r['eval_us_per_floe']:.2f} |")
    result = {
        "benchmark": "quadrature",
        "description": ("relative error of ocean drag force and torque on one floe, gauss vs monte_carlo, "
                        "against gauss at 160k points; cost per floe"),
        "settings": {"points": args.points, "reference_points": list(REFERENCE_POINTS), "samples": args.samples,
                     "repeats": args.repeats, "centroid_m": list(CENTROID), "kinematics": KINEMATICS,
                     "oceans": {k: v for k, v in OCEANS.items()}, "error": "|F - F_ref| / |F_ref| (vector), "
                     "|T - T_ref| / |T_ref|; monte_carlo rows give the RMS over samples"},
        "cases": cases,
    }
    print()
    write_json(args.out, result, machine)
    return result


if __name__ == "__main__":
    main()
