"""Sub-resolution ice stays ice: its area and thickness on the grid, growth, advection, concentrations."""

import numpy as np
import pytest
import shapely

import floesim
from conftest import square
from floesim.model.sub_resolution import SubResolutionIce, regrid_totals
from test_packing import PERIODIC, packing_sim

RHO, K, L = 920.0, 2.14, 2.93e5
GRID = (0.0, 40000.0, 0.0, 20000.0, 4, 2)  # 10 km cells
QUIET = ["drag=none", "collision=none", "stress_history=none", "run.dt=10"]
BOX = ["floes.count=0", "domain.x0=0", "domain.x1=40000", "domain.y0=0", "domain.y1=20000", "grid.nx=4",
       "grid.ny=2", "small_floes=default", "small_floes.advect=none"]


def sim_with(overrides, floes=(), h=1.0):
    cfg = floesim.compose([*BOX, *QUIET, *overrides])
    state = floesim.FloeState(cfg.ice.density)
    if len(floes):
        state.add(list(floes), h)
    return floesim.Simulation(cfg, state=state, output=False)


# ------------------------------------------------------------------ the field itself
def test_area_beyond_the_cell_becomes_thickness_mass_kept():
    ice = SubResolutionIce(GRID, RHO)
    mass, area = np.zeros((2, 4)), np.zeros((2, 4))
    area[1, 2], mass[1, 2] = 1.3e8, RHO * 1.3e8 * 0.2  # 1.3 cells of 0.2 m ice
    ice.add(mass, area)
    assert ice.area[1, 2] == 1e8 and ice.mass[1, 2] == RHO * 1.3e8 * 0.2
    assert ice.thickness()[1, 2] == pytest.approx(0.26, rel=1e-15)
    assert ice.area_ridged == pytest.approx(3e7, rel=1e-15)
    assert np.isnan(ice.thickness()[0, 0]) and ice.fraction()[1, 2] == 1.0


def test_regrid_totals_shares_by_rectangle_overlap():
    """A 4 x 2 grid's totals on a 3 x 1 grid over the same box: hand-computed overlaps (each
    target cell is 4/3 source columns wide)."""
    values = np.array([[1.0, 2.0, 3.0, 4.0], [10.0, 20.0, 30.0, 40.0]])
    out = regrid_totals(values, GRID, (0.0, 40000.0, 0.0, 20000.0, 3, 1))
    col = values.sum(axis=0)  # 11, 22, 33, 44
    want = [col[0] + col[1] / 3, 2 * col[1] / 3 + 2 * col[2] / 3, col[2] / 3 + col[3]]
    assert out.shape == (1, 3) and np.allclose(out[0], want, rtol=1e-14)
    assert out.sum() == pytest.approx(values.sum(), rel=1e-15)


# ------------------------------------------------------------------ dissolving keeps the area
def test_a_dissolved_floe_leaves_its_area_and_thickness_in_the_cells_it_covered():
    """A 2 km square of 0.7 m ice across the corner of four cells at (10 km, 10 km) dissolves into
    its exact polygon ∩ cell areas (shapely), each at 0.7 m, mass exact."""
    sim = sim_with(["small_floes.min_area=5e6"], [square(10500.0, 9000.0, 2000.0)], h=0.7)
    poly = sim.state.polygons()[0]
    mass0 = sim.state.total_mass()
    sim.step()
    ice = sim.state.sub_resolution
    assert sim.state.n == 0
    for iy in range(2):
        for ix in range(4):
            cell = shapely.box(10000 * ix, 10000 * iy, 10000 * (ix + 1), 10000 * (iy + 1))
            assert ice.area[iy, ix] == pytest.approx(poly.intersection(cell).area, rel=1e-12, abs=1e-6)
    assert abs(ice.total_area() - 4e6) <= 1e-12 * 4e6
    assert abs(ice.total_mass() - mass0) <= 1e-12 * mass0
    assert np.nanmax(np.abs(ice.thickness() - 0.7)) < 1e-12


# ------------------------------------------------------------------ thermodynamics
def test_sub_resolution_ice_grows_by_stefans_law_and_the_budget_closes():
    """At T_air = -20, T_ocean = -1.8 a cell of 0.3 m sub-resolution ice grows as
    h² = 0.3² + 2 k ΔT t / (ρ L) over 10 000 s (a floe beside it too), area kept;
    total + dissolved - thermo_mass_change is constant to 1e-12."""
    sim = sim_with(["thermo=semtner", "small_floes.min_area=1e5"], [square(30000.0, 15000.0, 4000.0)], h=0.5)
    ice = sim.state.sub_resolution
    mass, area = np.zeros((2, 4)), np.zeros((2, 4))
    area[0, 1], mass[0, 1] = 3e7, RHO * 3e7 * 0.3
    ice.add(mass, area)
    thermo = next(p for p in sim.plugins if p.key == "thermo")
    start = sim.state.total_mass() + ice.total_mass()
    for _ in range(1000):
        sim.step()
    t = sim.clock.time
    growth = 2 * K * 18.2 * t / (RHO * L)
    assert ice.thickness()[0, 1] == pytest.approx(np.sqrt(0.09 + growth), rel=1e-12)
    assert ice.area[0, 1] == 3e7 and ice.total_area() == 3e7
    assert sim.state.h[0] == pytest.approx(np.sqrt(0.25 + growth), rel=1e-12)
    budget = sim.state.total_mass() + ice.total_mass() - thermo.mass_change
    assert abs(budget - start) <= 1e-12 * start
    assert thermo.mass_change > RHO * 3e7 * (np.sqrt(0.09 + growth) - 0.3) * 0.999


def test_sub_resolution_ice_melts_away_below_h_min():
    """Above freezing, 400 W m-2 melts 0.1 m of ice in ρ L 0.1 / 400 s; h_min = 0.05 m takes the
    cell's ice (its mass a thermodynamic loss) once it is thinner."""
    sim = sim_with(["thermo=semtner", "thermo.T_air=5", "thermo.heat_flux=400", "thermo.h_min=0.05"])
    ice = sim.state.sub_resolution
    mass, area = np.zeros((2, 4)), np.zeros((2, 4))
    area[1, 3], mass[1, 3] = 5e7, RHO * 5e7 * 0.1
    ice.add(mass, area)
    thermo = next(p for p in sim.plugins if p.key == "thermo")
    sim.step()
    assert ice.thickness()[1, 3] == pytest.approx(0.1 - 400 * 10 / (RHO * L), rel=1e-12)
    steps = int(np.ceil(0.05 * RHO * L / (400 * 10)))
    for _ in range(steps):
        sim.step()
    assert ice.total_mass() == 0.0 and ice.total_area() == 0.0
    assert thermo.mass_change == pytest.approx(-RHO * 5e7 * 0.1, rel=1e-12)


# ------------------------------------------------------------------ advection
def test_area_and_mass_advect_together_so_a_uniform_thickness_stays_uniform():
    """Upwind advection of mass and area with the same fluxes: cells of 0.4 m ice stay 0.4 m
    wherever the ice goes, both totals kept in a periodic box."""
    sim = sim_with(["small_floes.advect=ocean", "ocean=uniform", "ocean.u=0.3", "ocean.v=0.1",
                    *PERIODIC])
    ice = sim.state.sub_resolution
    rng = np.random.default_rng(3)
    area = rng.uniform(0, 1e8, (2, 4))
    ice.add(RHO * area * 0.4, area)
    m0, a0 = ice.total_mass(), ice.total_area()
    for _ in range(300):
        sim.step()
    assert abs(ice.total_mass() - m0) <= 1e-12 * m0 and abs(ice.total_area() - a0) <= 1e-12 * a0
    assert np.nanmax(np.abs(ice.thickness() - 0.4)) < 1e-12
    assert not np.allclose(ice.area, area)


# ------------------------------------------------------------------ concentrations
def test_sub_resolution_ice_is_not_open_water_to_pack():
    """A cell half covered by sub-resolution ice and target 0.9 gets 0.4 of new floes (within a
    piece), the empty cells 0.9."""
    over = ["packing.nx=2", "packing.ny=1", "packing.target=0.9", "small_floes=default", "small_floes.advect=none",
            "small_floes.nx=2", "small_floes.ny=1", "grid=none", "domain.x0=0", "domain.x1=40000", "domain.y0=0",
            "domain.y1=20000", *PERIODIC]
    sim = packing_sim(over)
    ice = sim.state.sub_resolution
    area = np.array([[2e8, 0.0]])
    ice.add(RHO * area * 0.5, area)
    sim.step()
    left = sim.state.x < 20000
    conc = [sim.state.area[left].sum() / 4e8, sim.state.area[~left].sum() / 4e8]
    assert conc[0] == pytest.approx(0.4, abs=0.05) and conc[0] <= 0.4 + 1e-9
    assert conc[1] == pytest.approx(0.9, abs=0.05)


def test_grid_concentration_counts_sub_resolution_ice_beside_the_resolved(tmp_path):
    """/grid concentration = resolved coverage + sub-resolution fraction (at most 1), with
    resolved_concentration and the sub-resolution fields beside it."""
    path = tmp_path / "o.zarr"
    cfg = floesim.compose([*BOX, *QUIET, "small_floes.min_area=1e5", f"output.path={path}", "output.every=1"])
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(5000.0, 5000.0, 6000.0), square(25000.0, 15000.0, 8000.0)], 1.0)
    sim = floesim.Simulation(cfg, state=state)
    ice = sim.state.sub_resolution
    area = np.zeros((2, 4))
    area[0, 0], area[1, 2] = 2e7, 9e7
    ice.add(RHO * area * 0.3, area)
    sim.run(1, progress=False)
    grid = floesim.open_output(path)["grid"].to_dataset().isel(time=-1)
    resolved = np.zeros((2, 4))
    resolved[0, 0], resolved[1, 2] = 0.36, 0.64
    assert np.allclose(grid.resolved_concentration, resolved, atol=1e-12)
    assert np.allclose(grid.sub_resolution_concentration, area / 1e8, atol=1e-15)
    assert np.allclose(grid.concentration, np.minimum(1.0, resolved + area / 1e8), atol=1e-12)
    assert float(grid.concentration[1, 2]) == 1.0
    assert float(grid.sub_resolution_thickness[0, 0]) == pytest.approx(0.3, rel=1e-12)


def test_hibler_domain_concentration_counts_sub_resolution_ice():
    """``concentration: null``: c = (floe area + sub-resolution area) / ocean area, at most 1:
    a 16 km² floe and 3e8 m² of sub-resolution ice in the 8e8 m² box give c = 0.395."""
    sim = sim_with(["fracture=default", "fracture.stress=instantaneous", "collision=default", "small_floes.min_area=1e5"],
                   [square(5000.0, 5000.0, 4000.0)])
    crit = next(p for p in sim.plugins if p.key == "fracture").criterion
    ice = sim.state.sub_resolution
    area = np.full((2, 4), 3e8 / 8)
    ice.add(RHO * area * 0.3, area)
    assert crit.strength(sim.state)[0] == pytest.approx(2.25e5 * 1.0 * np.exp(-20 * (1 - 0.395)), rel=1e-12)
    ice.add(RHO * area * 4, area * 4)
    assert crit.strength(sim.state)[0] == pytest.approx(2.25e5, rel=1e-15)
