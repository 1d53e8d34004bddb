"""Short versions (a few hundred steps) of the paper's experiment scenes (section 7):
each runs from its scene config and its mass budget closes at every output time,

    total + exported + dissolved + dissolved_exported - thermo_mass_change - packing_mass = const,

to 1e-12 of the budget (the terms a scene's processes do not write count zero)."""

import numpy as np
import pytest

import floesim

BUDGET_GAINS = ("exported_mass", "dissolved_mass", "dissolved_exported_mass")
BUDGET_SOURCES = ("thermo_mass_change", "packing_mass")


def mass_budget(summary):
    """Living + exported + dissolved mass minus what thermo and packing added (kg), per output time."""
    budget = summary.total_mass.values.copy()
    for name in BUDGET_GAINS:
        if name in summary:
            budget += summary[name].values
    for name in BUDGET_SOURCES:
        if name in summary:
            budget -= summary[name].values
    return budget


def run_scene(tmp_path, scene, *overrides):
    cfg = floesim.compose([f"scene={scene}", f"output.path={tmp_path / (scene + '.zarr')}", *overrides])
    sim = floesim.Simulation(cfg)
    sim.run(progress=False)
    return sim, floesim.open_output(sim.output_path)


def assert_budget_closes(summary):
    budget = mass_budget(summary)
    assert summary.sizes["time"] >= 3
    assert float(np.abs(budget - budget[0]).max()) <= 1e-12 * float(np.abs(budget).max())


def test_mass_budget_formula_sees_a_broken_term():
    """The check is not vacuous: dropping the dissolved mass from a run with small floes breaks it."""
    import xarray as xr
    s = xr.Dataset({"total_mass": ("time", [10.0, 7.0]), "dissolved_mass": ("time", [0.0, 3.0]),
                    "thermo_mass_change": ("time", [0.0, 0.0])})
    assert np.ptp(mass_budget(s)) == 0.0
    assert np.ptp(mass_budget(s.drop_vars("dissolved_mass"))) == 3.0


@pytest.mark.slow
def test_compression_short(tmp_path):
    """300 steps of 7.1 (E = 1.5e8: the first fractures): walls in, stress compressive, budget closed."""
    sim, tree = run_scene(tmp_path, "compression", "run.steps=300", "output.every=100", "collision.E=1.5e8")
    s = tree["summary"].to_dataset()
    assert_budget_closes(s)
    grid = tree["grid"].to_dataset()
    assert float(grid.stress_yy.isel(time=-1).mean()) < 0   # walls squeeze along y: compression
    assert sim.state.n >= 190


@pytest.mark.slow
def test_nares_short(tmp_path):
    """360 steps (1 h) of 7.2 with fracture and small_floes on: the floes drift south, budget closed."""
    sim, tree = run_scene(tmp_path, "nares", "run.steps=360", "output.every=120")
    s = tree["summary"].to_dataset()
    assert_budget_closes(s)
    assert "fracture_count" in s and "small_floes_count" in s
    floes = tree["floes"].to_dataset()
    first, last = floesim.floes_at(tree, 0), floesim.floes_at(tree, -1)
    assert float(last.v.median()) < -0.05      # m/s: the 10 m/s wind pushes them down the strait
    assert float(last.y.mean()) < float(first.y.mean())
    assert floes.sizes["record"] > 0


@pytest.mark.slow
def test_winter_short(tmp_path):
    """300 steps of 7.3 (packing every 100 steps here, 5500 in the scene; the packed field has
    no open water yet, so it adds nothing): every process runs, fracture and welding act, the
    ice grows, floes become dissolved ice, the budget closes."""
    sim, tree = run_scene(tmp_path, "winter", "run.steps=300", "output.every=100", "packing.every=100")
    s = tree["summary"].to_dataset()
    assert_budget_closes(s)
    assert float(s.thermo_mass_change[-1]) > 0        # freezing at T_air = -20 degC
    assert float(s.fracture_count[-1]) > 0 and float(s.welding_count[-1]) > 0 and float(s.dissolved_mass[-1]) > 0
    names = {p.key for p in sim.plugins}
    assert {"fracture", "corner_grinding", "welding", "ridging", "thermo", "packing", "simplification",
            "small_floes"} <= names
    first, last = floesim.floes_at(tree, 0), floesim.floes_at(tree, -1)
    assert float(first.h.min()) == float(first.h.max()) == 0.25
    assert float(last.h.mean()) > 0.25
