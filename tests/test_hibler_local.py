"""Hibler strength from the local ice concentration (``fracture.concentration: local``).

Each floe's ``c`` is the ice-covered fraction of the ocean (cell minus land) of the grid cell
holding its centroid; ``P = P* h exp(-C (1 - c))``.  Numbers against the closed forms.
"""

import numpy as np
import pytest
import shapely

import floesim
from conftest import square
from floesim.errors import ConfigError

P_STAR, C, H = 1e5, 20.0, 2.0
# A 20 x 20 km walled box; grid 2 x 2: four 10 km cells, the lower-left one [-10, 0] x [-10, 0] km.
BOX = ["floes.count=0", "fracture=default", "domain.x0=-10000", "domain.x1=10000", "domain.y0=-10000",
       "domain.y1=10000", "fracture.concentration=local", "fracture.P_star=1e5", "fracture.thickness=own"]


def rect(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def criterion_for(polygons, overrides=(), h=H):
    grid = [] if "grid=none" in overrides else ["grid.nx=2", "grid.ny=2"]
    cfg = floesim.compose([*BOX, *grid, *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add(list(polygons), h)
    sim = floesim.Simulation(cfg, state=state, output=False)
    return next(p for p in sim.plugins if p.key == "fracture").criterion, sim.state


def hibler(c, h=H):
    return P_STAR * h * np.exp(-C * (1.0 - c))


def test_fully_covered_cell_gives_full_strength():
    """A floe reaching beyond its cell on every side covers it: c = 1 and P = P* h (1e-12), although
    the domain concentration is 0.25 (P would be 1.5e-7 of that)."""
    crit, state = criterion_for([rect(-10500, -10000, 500, 500)])
    assert crit.local_concentration(state)[0] == pytest.approx(1.0, abs=1e-12)
    assert crit.strength(state)[0] == pytest.approx(P_STAR * H, rel=1e-12)


def test_lone_floe_in_an_empty_cell():
    """A 3 km square alone in its 10 km cell: c = A_floe / A_cell = 0.09; a second floe, 4 x 5 km in
    the upper-right cell, has its own c = 0.2."""
    crit, state = criterion_for([square(-5000, -5000, 3000), rect(2000, 3000, 6000, 8000)])
    c = crit.local_concentration(state)
    assert c == pytest.approx([0.09, 0.2], rel=1e-12)
    assert crit.strength(state) == pytest.approx(hibler(np.array([0.09, 0.2])), rel=1e-12)


def test_overlap_is_counted_once():
    """Two 6 x 10 km floes overlapping by 2 km cover 10 x 10 - ... : union 10 x 10 km = the cell,
    areas summing to 1.2 cells: c = 1; two 4 x 5 km floes overlapping by 1 x 5 km: c = 0.35 (not 0.4)."""
    crit, state = criterion_for([rect(-10000, -10000, -4000, 0), rect(-6000, -10000, 0, 0)])
    assert crit.local_concentration(state) == pytest.approx([1.0, 1.0], abs=1e-12)
    crit, state = criterion_for([rect(-9000, -9000, -5000, -4000), rect(-6000, -9000, -2000, -4000)])
    assert crit.local_concentration(state) == pytest.approx([0.35, 0.35], rel=1e-12)


def test_land_reduces_the_ocean_area(tmp_path):
    """Cell [-10, 0]² km half land (x < -5 km, the island reaching out of the domain): a floe on the
    other half gives c = 1; a floe on half of that ocean c = 0.5 (0.25 of the whole cell)."""
    from floesim.model.floe_field import write_geojson

    island = shapely.Polygon(rect(-12000, -12000, -5000, 0))
    write_geojson(tmp_path / "coast.geojson", [island], h=1.0)
    coast = [f"coast.source={tmp_path / 'coast.geojson'}"]
    crit, state = criterion_for([rect(-5000, -10000, 0, 0)], coast)
    assert crit.local_concentration(state)[0] == pytest.approx(1.0, abs=1e-12)
    assert crit.strength(state)[0] == pytest.approx(P_STAR * H, rel=1e-12)
    crit, state = criterion_for([rect(-5000, -10000, 0, -5000)], coast)
    assert crit.local_concentration(state)[0] == pytest.approx(0.5, rel=1e-12)
    # Ice lying on the land does not count: the same floe reaching 1 km onto the island.
    crit, state = criterion_for([rect(-6000, -10000, 0, -5000)], coast)
    assert crit.local_concentration(state)[0] == pytest.approx(0.5, rel=1e-12)


def test_cells_without_the_grid_plugin_and_periodic_wrap():
    """grid=none: 10 km cells by default (a 3 km square alone: c = 0.09), ``concentration_cell=5000``:
    5 km cells (c = 0.36).  Periodic in x: a 4 x 4 km floe centred 1 km beyond the east side (its
    centroid wraps into the westmost cells) covers 3 x 4 km there and 1 x 4 km at the east: c = 0.12."""
    crit, state = criterion_for([square(-7500, -7500, 3000)], ["grid=none"])
    assert crit._grid[4:] == (2, 2)
    assert crit.local_concentration(state)[0] == pytest.approx(0.09, rel=1e-12)
    crit, state = criterion_for([square(-7500, -7500, 3000)], ["grid=none", "fracture.concentration_cell=5000"])
    assert crit._grid[4:] == (4, 4)
    assert crit.local_concentration(state)[0] == pytest.approx(0.36, rel=1e-12)
    periodic = ["domain.east.type=periodic", "domain.west.type=periodic"]
    crit, state = criterion_for([square(11000, -5000, 4000)], periodic)
    assert crit.cell_of(np.array([11000.0]), np.array([-5000.0]))[0] == 0
    assert crit.local_concentration(state)[0] == pytest.approx(0.12, rel=1e-12)


def test_failed_equals_the_envelope_of_the_local_strength():
    """``failed`` looks up c only for floes that could go either way; on 2 000 random stress
    points around the envelopes it agrees with the ellipse of ``strength`` (c = 0.09 and 0.2)."""
    crit, state = criterion_for([square(-5000, -5000, 3000), rect(2000, 3000, 6000, 8000)])
    P = crit.strength(state)
    rng = np.random.default_rng(3)
    scale = np.geomspace(P.min() * 1e-2, P_STAR * H * 2, 1000)
    for k in range(2):
        a, b = -rng.uniform(0, 1, (2, scale.size)) * scale
        s1, s2 = np.maximum(a, b), np.minimum(a, b)
        rows = np.full(scale.size, k)
        mine = np.arange(2) == k  # the other floe unstressed (on the ellipse: holds)
        got = np.array([crit.failed(state, np.where(mine, x, 0.0), np.where(mine, y, 0.0))[k] for x, y in zip(s1, s2)])
        half = 0.5 * P[rows]
        expected = ((0.5 * (s1 + s2) + half) / half) ** 2 + (0.5 * (s1 - s2) * 2.0 / half) ** 2 > 1.0
        assert np.array_equal(got, expected)
        assert 0 < got.sum() < got.size


@pytest.mark.parametrize("key, value", [("concentration", "locl"), ("concentration", "1.5"),
                                        ("concentration", "0"), ("concentration", "true"),
                                        ("concentration_cell", "-1"), ("concentration_cell", "0")])
def test_bad_values_name_the_key(key, value):
    with pytest.raises(ConfigError, match=rf"fracture\.{key}"):
        criterion_for([], [f"fracture.{key}={value}"])


def test_moving_wall_shrinks_the_ocean():
    """A wall moved in to x = -5 km halves the lower-left cell's ocean: c = 9e6 / 5e7 = 0.18 (0.09 before)."""
    crit, state = criterion_for([square(-2500, -5000, 3000)])
    assert crit.local_concentration(state)[0] == pytest.approx(0.09, rel=1e-12)
    crit._domain.x0 = -5000.0
    assert crit.local_concentration(state)[0] == pytest.approx(0.18, rel=1e-12)


def test_sub_resolution_ice_counts_in_the_local_concentration():
    """Sub-resolution ice is ice: 2e7 m² of it in the lower-left small-floes cell (of a 4 x 4 grid,
    a quarter of the 2 x 2 Hibler cell) beside a 9e6 m² floe gives c = (9e6 + 2e7) / 1e8 there;
    the other Hibler cells see none of it (rectangle-overlap regridding keeps the total)."""
    floe = rect(-9000, -9000, -6000, -6000)
    other = rect(4000, 4000, 7000, 7000)
    crit, state = criterion_for([floe, other], ["grid.nx=4", "grid.ny=4", "small_floes=default",
                                                "small_floes.advect=none", "fracture.concentration_cell=10000"])
    ice = state.sub_resolution
    assert ice.grid == (-10000.0, 10000.0, -10000.0, 10000.0, 4, 4)
    mass, area = np.zeros((4, 4)), np.zeros((4, 4))
    area[0, 0], mass[0, 0] = 2e7, 2e7 * 0.4 * state.ice_density
    ice.add(mass, area)
    assert crit.strength(state) == pytest.approx(hibler(np.array([0.29, 0.09])), rel=1e-12)
