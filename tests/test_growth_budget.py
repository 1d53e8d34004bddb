"""All growth processes together: the mass budget in /summary closes; welding and ridging
conserve linear momentum through contacts in a periodic box."""

import numpy as np
import pytest

import floesim

PERIODIC = [f"domain.{s}.type=periodic" for s in ("north", "south", "east", "west")]


def test_mechanical_processes_conserve_mass_and_momentum_through_contacts():
    """No external forces (no drag): contacts, welding and ridging only exchange momentum.

    Symplectic Euler: with AB2, a floe made by a process restarts with a forward-Euler
    step while its contact partners use AB2 weights, so the pair's impulses differ and
    total momentum drifts by O(dt F) per restart: a property of multistep restarts, not
    of the processes (which are checked to round-off per call in their own tests)."""
    cfg = floesim.compose(["floes.count=60", "floes.concentration=1.0", "floes.relax=2", *PERIODIC, "drag=none",
                           "welding=default", "welding.when=always", "welding.every=5", "welding.P_heat=500",
                           "ridging=default", "ridging.every=3", "ridging.P_ridge=0.5", "ridging.P_raft=0.5", "ridging.min_area=1e6",
                           "run.dt=2.0", "integrator=symplectic_euler"])
    sim = floesim.Simulation(cfg, output=False)
    rng = np.random.default_rng(5)
    sim.state.u[:] = rng.normal(0, 0.3, sim.state.n)
    sim.state.v[:] = rng.normal(0, 0.3, sim.state.n)
    m0, p0 = sim.state.total_mass(), np.array(sim.state.momentum())
    scale = float(np.sum(sim.state.mass * np.hypot(sim.state.u, sim.state.v)))
    sim.run(150, progress=False)
    weld = next(p for p in sim.plugins if p.key == "welding")
    ridge = next(p for p in sim.plugins if p.key == "ridging")
    assert weld.welds > 0 and ridge.events > 0
    assert abs(sim.state.total_mass() - m0) <= 1e-12 * m0
    assert np.all(np.abs(np.array(sim.state.momentum()) - p0) <= 1e-12 * scale)


@pytest.mark.parametrize("small_floes", ["none", "default"])
def test_budget_closes_with_all_four_processes(tmp_path, small_floes):
    """total + exported (+ dissolved) − thermo − packing is constant; with small_floes on, floes
    below 100 km² (initial and ridged-down floes) become dissolved ice on the grid."""
    small = ["small_floes.min_area=1e8", "packing.min_area=1e6"] if small_floes == "default" else []
    cfg = floesim.compose([f"small_floes={small_floes}", *small, "floes.count=40", "floes.concentration=0.6",
                           "floes.layout=scaled", "floes.relax=0",  # the field this test was written for
                           *PERIODIC, "thermo=semtner", "thermo.every=10", "thermo.T_air='-15 + 20 * sin(2 * pi * t / 4000)'", "thermo.heat_flux=200",
                           "packing=default", "packing.every=100", "packing.nx=4", "packing.ny=4",
                           "packing.floe_area=5e7", "packing.h=0.4", "welding=default", "welding.every=25", "welding.P_heat=5000",
                           "ridging=default", "ridging.min_area=1e5", f"output.path={tmp_path / 'b.zarr'}", "output.every=50"])
    sim = floesim.Simulation(cfg)
    sim.run(400, progress=False)
    s = floesim.open_output(sim.output_path)["summary"].to_dataset()
    dissolved = s.dissolved_mass + s.dissolved_exported_mass if small_floes == "default" else 0.0
    budget = (s.total_mass + s.exported_mass + dissolved - s.thermo_mass_change - s.packing_mass)
    assert float(s.packing_mass[-1]) > 0 and float(np.abs(s.thermo_mass_change).max()) > 0
    assert float(np.abs(budget - budget[0]).max()) <= 1e-12 * float(budget.max())
    assert next(p for p in sim.plugins if p.key == "welding").welds > 0  # P_heat raised so welds are sure
    lineage = floesim.open_output(sim.output_path)["lineage"].to_dataset()
    assert {str(p) for p in lineage.process.values} <= {"welding", "ridging", "thermo"}
    if small_floes == "default":
        assert float(s.small_floes_count[-1]) > 0
    assert lineage.child.size > 0


def test_checkpoint_restart_with_growth_processes_is_bit_for_bit(tmp_path):
    over = ["scene=compression", "floes.count=40", "floes.concentration=0.85", "thermo=semtner", "thermo.every=3",
            "thermo.T_air='-10 - 5 * cos(t / 500)'", "packing=default", "packing.every=10", "packing.target=1.0",
            "packing.h=0.3", "packing.nx=3", "packing.ny=3", "packing.min_roundness=0", "welding=default", "welding.every=4",
            "welding.P_heat=300", "ridging=default", "ridging.every=3", "ridging.P_ridge=0.5",
            "domain.north.velocity=1.0", "domain.south.velocity=1.0"]
    straight = floesim.Simulation(floesim.compose(over), output=False)
    straight.run(40, progress=False)
    first = floesim.Simulation(floesim.compose(over), output=False)
    first.run(23, progress=False)
    first.checkpoint(tmp_path / "ckpt.pkl")
    resumed = floesim.Simulation.restore(tmp_path / "ckpt.pkl", output=False)
    resumed.run(17, progress=False)
    assert np.array_equal(straight.state.id, resumed.state.id)
    for name in ("x", "y", "u", "v", "omega", "h", "area"):
        assert np.array_equal(straight.state[name], resumed.state[name]), name
    counts = {p.key: (getattr(p, "welds", 0), getattr(p, "events", 0), getattr(p, "floes_added", 0))
              for p in straight.plugins}
    assert counts == {p.key: (getattr(p, "welds", 0), getattr(p, "events", 0), getattr(p, "floes_added", 0))
                      for p in resumed.plugins}
    assert counts["welding"][0] > 0 and counts["ridging"][1] > 0 and counts["packing"][2] > 0
