"""Z-order sorting of the floe rows (run.sort_every): the order, the reorder, and runs that do not
depend on it beyond round-off."""

import numpy as np
import pytest

import floesim
from floesim.errors import ConfigError, FloeError
from floesim.geometry.spatial_order import morton_order
from floesim.model.domain import Domain
from floesim.model.floe_field import voronoi_floes


def naive_morton_key(ix, iy, bits=4):
    """Interleave the bits one at a time (x in the even bits): the reference the vectorised key must match."""
    key = 0
    for b in range(bits):
        key |= ((ix >> b) & 1) << (2 * b)
        key |= ((iy >> b) & 1) << (2 * b + 1)
    return key


def test_morton_order_is_the_z_curve_of_a_lattice():
    rng = np.random.default_rng(0)
    ix, iy = np.meshgrid(np.arange(16), np.arange(16))
    ix, iy = ix.ravel(), iy.ravel()
    perm = rng.permutation(ix.size)
    ix, iy = ix[perm], iy[perm]
    order = morton_order(250.0 * ix - 1e4, 250.0 * iy + 3e3)  # any offset and scale: the lattice's own box
    expected = np.argsort([naive_morton_key(a, b) for a, b in zip(ix, iy)])
    np.testing.assert_array_equal(order, expected)
    # The Z pattern itself: the first four rows are the 2 × 2 block at the origin, x first.
    assert [(ix[k], iy[k]) for k in order[:4]] == [(0, 0), (1, 0), (0, 1), (1, 1)]


def test_morton_order_keeps_neighbours_near_in_memory():
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, 1e5, 4000), rng.uniform(0, 1e5, 4000)
    order = morton_order(x, y)
    assert np.array_equal(np.sort(order), np.arange(4000))
    # consecutive rows: random order puts them ~5e4 m apart, Z-order a few cell widths
    before = np.median(np.hypot(np.diff(x), np.diff(y)))
    after = np.median(np.hypot(np.diff(x[order]), np.diff(y[order])))
    assert after < 0.05 * before


def test_morton_order_degenerate_inputs():
    np.testing.assert_array_equal(morton_order(np.zeros(0), np.zeros(0)), [])
    np.testing.assert_array_equal(morton_order(np.ones(3), np.ones(3)), [0, 1, 2])  # ties keep their order


def small_state():
    state = floesim.FloeState(920.0)
    rng = np.random.default_rng(2)
    polys = []
    for k in range(6):
        c = rng.uniform(-1e4, 1e4, 2)
        n = 4 + k  # different vertex counts, so the vertex slices must move with their floe
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        polys.append(c + np.column_stack((500 * np.cos(t), 300 * np.sin(t))))
    state.add(polys, np.linspace(0.5, 2.0, 6), u=np.arange(6.0), omega=1e-4 * np.arange(6.0))
    return state


def test_reorder_moves_every_field_with_its_floe():
    state = small_state()
    state.declare(floesim.FieldSpec("tensor", "Pa", "a plugin field", shape=(2, 2)))
    state.fields["tensor"][:] = np.arange(6)[:, None, None] * np.ones((2, 2))
    before = {int(i): (state.polygon(r), state.u[r], state.h[r], state.inertia[r], state.shape_key[r],
                       state.fields["tensor"][r].copy()) for r, i in enumerate(state.id)}
    version = state.topology_version
    order = np.array([3, 0, 5, 1, 4, 2])
    state.reorder(order)
    assert state.topology_version == version + 1
    np.testing.assert_array_equal(state.id, order)  # ids were 0..5 in creation order
    for r, i in enumerate(state.id):
        poly, u, h, inertia, key, tensor = before[int(i)]
        np.testing.assert_array_equal(state.polygon(r), poly)
        assert (state.u[r], state.h[r], state.inertia[r], state.shape_key[r]) == (u, h, inertia, key)
        np.testing.assert_array_equal(state.fields["tensor"][r], tensor)


@pytest.mark.parametrize("order", [[0, 1, 2, 3, 4], [0, 0, 1, 2, 3, 4], [0, 1, 2, 3, 4, 6]])
def test_reorder_rejects_what_is_not_a_permutation(order):
    state = small_state()
    with pytest.raises(FloeError, match="reorder"):
        state.reorder(order)


def packed_sim(sort_every, n=700, steps=0, friction="spring"):
    """A periodic box of slightly overlapping Voronoi floes in random row order, pushed by gyres and wind."""
    side = float(np.sqrt(n / 0.9 * 4e6))
    cfg = floesim.compose([
        "floes.count=0", "domain.x0=0", f"domain.x1={side}", "domain.y0=0", f"domain.y1={side}",
        "domain.north.type=periodic", "domain.south.type=periodic", "domain.east.type=periodic",
        "domain.west.type=periodic", "ocean=gyres", "atmos=westerly", "run.dt=2", "grid=none",
        f"collision.friction={friction}", f"run.sort_every={sort_every}", "run.sort_min_floes=0",
    ])
    domain = Domain.from_config(floesim.engine.config.check_core(cfg).domain)
    rng = np.random.default_rng(4)
    cells = voronoi_floes(int(round(n / 0.9)), 1.0, domain, rng, relax=2)
    polys = [(cells[k] - cells[k].mean(axis=0)) * 1.005 + cells[k].mean(axis=0)
             for k in rng.permutation(len(cells))[:n]]
    state = floesim.FloeState(920.0)
    state.add(polys, 1.0)
    return floesim.Simulation(cfg, state=state, output=False)


def by_id(state, name):
    return state[name][np.argsort(state.id)]


def test_sorted_run_matches_unsorted_run_to_round_off():
    """Sorting every 7 steps (mid-contact, with spring-friction history carried by contact key)
    changes only the order of the force sums: every floe's motion agrees to round-off."""
    sims = {every: packed_sim(every) for every in (0, 7)}
    for sim in sims.values():
        sim.run(30, progress=False)
    plain, sorted_ = sims[0].state, sims[7].state
    assert not np.array_equal(plain.id, sorted_.id)  # the rows did move
    assert sims[7].plugins[[p.key for p in sims[7].plugins].index("collision")].contacts.regions.n_regions > 500
    # Round-off grows through the contacts to ~3e-12 of each field's largest value over 30 steps;
    # a field left behind by the reorder (or a lost friction history) would be off at order one.
    for name in ("x", "y", "alpha", "u", "v", "omega"):
        a, b = by_id(plain, name), by_id(sorted_, name)
        assert np.abs(a - b).max() <= 1e-9 * np.abs(a).max(), name
    # the sort itself conserves what it moves
    np.testing.assert_allclose(sorted_.momentum(), plain.momentum(), rtol=1e-9)
    assert sorted_.total_mass() == pytest.approx(plain.total_mass(), rel=1e-15)


def test_sort_waits_for_large_scenes_and_its_interval():
    sim = packed_sim(5)
    sim.core.run.sort_min_floes = 10_000
    ids = sim.state.id.copy()
    sim.run(6, progress=False)  # sorts due at the start of steps 1 and 6, but the scene is too small
    np.testing.assert_array_equal(sim.state.id, ids)
    sim.core.run.sort_min_floes = 0
    for _ in range(4):
        sim.step()  # steps 7 ... 10 start at iterations 6 ... 9: none due
    np.testing.assert_array_equal(sim.state.id, ids)
    x, y = sim.state.x.copy(), sim.state.y.copy()
    sim.step()  # step 11 starts at iteration 10: sorted by the centroids of that moment
    np.testing.assert_array_equal(sim.state.id, ids[morton_order(x, y)])


def test_bad_sort_settings_name_the_key():
    for key in ("run.sort_every=-1", "run.sort_min_floes=-5"):
        with pytest.raises(ConfigError, match=key.split("=")[0]):
            floesim.engine.config.check_core(floesim.compose(["floes.count=0", key]))
