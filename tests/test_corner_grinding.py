"""Corner grinding: the corner rule, exact conservation, a square pressed into a wall corner."""

import numpy as np
import shapely

import floesim
from floesim.plugins.corner_grinding import CornerGrinding, break_probability

RHO = 920.0


class Certain:
    """A stand-in random generator: every draw is 0, so every chance > 0 happens."""

    def random(self, n):
        return np.zeros(n)


def diamond(x, y, r):
    return np.array([[x, y - r], [x + r, y], [x, y + r], [x - r, y]])


def _plugin(leg_fraction=0.2):
    return CornerGrinding(CornerGrinding.Params(leg_fraction=leg_fraction), key="corner_grinding")


def test_corner_breaks_as_the_rule_says_and_conserves():
    state = floesim.FloeState(RHO)
    state.add([diamond(1000.0, 2000.0, 1000.0)], 1.5, u=0.1, v=-0.2, omega=3e-4, alpha=0.0)
    parent = shapely.Polygon(state.polygon(0))
    before = (state.total_mass(), *state.momentum(), state.angular_momentum(), state.kinetic_energy())
    ids = _plugin().grind(state, [0], np.array([0]), np.array([-200.0]), np.array([2000.0]), Certain(), 30.0)
    assert ids.size == 1 and state.n == 2
    edge = np.sqrt(2) * 1000.0
    leg = edge / 5
    assert np.diff(state.offsets).tolist() == [5, 3]
    assert np.isclose(state.area[1], 0.5 * leg**2, rtol=1e-12)  # right-angled corner: L² / 2
    assert np.isclose(state.area[0], parent.area - 0.5 * leg**2, rtol=1e-12)
    tri = shapely.Polygon(state.polygon(1))
    assert tri.symmetric_difference(shapely.Polygon([(0, 2000), (leg / np.sqrt(2), 2000 - leg / np.sqrt(2)),
                                                     (leg / np.sqrt(2), 2000 + leg / np.sqrt(2))])).area < 1e-6
    assert shapely.union_all([tri, shapely.Polygon(state.polygon(0))]).symmetric_difference(parent).area < 1e-6
    after = (state.total_mass(), *state.momentum(), state.angular_momentum(), state.kinetic_energy())
    for b, a in zip(before, after):
        assert abs(a - b) <= 1e-12 * abs(b)
    assert state.lineage.parents_of(int(ids[0])) == [0] and state.lineage.process == ["corner_grinding"]


def test_far_contacts_and_reflex_corners_do_not_break():
    state = floesim.FloeState(RHO)
    chevron = np.array([[0, 0], [4000, 0], [4000, 4000], [2000, 800], [0, 4000]], float)  # reflex at (2000, 800)
    state.add([chevron], 1.0)
    plug = _plugin()
    # Contacts at every corner: the four convex corners break, the reflex one stays a vertex.
    ids = plug.grind(state, [0], np.zeros(5, dtype=int), chevron[:, 0], chevron[:, 1], Certain())
    assert ids.size == 4 and np.diff(state.offsets)[0] == 9
    assert np.min(np.hypot(*(state.polygon(0) - [2000, 800]).T)) < 1e-9
    # The west corner of a diamond (l = edge = 1414 m): a contact 0.99 l away breaks it, 1.01 l does not.
    state = floesim.FloeState(RHO)
    state.add([diamond(1000.0, 2000.0, 1000.0)], 1.0)
    l = np.sqrt(2) * 1000.0
    assert plug.grind(state, [0], np.array([0]), np.array([-1.01 * l]), np.array([2000.0]), Certain()).size == 0
    assert plug.grind(state, [0], np.array([0]), np.array([-0.99 * l]), np.array([2000.0]), Certain()).size == 1


def test_break_frequency_matches_one_minus_alpha_over_a_norm():
    n = 4000
    state = floesim.FloeState(RHO)
    state.add([diamond(3000.0 * k, 0.0, 1000.0) for k in range(n)], 1.0)
    x_tip = 3000.0 * np.arange(n) + 1000.0
    ids = _plugin().grind(state, np.arange(n), np.arange(n), x_tip + 10, np.zeros(n), np.random.default_rng(3))
    p = break_probability(90.0, 4)
    assert np.isclose(p, 1 - 90 / 315)
    assert abs(ids.size / n - p) < 4 * np.sqrt(p * (1 - p) / n)


def test_square_pressed_into_wall_corner(tmp_path):
    """A square driven by wind into the south-west corner grinds; the mass budget closes."""
    cfg = floesim.compose(["floes.count=0", "domain.x0=0", "domain.x1=20000", "domain.y0=0", "domain.y1=20000",
                           "domain.east.type=wall", "domain.west.type=wall", "domain.north.type=wall",
                           "domain.south.type=wall", "atmos=uniform", "atmos.u=-15", "atmos.v=-15",
                           "ocean=uniform", "ocean.u=0", "ocean.v=0",
                           "corner_grinding=default", "corner_grinding.every=5", "small_floes=default",
                           "small_floes.min_area=1e4", "small_floes.advect=none", "run.dt=5", "collision.E=1e5"])
    state = floesim.FloeState(RHO)
    state.add([diamond(1500.0, 1500.0, 1400.0)], 0.5, alpha=0.3)
    sim = floesim.Simulation(cfg, state=state, output=False)
    grind = next(p for p in sim.plugins if p.key == "corner_grinding")
    small = next(p for p in sim.plugins if p.key == "small_floes")
    m0 = state.total_mass()
    for _ in range(3000):
        sim.step()
        assert abs(state.total_mass() + small.total() - m0) <= 1e-12 * m0
        if grind.count >= 2:
            break
    assert grind.count >= 1 and grind.examined >= 1
    assert np.diff(state.offsets)[state.id == 0][0] == 4 + grind.count  # each broken corner adds a vertex
    assert small.count + state.n - 1 == grind.count  # every fragment is a floe or dissolved ice
