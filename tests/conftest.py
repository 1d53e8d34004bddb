import numpy as np
import pytest

import floesim


@pytest.fixture
def compose():
    """Compose the shipped config with overrides (no output unless asked)."""
    return floesim.compose


class StepCounter(floesim.Plugin):
    """Counts steps (its own data, restored from checkpoints) and reports them in /summary."""

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        self.steps = 0

    @floesim.hookimpl
    def floesim_process(self, state, clock):
        self.steps += 1

    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        return {"counted_steps": (self.steps, {"units": "1", "long_name": "steps counted"})}


def square(cx, cy, side):
    h = side / 2
    return np.array([[cx - h, cy - h], [cx + h, cy - h], [cx + h, cy + h], [cx - h, cy + h]])


def single_floe_sim(overrides, polygon=None, h=1.0, u=0.0, v=0.0, omega=0.0, output=False, **kw):
    """A simulation of one floe (default: a 1 km square at the origin)."""
    cfg = floesim.compose(["floes.count=0", *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(0.0, 0.0, 1000.0) if polygon is None else polygon], h, u=u, v=v, omega=omega)
    return floesim.Simulation(cfg, state=state, output=output, **kw)
