"""``run.threads: null``: the thread count that runs the steps fastest now, chosen by timing.

A second thread helps on a quiet machine and hurts when another process holds a core
(numba's OpenMP workers spin for the core the main thread waits for; letting them sleep
instead costs a wake-up per parallel region, so no wait policy is right for both).  Results
are bit-identical for every thread count, so the count may change at any step: every
``PROBE_EVERY`` steps (and at least ``PROBE_SECONDS`` of wall time apart) the run times
``PROBE_ROUNDS`` steps at each candidate count, interleaved, and keeps the count whose median
step was shortest until the next probe (the first probe comes after the first
``FIRST_PROBE_AFTER`` steps; the schedule runs on across calls of ``Simulation.run``).  Measured on the packed 1 000-floe scene of
``benchmarks/bench_contacts.py`` (2 cores): quiet, two threads ×1.40 over one; with one busy
process beside the run, two threads ×0.45 (default OpenMP waiting) or ×0.82
(``OMP_WAIT_POLICY=passive``, which gives ×0.85 on the quiet machine too).
"""

from __future__ import annotations

import statistics
import time

PROBE_EVERY = 200  # steps between probes
PROBE_SECONDS = 10.0  # s of wall time between probes, at least
PROBE_ROUNDS = 5  # timed steps per candidate count and probe (the median of them counts)
FIRST_PROBE_AFTER = 10  # steps of a run before its first probe (numba loads its kernels on the first)


class ThreadChooser:
    """Picks, step by step, the numba thread count of the parallel kernels.

    :param most: the largest count (``NUMBA_NUM_THREADS``, at least 2); the candidates are 1 and ``most``
    :param set_threads: applies a count (``numba.set_num_threads``)
    :param clock: wall clock in s (``time.perf_counter``; a test passes its own)
    """

    def __init__(self, most: int, set_threads, clock=time.perf_counter):
        self.candidates = (1, most)
        self.set_threads = set_threads
        self.clock = clock
        self.current = self.candidates[-1]
        self._plan: list[int] = []  # counts of the probe steps still to take (negative: a warm-up, untimed)
        self._times: dict[int, list[float]] = {}
        self._since = PROBE_EVERY - FIRST_PROBE_AFTER  # steps since the last probe: the first comes soon
        self._last_probe = -float("inf")
        self._started = None
        self._timed = None
        self.chosen_steps = {c: 0 for c in self.candidates}
        self.probes = 0

    def before_step(self) -> None:
        """Set the count for the coming step (a probe's, or the chosen one)."""
        if not self._plan and self._since >= PROBE_EVERY and self.clock() - self._last_probe >= PROBE_SECONDS:
            self._start_probe()
        self._timed = self._plan.pop(0) if self._plan else None
        # Set on every step (2 µs): another simulation in the process may have changed it.
        self.set_threads(self.current if self._timed is None else abs(self._timed))
        self._started = self.clock()

    def after_step(self) -> None:
        """Record the step just taken; close a probe whose steps are all taken."""
        elapsed = self.clock() - self._started
        if self._timed is None:
            self._since += 1
            self.chosen_steps[self.current] += 1
            return
        if self._timed > 0:  # a warm-up step (negative) compiles what the count needs; not timed
            self._times[self._timed].append(elapsed)
        if not self._plan:
            self.current = min(self.candidates, key=lambda c: statistics.median(self._times[c]))
            self._since = 0
            self._last_probe = self.clock()
            self.probes += 1

    def _start_probe(self) -> None:
        warm = [-c for c in self.candidates] if self.probes == 0 else []
        self._plan = warm + [c for _ in range(PROBE_ROUNDS) for c in self.candidates]
        self._times = {c: [] for c in self.candidates}

    def report(self) -> str:
        """One line for ``floesim -v``: the counts chosen and on how many steps."""
        total = sum(self.chosen_steps.values()) or 1
        shares = ", ".join(f"{c} on {100 * n / total:.0f} %" for c, n in self.chosen_steps.items())
        return f"threads auto (run.threads=null): {shares} of the steps between {self.probes} probes"
