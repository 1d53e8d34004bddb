"""The core stepper: builds the state and plugins from a config and runs them.

``Simulation`` knows no particular process.  It owns the floe state, the
clock, the domain, the random generators and the output writer, and calls
the hooks of :mod:`floesim.engine.hookspecs` once per phase per step on the plugins
that are due.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import sys
import time as wallclock
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np
import pluggy
from omegaconf import DictConfig, OmegaConf

from floesim import __version__
from floesim.engine import hookspecs
from floesim.engine.checkpoint import (CHECKPOINT_FORMAT, load_plugin_states, plugin_states, read_checkpoint,
                                       resume_overrides, write_checkpoint)
from floesim.engine.config import CoreConfig, check_core, pipeline_entries
from floesim.engine.plugin import build_plugin
from floesim.engine.products import ProductBoard, check_fields
from floesim.engine.threads import ThreadChooser
from floesim.errors import ConfigError, InstabilityError
from floesim.geometry.spatial_order import morton_order
from floesim.io.output import OutputWriter
from floesim.model.clock import NO_BOUND, Clock, IterationInterval, StableBound, Substeps
from floesim.model.domain import Domain
from floesim.model.floe_field import initial_floes, load_coast
from floesim.model.forcing import Forcing
from floesim.model.obstacles import Obstacles
from floesim.model.state import FloeState

log = logging.getLogger("floesim")


@dataclass
class RunSummary:
    """What :meth:`Simulation.run` did; ``str()`` is one line, plus a line per note."""

    steps: int
    floes: int
    wall_seconds: float
    output_path: str | None
    notes: list[str] = field(default_factory=list)  # what needs attention: the plugins' floesim_report
    details: list[str] = field(default_factory=list)  # the rest (sub-step counts), shown by format(verbose=True)

    def __str__(self) -> str:
        return self.format()

    def format(self, verbose: bool = False) -> str:
        """The summary line, then the details (``verbose``) and the notes, one per line."""
        rate = self.steps / self.wall_seconds if self.wall_seconds > 0 else float("inf")
        line = (f"floesim: {self.steps} steps, {self.floes} floes, {self.wall_seconds:.1f} s wall "
                f"({rate:.0f} steps/s), output: {self.output_path}")
        extra = [*self.details, *self.notes] if verbose else self.notes
        return "\n".join([line] + [f"floesim: {note}" for note in extra])


class Simulation:
    """A configured floesim run.

    Build one with :meth:`from_config` (a composed config, see
    :func:`floesim.compose`), then :meth:`run`.  ``output_path=None`` and a
    config with ``output.path: null`` write ``./floesim.zarr``;
    ``output=False`` writes nothing (tests, benchmarks).
    """

    def __init__(self, cfg: DictConfig, *, state: FloeState | None = None, output: bool = True,
                 output_dir: str | Path | None = None, _writer: OutputWriter | None = None):
        self.config = cfg
        self.core: CoreConfig = check_core(cfg)
        run = self.core.run
        if run.resume:
            raise ConfigError(f"run.resume: {run.resume!r} is continued by floesim.Simulation.restore(path) "
                              f"(or the floesim command), not by Simulation(cfg)")
        self.threads = _set_threads(run.threads)
        self.clock = Clock(dt=run.dt)
        self.substeps = Substeps(run.substeps, run.max_substeps, run.substeps_headroom)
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
        for specs in self.pm.hook.floesim_state_fields(clock=self.clock):
            for spec in specs or ():
                self.state.declare(spec)
        self.coast = load_coast(self.core.coast.source)
        self.obstacles = Obstacles(self.domain, self.coast)
        self.forcing = Forcing(cfg, self.domain)
        # The floes come from the ``floes`` config (not given, not restored): start-up checks apply.
        self.floes_from_config = state is None
        if state is None:
            initial_floes(self.state, self.core.floes, self.domain, self.rng_for("floes"), self.coast)
        self.writer = _writer
        self.output_path = None if _writer is None else _writer.path
        self.last_checkpoint: tuple[Path, int] | None = None  # (path, step), see checkpoint_path()
        self._last_record_iteration = None
        if output and _writer is None:
            self.output_path = self._resolve_output_path(output_dir)
            self.writer = OutputWriter(self.output_path, config_yaml=OmegaConf.to_yaml(cfg, resolve=True),
                                       buffer=self.core.output.buffer, overwrite=self.core.output.overwrite,
                                       flush_seconds=self.core.output.flush_seconds, attrs=self._store_attrs())
        try:
            if output and _writer is None:
                self.writer.write_coast(*self.coast)
            # The processes' contracts: products handed over, floe fields present (ConfigError otherwise).
            self.products = ProductBoard.build(self)
            check_fields(self.plugins, self.state)
            self.pm.hook.floesim_initialize(simulation=self)
            self._check_stable_dt()
        except BaseException:
            if self.writer is not None:
                self.writer.discard()  # a failed start leaves no store behind (a replaced one comes back)
            raise
        if self.writer is not None:
            self.writer.commit()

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

    def _store_attrs(self) -> dict:
        return {"pipeline": ", ".join(p.key for p in self.plugins)}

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

    def stable_dt(self) -> float:
        """Smallest stable time step (s) the plugins report for the current state (inf if none)."""
        return self.stable_bound().dt

    def stable_bound(self) -> StableBound:
        """The smallest stable bound the plugins report for the current state, with the floes and
        the cause that set it (a :class:`~floesim.model.clock.StableBound`; ``dt`` inf if none)."""
        bounds = [StableBound.of(b) for b in self.pm.hook.floesim_stable_dt(state=self.state, clock=self.clock)]
        # (NaN after any number: a non-finite floe is the instability guard's to name, after the step.)
        return min((b for b in bounds if b is not None), key=lambda b: (b.dt != b.dt, b.dt), default=NO_BOUND)

    def _check_stable_dt(self) -> None:
        if self.substeps.auto:
            return  # each step is split to the bound
        bound = self.stable_dt()
        if self.clock.dt > bound:
            log.warning("run.dt = %g s exceeds the stable bound %.3g s of the initial state", self.clock.dt, bound)

    def headline(self, scene: str | None = None) -> str:
        """The one line printed at the start of a run: scene, floes, processes, steps and
        where the output goes, e.g. ``floesim: scene winter, 100 floes, 14 processes,
        302400 steps of 10 s -> outputs/.../floesim.zarr``."""
        run = self.core.run
        notes = [f"steps {self.clock.iteration + 1} to {run.steps}"] if self.clock.iteration else []
        notes += ["auto sub-steps"] if self.substeps.auto else []
        steps = f"{run.steps - self.clock.iteration} steps of {self.clock.dt:g} s"
        steps += f" ({', '.join(notes)})" if notes else ""
        where = f" -> {_display_path(self.output_path)}" if self.output_path is not None else ", no output"
        what = f"scene {scene}, " if scene else ""
        return f"floesim: {what}{self.state.n} floes, {len(self.plugins)} processes, {steps}{where}"

    def describe(self) -> str:
        """The pipeline: each process with its plugin, schedule and hooks, then the products handed
        from process to process and the floe fields each writes (``floesim -v``)."""
        rows = [(p.key, type(p).__name__, repr(self.schedules[p.key]),
                 ", ".join(sorted(h.replace("floesim_", "") for h in dir(p) if h.startswith("floesim_"))))
                for p in self.plugins]
        widths = [max((len(r[k]) for r in rows), default=0) for k in range(3)]
        lines = [f"floesim pipeline ({len(self.plugins)} processes, dt = {self.clock.dt:g} s):"]
        lines += [f"  {a:<{widths[0]}}  {b:<{widths[1]}}  {c:<{widths[2]}}  {d}" for a, b, c, d in rows]
        products = self.products.table()
        if products:
            width = max(len(name) for name, _, _ in products)
            lines.append("products (provider -> consumers):")
            lines += [f"  {name:<{width}}  {provider} -> {users}" for name, provider, users in products]
        writers = {name: p.key for p in self.plugins for name in getattr(p, "writes", ()) if name in self.state.fields}
        if writers:
            width = max(len(name) for name in writers)
            lines.append("floe fields (writer -> readers):")
            for name, key in writers.items():
                readers = ", ".join(p.key for p in self.plugins if name in getattr(p, "reads", ())) or "-"
                lines.append(f"  {name:<{width}}  {key} -> {readers}")
        return "\n".join(lines)

    def report(self) -> list[str]:
        """End-of-run lines that need attention: each plugin's ``floesim_report``."""
        lines = []
        for plugin_lines in self.pm.hook.floesim_report(simulation=self):
            lines.extend(plugin_lines or ())
        return lines

    # ------------------------------------------------------------ stepping
    def step(self) -> None:
        """Advance the simulation by one time step ``clock.dt``."""
        state, clock = self.state, self.clock
        run = self.core.run
        if run.sort_every and clock.iteration % run.sort_every == 0 and state.n >= max(run.sort_min_floes, 2):
            self._sort_rows()
        # Schedules see the step being taken: "every: 3" runs on steps 3, 6, 9 ...
        ending = Clock(time=clock.time + clock.dt, iteration=clock.iteration + 1, dt=clock.dt)
        due = frozenset(p.key for p in self.plugins if self.schedules[p.key](ending))
        callers = self._due_callers(due)
        substeps = self.substeps.choose(clock, self.stable_bound)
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
        if callers["floesim_process"].get_hookimpls():
            callers["floesim_before_processes"](state=state, clock=clock)
            callers["floesim_process"](state=state, clock=clock)
            callers["floesim_after_processes"](state=state, clock=clock)
        if self.writer is not None and clock.iteration % self.core.output.every == 0:
            self.write_output()

    def _sort_rows(self) -> None:
        """Floe rows in Z-order of the centroids (``run.sort_every``, see :mod:`floesim.geometry.spatial_order`)."""
        order = morton_order(self.state.x, self.state.y)
        if not np.array_equal(order, np.arange(order.shape[0])):
            self.state.reorder(order)

    def _due_callers(self, due: frozenset) -> dict:
        callers = self._callers.get(due)
        if callers is None:
            not_due = [p for p in self.plugins if p.key not in due]
            callers = {name: self.pm.subset_hook_caller(name, remove_plugins=not_due)
                       for name in ("floesim_add_forces", "floesim_integrate", "floesim_constrain",
                                    "floesim_before_processes", "floesim_process", "floesim_after_processes")}
            self._callers[due] = callers
        return callers

    def check_stability(self) -> None:
        """Stop with :class:`InstabilityError` on a non-finite state, runaway speed or a
        non-positive thickness, area or mass."""
        s = self.state
        vmax = self.core.run.max_speed
        if not _any_unstable(s.x, s.y, s.u, s.v, s.omega, s.alpha, s.h, s.area, s.mass, s.rmax, float(vmax)):
            return
        speed2 = s.u * s.u + s.v * s.v
        finite = (np.isfinite(s.x) & np.isfinite(s.y) & np.isfinite(speed2) & np.isfinite(s.omega)
                  & np.isfinite(s.alpha))
        # NaN fails every comparison, so a non-finite h, area or mass lands here too.
        positive = (s.h > 0) & (s.area > 0) & (s.mass > 0) & np.isfinite(s.h) & np.isfinite(s.mass)
        bad = ~finite | ~positive | (speed2 > vmax * vmax) | (np.abs(s.omega) * s.rmax > vmax)
        if bad.any():
            ids = s.id[bad]
            rows = np.flatnonzero(bad)[:5]
            detail = ", ".join(f"floe {s.id[r]}: |U|={math.sqrt(speed2[r]) if np.isfinite(speed2[r]) else float('nan'):.3g} m/s, "
                               f"omega*rmax={abs(s.omega[r]) * s.rmax[r]:.3g} m/s, h={s.h[r]:.3g} m, "
                               f"area={s.area[r]:.3g} m2, mass={s.mass[r]:.3g} kg" for r in rows)
            raise InstabilityError(
                f"unstable at step {self.clock.iteration} (t = {self.clock.time:g} s): {ids.size} floe(s) "
                f"non-finite, with non-positive thickness/area/mass, or faster than run.max_speed = {vmax:g} m/s "
                f"[{detail}]; {self._instability_remedy()}", step=self.clock.iteration, time=self.clock.time,
                floe_ids=ids)

    def _instability_remedy(self) -> str:
        if self.substeps.auto:
            return ("the sub-steps met the stable bound of each step's start: lower run.substeps_headroom "
                    f"(now {self.substeps.headroom:g}) or collision.stable_dt_safety, or check the forcing")
        return "lower run.dt or use run.substeps=auto, or check the forcing"

    def _internal_error(self, err: Exception, step: int) -> InstabilityError:
        """An exception a plugin or kernel raised mid-step, as a run error naming the step and
        the floes whose state is not finite (usually the cause)."""
        s = self.state
        values = [s.x, s.y, s.u, s.v, s.omega, s.alpha, s.h, s.area, s.mass]
        finite = np.logical_and.reduce([np.isfinite(a) for a in values]) if s.n else np.zeros(0, bool)
        ids = s.id[~finite]
        floes = (f"non-finite floe(s) {', '.join(map(str, ids[:10]))}{' ...' if ids.size > 10 else ''}"
                 if ids.size else "every floe's state is finite")
        return InstabilityError(
            f"internal error at step {step} (t = {self.clock.time:g} s): {type(err).__name__}: {err} "
            f"[{floes}]; the store holds every record before it", step=step, time=self.clock.time, floe_ids=ids)

    def write_output(self) -> None:
        extra = {}
        for fields in self.pm.hook.floesim_diagnostics(state=self.state, clock=self.clock):
            extra.update(fields or {})
        summary = {}
        for scalars in self.pm.hook.floesim_summary(state=self.state, clock=self.clock):
            summary.update(scalars or {})
        summary.update(self.substeps.summary())
        self.writer.record(self.state, self.clock, extra=extra, summary=summary)
        self._last_record_iteration = self.clock.iteration

    def run(self, steps: int | None = None, *, progress: bool | None = None) -> RunSummary:
        """Run to step ``run.steps`` (a total: a restored run finishes the same run), or
        ``steps`` more steps; the last step is always recorded and the output is flushed
        even on error.

        An exception other than an :class:`InstabilityError` or a :class:`ConfigError` (a
        kernel meeting a NaN, a plugin bug, a process making an invalid floe) stops the run
        as an :class:`InstabilityError` naming the step and floes.
        """
        if steps is None:
            steps = self.core.run.steps - self.clock.iteration
            if steps < 0:
                raise ConfigError(f"run.steps: {self.core.run.steps} is before the current step "
                                  f"{self.clock.iteration} (run.steps counts from t = 0)")
        steps = int(steps)
        if progress is None:
            progress = self.core.run.progress if self.core.run.progress is not None else sys.stderr.isatty()
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=steps, unit="step", dynamic_ncols=True, file=sys.stderr)
        start = wallclock.perf_counter()
        checkpoint_every = self.core.run.checkpoint_every
        checkpoint_wall = self._checkpoint_wall()
        next_wall_checkpoint = wallclock.monotonic() + checkpoint_wall if checkpoint_wall else math.inf
        try:
            if self.writer is not None and self.writer.times_taken == 0:
                self.write_output()  # the first state of a store (t = 0, or a restored run's new store)
            first = self.clock.iteration + 1
            for k in range(steps):
                try:
                    if self.threads is not None:
                        self.threads.before_step()
                    self.step()
                    if self.threads is not None:
                        self.threads.after_step()
                except (InstabilityError, ConfigError):
                    raise
                except Exception as err:  # a FloeError too: a process made an invalid floe mid-run
                    if _interrupted(err):
                        raise KeyboardInterrupt from None
                    raise self._internal_error(err, first + k) from err
                if self.writer is not None:
                    self.writer.flush_if_due()
                if ((checkpoint_every and self.clock.iteration % checkpoint_every == 0)
                        or wallclock.monotonic() >= next_wall_checkpoint):
                    self.checkpoint(self.checkpoint_path())
                    if checkpoint_wall:
                        next_wall_checkpoint = wallclock.monotonic() + checkpoint_wall
                if bar is not None and (k % 10 == 9 or k == steps - 1):
                    bar.update(k + 1 - bar.n)
                    bar.set_postfix_str(f"t={_format_time(self.clock.time)} floes={self.state.n}", refresh=False)
            if self.writer is not None and self._last_record_iteration != self.clock.iteration:
                self.write_output()  # the last step of a run is always recorded
        finally:
            if bar is not None:
                bar.close()
            self.close()
        return RunSummary(steps, self.state.n, wallclock.perf_counter() - start,
                          str(self.output_path) if self.output_path else None, notes=self.report(),
                          details=self.substeps.report() + ([self.threads.report()] if self.threads else []))

    # ---------------------------------------------------------- checkpoints
    def checkpoint_path(self) -> Path:
        """Where :meth:`run` checkpoints: ``run.checkpoint_path``, else beside the store
        (``<store stem>.ckpt``), else ``./floesim.ckpt``.

        :meth:`run` checkpoints every ``run.checkpoint_every`` steps and every
        ``run.checkpoint_wall`` seconds of wall time (600 by default), whichever comes
        first; a run without a store checkpoints by wall time only if
        ``run.checkpoint_path`` is set.  ``last_checkpoint`` is ``(path, step)`` of the
        newest complete checkpoint of this run (for a restored run, at first the one it
        was restored from), or None.
        """
        if self.core.run.checkpoint_path:
            return Path(self.core.run.checkpoint_path)
        if self.output_path is not None:
            return Path(self.output_path).with_suffix(".ckpt")
        return Path("floesim.ckpt")

    def _checkpoint_wall(self) -> float:
        """Seconds of wall time between :meth:`run`'s checkpoints (0: none)."""
        if self.writer is None and not self.core.run.checkpoint_path:
            return 0.0  # tests and benchmarks without a store leave no files behind
        return float(self.core.run.checkpoint_wall)

    def checkpoint(self, path) -> None:
        """Write everything needed to continue this run bit-for-bit to ``path``.

        What is saved is explicit: the floe state (AB2 history and plugin
        fields included), the clock, the domain's walls, the schedules, the
        sub-step counters, each process's :meth:`~floesim.Plugin.state_dict`
        (its random generator, counters, spring displacements, ring buffers …;
        under its class name and ``state_version``) and the store's position
        (flushed first).  A process's other attributes are rebuilt by its
        ``floesim_initialize`` on restore, so they are free to change between
        versions.  A small header (format, floesim version, step) is pickled
        before the payload, so :meth:`restore` can refuse a checkpoint of
        another format before reading it.
        The file is written beside ``path`` and renamed over it, so a run
        killed mid-checkpoint leaves the previous checkpoint intact; the
        checkpoint it replaces is kept as ``<path>.prev`` (so a run restored from
        ``path`` keeps its starting point until its second checkpoint).
        """
        path = Path(path)
        header = {"format": CHECKPOINT_FORMAT, "floesim_version": __version__,
                  "step": self.clock.iteration, "time": self.clock.time}
        payload = {
            "config": OmegaConf.to_yaml(self.config, resolve=True),
            "state": self.state, "clock": self.clock.state_dict(), "domain": dataclasses.asdict(self.domain),
            "schedules": {key: schedule.state_dict() for key, schedule in self.schedules.items()},
            "substeps": dict(vars(self.substeps)),
            "plugins": plugin_states(self.plugins, self._shared_objects()),
            "output": None if self.writer is None else {**self.writer.position(),
                                                         "last_record_iteration": self._last_record_iteration},
        }
        write_checkpoint(path, header, payload)
        self.last_checkpoint = (path, self.clock.iteration)

    def _shared_objects(self) -> set:
        """ids of the objects the simulation builds and the processes share (never a process's
        own checkpoint state)."""
        objects = [self, self.state, self.clock, self.domain, self.obstacles, self.forcing,
                   *self.products.objects()]
        return {id(obj) for obj in objects}

    @classmethod
    def restore(cls, path, *, overrides=None, output: bool = True, output_path=None,
                output_dir=None) -> "Simulation":
        """Continue a run from :meth:`checkpoint` with the config it was written with.

        :param overrides: ``["run.steps=7200", ...]`` or a dict; only the run-control keys
            :data:`~floesim.engine.checkpoint.RESUME_KEYS` may change (``output.path`` is ``output_path``)
        :param output_path: a new store for the restored run (a copy of the checkpoint's
            store up to the checkpoint, then continued); default: continue the
            checkpoint's store in place, cutting what was written after the checkpoint
        :param output_dir: as ``output_path = output_dir / "floesim.zarr"``
        :param output: False writes nothing

        ``run.steps`` stays the total step count of the run, so :meth:`run` finishes it.
        """
        header, payload = read_checkpoint(Path(path))
        cfg = OmegaConf.create(payload["config"])
        for key, value in resume_overrides(overrides):
            if key == "output.path":
                output_path = value if output_path is None else output_path
                continue
            OmegaConf.update(cfg, key, value, merge=False)
        core = check_core(cfg)
        writer = None
        if output:
            position = payload["output"]
            if output_path is None and output_dir is not None:
                output_path = Path(output_dir) / "floesim.zarr"
            if output_path is not None:
                OmegaConf.update(cfg, "output.path", str(output_path), merge=False)
            yaml = OmegaConf.to_yaml(cfg, resolve=True)
            common = dict(config_yaml=yaml, buffer=core.output.buffer, flush_seconds=core.output.flush_seconds)
            if position is not None:
                writer = OutputWriter.reopen(position, path=output_path, **common)
            elif output_path is not None:
                writer = OutputWriter(output_path, overwrite=core.output.overwrite, **common)
                writer.write_coast(*load_coast(core.coast.source))
            else:
                raise ConfigError(f"output.path: checkpoint {path} has no store (its run wrote none); "
                                  f"name one for the restored run (output_path=...)")
        try:
            sim = cls(cfg, state=payload["state"], output=False, _writer=writer)
            sim._load_state(payload, path)
        except BaseException:
            if writer is not None:
                writer.discard()  # a failed resume leaves no copy of the store behind
            raise
        if writer is not None:
            sim._last_record_iteration = (payload["output"] or {}).get("last_record_iteration")
            sim.writer.set_attrs(**sim._store_attrs())
        sim.last_checkpoint = (Path(path), header["step"])
        log.debug("restored %s at step %d (t = %g s)", path, header["step"], header["time"])
        return sim

    def _load_state(self, payload, path) -> None:
        """Put a checkpoint's state into this freshly built simulation (objects updated in place,
        so the references the processes took at start stay valid)."""
        self.clock.load_state_dict(payload["clock"])
        for name, value in payload["domain"].items():
            setattr(self.domain, name, value)
        for key, schedule in self.schedules.items():
            schedule.load_state_dict(payload["schedules"][key])
        vars(self.substeps).update(payload["substeps"])
        load_plugin_states(self.plugins, payload["plugins"], path)

    def close(self) -> None:
        """Finalize the plugins (they may add store attributes), then flush and close the store."""
        try:
            self.pm.hook.floesim_finalize(simulation=self)
        finally:
            if self.writer is not None:
                self.writer.set_attrs(final_iteration=self.clock.iteration, final_time=self.clock.time)
                self.writer.close()


@numba.njit(cache=True)
def _any_unstable(x, y, u, v, omega, alpha, h, area, mass, rmax, vmax):
    """One pass of :meth:`Simulation.check_stability`'s test: is any floe bad?"""
    for i in range(x.shape[0]):
        speed2 = u[i] * u[i] + v[i] * v[i]
        if not (np.isfinite(x[i]) and np.isfinite(y[i]) and np.isfinite(speed2) and np.isfinite(omega[i])
                and np.isfinite(alpha[i])):
            return True
        if not (h[i] > 0 and area[i] > 0 and mass[i] > 0 and np.isfinite(h[i]) and np.isfinite(mass[i])):
            return True
        if speed2 > vmax * vmax or abs(omega[i]) * rmax[i] > vmax:
            return True
    return False


def _set_threads(threads: int | None):
    """Apply ``run.threads`` to numba's parallel kernels; return the :class:`ThreadChooser` of
    ``run.threads: null`` (None when the count is fixed, or numba has one thread).

    The kernels give bit-identical results for any thread count: every parallel
    iteration writes only its own rows and compaction runs in a fixed order.
    """
    import numba

    most = numba.config.NUMBA_NUM_THREADS
    if threads is None:
        numba.set_num_threads(most)
        return ThreadChooser(most, numba.set_num_threads) if most > 1 else None
    if threads > most:
        raise ConfigError(f"run.threads: {threads} exceeds the {most} threads numba was started with "
                          f"(NUMBA_NUM_THREADS)")
    numba.set_num_threads(threads)
    return None


def _display_path(path) -> str:
    """``path`` relative to the working directory when inside it, else absolute."""
    path = Path(path).absolute()
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _format_time(seconds: float) -> str:
    if seconds < 3600:
        return f"{seconds / 60:.1f}min"
    if seconds < 86400 * 2:
        return f"{seconds / 3600:.2f}h"
    return f"{seconds / 86400:.2f}d"


def _interrupted(err: BaseException) -> bool:
    """Whether ``err`` stands for a Ctrl-C or SIGTERM: a KeyboardInterrupt raised while a compiled
    kernel ran comes back as the SystemError of a result returned with an exception set."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False
