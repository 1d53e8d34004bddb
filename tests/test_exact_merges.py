"""Merges across a periodic side see the partner where it touches: through the side, as its image
shifted by the domain width.  Welding and ridging are perfectly inelastic merges (docs/merges.md):
mass and momentum exact, and the merged spin from the angular momentum ``L*`` of the pair about
its centre of mass, both computed with the image; a merge that took the partner from its own
position (100 km away) would give a spin, and an energy, from a 100 km lever arm.
"""

import numpy as np

import floesim
from conftest import square
from mechanics import rigid_sums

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


def pair_sums(s, shift_x):
    """:func:`mechanics.rigid_sums` of floes 0 and 1, floe 1 moved by ``shift_x`` (its image)."""
    x = s.x.copy()
    x[1] += shift_x
    return rigid_sums(s.mass, x, s.y, s.u, s.v, s.inertia, s.omega)


def kinetic(s):
    return 0.5 * float(np.sum(s.mass * (s.u ** 2 + s.v ** 2) + s.inertia * s.omega ** 2))


def test_welding_across_a_periodic_side_uses_the_image():
    cfg = floesim.compose(["floes.count=0", "drag=none", "collision=none", "stress_history=none", "welding=default",
                           "welding.every=1", "welding.P_heat=1e9", "welding.when=always", *PERIODIC])
    state = floesim.FloeState(cfg.ice.density)
    # Overlap 600 m × 700 m through the east side; j moves north and spins, i moves east.
    state.add([square(49_700.0, 0.0, 1000.0), square(-49_900.0, 300.0, 1000.0)], [0.9, 1.6], u=[0.1, -0.05],
              v=[0.02, 0.3], omega=[-1e-4, 2e-4])
    sim = floesim.Simulation(cfg, state=state, output=False)
    weld = next(p for p in sim.plugins if p.key == "welding")
    pair = pair_sums(state, WIDTH)
    energy = kinetic(state)
    weld.floesim_process(state=state, clock=sim.clock)
    assert state.n == 1 and weld.welds == 1
    assert state.x[0] > 49_000  # the union sits where the image of j touches i
    assert abs(state.mass[0] - pair["M"]) <= 1e-12 * pair["M"]
    speed = np.hypot(pair["U"], pair["V"])
    assert abs(state.u[0] - pair["U"]) <= 1e-12 * speed and abs(state.v[0] - pair["V"]) <= 1e-12 * speed
    spin = pair["L"] * min(1.0, np.sqrt(state.inertia[0] / pair["I_rigid"]))
    assert abs(state.inertia[0] * state.omega[0] - spin) <= 1e-12 * abs(pair["L"])
    assert kinetic(state) <= energy * (1 + 1e-12)


def test_ridging_across_a_periodic_side_uses_the_image():
    cfg = floesim.compose(["floes.count=0", "drag=none", "collision=none", "stress_history=none", "ridging=default",
                           "ridging.every=1", "ridging.P_ridge=1.0", *PERIODIC])
    state = floesim.FloeState(cfg.ice.density)
    # j (2 m) thicker than h_c and i (0.2 m) thinner: i loses its overlap to j's image.
    state.add([square(49_700.0, 0.0, 1000.0), square(-49_900.0, 300.0, 1000.0)], [0.2, 2.0], u=[0.1, -0.05],
              v=[0.02, 0.3], omega=[-1e-4, 2e-4])
    sim = floesim.Simulation(cfg, state=state, output=False)
    ridge = next(p for p in sim.plugins if p.key == "ridging")
    before = pair_sums(state, WIDTH)
    energy = kinetic(state)
    ridge.floesim_process(state=state, clock=sim.clock)
    assert ridge.events == 1 and state.n == 2
    assert state.h[1] > 2.0
    after = pair_sums(state, WIDTH)
    assert abs(after["M"] - before["M"]) <= 1e-12 * before["M"]
    speed = np.hypot(before["U"], before["V"])
    assert abs(after["U"] - before["U"]) <= 1e-12 * speed and abs(after["V"] - before["V"]) <= 1e-12 * speed
    # The winner's spin comes from the angular momentum of itself and the moved ice about their
    # centre of mass, within the pair's (taking the ice from j's own position, 100 km away, gives
    # 30 times more, and energy from nothing).
    assert abs(state.inertia[1] * state.omega[1]) <= abs(before["L"])
    assert kinetic(state) <= energy * (1 + 1e-12)
