"""The layout's rules, read from the source: the core's layers import only those below them,
the core never imports a process, and a process imports the core and the toolkit, never
another process."""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIRS = {"floesim": ROOT / "core", "floesim.plugins": ROOT / "plugins", "floesim.conf": ROOT / "conf"}
# The core's layers, lowest first: a module imports from its own layer and those before it.
LAYERS = ["geometry", "model", "io", "engine", "analysis"]


def _modules():
    """``{dotted module name: path}`` of every source file of the package."""
    out = {}
    for package, folder in [("floesim.plugins", ROOT / "plugins"), ("floesim", ROOT / "core")]:
        for path in folder.rglob("*.py"):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([package, *parts])] = path
    return out


MODULES = _modules()


def _imports(name, path):
    """Every floesim module ``name`` imports (top level or inside functions), relative ones resolved."""
    is_package = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[:len(base) - node.level + (1 if is_package else 0)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            found.add(module)
            found |= {f"{module}.{alias.name}" for alias in node.names if f"{module}.{alias.name}" in MODULES}
    return {m for m in found if m == "floesim" or m.startswith("floesim.")}


def _layer(module):
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def _process(module):
    """The process package a plugins module belongs to (``toolkit`` for the toolkit)."""
    parts = module.split(".")
    return parts[2] if len(parts) > 2 and parts[1] == "plugins" else None


def test_the_core_never_imports_a_process():
    bad = [f"{m} imports {i}" for m, p in MODULES.items() if not m.startswith("floesim.plugins")
           for i in _imports(m, p) if i.startswith("floesim.plugins")]
    assert not bad, bad


def test_core_layers_import_only_the_layers_below():
    bad = []
    for module, path in MODULES.items():
        own = _layer(module)
        if own is None:
            continue
        for imported in _imports(module, path):
            other = _layer(imported)
            if other is not None and LAYERS.index(other) > LAYERS.index(own):
                bad.append(f"{module} ({own}) imports {imported} ({other})")
    assert not bad, bad


def test_a_process_imports_the_core_and_the_toolkit_never_another_process():
    bad = []
    for module, path in MODULES.items():
        own = _process(module)
        if own is None:
            continue
        for imported in _imports(module, path):
            other = _process(imported)
            if other is not None and other not in (own, "toolkit"):
                bad.append(f"{module} imports {imported}")
            if own == "toolkit" and other not in (None, "toolkit"):
                bad.append(f"the toolkit's {module} imports the process {imported}")
    assert not bad, bad


def test_every_process_is_a_package():
    """(That every module is installed is tests/test_packaging.py's, on a built wheel.)"""
    plugins = ROOT / "plugins"
    loose = [p.name for p in plugins.glob("*.py") if p.name != "__init__.py"]
    assert not loose, f"plugins/ holds modules outside a process package or the toolkit: {loose}"
    for folder in [p for p in plugins.iterdir() if p.is_dir() and p.name != "__pycache__"]:
        assert (folder / "__init__.py").is_file(), f"{folder.relative_to(ROOT)} is not a package"


@pytest.mark.parametrize("layer", LAYERS)
def test_each_core_layer_is_a_package(layer):
    assert (ROOT / "core" / layer / "__init__.py").is_file()


CITATION = re.compile(r"docs/([a-z_/]+\.md)(?: sections? (\d+)(?:(?:-| and )(\d+))?)?")


def test_every_documentation_citation_in_the_source_resolves():
    """A source file that cites ``docs/<page>.md`` (``section N``) names a page of the site and,
    where it gives one, a section of it (``## N. ...``)."""
    bad = []
    sources = [*ROOT.glob("core/**/*.py"), *ROOT.glob("plugins/**/*.py"), *ROOT.glob("tests/*.py"),
               *ROOT.glob("benchmarks/*.py"), *ROOT.glob("scripts/*.py"), *ROOT.glob("conf/**/*.yaml")]
    cited = 0
    for path in sources:
        for m in CITATION.finditer(path.read_text()):
            cited += 1
            page = ROOT / "docs" / m.group(1)
            if not page.is_file():
                bad.append(f"{path.relative_to(ROOT)}: docs/{m.group(1)} does not exist")
                continue
            headings = set(re.findall(r"^## (\d+)\.", page.read_text(), re.M))
            for section in filter(None, m.group(2, 3)):
                if section not in headings:
                    bad.append(f"{path.relative_to(ROOT)}: docs/{m.group(1)} has no section {section}")
    assert cited > 10 and not bad, bad
    stray = [str(p.relative_to(ROOT)) for p in sources if "PHYSICS" + ".md" in p.read_text()]
    assert not stray, f"cite a page of docs/ (the physics notes are docs/physics/): {stray}"
