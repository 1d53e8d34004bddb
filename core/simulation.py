"""The core stepper: builds the state and plugins from a config and runs them.

``Simulation`` knows no particular process.  It owns the floe state, the
clock, the domain, the random generators and the output writer, and calls
the hooks of :mod:`floesim.hookspecs` once per phase per step on the plugins
that are due.
"""

from __future__ import annotations

import logging
import math
import pickle
import sys
import time as wallclock
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pluggy
from omegaconf import DictConfig, OmegaConf

from . import __version__, hookspecs
from .clock import Clock, IterationInterval, Substeps
from .config import CoreConfig, check_core, pipeline_entries
from .domain import Domain
from .errors import ConfigError, InstabilityError
from .floe_field import initial_floes, load_coast
from .output import OutputWriter
from .plugin import build_plugin
from .state import FloeState

log = logging.getLogger("floesim")


@dataclass
class RunSummary:
    steps: int
    floes: int
    wall_seconds: float
    output_path: str | None
    notes: list[str] = field(default_factory=list)  # lines from the core and the plugins' floesim_report

    def __str__(self) -> str:
        rate = self.steps / self.wall_seconds if self.wall_seconds > 0 else float("inf")
        line = (f"floesim: {self.steps} steps, {self.floes} floes, {self.wall_seconds:.1f} s wall "
                f"({rate:.0f} steps/s), output: {self.output_path}")
        return "\n".join([line] + [f"floesim: {note}" for note in self.notes])


class Simulation:
    """A configured floesim run.

    Build one with :meth:`from_config` (a composed config, see
    :func:`floesim.compose`), then :meth:`run`.  ``output_path=None`` and a
    config with ``output.path: null`` write ``./floesim.zarr``;
    ``output=False`` writes nothing (tests, benchmarks).
    """

    def __init__(self, cfg: DictConfig, *, state: FloeState | None = None, output: bool = True,
                 output_dir: str | Path | None = None):
        self.config = cfg
        self.core: CoreConfig = check_core(cfg)
        run = self.core.run
        self.clock = Clock(dt=run.dt)
        self.substeps = Substeps(run.substeps, run.max_substeps)
        self.domain = Domain.from_config(self.core.domain)
        self.seed = run.seed
        self.pm = pluggy.PluginManager(hookspecs.PROJECT)
        self.pm.add_hookspecs(hookspecs)
        self.plugins = []
        self.schedules = {}
        for key, node in pipeline_entries(cfg):
            plugin, schedule = build_plugin(key, node)
            self.plugins.append(plugin)
            self.schedules[key] = schedule
        # pluggy calls the last-registered plugin first: register in reverse pipeline order.
        for plugin in reversed(self.plugins):
            self.pm.register(plugin, name=plugin.key)
        self._check_hooks()
        self._callers = {}
        self.state = state if state is not None else FloeState(self.core.ice.density)
        if self.state.ice_density != self.core.ice.density:
            raise ConfigError(f"ice.density: {self.core.ice.density} differs from the given state's "
                              f"{self.state.ice_density} (its masses were computed with that)")
        for specs in self.pm.hook.floesim_state_fields():
            for spec in specs or ():
                self.state.declare(spec)
        if state is None:
            initial_floes(self.state, self.core.floes, self.domain, self.rng_for("floes"))
        self.coast = load_coast(self.core.coast.source)
        self.writer = None
        self.output_path = None
        if output:
            self.output_path = self._resolve_output_path(output_dir)
            self.writer = OutputWriter(self.output_path, config_yaml=OmegaConf.to_yaml(cfg, resolve=True),
                                       buffer=self.core.output.buffer, overwrite=self.core.output.overwrite,
                                       attrs={"pipeline": ", ".join(p.key for p in self.plugins)})
        self.pm.hook.floesim_initialize(simulation=self)
        self._check_stable_dt()

    @classmethod
    def from_config(cls, cfg: DictConfig, **kwargs) -> "Simulation":
        return cls(cfg, **kwargs)

    # ------------------------------------------------------------- set-up
    def rng_for(self, name: str) -> np.random.Generator:
        """An independent random generator for ``name``, fixed by ``run.seed``.

        Streams are keyed by name, so adding a process does not change the
        random numbers another process draws.
        """
        return np.random.default_rng([self.seed, zlib.crc32(name.encode())])

    def _resolve_output_path(self, output_dir) -> Path:
        path = self.core.output.path
        if path is None:
            return Path(output_dir or ".") / "floesim.zarr"
        return Path(path)

    def _check_hooks(self) -> None:
        integrators = [p.key for p in self.plugins if hasattr(p, "floesim_integrate")]
        if len(integrators) > 1:
            raise ConfigError(f"pipeline: more than one integrator ({', '.join(integrators)}); keep one")
        for key in integrators:
            schedule = self.schedules[key]
            if not (isinstance(schedule, IterationInterval) and schedule.n == 1):
                raise ConfigError(f"{key}.every: an integrator runs every step (every: 1), got {schedule!r}")
        owners = {}
        for p in self.plugins:
            for name in getattr(p, "owns", ()):
                if name in owners:
                    raise ConfigError(f"{p.key}: writes {name!r}, already owned by {owners[name]}")
                owners[name] = p.key

    def stable_dt(self) -> float:
        """Smallest stable time step (s) the plugins report for the current state (inf if none)."""
        bounds = [b for b in self.pm.hook.floesim_stable_dt(state=self.state) if b is not None]
        return min(bounds, default=math.inf)

    def _check_stable_dt(self) -> None:
        if self.substeps.auto:
            return  # each step is split to the bound
        bound = self.stable_dt()
        if self.clock.dt > bound:
            log.warning("run.dt = %g s exceeds the stable bound %.3g s of the initial state", self.clock.dt, bound)

    def describe(self) -> str:
        """The pipeline with each plugin's schedule, as printed at start."""
        lines = [f"floesim pipeline ({len(self.plugins)} processes, dt = {self.clock.dt:g} s):"]
        for p in self.plugins:
            hooks = sorted(h.replace("floesim_", "") for h in dir(p) if h.startswith("floesim_"))
            lines.append(f"  {p.key:<14} {type(p).__name__:<22} {self.schedules[p.key]!r:<24} {', '.join(hooks)}")
        return "\n".join(lines)

    def report(self) -> list[str]:
        """End-of-run lines: the core's sub-stepping, then each plugin's ``floesim_report``."""
        lines = self.substeps.report()
        for plugin_lines in self.pm.hook.floesim_report(simulation=self):
            lines.extend(plugin_lines or ())
        return lines

    # ------------------------------------------------------------ stepping
    def step(self) -> None:
        """Advance the simulation by one time step ``clock.dt``."""
        state, clock = self.state, self.clock
        # Schedules see the step being taken: "every: 3" runs on steps 3, 6, 9 ...
        ending = Clock(time=clock.time + clock.dt, iteration=clock.iteration + 1, dt=clock.dt)
        due = frozenset(p.key for p in self.plugins if self.schedules[p.key](ending))
        callers = self._due_callers(due)
        substeps = self.substeps.choose(clock, self.stable_dt)
        sub = clock if substeps == 1 else Clock(time=clock.time, iteration=clock.iteration, dt=clock.dt / substeps)
        for k in range(substeps):
            sub.time = clock.time + k * sub.dt
            state.force_x[:] = 0.0
            state.force_y[:] = 0.0
            state.torque[:] = 0.0
            callers["floesim_add_forces"](state=state, clock=sub)
            callers["floesim_integrate"](state=state, clock=sub)
        clock.tick()
        callers["floesim_constrain"](state=state, clock=clock)
        self.check_stability()
        callers["floesim_process"](state=state, clock=clock)
        if self.writer is not None and clock.iteration % self.core.output.every == 0:
            self.write_output()

    def _due_callers(self, due: frozenset) -> dict:
        callers = self._callers.get(due)
        if callers is None:
            not_due = [p for p in self.plugins if p.key not in due]
            callers = {name: self.pm.subset_hook_caller(name, remove_plugins=not_due)
                       for name in ("floesim_add_forces", "floesim_integrate", "floesim_constrain",
                                    "floesim_process")}
            self._callers[due] = callers
        return callers

    def check_stability(self) -> None:
        """Stop with :class:`InstabilityError` on non-finite state or runaway speed."""
        s = self.state
        speed2 = s.u * s.u + s.v * s.v
        vmax = self.core.run.max_speed
        finite = np.isfinite(s.x) & np.isfinite(s.y) & np.isfinite(speed2) & np.isfinite(s.omega) & np.isfinite(s.alpha)
        bad = ~finite | (speed2 > vmax * vmax) | (np.abs(s.omega) * s.rmax > vmax)
        if bad.any():
            ids = s.id[bad]
            rows = np.flatnonzero(bad)[:5]
            detail = ", ".join(f"floe {s.id[r]}: |U|={math.sqrt(speed2[r]) if np.isfinite(speed2[r]) else float('nan'):.3g} m/s, "
                               f"omega*rmax={abs(s.omega[r]) * s.rmax[r]:.3g} m/s" for r in rows)
            raise InstabilityError(
                f"unstable at step {self.clock.iteration} (t = {self.clock.time:g} s): {ids.size} floe(s) "
                f"non-finite or faster than run.max_speed = {vmax:g} m/s [{detail}]; "
                f"reduce run.dt or check forcing", step=self.clock.iteration, time=self.clock.time, floe_ids=ids)

    def write_output(self) -> None:
        extra = {}
        for fields in self.pm.hook.floesim_diagnostics(state=self.state, clock=self.clock):
            extra.update(fields or {})
        summary = {}
        for scalars in self.pm.hook.floesim_summary(state=self.state, clock=self.clock):
            summary.update(scalars or {})
        summary.update(self.substeps.summary())
        self.writer.record(self.state, self.clock, extra=extra, summary=summary)

    def run(self, steps: int | None = None, *, progress: bool | None = None) -> RunSummary:
        """Run ``steps`` steps (default ``run.steps``); the output is flushed even on error."""
        steps = self.core.run.steps if steps is None else int(steps)
        if progress is None:
            progress = self.core.run.progress if self.core.run.progress is not None else sys.stderr.isatty()
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=steps, unit="step", dynamic_ncols=True, file=sys.stderr)
        start = wallclock.perf_counter()
        if self.writer is not None and self.clock.iteration == 0:
            self.write_output()
        try:
            for k in range(steps):
                self.step()
                if bar is not None and (k % 10 == 9 or k == steps - 1):
                    bar.update(k + 1 - bar.n)
                    bar.set_postfix_str(f"t={_format_time(self.clock.time)} floes={self.state.n}", refresh=False)
        finally:
            if bar is not None:
                bar.close()
            self.close()
        return RunSummary(steps, self.state.n, wallclock.perf_counter() - start,
                          str(self.output_path) if self.output_path else None, notes=self.report())

    # ---------------------------------------------------------- checkpoints
    def checkpoint(self, path) -> None:
        """Write everything needed to continue this run bit-for-bit to ``path``.

        The floe state (AB2 history and plugin fields included), clock,
        domain (moving walls), schedules and every plugin's own data (its
        random generator, quadrature points, spring displacements, ring
        buffers …) go into one pickle, so shared references survive.
        """
        payload = {
            "floesim_version": __version__,
            "config": OmegaConf.to_yaml(self.config, resolve=True),
            "state": self.state, "clock": self.clock, "domain": self.domain,
            "schedules": self.schedules,
            "plugins": {p.key: p.__dict__ for p in self.plugins},
        }
        with open(path, "wb") as fh:
            pickle.dump(payload, fh, protocol=pickle.HIGHEST_PROTOCOL)

    @classmethod
    def restore(cls, path, **kwargs) -> "Simulation":
        """Continue a run from :meth:`checkpoint` (``output=...`` as for a new run)."""
        with open(path, "rb") as fh:
            payload = pickle.load(fh)
        cfg = OmegaConf.create(payload["config"])
        sim = cls(cfg, state=payload["state"], **kwargs)
        sim.clock, sim.domain = payload["clock"], payload["domain"]
        sim.schedules = payload["schedules"]
        for plugin in sim.plugins:
            plugin.__dict__.update(payload["plugins"][plugin.key])
        return sim

    def close(self) -> None:
        """Finalize the plugins (they may add store attributes), then flush and close the store."""
        try:
            self.pm.hook.floesim_finalize(simulation=self)
        finally:
            if self.writer is not None:
                self.writer.set_attrs(final_iteration=self.clock.iteration, final_time=self.clock.time)
                self.writer.close()


def _format_time(seconds: float) -> str:
    if seconds < 3600:
        return f"{seconds / 60:.1f}min"
    if seconds < 86400 * 2:
        return f"{seconds / 3600:.2f}h"
    return f"{seconds / 86400:.2f}d"
