"""Simplification (paper 5.2): vertex bound, Hausdorff tolerance, exact conservation, validity."""

import numpy as np
import pytest
import shapely

import floesim
from conftest import square
from floesim.geometry.polygons import polygon_properties
from floesim.geometry.ragged import offsets_from_counts
from floesim.geometry.simplify import douglas_peucker_rings, ear_clip_rings, hausdorff_bound, no_neighbours, restore_area
from floesim.plugins.simplification import simplify_rings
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


def _c_shape():
    """A thin C-shaped floe, 200 vertices: arms 100 m wide round a 1 km hole, open over 10°."""
    t = np.radians(np.linspace(0, 350, 100))
    c_shape = np.vstack((np.column_stack((1100 * np.cos(t), 1100 * np.sin(t))),
                         np.column_stack((1000 * np.cos(t[::-1]), 1000 * np.sin(t[::-1])))))
    assert shapely.Polygon(c_shape).is_valid
    return c_shape


def test_an_invalid_ring_over_the_bound_is_replaced_by_vertex_removal():
    """The C at max_vertices=8: its Douglas–Peucker ring crosses its arms (refused), so it loses
    vertices one at a time instead; the ring stays a valid polygon, the bound holds, mass and
    momentum are exact."""
    sim = _sim(["simplification.max_vertices=8"], [_c_shape(), rough_disc(n=50, centre=(30000.0, 0.0))])
    s = sim.state
    m0, p0, L0 = _budget(s)
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    plug = _plugin(sim)
    assert plug.refused == 1 and plug.refused_clipped == 1 and plug.count == 2
    assert len(s.polygon(0)) == 8 and len(s.polygon(1)) == 8
    assert shapely.Polygon(s.polygon(0)).is_valid
    m1, p1, L1 = _budget(s)
    assert abs(m1 - m0) <= 1e-14 * m0 and np.allclose(p1, p0, rtol=1e-13)
    summary = plug.floesim_summary(state=s, clock=sim.clock)
    assert summary["simplification_refused_clipped"][0] == 1.0


def test_an_invalid_ring_under_the_bound_is_refused_and_not_retried():
    """With a tolerance (500 m, five times the C's arm width) and a bound the C is under, its Douglas–Peucker
    ring crosses the arms: refused, the floe untouched, and its shape not examined again."""
    sim = _sim(["simplification.max_vertices=1000", "simplification.tolerance=500"], [_c_shape()])
    s = sim.state
    before = s.polygon(0).copy()
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    plug = _plugin(sim)
    assert plug.refused == 1 and plug.refused_clipped == 0 and plug.count == 0
    assert np.array_equal(s.polygon(0), before)
    keys = s.shape_key.copy()
    plug.simplify = None  # a second examination would call it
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


def _notched_scene(overrides=()):
    """A 10 km square with a 0.5 km deep notch in its east side, a neighbour pressed 10 m into the
    notch's bottom (Douglas–Peucker would fill the notch: 1.02 km² of new overlap), a free disc."""
    k = 1000.0
    notched = k * np.array([[-5, -5], [5, -5], [5, -1], [4.5, -1], [4.5, 1], [5, 1], [5, 5], [-5, 5]])
    neighbour = square(5.49 * k, 0.0, 2 * k)
    sim = _contact_sim(["simplification.max_vertices=4", *overrides],
                       [notched, neighbour, rough_disc(n=12, centre=(4e4, 0.0))])
    assert _overlap(sim.state) == pytest.approx(10.0 * 2 * k, rel=1e-9)
    return sim


def test_a_floe_whose_notch_holds_a_neighbour_has_its_corners_around_neighbours():
    """Every Douglas–Peucker ring fills the notch: the floe loses vertices one by one instead,
    least area first; the notch's vertices border the neighbour, so only corners go and the ring
    lies inside the floe (shapely: nothing outside it), the overlap does not grow; mass and
    momentum exact, the centre of mass moves by the ring's centroid shift."""
    sim = _notched_scene()
    s = sim.state
    before = shapely.Polygon(s.polygon(0))
    overlap0, m0, p0 = _overlap(s), s.mass[0], np.array(s.momentum())
    com0 = centre_of_mass(s)
    plug = _plugin(sim)
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    after = shapely.Polygon(s.polygon(0))
    assert plug.around_neighbours == 1 and plug.declined == 0 and plug.count == 2
    assert len(s.polygon(0)) == 4 and after.is_valid and len(s.polygon(2)) == 4
    assert after.difference(before).area <= 1e-9 * before.area  # inside the floe
    assert after.area < before.area and _overlap(s) <= overlap0 * (1 + 1e-9)
    assert abs(s.mass[0] - m0) <= 1e-14 * m0 and np.allclose(s.momentum(), p0, rtol=1e-13, atol=0)
    moved = np.hypot(*(np.array(after.centroid.coords[0]) - np.array(before.centroid.coords[0])))
    assert moved > 100.0 and plug.com_shift == pytest.approx(moved, rel=1e-9)
    # The disc moved nothing: the whole centre-of-mass change is the notched floe's shift, m_0 d / M.
    total = s.mass.sum()
    assert np.hypot(*(centre_of_mass(s) - com0)) == pytest.approx(m0 * moved / total, rel=1e-6)


def test_corners_are_cut_only_within_max_hausdorff():
    """With ``max_hausdorff`` 550 m the notch's two outer corners (0.50 km from their chords) may
    go, the next ear (3.9 km high) may not: the ring keeps 6 vertices, over the bound of 4,
    within the cap, inside the floe."""
    sim = _notched_scene(["simplification.max_hausdorff=550"])
    s = sim.state
    before = shapely.Polygon(s.polygon(0))
    plug = _plugin(sim)
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    after = shapely.Polygon(s.polygon(0))
    assert plug.around_neighbours == 1 and len(s.polygon(0)) == 6
    assert shapely.hausdorff_distance(before, after, densify=0.01) <= 550.0 and plug.max_hausdorff <= 550.0
    assert after.difference(before).area <= 1e-9 * before.area


def _vertex_removal(ring, target, neighbours=(), cap=np.inf):
    """:func:`ear_clip_rings` on one ring with the given neighbour rings (no shifts)."""
    x, y = ring[:, 0].copy(), ring[:, 1].copy()
    if neighbours:
        nb = np.concatenate(neighbours)
        nb_off = offsets_from_counts(np.array([len(q) for q in neighbours]))
        k = len(neighbours)
        args = (nb[:, 0].copy(), nb[:, 1].copy(), nb_off, np.array([0, k]), np.arange(k), np.zeros(k), np.zeros(k))
    else:
        args = no_neighbours(1)
    return ear_clip_rings(x, y, np.array([0, len(ring)]), target, cap, *args)


def test_vertex_removal_skips_a_corner_whose_triangle_holds_a_notch():
    """The bottom corner (10, -1) km has the smallest triangle, but a notch from the top reaches
    into it (to (10, -0.5) km): cutting it would cross the notch.  A neighbour sits in the notch,
    so the notch's vertex cannot go either (its triangle would fill the notch); the next corners go."""
    ring = 1000.0 * np.array([[0, 0], [10, -1], [20, 0], [20, 10], [11, 10], [10, -0.5], [9, 10], [0, 10]])
    in_notch = square(10000.0, 5000.0, 600.0)
    keep = _vertex_removal(ring, 6, [in_notch])
    after = shapely.Polygon(ring[keep])
    assert keep.sum() == 6 and keep[1] and keep[5] and after.is_valid
    assert after.intersection(shapely.Polygon(in_notch)).area == 0.0
    # In open water the notch's vertex goes first (least area), and then the corner may go.
    free = _vertex_removal(ring, 6)
    assert not free[5] and shapely.Polygon(ring[free]).is_valid


@pytest.mark.parametrize("n, bump", [(40, 300.0), (400, 30.0), (2000, 150.0)])
def test_vertex_removal_gives_a_valid_ring_that_keeps_out_of_its_neighbours(n, bump):
    """Rough discs brought to 30 (or 8) vertices: a valid polygon of exactly that many vertices,
    its kept vertices a subset in order, the Hausdorff bound at least shapely's distance.  In open
    water cut corners and filled notches balance the area; with the disc's convex hull as the
    neighbour no notch may be filled (every added triangle meets it): the ring lies inside the
    original (shapely), and loses more area."""
    ring = rough_disc(n=n, radius=3000.0, bump=bump, seed=n)
    target = 8 if n < 100 else 30
    before = shapely.Polygon(ring)
    hull = np.asarray(before.convex_hull.exterior.coords)[:-1]
    free = _vertex_removal(ring, target)
    held = _vertex_removal(ring, target, [hull])
    for keep in (free, held):
        after = shapely.Polygon(ring[keep])
        assert keep.sum() == target and keep[0] and after.is_valid
        bound = hausdorff_bound(ring[:, 0], ring[:, 1], np.array([0, n]), keep, ring[keep, 0], ring[keep, 1])[0]
        assert bound >= shapely.hausdorff_distance(before, after, densify=0.01) * (1 - 1e-9)
    inside = shapely.Polygon(ring[held])
    assert inside.difference(before).area <= 1e-9 * before.area
    assert abs(shapely.Polygon(ring[free]).area - before.area) < 0.5 * (before.area - inside.area)


def test_vertex_removal_never_pushes_into_neighbours_pressed_into_the_rim():
    """Six squares pressed 40 m into a rough 400-vertex disc: brought to 30 vertices, the ring
    overlaps each of them no more than the disc did (shapely), though it fills notches elsewhere."""
    ring = rough_disc(n=400, radius=3000.0, bump=60.0, seed=3, centre=(0.0, 0.0))
    before = shapely.Polygon(ring)
    squares = []
    for t in np.linspace(0.0, 2 * np.pi, 6, endpoint=False):
        r = np.hypot(*ring[np.argmin(np.abs(np.arctan2(ring[:, 1], ring[:, 0]) - np.angle(np.exp(1j * t))))])
        squares.append(square((r + 460.0) * np.cos(t), (r + 460.0) * np.sin(t), 1000.0))
    assert all(before.intersection(shapely.Polygon(q)).area > 0 for q in squares)
    keep = _vertex_removal(ring, 30, squares)
    after = shapely.Polygon(ring[keep])
    assert keep.sum() == 30 and after.is_valid
    for q in squares:
        q = shapely.Polygon(q)
        assert after.intersection(q).area <= before.intersection(q).area * (1 + 1e-9)
    assert after.difference(before).area > 1e-3 * before.area  # notches in open water were filled


def test_a_noisy_drifting_floe_is_simplified_on_its_centre_of_mass():
    """A noisy 150-vertex floe (1 km radius, ±200 m roughness) drifting at (0.3, -0.2) m/s without
    spin, simplified to 30 vertices: Douglas–Peucker and the offset put the centroid 35 m away;
    the ring is moved back onto it, so the centre of mass stays (1e-9 of the size), the floe does
    not spin (on main the spin took up m (c − c') × U) and its kinetic energy is unchanged."""
    ring = rough_disc(n=150, radius=1000.0, bump=200.0, seed=2, centre=(3000.0, -2000.0))
    res = simplify_rings(ring[:, 0] - 3000.0, ring[:, 1] + 2000.0, np.array([0, 150]),
                         np.array([shapely.Polygon(ring).area]), max_vertices=30, tolerance=0.0)
    assert res.changed[0] and 30.0 < np.hypot(res.shift_x[0], res.shift_y[0]) < 40.0
    sim = _sim([], [ring], u=0.3, v=-0.2, omega=0.0)
    s = sim.state
    com0, energy, p0 = centre_of_mass(s), s.kinetic_energy(), np.array(s.momentum())
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    plug = _plugin(sim)
    assert plug.count == 1 and len(s.polygon(0)) == 30
    assert np.allclose(centre_of_mass(s), com0, rtol=0, atol=1e-9 * 1000)
    assert s.omega[0] == 0.0
    assert abs(s.kinetic_energy() / energy - 1) < 1e-12 and np.allclose(s.momentum(), p0, rtol=1e-13)
    assert plug.com_shift == 0.0 and plug.off_centre == 0
    assert plug.max_hausdorff * (1 + 1e-9) >= shapely.hausdorff_distance(shapely.Polygon(ring),
                                                                         shapely.Polygon(s.polygon(0)))


def test_a_floe_pressed_into_a_neighbour_is_simplified_in_place_and_the_shift_reported():
    """The noisy floe (±150 m) pressed 20 m into a neighbour: the ring on its centroid would
    push into the neighbour (contact energy), so the plain ring stays where Douglas–Peucker left
    it; the centre of mass moves (25 m), that shift is in /summary, the overlap does not grow,
    and drift gives no spin: kinetic energy unchanged."""
    ring = rough_disc(n=150, radius=1000.0, bump=150.0, seed=2, centre=(0.0, 0.0))
    neighbour = square(ring[:, 0].max() + 2000.0 - 20.0, 0.0, 4000.0)
    sim = _contact_sim(["collision=default", "stress_history=none"], [ring, neighbour])
    s = sim.state
    s.omega[:] = 0.0
    com0, energy, overlap = centre_of_mass(s, [0]), s.kinetic_energy(), _overlap(s)
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    plug = _plugin(sim)
    assert plug.count == 1 and plug.off_centre == 1
    shift = np.hypot(*(centre_of_mass(s, [0]) - com0))
    assert 20.0 < shift < 30.0
    summary = plug.floesim_summary(state=s, clock=sim.clock)
    assert np.isclose(summary["simplification_com_shift"][0], shift, rtol=1e-9)
    assert np.isclose(summary["simplification_com_shift_max"][0], shift, rtol=1e-9)
    assert _overlap(s) <= overlap * (1 + 1e-9)
    assert np.all(s.omega == 0.0) and abs(s.kinetic_energy() / energy - 1) < 1e-12


@pytest.mark.parametrize("seed", range(6))
def test_simplification_never_raises_kinetic_energy(seed):
    """Spinning, drifting noisy floes (random roughness, spin, velocity, bound; with and without
    the offset): kinetic energy does not rise (1e-13), momentum exact, centre of mass kept, and
    the angular momentum given up is what /summary reports."""
    rng = np.random.default_rng(seed)
    rings = [rough_disc(n=int(rng.integers(60, 300)), radius=float(rng.uniform(500, 5000)),
                        bump=float(rng.uniform(10, 150)), seed=seed * 10 + k, centre=(k * 15000.0 - 30000.0, 0.0))
             for k in range(5)]
    rings = [r for r in rings if shapely.Polygon(r).is_valid]
    sim = _sim([f"simplification.max_vertices={int(rng.integers(8, 40))}",
                f"simplification.area_preserving={bool(seed % 2)}"], rings,
               u=rng.normal(0, 0.3, len(rings)), v=rng.normal(0, 0.3, len(rings)),
               omega=rng.normal(0, 5e-4, len(rings)))
    s = sim.state
    energy, p0, com0 = s.kinetic_energy(), np.array(s.momentum()), centre_of_mass(s)
    inertia, spin = s.inertia.copy(), s.inertia * s.omega
    sim.pm.hook.floesim_process(state=s, clock=sim.clock)
    plug = _plugin(sim)
    assert plug.count == len(rings)
    assert s.kinetic_energy() <= energy * (1 + 1e-13)
    assert np.allclose(s.momentum(), p0, rtol=1e-13, atol=1e-13 * np.abs(p0).max())
    assert np.allclose(centre_of_mass(s), com0, rtol=0, atol=1e-9 * 3e4)
    expected = spin * np.minimum(1.0, np.sqrt(s.inertia / inertia))
    assert np.allclose(s.inertia * s.omega, expected, rtol=1e-12)
    assert np.isclose(plug.spin_removed, np.abs(spin - expected).sum(), rtol=1e-6, atol=1e-12 * np.abs(spin).sum())
