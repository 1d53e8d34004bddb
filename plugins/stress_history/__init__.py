"""Accumulated floe stress (docs/physics/model.md section 5): the stress a fracture criterion sees.

Two parameterizations of the history of the contact stress ``stress``
(written each step by the collision plugin) into ``stress_accumulated``:

* ``exponential``: ``S ← (1 − λ) S + λ σ`` each step, with ``λ = 1 − exp(−Δt/τ)``
  for a memory ``timescale`` τ (s), so the history is the same whatever the
  step (the default τ = 11.2 s gives Subzero.jl's λ = 0.2 at Δt = 2.5 s); or,
  with ``timescale: null``, Subzero.jl's fixed per-step ``rate`` λ, whose
  memory Δt/λ grows with the step (a fidelity option: fracture timing then
  changes with ``run.dt``);
* ``moving_average`` (MATLAB SubZero: 1 000 steps of 10 s): the mean over
  the last ``window`` seconds, i.e. of the last ``round(window / Δt)``
  steps, exact, from a per-floe ring buffer (memory ``32`` bytes per floe
  per step of the window; a floe younger than the window averages the
  steps it has lived).  The window is simulated time, so halving ``run.dt``
  keeps the memory (MATLAB's is 1 000 steps whatever the step).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

import floesim
from floesim.engine.plugin import Plugin
from floesim.errors import ConfigError
from floesim.model.state import FieldSpec
from floesim.params import param

ACCUMULATED = "stress_accumulated"
log = logging.getLogger("floesim.stress_history")


class _StressHistory(Plugin):
    """Accumulated floe stress from the contact stress.

    The accumulated stress is the stress a fracture criterion sees.
    """

    active = True
    saved = ()  # checkpoint state (state_dict): the history lives in the floe fields
    writes = (ACCUMULATED,)  # from collision's "stress" when present (without it: stays zero, with a warning)

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        if "stress" not in simulation.state.fields:
            # collision=none: there is no contact stress to accumulate.
            log.warning("%s: no contact stress (collision=none); accumulated stress stays zero", self.key)
            self.active = False

    @floesim.hookimpl
    def floesim_diagnostics(self, state, clock):
        return {ACCUMULATED: (state.fields[ACCUMULATED].copy(),
                              {"units": "Pa", "long_name": f"accumulated floe stress ({self.key})"})}


class ExponentialStress(_StressHistory):
    """``S ← (1 − λ) S + λ σ`` every step: ``λ = 1 − exp(−Δt/timescale)`` (the
    exact relaxation of ``dS/dt = (σ − S)/τ`` over a step with σ held), or the
    fixed ``rate`` when ``timescale`` is null."""

    @dataclass
    class Params:
        timescale: float | None = param(11.2, "s, memory of the accumulated stress: w = 1 - exp(-dt / timescale) "
                                        "whatever run.dt (11.2 s: Subzero.jl's 0.2 at dt = 2.5 s); null: the fixed "
                                        "per-step weight rate (Subzero.jl)")
        rate: float = param(0.2, "1, per-step weight w of the new stress when timescale is null")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        if params.timescale is not None and not params.timescale > 0:
            raise ConfigError(f"timescale: must be positive (s) or null, got {params.timescale}")
        if not 0 < params.rate <= 1:
            raise ConfigError(f"rate: must be in (0, 1], got {params.rate}")

    def weight(self, dt: float) -> float:
        """The weight λ of the new stress in a step of ``dt`` seconds."""
        if self.params.timescale is None:
            return self.params.rate
        return -math.expm1(-dt / self.params.timescale)

    @floesim.hookimpl
    def floesim_state_fields(self):
        # Children keep the parent's stress history; a merged floe gets the volume-weighted mean.
        return [FieldSpec(ACCUMULATED, "Pa", "accumulated stress tensor", shape=(2, 2),
                          on_split="copy", on_merge="mass_mean")]

    @floesim.hookimpl
    def floesim_process(self, state, clock):
        if not self.active:
            return
        acc = state.fields[ACCUMULATED]
        weight = self.weight(clock.dt)
        acc *= 1.0 - weight
        acc += weight * state.fields["stress"]


class MovingAverageStress(_StressHistory):
    """Mean of the contact stress over the last ``window`` seconds (``round(window / dt)`` steps)."""

    saved = ("slot",)  # the ring buffer's next slot

    @dataclass
    class Params:
        window: float = param(10000.0, "s of simulated time averaged: the last round(window / run.dt) steps "
                              "(MATLAB SubZero: 1000 steps of 10 s)")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        if not params.window > 0:
            raise ConfigError(f"window: must be > 0 s, got {params.window}")
        self.slot = 0
        self.steps = None  # the window in steps, from run.dt (floesim_state_fields)

    @floesim.hookimpl
    def floesim_state_fields(self, clock):
        w = round(self.params.window / clock.dt)
        if w < 1:
            raise ConfigError(f"{self.key}.window: {self.params.window:g} s is shorter than half a step "
                              f"(run.dt = {clock.dt:g} s)")
        self.steps = w
        return [FieldSpec(ACCUMULATED, "Pa", "accumulated stress tensor", shape=(2, 2),
                          on_split="copy", on_merge="mass_mean"),
                FieldSpec("stress_ring", "Pa", f"last {w} contact stresses", shape=(w, 2, 2),
                          on_split="copy", on_merge="mass_mean"),
                FieldSpec("stress_ring_sum", "Pa", "sum of the ring buffer", shape=(2, 2),
                          on_split="copy", on_merge="mass_mean"),
                FieldSpec("stress_samples", "1", "steps in the ring buffer", dtype="int64",
                          on_split="copy", on_merge="max")]

    @floesim.hookimpl
    def floesim_process(self, state, clock):
        if not self.active:
            return
        f = state.fields
        ring, total, count = f["stress_ring"], f["stress_ring_sum"], f["stress_samples"]
        total -= ring[:, self.slot]
        ring[:, self.slot] = f["stress"]
        total += f["stress"]
        np.minimum(count + 1, self.steps, out=count)
        f[ACCUMULATED][:] = total / np.maximum(count, 1)[:, None, None]
        self.slot = (self.slot + 1) % self.steps
