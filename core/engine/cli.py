"""The ``floesim`` command: a Hydra app around :class:`floesim.Simulation`.

    floesim                                   # default scene
    floesim scene=drift run.steps=100         # another scene, fewer steps
    floesim -m collision.E=5e7,1e8,1.5e8      # a multirun sweep
    floesim scene=compression -m collision.E=5e7,1e8,1.5e8   # -m anywhere on the line
    floesim -v scene=winter                   # also print the pipeline table (run.verbose=true)
    floesim run.resume=outputs/.../floesim.ckpt run.steps=7200   # continue a run

A run prints one line at its start and one at its end (plus lines that need
attention).  It checkpoints every ``run.checkpoint_wall`` seconds of wall time
(600 by default) beside its store; at its end, on Ctrl-C or SIGTERM, and when it
stops, the command names the newest checkpoint and the ``floesim run.resume=...``
command that continues it.  Ctrl-C and SIGTERM exit with 130.

Exit codes: 0 success; 2 a configuration or input error, Hydra's own included
(an unknown key or group option, an unparsable override); 3 the run stopped
(instability, walls that met, or an unexpected error inside a step), with the
store flushed.  Hydra is told to raise its errors (``HYDRA_FULL_ERROR``) so
they reach :func:`main`, which reports them in one line naming the key.
In a sweep (``-m``) a job that stops does not end the sweep: the job prints its
error, Hydra runs the other jobs, and ``floesim`` then exits with the first
stopped job's code.
"""

from __future__ import annotations

import logging
import os
import shlex
import shutil
import signal
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from hydra.types import RunMode
from omegaconf import DictConfig
from omegaconf.errors import OmegaConfBaseException

from floesim.engine import config_docs  # noqa: F401  (registers ${floesim_help:...}, the --help template's lists
from floesim.engine.config import describe_hydra_error
from floesim.engine.simulation import Simulation
from floesim.errors import FloesimError, InstabilityError

log = logging.getLogger("floesim")


class JobStopped(Exception):
    """A sweep job stopped with exit code ``code`` (its error already printed).

    Raised instead of ``SystemExit`` inside a multirun job: Hydra records an
    ``Exception`` as that job's failure and goes on with the other jobs
    (``SystemExit`` would end the whole sweep), then re-raises it."""

    def __init__(self, code: int):
        super().__init__(code)
        self.code = code


def _stop(code: int, hydra_cfg) -> None:
    if hydra_cfg.mode == RunMode.MULTIRUN:
        raise JobStopped(code)
    raise SystemExit(code)


@hydra.main(config_path="pkg://floesim.conf", config_name="config", version_base="1.3")
def _run(cfg: DictConfig) -> None:
    hydra_cfg = HydraConfig.get()
    output_dir = hydra_cfg.runtime.output_dir
    verbose = bool(cfg.get("run", {}).get("verbose", False))
    sim = None
    try:
        resume = cfg.get("run", {}).get("resume", None)
        if resume:
            overrides = [o for o in hydra_cfg.overrides.task if o.split("=", 1)[0].lstrip("+") != "run.resume"]
            sim = Simulation.restore(resume, overrides=overrides)
            print(sim.headline().replace("floesim: ", f"floesim: resuming {resume}: ", 1))
        else:
            sim = Simulation(cfg, output_dir=output_dir)
            print(sim.headline(hydra_cfg.runtime.choices.get("scene")))
        if verbose:
            print(sim.describe())
        summary = sim.run()
        print(summary.format(verbose))
        if sim.last_checkpoint is not None:
            path, step = sim.last_checkpoint
            total = sim.core.run.steps
            # The run is complete: resuming replays from the checkpoint's step, so only running on makes sense.
            more = f"to run on, e.g. to step {2 * total}: {_resume_command(path)} run.steps={2 * total}"
            print(f"floesim: checkpoint of step {step}: {path}; {more}")
    except KeyboardInterrupt:  # Ctrl-C, or SIGTERM (see main)
        where = f" at step {sim.clock.iteration}" if sim is not None else ""
        kept = f"; output so far kept in {sim.output_path}" if sim is not None and sim.output_path else ""
        print(f"floesim: interrupted{where}{kept}{_checkpoint_hint(sim)}", file=sys.stderr)
        raise SystemExit(130) from None
    except InstabilityError as err:
        kept = f"\nfloesim: output so far kept in {sim.output_path}" if sim is not None and sim.output_path else ""
        print(f"floesim: error: {err}{kept}{_checkpoint_hint(sim, newline=True)}", file=sys.stderr)
        _stop(3, hydra_cfg)
    except FloesimError as err:
        print(f"floesim: error: {err}", file=sys.stderr)
        if sim is None:  # the start failed: the configuration is refused, so nothing of it stays
            _remove_hydra_run_dir(output_dir)
        _stop(2, hydra_cfg)


def _resume_command(path) -> str:
    return f"floesim run.resume={shlex.quote(str(Path(path).absolute()))}"


def _checkpoint_hint(sim, newline: bool = False) -> str:
    """Where the newest checkpoint of a stopped run is and the command that continues it."""
    if sim is None or sim.last_checkpoint is None:
        return ""
    path, step = sim.last_checkpoint
    sep = "\nfloesim: " if newline else "; "
    return f"{sep}last checkpoint: step {step} in {path}; resume with: {_resume_command(path)}"


def _remove_hydra_run_dir(output_dir: str) -> None:
    """Remove the run directory Hydra made for a run that did not start, if it holds only
    Hydra's own files (``.hydra/`` and the job log), then its parents left empty (the
    ``outputs/<date>`` of a first run), up to the working directory."""
    run_dir = Path(output_dir).resolve()
    if not run_dir.is_dir() or any(p.name != ".hydra" and p.suffix != ".log" for p in run_dir.iterdir()):
        return
    for logger in [logging.getLogger(), *logging.Logger.manager.loggerDict.values()]:
        for handler in list(getattr(logger, "handlers", ())):
            if isinstance(handler, logging.FileHandler) and Path(handler.baseFilename).parent == run_dir:
                handler.close()
                logger.removeHandler(handler)
    shutil.rmtree(run_dir, ignore_errors=True)
    cwd = Path.cwd().resolve()
    parent = run_dir.parent
    while parent != cwd and cwd in parent.parents and parent.is_dir() and not any(parent.iterdir()):
        parent.rmdir()
        parent = parent.parent


# Hydra's flags without a value: argparse stops taking them once the overrides (positional)
# have started, so `floesim scene=x -m key=a,b` would fail; they are moved to the front.
_VALUELESS_FLAGS = ("-m", "--multirun")
# floesim's own flags, given as the overrides they stand for (so a sweep's every job sees them).
_OWN_FLAGS = {"-v": "run.verbose=true", "--verbose": "run.verbose=true"}


def _flags_first(argv: list[str]) -> list[str]:
    """``argv[1:]`` with Hydra's valueless flags (``-m``/``--multirun``) moved to the front and
    floesim's own (``-v``) replaced by their overrides."""
    args = [_OWN_FLAGS.get(a, a) for a in argv[1:]]
    flags = [a for a in args if a in _VALUELESS_FLAGS]
    return [argv[0], *flags, *(a for a in args if a not in _VALUELESS_FLAGS)]


def _interrupt(signum, frame):
    raise KeyboardInterrupt  # SIGTERM ends the run as Ctrl-C does: store flushed, checkpoint named


def main() -> None:
    """Console-script entry point."""
    sys.argv = _flags_first(sys.argv)
    signal.signal(signal.SIGTERM, _interrupt)
    user_full_error = "HYDRA_FULL_ERROR" in os.environ
    # Hydra then raises its composition errors instead of printing them and exiting with 1.
    os.environ["HYDRA_FULL_ERROR"] = "1"
    try:
        _run()
    except JobStopped as err:  # a sweep job stopped; the others have run
        raise SystemExit(err.code) from None
    except (HydraException, OmegaConfBaseException) as err:
        if user_full_error:
            raise
        print(f"floesim: error: {describe_hydra_error(err, sys.argv[1:])}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
