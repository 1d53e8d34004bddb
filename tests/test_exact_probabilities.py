"""Event probabilities pinned to 0.5 %: welding, ridging's winner and event choice, corner examination.

A statistical test needs ~10⁵ draws to see a 1 % change of a probability.
Here each process gets a stub random stream whose uniform draws are all 0.5
(permutations the identity), and the scene is built so that the closed-form
probability lies 0.5 % above or 0.5 % below 0.5: the event happens exactly
when the formula says ``P > 0.5``, so scaling the probability by 1.01 (or
0.99), or swapping its terms, flips the outcome of one of the two cases.
"""

import numpy as np
import pytest

import floesim
from conftest import square

DRAW = 0.5
ABOVE, BELOW = DRAW * 1.005, DRAW * 0.995


class FixedDraws:
    """A stand-in for ``numpy.random.Generator``: every uniform draw is ``value``, permutations are identities."""

    def __init__(self, value=DRAW):
        self.value = value

    def random(self, size=None):
        return self.value if size is None else np.full(size, self.value)

    def permutation(self, n):
        return np.arange(n)


def sim_with(process, floes, h, overrides):
    cfg = floesim.compose(["floes.count=0", "drag=none", "collision=none", "stress_history=none", "ocean=none",
                           *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add(floes, h)
    sim = floesim.Simulation(cfg, state=state, output=False)
    plugin = next(p for p in sim.plugins if p.key == process)
    plugin.rng = FixedDraws()
    return sim, plugin


# -------------------------------------------------------------------- welding
@pytest.mark.parametrize("chance", [ABOVE, BELOW])
def test_welding_probability_is_p_heat_times_overlap_over_the_smaller_area(chance):
    """P = P_heat δA / min(A_i, A_j): a 1 km and a 600 m square overlapping in a strip 600 m long."""
    p_heat = 150.0
    small = 600.0
    depth = chance * small * small / (p_heat * small)  # δA = 600 m × depth
    big = square(0.0, 0.0, 1000.0)
    other = square(500.0 + small / 2 - depth, 0.0, small)
    sim, weld = sim_with("welding", [big, other], 1.0,
                         ["welding=default", "welding.every=1", "welding.when=always", f"welding.P_heat={p_heat}"])
    overlap = sim.state.polygons()[0].intersection(sim.state.polygons()[1]).area
    assert p_heat * overlap / sim.state.area.min() == pytest.approx(chance, rel=1e-9)
    weld.floesim_process(state=sim.state, clock=sim.clock)
    assert (sim.state.n == 1) == (chance > DRAW)


# -------------------------------------------------------------------- ridging
RIDGING = ["ridging=default", "ridging.every=1", "ridging.P_ridge=0.6", "ridging.P_raft=0.4", "ridging.h_c=0.25"]


def pair_floes():
    # Floe j (row 1) overlaps floe i (row 0) in a 20 m strip: one event, i the lower row.
    return [square(0.0, 0.0, 1000.0), square(980.0, 0.0, 1000.0)]


@pytest.mark.parametrize("p_j", [ABOVE, BELOW])
def test_ridging_winner_probability_is_one_over_one_plus_hi_over_hj(p_j):
    """Both floes thicker than h_c: mass moves i → j with probability 1 / (1 + h_i/h_j)."""
    h_i = 1.0
    h_j = h_i * p_j / (1 - p_j)  # 1 / (1 + h_i/h_j) = p_j
    assert 1 / (1 + h_i / h_j) == pytest.approx(p_j, rel=1e-12)
    sim, ridge = sim_with("ridging", pair_floes(), [h_i, h_j], RIDGING)
    area0 = sim.state.area.copy()
    ridge.floesim_process(state=sim.state, clock=sim.clock)
    assert ridge.events == 1
    j_won = p_j > DRAW
    loser = 0 if j_won else 1
    assert sim.state.area[loser] < area0[loser] and sim.state.area[1 - loser] == area0[1 - loser]
    assert sim.state.h[1 - loser] > [h_i, h_j][1 - loser]


@pytest.mark.parametrize("h, event, loser", [
    ((1.0, 0.2), True, 1),  # one floe thicker than h_c: P_ridge = 0.6 > draw; the thin floe loses
    ((0.2, 1.0), True, 0),
    ((0.2, 0.24), False, None),  # both at most h_c: P_raft = 0.4 < draw, no event
    ((1.0, 2.0), True, 0),  # both thick: P_ridge; j wins with 1/(1 + 1/2) = 2/3 > draw
])
def test_ridging_or_rafting_probability_and_thin_floe_loses(h, event, loser):
    sim, ridge = sim_with("ridging", pair_floes(), list(h), RIDGING)
    area0 = sim.state.area.copy()
    ridge.floesim_process(state=sim.state, clock=sim.clock)
    assert ridge.events == int(event)
    if event:
        assert sim.state.area[loser] < area0[loser] and sim.state.area[1 - loser] == area0[1 - loser]
    else:
        assert np.array_equal(sim.state.area, area0)


# ------------------------------------------------------------ corner grinding
@pytest.mark.parametrize("p_examine", [ABOVE, BELOW])
def test_corner_grinding_examines_a_floe_with_probability_scale_times_overlap_over_area(p_examine):
    """A 1 km square 10 m into the north-east corner of a walled box: Σ A_k / A = 0.02 (a 10 m × 1 km
    strip in each wall)."""
    side, press = 1000.0, 10.0
    c = 5000.0 + press - side / 2
    cfg = floesim.compose(["floes.count=0", "drag=none", "ocean=none", "corner_grinding=default",
                           "corner_grinding.every=1", "domain.x0=-5000", "domain.x1=5000", "domain.y0=-5000",
                           "domain.y1=5000", *(f"domain.{s}.type=wall" for s in ("north", "south", "east", "west"))])
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(c, c, side)], 1.5)
    sim = floesim.Simulation(cfg, state=state, output=False)
    grind = next(p for p in sim.plugins if p.key == "corner_grinding")
    sim.pm.hook.floesim_add_forces(state=sim.state, clock=sim.clock)
    ratio = grind._snapshot["area"].sum() / state.area[0]
    assert ratio == pytest.approx(2 * press * side / side ** 2, rel=1e-6)
    grind.params.examine_scale = p_examine / ratio
    grind.rng = FixedDraws()
    grind.floesim_process(state=sim.state, clock=sim.clock)
    # Examined: the corner in the wall corner (α = 90°, 1 − 90/315 = 0.71 > draw) breaks.
    assert grind.examined == int(p_examine > DRAW)
    assert (sim.state.n > 1) == (p_examine > DRAW)
