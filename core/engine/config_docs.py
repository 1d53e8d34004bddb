"""What ``floesim --help`` lists, built from the code: config groups and core keys.

A process group's one-line description is the first sentence of the docstring of the
plugin class its options share (``Collision`` for ``collision``, the integrators'
common base for ``integrator``); the groups that are not processes are described in
:data:`floesim.engine.config.SETTING_GROUPS`.  The core keys and their defaults come from the
core dataclasses of :mod:`floesim.engine.config`.  ``conf/config.yaml``'s help template
inserts both through the resolver ``${floesim_help:groups}`` / ``${floesim_help:core}``.
"""

from __future__ import annotations

import dataclasses
import textwrap
from importlib.resources import files
from pathlib import Path

from omegaconf import OmegaConf

from floesim.engine.config import SETTING_GROUPS, CoreConfig
from floesim.engine.plugin import Plugin, resolve_plugin_class
from floesim.errors import ConfigError
from floesim.params import field_default, first_line, leaf_fields

WIDTH = 100


def conf_dir() -> Path:
    """The directory of the shipped configs (``floesim.conf``)."""
    return Path(str(files("floesim.conf")))


def group_names() -> list[str]:
    """Config groups: the folders of ``conf/``, scene first, then the processes in pipeline order."""
    root = conf_dir()
    groups = sorted(p.name for p in root.iterdir() if p.is_dir() and not p.name.startswith("_"))
    top = OmegaConf.load(root / "config.yaml")
    pipeline = [str(k) for k in top.get("pipeline", [])]
    first = [g for g in ["scene", *pipeline] if g in groups]
    return first + [g for g in groups if g not in first]


def group_default(group: str) -> str | None:
    """The option ``conf/config.yaml``'s defaults list selects for ``group``."""
    top = OmegaConf.load(conf_dir() / "config.yaml")
    for item in top.get("defaults", []):
        if isinstance(item, str) or item is None:
            continue
        for key, value in item.items():
            if str(key).replace("override /", "") == group:
                return str(value)
    return None


def option_nodes(group: str) -> dict[str, dict]:
    """``option -> its keys`` for every option file of ``group`` (without its defaults list)."""
    out = {}
    for path in sorted((conf_dir() / group).glob("*.yaml")):
        node = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
        node.pop("defaults", None)
        out[path.stem] = node
    return out


def group_plugin_classes(group: str) -> dict[str, type]:
    """``option -> plugin class`` for the options of ``group`` that name a plugin."""
    out = {}
    for option, node in option_nodes(group).items():
        if node.get("plugin", None) in (None, "none") and "_target_" not in node:
            continue
        try:
            out[option] = resolve_plugin_class(f"{group}={option}", OmegaConf.create(node))
        except ConfigError:
            continue
    return out


def shared_class(classes: list[type]) -> type | None:
    """The most derived class every one of ``classes`` inherits from, below :class:`Plugin`."""
    if not classes:
        return None
    for candidate in classes[0].__mro__:
        if candidate in (Plugin, object):
            return None
        if all(issubclass(c, candidate) for c in classes):
            return candidate
    return None


def group_summary(group: str) -> str:
    """One line on what ``group`` configures (from the code)."""
    if group in SETTING_GROUPS:
        return SETTING_GROUPS[group]
    classes = group_plugin_classes(group)
    cls = shared_class(list(classes.values())) or classes.get(group_default(group) or "")
    if cls is None and classes:
        cls = next(iter(classes.values()))
    return first_line(cls.__doc__) if cls is not None else ""


def group_summaries() -> dict[str, str]:
    return {group: group_summary(group) for group in group_names()}


def yaml_value(value) -> str:
    """``value`` as it reads in a yaml file (``null``, ``true``, ``5.0e7``, ``[3, 3]``)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return _float_text(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(yaml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {yaml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, str):
        return value if _reads_back(value) else '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return str(value)


def _float_text(x: float) -> str:
    """Shortest text that reads back as ``x``: ``0.25``, ``1027.0``, ``5.0e7``, ``1.0e-6``."""
    if x == 0 or 1e-3 <= abs(x) < 1e5 or x != x or x in (float("inf"), float("-inf")):
        text = repr(x)
        return {"inf": ".inf", "-inf": "-.inf", "nan": ".nan"}.get(text, text)
    for digits in range(1, 18):
        mantissa, _, exponent = f"{x:.{digits - 1}e}".partition("e")
        if float(f"{mantissa}e{exponent}") == x:
            break
    if "." not in mantissa:
        mantissa += ".0"
    return f"{mantissa}e{int(exponent)}"


def _reads_back(text: str) -> bool:
    """Does ``text`` written bare read back as this same string?"""
    if not text or text != text.strip() or any(c in text for c in "#{}[],:&*!|>'\"%@`\n"):
        return text == "???"
    loaded = OmegaConf.create(f"k: {text}")
    return OmegaConf.to_container(loaded)["k"] == text and isinstance(OmegaConf.to_container(loaded)["k"], str)


def core_keys(schema=CoreConfig) -> list[tuple[str, object]]:
    """``(dotted key, default)`` of every leaf of the core dataclasses, in declaration order."""
    return [(key, field_default(f)) for key, f in leaf_fields(schema)]


def help_groups() -> str:
    """The ``== Config groups ==`` lines of ``floesim --help``."""
    summaries = group_summaries()
    width = max(len(g) for g in summaries) + 2
    lines = []
    for group, summary in summaries.items():
        wrapped = textwrap.wrap(summary, WIDTH - width - 2) or [""]
        lines.append(f"  {group:<{width}}{wrapped[0]}")
        lines += [" " * (width + 2) + more for more in wrapped[1:]]
    return "\n".join(lines)


def help_core() -> str:
    """The ``== Core keys ==`` lines of ``floesim --help``: every core key with its default."""
    sections: dict[str, list[str]] = {}
    for key, default in core_keys():
        section, _, rest = key.partition(".")
        sections.setdefault(section, []).append(f"{rest}={yaml_value(default)}")
    width = max(len(s) for s in sections) + 3
    lines = []
    for section, items in sections.items():
        wrapped = textwrap.wrap(", ".join(items), WIDTH - width - 2, break_on_hyphens=False) or [""]
        lines.append(f"  {section + '.':<{width}}{wrapped[0]}")
        lines += [" " * (width + 2) + more for more in wrapped[1:]]
    return "\n".join(lines)


def help_section(part: str) -> str:
    """The resolver ``${floesim_help:groups}`` / ``${floesim_help:core}`` of the help template."""
    sections = {"groups": help_groups, "core": help_core}
    if part not in sections:
        raise ConfigError(f"floesim_help: unknown part {part!r} (known: {', '.join(sections)})")
    return sections[part]()


OmegaConf.register_new_resolver("floesim_help", help_section, replace=True)
