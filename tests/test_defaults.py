"""One place for every default: the dataclasses.

Each setting's default and meaning are declared once, with ``floesim.params.param``, in a
plugin's ``Params``, a forcing field's dataclass or a core dataclass of ``floesim.engine.config``.
The option files, ``floesim --help`` and ``docs/reference/configuration.md`` are built from
them; these tests fail when any of them disagrees with the dataclass, when an option or scene
sets a key its dataclass does not have (a typo), and when a hand-written option restates a
default instead of keeping only its deliberate differences.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

import floesim
from floesim.engine import config_docs
from floesim.engine.config import CoreConfig
from floesim.engine.plugin import RESERVED_KEYS
from floesim.params import field_default, field_doc, field_follows, field_listed

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import config_reference as ref  # noqa: E402

sys.path.pop(0)

OPTION_FILES = sorted(ref.CONF.glob("*/*.yaml"))
SCENES = sorted(p.stem for p in (ref.CONF / "scene").glob("*.yaml"))
SELECTOR_KEYS = set(RESERVED_KEYS) | {"field"}


def _raw(path: Path) -> dict:
    node = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
    node.pop("defaults", None)
    return node


@functools.lru_cache(maxsize=None)
def _composed_option(path: Path) -> dict:
    """The node of ``group=option`` as composed (its in-group defaults list applied)."""
    group = path.parent.name
    return OmegaConf.to_container(floesim.compose([f"{group}={path.stem}"])[group], resolve=False)


@functools.lru_cache(maxsize=None)
def _schemas_used() -> dict[tuple[str, type], list[Path]]:
    used: dict[tuple[str, type], list[Path]] = {}
    for path in OPTION_FILES:
        if path.parent.name == "scene":
            continue
        schema = ref.option_schema(_composed_option(path))
        if schema is not None and ref.listed_fields(schema):
            used.setdefault((path.parent.name, schema), []).append(path)
    return used


def _equal(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool) \
            and not isinstance(b, bool) and (a == b or (math.isnan(a) and math.isnan(b)))
    return a == b and type(a) is type(b)


# ------------------------------------------------------------------ dataclasses
def _all_schemas():
    yield from {schema for (_, schema) in _schemas_used()}
    stack = [CoreConfig]
    while stack:
        schema = stack.pop()
        yield schema
        stack += [type(field_default(f)) for f in dataclasses.fields(schema) if dataclasses.is_dataclass(field_default(f))]


@pytest.mark.parametrize("schema", sorted(set(_all_schemas()), key=lambda s: s.__qualname__), ids=lambda s: s.__qualname__)
def test_every_field_declares_a_default_and_a_meaning(schema):
    for f in dataclasses.fields(schema):
        assert field_default(f) is not dataclasses.MISSING, f"{schema.__qualname__}.{f.name}: no default"
        section = field_default(f)
        doc = field_doc(f) or (type(section).__doc__ if dataclasses.is_dataclass(section) else "")
        assert doc, f"{schema.__qualname__}.{f.name}: no doc (declare it with floesim.params.param)"


# ------------------------------------------------------------------ option files
def test_generated_option_files_and_reference_are_current():
    """The generated blocks and the reference page are what the dataclasses give now."""
    stale = [str(p.relative_to(ROOT)) for p in ref.stale()]
    assert not stale, f"out of date (run python tools/config_reference.py): {stale}"


def test_each_dataclass_has_one_generated_default_option_per_group():
    """Every group's plugin or field kind has exactly one option file generated from its dataclass
    (its default option); the others keep only their deliberate differences."""
    for (group, schema), paths in _schemas_used().items():
        generated = [p.stem for p in paths if ref.has_generated_block(p)]
        assert len(generated) == 1, f"{group}: {schema.__qualname__} generates {generated} (one default option)"
    assert ref.has_generated_block(ref.CONF / "config.yaml")


@pytest.mark.parametrize("path", [p for p in OPTION_FILES if ref.has_generated_block(p)],
                         ids=lambda p: f"{p.parent.name}={p.stem}")
def test_default_option_file_values_equal_the_dataclass(path):
    """Read with a yaml reader (not the generator), the default option file gives every listed field
    its dataclass default: a value, or an interpolation whose fallback is that default."""
    schema = ref.file_schema(path)
    node = _raw(path)
    alone = OmegaConf.to_container(OmegaConf.create(node), resolve=True)  # oc.select falls back: nothing else here
    for f in ref.listed_fields(schema):
        key = f"{path.parent.name}.{f.name}"
        assert f.name in node, f"{key}: missing from {path.name}"
        assert _equal(alone[f.name], field_default(f)), f"{key}: {alone[f.name]!r} in yaml, {field_default(f)!r} in dataclass"
        if field_follows(f):
            assert node[f.name] == f"${{oc.select:{field_follows(f)},{ref.config_docs.yaml_value(field_default(f))}}}"
    extra = set(node) - {f.name for f in dataclasses.fields(schema)} - SELECTOR_KEYS
    assert not extra, f"{path}: keys not in {schema.__qualname__}: {sorted(extra)}"


def test_core_keys_of_config_yaml_equal_the_core_dataclasses():
    top = _raw(ref.CONF / "config.yaml")
    for key, default in config_docs.core_keys():
        value = OmegaConf.select(OmegaConf.create(top), key)
        if isinstance(value, str) and value.startswith("${"):
            value = OmegaConf.to_container(OmegaConf.create({"v": value}), resolve=True)["v"]
        assert _equal(value, default), f"{key}: {value!r} in conf/config.yaml, {default!r} in floesim.engine.config"


@pytest.mark.parametrize("path", [p for p in OPTION_FILES if not ref.has_generated_block(p)
                                  and p.parent.name != "scene"], ids=lambda p: f"{p.parent.name}={p.stem}")
def test_hand_written_options_set_only_fields_and_only_differences(path):
    """A hand-written option (``atmos=westerly``) sets only fields of its dataclass (no typo), and
    only values that differ from the default (a restated default would be a second place for it)."""
    schema = ref.option_schema(_composed_option(path))
    node = {k: v for k, v in _raw(path).items() if k not in SELECTOR_KEYS}
    if schema is None:
        assert not node, f"{path}: keys {sorted(node)} but no plugin or field"
        return
    fields = {f.name: f for f in dataclasses.fields(schema)}
    for key, value in node.items():
        assert key in fields, f"{path.parent.name}.{key}: not a field of {schema.__qualname__}"
        assert not _equal(value, field_default(fields[key])), \
            f"{path.parent.name}.{key}: restates the default {value!r} (set only deliberate differences)"


@pytest.mark.parametrize("scene", SCENES)
def test_scene_keys_are_fields(scene):
    """Every key a scene (or its options) sets is a field of a core dataclass or of its process's
    ``Params``: a misspelled key fails here, before any run."""
    cfg = floesim.compose([f"scene={scene}"])
    core = {f.name: type(field_default(f)) for f in dataclasses.fields(CoreConfig)}
    for section, schema in core.items():
        _check_keys(OmegaConf.to_container(cfg[section], resolve=False), schema, section)
    for key, node in floesim.engine.config.pipeline_entries(cfg):
        schema = ref.option_schema(OmegaConf.to_container(node, resolve=False))
        if schema is not None:
            _check_keys({k: v for k, v in node.items() if k not in RESERVED_KEYS}, schema, key)
    for key in ("ocean", "atmos"):
        node = OmegaConf.to_container(cfg[key], resolve=False)
        schema = ref.option_schema(node)
        if schema is not None:
            _check_keys({k: v for k, v in node.items() if k != "field"}, schema, key)


def _check_keys(node: dict, schema, prefix: str):
    fields = {f.name: f for f in dataclasses.fields(schema)}
    for key, value in node.items():
        assert key in fields, f"{prefix}.{key}: not a field of {schema.__qualname__}"
        if isinstance(value, dict) and dataclasses.is_dataclass(field_default(fields[key])):
            _check_keys(value, type(field_default(fields[key])), f"{prefix}.{key}")


# ------------------------------------------------------------------ --help and the reference
@pytest.fixture(scope="module")
def help_text(tmp_path_factory):
    floesim_cmd = Path(sys.executable).with_name("floesim")
    out = subprocess.run([str(floesim_cmd), "--help"], capture_output=True, text=True, timeout=120,
                         cwd=tmp_path_factory.mktemp("help"))
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_help_lists_every_group_with_its_description_from_the_code(help_text):
    summaries = config_docs.group_summaries()
    assert set(summaries) == {p.name for p in ref.CONF.iterdir() if p.is_dir() and not p.name.startswith("_")}
    collapsed = " ".join(help_text.split())
    for group, summary in summaries.items():
        assert summary, f"{group}: no description (docstring of its plugin class, or SETTING_GROUPS)"
        assert f" {group} {summary}" in collapsed, f"{group}: --help does not say {summary!r}"
    assert config_docs.group_summary("collision") == floesim.plugins.collision.Collision.__doc__.strip().rstrip(".")


def test_help_lists_every_core_key_with_its_default(help_text):
    collapsed = " ".join(help_text.split())
    for key, default in config_docs.core_keys():
        section, _, rest = key.partition(".")
        assert f"{rest}={config_docs.yaml_value(default)}" in collapsed, f"{key}: not in --help with its default"
    assert "run. dt=10.0," in collapsed


def test_reference_gives_every_field_its_default_and_meaning():
    page = ref.OUTPUT.read_text()
    for (group, schema), paths in _schemas_used().items():
        for f in dataclasses.fields(schema):
            row = f"| `{group}.{f.name}` | `{ref._cell(ref.written_value(f))}` | {ref._cell(ref.written_doc(f))}"
            assert row in page, f"reference lacks {row}"
    for row in ref.schema_rows(CoreConfig):
        assert f"| `{row.key}` | `{ref._cell(row.value)}` |" in page, row.key


def test_yaml_values_read_back():
    """The generator's yaml text of a value reads back as that value (the check the option files rely on)."""
    for value in (5e7, 3e-3, 1e-6, 2.93e5, 20375.0, -50000.0, 1 / 3, 0.0, 1, True, None, "paper", "180", "1500s",
                  "a b", [3, 3]):
        text = config_docs.yaml_value(value)
        back = OmegaConf.to_container(OmegaConf.create(f"k: {text}"))["k"]
        assert _equal(back, value), (value, text, back)
