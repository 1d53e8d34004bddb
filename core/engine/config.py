"""Configuration: composing the shipped Hydra configs and checking them.

The configs live in ``floesim.conf`` (``pkg://floesim.conf``).  The top level
holds the core settings (``run``, ``output``, ``domain``, ``ice``, ``floes``)
checked against the dataclasses below, and one node per process named in
``pipeline``; each process node names its plugin (``plugin: drag`` or
``_target_: package.module.Class``) and its ``every:`` interval, and the
plugin checks the rest against its own ``Params`` dataclass.  A process node
may name its place instead of being listed (``after: fracture`` or
``before: collision``, :func:`pipeline_order`).  Every error names the full key.
"""

from __future__ import annotations

import dataclasses
import difflib
import logging
import re
from dataclasses import dataclass, field
from typing import Any, Optional

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from floesim.errors import ConfigError
from floesim.params import DOC, check_structured, param

log = logging.getLogger("floesim")

SIDE_TYPES = ("wall", "periodic", "open", "moving")
FLOES_ON_LAND = ("drop", "clip")
FLOE_LAYOUTS = ("scaled", "packed")


@dataclass
class RunConfig:
    """``run``: time stepping and guards."""

    dt: float = param(10.0, "s, the time step")
    steps: int = param(1000, "total steps of the run, counted from t = 0 (a resumed run finishes at it)")
    seed: int = param(0, "seed of every random stream (floe field, Monte-Carlo points, processes)")
    substeps: Any = param(1, "force/integration sub-steps per step, or auto: the fewest within the stable bound")
    max_substeps: int = param(1000, "substeps=auto stops the run (InstabilityError) rather than take more")
    substeps_headroom: float = param(0.9, "1, substeps=auto keeps dt / n within this fraction of the stable bound "
                                     "(contacts deepen within a step)")
    max_speed: float = param(10.0, "m/s; a faster floe stops the run (instability guard)")
    progress: Optional[bool] = param(None, "progress bar; null: only when stderr is a terminal")
    verbose: bool = param(False, "print the pipeline table and the sub-step counts (floesim -v is the same)")
    resume: Optional[str] = param(None, "checkpoint file to continue (run.steps stays the total step count)")
    checkpoint_every: int = param(0, "steps between checkpoints (0: none); with checkpoint_wall, whichever "
                                  "comes first; continue a killed run with run.resume=<file>")
    checkpoint_wall: float = param(600.0, "s of wall time between checkpoints (0: none); each replaces the file "
                                   "only once complete, the one before is kept as <file>.prev")
    checkpoint_path: Optional[str] = param(None, "null: beside the store (<store stem>.ckpt); a run that writes "
                                           "no store checkpoints only with this set")
    threads: Optional[int] = param(None, "numba threads for the parallel kernels; null: 1 or all (numba's "
                                   "NUMBA_NUM_THREADS), whichever runs the steps faster, re-timed as the load changes")
    sort_every: int = param(100, "steps between Z-order sorts of the floe rows (faster contacts on large scenes); "
                            "0: never")
    sort_min_floes: int = param(2000, "scenes with fewer floes keep their row order (their data fits the cache)")


@dataclass
class OutputConfig:
    """``output``: the Zarr store."""

    path: Optional[str] = param(None, "the store; null: <hydra run dir, or cwd>/floesim.zarr")
    every: int = param(10, "steps between records (the initial state and the last step are always recorded)")
    buffer: int = param(10, "records held in memory between writes")
    flush_seconds: float = param(10.0, "s of wall time a record may stay unwritten (a killed run loses at most this)")
    overwrite: bool = param(False, "true: replace an existing store at output.path (false: refuse, exit 2)")


@dataclass
class SideConfig:
    """One side of the domain."""

    type: str = param("wall", "wall | periodic | open | moving")
    velocity: float = param(0.0, "m/s, inward speed of a moving wall")


@dataclass
class DomainConfig:
    """``domain``: the rectangle ``[x0, x1] × [y0, y1]`` (m) and its four sides."""

    x0: float = param(-50_000.0, "m, west edge of the domain")
    x1: float = param(50_000.0, "m, east edge of the domain")
    y0: float = param(-50_000.0, "m, south edge of the domain")
    y1: float = param(50_000.0, "m, north edge of the domain")
    north: SideConfig = field(default_factory=SideConfig, metadata={DOC: "north side"})
    south: SideConfig = field(default_factory=SideConfig, metadata={DOC: "south side"})
    east: SideConfig = field(default_factory=SideConfig, metadata={DOC: "east side"})
    west: SideConfig = field(default_factory=SideConfig, metadata={DOC: "west side"})


@dataclass
class IceConfig:
    """``ice``: material constants shared by all processes."""

    density: float = param(920.0, "kg/m³, ice density")


@dataclass
class FloesConfig:
    """``floes``: the initial floe field.

    With ``source`` set, floes are read from a GeoJSON FeatureCollection of
    polygons in model metres (properties ``h``, optional ``u``, ``v``,
    ``omega``); otherwise a Voronoi tessellation (after ``relax`` Lloyd
    iterations) of the domain, or of the box ``region``, laid out by
    ``layout``: ``scaled`` shrinks ``count`` cells about their centroids to
    the exact ``concentration``; ``packed`` keeps ``count`` cells out of
    ``count / concentration`` (a random fraction ``concentration`` of them)
    and shrinks each inward by ``gap / 2`` metres, so neighbours nearly touch.
    Generated floes that overlap a coast polygon are dropped, or with
    ``on_land: clip`` cut to the water (each piece a floe; a piece around an
    island is cut through the island so that no floe has a hole).

    At start, floes read or generated wholly outside a wall, partly outside one,
    overlapping another by more than ``max_overlap_fraction`` of the smaller
    floe's area, or overlapping a floe, wall or coast so deeply that the
    contact's elastic energy would throw them faster than ``run.max_speed``
    (the collision process checks this: for two equal floes, an overlap depth
    above ``2 run.max_speed / sqrt(E / rho)`` of their size, 8.6 % with the
    defaults) are rejected; ``allow_overlap`` accepts all but the first
    (deliberate overlaps).
    """

    source: Optional[str] = param(None, "GeoJSON FeatureCollection in model metres; null: a Voronoi field")
    count: int = param(200, "floes of the generated Voronoi field (when source is null)")
    concentration: float = param(0.7, "1, ice area fraction of the generated field (packed: fraction of the "
                                 "cells kept)")
    h: float = param(1.0, "m, mean floe thickness (also for GeoJSON features without h)")
    h_std: float = param(0.0, "m, spread of the thickness (normal, truncated at 0.1 h)")
    u: float = param(0.0, "m/s, initial velocity along x")
    v: float = param(0.0, "m/s, initial velocity along y")
    relax: int = param(0, "Lloyd iterations of the Voronoi seeds (rounder floes, no slivers; 0: the paper's "
                       "plain Voronoi field)")
    region: Optional[list[float]] = param(None, "[x0, x1, y0, y1] (m): generate the field in this box, not the "
                                          "whole domain")
    layout: str = param("scaled", "scaled: cells shrunk about their centroids by sqrt(concentration) | packed: "
                        "a fraction concentration of the cells kept, gap m apart")
    gap: float = param(0.0, "m, packed layout: distance between neighbouring floes")
    on_land: str = param("drop", "drop: a generated floe that overlaps a coast polygon is left out | clip: it is "
                         "cut to the water, each piece a floe (MATLAB SubZero's Nares set-up)")
    allow_overlap: bool = param(False, "accept initial overlaps: floe-floe beyond max_overlap_fraction, "
                                "floe-wall, and any whose contact energy would throw floes faster than "
                                "run.max_speed (refused otherwise)")
    max_overlap_fraction: float = param(0.5, "1, initial overlap / smaller floe area refused at start",
                                        follows="collision.pathological_fraction")


@dataclass
class CoastConfig:
    """``coast``: static coast and island polygons."""

    source: Optional[str] = param(None, "GeoJSON FeatureCollection of static coast and island polygons "
                                  "(model metres); null: none")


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
# Config groups that are not processes, and what they hold (floesim --help, the reference).
SETTING_GROUPS = {
    "scene": "The experiment: domain, floe field, forcing, run length",
    "ocean": "Ocean current field read by drag",
    "atmos": "Wind field read by drag",
}
CORE_KEYS = {f.name for f in dataclasses.fields(CoreConfig)} | ENVIRONMENT_KEYS | {"pipeline", "scene", "hydra"}


def data_path(name: str) -> str:
    """Path of a data file shipped in the package (``floesim/data/<name>``), e.g. a coastline.

    Configs use it as ``${floesim_data:nares_coast.geojson}``.
    """
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "data" / name
    if not path.is_file():
        raise ConfigError(f"floesim_data: no data file {name!r} in {path.parent}")
    return str(path)


OmegaConf.register_new_resolver("floesim_data", data_path, replace=True)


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
    except Exception as err:
        raise ConfigError(describe_hydra_error(err, overrides)) from err


def describe_hydra_error(err: Exception, overrides=None) -> str:
    """A one-line message for an error Hydra raised while composing, starting with the key.

    A misspelled key gets the closest valid key (``run.stepz: unknown key; did you
    mean run.steps?``) instead of Hydra's advice to add it with ``+``; an unknown
    group option lists the available ones.
    """
    text = str(err)
    cause = err.__cause__ if err.__cause__ is not None else err
    full_key = getattr(cause, "full_key", None)
    unparsable = _unparsable_override(err, overrides)
    if unparsable:
        return unparsable
    missing = re.search(r"Could not find '([^']+)/([^'/]+)'", text)
    if missing:
        group, option = missing.groups()
        options = re.findall(r"^\t(\S+)$", text.split("Config search path")[0], re.M)
        listed = f" (available: {', '.join(options)})" if options else ""
        return f"{group}: no config option {option!r}{listed}{_launcher_hint(group, option)}"
    if full_key and isinstance(full_key, str) and ("not in struct" in str(cause) or "Could not override" in text):
        hint = suggest_key(full_key, _group_choices(overrides))
        return f"{full_key}: unknown key{hint}"
    lines = [line for line in text.splitlines() if line.strip() and not line.startswith("See https://")]
    return " ".join(lines[:3]) or type(err).__name__


# Hydra launcher plugins that pyproject's ``launchers`` extra installs, by their config option.
LAUNCHER_PACKAGES = {"joblib": "hydra-joblib-launcher", "submitit_local": "hydra-submitit-launcher",
                     "submitit_slurm": "hydra-submitit-launcher"}


def _launcher_hint(group: str, option: str) -> str:
    """How to install a missing Hydra launcher plugin (empty for any other missing option)."""
    if group != "hydra/launcher":
        return ""
    package = LAUNCHER_PACKAGES.get(option, f"hydra-{option}-launcher")
    return (f'; the launcher plugins are installed by pip install ".[launchers]" in floesim\'s checkout '
            f"(or pip install {package})")


def _unparsable_override(err: Exception, overrides) -> str:
    """``"run.dt: cannot parse the value '[1' (...)"`` when ``err`` is Hydra's parse error of one
    of ``overrides``; empty otherwise."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException, OverrideParseException

    if not isinstance(err, OverrideParseException):
        return ""
    parser = OverridesParser.create()
    for text in overrides or ():
        if str(text).startswith("-"):
            continue  # a flag (-m), not an override
        try:
            parser.parse_override(str(text))
        except HydraException as bad:
            key, sep, value = str(text).partition("=")
            reason = re.sub(r" expecting \{.*", "", str(bad).splitlines()[0])
            if not sep:
                return f"{text}: not a key=value override ({reason})"
            return f"{key.lstrip('+~')}: cannot parse the value {value!r} ({reason}); check its brackets and quotes"
    return ""


def _group_choices(overrides) -> list[str]:
    """The group selections among the overrides (``scene=compression``), to compose a reference config."""
    out = []
    for text in overrides or ():
        key, sep, value = str(text).partition("=")
        if sep and key.isidentifier() and key != "hydra" and "," not in value:
            out.append(text)
    return out


def suggest_key(full_key: str, group_overrides=()) -> str:
    """``"; did you mean run.steps?"`` for ``run.stepz`` (empty when nothing is close)."""
    parent, _, leaf = full_key.rpartition(".")
    try:
        reference = compose(list(group_overrides))
        node = OmegaConf.select(reference, parent) if parent else reference
    except Exception:
        return ""
    if not isinstance(node, DictConfig):
        return ""
    close = difflib.get_close_matches(leaf, [str(k) for k in node.keys()], n=1, cutoff=0.6)
    return f"; did you mean {parent + '.' if parent else ''}{close[0]}?" if close else ""


def check_core(cfg: DictConfig) -> CoreConfig:
    """Check the core sections of a composed config; return typed settings.

    Every other top-level key must be a process config.  One that is neither
    in the pipeline nor placed (``after:``/``before:``) is fine when it is off
    (``plugin: none``) or a config group (``collision: default`` left out of a
    retyped ``pipeline``: that is how a pipeline drops a process); any other
    process config would never run, so it is an error naming its key.
    """
    order = set(pipeline_order(cfg))
    for key in cfg.keys():
        if key in CORE_KEYS or key in order:
            continue
        node = cfg[key]
        if is_process(node):
            if is_disabled(node) or is_config_group(key):
                log.debug("%s: not in the pipeline, so it does not run", key)
                continue
            raise ConfigError(f"{key}: a process config that is neither in the pipeline nor placed: give it a "
                              f"place (after: <process> or before: <process>, e.g. +{key}.after=integrator), "
                              f"or list it in pipeline")
        raise ConfigError(f"{key}: unknown top-level key (not a core section nor a process config)")
    core = CoreConfig(
        run=check_structured(RunConfig, _resolved(cfg, "run"), "run"),
        output=check_structured(OutputConfig, _resolved(cfg, "output"), "output"),
        domain=check_structured(DomainConfig, _resolved(cfg, "domain"), "domain"),
        ice=check_structured(IceConfig, _resolved(cfg, "ice"), "ice"),
        floes=check_structured(FloesConfig, _resolved(cfg, "floes"), "floes"),
        coast=check_structured(CoastConfig, _resolved(cfg, "coast"), "coast"),
    )
    run, dom = core.run, core.domain
    _require(run.dt > 0, "run.dt", f"time step must be positive, got {run.dt}")
    _require(run.steps >= 0, "run.steps", f"must be >= 0, got {run.steps}")
    _require(run.substeps == "auto" or (isinstance(run.substeps, int) and not isinstance(run.substeps, bool)
                                        and run.substeps >= 1),
             "run.substeps", f"must be an integer >= 1 or 'auto', got {run.substeps!r}")
    _require(run.max_substeps >= 1, "run.max_substeps", f"must be >= 1, got {run.max_substeps}")
    _require(0 < run.substeps_headroom <= 1, "run.substeps_headroom", f"must be in (0, 1], got {run.substeps_headroom}")
    _require(run.max_speed > 0, "run.max_speed", f"must be positive, got {run.max_speed}")
    _require(run.threads is None or run.threads >= 1, "run.threads", f"must be >= 1 or null, got {run.threads}")
    _require(run.sort_every >= 0, "run.sort_every", f"must be >= 0 (0: never), got {run.sort_every}")
    _require(run.sort_min_floes >= 0, "run.sort_min_floes", f"must be >= 0, got {run.sort_min_floes}")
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
    if fl.region is not None:
        _require(len(fl.region) == 4 and fl.region[1] > fl.region[0] and fl.region[3] > fl.region[2],
                 "floes.region", f"must be [x0, x1, y0, y1] with x1 > x0 and y1 > y0, got {list(fl.region)}")
    _require(fl.layout in FLOE_LAYOUTS, "floes.layout", f"must be one of {FLOE_LAYOUTS}, got {fl.layout!r}")
    _require(fl.gap >= 0, "floes.gap", f"must be >= 0, got {fl.gap}")
    _require(fl.on_land in FLOES_ON_LAND, "floes.on_land", f"must be one of {FLOES_ON_LAND}, got {fl.on_land!r}")
    _require(0 < fl.max_overlap_fraction <= 1, "floes.max_overlap_fraction",
             f"must be in (0, 1], got {fl.max_overlap_fraction}")
    _require(run.checkpoint_every >= 0, "run.checkpoint_every", f"must be >= 0, got {run.checkpoint_every}")
    _require(run.checkpoint_wall >= 0, "run.checkpoint_wall", f"must be >= 0 s (0: none), got {run.checkpoint_wall}")
    _require(core.output.flush_seconds > 0, "output.flush_seconds", f"must be positive, got {core.output.flush_seconds}")
    return core


def _resolved(cfg: DictConfig, key: str):
    """Section ``key`` with its interpolations resolved in the whole config
    (``floes.max_overlap_fraction: ${oc.select:collision.pathological_fraction,0.5}``)."""
    node = cfg.get(key)
    if not isinstance(node, DictConfig):
        return node
    try:
        return OmegaConf.create(OmegaConf.to_container(node, resolve=True))
    except OmegaConfBaseException as err:
        sub = getattr(err, "full_key", None) or key
        raise ConfigError(f"{sub}: {str(err).splitlines()[0]}") from None


PLACE_KEYS = ("after", "before")
"""Keys of a process config that name its place in the pipeline (:func:`pipeline_order`)."""


def is_process(node) -> bool:
    """Whether a config node is a process config (it names a plugin or a ``_target_``)."""
    return isinstance(node, DictConfig) and ("plugin" in node or "_target_" in node)


def is_disabled(node) -> bool:
    """Whether a process config is turned off (``null`` or ``plugin: none``)."""
    return node is None or (isinstance(node, DictConfig) and node.get("plugin", None) == "none")


def is_config_group(key: str) -> bool:
    """Whether ``key`` is a config group: a shipped one (``floesim/conf/<key>/``) or, under the
    ``floesim`` command, any group the run chose an option of (a user's ``--config-dir``)."""
    from importlib.resources import files

    if files("floesim.conf").joinpath(key).is_dir():
        return True
    from hydra.core.hydra_config import HydraConfig

    return HydraConfig.initialized() and key in HydraConfig.get().runtime.choices


def pipeline_order(cfg: DictConfig) -> list[str]:
    """The process keys in the order their hooks run: ``pipeline``, with each process
    that names its place put there.

    A process config with ``after: <key>`` runs right after process ``<key>``
    (after the processes placed after ``<key>`` before it, in config order);
    ``before: <key>`` right before ``<key>``.  The place holds wherever
    ``pipeline`` lists the process, so ``+waves={_target_: my_waves.Waves,
    after: fracture}`` adds a process in one override, ``+fracture.after=welding``
    moves one.  The neighbour may be another placed process, or a process that
    is off (``fracture=none``): its slot in ``pipeline`` still marks the place.
    A neighbour absent from the pipeline, a process placed twice (both keys) or
    a cycle of places is a :class:`ConfigError` naming the key.  A process that
    is off keeps no place.  Keys that are off stay in the list (see
    :func:`pipeline_entries`).
    """
    base = cfg.get("pipeline")
    if base is None:
        raise ConfigError("pipeline: missing (the list of process keys to run, in order)")
    seen = set()
    for key in base:
        if not isinstance(key, str):
            raise ConfigError(f"pipeline: entries are config keys, got {key!r}")
        if key in seen:
            raise ConfigError(f"pipeline: {key!r} listed twice")
        seen.add(key)
    placed = _places(cfg)
    order = [key for key in base if key not in placed]
    after_end = {}  # neighbour -> the last process placed after it so far
    pending = dict(placed)
    while pending:
        ready = {key: place for key, place in pending.items() if place[1] in order}
        if not ready:
            _raise_unplaceable(pending, order)
        for key, (relation, neighbour) in ready.items():
            if relation == "after":
                order.insert(order.index(after_end.get(neighbour, neighbour)) + 1, key)
                after_end[neighbour] = key
            else:
                order.insert(order.index(neighbour), key)
            del pending[key]
    return order


def _places(cfg: DictConfig) -> dict[str, tuple[str, str]]:
    """``{key: ("after" | "before", neighbour)}`` of every process config that is on and names its place."""
    out = {}
    for key in cfg.keys():
        node = cfg[key]
        if key in CORE_KEYS or not is_process(node):
            continue
        given = [name for name in PLACE_KEYS if name in node]
        if not given:
            continue
        if len(given) > 1:
            raise ConfigError(f"{key}: give one of {key}.after or {key}.before, not both")
        if is_disabled(node):
            continue
        relation = given[0]
        neighbour = node[relation]
        if not isinstance(neighbour, str) or not neighbour:
            raise ConfigError(f"{key}.{relation}: the key of a process in the pipeline, got {neighbour!r}")
        if neighbour == key:
            raise ConfigError(f"{key}.{relation}: a process cannot be placed {relation} itself")
        out[key] = (relation, neighbour)
    return out


def _raise_unplaceable(pending: dict, order: list[str]):
    """The error for places that name no process of the pipeline, or name each other in a cycle."""
    for key, (relation, neighbour) in pending.items():
        if neighbour not in pending:
            close = difflib.get_close_matches(neighbour, order, n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise ConfigError(f"{key}.{relation}: {neighbour!r} is not in the pipeline ({', '.join(order)}){hint}")
    cycle = ", ".join(f"{key}.{relation}={neighbour}" for key, (relation, neighbour) in pending.items())
    raise ConfigError(f"{next(iter(pending))}: the places of these processes form a cycle ({cycle})")


def pipeline_entries(cfg: DictConfig) -> list[tuple[str, Any]]:
    """The ``(key, node)`` of every process that runs, in order (:func:`pipeline_order`); those off skipped."""
    out = []
    for key in pipeline_order(cfg):
        if key not in cfg:
            raise ConfigError(f"{key}: named in pipeline but has no config (select one, e.g. {key}=none)")
        node = cfg[key]
        if is_disabled(node):
            continue
        if not isinstance(node, DictConfig):
            raise ConfigError(f"{key}: a process config must be a mapping, got {node!r}")
        out.append((key, node))
    return out


def _require(ok: bool, key: str, message: str) -> None:
    if not ok:
        raise ConfigError(f"{key}: {message}")
