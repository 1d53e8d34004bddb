"""Every variable written to ``/summary`` and ``/floes`` is the quantity it claims to be.

A run of four floes (different shapes, thicknesses, velocities and spins; one
leaves through an open side, so the floe count and ``exported_mass`` change
and records span several flushes) is written at every step.  At each output
time a spy keeps the floes' kinematics; the test recomputes, independently of
the model's own diagnostics, what each variable must hold — mass ``ρ h A``
and inertia from the polygons (shoelace moments), momenta, angular momentum
and kinetic energy from them, the world polygons from the initial shapes
moved rigidly — and compares with the store (1e-12 relative).
"""

import math

import numpy as np
import pytest
import shapely
import shapely.affinity

import floesim
from floesim.io.output import FLOE_VARIABLES, SUMMARY_VARIABLES

RHO = 920.0
DT = 10.0
STEPS = 30
EAST = 5000.0


def polar_moment(poly):
    """∫∫ |r − c|² dA of a polygon (m⁴), by the shoelace second moments."""
    x, y = np.asarray(poly.exterior.coords).T
    x, y = x - x.mean(), y - y.mean()  # (near the centroid: no cancellation in the parallel-axis step)
    x0, y0 = x[:-1], y[:-1]
    x1, y1 = x[1:], y[1:]
    cross = x0 * y1 - x1 * y0
    area = cross.sum() / 2
    cx = ((x0 + x1) * cross).sum() / (6 * area)
    cy = ((y0 + y1) * cross).sum() / (6 * area)
    jxx = ((x0 * x0 + x0 * x1 + x1 * x1) * cross).sum() / 12
    jyy = ((y0 * y0 + y0 * y1 + y1 * y1) * cross).sum() / 12
    return jxx + jyy - area * (cx * cx + cy * cy)


INITIAL = [
    shapely.Polygon([(EAST - 150, -50), (EAST - 50, -50), (EAST - 50, 50), (EAST - 150, 50)]),  # leaves east
    shapely.Polygon([(-2000, -1000), (-800, -1300), (-500, -200), (-1500, 0)]),
    shapely.Polygon([(1000, 1000), (1800, 1200), (1300, 1900)]),
    shapely.Polygon([(-3000, 2000), (-2400, 2100), (-2200, 2600), (-2700, 3000), (-3200, 2600)]),
]
H = [0.8, 1.7, 1.1, 2.4]
U = [0.9, 0.12, -0.07, 0.03]
V = [0.02, -0.2, 0.05, 0.11]
OMEGA = [1e-4, -3e-4, 2e-4, 5e-5]


@pytest.fixture(scope="module")
def written_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("exact") / "run.zarr"
    cfg = floesim.compose([
        "floes.count=0", "integrator=ab2", "run.substeps=1", f"run.dt={DT}", "ocean=uniform", "ocean.u=0.8",
        "ocean.v=0.1", "atmos=uniform", "atmos.u=5", "atmos.v=-3", "domain.x0=-5000", f"domain.x1={EAST}",
        "domain.y0=-5000", "domain.y1=5000", "domain.east.type=open", "domain.west.type=wall", "domain.north.type=wall",
        "domain.south.type=wall", "output.every=1", "output.buffer=4",
        "grid.nx=3", "grid.ny=2", f"output.path={path}"])
    state = floesim.FloeState(cfg.ice.density)
    state.add(INITIAL, H, u=U, v=V, omega=OMEGA)
    sim = floesim.Simulation(cfg, state=state)
    snaps = []
    original = sim.write_output
    grid = next(p for p in sim.plugins if p.key == "grid")

    def spy():
        s = sim.state
        plugin_scalars = {}
        for scalars in sim.pm.hook.floesim_summary(state=s, clock=sim.clock):
            plugin_scalars.update({k: float(v) for k, (v, _) in (scalars or {}).items()})
        snaps.append({"t": sim.clock.time, "iteration": sim.clock.iteration, "id": s.id.copy(),
                      **{k: getattr(s, k).copy() for k in ("x", "y", "alpha", "u", "v", "omega")},
                      "stress": s.fields["stress"].copy(), "stress_accumulated": s.fields["stress_accumulated"].copy(),
                      "plugins": plugin_scalars, "grid": {k: v for k, (v, _) in grid.fields(s).items()}})
        original()

    sim.write_output = spy
    sim.run(STEPS, progress=False)
    return floesim.open_output(path), snaps


def expected_polygons(snap):
    """The initial polygons moved rigidly to the snapshot's centroid and angle."""
    out = []
    for fid, x, y, alpha in zip(snap["id"], snap["x"], snap["y"], snap["alpha"]):
        p = INITIAL[fid]
        c = p.centroid
        moved = shapely.affinity.rotate(p, alpha, origin=c, use_radians=True)
        out.append(shapely.affinity.translate(moved, x - c.x, y - c.y))
    return out


def expected_floes(snap):
    polys = expected_polygons(snap)
    h = np.array([H[i] for i in snap["id"]])
    area = np.array([p.area for p in polys])
    inertia = RHO * h * np.array([polar_moment(p) for p in polys])
    rmax = np.array([max(math.dist(q, (x, y)) for q in p.exterior.coords)
                     for p, x, y in zip(polys, snap["x"], snap["y"])])
    return polys, {"h": h, "area": area, "mass": RHO * h * area, "inertia": inertia, "rmax": rmax}


def test_the_run_exercises_what_the_store_must_record(written_run):
    tree, snaps = written_run
    counts = [s["id"].size for s in snaps]
    assert len(snaps) == STEPS + 1 and counts[0] == 4 and counts[-1] == 3  # floe 0 left through the east side
    assert tree["summary"].sizes["time"] == STEPS + 1


def test_summary_variables_are_the_in_memory_totals(written_run):
    tree, snaps = written_run
    summary = tree["summary"].to_dataset()
    assert set(SUMMARY_VARIABLES) <= set(summary.data_vars) | set(summary.coords)
    start = 0
    exported = RHO * H[0] * INITIAL[0].area
    for k, snap in enumerate(snaps):
        _, f = expected_floes(snap)
        m, u, v, w, x, y, inertia = f["mass"], snap["u"], snap["v"], snap["omega"], snap["x"], snap["y"], f["inertia"]
        want = {
            "time": snap["t"], "iteration": snap["iteration"], "floe_count": snap["id"].size, "record_start": start,
            "total_mass": m.sum(), "momentum_x": (m * u).sum(), "momentum_y": (m * v).sum(),
            "angular_momentum": (inertia * w + m * (x * v - y * u)).sum(),
            "kinetic_energy": 0.5 * (m * (u * u + v * v) + inertia * w * w).sum(),
            "exported_mass": 0.0 if 0 in snap["id"] else exported,
        }
        start += snap["id"].size
        for name, value in want.items():
            got = float(summary[name][k])
            assert got == pytest.approx(value, rel=1e-12, abs=1e-300), (name, k, got, value)
    assert float(summary.exported_mass[-1]) > 0 and float(summary.momentum_y[0]) != float(summary.momentum_x[0])


def test_plugin_summary_scalars_are_what_the_plugins_reported(written_run):
    tree, snaps = written_run
    summary = tree["summary"].to_dataset()
    names = set(snaps[0]["plugins"])
    assert names and set(summary.data_vars) | set(summary.coords) == (set(SUMMARY_VARIABLES) | names
                                                                     | {"substeps_mean", "substeps_max"})
    for k, snap in enumerate(snaps):
        for name, value in snap["plugins"].items():
            assert float(summary[name][k]) == value or (math.isinf(value) and math.isinf(float(summary[name][k]))), \
                (name, k)
        assert float(summary["substeps_mean"][k]) == (k > 0) and float(summary["substeps_max"][k]) == (k > 0)


def test_floe_records_are_the_in_memory_floes(written_run):
    tree, snaps = written_run
    for k, snap in enumerate(snaps):
        rec = floesim.floes_at(tree, k)
        polys, f = expected_floes(snap)
        assert np.array_equal(rec.floe_id, snap["id"])
        assert np.all(rec.time == snap["t"])
        for name in ("x", "y", "alpha", "u", "v", "omega"):
            assert np.array_equal(rec[name], snap[name]), (name, k)
        for name, want in f.items():
            assert np.allclose(rec[name], want, rtol=1e-12, atol=0), (name, k)
        assert set(FLOE_VARIABLES) <= set(rec.data_vars) | set(rec.coords)
        for name in ("stress", "stress_accumulated"):  # the plugin fields of this run
            assert np.array_equal(rec[name], snap[name]), (name, k)
        checked = set(FLOE_VARIABLES) | {"stress", "stress_accumulated", "node_count", "node_x", "node_y",
                                         "geometry_container"}
        assert set(rec.data_vars) | set(rec.coords) == checked
        # Closed counter-clockwise rings of the world polygons.
        counts = np.asarray(rec.node_count)
        assert np.array_equal(counts, [len(p.exterior.coords) for p in polys])
        ends = np.cumsum(counts)
        for p, a, b in zip(polys, ends - counts, ends):
            ring = np.column_stack((rec.node_x[a:b], rec.node_y[a:b]))
            assert np.array_equal(ring[0], ring[-1])
            assert shapely.LinearRing(ring).is_ccw
            written = shapely.Polygon(ring)
            assert written.symmetric_difference(p).area < 1e-9 * p.area
            assert abs(written.area - p.area) < 1e-10 * p.area


def test_grid_group_is_the_in_memory_grid_fields(written_run):
    """/grid holds each field of every output time as (time, y, x), with the cell centres as coordinates."""
    tree, snaps = written_run
    g = tree["grid"].to_dataset()
    assert np.allclose(g.x, [-5000 + 10000 / 6 * (2 * k + 1) for k in range(3)], rtol=1e-14)
    assert np.allclose(g.y, [-5000 + 10000 / 4 * (2 * k + 1) for k in range(2)], rtol=1e-14)
    assert set(g.data_vars) == set(snaps[0]["grid"])
    assert np.array_equal(g.time, [snap["t"] for snap in snaps])
    for k, snap in enumerate(snaps):
        for name, values in snap["grid"].items():
            assert g[name].dims == ("time", "y", "x")
            assert np.array_equal(g[name][k], values, equal_nan=True), (name, k)
