"""Packing: new floes fill open water to a target concentration without overlap (checked with shapely)."""

import numpy as np
import pytest
import shapely

import floesim
from conftest import square
from floesim.plugins.packing import cut_holes, world_polygons_with_images

RHO, K, L = 920.0, 2.14, 2.93e5
QUIET = ["drag=none", "collision=none", "stress_history=none", "packing=default", "packing.every=1",
         "packing.floe_area=1e7", "run.dt=10"]
# Snap-rounded overlay (1 nm): GEOS 3.14.1's floating overlay is wrong for some adjacent
# polygons (libgeos/geos#1344), which would report overlaps that are not there.
GRID = 1e-9
PERIODIC = [f"domain.{s}.type=periodic" for s in ("north", "south", "east", "west")]


def packing_sim(overrides, floes=(), h=1.0):
    cfg = floesim.compose(["floes.count=0", *QUIET, *overrides])
    state = floesim.FloeState(cfg.ice.density)
    if len(floes):
        state.add(list(floes), h)
    return floesim.Simulation(cfg, state=state, output=False)


def cell_concentrations(sim, nx, ny):
    """Ice concentration per cell by shapely, periodic images included."""
    d = sim.domain
    polys, _ = world_polygons_with_images(sim.state, d)
    ice = shapely.union_all(polys, grid_size=GRID)
    gx, gy = np.linspace(d.x0, d.x1, nx + 1), np.linspace(d.y0, d.y1, ny + 1)
    out = np.zeros((ny, nx))
    for iy in range(ny):
        for ix in range(nx):
            cell = shapely.box(gx[ix], gy[iy], gx[ix + 1], gy[iy + 1])
            out[iy, ix] = ice.intersection(cell).area / cell.area
    return out


def max_pairwise_overlap(sim):
    """Largest overlap area (m²) between any two floes (periodic images included), by shapely."""
    polys, src = world_polygons_with_images(sim.state, sim.domain)
    tree = shapely.STRtree(polys)
    a, b = tree.query(polys, predicate="intersects")
    keep = src[a] < src[b]
    return float(shapely.area(shapely.intersection(polys[a[keep]], polys[b[keep]], grid_size=GRID)).max(initial=0.0))


def test_empty_periodic_box_packs_to_target_without_overlap():
    sim = packing_sim(["packing.nx=4", "packing.ny=4", "packing.target=0.7", *PERIODIC])
    sim.step()
    conc = cell_concentrations(sim, 4, 4)
    assert np.abs(conc - 0.7).max() < 0.05
    assert max_pairwise_overlap(sim) < 1e-6 * sim.state.area.min()
    polys = sim.state.polygons()
    assert all(p.is_valid and len(p.interiors) == 0 for p in polys)
    assert sim.state.area.min() >= 2.0e6
    assert shapely.union_all(polys, grid_size=GRID).within(sim.domain.box().buffer(1e-6))


def test_thickness_follows_eq1_and_velocity_the_ocean():
    every = 30
    sim = packing_sim([f"packing.every={every}", "packing.nx=2", "packing.ny=2", "packing.target=0.5",
                       "packing.T_air=-25", "ocean=uniform", "ocean.u=0.12", "ocean.v=-0.03"])
    sim.run(every, progress=False)
    h0 = np.sqrt(2 * K * every * 10.0 * (-1.8 + 25) / (RHO * L))
    assert sim.state.n > 0
    assert np.abs(sim.state.h / h0 - 1).max() < 1e-12
    assert np.all(sim.state.u == 0.12) and np.all(sim.state.v == -0.03) and np.all(sim.state.omega == 0)
    assert np.allclose(sim.state.mass, RHO * h0 * sim.state.area, rtol=1e-12)
    packing = next(p for p in sim.plugins if p.key == "packing")
    assert np.isclose(packing.mass_added, sim.state.total_mass(), rtol=1e-12)


def test_packing_takes_thermo_air_temperature_and_gyre_velocity():
    sim = packing_sim(["thermo=semtner", "thermo.T_air=-12", "packing.nx=2", "packing.ny=2", "ocean=gyres"])
    sim.step()
    packing = next(p for p in sim.plugins if p.key == "packing")
    assert packing.params.T_air == -12
    field = packing.ocean
    u, v = field.velocity(sim.state.x, sim.state.y, sim.clock.time)
    assert np.allclose(sim.state.u, u, rtol=1e-12) and np.allclose(sim.state.v, v, rtol=1e-12)


def test_a_packed_cell_gets_nothing():
    # 2 x 2 cells of 50 km; a floe covers the south-west cell exactly.
    sim = packing_sim(["packing.nx=2", "packing.ny=2", "packing.target=0.5", "packing.h=0.4"],
                      floes=[square(-25_000, -25_000, 50_000)])
    sim.step()
    new = sim.state.polygons()[1:]
    sw = shapely.box(-50_000, -50_000, 0, 0)
    assert len(new) > 0 and max(p.intersection(sw).area for p in new) < 1e-6
    conc = cell_concentrations(sim, 2, 2)
    assert conc[0, 0] == pytest.approx(1.0) and np.abs(conc.ravel()[1:] - 0.5).max() < 0.05
    assert np.all(sim.state.h[1:] == 0.4)


def test_per_cell_target_field_and_existing_floes_across_periodic_sides():
    target = [[0.2, 0.8], [0.6, 0.0]]
    cfg = ["floes.count=40", "floes.concentration=0.15", *PERIODIC, "packing.nx=2", "packing.ny=2",
           f"packing.target={target}"]
    sim = floesim.Simulation(floesim.compose([*QUIET, *cfg]), output=False)
    before = cell_concentrations(sim, 2, 2)
    sim.step()
    conc = cell_concentrations(sim, 2, 2)
    want = np.maximum(np.array(target), before)
    assert np.abs(conc - want).max() < 0.05
    assert max_pairwise_overlap(sim) < 1e-6 * sim.state.area.min()


def test_same_seed_same_floes():
    runs = []
    for seed in (3, 3, 4):
        sim = packing_sim(["packing.nx=2", "packing.ny=2", f"run.seed={seed}"])
        sim.step()
        runs.append((sim.state.x.copy(), sim.state.area.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    assert runs[0][0].shape != runs[2][0].shape or not np.array_equal(runs[0][0], runs[2][0])


def test_no_ice_forms_when_the_air_is_not_freezing():
    sim = packing_sim(["packing.nx=2", "packing.ny=2", "packing.T_air=0.5"])
    sim.step()
    assert sim.state.n == 0


def test_cut_holes_keeps_the_area_and_leaves_no_hole():
    outer = shapely.box(0, 0, 10, 10)
    holed = outer.difference(shapely.box(2, 2, 4, 4)).difference(shapely.box(6, 5, 8, 9))
    parts = cut_holes([holed])
    assert all(len(p.interiors) == 0 and p.is_valid for p in parts)
    assert np.isclose(sum(p.area for p in parts), holed.area, rtol=1e-12)
    assert shapely.union_all(parts).symmetric_difference(holed).area < 1e-9


def test_checked_overlay_recovers_from_the_geos_overlay_bug():
    """Two adjacent packing pieces (shared edge, end vertices 2e-13 m apart) on which GEOS 3.14.1's
    floating overlay returns a 29 km² intersection (libgeos/geos#1344); the checked overlay,
    told the true overlap (0), falls back to snap-rounding and gets it right."""
    from floesim.plugins.toolkit.shapes import checked_overlay

    a = shapely.from_wkt("POLYGON ((29964.862450112563 -4411.656401586127, 25000 -1041.2378876089224, "
                         "25000 -10895.075511136747, 29716.572046592293 -11791.451538261457, 30446.64594240744 "
                         "-10683.34037011044, 31822.474529376363 -7601.353792700723, 29964.862450112563 "
                         "-4411.656401586127))")
    b = shapely.from_wkt("POLYGON ((33483.731163069606 -3043.139765605857, 35267.22090314688 0, 25000 0, "
                         "25000 -1041.2378876089222, 29964.862450112563 -4411.656401586127, 31832.105821226058 "
                         "-3860.6575825041873, 33483.731163069606 -3043.139765605857))")
    A, B = np.array([a]), np.array([b])
    union = checked_overlay(shapely.union, A, B, np.array([a.area + b.area]))
    assert abs(union[0].area - a.area - b.area) < 1e-12 * (a.area + b.area)
    rest = checked_overlay(shapely.difference, A, B, np.array([a.area]))
    assert abs(rest[0].area - a.area) < 1e-12 * a.area


def test_cut_holes_with_triangular_and_diamond_holes():
    outer = shapely.box(0, 0, 100, 100)
    holed = outer.difference(shapely.Polygon([(10, 10), (30, 10), (20, 40)]))
    holed = holed.difference(shapely.Polygon([(60, 50), (70, 60), (60, 70), (50, 60)]))
    parts = cut_holes([holed])
    assert all(len(p.interiors) == 0 and p.is_valid for p in parts)
    assert np.isclose(sum(p.area for p in parts), holed.area, rtol=1e-12)


def test_packing_the_default_scene_leaves_no_overlap():
    """Floes of the default scene (periodic, 0.9 concentration) inside Voronoi pieces give holed
    open water; packing to 0.97 cuts them and overlaps nothing."""
    sim = floesim.Simulation(floesim.compose([*QUIET, "floes.count=150", "packing.target=0.97", "packing.h=0.3"]),
                             output=False)
    n0 = sim.state.n
    sim.step()
    assert sim.state.n > n0
    assert max_pairwise_overlap(sim) < 1e-6 * sim.state.area.min()


def test_slivers_of_open_water_get_no_floes():
    """Two floes leave a 100 m wide strip of water across a 50 km cell: its Voronoi pieces are
    2 km x 100 m slivers (4 pi A / P^2 ~ 0.15 < 0.2), which are not created."""
    west = np.array([[-50_000, -50_000], [-50, -50_000], [-50, 50_000], [-50_000, 50_000]], dtype=float)
    east = np.array([[50, -50_000], [50_000, -50_000], [50_000, 50_000], [50, 50_000]], dtype=float)
    sim = packing_sim(["packing.nx=1", "packing.ny=1", "packing.target=1.0", "packing.h=0.3",
                       "packing.min_area=1e5"], floes=[west, east])
    sim.step()
    assert sim.state.n == 2
    sim = packing_sim(["packing.nx=1", "packing.ny=1", "packing.target=1.0", "packing.h=0.3", "packing.min_area=1e5",
                       "packing.min_roundness=0"], floes=[west, east])
    sim.step()
    assert sim.state.n > 2
