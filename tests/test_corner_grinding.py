"""Corner grinding (paper 4.1.3): eligibility, break probability, geometry vs shapely, exact conservation."""

import copy

import numpy as np
import pytest
import shapely

import floesim
from conftest import square
from floesim.geometry.ragged import offsets_from_counts
from floesim.plugins.corner_grinding import breaking_corners

SIDE = 1000.0
PRESS = 10.0  # m the square reaches into each wall


def _corner_sim(overrides=(), alpha=0.0, u=0.05, v=0.03, omega=2e-5):
    """A 1 km square pressed PRESS m into the north-east corner of a walled 10 km box."""
    cfg = floesim.compose(["floes.count=0", "drag=none", "corner_grinding=default", "corner_grinding.every=1",
                           "domain.x0=-5000", "domain.x1=5000", "domain.y0=-5000", "domain.y1=5000",
                           "domain.east.type=wall", "domain.west.type=wall", "domain.north.type=wall",
                           "domain.south.type=wall", *overrides])
    state = floesim.FloeState(cfg.ice.density)
    c = 5000.0 + PRESS - SIDE / 2
    state.add([square(c, c, SIDE)], 1.5, u=u, v=v, omega=omega, alpha=alpha)
    return floesim.Simulation(cfg, state=state, output=False)


def _plugin(sim):
    return next(p for p in sim.plugins if p.key == "corner_grinding")


def _contacts_now(sim):
    """Run the force phase (collision finds the wall contacts, grinding copies them)."""
    sim.pm.hook.floesim_add_forces(state=sim.state, clock=sim.clock)
    return _plugin(sim)._snapshot


def _budget(s):
    return s.total_mass(), np.array(s.momentum()), s.angular_momentum(1234.0, -987.0), s.kinetic_energy()


def _expected_remainder(corners_broken, leg):
    """The square minus the isosceles triangles at the given world corners (shapely reference)."""
    c = 5000.0 + PRESS - SIDE / 2
    sq = shapely.Polygon(square(c, c, SIDE))
    cuts = []
    for cx, cy in corners_broken:
        sx, sy = np.sign(c - cx), np.sign(c - cy)  # towards the square's interior
        cuts.append(shapely.Polygon([(cx, cy), (cx + sx * leg, cy), (cx, cy + sy * leg)]))
    return sq.difference(shapely.union_all(cuts)) if cuts else sq


def test_square_in_wall_corner_geometry_and_conservation():
    """Every outcome of many trials: vertex count, area, shape vs shapely; conservation to 1e-12."""
    sim = _corner_sim(["corner_grinding.examine_scale=1e6"])
    snap = _contacts_now(sim)
    # Two wall regions (east, north) of 10 m x 1 km each: their centroids are within l = 1 km of
    # the NE, SE and NW corners, not of the SW corner.
    assert len(snap["id"]) == 2
    plug = _plugin(sim)
    s0 = copy.deepcopy(sim.state)
    corners = square(5000.0 + PRESS - SIDE / 2, 5000.0 + PRESS - SIDE / 2, SIDE)  # SW SE NE NW
    broke = np.zeros(4)
    trials = 2000
    leg = 0.2 * SIDE
    for seed in range(trials):
        s = copy.deepcopy(s0)
        plug._snapshot = snap
        plug.rng = np.random.default_rng(seed)
        m0, p0, L0, E0 = _budget(s)
        plug.floesim_process(state=s, clock=sim.clock)
        if s.n == 1:
            continue
        # Which corners went: the fragments' corner vertices.
        frag = [shapely.Polygon(s.polygon(r)) for r in range(1, s.n)]
        gone = [k for k, c in enumerate(corners) if any(f.distance(shapely.Point(c)) < 1e-6 for f in frag)]
        broke[gone] += 1
        rem = shapely.Polygon(s.polygon(0))
        expected = _expected_remainder([corners[k] for k in gone], leg)
        assert len(s.polygon(0)) == 4 + len(gone) and s.n == 1 + len(gone)
        assert abs(rem.area - (SIDE**2 - len(gone) * 0.5 * leg**2)) < 1e-9 * SIDE**2
        assert rem.symmetric_difference(expected).area < 1e-9 * SIDE**2
        assert all(abs(f.area - 0.5 * leg**2) < 1e-9 * leg**2 for f in frag)
        m1, p1, L1, E1 = _budget(s)
        assert abs(m1 - m0) <= 1e-12 * m0
        assert np.all(np.abs(p1 - p0) <= 1e-12 * np.abs(p0))
        assert abs(L1 - L0) <= 1e-12 * abs(L0) and abs(E1 - E0) <= 1e-12 * E0
        assert s.lineage.process[-1] == "corner_grinding" and set(s.lineage.parent) == {0}
        assert np.isclose(plug.last_call_mass, s.mass[1:].sum(), rtol=1e-14)
    # SW is never eligible; the others break with probability 1 - 90/(360 - 180/4) = 5/7.
    p = 1 - 90 / 315
    assert broke[0] == 0
    sigma = np.sqrt(p * (1 - p) / trials)
    assert np.all(np.abs(broke[1:] / trials - p) < 4 * sigma), broke / trials


def test_examination_probability_is_overlap_over_area():
    sim = _corner_sim()
    snap = _contacts_now(sim)
    plug = _plugin(sim)
    ratio = snap["area"].sum() / sim.state.area[0]
    assert np.isclose(ratio, 2 * PRESS * SIDE / SIDE**2, rtol=1e-6)
    s0 = copy.deepcopy(sim.state)
    trials, ground = 3000, 0
    for seed in range(trials):
        s = copy.deepcopy(s0)
        plug._snapshot = snap
        plug.rng = np.random.default_rng(seed)
        plug.floesim_process(state=s, clock=sim.clock)
        ground += s.n > 1
    # P(any fragment) = P(examined) * (1 - (2/7)^3)
    p = ratio * (1 - (2 / 7) ** 3)
    assert abs(ground / trials - p) < 4 * np.sqrt(p * (1 - p) / trials)


def test_break_probability_threshold_per_corner():
    """Draws just below 1 - alpha/A_norm break the corner, just above do not (a triangle and a pentagon)."""
    tri = np.array([[0.0, 0.0], [1000.0, 0.0], [300.0, 400.0]])
    pent = np.array([[0.0, 0.0], [1000.0, 0.0], [1200.0, 700.0], [500.0, 1100.0], [-200.0, 600.0]])
    rings = [tri, pent]
    off = offsets_from_counts([3, 5])
    px = np.concatenate([r[:, 0] for r in rings])
    py = np.concatenate([r[:, 1] for r in rings])
    thresholds = []
    for r in rings:
        n = len(r)
        for k in range(n):
            a, b, c = r[k - 1], r[k], r[(k + 1) % n]
            ang = np.degrees(np.arccos(np.dot(a - b, c - b) / np.linalg.norm(a - b) / np.linalg.norm(c - b)))
            thresholds.append(1 - ang / (360 - 180 / n))
    thresholds = np.array(thresholds)
    # One contact point at every vertex: all corners eligible.
    cstart = offsets_from_counts([3, 5])
    for eps, expect in ((-1e-9, True), (1e-9, False)):
        broken, leg = breaking_corners(px, py, off, cstart, px.copy(), py.copy(), thresholds + eps, 0.2)
        assert np.all(broken == expect)
    broken, leg = breaking_corners(px, py, off, cstart, px.copy(), py.copy(), np.zeros(8), 0.2)
    ell = [min(np.linalg.norm(r[k - 1] - r[k]), np.linalg.norm(r[(k + 1) % len(r)] - r[k]))
           for r in rings for k in range(len(r))]
    assert np.allclose(leg, 0.2 * np.array(ell), rtol=1e-14)
    # A contact farther than l from every corner: nothing eligible.
    far = np.full(8, 1e5)
    broken, _ = breaking_corners(px, py, off, cstart, far, far, np.zeros(8), 0.2)
    assert not broken.any()
    # The eligibility edge: a contact 0.99 l from the triangle's first corner makes it eligible, 1.01 l does not.
    ell0 = ell[0]
    direction = (tri[1] - tri[0]) / np.linalg.norm(tri[1] - tri[0])
    for scale, expect in ((0.99, True), (1.01, False)):
        point = tri[0] - scale * ell0 * direction  # outside the floe, along the first edge's line
        broken, _ = breaking_corners(px[:3], py[:3], off[:2], np.array([0, 1]), point[:1], point[1:],
                                     np.zeros(3), 0.2)
        assert broken[0] == expect


def test_reflex_corners_never_break():
    ell_shape = np.array([[0, 0], [2000, 0], [2000, 1000], [1000, 1000], [1000, 2000], [0, 2000]], dtype=float)
    off = np.array([0, 6])
    cs = np.array([0, 6])
    broken, _ = breaking_corners(ell_shape[:, 0], ell_shape[:, 1], off, cs, ell_shape[:, 0].copy(),
                                 ell_shape[:, 1].copy(), np.zeros(6), 0.2)
    assert broken.tolist() == [True, True, True, False, True, True]


def test_mass_budget_closes_in_a_run(tmp_path):
    """A packed field under compression with grinding every 5 steps: the mass budget closes, fragments counted.

    E is lowered to 1e6 Pa: corner fragments (~0.1 km² here) need a contact step
    ``~0.3 sqrt(rho A / E)``, below the scene's 2.5 s at E = 1e8 Pa (the scene's
    small_floes process would remove them).
    """
    cfg = floesim.compose(["scene=compression", "corner_grinding=default", "corner_grinding.every=5",
                           "corner_grinding.examine_scale=50", "run.steps=60", "output.every=10",
                           "floes.count=40", "collision.E=1e6", f"output.path={tmp_path / 'o.zarr'}"])
    sim = floesim.Simulation(cfg)
    m0 = sim.state.total_mass()
    sim.run()
    summ = floesim.open_output(tmp_path / "o.zarr")["summary"]
    # The scene also fractures and dissolves small floes (min_area 4 km², also grinding's floor).
    total = (summ["total_mass"] + summ["dissolved_mass"] + summ["exported_mass"]).values
    assert np.all(np.abs(total - m0) <= 1e-12 * m0)
    plug = _plugin(sim)
    frag_ids = [c for c, pr in zip(sim.state.lineage.child, sim.state.lineage.process) if pr == "corner_grinding"]
    assert plug.count == len(frag_ids) > 0 and plug.examined > 0
    assert summ["corner_grinding_count"].values[-1] == plug.count
    assert np.isclose(summ["corner_grinding_mass"].values[-1], plug.mass_moved, rtol=1e-15)


def test_needs_collision(compose):
    """The engine checks the contract at start: a provider present, before it, every step."""
    with pytest.raises(floesim.ConfigError, match="corner_grinding: needs Contacts, which no process in the "
                                                  "pipeline provides .*turn collision on"):
        floesim.Simulation(compose(["corner_grinding=default", "collision=none", "floes.count=0"]), output=False)
    order = "[drag,corner_grinding,collision,integrator,boundaries]"
    with pytest.raises(floesim.ConfigError, match="corner_grinding: needs Contacts from collision, which must come "
                                                  "before it in pipeline"):
        floesim.Simulation(compose(["corner_grinding=default", f"pipeline={order}", "floes.count=0"]), output=False)
    with pytest.raises(floesim.ConfigError, match=r"needs Contacts from collision on every step \(collision.every: 1"):
        floesim.Simulation(compose(["corner_grinding=default", "collision.every=2", "floes.count=0"]), output=False)
    with pytest.raises(floesim.ConfigError, match="corner_grinding.leg_fraction"):
        floesim.Simulation(compose(["corner_grinding=default", "corner_grinding.leg_fraction=0.6", "floes.count=0"]),
                           output=False)


def test_checkpoint_restore_reads_the_live_contacts(tmp_path):
    """After a restore the plugin reads the restored run's contacts product, not a copy."""
    sim = _corner_sim(["corner_grinding.examine_scale=1e6", "corner_grinding.every=2", "run.dt=0.05"])
    sim.run(2)
    assert sim.state.n > 1
    sim.checkpoint(tmp_path / "c.pkl")
    again = floesim.Simulation.restore(tmp_path / "c.pkl", output=False)
    plug = _plugin(again)
    live = next(p for p in again.plugins if p.key == "collision")
    assert plug.contacts is live.contacts
    again.step()
    plug.floesim_add_forces(state=again.state, clock=again.clock)
    assert len(plug._snapshot["id"]) >= live.contacts.regions.n_regions > 0


def test_contact_points_lie_in_their_floes_across_periodic_sides():
    """Contact points copied in each floe's body frame (ghost shift undone) lie inside that floe."""
    cfg = floesim.compose(["corner_grinding=default", "corner_grinding.every=1", "floes.count=0", "drag=none"])
    assert cfg.domain.east.type == "periodic"
    x0, x1 = cfg.domain.x0, cfg.domain.x1
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(x1 - 400.0, 0.0, 1000.0), square(x0 + 450.0, 200.0, 1000.0)], 1.0, alpha=[0.3, -0.2])
    sim = floesim.Simulation(cfg, state=state, output=False)
    sim.pm.hook.floesim_add_forces(state=sim.state, clock=sim.clock)
    snap = _plugin(sim)._snapshot
    c = next(p for p in sim.plugins if p.key == "collision").contacts
    assert np.any(c.shift_x[c.regions.pair] != 0)
    s = sim.state
    rows = s.row_of(snap["id"])
    assert set(rows.tolist()) == {0, 1}
    polys = [shapely.Polygon(np.column_stack((s.vx[s.offsets[r]:s.offsets[r + 1]],
                                              s.vy[s.offsets[r]:s.offsets[r + 1]]))) for r in rows]
    d = shapely.distance(polys, shapely.points(snap["bx"], snap["by"]))
    assert np.all(d < 1e-6)


def test_floes_below_min_area_are_not_examined():
    """Fragments are born in an overlap and would break again: floes under min_area are not examined."""
    parents = {}
    for floor in (0.0, 0.5 * SIDE**2):
        sim = _corner_sim(["corner_grinding.examine_scale=1e6", f"corner_grinding.min_area={floor}"])
        plug = _plugin(sim)
        for seed in range(4):  # consecutive calls, fresh contacts each time (fragments overlap the walls too)
            plug.rng = np.random.default_rng(seed)
            _contacts_now(sim)
            plug.floesim_process(state=sim.state, clock=sim.clock)
        parents[floor] = set(sim.state.lineage.parent)
        assert sim.state.n > 1
    assert parents[0.0] != {0}  # without a floor, fragments break again (a cascade)
    assert parents[0.5 * SIDE**2] == {0}  # with it, only the big floe loses corners


def test_square_driven_into_wall_corner_with_small_floes():
    """A diamond blown into the south-west wall corner grinds in a full run; the mass budget closes every step."""
    cfg = floesim.compose(["floes.count=0", "domain.x0=0", "domain.x1=20000", "domain.y0=0", "domain.y1=20000",
                           "domain.east.type=wall", "domain.west.type=wall", "domain.north.type=wall",
                           "domain.south.type=wall", "atmos=uniform", "atmos.u=-15", "atmos.v=-15",
                           "ocean=uniform", "ocean.u=0", "ocean.v=0",
                           "corner_grinding=default", "corner_grinding.every=5", "small_floes=default",
                           "small_floes.min_area=1e4", "small_floes.advect=none", "run.dt=5", "collision.E=1e5"])
    state = floesim.FloeState(cfg.ice.density)
    state.add([np.array([[1500.0, 100.0], [2900.0, 1500.0], [1500.0, 2900.0], [100.0, 1500.0]])], 0.5, alpha=0.3)
    sim = floesim.Simulation(cfg, state=state, output=False)
    grind = _plugin(sim)
    small = next(p for p in sim.plugins if p.key == "small_floes")
    assert grind.params.min_area == 1e4  # defaults to small_floes.min_area
    m0 = state.total_mass()
    for _ in range(3000):
        sim.step()
        assert abs(state.total_mass() + state.sub_resolution.total_mass() - m0) <= 1e-12 * m0
        if grind.count >= 2:
            break
    assert grind.count >= 1 and grind.examined >= 1
    assert np.diff(state.offsets)[state.id == 0][0] == 4 + grind.count  # each broken corner adds a vertex
    assert small.count + state.n - 1 == grind.count  # every fragment is a floe or dissolved ice


# ------------------------------------------------ examination and break rules of the MATLAB winter case
def _examined_fraction(overrides, trials):
    """Fraction of ``trials`` independent calls in which the pressed square was examined."""
    sim = _corner_sim(overrides)
    snap = _contacts_now(sim)
    plug = _plugin(sim)
    s0 = copy.deepcopy(sim.state)
    for seed in range(trials):
        plug._snapshot = snap
        plug.rng = np.random.default_rng(seed)
        plug.floesim_process(state=copy.deepcopy(s0), clock=sim.clock)
    return plug.examined / trials, snap["area"].sum() / s0.area[0]


def test_fixed_examination_probability_ignores_the_overlap():
    """examine: fixed examines a floe in contact with probability examine_probability (binomial, 4 sigma);
    the overlap ratio 0.02 would give 0.02 with examine: proportional."""
    trials = 1500
    for p in (0.3, 0.7):
        frac, ratio = _examined_fraction(["corner_grinding.examine=fixed", f"corner_grinding.examine_probability={p}"],
                                         trials)
        assert np.isclose(ratio, 0.02, rtol=1e-6)
        assert abs(frac - p) < 4 * np.sqrt(p * (1 - p) / trials), (p, frac)


def test_a_floe_above_always_above_overlap_is_always_examined():
    """Overlap / area = 2 x 10 m x 1 km / 1 km² = 0.02: a threshold just below it forces every
    examination (even with examine_probability 0), just above it changes nothing."""
    base = ["corner_grinding.examine=fixed", "corner_grinding.examine_probability=0"]
    assert _examined_fraction([*base, "corner_grinding.always_above_overlap=0.0199"], 200)[0] == 1.0
    assert _examined_fraction([*base, "corner_grinding.always_above_overlap=0.0201"], 200)[0] == 0.0
    frac, _ = _examined_fraction(["corner_grinding.always_above_overlap=0.0199"], 200)  # proportional too
    assert frac == 1.0


def test_break_angle_norm_180_breaks_with_one_minus_alpha_over_180():
    """Draws just below 1 - alpha/180 break a corner, just above do not; in the wall corner each of
    the three eligible right angles breaks with probability 1/2 (mean 1.5 fragments a call)."""
    tri = np.array([[0.0, 0.0], [1000.0, 0.0], [300.0, 400.0]])
    off = offsets_from_counts([3])
    px, py = tri[:, 0].copy(), tri[:, 1].copy()
    angles = []
    for k in range(3):
        a, b, c = tri[k - 1], tri[k], tri[(k + 1) % 3]
        angles.append(np.degrees(np.arccos(np.dot(a - b, c - b) / np.linalg.norm(a - b) / np.linalg.norm(c - b))))
    threshold = 1 - np.array(angles) / 180
    for eps, expect in ((-1e-9, True), (1e-9, False)):
        broken, _ = breaking_corners(px, py, off, off, px.copy(), py.copy(), threshold + eps, 0.2, 180.0)
        assert np.all(broken == expect)
    sim = _corner_sim(["corner_grinding.examine_scale=1e6", "corner_grinding.break_angle_norm=180"])
    snap = _contacts_now(sim)
    plug = _plugin(sim)
    s0 = copy.deepcopy(sim.state)
    trials = 1000
    for seed in range(trials):
        plug._snapshot = snap
        plug.rng = np.random.default_rng(seed)
        plug.floesim_process(state=copy.deepcopy(s0), clock=sim.clock)
    assert abs(plug.count / trials - 1.5) < 4 * np.sqrt(0.75 / trials), plug.count / trials
    with pytest.raises(floesim.errors.ConfigError, match="break_angle_norm"):
        _corner_sim(["corner_grinding.break_angle_norm=360"])
