"""Ridging and rafting: the loser's area drops by the overlap (vs shapely), the winner's thickness
rises by the moved volume; mass, momentum and angular momentum exact; the winner rule of eq. 12."""

import numpy as np
import pytest
import shapely

import floesim
from conftest import square

QUIET = ["floes.count=0", "drag=none", "collision=none", "stress_history=none", "ridging=default", "ridging.P_ridge=1.0",
         "ridging.every=1"]


def ridging_sim(floes, overrides=(), h=1.0, **kw):
    cfg = floesim.compose([*QUIET, *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add(floes, h, **kw)
    sim = floesim.Simulation(cfg, state=state, output=False)
    return sim, next(p for p in sim.plugins if p.key == "ridging")


def budgets(state):
    return np.array([state.total_mass(), *state.momentum(), state.angular_momentum(),
                     state.angular_momentum(-4e3, 9e3)])


def assert_conserved(before, after):
    scale = np.array([before[0], *[np.hypot(*before[1:3])] * 2, *[np.abs(before[3:]).max()] * 2])
    assert np.all(np.abs(after - before) <= 1e-12 * scale), (after - before) / scale


def test_rafting_moves_the_overlap_onto_the_winner():
    a = square(0, 0, 1000)
    b = np.array([[300, -200], [1500, -100], [1400, 900], [400, 600]], dtype=float)
    sim, ridge = ridging_sim([a, b], ["ridging.P_raft=1.0"], h=[0.1, 0.2], u=[0.2, -0.1], v=[0.05, 0.3],
                             omega=[1e-3, -4e-4])
    s = sim.state
    overlap = shapely.intersection(shapely.Polygon(a), shapely.Polygon(b)).area
    area0, h0, before = s.area.copy(), s.h.copy(), budgets(s)
    ridge.floesim_process(state=s, clock=sim.clock)
    assert s.n == 2 and ridge.events == 1
    loser = int(np.argmin(s.area - area0))
    winner = 1 - loser
    assert abs((area0[loser] - s.area[loser]) / overlap - 1) < 1e-9
    assert np.isclose(s.h[winner], h0[winner] + h0[loser] * overlap / area0[winner], rtol=1e-9)
    assert s.h[loser] == h0[loser] and s.area[winner] == area0[winner]
    assert shapely.intersection(*s.polygons()).area < 1e-6
    assert_conserved(before, budgets(s))
    assert np.isclose(ridge.moved_mass, 920 * h0[loser] * overlap, rtol=1e-9)


def test_thin_floe_loses_to_thick_and_a_split_loser_becomes_two_floes():
    bar = np.array([[-3000, -200], [3000, -200], [3000, 200], [-3000, 200]], dtype=float)
    plate = square(0, 0, 1000)  # crosses the bar's middle: the bar splits in two
    sim, ridge = ridging_sim([bar, plate], h=[0.2, 0.6], u=[0.0, 0.1], omega=[2e-4, 0.0])
    s = sim.state
    before = budgets(s)
    ridge.floesim_process(state=s, clock=sim.clock)
    assert s.n == 3
    rows = s.row_of([0, 1])
    assert np.isclose(s.area[rows[1]], 1e6) and np.isclose(s.h[rows[1]], 0.6 + 0.2 * 1000 * 400 / 1e6, rtol=1e-12)
    assert np.allclose(np.sort(s.area[[rows[0], 2]]), [2500 * 400] * 2, rtol=1e-9)
    assert s.lineage.parents_of(2) == [0]
    assert_conserved(before, budgets(s))


def test_a_loser_inside_the_winner_moves_all_its_mass():
    sim, ridge = ridging_sim([square(0, 0, 2000), square(100, 0, 500)], h=[1.0, 0.5], u=[0.0, 0.3], omega=[0, 1e-3])
    before = budgets(sim.state)
    ridge.floesim_process(state=sim.state, clock=sim.clock)
    assert sim.state.n == 1 and np.isclose(sim.state.h[0], 1.0 + 0.5 * 0.25e6 / 4e6, rtol=1e-12)
    assert_conserved(before, budgets(sim.state))


def test_a_winner_inside_the_loser_is_refused_not_holed():
    """A thick floe wholly inside a thin one: loser - winner would have a hole (floes carry
    none; the winter scene stopped on it at step 22 020).  No event, nothing moves, counted."""
    sim, ridge = ridging_sim([square(0, 0, 2000), square(100, 0, 500)], h=[0.2, 0.6], u=[0.0, 0.3])
    s = sim.state
    area0, h0, before = s.area.copy(), s.h.copy(), budgets(s)
    ridge.floesim_process(state=s, clock=sim.clock)
    assert s.n == 2 and ridge.events == 0 and ridge.refused_holes == 1
    assert np.array_equal(s.area, area0) and np.array_equal(s.h, h0)
    assert np.array_equal(budgets(s), before)
    assert ridge.floesim_summary(state=s, clock=sim.clock)["ridging_refused_holes"][0] == 1.0


def test_parts_below_min_area_go_onto_the_winner():
    bar = np.array([[-3000, -200], [600, -200], [600, 200], [-3000, 200]], dtype=float)
    sim, ridge = ridging_sim([bar, square(0, 0, 1000)], ["ridging.min_area=1e5"], h=[0.2, 0.6], v=[0.1, 0.0],
                             omega=[3e-4, 0.0])
    before = budgets(sim.state)
    ridge.floesim_process(state=sim.state, clock=sim.clock)
    s = sim.state
    assert s.n == 2  # the 100 m x 400 m tip east of the plate went with the overlap
    plate = s.row_of(1)[0]
    assert np.isclose(s.h[plate], 0.6 + 0.2 * (1000 + 100) * 400 / 1e6, rtol=1e-9)
    assert np.isclose(s.area[s.row_of(0)[0]], 2500 * 400, rtol=1e-9)
    assert_conserved(before, budgets(s))


def test_winner_probability_follows_eq12():
    """200 separate pairs of thick floes, h_i = 0.5, h_j = 1.5: j wins with probability 1/(1 + 1/3)."""
    floes, h = [], []
    for k in range(200):
        x = -45_000 + (k % 20) * 4500
        y = -45_000 + (k // 20) * 9000
        floes += [square(x, y, 1000), square(x + 900, y, 1000)]
        h += [0.5, 1.5]
    sim, ridge = ridging_sim(floes, h=h)
    ridge.floesim_process(state=sim.state, clock=sim.clock)
    j_won = np.mean(sim.state.h[1::2] > 1.5)
    assert ridge.events == 200 and abs(j_won - 0.75) < 3 * np.sqrt(0.75 * 0.25 / 200)


def test_thickness_distribution_of_a_compressed_packed_box_widens():
    """Walls close 1 % of the box: ridging turns the lost area into thickness, unevenly
    (the delta distribution of h spreads), with the ice volume (mass) conserved."""
    cfg = floesim.compose(["scene=compression", "fracture=none", "floes.count=80", "floes.h=0.5", "ridging=default",
                           "ridging.every=5",
                           "ridging.P_ridge=1.0", "ridging.min_area=1e6", "domain.north.velocity=0.5",
                           "domain.south.velocity=0.5"])
    sim = floesim.Simulation(cfg, output=False)
    ridge = next(p for p in sim.plugins if p.key == "ridging")
    m0, std0 = sim.state.total_mass(), sim.state.h.std()
    sim.run(400, progress=False)
    assert std0 == 0 and ridge.events > 20
    h = sim.state.h
    assert h.std() > 1e-3 and h.max() > 0.505 and h.min() >= 0.5
    assert h.std() > 0.2 * (np.average(h, weights=sim.state.area) - 0.5)
    assert abs(sim.state.total_mass() - m0) <= 1e-12 * m0
