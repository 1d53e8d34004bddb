"""Configuration: composing the shipped Hydra configs and checking them.

The configs live in ``floesim.conf`` (``pkg://floesim.conf``).  The top level
holds the core settings (``run``, ``output``, ``domain``, ``ice``, ``floes``)
checked against the dataclasses below, and one node per process named in
``pipeline``; each process node names its plugin (``plugin: drag`` or
``_target_: package.module.Class``) and its ``every:`` interval, and the
plugin checks the rest against its own ``Params`` dataclass.  Every error
names the full key.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any, Optional

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from .errors import ConfigError

log = logging.getLogger("floesim")

SIDE_TYPES = ("wall", "periodic", "open", "moving")


@dataclass
class RunConfig:
    """``run``: time stepping and guards."""

    dt: float = 10.0  # s
    steps: int = 1000
    seed: int = 0
    substeps: Any = 1  # force/integration sub-steps per step, or "auto": fewest that keep the stable bound
    max_substeps: int = 1000  # substeps=auto stops the run rather than take more
    max_speed: float = 10.0  # m/s; a floe faster than this stops the run
    progress: Optional[bool] = None  # None: a bar only when stderr is a terminal


@dataclass
class OutputConfig:
    """``output``: the Zarr store."""

    path: Optional[str] = None  # None: <hydra output dir or cwd>/floesim.zarr
    every: int = 10  # steps between records
    buffer: int = 10  # records held in memory between writes
    overwrite: bool = True


@dataclass
class SideConfig:
    """One side of the domain.  ``velocity`` (m/s) is the inward speed of a moving wall."""

    type: str = "wall"
    velocity: float = 0.0


@dataclass
class DomainConfig:
    """``domain``: the rectangle ``[x0, x1] × [y0, y1]`` (m) and its four sides."""

    x0: float = -50_000.0
    x1: float = 50_000.0
    y0: float = -50_000.0
    y1: float = 50_000.0
    north: SideConfig = field(default_factory=SideConfig)
    south: SideConfig = field(default_factory=SideConfig)
    east: SideConfig = field(default_factory=SideConfig)
    west: SideConfig = field(default_factory=SideConfig)


@dataclass
class IceConfig:
    """``ice``: material constants shared by all processes."""

    density: float = 920.0  # kg/m³


@dataclass
class FloesConfig:
    """``floes``: the initial floe field.

    With ``source`` set, floes are read from a GeoJSON FeatureCollection of
    polygons in model metres (properties ``h``, optional ``u``, ``v``,
    ``omega``); otherwise a Voronoi tessellation of ``count`` cells (after
    ``relax`` Lloyd iterations) is shrunk about each cell's centroid to the
    target ``concentration``.
    """

    source: Optional[str] = None
    count: int = 200
    concentration: float = 0.7
    h: float = 1.0  # m, mean thickness
    h_std: float = 0.0  # m, thickness spread (normal, truncated at 0.1 h)
    u: float = 0.0  # m/s
    v: float = 0.0
    relax: int = 0  # Lloyd iterations on the Voronoi seeds (0: the paper's plain Voronoi field)


@dataclass
class CoastConfig:
    """``coast``: static coast and island polygons (GeoJSON FeatureCollection, model metres)."""

    source: Optional[str] = None


@dataclass
class CoreConfig:
    run: RunConfig = field(default_factory=RunConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    domain: DomainConfig = field(default_factory=DomainConfig)
    ice: IceConfig = field(default_factory=IceConfig)
    floes: FloesConfig = field(default_factory=FloesConfig)
    coast: CoastConfig = field(default_factory=CoastConfig)


# Environment sections read by several processes (forcing fields); checked by their users.
ENVIRONMENT_KEYS = {"ocean", "atmos"}
CORE_KEYS = {f.name for f in dataclasses.fields(CoreConfig)} | ENVIRONMENT_KEYS | {"pipeline", "scene", "hydra"}


def compose(overrides: list[str] | None = None, config_name: str = "config") -> DictConfig:
    """Compose the shipped configs with Hydra overrides, as the CLI does.

    >>> cfg = compose(["run.steps=10", "floes.count=50"])
    """
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module="floesim.conf", version_base="1.3"):
            return hydra_compose(config_name=config_name, overrides=list(overrides or []))
    except Exception as err:  # Hydra's own errors already name the override
        raise ConfigError(str(err)) from err


def check_structured(schema, node, key: str):
    """Merge ``node`` into dataclass ``schema``; return the dataclass instance.

    Unknown keys, wrong types and missing values raise :class:`ConfigError`
    naming ``key.<sub key>``.
    """
    try:
        base = OmegaConf.structured(schema)
        merged = OmegaConf.merge(base, node if node is not None else {})
        return OmegaConf.to_object(merged)
    except OmegaConfBaseException as err:
        sub = getattr(err, "full_key", None) or getattr(err, "key", None) or ""
        full = f"{key}.{sub}" if sub else key
        msg = str(err).splitlines()[0]
        raise ConfigError(f"{full}: {msg}") from None


def check_core(cfg: DictConfig) -> CoreConfig:
    """Check the core sections of a composed config; return typed settings."""
    pipeline = list(cfg.get("pipeline") or [])
    for key in cfg.keys():
        if key in CORE_KEYS or key in pipeline:
            continue
        node = cfg[key]
        if isinstance(node, DictConfig) and ("plugin" in node or "_target_" in node):
            if node.get("plugin", None) != "none":
                log.warning("%s: configured but not in pipeline, so it does not run", key)
            continue
        raise ConfigError(f"{key}: unknown top-level key (not a core section nor a process config)")
    core = CoreConfig(
        run=check_structured(RunConfig, cfg.get("run"), "run"),
        output=check_structured(OutputConfig, cfg.get("output"), "output"),
        domain=check_structured(DomainConfig, cfg.get("domain"), "domain"),
        ice=check_structured(IceConfig, cfg.get("ice"), "ice"),
        floes=check_structured(FloesConfig, cfg.get("floes"), "floes"),
        coast=check_structured(CoastConfig, cfg.get("coast"), "coast"),
    )
    run, dom = core.run, core.domain
    _require(run.dt > 0, "run.dt", f"time step must be positive, got {run.dt}")
    _require(run.steps >= 0, "run.steps", f"must be >= 0, got {run.steps}")
    _require(run.substeps == "auto" or (isinstance(run.substeps, int) and not isinstance(run.substeps, bool)
                                        and run.substeps >= 1),
             "run.substeps", f"must be an integer >= 1 or 'auto', got {run.substeps!r}")
    _require(run.max_substeps >= 1, "run.max_substeps", f"must be >= 1, got {run.max_substeps}")
    _require(run.max_speed > 0, "run.max_speed", f"must be positive, got {run.max_speed}")
    _require(core.output.every >= 1, "output.every", f"must be >= 1, got {core.output.every}")
    _require(core.output.buffer >= 1, "output.buffer", f"must be >= 1, got {core.output.buffer}")
    _require(dom.x1 > dom.x0, "domain.x1", f"must exceed domain.x0 ({dom.x1} <= {dom.x0})")
    _require(dom.y1 > dom.y0, "domain.y1", f"must exceed domain.y0 ({dom.y1} <= {dom.y0})")
    for side in ("north", "south", "east", "west"):
        t = getattr(dom, side).type
        _require(t in SIDE_TYPES, f"domain.{side}.type", f"must be one of {SIDE_TYPES}, got {t!r}")
    for a, b in (("north", "south"), ("east", "west")):
        pa, pb = getattr(dom, a).type == "periodic", getattr(dom, b).type == "periodic"
        _require(pa == pb, f"domain.{a}.type", f"periodic sides come in pairs: {a} and {b} must both be periodic")
    _require(core.ice.density > 0, "ice.density", "must be positive")
    fl = core.floes
    _require(fl.count >= 0, "floes.count", "must be >= 0")
    _require(0 < fl.concentration <= 1, "floes.concentration", f"must be in (0, 1], got {fl.concentration}")
    _require(fl.h > 0, "floes.h", f"thickness must be positive, got {fl.h}")
    _require(fl.h_std >= 0, "floes.h_std", "must be >= 0")
    _require(fl.relax >= 0, "floes.relax", "must be >= 0")
    return core


def pipeline_entries(cfg: DictConfig) -> list[tuple[str, Any]]:
    """The ``(key, node)`` of every process in ``pipeline``, in order; disabled ones skipped."""
    pipeline = cfg.get("pipeline")
    if pipeline is None:
        raise ConfigError("pipeline: missing (the list of process keys to run, in order)")
    seen = set()
    out = []
    for key in pipeline:
        if not isinstance(key, str):
            raise ConfigError(f"pipeline: entries are config keys, got {key!r}")
        if key in seen:
            raise ConfigError(f"pipeline: {key!r} listed twice")
        seen.add(key)
        if key not in cfg:
            raise ConfigError(f"{key}: named in pipeline but has no config (select one, e.g. {key}=none)")
        node = cfg[key]
        if node is None or (isinstance(node, DictConfig) and node.get("plugin", None) == "none"):
            continue
        if not isinstance(node, DictConfig):
            raise ConfigError(f"{key}: a process config must be a mapping, got {node!r}")
        out.append((key, node))
    return out


def _require(ok: bool, key: str, message: str) -> None:
    if not ok:
        raise ConfigError(f"{key}: {message}")
