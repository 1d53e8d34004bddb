"""Simplification (paper 5.2): vertex bound, Hausdorff tolerance, exact conservation, validity."""

import numpy as np
import pytest
import shapely

import floesim
from conftest import square
from floesim.geometry import polygon_properties
from floesim.ragged import offsets_from_counts
from floesim.simplify import douglas_peucker_rings, restore_area
from mechanics import centre_of_mass

RHO = 920.0


def rough_disc(n=400, radius=5000.0, bump=30.0, seed=0, centre=(12000.0, -7000.0)):
    """A star-shaped floe of ``n`` vertices: a disc with random radial roughness of ``bump`` m."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = radius + bump * rng.uniform(-1, 1, n) + 4 * bump * np.sin(5 * t)
    return np.column_stack((centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)))


def _sim(overrides, polygons, h=1.3, u=0.21, v=-0.13, omega=3e-5, alpha=0.7):
    cfg = floesim.compose(["floes.count=0", "collision=none", "drag=none", "simplification=default",
                           "domain.x0=-1e5", "domain.x1=1e5", "domain.y0=-1e5", "domain.y1=1e5", *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add(polygons, h, u=u, v=v, omega=omega, alpha=alpha)
    return floesim.Simulation(cfg, state=state, output=False)


def _plugin(sim):
    return next(p for p in sim.plugins if p.key == "simplification")


def _budget(s):
    return s.total_mass(), np.array(s.momentum()), s.angular_momentum(-3000.0, 4000.0)


@pytest.mark.parametrize("tolerance,bound,restore", [(0.0, 60, True), (40.0, 80, True), (25.0, 1000, True),
                                                     (0.0, 60, False), (25.0, 1000, False)])
def test_400_vertex_floe(tolerance, bound, restore):
    ring = rough_disc()
    sim = _sim([f"simplification.max_vertices={bound}", f"simplification.tolerance={tolerance}",
                f"simplification.area_preserving={restore}"], [ring, square(-30000, 0, 3000)])
    s = sim.state
    before = shapely.Polygon(s.polygon(0))
    ids0, key_square = s.id.copy(), s.shape_key[1]
    m0, p0, L0 = _budget(s)
    spin = np.abs(s.inertia * s.omega).sum() + np.abs(s.mass * (s.x * s.v - s.y * s.u)).sum()
    com0, energy = centre_of_mass(s), s.kinetic_energy()
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    after = shapely.Polygon(s.polygon(0))
    n_after = len(s.polygon(0))
    assert n_after <= bound and n_after < 400
    if tolerance == 0:
        assert n_after == bound
    else:
        # Hausdorff distance (shapely, independent of our kernel) within the tolerance
        assert shapely.hausdorff_distance(before, after) <= tolerance * (1 + 1e-12)
    assert after.is_valid and after.area > 0
    # Mass exact; momentum to round-off; the centre of mass stays (the ring is put on the centroid),
    # so angular momentum (about an arbitrary point) changes only by the spin the cap gave up.
    m1, p1, L1 = _budget(s)
    assert abs(m1 - m0) <= 1e-14 * m0
    assert np.allclose(p1, p0, rtol=1e-13, atol=0)
    assert np.allclose(centre_of_mass(s), com0, rtol=0, atol=1e-12 * 3e4)
    plug = _plugin(sim)
    assert abs(abs(L1 - L0) - plug.spin_removed) <= 1e-13 * spin
    assert s.kinetic_energy() <= energy * (1 + 1e-14)
    # The square (4 vertices, nothing to drop) is untouched; ids unchanged.
    assert s.shape_key[1] == key_square and np.array_equal(s.id, ids0)
    plug = _plugin(sim)
    assert plug.count == 1 and plug.vertices_removed == 400 - n_after
    # Area before the thickness fix: exact with the area-preserving offset, ~1e-3 relative without.
    rel = plug.area_change / before.area
    assert (rel < 1e-12) if restore else (1e-5 < rel < 1e-2)
    assert np.isclose(s.h[0], 1.3 * before.area / after.area, rtol=1e-13)


def test_area_preserving_offset_is_exact_and_plain_dp_is_not():
    ring = rough_disc(seed=3)
    off = np.array([0, len(ring)])
    px, py = ring[:, 0] - ring[:, 0].mean(), ring[:, 1] - ring[:, 1].mean()
    keep, dev = douglas_peucker_rings(px, py, off, 40, np.zeros(1))
    sx, sy = px[keep], py[keep]
    soff = np.array([0, keep.sum()])
    a_orig = polygon_properties(px, py, off)[0]
    a_dp = polygon_properties(sx, sy, soff)[0]
    assert abs(a_dp[0] - a_orig[0]) > 1e-4 * a_orig[0]  # plain DP changes the area noticeably
    qx, qy, delta, shift, ok = restore_area(sx, sy, soff, a_orig, np.array([dev[0]]))
    assert ok[0]
    fixed = shapely.Polygon(np.column_stack((qx, qy)))
    assert abs(fixed.area - a_orig[0]) < 1e-12 * a_orig[0]
    assert fixed.is_valid and abs(delta[0]) < dev[0]
    # delta is about the area gap over the perimeter
    perim = shapely.Polygon(np.column_stack((sx, sy))).length
    assert np.isclose(delta[0], (a_orig[0] - a_dp[0]) / perim, rtol=0.05)


def test_dp_deviation_bounds_hausdorff_and_matches_shapely_for_tolerance():
    """Our deviation bounds the Hausdorff distance; GEOS's DP at the same tolerance is comparable."""
    rng = np.random.default_rng(5)
    rings = [rough_disc(n=int(rng.integers(50, 300)), seed=k, centre=(0, 0)) for k in range(20)]
    counts = np.array([len(r) for r in rings])
    off = offsets_from_counts(counts)
    px = np.concatenate([r[:, 0] for r in rings])
    py = np.concatenate([r[:, 1] for r in rings])
    keep, dev = douglas_peucker_rings(px, py, off, 10**6, np.full(len(rings), 20.0))
    for k, r in enumerate(rings):
        kept = r[keep[off[k]:off[k + 1]]]
        hd = shapely.hausdorff_distance(shapely.Polygon(r), shapely.Polygon(kept))
        assert hd <= dev[k] + 1e-9 and dev[k] <= 20.0
        geos = shapely.simplify(shapely.Polygon(r), 20.0, preserve_topology=False)
        # Same tolerance, similar vertex counts (different anchors): within 30 %.
        assert abs(len(kept) - (len(geos.exterior.coords) - 1)) <= 0.3 * len(kept) + 2


def test_only_floes_over_the_bound_are_touched_and_settled_shapes_are_remembered():
    rings = [rough_disc(n=n, seed=n, centre=(20000.0 * k - 40000, 0)) for k, n in enumerate((20, 45, 80))]
    sim = _sim(["simplification.max_vertices=30"], rings)
    s = sim.state
    keys = s.shape_key.copy()
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    assert (s.shape_key != keys).tolist() == [False, True, True]
    assert np.diff(s.offsets).tolist() == [20, 30, 30]
    # tolerance mode: a shape examined once is not examined again until it changes
    sim2 = _sim(["simplification.max_vertices=1000", "simplification.tolerance=1.0"], rings)
    plug = _plugin(sim2)
    calls = []
    original = plug.simplify
    plug.simplify = lambda st, rows: calls.append(rows.copy()) or original(st, rows)
    sim2.pm.hook.floesim_process(state=sim2.state, clock=sim2.clock)
    sim2.pm.hook.floesim_process(state=sim2.state, clock=sim2.clock)
    assert len(calls[0]) == 3 and len(calls) == 1 or len(calls[1]) < 3


def test_invalid_simplification_is_refused():
    """A thin C-shaped floe: 8 Douglas-Peucker vertices would cross its arms, so it is refused, untouched."""
    t = np.radians(np.linspace(0, 350, 100))
    c_shape = np.vstack((np.column_stack((1100 * np.cos(t), 1100 * np.sin(t))),
                         np.column_stack((1000 * np.cos(t[::-1]), 1000 * np.sin(t[::-1])))))
    assert shapely.Polygon(c_shape).is_valid
    sim = _sim(["simplification.max_vertices=8"], [c_shape, rough_disc(n=50, centre=(30000.0, 0.0))])
    s = sim.state
    before = s.polygon(0).copy()
    m0, p0, L0 = _budget(s)
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    plug = _plugin(sim)
    assert plug.refused == 1 and plug.count == 1  # the C refused, the disc simplified
    assert np.array_equal(s.polygon(0), before) and len(s.polygon(1)) == 8
    m1, p1, L1 = _budget(s)
    assert abs(m1 - m0) <= 1e-14 * m0 and np.allclose(p1, p0, rtol=1e-13)
    # A refused shape is not examined again.
    keys = s.shape_key.copy()
    plug.simplify = None
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    assert np.array_equal(s.shape_key, keys)


def test_config_errors(compose):
    with pytest.raises(floesim.ConfigError, match="simplification.max_vertices"):
        floesim.Simulation(compose(["simplification=default", "simplification.max_vertices=2", "floes.count=0"]),
                           output=False)


def test_runs_in_a_scene_with_summary(tmp_path):
    cfg = floesim.compose(["simplification=default", "simplification.every=2", "simplification.max_vertices=5",
                           "floes.count=30", "run.steps=4", "output.every=2", f"output.path={tmp_path / 'o.zarr'}"])
    sim = floesim.Simulation(cfg)
    m0 = sim.state.total_mass()
    sim.run()
    assert abs(sim.state.total_mass() - m0) < 1e-12 * m0
    summary = floesim.open_output(tmp_path / "o.zarr")["summary"]
    assert summary["simplification_count"].values[-1] > 0
    assert np.all(np.diff(summary["simplification_vertices_removed"].values) >= 0)


def test_hausdorff_bound_is_an_upper_bound_and_tight():
    """Our O(n) bound vs shapely's densified Hausdorff distance, plain and area-restored rings."""
    from floesim.plugins.simplification import simplify_rings

    rng = np.random.default_rng(11)
    for k in range(15):
        ring = rough_disc(n=int(rng.integers(80, 400)), bump=float(rng.uniform(5, 60)), seed=k, centre=(0, 0))
        off = np.array([0, len(ring)])
        poly = shapely.Polygon(ring)
        for restore in (False, True):
            res = simplify_rings(ring[:, 0].copy(), ring[:, 1].copy(), off, np.array([poly.area]),
                                 max_vertices=int(rng.integers(12, 60)), tolerance=0.0, area_preserving=restore)
            new = shapely.Polygon(np.column_stack((res.x, res.y)))
            exact = shapely.hausdorff_distance(poly, new, densify=0.02)
            assert exact <= res.hausdorff[0] * (1 + 1e-9) and res.hausdorff[0] <= 1.5 * exact


def test_max_hausdorff_caps_the_deviation_over_the_vertex_bound():
    """With a cap, a rough floe keeps more than max_vertices vertices rather than deviate farther."""
    ring = rough_disc(bump=120.0, seed=4)
    before = shapely.Polygon(ring)
    free = _sim(["simplification.max_vertices=30"], [ring])
    free.pm.hook.floesim_process(state=free.state, clock=free.clock)
    assert shapely.hausdorff_distance(before, shapely.Polygon(free.state.polygon(0)), densify=0.05) > 150.0
    sim = _sim(["simplification.max_vertices=30", "simplification.max_hausdorff=150"], [ring])
    m0, p0, L0 = _budget(sim.state)
    sim.pm.hook.floesim_process(state=sim.state, clock=sim.clock)
    after = shapely.Polygon(sim.state.polygon(0))
    plug = _plugin(sim)
    assert 30 < len(sim.state.polygon(0)) < 400 and plug.over_bound == 1 and after.is_valid
    assert shapely.hausdorff_distance(before, after, densify=0.05) <= 150.0
    assert plug.max_hausdorff <= 150.0
    m1, p1, L1 = _budget(sim.state)
    assert abs(m1 - m0) <= 1e-14 * m0 and np.allclose(p1, p0, rtol=1e-13)


def test_every_schedules_the_process():
    """simplification.every=2: nothing on the first step, every floe within the bound after the second."""
    sim = _sim(["simplification.every=2", "stress_history=none", "grid=none"],
               [rough_disc(), rough_disc(seed=1, centre=(-20000.0, 0.0))])
    sim.step()
    assert np.all(np.diff(sim.state.offsets) == 400)
    sim.step()
    assert np.all(np.diff(sim.state.offsets) <= 30)


def _contact_sim(overrides, polygons, h=1.3):
    cfg = floesim.compose(["floes.count=0", "drag=none", "simplification=default", "domain.x0=-1e5",
                           "domain.x1=1e5", "domain.y0=-1e5", "domain.y1=1e5", *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add(polygons, h, u=0.21, v=-0.13, omega=3e-5)
    return floesim.Simulation(cfg, state=state, output=False)


def _overlap(s, row=0):
    polys = [shapely.Polygon(s.polygon(r)) for r in range(s.n)]
    return sum(polys[row].intersection(p).area for k, p in enumerate(polys) if k != row)


@pytest.mark.parametrize("collision", ["default", "none"])
def test_area_preserving_offset_does_not_push_into_a_neighbour(collision):
    """The area-restoring offset moves every edge outward, into a neighbour pressed against the
    floe too (overlap is contact energy K A²/2c): with contacts on, the plain Douglas–Peucker
    ring is used instead, mass and momenta exact; without contact forces the offset is kept."""
    disc = rough_disc(n=40, bump=20.0, centre=(0.0, 0.0))
    right = disc[:, 0].max()
    neighbour = square(right + 2000.0 - 20.0, 0.0, 4000.0)  # 20 m into the disc's rightmost bump
    sim = _contact_sim([f"collision={collision}", "simplification.max_vertices=8"], [disc, neighbour])
    s = sim.state
    before = _overlap(s)
    assert before > 0
    m0, p0, L0 = _budget(s)
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    plug = _plugin(sim)
    assert plug.count == 1 and len(s.polygon(0)) <= 8
    m1, p1, L1 = _budget(s)
    assert abs(m1 - m0) <= 1e-14 * m0 and np.allclose(p1, p0, rtol=1e-13, atol=0)
    if collision == "default":
        assert _overlap(s) <= before * (1 + 1e-9)
        assert plug.offset_declined == 1 and plug.area_change > 0
    else:
        assert _overlap(s) > 1.5 * before  # the mechanism: the offset pushes the edges in contact in
        assert plug.offset_declined == 0 and plug.area_change < 1e-6


def test_simplification_that_fills_a_notch_holding_a_neighbour_is_declined():
    """Dropping the vertices of a notch fills it; a neighbour pressed 10 m into its bottom would
    then overlap 1.02 km²: the floe keeps its shape this call (and is examined again later)."""
    k = 1000.0
    notched = k * np.array([[-5, -5], [5, -5], [5, -1], [4.5, -1], [4.5, 1], [5, 1], [5, 5], [-5, 5]])
    neighbour = square(5.49 * k, 0.0, 2 * k)
    sim = _contact_sim(["simplification.max_vertices=4"], [notched, neighbour, rough_disc(n=12, centre=(4e4, 0.0))])
    s = sim.state
    before, keys = s.polygon(0).copy(), s.shape_key.copy()
    assert _overlap(s) == pytest.approx(10.0 * 2 * k, rel=1e-9)
    plug = _plugin(sim)
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    assert plug.declined == 1 and plug.count == 1  # the notched floe declined, the free disc simplified
    assert np.array_equal(s.polygon(0), before) and s.shape_key[0] == keys[0] and len(s.polygon(2)) == 4
    assert keys[0] not in plug._settled
