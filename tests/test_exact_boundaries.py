"""Domain sides against closed forms: periodic wrap on a non-square domain, moving walls, open-side export.

Floes drift force-free (no drag, no contact), so after ``n`` steps a centroid
is exactly ``x0 + n u Δt`` before the sides act on it.
"""

import numpy as np
import pytest

import floesim
from conftest import square

DT = 10.0
FREE = ["floes.count=0", "drag=none", "ocean=none", "atmos=none", "integrator=ab2", "run.substeps=1", f"run.dt={DT}"]


def free_sim(overrides, floes, u, v, h=1.0):
    cfg = floesim.compose([*FREE, *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add(floes, h, u=u, v=v)
    return floesim.Simulation(cfg, state=state, output=False)


def boundaries_of(sim):
    return next(p for p in sim.plugins if p.key == "boundaries")


def test_periodic_wrap_on_a_domain_wider_than_high():
    """x wraps with the width (30 km), y with the height (10 km)."""
    sides = [f"domain.{s}.type=periodic" for s in ("north", "south", "east", "west")]
    box = ["domain.x0=0", "domain.x1=30000", "domain.y0=0", "domain.y1=10000"]
    x0, y0, u, v = [29_000.0, 2_000.0], [9_500.0, 500.0], [1.5, -2.0], [0.8, -1.1]
    sim = free_sim([*box, *sides], [square(x0[0], y0[0], 400.0), square(x0[1], y0[1], 300.0)], u, v)
    p0 = sim.state.momentum()
    steps = 120
    sim.run(steps, progress=False)
    s = sim.state
    for k in range(2):
        free_x = x0[k] + steps * u[k] * DT
        free_y = y0[k] + steps * v[k] * DT
        assert s.x[k] == pytest.approx(np.mod(free_x, 30_000.0), rel=1e-12, abs=1e-6)
        assert s.y[k] == pytest.approx(np.mod(free_y, 10_000.0), rel=1e-12, abs=1e-6)
    assert np.allclose(s.momentum(), p0, rtol=1e-14)


def test_moving_walls_move_inward_at_their_speeds():
    speeds = {"north": 0.3, "south": 0.2, "east": 0.1, "west": 0.4}
    sides = [f"domain.{s}.type=moving" for s in speeds] + [f"domain.{s}.velocity={w}" for s, w in speeds.items()]
    box = ["domain.x0=-20000", "domain.x1=20000", "domain.y0=-10000", "domain.y1=10000"]
    sim = free_sim([*box, *sides], [square(0.0, 0.0, 1000.0)], 0.0, 0.0)
    steps = 50
    sim.run(steps, progress=False)
    d, t = sim.domain, steps * DT
    assert d.y1 == pytest.approx(10_000 - speeds["north"] * t, rel=1e-12)
    assert d.y0 == pytest.approx(-10_000 + speeds["south"] * t, rel=1e-12)
    assert d.x1 == pytest.approx(20_000 - speeds["east"] * t, rel=1e-12)
    assert d.x0 == pytest.approx(-20_000 + speeds["west"] * t, rel=1e-12)


def test_open_sides_remove_a_floe_once_its_bounding_circle_is_past_and_book_its_mass_per_side():
    sides = [f"domain.{s}.type=open" for s in ("north", "south", "east", "west")]
    box = ["domain.x0=-5000", "domain.x1=5000", "domain.y0=-3000", "domain.y1=3000"]
    # One floe towards each side, at different speeds and sizes.
    floes = [square(4_000.0, 0.0, 600.0), square(-4_200.0, 1_000.0, 400.0), square(0.0, 2_500.0, 500.0),
             square(1_000.0, -2_600.0, 300.0)]
    u, v = [1.0, -0.7, 0.0, 0.0], [0.0, 0.0, 0.9, -0.5]
    h = [1.0, 1.5, 0.8, 2.0]
    sim = free_sim([*box, *sides], floes, u, v, h=h)
    mass = dict(zip(("east", "west", "north", "south"), sim.state.mass.copy()))
    rmax = sim.state.rmax.copy()
    # Step at which each centroid's bounding circle is wholly beyond its side (first n with the gap > 0).
    beyond = [(5_000 + rmax[0] - 4_000) / (1.0 * DT), (5_000 + rmax[1] - 4_200) / (0.7 * DT),
              (3_000 + rmax[2] - 2_500) / (0.9 * DT), (3_000 + rmax[3] - 2_600) / (0.5 * DT)]
    leave = [int(np.floor(b)) + 1 for b in beyond]
    ids = sim.state.id.copy()
    for step in range(1, max(leave) + 1):
        sim.step()
        alive = set(sim.state.id.tolist())
        for k, when in enumerate(leave):
            assert (ids[k] in alive) == (step < when), (k, step, when)
    tally = boundaries_of(sim).exported_by_side
    for side, m in mass.items():
        assert tally[side] == pytest.approx(m, rel=1e-15), side
    assert sim.state.exported_mass == pytest.approx(sum(mass.values()), rel=1e-15)
