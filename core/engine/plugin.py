"""Plugin base class and plugin lookup.

A process config names its plugin in one of two ways:

* ``plugin: <name>`` — a name in the entry-point group ``floesim.plugins``.
  The built-in processes are registered there by floesim's own
  ``pyproject.toml``; a third-party package adds its own entries the same way.
* ``_target_: package.module.Class`` — an import path, no packaging needed.
  A module in the current working directory is found too (as ``python -m``
  would find it), without setting ``PYTHONPATH``.  Every ``_target_`` in a
  config (a process, a fracture criterion) goes through :func:`import_target`.

A process config may also name its place in the pipeline with ``after: <key>``
or ``before: <key>`` (:func:`floesim.engine.config.pipeline_order`), so adding a
process takes one override and leaves ``pipeline`` as it is.

Only plugins a config names are imported and registered, so a process a
scene does not ask for costs nothing.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import sys
from importlib.metadata import entry_points
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from floesim.errors import ConfigError
from floesim.model.clock import schedule_from
from floesim.params import check_structured

ENTRY_POINT_GROUP = "floesim.plugins"
RESERVED_KEYS = ("plugin", "_target_", "every", "after", "before")


class Plugin:
    """Base class of floesim plugins.

    Subclasses set ``Params`` to a dataclass of their parameters (checked
    against the config, so a misspelled key fails at start) and implement
    hooks from :mod:`floesim.engine.hookspecs` as methods decorated with
    ``@floesim.hookimpl``.  ``self.key`` is the config key the plugin was
    configured under (``"drag"``), ``self.params`` the checked parameters.
    """

    @dataclasses.dataclass
    class Params:
        pass

    # Contracts with the other processes (see floesim.engine.products): product types made, Need items,
    # per-floe fields read and written.
    provides: tuple = ()
    needs: tuple = ()
    reads: tuple = ()
    writes: tuple = ()

    # Checkpoints: the attributes state_dict() saves (None: every attribute but params and key)
    # and the version of that layout; a checkpoint of another version is refused.
    saved: tuple | None = None
    state_version: int = 1

    def __init__(self, params, *, key: str):
        self.params = params
        self.key = key

    @property
    def name(self) -> str:
        return self.key

    def make_products(self, simulation) -> dict:
        """``{product type: object}`` for each type in ``provides``; called once before
        ``floesim_initialize`` (see :mod:`floesim.engine.products`)."""
        return {}

    def state_dict(self) -> dict:
        """What a checkpoint must hold to continue this process bit-for-bit: the attributes
        named in ``saved`` (plain data, arrays, random generators), by default every attribute
        but ``params`` and ``key``.  Products handed over and anything rebuilt by
        ``floesim_initialize`` need not be saved."""
        names = self.saved if self.saved is not None else [k for k in vars(self) if k not in ("params", "key")]
        return {name: getattr(self, name) for name in names if hasattr(self, name)}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` (after ``floesim_initialize`` of a fresh instance)."""
        if self.saved is not None:
            unknown = set(state) - set(self.saved)
            if unknown:
                raise ConfigError(f"{self.key}: the checkpoint holds {sorted(unknown)}, which this process "
                                  f"does not save (state_version {self.state_version})")
        for name, value in state.items():
            setattr(self, name, value)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.key!r}>"


def available_plugins() -> dict[str, str]:
    """Names registered in the ``floesim.plugins`` entry-point group → ``module:attr``."""
    return {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}


def resolve_plugin_class(key: str, node: DictConfig):
    """The plugin class a process config names (error names the key)."""
    name = node.get("plugin", None)
    target = node.get("_target_", None)
    if (name is None) == (target is None):
        raise ConfigError(f"{key}: give exactly one of 'plugin: <name>' or '_target_: module.Class'")
    if target is not None:
        return import_target(target, f"{key}._target_")
    eps = {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}
    if name not in eps:
        known = ", ".join(sorted(eps)) or "none installed"
        raise ConfigError(f"{key}.plugin: unknown plugin {name!r} (known: {known})")
    try:
        return eps[name].load()
    except Exception as err:
        raise ConfigError(f"{key}.plugin: plugin {name!r} failed to load: {err}") from err


def import_target(target, key: str):
    """The object a dotted path ``package.module.Name`` names (a class, usually).

    A module that is not installed is looked up in the working directory as
    well (:func:`_import_module`), so a user's ``my_waves.py`` beside the run
    needs no ``PYTHONPATH``.  A failure raises :class:`ConfigError` naming
    ``key``, the config key that holds the path (``fracture.criterion._target_``).
    """
    mod, _, attr = str(target).rpartition(".")
    if not mod or not attr:
        raise ConfigError(f"{key}: {target!r} is not a dotted path module.Name")
    try:
        return getattr(_import_module(mod), attr)
    except (ImportError, AttributeError, ValueError) as err:
        where = f"; the working directory {os.getcwd()} was searched too" if isinstance(err, ModuleNotFoundError) \
            else ""
        raise ConfigError(f"{key}: cannot import {target!r} ({err}{where})") from None


def _import_module(name: str):
    """Import ``name``; if it is not found, look in the working directory as well.

    The cwd is appended (not prepended), so it never shadows an installed package.
    """
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as err:
        cwd = os.getcwd()
        top = name.partition(".")[0]
        if err.name != top or cwd in sys.path or not (Path(cwd, top + ".py").is_file() or Path(cwd, top).is_dir()):
            raise
        sys.path.append(cwd)
        importlib.invalidate_caches()
        return importlib.import_module(name)


def build_plugin(key: str, node: DictConfig):
    """Instantiate the plugin of one process config; return ``(plugin, schedule)``."""
    cls = resolve_plugin_class(key, node)
    schedule = schedule_from(node.get("every", 1), f"{key}.every")
    params_node = OmegaConf.create({k: v for k, v in node.items() if k not in RESERVED_KEYS})
    params_schema = getattr(cls, "Params", None)
    if params_schema is not None and dataclasses.is_dataclass(params_schema):
        params = check_structured(params_schema, params_node, key)
    else:
        params = OmegaConf.to_container(params_node, resolve=True)
    try:
        plugin = cls(params, key=key)
    except ConfigError as err:
        raise ConfigError(f"{key}.{err}" if not str(err).startswith(key) else str(err)) from None
    return plugin, schedule
