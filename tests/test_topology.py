"""State machinery for topology changes: field inheritance, in-place reshape, lineage, caches."""

import copy

import numpy as np
import pytest
import shapely

import floesim
from conftest import square
from mechanics import floe_energy
from floesim.errors import FloeError
from floesim.model.state import FieldSpec

RHO = 920.0


def _state_with_fields():
    s = floesim.FloeState(RHO)
    s.declare(FieldSpec("tensor", "Pa", "a tensor", shape=(2, 2)))  # defaults copy / mass_mean
    s.declare(FieldSpec("restart", "1", "solver state", on_split="fill", on_merge="fill", fill=-1.0))
    s.declare(FieldSpec("heat", "J", "extensive", on_split="share", on_merge="sum"))
    s.declare(FieldSpec("age", "s", "oldest", on_merge="max"))
    s.declare(FieldSpec("count", "1", "integer", dtype="int64"))
    s.add([square(0, 0, 1000), square(5000, 0, 2000)], [1.0, 2.0])
    s.fields["tensor"][:] = [[[1, 2], [2, 3]], [[10, 20], [20, 30]]]
    s.fields["restart"][:] = [5.0, 6.0]
    s.fields["heat"][:] = [100.0, 400.0]
    s.fields["age"][:] = [7.0, 3.0]
    s.fields["count"][:] = [1, 10]
    return s


def test_split_and_merge_rules():
    s = _state_with_fields()
    m0, m1 = s.mass.copy()
    # Two children of floe 0 (quarter and three quarters of it), one merge of 0 and 1.
    kids = s.add([np.array([[-500, -500], [0, -500], [0, 0], [-500, 0]]),
                  np.array([[0, -500], [500, -500], [500, 500], [-500, 500], [-500, 0], [0, 0]]),
                  square(0, 5000, 500)], [1.0, 1.0, 1.5], parents=[[0], [0], [0, 1]], time=60.0,
                 process="test")
    f = s.fields
    r = s.row_of(kids)
    assert np.array_equal(f["tensor"][r[0]], [[1, 2], [2, 3]]) and np.array_equal(f["tensor"][r[1]], f["tensor"][0])
    assert np.allclose(f["tensor"][r[2]], (m0 * f["tensor"][0] + m1 * f["tensor"][1]) / (m0 + m1), rtol=1e-14)
    assert np.all(f["restart"][r] == -1.0)
    # share: children of one parent carry its extensive value in proportion to mass, summing to it.
    assert np.isclose(f["heat"][r[0]], 25.0, rtol=1e-14) and np.isclose(f["heat"][r[1]], 75.0, rtol=1e-14)
    assert f["heat"][r[2]] == 500.0
    assert f["age"][r[2]] == 7.0 and f["age"][r[0]] == 7.0
    assert f["count"][r[2]] == round((m0 * 1 + m1 * 10) / (m0 + m1))
    assert s.lineage.parents_of(int(kids[2])) == [0, 1] and s.lineage.process[-1] == "test"


def test_add_checks_parents():
    s = _state_with_fields()
    with pytest.raises(KeyError, match="not alive"):
        s.add([square(0, 0, 10)], 1.0, parents=[[99]])
    with pytest.raises(FloeError, match="one list of parent ids per new floe"):
        s.add([square(0, 0, 10)], 1.0, parents=[[0], [1]])
    with pytest.raises(FloeError, match="on_split must be one of"):
        FieldSpec("x_", "1", "bad", on_split="average")


def _random_state(seed=1, n=6):
    rng = np.random.default_rng(seed)
    s = floesim.FloeState(RHO)
    polys = [shapely.Polygon(rng.normal(size=(12, 2)) * 800 + rng.uniform(-1e4, 1e4, 2)).convex_hull for _ in range(n)]
    s.add(polys, rng.uniform(0.5, 2.0, n), u=rng.normal(size=n) * 0.2, v=rng.normal(size=n) * 0.2,
          omega=rng.normal(size=n) * 1e-4, alpha=rng.uniform(-3, 3, n))
    return s, rng


def test_reshape_conserve_keeps_momentum_and_recomputes_geometry():
    s, rng = _random_state()
    p0, L0 = s.momentum(), s.angular_momentum(123.0, -77.0)
    mass0 = s.total_mass()
    keys0 = s.shape_key.copy()
    rows = np.array([4, 1])
    polys = [shapely.Polygon(s.polygon(r)).buffer(-50.0, join_style="mitre").simplify(30.0) for r in rows]
    new_h = s.mass[rows] / (RHO * np.array([p.area for p in polys]))  # thickness fix: mass unchanged
    untouched = [s.polygon(r) for r in (0, 2, 3, 5)]
    s.reshape(rows, polys, h=new_h, motion="conserve")
    assert abs(s.total_mass() - mass0) / mass0 < 1e-13
    p1, L1 = s.momentum(), s.angular_momentum(123.0, -77.0)
    assert np.allclose(p1, p0, rtol=1e-12, atol=1e-12 * np.abs(p0).max())
    assert abs(L1 - L0) < 1e-12 * (abs(L0) + np.abs(s.inertia * s.omega).sum())
    for k, r in enumerate(rows):
        poly = polys[k]
        assert np.isclose(s.area[r], poly.area, rtol=1e-12)
        assert np.allclose([s.x[r], s.y[r]], [poly.centroid.x, poly.centroid.y], rtol=1e-12)
        ref = floesim.FloeState(RHO)
        ref.add([poly], new_h[k])
        assert np.isclose(s.inertia[r], ref.inertia[0], rtol=1e-12) and np.isclose(s.rmax[r], ref.rmax[0])
        assert shapely.Polygon(s.polygon(r)).symmetric_difference(poly).area < 1e-6 * poly.area
    for k, r in enumerate((0, 2, 3, 5)):
        assert np.allclose(s.polygon(r), untouched[k])
    changed = s.shape_key != keys0
    assert changed.tolist() == [False, True, False, False, True, False]


def test_reshape_rigid_with_cut_piece_conserves_momentum_exactly():
    """Cut a piece off a spinning floe: remainder 'rigid', piece added with the rigid velocity."""
    s = floesim.FloeState(RHO)
    s.add([square(3000, -2000, 2000)], 1.3, u=0.3, v=-0.1, omega=2e-4, alpha=0.4)
    p0, L0, E0 = s.momentum(), s.angular_momentum(), s.kinetic_energy()
    parent = shapely.Polygon(s.polygon(0))
    knife = shapely.Polygon([(3200, -4000), (6000, -4000), (6000, 0), (3700, 0)])
    piece, rest = parent.intersection(knife), parent.difference(knife)
    X, Y, U, V, W = s.x[0], s.y[0], s.u[0], s.v[0], s.omega[0]
    c = piece.centroid
    s.add([piece], 1.3, u=U - W * (c.y - Y), v=V + W * (c.x - X), omega=W, alpha=s.alpha[0], parents=[[0]])
    s.reshape([0], [rest], motion="rigid")
    assert np.isclose(s.area.sum(), parent.area, rtol=1e-12)
    p1, L1, E1 = s.momentum(), s.angular_momentum(), s.kinetic_energy()
    assert np.allclose(p1, p0, rtol=1e-12)
    assert abs(L1 - L0) / abs(L0) < 1e-12
    assert abs(E1 - E0) / E0 < 1e-12  # rigid pieces of a rigid body: kinetic energy too


def test_reshape_inelastic_keeps_momentum_and_spin_and_never_adds_energy():
    """motion="inelastic" (shape fixes): momentum exact for a kept mass; spin angular momentum
    about the centroid kept where the inertia grows, the spin energy kept where it falls
    (I'ω' = Iω min(1, sqrt(I'/I))); no spin from the centroid's move, so a floe drifting
    without spin stays without spin (the "conserve" rule spins it up from the frame's velocity).
    Checked on floes shrunk (inertia falls) and grown (inertia rises) by a buffer, mass kept."""
    for grow in (-60.0, 60.0):
        s, _ = _random_state(5)
        s.omega[3] = 0.0  # (drifting only)
        rows = np.array([1, 3, 4])
        polys = [shapely.Polygon(s.polygon(r)).buffer(grow, join_style="mitre") for r in rows]
        # Off-centre: cut a slice off one side as well, so the centroid moves.
        polys = [p.difference(shapely.box(p.bounds[2] - 300, p.bounds[1], p.bounds[2], p.bounds[3])) for p in polys]
        new_h = s.mass[rows] / (RHO * np.array([p.area for p in polys]))
        m, U, V, I, W = (s.mass[rows].copy(), s.u[rows].copy(), s.v[rows].copy(), s.inertia[rows].copy(),
                         s.omega[rows].copy())
        x0, y0, energy = s.x[rows].copy(), s.y[rows].copy(), floe_energy(s, rows)
        s.reshape(rows, polys, h=new_h, motion="inelastic")
        assert np.all(np.hypot(s.x[rows] - x0, s.y[rows] - y0) > 10.0)
        assert np.allclose(s.mass[rows] * s.u[rows], m * U, rtol=1e-13) and np.allclose(s.v[rows], V, rtol=1e-13)
        ratio = s.inertia[rows] / I
        assert np.all(ratio < 1) if grow < 0 else np.all(ratio > 1)
        assert np.allclose(s.inertia[rows] * s.omega[rows], I * W * np.minimum(1.0, np.sqrt(ratio)), rtol=1e-12)
        assert s.omega[3] == 0.0
        assert np.all(floe_energy(s, rows) <= energy * (1 + 1e-13))


def test_reshape_thickness_only_hold():
    s, _ = _random_state(3)
    u0, w0, keys0, J = s.u.copy(), s.omega.copy(), s.shape_key.copy(), s.inertia / s.mass
    s.reshape([2], h=[3.0], motion="hold")
    assert s.h[2] == 3.0 and np.isclose(s.mass[2], RHO * 3.0 * s.area[2], rtol=1e-15)
    assert np.allclose(s.inertia / s.mass, J, rtol=1e-13)
    assert np.array_equal(s.u, u0) and np.array_equal(s.omega, w0) and np.array_equal(s.shape_key, keys0)
    with pytest.raises(FloeError, match="floe id 2: thickness"):
        s.reshape([2], h=[0.0])


def test_set_thickness_is_reshape_of_every_floe_with_hold():
    """The thermodynamics fast path gives reshape's very numbers (mass, inertia), keeps the motion
    and the shape keys, and refuses a non-positive thickness naming the floe."""
    s, _ = _random_state(5)
    t = copy.deepcopy(s)
    h = np.linspace(0.5, 2.5, s.n)
    s.set_thickness(h)
    t.reshape(np.arange(t.n), h=h, motion="hold")
    for name in ("h", "mass", "inertia", "u", "v", "omega", "shape_key", "area", "x", "y"):
        assert np.array_equal(getattr(s, name), getattr(t, name)), name
    assert s.topology_version == t.topology_version
    bad = h.copy()
    bad[3] = -1.0
    with pytest.raises(FloeError, match=f"floe id {int(s.id[3])}: thickness"):
        s.set_thickness(bad)
    with pytest.raises(FloeError, match=f"expected {s.n} thicknesses"):
        s.set_thickness(h[:2])


def test_lineage_output_and_ancestors(tmp_path):
    from floesim.io.output import OutputWriter

    s = floesim.FloeState(RHO)
    a, b = s.add([square(0, 0, 1000), square(3000, 0, 1000)], 1.0)
    clock = floesim.Clock(dt=10.0)
    w = OutputWriter(tmp_path / "o.zarr", buffer=2)
    w.record(s, clock)
    c, d = s.add([square(0, 0, 500), square(300, 0, 400)], 1.0, parents=[[a], [a]], time=10.0, process="fracture")
    clock.tick()
    w.record(s, clock)
    e, = s.add([square(0, 5000, 900)], 1.0, parents=[[c, b]], time=20.0, process="welding")
    f, = s.add([square(0, 9000, 300)], 1.0, parents=[[e]], time=20.0, process="corner_grinding")
    clock.tick()
    w.record(s, clock)
    w.close()
    tree = floesim.open_output(tmp_path / "o.zarr")
    lin = tree["lineage"].to_dataset()
    assert lin.sizes["link"] == 5
    assert lin.process.values.tolist() == ["fracture", "fracture", "welding", "welding", "corner_grinding"]
    assert lin.child.values.tolist() == [c, d, e, e, f] and lin.time.values.tolist() == [10, 10, 20, 20, 20]
    assert floesim.ancestors(tree, f) == [e, c, b, a]
    assert floesim.ancestors(tree, d) == [a] and floesim.ancestors(tree, a) == []


@pytest.mark.parametrize("quadrature", ["gauss", "monte_carlo"])
def test_drag_points_rebuilt_only_for_changed_floes(quadrature):
    cfg = floesim.compose(["floes.count=0", "atmos=none", f"drag.quadrature={quadrature}", "collision=none",
                           "stress_history=none", "grid=none"])
    s = floesim.FloeState(RHO)
    s.add([square(4000.0 * k, 0, 1000 + 100 * k) for k in range(5)], 1.0)
    sim = floesim.Simulation(cfg, state=s, output=False)
    drag = next(p for p in sim.plugins if p.key == "drag")
    sim.step()
    assert drag.points_built == 5
    before = drag._q
    q_of = lambda q, r: tuple(a[q[3][r]:q[3][r + 1]] for a in q[:3])
    old = {int(s.id[r]): q_of(before, r) for r in range(5)}
    s.remove([1])
    s.reshape([2], [shapely.Polygon(s.polygon(2)).buffer(-100.0, join_style="mitre")], motion="conserve")
    s.add([square(0, 9000, 700)], 1.0)
    sim.step()
    assert drag.points_built == 7  # one reshaped, one new
    q = drag._q
    for r in (0, 1, 3):
        assert all(np.array_equal(x, y) for x, y in zip(q_of(q, r), old[int(s.id[r])]))
    for r in range(s.n):
        assert np.isclose(q_of(q, r)[2].sum(), s.area[r], rtol=1e-12)
    if quadrature == "gauss":
        from floesim.plugins.drag.quadrature import gauss_points

        full = gauss_points(s.vx, s.vy, s.offsets, drag.params.points)
        assert all(np.allclose(a, b, rtol=0, atol=1e-9) for a, b in zip(q, full))
