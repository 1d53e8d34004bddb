"""Example third-party plugin: the distance each floe has travelled (m).

It declares a per-floe field, updates it after integration and writes it to
the output store.  Registered through the entry-point group
``floesim.plugins`` (see ``pyproject.toml``) and selected in a config with
``plugin: tracer``.
"""

from dataclasses import dataclass

import numpy as np

import floesim


class DistanceTracer(floesim.Plugin):
    @dataclass
    class Params:
        scale: float = 1.0  # multiplies the distance (a parameter to test config checks)

    @floesim.hookimpl
    def floesim_state_fields(self):
        return [floesim.FieldSpec("distance_travelled", "m", "path length since birth")]

    @floesim.hookimpl
    def floesim_constrain(self, state, clock):
        state.fields["distance_travelled"] += self.params.scale * clock.dt * np.hypot(state.u, state.v)

    @floesim.hookimpl
    def floesim_diagnostics(self, state, clock):
        return {"distance_travelled": (state.fields["distance_travelled"], {"units": "m", "long_name": "distance"})}
