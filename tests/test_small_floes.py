"""Minimum floe area, dissolved ice on the grid, and the run-wide mass budget."""

import numpy as np
import pytest

import floesim
from conftest import square
from floesim.errors import ConfigError
from floesim.plugins.small_floes import upwind_step

BOX = ["domain.x0=0", "domain.x1=100000", "domain.y0=0", "domain.y1=100000"]


def _plugin(sim, key):
    return next(p for p in sim.plugins if p.key == key)


def test_all_floes_below_threshold_dissolve_into_the_grid(tmp_path):
    # ab2's forward-Euler first step leaves positions unchanged, so the deposit is where record 0 saw the ice.
    cfg = floesim.compose([*BOX, "integrator=ab2", "run.substeps=1", "floes.count=60", "small_floes=default",
                           "small_floes.min_area=1e9",
                           "small_floes.advect=none", f"output.path={tmp_path / 'o.zarr'}", "output.every=1"])
    sim = floesim.Simulation(cfg)
    mass0 = sim.state.total_mass()
    n0 = sim.state.n
    sim.run(2, progress=False)
    assert sim.state.n == 0
    small = _plugin(sim, "small_floes")
    assert abs(sim.state.sub_resolution.total_mass() - mass0) <= 1e-12 * mass0
    assert small.count == n0 and abs(small.mass_dissolved - mass0) <= 1e-12 * mass0
    tree = floesim.open_output(tmp_path / "o.zarr")
    grid = tree["grid"].to_dataset()
    cell_area = float(np.diff(grid.x[:2])[0] * np.diff(grid.y[:2])[0])
    assert grid.dissolved_mass.shape == (3, 10, 10) and grid.dissolved_mass.attrs["units"] == "kg m-2"
    assert float(grid.dissolved_mass[0].sum()) == 0.0
    assert abs(float(grid.dissolved_mass[-1].sum()) * cell_area - mass0) <= 1e-12 * mass0
    summary = tree["summary"].to_dataset()
    budget = summary.total_mass + summary.dissolved_mass + summary.exported_mass
    assert np.allclose(budget, mass0, rtol=1e-12, atol=0)
    # Deposited where the floes were: mass per cell matches the ice mass the grid plugin saw.
    assert np.allclose(grid.dissolved_mass[-1], grid["mass"][0], rtol=1e-9, atol=1e-9 * float(grid["mass"][0].max()))


def test_upwind_advection_conserves_and_moves_mass_at_the_current_speed():
    ny, nx, dx, dy = 8, 40, 1000.0, 1000.0
    mass = np.zeros((ny, nx))
    mass[3:5, 5:8] = [[1.0, 3.0, 2.0], [2.0, 5.0, 1.0]]
    u = np.full((ny, nx + 1), 0.3)
    v = np.full((ny + 1, nx), -0.05)
    sides = {"west": "periodic", "east": "periodic", "south": "wall", "north": "wall"}
    xc = (np.arange(nx) + 0.5) * dx
    total0, mean0 = mass.sum(), (mass.sum(axis=0) @ xc) / mass.sum()
    dt = 1000.0
    for _ in range(20):
        mass, out = upwind_step(mass, u, v, dt, dx, dy, sides)
        assert out == 0.0 and mass.min() >= 0
    assert abs(mass.sum() - total0) <= 1e-14 * total0
    # First-order upwind moves the first moment exactly with the current (no wrap reached yet).
    assert np.isclose((mass.sum(axis=0) @ xc) / mass.sum(), mean0 + 0.3 * 20 * dt, rtol=1e-12)
    # Open east side: what leaves is reported, nothing is lost.
    open_sides = dict(sides, west="open", east="open")
    total = mass.sum()
    left = 0.0
    for _ in range(200):
        mass, out = upwind_step(mass, u, v, dt, dx, dy, open_sides)
        left += out
    assert left > 0.5 * total and abs(mass.sum() + left - total) <= 1e-13 * total


def test_dissolved_mass_advected_by_ocean_leaves_through_open_side():
    cfg = floesim.compose([*BOX, "floes.count=0", "small_floes=default", "small_floes.min_area=5e6",
                           "ocean=uniform", "ocean.u=0.5", "ocean.v=0.0", "domain.east.type=open", "domain.west.type=wall", "drag=none",
                           "collision=none", "stress_history=none"])
    state = floesim.FloeState(920.0)
    state.add([square(95000, 50000, 1000), square(20000, 30000, 1500), square(60000, 60000, 3000)], 1.0)
    sim = floesim.Simulation(cfg, state=state, output=False)
    mass0 = state.total_mass()
    small = _plugin(sim, "small_floes")
    for _ in range(400):
        sim.step()
        assert abs(state.total_mass() + state.sub_resolution.total_mass() + state.exported_mass - mass0) <= 1e-12 * mass0
    assert state.n == 1 and small.exported > 0 and state.exported_mass == small.exported


def test_config_errors():
    with pytest.raises(ConfigError, match="small_floes.advect: 'ocean' needs an ocean field"):
        floesim.Simulation(floesim.compose(["small_floes=default", "ocean=none"]), output=False)
    with pytest.raises(ConfigError, match="small_floes.nx, ny: 5 x None differ from the grid process's 10 x 10"):
        floesim.Simulation(floesim.compose(["small_floes=default", "small_floes.nx=5"]), output=False)
    with pytest.raises(ConfigError, match="small_floes.advect: must be one of"):
        floesim.Simulation(floesim.compose(["small_floes=default", "small_floes.advect=ice"]), output=False)


ALL_PROCESSES = [
    # Packed floes squeezed between moving north/south walls, open east/west sides, weak ice
    # fracturing every 20 steps, corner grinding, simplification to 6 vertices, small floes
    # removed; the scene's contact law (spring friction), integrator (verlet) and substeps=auto.
    # Before fracture cut a failed floe's overlaps and simplification stopped pushing floes into
    # their neighbours, fresh pieces ran away here to 10-13 m/s by step 80-160.
    "scene=compression",
    "floes.count=80", "domain.north.velocity=1.0", "domain.south.velocity=1.0",
    "domain.east.type=open", "domain.west.type=open", "ocean=uniform", "ocean.u=0.2", "ocean.v=0.0",
    "fracture.every=20", "fracture.sigma_c=5e4",
    "corner_grinding=default", "corner_grinding.every=10",
    "simplification=default", "simplification.every=20", "simplification.max_vertices=6",
    "small_floes.min_area=8e6", "small_floes.advect=ocean",
]


@pytest.mark.slow
@pytest.mark.parametrize("law", [[], ["collision.friction=none", "integrator=ab2", "run.substeps=1"]],
                         ids=["spring-verlet-auto", "frictionless-ab2"])
def test_every_process_on_under_compression_stays_at_the_speed_of_the_walls(law):
    """Walls closing at 1 m/s each, ice leaving through the open sides: no floe (centroid or rim,
    ``|ω| r_max``) faster than 3 m/s, and kinetic energy never above that of all the ice moving at
    the wall speed (rms speed <= 1 m/s).  Measured: centroids 1.7-2.1 m/s, rims 1.6-2.7 m/s, peak
    KE 0.50 / 0.74 of the bound; before the fix a floe passed run.max_speed (10 m/s) at step 163
    (spring) or reached 8.5 m/s (frictionless), KE 2.1x the bound."""
    sim = floesim.Simulation(floesim.compose([*ALL_PROCESSES, *law, "run.steps=300"]), output=False)
    bound = 0.5 * sim.state.total_mass() * 1.0**2
    fastest, energy = 0.0, 0.0
    for _ in range(300):
        sim.step()
        s = sim.state
        fastest = max(fastest, float(np.sqrt(np.max(s.u**2 + s.v**2))), float(np.max(np.abs(s.omega) * s.rmax)))
        energy = max(energy, s.kinetic_energy())
    assert fastest < 3.0, fastest
    assert energy < bound, energy / bound
    fracture = _plugin(sim, "fracture")
    assert fracture.count > 20 and fracture.overlap_relieved > 0


def test_mass_budget_closes_with_every_process_on(tmp_path):
    """total_mass + dissolved_mass + exported_mass is constant to round-off at every output time."""
    cfg = floesim.compose([*ALL_PROCESSES, "run.steps=300", "output.every=20",
                           f"output.path={tmp_path / 'o.zarr'}"])
    sim = floesim.Simulation(cfg)
    mass0 = sim.state.total_mass()
    sim.run(progress=False)
    tree = floesim.open_output(tmp_path / "o.zarr")
    s = tree["summary"].to_dataset()
    budget = (s.total_mass + s.dissolved_mass + s.exported_mass).values
    assert np.all(np.abs(budget - mass0) <= 1e-12 * mass0), np.abs(budget - mass0).max() / mass0
    # The analysis' residual (what `floesim-plot summary` draws) counts the dissolved ice too.
    residual = floesim.analysis.summary_series(tree).mass_budget_residual.values
    assert np.all(np.abs(residual) <= 1e-12 * mass0), np.abs(residual).max() / mass0
    # Every process acted, and the count of floes first rose.
    for name in ("fracture_count", "corner_grinding_count", "simplification_count", "small_floes_count"):
        assert float(s[name][-1]) > 0, name
    assert float(s.dissolved_mass[-1]) > 0 and float(s.exported_mass[-1]) > 0
    assert int(s.floe_count.max()) > int(s.floe_count[0])
    # Lineage: every floe alive at the end traces back to the initial field.
    final = floesim.floes_at(tree, -1)
    initial = set(floesim.floes_at(tree, 0).floe_id.values.tolist())
    for fid in final.floe_id.values[:50].tolist():
        assert fid in initial or set(floesim.ancestors(tree, fid)) & initial


def test_checkpoint_restore_with_every_process_on(tmp_path):
    """A run with fracture, grinding, simplification and small floes continues bit-for-bit."""
    # Grinding examines a floe with probability ~ overlap / area: scaled up so 40 floes grind in 130 steps.
    over = [*ALL_PROCESSES, "floes.count=40", "corner_grinding.examine_scale=20"]
    straight = floesim.Simulation(floesim.compose(over), output=False)
    straight.run(130, progress=False)
    first = floesim.Simulation(floesim.compose(over), output=False)
    first.run(65, progress=False)
    first.checkpoint(tmp_path / "ckpt.pkl")
    resumed = floesim.Simulation.restore(tmp_path / "ckpt.pkl", output=False)
    resumed.run(65, progress=False)
    a, b = straight.state, resumed.state
    assert np.array_equal(a.id, b.id)
    for name in ("x", "y", "alpha", "u", "v", "omega", "h", "area"):
        assert np.array_equal(a[name], b[name]), name
    assert np.array_equal(a.vx, b.vx) and len(a.lineage) == len(b.lineage)
    pa, pb = ({p.key: p for p in sim.plugins} for sim in (straight, resumed))
    assert np.array_equal(a.sub_resolution.mass, b.sub_resolution.mass)
    assert np.array_equal(a.sub_resolution.area, b.sub_resolution.area)
    for key in ("fracture", "corner_grinding", "simplification", "small_floes"):
        assert pa[key].count == pb[key].count, key
    assert min(pa[key].count for key in ("fracture", "corner_grinding", "small_floes")) > 0
