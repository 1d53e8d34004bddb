"""Simplification: vertex bound, Hausdorff within tolerance, exact conservation."""

import numpy as np
import pytest
import shapely

import floesim
from floesim.plugins.simplification import Simplification, ring_significance

RHO = 920.0


def wavy(n=400, radius=5000.0, amp=20.0, x0=3e4, y0=-2e4, k=37):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = radius + amp * np.sin(k * t) + 300 * np.cos(3 * t)
    return np.column_stack((x0 + r * np.cos(t), y0 + r * np.sin(t)))


def _plugin(max_vertices=30, tolerance=100.0):
    return Simplification(Simplification.Params(max_vertices=max_vertices, tolerance=tolerance),
                          key="simplification")


def test_400_vertex_floe_simplified_to_bound_exactly_conserving():
    state = floesim.FloeState(RHO)
    state.add([wavy(), wavy(12, x0=-3e4)], [1.2, 0.8], u=[0.2, -0.1], v=[0.05, 0.1], omega=[2e-4, -1e-4],
              alpha=[0.3, 0.0])
    before = shapely.Polygon(state.polygon(0))
    m0, p0, L0, L1 = state.total_mass(), state.momentum(), state.angular_momentum(), state.angular_momentum(5e4, 1e4)
    untouched = state.polygon(1).copy()
    plug = _plugin()
    changed = plug.simplify(state, np.flatnonzero(np.diff(state.offsets) > 30))
    assert changed.tolist() == [0]
    after = shapely.Polygon(state.polygon(0))
    assert np.diff(state.offsets)[0] == 30 and after.is_valid
    assert shapely.hausdorff_distance(before, after, densify=0.05) <= 100.0
    assert abs(state.total_mass() - m0) <= 1e-13 * m0
    assert np.allclose(state.momentum(), p0, rtol=1e-12)
    for L, about in ((L0, (0, 0)), (L1, (5e4, 1e4))):
        assert abs(state.angular_momentum(*about) - L) <= 1e-12 * abs(L)
    assert np.isclose(state.h[0], 1.2 * before.area / after.area, rtol=1e-13)
    assert np.array_equal(state.polygon(1), untouched)
    assert plug.area_change == pytest.approx(abs(after.area - before.area), rel=1e-9)


def test_tolerance_wins_over_vertex_bound():
    state = floesim.FloeState(RHO)
    state.add([wavy(amp=400.0)], 1.0)
    before = shapely.Polygon(state.polygon(0))
    plug = _plugin(tolerance=50.0)
    plug.simplify(state, [0])
    after = shapely.Polygon(state.polygon(0))
    assert np.diff(state.offsets)[0] > 30 and plug.over_bound == 1
    assert shapely.hausdorff_distance(before, after, densify=0.05) <= 50.0


def test_significance_is_douglas_peucker():
    """Dropping vertices with significance <= t equals shapely's Douglas-Peucker at t (same anchors)."""
    ring = wavy(200, amp=60.0)
    # Start the ring where both methods cut it: vertex 0 and the vertex farthest from it.
    sig = ring_significance(ring[:, 0].copy(), ring[:, 1].copy(), np.array([0, 200]))
    far = int(np.argmax(np.hypot(*(ring - ring[0]).T)))
    for t in (10.0, 40.0, 150.0):
        keep = sig > t
        half1 = shapely.simplify(shapely.LineString(ring[:far + 1]), t, preserve_topology=False)
        half2 = shapely.simplify(shapely.LineString(np.vstack((ring[far:], ring[:1]))), t, preserve_topology=False)
        ref = len(half1.coords) + len(half2.coords) - 2
        assert keep.sum() == ref


def test_simplification_runs_in_a_simulation():
    cfg = floesim.compose(["floes.count=0", "simplification=default", "simplification.every=2", "collision=none",
                           "stress_history=none", "grid=none"])
    state = floesim.FloeState(RHO)
    state.add([wavy(x0=0, y0=0), wavy(x0=2e4, y0=0, amp=5.0)], 1.0)
    sim = floesim.Simulation(cfg, state=state, output=False)
    sim.step()
    assert np.all(np.diff(sim.state.offsets) == 400)
    sim.step()
    assert np.all(np.diff(sim.state.offsets) <= 30)
