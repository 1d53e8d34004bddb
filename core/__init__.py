"""floesim: a discrete-element sea-ice model of polygonal floes (SubZero).

Python API::

    import floesim
    cfg = floesim.compose(["run.steps=100", "floes.count=50"])
    sim = floesim.Simulation(cfg)
    summary = sim.run()
    tree = floesim.open_output(sim.output_path)

Layers (each imports only those before it): ``geometry`` (kernels over flat
arrays), ``model`` (state, clock, domain, obstacles, forcing), ``io`` (the
store), ``engine`` (config, plugins, products, stepper, checkpoints, CLI),
``analysis`` (statistics and pictures of a store).  Processes live in
``floesim.plugins``; the core never imports them.
"""

__version__ = "0.1.0"

from floesim import analysis  # noqa: E402
from floesim.engine.config import compose  # noqa: E402
from floesim.engine.hookspecs import hookimpl  # noqa: E402
from floesim.engine.plugin import Plugin, available_plugins  # noqa: E402
from floesim.engine.simulation import Simulation  # noqa: E402
from floesim.errors import ConfigError, FloeError, FloesimError, InstabilityError  # noqa: E402
from floesim.io.output import ancestors, floe_polygons, floes_at, open_output  # noqa: E402
from floesim.model.clock import Clock, IterationInterval, StableBound, TimeInterval, schedule_from  # noqa: E402
from floesim.model.state import FieldSpec, FloeState, Rings  # noqa: E402


__all__ = [
    "Clock", "IterationInterval", "StableBound", "TimeInterval", "schedule_from", "compose", "ConfigError", "FloeError",
    "FloesimError", "InstabilityError", "hookimpl", "open_output", "ancestors", "floes_at", "floe_polygons", "Plugin",
    "available_plugins", "Simulation", "FieldSpec", "FloeState", "Rings", "analysis",
]
