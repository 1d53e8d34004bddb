"""Welding and ridging read collision's contacts: the same pairs and areas as their own search,
floes wrapped by a periodic side keep their pairs, reshaped floes drop theirs."""

import numpy as np

import floesim
from floesim.plugins.toolkit.floe_contacts import (capture_contacts, contact_pairs, overlap_areas_now,
                                           overlapping_pairs)

PERIODIC = [f"domain.{s}.type=periodic" for s in ("north", "south", "east", "west")]


def _packed():
    cfg = floesim.compose(["floes.count=60", "floes.concentration=1.0", "floes.relax=2", *PERIODIC,
                           "welding=default", "welding.when=always", "ridging=default", "drag=none"])
    sim = floesim.Simulation(cfg, output=False)
    rng = np.random.default_rng(1)
    sim.state.u[:] = rng.normal(0, 0.5, sim.state.n)
    sim.state.v[:] = rng.normal(0, 0.5, sim.state.n)
    sim.run(5, progress=False)  # welding/ridging not due yet (every 25 / 10): the floes now overlap
    plugins = {p.key: p for p in sim.plugins}
    plugins["collision"].floesim_add_forces(state=sim.state, clock=sim.clock)
    return sim, plugins


def _as_dict(pairs):
    i, j, sx, sy, area = pairs
    return {(int(a), int(b), round(float(x)), round(float(y))): float(s) for a, b, x, y, s in zip(i, j, sx, sy, area)}


def test_collision_pairs_equal_own_search():
    sim, plugins = _packed()
    snap = capture_contacts(plugins["collision"].contacts, sim.state)
    (pairs, from_collision) = contact_pairs(snap, sim.state, sim.domain)
    assert from_collision
    mine, own = _as_dict(pairs), _as_dict(overlapping_pairs(sim.state, sim.domain))
    assert len(own) > 30 and set(mine) == set(own)
    assert max(abs(mine[k] - own[k]) / own[k] for k in own) <= 1e-12
    # Without a snapshot (collision off, or a call outside a step) the process searches itself.
    assert not contact_pairs(None, sim.state, sim.domain)[1]


def test_wrapped_floe_keeps_its_pairs_and_reshaped_floe_drops_them():
    sim, plugins = _packed()
    s = sim.state
    snap = capture_contacts(plugins["collision"].contacts, s)
    (i0, j0, *_rest, area0), _ = contact_pairs(snap, s, sim.domain)
    d = sim.domain
    k = int(i0[0])
    # Floe k jumps by a whole period (what a periodic side does between force and process phases).
    s.x[k] += d.x1 - d.x0
    (i, j, sx, sy, area), _ = contact_pairs(snap, s, sim.domain)
    assert np.array_equal(i, i0) and np.array_equal(j, j0)
    assert np.allclose(overlap_areas_now(s, i, j, sx, sy), area, rtol=1e-9, atol=0)
    # A floe reshaped since the force phase (fresh shape key) loses its pairs.
    s.shape_key[k] = s.new_shape_keys(1)[0]
    (i, j, *_rest), _ = contact_pairs(snap, s, sim.domain)
    assert k not in set(i.tolist()) | set(j.tolist())
    assert i.size == i0.size - int(np.sum((i0 == k) | (j0 == k)))


def test_welding_in_a_run_reads_collision_and_conserves():
    """Welding every step from collision's contacts: mass and momentum exact."""
    cfg = floesim.compose(["floes.count=60", "floes.concentration=1.0", "floes.relax=2", *PERIODIC, "drag=none",
                           "welding=default", "welding.when=always", "welding.every=2", "welding.P_heat=500",
                           "run.dt=2.0", "integrator=symplectic_euler"])
    sim = floesim.Simulation(cfg, output=False)
    weld = next(p for p in sim.plugins if p.key == "welding")
    assert weld._source is next(p for p in sim.plugins if p.key == "collision").contacts
    rng = np.random.default_rng(3)
    sim.state.u[:] = rng.normal(0, 0.3, sim.state.n)
    sim.state.v[:] = rng.normal(0, 0.3, sim.state.n)
    m0, p0 = sim.state.total_mass(), np.array(sim.state.momentum())
    scale = float(np.sum(sim.state.mass * np.hypot(sim.state.u, sim.state.v)))
    sim.run(40, progress=False)
    assert weld.welds > 0
    assert abs(sim.state.total_mass() - m0) <= 1e-12 * m0
    assert np.all(np.abs(np.array(sim.state.momentum()) - p0) <= 1e-12 * scale)
