"""A process costs nothing on steps it is not due: none of its hooks runs then.

Welding and ridging copy collision's contacts in the force phase
(``PairProcess.floesim_add_forces``); that copy, too, must happen only on
their due steps, and their process phase must find it (one copy per call).
"""

import floesim

PERIODIC = [f"domain.{s}.type=periodic" for s in ("north", "south", "east", "west")]
EVERY = {"thermo": 3, "welding": 5, "ridging": 4, "packing": 7}
HOOKS = ("floesim_add_forces", "floesim_integrate", "floesim_constrain", "floesim_process")


def _record_hook_calls(sim, keys):
    """{(key, hook): [step numbers]}: every call of the named plugins' step hooks."""
    calls = {}
    for name in HOOKS:
        for impl in getattr(sim.pm.hook, name).get_hookimpls():
            key = getattr(impl.plugin, "key", None)
            if key not in keys:
                continue
            log = calls.setdefault((key, name), [])

            # The clock ticks between the integrate and constrain phases.
            before_tick = name in ("floesim_add_forces", "floesim_integrate")

            def recorded(*args, _inner=impl.function, _log=log, _ahead=before_tick, **kwargs):
                _log.append(sim.clock.iteration + _ahead)
                return _inner(*args, **kwargs)

            impl.function = recorded
    return calls


def test_growth_processes_run_only_on_their_due_steps():
    cfg = floesim.compose(["floes.count=40", "floes.concentration=0.9", *PERIODIC, "thermo=semtner",
                           "packing=default", "packing.h=0.5", "welding=default", "welding.when=always",
                           "ridging=default", *(f"{k}.every={n}" for k, n in EVERY.items())])
    sim = floesim.Simulation(cfg, output=False)
    calls = _record_hook_calls(sim, set(EVERY))
    steps = 35
    sim.run(steps, progress=False)
    assert {key for key, _ in calls} == set(EVERY)
    for key, every in EVERY.items():
        due = [s for s in range(1, steps + 1) if s % every == 0]
        hooks = {name: log for (k, name), log in calls.items() if k == key}
        assert hooks["floesim_process"] == due, key
        for name, log in hooks.items():  # the force-phase contact copy included
            assert set(log) <= set(due), (key, name, log)
        if key in ("welding", "ridging"):
            # (once per sub-step with run.substeps=auto: the last sub-step's contacts are used)
            assert sorted(set(hooks["floesim_add_forces"])) == due, key
            plugin = next(p for p in sim.plugins if p.key == key)
            assert plugin._contacts is None  # each copy was taken by its own step's process phase
