"""Merges across a periodic side conserve angular momentum in the frame where the two floes touch.

Floe j is seen from floe i through the periodic side as its image shifted by
the domain width: the angular momentum before the merge is that of i and of
j's image, about any fixed point; the merged floe (placed where the image is)
must carry it exactly.
"""

import numpy as np

import floesim
from conftest import square

PERIODIC = [f"domain.{s}.type=periodic" for s in ("north", "south", "east", "west")]
WIDTH = 100_000.0  # the default domain, -50 km to 50 km


def image_budget(s, shift_x):
    """Mass, momentum and angular momentum about two points of floe 0 and floe 1 moved by ``shift_x``."""
    x = s.x.copy()
    x[1] += shift_x
    out = [s.mass.sum(), s.mass @ s.u, s.mass @ s.v]
    for x0, y0 in ((0.0, 0.0), (3_000.0, -7_000.0)):
        out.append(np.sum(s.inertia * s.omega + s.mass * ((x - x0) * s.v - (s.y - y0) * s.u)))
    return np.array(out)


def merged_budget(s):
    out = [s.mass.sum(), s.mass @ s.u, s.mass @ s.v]
    for x0, y0 in ((0.0, 0.0), (3_000.0, -7_000.0)):
        out.append(np.sum(s.inertia * s.omega + s.mass * ((s.x - x0) * s.v - (s.y - y0) * s.u)))
    return np.array(out)


def assert_same(before, after):
    scale = np.array([before[0], *[np.hypot(*before[1:3])] * 2, *[np.abs(before[3:]).max()] * 2])
    assert np.all(np.abs(after - before) <= 1e-12 * scale), (after - before) / scale


def test_welding_across_a_periodic_side_conserves_angular_momentum():
    cfg = floesim.compose(["floes.count=0", "drag=none", "collision=none", "stress_history=none", "welding=default",
                           "welding.every=1", "welding.P_heat=1e9", "welding.when=always", *PERIODIC])
    state = floesim.FloeState(cfg.ice.density)
    # Overlap 600 m × 700 m through the east side; j moves north and spins, i moves east.
    state.add([square(49_700.0, 0.0, 1000.0), square(-49_900.0, 300.0, 1000.0)], [0.9, 1.6], u=[0.1, -0.05],
              v=[0.02, 0.3], omega=[-1e-4, 2e-4])
    sim = floesim.Simulation(cfg, state=state, output=False)
    weld = next(p for p in sim.plugins if p.key == "welding")
    before = image_budget(state, WIDTH)
    weld.floesim_process(state=state, clock=sim.clock)
    assert state.n == 1 and weld.welds == 1
    assert state.x[0] > 49_000  # the union sits where the image of j touches i
    assert_same(before, merged_budget(state))


def test_ridging_across_a_periodic_side_conserves_angular_momentum():
    cfg = floesim.compose(["floes.count=0", "drag=none", "collision=none", "stress_history=none", "ridging=default",
                           "ridging.every=1", "ridging.P_ridge=1.0", *PERIODIC])
    state = floesim.FloeState(cfg.ice.density)
    # j (2 m) thicker than h_c and i (0.2 m) thinner: i loses its overlap to j's image.
    state.add([square(49_700.0, 0.0, 1000.0), square(-49_900.0, 300.0, 1000.0)], [0.2, 2.0], u=[0.1, -0.05],
              v=[0.02, 0.3], omega=[-1e-4, 2e-4])
    sim = floesim.Simulation(cfg, state=state, output=False)
    ridge = next(p for p in sim.plugins if p.key == "ridging")
    before = image_budget(state, WIDTH)
    ridge.floesim_process(state=state, clock=sim.clock)
    assert ridge.events == 1 and state.n == 2
    assert_same(before, image_budget(state, WIDTH))
    assert state.h[1] > 2.0
