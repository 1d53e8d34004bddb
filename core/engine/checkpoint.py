"""The checkpoint file: a small header, then the payload, both pickled (see
:meth:`floesim.Simulation.checkpoint`).

The header (``format``, ``floesim_version``, ``step``, ``time``) is read first,
so a checkpoint of another format or version is refused before its payload is
unpickled.  Each process's entry is ``{class, version, state}``: the state is
what its :meth:`~floesim.Plugin.state_dict` names, and a checkpoint whose class
or ``state_version`` differs from the running process is refused with the key
named.  Files are written beside their path and renamed over it, the replaced
one kept as ``<path>.prev``.
"""

from __future__ import annotations

import os
import pickle
import shutil
from pathlib import Path

from omegaconf import OmegaConf

from floesim import __version__
from floesim.errors import ConfigError

CHECKPOINT_FORMAT = "floesim checkpoint 2"
# Keys a resumed run may change: how long it runs and where and how it writes, not the model.
RESUME_KEYS = ("run.steps", "run.progress", "run.verbose", "run.threads", "run.checkpoint_every", "run.checkpoint_wall",
               "run.checkpoint_path", "output.path", "output.buffer", "output.flush_seconds")


def _class_name(plugin) -> str:
    return f"{type(plugin).__module__}.{type(plugin).__qualname__}"


def _plugin_state(plugin, shared) -> dict:
    """A process's checkpoint state: its ``state_dict()``, or (a class without one) its attributes,
    less the objects the simulation rebuilds and hands over (``shared``: products, forcing,
    domain, state, clock), which a restored process takes anew in ``floesim_initialize``."""
    state = plugin.state_dict() if hasattr(plugin, "state_dict") else dict(vars(plugin))
    if getattr(plugin, "saved", None) is None:
        state = {name: value for name, value in state.items() if id(value) not in shared}
    return state


def _keep_previous(path: Path) -> None:
    """Keep the checkpoint at ``path`` as ``<path>.prev`` while ``path`` stays in place (a hard
    link, or a copy where links are not possible): some complete checkpoint is always at ``path``."""
    if not path.exists():
        return
    prev = path.with_name(path.name + ".prev")
    prev.unlink(missing_ok=True)
    try:
        os.link(path, prev)
    except OSError:
        shutil.copy2(path, prev)


def read_checkpoint(path: Path):
    """``(header, payload)`` of a checkpoint file, after checking its format and version."""
    try:
        with open(path, "rb") as fh:
            header = pickle.load(fh)
            if isinstance(header, dict) and "format" not in header and "floesim_version" in header:
                raise ConfigError(f"{path}: a checkpoint of floesim {header['floesim_version']} in the format "
                                  f"before {CHECKPOINT_FORMAT!r}; it cannot be continued by floesim {__version__}")
            if not isinstance(header, dict) or header.get("format") != CHECKPOINT_FORMAT:
                raise ConfigError(f"{path}: not a floesim checkpoint (expected format {CHECKPOINT_FORMAT!r})")
            if header.get("floesim_version") != __version__:
                raise ConfigError(
                    f"{path}: written by floesim {header.get('floesim_version')}, this is floesim {__version__}; "
                    f"a checkpoint continues only with the version that wrote it (its objects are pickled)")
            payload = pickle.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"run.resume: no such checkpoint {str(path)!r}") from None
    except (pickle.UnpicklingError, EOFError, AttributeError, ModuleNotFoundError) as err:
        raise ConfigError(f"{path}: unreadable checkpoint ({type(err).__name__}: {err})") from None
    return header, payload


def resume_overrides(overrides):
    """``(key, value)`` pairs of restore overrides; only :data:`RESUME_KEYS` are allowed."""
    if not overrides:
        return []
    if isinstance(overrides, dict):
        items = list(overrides.items())
    else:
        items = []
        for text in overrides:
            key, sep, value = str(text).partition("=")
            key = key.lstrip("+")
            if not sep:
                raise ConfigError(f"{text}: expected key=value")
            # from_dotlist parses the value as YAML, as Hydra does (7200 -> int, null -> None).
            items.append((key, OmegaConf.select(OmegaConf.from_dotlist([f"{key}={value}"]), key)))
    for key, _ in items:
        if key not in RESUME_KEYS:
            raise ConfigError(f"{key}: a resumed run keeps its checkpoint's config; only {', '.join(RESUME_KEYS)} "
                              f"may be given with run.resume")
    return items


def plugin_states(plugins, shared) -> dict:
    """``{key: {class, version, state}}`` of every process (``shared``: ids of the objects the
    simulation hands over, never part of a process's state)."""
    return {p.key: {"class": _class_name(p), "version": getattr(p, "state_version", 1),
                    "state": _plugin_state(p, shared)} for p in plugins}


def load_plugin_states(plugins, saved: dict, path) -> None:
    """Give each freshly initialized process its saved state; refuse a missing entry, another
    class or another ``state_version``, naming the process."""
    for plugin in plugins:
        entry = saved.get(plugin.key)
        if entry is None:
            raise ConfigError(f"{path}: the checkpoint has no data for process {plugin.key!r}")
        if entry["class"] != _class_name(plugin):
            raise ConfigError(f"{path}: process {plugin.key!r} was {entry['class']} in the checkpoint, "
                              f"now {_class_name(plugin)}")
        version = getattr(plugin, "state_version", 1)
        if entry["version"] != version:
            raise ConfigError(f"{path}: process {plugin.key!r} saved state version {entry['version']}, "
                              f"this {_class_name(plugin)} reads version {version}")
        if hasattr(plugin, "load_state_dict"):
            plugin.load_state_dict(entry["state"])
        else:
            vars(plugin).update(entry["state"])


def write_checkpoint(path: Path, header: dict, payload: dict) -> None:
    """Write ``header`` then ``payload`` to a file beside ``path``, synced, then rename it over
    ``path`` (the previous checkpoint kept as ``<path>.prev``): a run killed mid-write leaves
    the previous checkpoint intact."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            pickle.dump(header, fh, protocol=pickle.HIGHEST_PROTOCOL)
            pickle.dump(payload, fh, protocol=pickle.HIGHEST_PROTOCOL)
            fh.flush()
            os.fsync(fh.fileno())
        _keep_previous(path)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)  # a SIGKILL leaves it; the previous checkpoint is intact either way
        raise
