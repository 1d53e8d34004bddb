"""floesim: a discrete-element sea-ice model of polygonal floes (SubZero).

Python API::

    import floesim
    cfg = floesim.compose(["run.steps=100", "floes.count=50"])
    sim = floesim.Simulation(cfg)
    summary = sim.run()
    tree = floesim.open_output(sim.output_path)
"""

__version__ = "0.1.0"

from .clock import Clock, IterationInterval, StableBound, TimeInterval, schedule_from  # noqa: E402
from .config import compose  # noqa: E402
from .errors import ConfigError, FloeError, FloesimError, InstabilityError  # noqa: E402
from .fracture_criterion import FractureCriterion  # noqa: E402
from .hookspecs import hookimpl  # noqa: E402
from .output import ancestors, floe_polygons, floes_at, open_output  # noqa: E402
from .plugin import Plugin, available_plugins  # noqa: E402
from .simulation import Simulation  # noqa: E402
from .state import FieldSpec, FloeState, Rings  # noqa: E402
from . import analysis  # noqa: E402


def __getattr__(name):
    # floesim.plot imports matplotlib: only when first used.
    if name == "plot":
        import importlib

        return importlib.import_module(".plot", __name__)
    raise AttributeError(f"module 'floesim' has no attribute {name!r}")


__all__ = [
    "Clock", "IterationInterval", "StableBound", "TimeInterval", "schedule_from", "compose", "ConfigError", "FloeError",
    "FloesimError", "InstabilityError", "hookimpl", "open_output", "ancestors", "floes_at", "floe_polygons", "Plugin",
    "available_plugins", "Simulation", "FieldSpec", "FloeState", "Rings", "analysis", "FractureCriterion",
]
