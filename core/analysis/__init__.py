"""Statistics and pictures of a floesim run, from its output store alone.

The statistics (:mod:`floesim.analysis.statistics`) are importable from here;
the pictures (:mod:`floesim.analysis.plot`, matplotlib) are imported only when
asked for: ``from floesim.analysis import plot``.
"""

from floesim.analysis.statistics import *  # noqa: F401,F403
from floesim.analysis.statistics import __all__  # noqa: F401
