"""Fracture: Voronoi tiling, rigid-piece conservation, criteria against their closed forms."""

import numpy as np
import pytest
import shapely
import shapely.affinity

import floesim
from conftest import square
from mechanics import centre_of_mass, polygon_moments
from floesim.errors import ConfigError
from floesim.plugins.fracture import build_criterion, principal_stresses
from floesim.plugins.fracture.criteria import Hibler, MohrCoulomb
from floesim.plugins.toolkit.voronoi_split import voronoi_pieces

RHO = 920.0
FREE = ["drag=none", "grid=none", "floes.count=0", "domain.x0=-1e6", "domain.x1=1e6", "domain.y0=-1e6",
        "domain.y1=1e6", "fracture=default", "fracture.every=1", "fracture.min_area=0",
        "fracture.criterion={_target_: my_criteria.Always}"]


def comb(x0=0.0, y0=0.0, teeth=4, width=8000.0, depth=6000.0):
    """A concave comb-shaped floe (m)."""
    pts = [(x0, y0), (x0 + width, y0)]
    step = width / (2 * teeth)
    for k in range(2 * teeth, 0, -1):
        top = y0 + (depth if k % 2 else depth / 3)
        pts += [(x0 + k * step, top), (x0 + (k - 1) * step, top)]
    return shapely.Polygon(pts)


def test_voronoi_pieces_tile_concave_floes():
    floes = np.array([comb(), comb(20000, -5000, teeth=7), shapely.Polygon(square(5e4, 5e4, 3000))], dtype=object)
    rng = np.random.default_rng(5)
    pieces, parent = voronoi_pieces(floes, 5, rng)
    assert np.all(shapely.is_valid(pieces)) and np.all(shapely.get_num_interior_rings(pieces) == 0)
    for k, floe in enumerate(floes):
        mine = pieces[parent == k]
        assert len(mine) >= 5  # a clipped cell of a concave floe can fall apart into more
        assert abs(shapely.area(mine).sum() - floe.area) <= 1e-12 * floe.area
        union = shapely.union_all(mine)
        assert union.symmetric_difference(floe).area <= 1e-9 * floe.area
        overlap = sum(shapely.area(shapely.intersection(a, mine[j + 1:])).sum() for j, a in enumerate(mine))
        assert overlap <= 1e-9 * floe.area


def test_voronoi_pieces_equal_the_geos_voronoi_diagram_clipped():
    """The half-plane clipping kernel gives GEOS's pieces (Voronoi diagram of the same seeds,
    intersected with the floe): same count per floe, each piece within 1e-6 m² (symmetric
    difference) of one GEOS piece; combs (cut lines crossing more than twice) go to GEOS."""
    from floesim.plugins.toolkit.voronoi_split import _geos_pieces, seed_points

    rng = np.random.default_rng(11)
    floes = [shapely.Polygon(square(1e4 * k, 0.0, 3000.0 + 100 * k)).buffer(0) for k in range(20)]
    floes += [shapely.Polygon(np.column_stack((5e4 + 4e3 * np.cos(t), 5e4 + 3e3 * np.sin(t))))
              for t in [np.sort(rng.uniform(0, 2 * np.pi, 12)) for _ in range(20)]]
    floes += [comb(1e5, 0.0), comb(2e5, 0.0, teeth=6)]
    floes = np.array([shapely.affinity.rotate(f, 17.0 * k) for k, f in enumerate(floes)], dtype=object)
    for pieces in (2, 3, 5):
        pieces_new, parent_new = voronoi_pieces(floes, pieces, np.random.default_rng(pieces))
        sx, sy = seed_points(floes, pieces, np.random.default_rng(pieces))
        pieces_geos, parent_geos = _geos_pieces(floes, sx, sy)
        assert np.array_equal(np.bincount(parent_new), np.bincount(parent_geos))
        assert np.bincount(parent_new)[-2:].min() > pieces  # the combs fell apart (GEOS path)
        for k in range(len(floes)):
            mine, ref = pieces_new[parent_new == k], pieces_geos[parent_geos == k]
            sym = shapely.area(shapely.symmetric_difference(mine[:, None], ref[None, :])).min(axis=1)
            assert sym.max() <= 1e-6


def _free_flight(extra=(), integrator="ab2"):
    cfg = floesim.compose([*FREE, f"integrator={integrator}", "run.substeps=1", *extra])
    state = floesim.FloeState(RHO)
    state.add([comb(3000.0, -2000.0)], 1.7, u=0.21, v=-0.13, omega=3e-4, alpha=0.7)
    return floesim.Simulation(cfg, state=state, output=False)


def test_fracture_pieces_inherit_the_verlet_velocity_offset():
    """Every piece keeps its parent's velocity offset (FieldSpec copy on split), so the offset put
    back after the processes is the one the next step takes off."""
    sim = _free_flight(integrator="verlet")
    s = sim.state
    s.fields["verlet_velocity_offset"][:] = [1e-3, -2e-3, 3e-6]
    fracture = next(p for p in sim.plugins if p.key == "fracture")
    fracture.floesim_process(state=s, clock=sim.clock)
    assert s.n >= 3
    assert np.array_equal(s.fields["verlet_velocity_offset"], np.tile([1e-3, -2e-3, 3e-6], (s.n, 1)))


def test_free_flight_fracture_conserves_mass_momentum_angular_momentum_energy():
    sim = _free_flight()
    s = sim.state
    before = (s.total_mass(), *s.momentum(), s.angular_momentum(), s.angular_momentum(-4e4, 7e4), s.kinetic_energy())
    area0 = s.area.sum()
    sim.step()
    assert s.n >= 3 and np.all(s.id > 0)
    after = (s.total_mass(), *s.momentum(), s.angular_momentum(), s.angular_momentum(-4e4, 7e4), s.kinetic_energy())
    for b, a, name in zip(before, after, ["mass", "px", "py", "L", "L about another point", "KE"]):
        assert abs(a - b) <= 1e-12 * abs(b), name
    assert abs(s.area.sum() - area0) <= 1e-12 * area0
    # Every piece moves with the rigid parent: same spin, rigid-body velocity at its centroid.
    assert np.all(s.omega == 3e-4)
    # AB2's velocity offset is inherited (no force: zero); the centroid velocity history is not
    # (a piece's centroid velocity is not its parent's): the first position update is forward Euler.
    assert np.all(s.fields["ab2_velocity_offset"] == 0.0)
    assert np.isnan(s.fields["ab2_previous_velocity"]).all()
    assert np.array_equal(s.lineage.parents_of(int(s.id[0])), [0])
    assert set(s.lineage.process) == {"fracture"}


def test_parent_velocity_for_every_piece_would_fail():
    """The peers' rule (every piece gets the parent's centroid velocity) loses the orbital
    angular momentum of the pieces about the parent centroid: the check above catches it."""
    sim = _free_flight()
    s = sim.state
    L0 = s.angular_momentum()
    sim.step()
    peers = np.sum(s.inertia * s.omega) + np.sum(s.mass * (s.x * -0.13 - s.y * 0.21))
    assert abs(peers - L0) > 1e-3 * abs(L0)


def test_children_wait_before_refracture():
    sim = _free_flight()
    sim.step()
    n1 = sim.state.n
    sim.step()  # children wait one call
    assert sim.state.n == n1
    sim.step()
    assert sim.state.n > n1
    eager = _free_flight(["fracture.child_wait=0"])
    eager.step()
    n1 = eager.state.n
    eager.step()
    assert eager.state.n > n1


def test_small_floes_do_not_fracture():
    sim = _free_flight(["fracture.min_area=5e7"])  # comb area 3.2e7 m²
    sim.step()
    assert sim.state.n == 1 and sim.state.id[0] == 0


def _stress_state(h):
    s = floesim.FloeState(RHO)
    s.add([square(3000.0 * k, 0, 1000) for k in range(len(h))], h)
    return s


def test_hibler_envelope_closed_form():
    t = np.linspace(0.05, np.pi - 0.05, 9)
    h = np.linspace(0.5, 3.0, t.size)
    state = _stress_state(h)
    crit = Hibler(P_star=1e5, C=20.0, e=2.0, concentration=0.9, thickness="own")
    P = 1e5 * h * np.exp(-20 * 0.1)
    for scale, fails in ((1 - 1e-9, False), (1 + 1e-9, True)):
        mean = -P / 2 + scale * (P / 2) * np.cos(t)
        shear = scale * P / 4 * np.sin(t)
        assert np.all(crit.failed(state, mean + shear, mean - shear) == fails)
    # Unstressed floes sit on the ellipse (no tensile strength) and do not fail; isotropic tension fails.
    assert not crit.failed(state, np.zeros(t.size), np.zeros(t.size)).any()
    assert crit.failed(state, np.full(t.size, 1.0), np.full(t.size, 1.0)).all()


def test_hibler_strength_from_the_mean_thickness():
    """``thickness: mean`` (the default, as both reference codes): one ``P = P* h̄ e^{-C(1-c)}``
    for every floe, h̄ the plain mean of the floes' thicknesses (not area-weighted): floes of
    0.5, 1 and 3 m (areas 1, 4, 9 km²) get P* · 1.5 m; the ellipse's isotropic-compression vertex
    −P fails just beyond it for every floe, thin or thick."""
    state = floesim.FloeState(RHO)
    state.add([square(0, 0, 1000), square(5000, 0, 2000), square(12000, 0, 3000)], np.array([0.5, 1.0, 3.0]))
    crit = Hibler(concentration=0.95)
    assert crit.P_star == 2.25e5 and crit.C == 20.0 and crit.thickness == "mean"
    want = 2.25e5 * 1.5 * np.exp(-20 * 0.05)
    assert np.allclose(crit.strength(state), want, rtol=1e-15)
    for scale, fails in ((1 - 1e-9, False), (1 + 1e-9, True)):
        s = np.full(3, -scale * want)
        assert np.all(crit.failed(state, s, s) == fails)
    own = Hibler(concentration=0.95, thickness="own")
    assert np.allclose(own.strength(state), 2.25e5 * np.array([0.5, 1.0, 3.0]) * np.exp(-1.0), rtol=1e-15)
    with pytest.raises(ConfigError, match="thickness: must be one of"):
        Hibler(thickness="area")


def test_hibler_concentration_is_ice_over_ocean_area(tmp_path):
    """``concentration: null``: the ice concentration at each call is the floes' area over the
    ocean (domain minus land): a 20 × 20 km box with a 4 × 30 km island reaching out of it
    (4.8e7 m² of it inside) and one 1 km² floe: c = 1e6 / (4e8 - 4.8e7), P = P* h e^{-C (1 - c)}.
    ``concentration: 1`` is the paper's P = P* h."""
    from floesim.model.floe_field import write_geojson

    island = shapely.Polygon([(2000, -2000), (6000, -2000), (6000, 28000), (2000, 28000)])
    write_geojson(tmp_path / "coast.geojson", [island], h=1.0)
    over = ["floes.count=0", "fracture=default", "domain.x0=-10000", "domain.x1=10000", "domain.y0=-10000",
            "domain.y1=10000", f"coast.source={tmp_path / 'coast.geojson'}"]
    strengths = {}
    for c in ("null", "1.0"):
        cfg = floesim.compose([*over, f"fracture.concentration={c}"])
        state = floesim.FloeState(cfg.ice.density)
        state.add([square(-5000, 0, 1000)], 2.0)
        sim = floesim.Simulation(cfg, state=state, output=False)
        strengths[c] = next(p for p in sim.plugins if p.key == "fracture").criterion.strength(sim.state)[0]
    conc = 1e6 / (4e8 - 4000 * 12000)
    assert strengths["null"] == pytest.approx(2.25e5 * 2.0 * np.exp(-20 * (1 - conc)), rel=1e-12)
    assert strengths["1.0"] == pytest.approx(2.25e5 * 2.0, rel=1e-15)


def test_mohr_coulomb_cone_is_the_peers_triangle():
    """The default closed cone equals the triangle MATLAB SubZero and Subzero.jl build from (q,
    sigma_c, Sig11 = -3.375e4): vertices -(S1, S2), -(S11, S22), -(S22, S11) with S1 = (1/q + 1)
    sigma_c / (1/q - q), S2 = q S1 + sigma_c, S22 = q S11 + sigma_c; 20 000 random principal-stress
    points (sigma1 >= sigma2) classified by shapely agree with ``failed`` except within 1e-6 Pa of a side."""
    q, sc, s11 = 5.2, 2.5e5, -3.375e4
    crit = MohrCoulomb()
    s1 = (1 / q + 1) * sc / (1 / q - q)
    s2 = q * s1 + sc
    s22 = q * s11 + sc
    triangle = shapely.Polygon([(-s1, -s2), (-s11, -s22), (-s22, -s11)])
    assert crit.cap_pressure == pytest.approx(((1 + q) * s11 + sc) / 2, rel=1e-15)
    rng = np.random.default_rng(7)
    a, b = rng.uniform(-3e5, 1e5, (2, 20000))
    sigma1, sigma2 = np.maximum(a, b), np.minimum(a, b)
    points = shapely.points(sigma1, sigma2)
    outside = ~shapely.covers(triangle, points)
    near = shapely.distance(triangle.exterior, points) < 1e-6
    got = crit.failed(_stress_state(np.ones(sigma1.size)), sigma1, sigma2)
    assert np.array_equal(got[~near], outside[~near])
    assert outside.mean() > 0.5 and (~outside).sum() > 500  # both sides sampled
    # Isotropic compression beyond 20.4 kPa fails (the cap); the open cone never fails it.
    p = np.array([-2.0e4, -2.1e4])
    assert list(crit.failed(_stress_state([1.0, 1.0]), p, p)) == [False, True]
    assert not MohrCoulomb(q, sc, None).failed(_stress_state([1.0]), np.array([-1e7]), np.array([-1e7])).any()
    # Weak ice (sigma_c 5e4): still a cap at 20 375 Pa, uniaxial compressive strength min(sigma_c, 2 p_cap).
    weak = MohrCoulomb(q, 5e4)
    assert list(weak.failed(_stress_state([1.0, 1.0]), np.zeros(2), np.array([-4.07e4, -4.08e4]))) == [False, True]
    with pytest.raises(floesim.ConfigError, match="cap_pressure"):
        MohrCoulomb(q, sc, -1.0)


def test_mohr_coulomb_envelope_closed_form():
    q, sc = 5.2, 2.5e5
    crit = MohrCoulomb(q, sc, cap_pressure=None)
    sigma1 = np.array([sc / (q - 1), 4e4, 0.0, -1e5, -1e6])
    sigma2 = q * sigma1 - sc  # on the envelope, sigma2 <= sigma1
    assert np.all(sigma2 <= sigma1 + 1e-6)
    state = _stress_state(np.ones(sigma1.size))
    assert not crit.failed(state, sigma1, sigma2 + 1e-3).any()
    assert crit.failed(state, sigma1, sigma2 - 1e-3).all()
    # Uniaxial compressive strength sigma_c, uniaxial tensile strength sigma_c / q.
    assert crit.failed(_stress_state([1.0]), np.array([0.0]), np.array([-sc * 1.000001])).all()
    assert not crit.failed(_stress_state([1.0]), np.array([sc / q * 0.999999]), np.array([0.0])).any()


def test_principal_stresses():
    rng = np.random.default_rng(2)
    a = rng.normal(size=(20, 2, 2)) * 1e5
    a = a + a.transpose(0, 2, 1)
    s1, s2 = principal_stresses(a)
    ev = np.linalg.eigvalsh(a)
    assert np.allclose(s1, ev[:, 1], rtol=1e-12, atol=1e-6) and np.allclose(s2, ev[:, 0], rtol=1e-12, atol=1e-6)


def test_criterion_selection_from_config():
    base = ["fracture=default"]
    cfg = floesim.compose([*base, "fracture.criterion=mohr_coulomb", "fracture.q=4.0"])
    sim = floesim.Simulation(cfg, output=False)
    crit = next(p for p in sim.plugins if p.key == "fracture").criterion
    assert isinstance(crit, MohrCoulomb) and crit.q == 4.0 and crit.sigma_c == 2.5e5
    cfg = floesim.compose([*base, "fracture.criterion={_target_: my_criteria.MaxShear, tau: 2e5}"])
    crit = next(p for p in floesim.Simulation(cfg, output=False).plugins if p.key == "fracture").criterion
    assert type(crit).__name__ == "MaxShear" and crit.tau == 2e5
    assert isinstance(crit, floesim.plugins.fracture.FractureCriterion)
    with pytest.raises(ConfigError, match="fracture.criterion: unknown criterion 'tresca'"):
        floesim.Simulation(floesim.compose([*base, "fracture.criterion=tresca"]), output=False)
    with pytest.raises(ConfigError, match="not a floesim.plugins.fracture.FractureCriterion"):
        build_criterion({"_target_": "collections.OrderedDict"}, None)
    with pytest.raises(ConfigError, match="fracture.stress: accumulated stress needs the stress_history"):
        floesim.Simulation(floesim.compose([*base, "stress_history=none"]), output=False)


def test_user_criterion_fractures_sheared_floes():
    """The README's MaxShear criterion, from a module outside the package, through the plugin."""
    cfg = floesim.compose([*FREE[:-1], "fracture.criterion={_target_: my_criteria.MaxShear, tau: 1e5}",
                           "fracture.stress=instantaneous"])
    state = floesim.FloeState(RHO)
    state.add([square(0, 0, 4000), square(10000, 0, 4000)], 1.0)
    sim = floesim.Simulation(cfg, state=state, output=False)
    frac = next(p for p in sim.plugins if p.key == "fracture")
    state.fields["stress"][0] = [[1.5e5, 0], [0, -1.5e5]]  # shear 1.5e5 > tau
    state.fields["stress"][1] = [[0.5e5, 0], [0, -0.5e5]]
    frac.floesim_process(state=state, clock=sim.clock)
    assert frac.count == 1 and 1 in state.id and 0 not in state.id
    # Children copy the parent's stress (FieldSpec on_split="copy").
    assert np.allclose(state.fields["stress"][state.id > 1], [[1.5e5, 0], [0, -1.5e5]])
    assert frac.floesim_summary(state=state, clock=sim.clock)["fracture_count"][0] == 1


@pytest.mark.slow
def test_compression_scene_fractures_and_floe_count_rises(tmp_path):
    """The shipped compression scene (Mohr-Coulomb every 100 steps, min_area 4 km²) from the config."""
    import json

    cfg = floesim.compose(["scene=compression", "run.steps=3700", f"output.path={tmp_path / 'c.zarr'}"])
    sim = floesim.Simulation(cfg)
    sim.run(progress=False)
    tree = floesim.open_output(tmp_path / "c.zarr")
    s = tree["summary"].to_dataset()
    assert int(s.floe_count[-1]) > 200 and float(s.fracture_count[-1]) >= 1
    budget = (s.total_mass + s.dissolved_mass + s.exported_mass).values
    assert np.all(np.abs(budget - budget[0]) <= 1e-12 * budget[0])
    per_call = json.loads(tree.attrs["fracture_per_call"])
    assert sum(n for _, n in per_call) == float(s.fracture_count[-1])
    newest = int(floesim.floes_at(tree, -1).floe_id.max())
    assert floesim.ancestors(tree, newest)  # a fracture piece knows its parent


def _pressed_floe(extra=()):
    """A 10 km square floe (fails: ``Always``) pressed 40 m into a smaller neighbour (below
    ``min_area``: it does not fail) and 30 m into the north wall, moving and spinning."""
    cfg = floesim.compose([*FREE, "collision=default", "integrator=ab2", "run.substeps=1",
                           "fracture.min_area=5e7", "domain.y1=4970.0", "domain.north.type=wall", "domain.south.type=wall", *extra])
    state = floesim.FloeState(RHO)
    state.add([square(0.0, 0.0, 10000.0), square(8160.0, 0.0, 6400.0)], [1.5, 2.0],
              u=[0.3, -0.1], v=[0.05, 0.0], omega=[2e-5, 0.0])
    return floesim.Simulation(cfg, state=state, output=False)


def _overlap_with_others(s, rows, wall_y):
    """Overlap area (m²) of floes ``rows`` with every other floe and with the wall y > wall_y (shapely)."""
    polys = [shapely.Polygon(s.polygon(r)) for r in range(s.n)]
    wall = shapely.box(-1e6, wall_y, 1e6, 2e6)
    return sum(polys[r].intersection(polys[k]).area for r in rows for k in range(s.n) if k not in rows) + \
        sum(polys[r].intersection(wall).area for r in rows)


def test_fracture_pieces_are_born_without_the_parents_overlap():
    """A failed floe yields: its pieces do not inherit its overlaps, whose stiffer, lighter
    contacts would release more energy than the parent's (contact energy K A²/2c, K ∝ 1/sqrt(area)).

    Mass and momentum stay exact through the cut and the split; the centre of mass moves to the
    cut shape's centroid (shapely), the spin keeps the angular momentum about it (capped at the spin
    energy where the inertia fell: tests/mechanics.py), kinetic energy does not rise."""
    sim = _pressed_floe()
    s = sim.state
    frac = next(p for p in sim.plugins if p.key == "fracture")
    before = _overlap_with_others(s, [0], 4970.0)
    assert before == pytest.approx(40.0 * 6400.0 + 30.0 * 10000.0, rel=1e-9)  # neighbour strip + wall strip
    budget = (s.total_mass(), *s.momentum(), s.angular_momentum(), s.angular_momentum(-4e4, 7e4))
    energy, spin, m, U = s.kinetic_energy(), s.inertia[0] * s.omega[0], s.mass[0], (s.u[0], s.v[0])
    cut = shapely.Polygon(square(0.0, 0.0, 10000.0)) - shapely.box(4960, -3200, 5000, 3200) - \
        shapely.box(-5000, 4970, 5000, 5000)
    area_cut, cx, cy, polar_cut = polygon_moments(cut)
    frac.floesim_process(state=s, clock=sim.clock)
    pieces = np.flatnonzero(s.id >= 2)
    assert pieces.size >= 3 and frac.count == 1 and frac.unrelieved == 0
    assert _overlap_with_others(s, pieces, 4970.0) <= 1e-9 * before
    assert frac.overlap_relieved == pytest.approx(before, rel=1e-9)
    # The pieces tile the cut floe (no overlap among them); the thickness took up the cut area.
    polys = [shapely.Polygon(s.polygon(r)) for r in pieces]
    assert sum(a.intersection(b).area for k, a in enumerate(polys) for b in polys[k + 1:]) <= 1e-6
    assert np.allclose(s.h[pieces], 1.5 * 1e8 / (1e8 - before), rtol=1e-12)
    after = (s.total_mass(), *s.momentum(), s.angular_momentum(), s.angular_momentum(-4e4, 7e4))
    for b, a, name in zip(budget[:3], after[:3], ["mass", "px", "py"]):
        assert abs(a - b) <= 1e-12 * abs(b), name
    assert np.allclose(centre_of_mass(s, pieces), [cx, cy], rtol=0, atol=1e-9 * 1e4)
    assert np.isclose(frac.relief_com_shift, np.hypot(cx, cy), rtol=1e-9) and frac.relief_com_shift_max > 0
    inertia = m * polar_cut / area_cut  # (ρ h' J' with h' = m / (ρ A'))
    kept = spin * min(1.0, np.sqrt(inertia / (1.5 * RHO * 1e4 ** 4 / 6)))  # (I of the 10 km square)
    orbital = m * (cx * U[1] - cy * U[0])
    for k in (3, 4):
        assert np.isclose(after[k] - budget[k], orbital + kept - spin, rtol=1e-9), k
    assert np.isclose(frac.relief_spin_removed, abs(spin - kept), rtol=1e-9)
    assert s.kinetic_energy() <= energy * (1 + 1e-12)


def test_overlap_relief_of_a_drifting_floe_adds_no_spin():
    """The pressed floe drifting at (0.3, 0.05) m/s without spin: cutting its overlaps moves its
    centre of mass ~20 m off the drift line, which must not spin it up (on main the spin took up
    m (c − c') × U: the floe gained energy from the frame's velocity); kinetic energy is
    unchanged (1e-12) and every piece moves with the drift."""
    sim = _pressed_floe()
    s = sim.state
    s.omega[:] = 0.0
    frac = next(p for p in sim.plugins if p.key == "fracture")
    energy = s.kinetic_energy()
    frac.floesim_process(state=s, clock=sim.clock)
    pieces = np.flatnonzero(s.id >= 2)
    assert pieces.size >= 3 and np.all(s.omega[pieces] == 0.0)
    assert np.allclose(s.u[pieces], 0.3, rtol=1e-14) and np.allclose(s.v[pieces], 0.05, rtol=1e-14)
    assert abs(s.kinetic_energy() / energy - 1) < 1e-12
    assert 10.0 < frac.relief_com_shift < 40.0
    summary = frac.floesim_summary(state=s, clock=sim.clock)
    assert summary["fracture_relief_com_shift_max"][0] == frac.relief_com_shift


def test_fracture_without_collision_cuts_nothing():
    """No contact forces, no contact energy: the pieces tile the parent as it is."""
    sim = _pressed_floe(["collision=none"])
    s = sim.state
    area0 = s.area[0]
    frac = next(p for p in sim.plugins if p.key == "fracture")
    frac.floesim_process(state=s, clock=sim.clock)
    assert frac.overlap_relieved == 0.0
    assert s.area[s.id >= 2].sum() == pytest.approx(area0, rel=1e-12)


def test_neighbour_overlap_sees_periodic_images():
    """A floe 40 m through the east side overlaps the image of a floe at the west side by
    40 m x 6 km; the overlap and the cut are the same seen from either floe."""
    from floesim.plugins.toolkit import neighbour_overlap
    from floesim.plugins.toolkit.voronoi_split import row_polygons

    cfg = floesim.compose(["drag=none", "floes.count=0", "domain.x0=0", "domain.x1=1e5", "domain.y0=0",
                           "domain.y1=1e5", "domain.east.type=periodic", "domain.west.type=periodic"])
    state = floesim.FloeState(RHO)
    state.add([square(95040.0, 5e4, 10000.0), square(3000.0, 5e4, 6000.0)], 1.0)
    sim = floesim.Simulation(cfg, state=state, output=False)
    collision = next(p for p in sim.plugins if p.key == "collision")
    s = sim.state
    for row in (0, 1):
        polys = row_polygons(s, [row])
        assert neighbour_overlap.overlap_areas(collision.contacts, s, [row], polys)[0] == pytest.approx(2.4e5, rel=1e-9)
        cut = neighbour_overlap.clip_to_neighbours(collision.contacts, s, [row], polys)
        assert shapely.area(cut[0]) == pytest.approx(s.area[row] - 2.4e5, rel=1e-12)
