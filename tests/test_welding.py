"""Welding: union polygon vs shapely; mass, momentum and angular momentum exact; holes refused."""

import numpy as np
import pytest
import shapely

import floesim
from conftest import square
from floesim.errors import ConfigError

QUIET = ["integrator=ab2", "run.substeps=1", "floes.count=0", "drag=none", "collision=none", "stress_history=none", "welding=default",
         "welding.every=1", "welding.P_heat=1e9"]


def welding_sim(floes, overrides=(), h=1.0, **kw):
    cfg = floesim.compose([*QUIET, *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add(floes, h, **kw)
    sim = floesim.Simulation(cfg, state=state, output=False)
    return sim, next(p for p in sim.plugins if p.key == "welding")


def budgets(state):
    return np.array([state.total_mass(), *state.momentum(), state.angular_momentum(), state.angular_momentum(3e3, -7e3)])


def test_two_overlapping_spinning_floes_weld_conserving_everything():
    a = square(400, 200, 1000)
    b = np.array([[700, -300], [1900, -200], [1800, 900], [800, 700]], dtype=float)
    sim, weld = welding_sim([a, b], ["welding.when=always"], h=[0.8, 1.7], u=[0.2, -0.1], v=[0.05, 0.3],
                            omega=[1e-3, -4e-4])
    expected = shapely.union(shapely.Polygon(a), shapely.Polygon(b))
    before, energy = budgets(sim.state), sim.state.kinetic_energy()
    weld.floesim_process(state=sim.state, clock=sim.clock)
    s = sim.state
    assert s.n == 1 and weld.welds == 1
    assert abs(s.area[0] / expected.area - 1) < 1e-9
    assert shapely.symmetric_difference(s.polygons()[0], expected).area < 1e-9 * expected.area
    after = budgets(s)
    scale = np.array([before[0], *[np.hypot(*before[1:3])] * 2, *[np.abs(before[3:]).max()] * 2])
    assert np.all(np.abs(after - before) <= 1e-12 * scale)
    assert np.isclose(s.h[0], (0.8 * 1e6 + 1.7 * shapely.Polygon(b).area) / expected.area, rtol=1e-12)
    assert np.isclose(weld.kinetic_energy_change, s.kinetic_energy() - energy, rtol=1e-12)
    assert weld.kinetic_energy_change < 0
    assert sorted(s.lineage.parents_of(int(s.id[0]))) == [0, 1]


def test_welding_across_a_periodic_side_conserves_mass_and_momentum():
    per = [f"domain.{side}.type=periodic" for side in ("north", "south", "east", "west")]
    a, b = square(49_700, 0, 1000), square(-49_900, 300, 1000)  # overlap 600 m x 700 m through the east side
    sim, weld = welding_sim([a, b], ["welding.when=always", *per], u=[0.1, 0.0], omega=[0.0, 2e-4])
    m0, p0 = sim.state.total_mass(), np.array(sim.state.momentum())
    weld.floesim_process(state=sim.state, clock=sim.clock)
    assert sim.state.n == 1
    assert np.isclose(sim.state.area[0], 2e6 - 600 * 700, rtol=1e-9)
    assert abs(sim.state.total_mass() - m0) <= 1e-12 * m0
    assert np.allclose(sim.state.momentum(), p0, rtol=1e-12, atol=1e-12 * np.abs(p0).max())


def test_a_union_with_a_hole_is_refused():
    c1 = np.array([[0, 0], [3000, 0], [3000, 1000], [1000, 1000], [1000, 2000], [3000, 2000], [3000, 3000],
                   [0, 3000]], dtype=float)
    c2 = np.array([[2900, 0], [4000, 0], [4000, 3000], [2900, 3000], [2900, 2100], [3500, 2100], [3500, 900],
                   [2900, 900]], dtype=float)
    assert len(shapely.union(shapely.Polygon(c1), shapely.Polygon(c2)).interiors) == 1
    sim, weld = welding_sim([c1, c2], ["welding.when=always"])
    weld.floesim_process(state=sim.state, clock=sim.clock)
    assert sim.state.n == 2 and weld.refused_holes == 1 and weld.welds == 0


def test_welding_only_while_freezing_and_below_max_area():
    a, b = square(0, 0, 1000), square(900, 0, 1000)
    with pytest.raises(ConfigError, match="welding.when"):
        welding_sim([a, b])
    sim, weld = welding_sim([a, b], ["thermo=semtner", "thermo.T_air=0.0"])
    weld.floesim_process(state=sim.state, clock=sim.clock)
    assert sim.state.n == 2
    sim, weld = welding_sim([a, b], ["thermo=semtner", "thermo.T_air=-10.0"])
    weld.floesim_process(state=sim.state, clock=sim.clock)
    assert sim.state.n == 1
    sim, weld = welding_sim([a, b], ["welding.when=always", "welding.max_area=1.8e6"])
    weld.floesim_process(state=sim.state, clock=sim.clock)
    assert sim.state.n == 2


def test_welded_stress_and_ab2_velocity_offset_are_mass_weighted():
    a, b = square(0, 0, 1000), square(900, 0, 1000)
    cfg = [*QUIET, "welding.when=always", "collision=default", "stress_history=exponential"]
    sim = floesim.Simulation(floesim.compose(cfg), output=False, state=_two(a, b, [1.0, 3.0]))
    weld = next(p for p in sim.plugins if p.key == "welding")
    acc = sim.state.fields["stress_accumulated"]
    acc[0], acc[1] = np.eye(2) * 4.0, np.eye(2) * 8.0
    offset = sim.state.fields["ab2_velocity_offset"]
    offset[0], offset[1] = [1e-3, 0.0, 0.0], [5e-3, 0.0, 0.0]
    sim.state.fields["ab2_previous_velocity"][:] = 0.0
    weld.floesim_process(state=sim.state, clock=sim.clock)
    assert np.allclose(sim.state.fields["stress_accumulated"][0], np.eye(2) * (4 * 1 + 8 * 3) / 4, rtol=1e-12)
    # The offset put back after the processes is the parents' momentum-weighted one; the merged
    # floe's centroid velocity history restarts (its first position update is forward Euler).
    assert np.allclose(sim.state.fields["ab2_velocity_offset"][0], [(1e-3 * 1 + 5e-3 * 3) / 4, 0, 0], rtol=1e-12)
    assert np.isnan(sim.state.fields["ab2_previous_velocity"][0]).all()


def _two(a, b, h):
    state = floesim.FloeState(920.0)
    state.add([a, b], h)
    return state


def test_same_seed_same_welds():
    outcomes = []
    for seed in (1, 1):
        cfg = floesim.compose(["scene=compression", "floes.count=60", "welding=default", "welding.every=5",
                               "welding.when=always", "welding.P_heat=30", f"run.seed={seed}",
                               "domain.north.velocity=1.0", "domain.south.velocity=1.0"])
        sim = floesim.Simulation(cfg, output=False)
        m0 = sim.state.total_mass()
        sim.run(40, progress=False)
        outcomes.append((sim.state.n, sim.state.id.copy()))
        assert abs(sim.state.total_mass() - m0) <= 1e-12 * m0
    assert outcomes[0][0] < 60 and np.array_equal(outcomes[0][1], outcomes[1][1])
