"""Model clock and schedules.

A schedule is a callable ``schedule(clock) -> bool`` telling whether something
is due at the clock's current step; schedules carry their own state so a run
can be checkpointed and restarted (``state_dict`` / ``load_state_dict``).
A plugin's ``every:`` in config becomes its schedule through :func:`schedule_from`:
an integer is a number of steps, a string with a unit (``"600s"``, ``"30min"``,
``"6h"``, ``"1d"``) is an interval of model time.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from floesim.errors import ConfigError


@dataclass
class Clock:
    """Model time ``time`` (s), completed step count ``iteration`` and step ``dt`` (s)."""

    time: float = 0.0
    iteration: int = 0
    dt: float = 10.0
    start_time: float = 0.0

    def tick(self) -> None:
        self.iteration += 1
        # Multiply rather than accumulate: no drift of time over long runs.
        self.time = self.start_time + self.iteration * self.dt

    def state_dict(self) -> dict:
        return {"time": self.time, "iteration": self.iteration, "dt": self.dt, "start_time": self.start_time}

    def load_state_dict(self, d: dict) -> None:
        self.time, self.iteration = float(d["time"]), int(d["iteration"])
        self.dt, self.start_time = float(d["dt"]), float(d["start_time"])


@dataclass(frozen=True)
class StableBound:
    """A stable time step bound and what sets it (a plugin's ``floesim_stable_dt`` answer).

    ``dt`` (s) the bound; ``floe_ids`` the ids of the floes that set it (the two
    floes of the limiting contact, or one floe and a wall); ``cause`` what sets it,
    a phrase without the ids (``"collision: the contact of two floes"``);
    ``remedy`` the setting that would relax it (``"lower collision.E (softer
    contacts)"``).  The core names them when ``run.substeps=auto`` cannot meet
    the bound.
    """

    dt: float
    floe_ids: tuple = ()
    cause: str = ""
    remedy: str = ""

    @classmethod
    def of(cls, answer) -> "StableBound | None":
        """A plugin's answer (a ``StableBound``, a number of seconds or None) as a ``StableBound``."""
        if answer is None or isinstance(answer, StableBound):
            return answer
        return cls(float(answer))


NO_BOUND = StableBound(math.inf)


class Substeps:
    """How many equal force/integration sub-steps each step ``clock.dt`` takes.

    ``run.substeps`` an integer: that many, always.  ``"auto"``: per step, the
    fewest ``n`` with ``dt / n`` at or below the smallest stable bound the
    plugins report (:meth:`Simulation.stable_bound`: the contacts of the
    state and those that can form within the step, and drag), so ``run.dt`` is the largest step
    taken and steps, schedules and output times stay on the ``run.dt`` grid.
    The bound is that of the state at the step's start; contacts deepen
    within the step (a floe pushed flat against a moving wall: its chord
    grows and its bound shrinks by 5-10 % within a 2.5 s step of the
    compression scene), so ``headroom`` (< 1) scales the bound the sub-steps
    must meet.
    More than ``max_substeps`` stops the run (no silent cap) with an
    :class:`~floesim.errors.InstabilityError` naming the step, the bound, the
    floes that set it and what to change.  Counts are
    kept for ``/summary`` (per output interval) and the end-of-run line.
    """

    headroom = 0.9  # class default: checkpoints written before the attribute existed

    def __init__(self, setting, max_substeps: int = 1000, headroom: float = 0.9):
        self.auto = setting == "auto"
        self.fixed = 1 if self.auto else int(setting)
        self.max_substeps = int(max_substeps)
        self.headroom = float(headroom)
        self.steps = 0
        self.total = 0
        self.largest = 0
        self.interval_steps = 0
        self.interval_total = 0
        self.interval_largest = 0

    def choose(self, clock: Clock, stable_bound) -> int:
        """Sub-steps for the step starting at ``clock``; ``stable_bound()`` gives the bound
        (a :class:`StableBound`, or a number of seconds)."""
        n = self.fixed
        if self.auto:
            limit = StableBound.of(stable_bound()) or NO_BOUND
            bound = self.headroom * limit.dt
            # (A NaN bound comes from a non-finite floe, which the instability guard names after the step.)
            if bound <= 0:
                raise self._stop(clock, limit, f"the stable bound is {limit.dt:g} s{_set_by(limit)}, not a positive "
                                                f"time: check the mass, thickness and velocity of the floes named")
            if bound < clock.dt:
                n = math.ceil(clock.dt / bound * (1.0 - 1e-12))
                if n > self.max_substeps:
                    largest_dt = self.max_substeps * bound
                    remedy = f", or {limit.remedy}" if limit.remedy else ""
                    raise self._stop(clock, limit, (
                        f"run.substeps=auto needs {n} sub-steps of run.dt = {clock.dt:g} s, more than "
                        f"run.max_substeps = {self.max_substeps}: the stable bound is {limit.dt:.3g} s"
                        f"{_set_by(limit)}, and run.substeps_headroom = {self.headroom:g} keeps each sub-step "
                        f"within {bound:.3g} s; raise run.max_substeps to {n} or more, lower run.dt to "
                        f"{largest_dt:.3g} s or less{remedy}"))
        self.steps += 1
        self.total += n
        self.largest = max(self.largest, n)
        self.interval_steps += 1
        self.interval_total += n
        self.interval_largest = max(self.interval_largest, n)
        return n

    @staticmethod
    def _stop(clock: Clock, limit: StableBound, what: str):
        """The run-stopping error of the step starting at ``clock`` (naming the bound's floes)."""
        from floesim.errors import InstabilityError

        step = clock.iteration + 1
        return InstabilityError(f"step {step} (t = {clock.time:g} s): {what}", step=step, time=clock.time,
                                floe_ids=[int(i) for i in limit.floe_ids])

    def summary(self) -> dict:
        """``/summary`` scalars for the interval since the previous record (then reset)."""
        steps = max(self.interval_steps, 1)
        out = {
            "substeps_mean": (self.interval_total / steps, {
                "units": "1", "long_name": "mean sub-steps per step since the previous record"}),
            "substeps_max": (float(self.interval_largest), {
                "units": "1", "long_name": "largest sub-step count of a step since the previous record"}),
        }
        self.interval_steps = self.interval_total = self.interval_largest = 0
        return out

    def report(self) -> list[str]:
        if not self.auto or not self.steps:
            return []
        return [f"substeps auto: {self.total} sub-steps over {self.steps} steps "
                f"(mean {self.total / self.steps:.2f}, max {self.largest})"]


def _set_by(limit: StableBound) -> str:
    """`` set by <cause> (floes 12, 40)``, as much of it as ``limit`` says."""
    ids = [str(int(i)) for i in limit.floe_ids]
    floes = f"floe{'s' if len(ids) > 1 else ''} {', '.join(ids)}" if ids else ""
    if limit.cause and floes:
        return f" set by {limit.cause} ({floes})"
    if limit.cause or floes:
        return f" set by {limit.cause or floes}"
    return ""


class IterationInterval:
    """Due every ``n`` steps, at iterations ``offset, offset + n, ...``."""

    def __init__(self, n: int, offset: int = 0):
        if int(n) != n or n < 1:
            raise ConfigError(f"every: an iteration interval must be a positive integer, got {n!r}")
        self.n = int(n)
        self.offset = int(offset)

    def __call__(self, clock: Clock) -> bool:
        return clock.iteration >= self.offset and (clock.iteration - self.offset) % self.n == 0

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, d: dict) -> None:
        pass

    def __repr__(self) -> str:
        return f"IterationInterval({self.n})"


class TimeInterval:
    """Due at the first step ending at or after each multiple of ``seconds`` of model time
    (``seconds``, ``2 seconds`` ...: not at t = 0, as an :class:`IterationInterval` first fires
    at step ``n``), so a process's call rate does not depend on ``run.dt``."""

    def __init__(self, seconds: float):
        if not seconds > 0 or not math.isfinite(seconds):
            raise ConfigError(f"every: a time interval must be positive, got {seconds!r}")
        self.seconds = float(seconds)
        self.next_time = self.seconds

    def __call__(self, clock: Clock) -> bool:
        # Half-step tolerance: 600 s with dt = 10 s fires every 60 steps exactly.
        if clock.time + 0.5 * clock.dt * 1e-6 >= self.next_time:
            self.next_time = (math.floor(clock.time / self.seconds + 1e-9) + 1) * self.seconds
            return True
        return False

    def state_dict(self) -> dict:
        return {"next_time": self.next_time}

    def load_state_dict(self, d: dict) -> None:
        self.next_time = float(d["next_time"])

    def __repr__(self) -> str:
        return f"TimeInterval({self.seconds:g} s)"


_UNITS = {"s": 1.0, "sec": 1.0, "min": 60.0, "h": 3600.0, "hr": 3600.0, "d": 86400.0, "day": 86400.0, "days": 86400.0}


def schedule_from(every, key: str = "every"):
    """Build a schedule from a config value (int steps or a duration string)."""
    if isinstance(every, bool) or every is None:
        raise ConfigError(f"{key}: expected a number of steps or a duration like '600s', got {every!r}")
    if isinstance(every, int):
        try:
            return IterationInterval(every)
        except ConfigError as err:
            raise ConfigError(f"{key}: {err}") from None
    if isinstance(every, float) and every.is_integer():
        return IterationInterval(int(every))
    if isinstance(every, str):
        m = re.fullmatch(r"\s*([0-9.eE+-]+)\s*([a-z]+)\s*", every)
        if m and m.group(2) in _UNITS:
            try:
                return TimeInterval(float(m.group(1)) * _UNITS[m.group(2)])
            except (ValueError, ConfigError):
                pass
        if every.strip().isdigit():
            return IterationInterval(int(every))
    raise ConfigError(f"{key}: expected a number of steps or a duration like '600s', '6h', got {every!r}")
