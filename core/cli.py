"""The ``floesim`` command: a Hydra app around :class:`floesim.Simulation`.

    floesim                                   # default scene
    floesim scene=drift run.steps=100         # another scene, fewer steps
    floesim -m collision.E=5e7,1e8,1.5e8      # a multirun sweep
"""

from __future__ import annotations

import logging
import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from .errors import FloesimError, InstabilityError
from .simulation import Simulation

log = logging.getLogger("floesim")


@hydra.main(config_path="pkg://floesim.conf", config_name="config", version_base="1.3")
def _run(cfg: DictConfig) -> None:
    output_dir = HydraConfig.get().runtime.output_dir
    sim = None
    try:
        sim = Simulation(cfg, output_dir=output_dir)
        print(sim.describe())
        summary = sim.run()
        print(summary)
    except InstabilityError as err:
        print(f"floesim: error: {err}\nfloesim: output so far kept in {sim.output_path}", file=sys.stderr)
        raise SystemExit(3) from None
    except FloesimError as err:
        print(f"floesim: error: {err}", file=sys.stderr)
        raise SystemExit(2) from None


def main() -> None:
    """Console-script entry point."""
    _run()


if __name__ == "__main__":
    main()
