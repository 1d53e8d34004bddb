"""docs/reference/configuration.md and the option files' generated blocks match the dataclasses."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _ref():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import config_reference as ref
    finally:
        sys.path.pop(0)
    return ref


def test_configuration_reference_is_up_to_date():
    """`python tools/config_reference.py --check` passes: the page and the option files are current."""
    out = subprocess.run([sys.executable, str(ROOT / "tools" / "config_reference.py"), "--check"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr


def test_configuration_reference_lists_every_key_with_its_meaning():
    """Rows of hand-written keys (parsed with their comments) and of generated ones (from the dataclass)."""
    ref = _ref()
    fracture = {r.key: r for r in ref._rows(ROOT / "conf" / "fracture" / "default.yaml")}
    assert fracture["every"].value == "1500s" and "model time" in fracture["every"].meaning  # hand-written
    assert fracture["cap_pressure"].value == "20375.0" and fracture["cap_pressure"].meaning.startswith("Pa")
    assert "local:" in fracture["concentration"].meaning
    assert "Hibler ellipse" in fracture["P_star"].meaning
    grinding = {r.key: r for r in ref._rows(ROOT / "conf" / "corner_grinding" / "default.yaml")}
    assert grinding["min_area"].value == "${oc.select:small_floes.min_area,0.0}"
    top = {r.key: r for r in ref._rows(ROOT / "conf" / "config.yaml")}
    assert top["run.dt"].value == "10.0" and top["run.dt"].meaning.startswith("s,")
    assert top["domain.north.type"].value == "wall"
    assert top["pipeline"].value.startswith("[drag, collision") and top["pipeline"].value.endswith("grid]")
    assert not any(k.startswith("hydra") for k in top)
    page = ref.render()
    for group in (ROOT / "conf").iterdir():
        for option in group.glob("*.yaml"):
            assert f"### {group.name}={option.stem} " in page
    assert "| `domain.north.type` | `wall` | `periodic` |" in page  # the default scene's column


def test_regenerating_rewrites_a_changed_default(tmp_path):
    """A default edited in a yaml file (not in the dataclass) is put back by the generator."""
    ref = _ref()
    path = ROOT / "conf" / "collision" / "default.yaml"
    text = path.read_text()
    edited = tmp_path / "default.yaml"
    edited.write_text(text.replace("E: 5.0e7", "E: 6.0e7"))
    assert edited.read_text() != text
    schema = ref.file_schema(path)
    original = ref.file_schema
    try:
        ref.file_schema = lambda p: schema
        assert ref.regenerated(edited) == text
    finally:
        ref.file_schema = original
