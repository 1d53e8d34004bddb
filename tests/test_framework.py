"""Schedules, config checking, plugin discovery and the stepper."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

import floesim
from floesim import ConfigError, IterationInterval, TimeInterval, schedule_from
from floesim.model.clock import Clock
from conftest import single_floe_sim

PLUGIN_PKG = Path(__file__).parent / "plugin_pkg"


def due_steps(schedule, dt, steps):
    clock = Clock(dt=dt)
    out = []
    for _ in range(steps):
        clock.tick()
        if schedule(clock):
            out.append(clock.iteration)
    return out


def test_iteration_interval():
    assert due_steps(IterationInterval(3), 10.0, 10) == [3, 6, 9]


def test_time_interval_and_checkpoint():
    s = TimeInterval(60.0)
    assert due_steps(s, 25.0, 10) == [3, 5, 8, 10]  # the first step ending at/after 60, 120, 180, 240 s
    clock = Clock(dt=10.0)
    a = TimeInterval(30.0)
    fired = [a(clock) or None for _ in range(1)]
    for _ in range(4):
        clock.tick()
        a(clock)
    saved = a.state_dict()
    b = TimeInterval(30.0)
    b.load_state_dict(saved)
    c = Clock(dt=10.0)
    c.load_state_dict(clock.state_dict())
    for _ in range(6):
        c.tick()
        clock.tick()
        assert a(clock) == b(c)
    assert fired == [None]  # not at t = 0


@pytest.mark.parametrize("every, kind", [(5, IterationInterval), ("600s", TimeInterval), ("2h", TimeInterval),
                                         ("1.5d", TimeInterval), ("7", IterationInterval)])
def test_schedule_from(every, kind):
    assert isinstance(schedule_from(every), kind)


@pytest.mark.parametrize("every", [0, -2, "fast", "10 parsecs", None, True, 2.5])
def test_schedule_from_rejects(every):
    with pytest.raises(ConfigError, match="drag.every"):
        schedule_from(every, "drag.every")


@pytest.mark.parametrize("override, key", [
    ("run.dt=-1", "run.dt"),
    ("run.dt=0", "run.dt"),
    ("+run.dtt=5", "run.dtt"),
    ("run.steps=many", "run.steps"),
    ("domain.north.type=sticky", "domain.north.type"),
    ("domain.x1=-1e9", "domain.x1"),
    ("floes.concentration=1.5", "floes.concentration"),
    ("floes.h=-1", "floes.h"),
    ("drag.points=0", "drag.points"),
    ("+drag.point=5", "drag.point"),
    ("drag.quadrature=simpson", "drag.quadrature"),
    ("drag.plugin=dragg", "drag.plugin"),
    ("ocean.field=tidal", "ocean.field"),
    ("+ocean.w=1", "ocean.w"),
    ("+bogus=1", "bogus"),
    ("output.every=0", "output.every"),
])
def test_config_errors_name_the_key(override, key):
    with pytest.raises(ConfigError) as info:
        floesim.Simulation(floesim.compose([override, "floes.count=5"]), output=False)
    assert str(info.value).startswith(key), str(info.value)


def test_misspelled_override_rejected_by_compose():
    with pytest.raises(ConfigError, match="run.dtt"):
        floesim.compose(["run.dtt=5"])


def test_unknown_group_option():
    with pytest.raises(ConfigError, match="drag"):
        floesim.compose(["drag=viscous"])


def test_periodic_sides_must_pair():
    with pytest.raises(ConfigError, match="domain.north.type"):
        floesim.Simulation(floesim.compose(["domain.north.type=periodic", "domain.south.type=wall"]), output=False)


def test_pipeline_order_and_none():
    sim = floesim.Simulation(floesim.compose(["drag=none", "floes.count=5"]), output=False)
    assert [p.key for p in sim.plugins] == ["collision", "integrator", "boundaries", "stress_history", "grid"]
    assert "drag" not in sim.describe()
    hooks = sim.pm.hook.floesim_constrain.get_hookimpls()
    assert [h.plugin_name for h in hooks] == ["boundaries"]


def test_plugins_run_in_pipeline_order():
    calls = []

    class Recorder(floesim.Plugin):
        @floesim.hookimpl
        def floesim_process(self, state, clock):
            calls.append(self.key)

    import types
    mod = types.ModuleType("recorder_mod")
    mod.Recorder = Recorder
    sys.modules["recorder_mod"] = mod
    cfg = floesim.compose(["floes.count=10", "pipeline=[second,drag,collision,integrator,first]",
                           "+first={_target_: recorder_mod.Recorder}", "+second={_target_: recorder_mod.Recorder, every: 2}"])
    sim = floesim.Simulation(cfg, output=False)
    sim.run(4, progress=False)
    assert calls == ["first", "second", "first", "first", "second", "first"]


def test_entry_point_plugin(tmp_path):
    """A third-party package registers a plugin through the entry-point group."""
    site = tmp_path / "site"
    built = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                            "--target", str(site), str(PLUGIN_PKG)], capture_output=True, text=True)
    assert built.returncode == 0, built.stderr
    code = f"""
import sys; sys.path.insert(0, {str(site)!r})
import floesim, numpy as np
assert "tracer" in floesim.available_plugins()
cfg = floesim.compose(["floes.count=10", "floes.u=0.2", "drag=none", "run.dt=10", "pipeline=[integrator,boundaries,tracer]",
                       "+tracer={{plugin: tracer, scale: 2.0}}", "output.every=5", "output.path={tmp_path / 'o.zarr'}"])
sim = floesim.Simulation(cfg)
sim.run(10, progress=False)
t = floesim.open_output(sim.output_path)
d = floesim.floes_at(t, -1)
assert np.allclose(d.distance_travelled, 2.0 * 0.2 * 100.0), d.distance_travelled.values
assert d.distance_travelled.attrs["units"] == "m"
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("ok")


def test_target_plugin_params_checked(tmp_path):
    sys.path.insert(0, str(PLUGIN_PKG))
    try:
        cfg = floesim.compose(["floes.count=3", "pipeline=[integrator,tracer]",
                               "+tracer={_target_: floesim_tracer.DistanceTracer, scael: 1}"])
        with pytest.raises(ConfigError, match="tracer.scael"):
            floesim.Simulation(cfg, output=False)
    finally:
        sys.path.remove(str(PLUGIN_PKG))


def test_two_integrators_rejected():
    cfg = floesim.compose(["floes.count=3", "pipeline=[integrator,second]", "+second={plugin: ab2}"])
    with pytest.raises(ConfigError, match="integrator"):
        floesim.Simulation(cfg, output=False)


def test_instability_guard_names_step_and_floe(tmp_path):
    sim = single_floe_sim(["ocean=none", "atmos=uniform", "atmos.u=1e5", "run.max_speed=5",
                           f"output.path={tmp_path / 'o.zarr'}", "output.every=1", "output.buffer=100"],
                          output=True)
    with pytest.raises(floesim.InstabilityError) as info:
        sim.run(50, progress=False)
    err = info.value
    assert err.floe_ids == [0] and err.step >= 1
    assert f"step {err.step}" in str(err) and "floe 0" in str(err)
    tree = floesim.open_output(tmp_path / "o.zarr")
    assert tree["summary"].sizes["time"] == err.step  # records 0 .. step-1 were written


def test_nan_state_stops_run():
    sim = single_floe_sim(["ocean=none", "atmos=none"])
    sim.state.u[0] = np.nan
    with pytest.raises(floesim.InstabilityError, match="non-finite"):
        sim.step()


def test_resolved_config_and_version_in_store(tmp_path):
    cfg = floesim.compose(["floes.count=5", "run.steps=3", f"output.path={tmp_path / 'o.zarr'}", "output.every=1"])
    sim = floesim.Simulation(cfg)
    sim.run(progress=False)
    tree = floesim.open_output(sim.output_path)
    stored = OmegaConf.create(tree.attrs["config"])
    assert stored.run.steps == 3 and tree.attrs["floesim_version"] == floesim.__version__


@pytest.mark.parametrize("sort", [[], ["run.sort_every=4", "run.sort_min_floes=0"]], ids=["rows_kept", "rows_sorted"])
def test_checkpoint_restart_is_bit_for_bit(tmp_path, sort):
    over = [*sort, "floes.count=40", "floes.concentration=1.0", "floes.relax=2", "drag.quadrature=monte_carlo", "collision.friction=spring",
            "stress_history=moving_average", "stress_history.window=8", "run.dt=2", "domain.north.type=moving",
            "domain.south.type=moving", "domain.north.velocity=0.2", "domain.south.velocity=0.2",
            "domain.east.type=wall", "domain.west.type=wall", "+probe={_target_: recorder_mod.Recorder, every: 3}",
            "pipeline=[drag,collision,integrator,boundaries,stress_history,probe]"]
    import types
    mod = types.ModuleType("recorder_mod")

    class Recorder(floesim.Plugin):
        @floesim.hookimpl
        def floesim_process(self, state, clock):
            self.seen = getattr(self, "seen", []) + [clock.iteration]

    mod.Recorder = Recorder
    sys.modules["recorder_mod"] = mod
    straight = floesim.Simulation(floesim.compose(over), output=False)
    straight.run(30, progress=False)
    first = floesim.Simulation(floesim.compose(over), output=False)
    first.run(17, progress=False)
    first.checkpoint(tmp_path / "ckpt.pkl")
    resumed = floesim.Simulation.restore(tmp_path / "ckpt.pkl", output=False)
    resumed.run(13, progress=False)
    for name in ("id", "x", "y", "alpha", "u", "v", "omega"):
        assert np.array_equal(straight.state[name], resumed.state[name]), name
    assert np.array_equal(straight.state.fields["stress_accumulated"], resumed.state.fields["stress_accumulated"])
    assert straight.domain.y1 == resumed.domain.y1
    assert straight.plugins[-1].seen == resumed.plugins[-1].seen
    assert straight.plugins[1].contacts.regions.n_regions > 0  # the spring history mattered


def test_given_state_density_must_match_config():
    state = floesim.FloeState(900.0)
    state.add([[(0, 0), (1000, 0), (1000, 1000), (0, 1000)]], 1.0)
    with pytest.raises(ConfigError, match="ice.density"):
        floesim.Simulation(floesim.compose(["floes.count=0"]), state=state, output=False)


@pytest.mark.parametrize("integrator", ["ab2", "symplectic_euler"])
def test_integrator_must_run_every_step(integrator):
    with pytest.raises(ConfigError, match="integrator.every"):
        floesim.Simulation(floesim.compose([f"integrator={integrator}", "integrator.every=2", "floes.count=3"]),
                           output=False)
