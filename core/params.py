"""Parameter declarations: the one place a setting's default and meaning are written.

A plugin's ``Params`` dataclass (and the core sections of :mod:`floesim.engine.config`)
declares each setting with :func:`param`::

    @dataclass
    class Params:
        E: float = param(5e7, "Pa, Young's modulus")
        min_area: float = param(0.0, "m²; smaller floes are not examined", follows="small_floes.min_area")

The shipped option files (``conf/<group>/<option>.yaml``), ``floesim --help`` and
the configuration reference (``docs/reference/configuration.md``) are generated
from these declarations by ``tools/config_reference.py``; ``tests/test_defaults.py``
fails when any of them disagrees with the dataclass.  :func:`check_structured`
checks a config node against such a dataclass, naming the full key of an error.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import re
from typing import Any, Optional

from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from floesim.errors import ConfigError

DOC = "doc"
FOLLOWS = "follows"
LISTED = "listed"


def param(default: Any, doc: str, *, follows: Optional[str] = None, listed: bool = True):
    """A dataclass field with its default and its one-line meaning (units first, e.g. ``"m/s, ..."``).

    ``follows``: the dotted key of another process whose value this one takes when that
    process is configured (the option file writes ``${oc.select:<follows>,<default>}``).
    ``listed=False``: the option file leaves the key out (a rarely set override whose
    ``None`` means "from the run", e.g. a forcing field's box); it is still documented.
    """
    metadata = {DOC: doc, FOLLOWS: follows, LISTED: listed}
    if isinstance(default, (list, dict)):
        return dataclasses.field(default_factory=lambda: copy.deepcopy(default), metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def field_default(f: dataclasses.Field) -> Any:
    """The default of dataclass field ``f`` (``dataclasses.MISSING`` if it has none)."""
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def leaf_fields(schema, prefix: str = "") -> list[tuple[str, dataclasses.Field]]:
    """``(dotted key, field)`` of every leaf field of dataclass ``schema``, nested dataclasses
    flattened (``domain.north.type``), in declaration order."""
    out = []
    for f in dataclasses.fields(schema):
        default = field_default(f)
        if dataclasses.is_dataclass(default):
            out += leaf_fields(type(default), f"{prefix}{f.name}.")
        else:
            out.append((prefix + f.name, f))
    return out


def field_doc(f: dataclasses.Field) -> str:
    """The declared meaning of field ``f`` ("" if it was declared without :func:`param`)."""
    return f.metadata.get(DOC, "")


def field_follows(f: dataclasses.Field) -> Optional[str]:
    return f.metadata.get(FOLLOWS)


def field_listed(f: dataclasses.Field) -> bool:
    return f.metadata.get(LISTED, True)


def first_line(doc: Optional[str]) -> str:
    """The first sentence of a docstring's first paragraph, without reST markup."""
    if not doc:
        return ""
    paragraph = " ".join(doc.strip().split("\n\n")[0].split())
    paragraph = paragraph.partition(". ")[0].rstrip(".")
    paragraph = re.sub(r";\s*``[^`]*=[^`]*``$", "", paragraph)  # a trailing selection hint, ``; `packing=default` ``
    return paragraph.replace("``", "`")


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
        leaf = str(sub).rpartition(".")[2]
        if "not in" in msg and dataclasses.is_dataclass(schema) and "." not in str(sub):
            close = difflib.get_close_matches(leaf, [f.name for f in dataclasses.fields(schema)], n=1, cutoff=0.6)
            if close:
                msg += f"; did you mean {key}.{close[0]}?"
        raise ConfigError(f"{full}: {msg}") from None
