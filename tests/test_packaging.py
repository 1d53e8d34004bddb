"""The built wheel is a working floesim: configs packaged, console script runs.

A wheel of the working tree is built, installed into a temporary virtual
environment and run from a directory outside the repo, with nothing of the
developer install (editable or not) able to stand in for it.

How the isolation works (the editable install is the hard part):

* The source is copied to a temporary directory and built there, so the build
  leaves no ``build/`` or ``*.egg-info`` in the repo and cannot pick up
  stale ones.  It is built with ``--no-build-isolation`` when this
  environment has the ``[build-system]`` requirements (offline), otherwise
  in pip's isolated build environment (a fresh venv of Python 3.11 has only
  setuptools 65 and no ``wheel``).
* The editable install of the test environment is a ``.pth`` file in its
  site-packages that runs ``__editable___floesim_*_finder.install()`` (a
  meta-path finder mapping ``floesim`` to the repo's ``core/``).  Python only
  runs ``.pth`` files of the site directories it sets up itself; a ``.pth``
  line that merely *names* a directory appends it to ``sys.path`` without
  reading the ``.pth`` files inside it.
* ``venv --system-site-packages`` would expose the *base* interpreter's
  site-packages, which is not where the dependencies are when the tests run
  from a virtualenv (as here: numpy, numba, hydra, zarr, xarray live in the
  venv).  So the temporary venv is made without it, the wheel is installed
  into it first (pip then sees no other floesim to uninstall or satisfy from),
  and only then a ``.pth`` file is added that names the directories of the
  test interpreter's ``sys.path`` that are not the standard library and not
  inside the repo.  The dependencies resolve from there; ``floesim`` resolves
  from the temporary venv's site-packages, which comes first, and the editable
  finder is never installed.  Entry-point lookup sees both ``floesim``
  distributions but keeps the first on ``sys.path``, the wheel's.
* Child processes get an environment without ``PYTHONPATH``/``PYTHONHOME``/
  ``PYTHONSTARTUP``/``VIRTUAL_ENV`` and run from a temporary cwd; the module
  check runs under ``python -I``.  That the console script ran the wheel's code
  is checked by numba's cache index files appearing next to the installed
  ``floesim/plugins/drag/__init__.py`` (the kernels are ``cache=True``).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

# Builds a wheel and a fresh virtual environment: long, so marked slow (CI still runs it).
pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
TIMEOUT = 300  # s per child process (a cold numba compile on a loaded 2-core machine); ~30-100 s in all


def _clean_env() -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "PYTHONUSERBASE", "VIRTUAL_ENV",
                        "PYTHONSAFEPATH", "NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT", "PIP_TARGET", "PIP_PREFIX",
                        "PIP_USER", "PIP_REQUIRE_VIRTUALENV")}
    env["PYTHONNOUSERSITE"] = "1"
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return env


def _run(cmd, *, cwd, check=True):
    out = subprocess.run([str(c) for c in cmd], cwd=str(cwd), env=_clean_env(), capture_output=True, text=True,
                         timeout=TIMEOUT)
    if check and out.returncode != 0:
        pytest.fail(f"{' '.join(map(str, cmd))} exited {out.returncode}\nstdout:\n{out.stdout}\nstderr:\n{out.stderr}")
    return out


def _inside(path: Path, root: Path) -> bool:
    try:
        Path(path).resolve().relative_to(root.resolve())
        return True
    except ValueError:
        return False


def _dependency_dirs(cwd) -> list[str]:
    """Directories on a fresh ``python -I`` sys.path of the test interpreter, less stdlib and repo."""
    out = _run([sys.executable, "-I", "-c", "import sys; print('\\n'.join(sys.path))"], cwd=cwd)
    stdlib = {Path(sysconfig.get_paths()[k]).resolve() for k in ("stdlib", "platstdlib")}
    dirs = []
    for entry in out.stdout.splitlines():
        p = Path(entry)
        if not entry or not p.is_dir():
            continue  # '' (cwd), path-hook markers of editable finders, the zipped stdlib
        if _inside(p, REPO) and "site-packages" not in p.parts:
            continue  # the source tree itself (a venv inside the repo, as CI's .venv, is kept)
        if any(p.resolve() == s or (_inside(p, s) and "site-packages" not in p.parts) for s in stdlib):
            continue  # the stdlib and lib-dynload: the new venv has its own
        dirs.append(str(p.resolve()))
    return dirs


def _build_requirements_met() -> bool:
    """Whether this environment satisfies pyproject.toml's [build-system] requires."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        import tomllib
        from packaging.requirements import Requirement
    except ImportError:  # Python 3.10, or no packaging: let pip isolate the build
        return False
    requires = tomllib.loads((REPO / "pyproject.toml").read_text())["build-system"]["requires"]
    for spec in requires:
        req = Requirement(spec)
        try:
            if not req.specifier.contains(version(req.name), prereleases=True):
                return False
        except PackageNotFoundError:
            return False
    return True


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """Build the wheel, install it into a fresh venv; return (wheel, venv python, site-packages, workdir)."""
    base = tmp_path_factory.mktemp("packaging")
    src = base / "src"
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(
        ".git", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis", "*.zarr",
        "outputs", "multirun", ".venv", "*.tmp"))
    wheels = base / "wheels"
    if _build_requirements_met():
        # Offline and fast: the build backend of this environment.
        build = ["--no-build-isolation", "--no-index"]
    else:
        # E.g. a fresh CI venv (Python 3.11's ensurepip brings setuptools 65, no wheel): pip
        # installs [build-system] requires into an isolated build environment from the index.
        build = []
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", *build, "-q", "-w", wheels, src], cwd=base)
    (wheel,) = wheels.glob("floesim-*.whl")

    venv = base / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=base)
    python = venv / "bin" / "python"
    # pip of the test environment installs into the new venv (which has no pip of its own).
    _run([sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--force-reinstall",
          "--no-index", "-q", wheel], cwd=base)
    site = Path(_run([python, "-I", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     cwd=base).stdout.strip())
    assert (site / "floesim" / "__init__.py").is_file(), sorted(p.name for p in site.iterdir())
    deps = _dependency_dirs(base)
    assert deps, "found no site directories of the test interpreter"
    (site / "_floesim_test_dependencies.pth").write_text("".join(d + "\n" for d in deps))
    work = base / "work"
    work.mkdir()
    return wheel, python, site, work


def test_wheel_contains_package_configs_and_entry_points(installed):
    wheel = installed[0]
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        dist_info = next(n.split("/")[0] for n in names if n.split("/")[0].endswith(".dist-info"))
        entry_points = zf.read(f"{dist_info}/entry_points.txt").decode()
    configs = sorted(p.relative_to(REPO / "conf").as_posix()
                     for pattern in ("*.yaml", "*/*.yaml") for p in (REPO / "conf").glob(pattern))
    assert "config.yaml" in configs and "scene/default.yaml" in configs
    missing = [c for c in configs if f"floesim/conf/{c}" not in names]
    assert not missing, f"configs missing from {wheel.name}: {missing}"
    modules = ["floesim/__init__.py", "floesim/engine/cli.py", "floesim/engine/simulation.py", "floesim/conf/__init__.py",
               "floesim/plugins/__init__.py", "floesim/plugins/drag/__init__.py", "floesim/plugins/drag/quadrature.py"]
    assert not [m for m in modules if m not in names]
    for py in list(REPO.glob("core/**/*.py")) + list(REPO.glob("plugins/**/*.py")):
        folder, prefix = ("core", "floesim") if py.is_relative_to(REPO / "core") else ("plugins", "floesim/plugins")
        target = f"{prefix}/{py.relative_to(REPO / folder).as_posix()}"
        assert target in names, f"{py.relative_to(REPO)} not packaged as {target}"
    top = {n.split("/")[0] for n in names}
    assert top == {"floesim", dist_info}, f"unexpected top-level entries in the wheel: {top}"
    assert re.search(r"^floesim\s*=\s*floesim\.engine\.cli:main$", entry_points, re.M), entry_points
    assert re.search(r"^floesim-plot\s*=\s*floesim\.analysis\.plot_cli:entry$", entry_points, re.M), entry_points
    data = sorted(p.relative_to(REPO / "core").as_posix() for p in (REPO / "core" / "data").glob("*.geojson"))
    assert "data/nares_coast.geojson" in data
    assert not [d for d in data if f"floesim/{d}" not in names], f"data files missing from {wheel.name}"
    for plugin in ("drag", "ab2", "boundaries"):
        assert re.search(rf"^{plugin}\s*=\s*floesim\.plugins\.", entry_points, re.M), entry_points


def test_installed_floesim_is_the_wheel_not_the_repo(installed):
    _, python, site, work = installed
    code = ("import floesim, floesim.plugins.drag, floesim.conf, importlib.metadata as m; "
            "print(floesim.__file__); print(floesim.plugins.drag.__file__); print(floesim.conf.__file__); "
            "print(m.distribution('floesim').locate_file('')); "
            "print(sorted(ep.value for ep in m.entry_points(group='floesim.plugins')))")
    out = _run([python, "-I", "-c", code], cwd=work).stdout.splitlines()
    for path in out[:4]:
        assert _inside(Path(path), site), f"{path} is not in the temporary venv ({site})"
        assert not _inside(Path(path), REPO), f"{path} is in the repo"
    assert "floesim.plugins.drag:DragPlugin" in out[4]


def test_console_script_runs_from_the_wheel(installed):
    _, python, site, work = installed
    script = python.parent / "floesim"
    assert script.is_file()
    store = work / "o.zarr"
    out = _run([script, "run.steps=5", "floes.count=20", "output.every=5", f"output.path={store}"], cwd=work,
               check=False)
    assert out.returncode == 0, f"exit {out.returncode}\nstdout:\n{out.stdout}\nstderr:\n{out.stderr}"
    assert re.search(rf"^floesim: 5 steps, 20 floes, [\d.]+ s wall \(\d+ steps/s\), output: {re.escape(str(store))}$",
                     out.stdout, re.M), out.stdout
    assert re.search(r"^floesim: scene default, 20 floes, \d+ processes, 5 steps of 3 s", out.stdout, re.M), out.stdout
    assert "floesim pipeline" not in out.stdout  # the table is behind -v
    # The kernels that ran were compiled from the installed copy (numba writes its cache beside the source).
    assert list((site / "floesim" / "plugins" / "drag" / "__pycache__").glob("*.nbi")), \
        "no numba cache next to the installed drag plugin: the console script did not run the wheel's code"
    assert not (REPO / "o.zarr").exists()

    import xarray as xr

    tree = xr.open_datatree(str(store), engine="zarr")
    assert "floes" in tree.children and "summary" in tree.children
    floes = tree["floes"].to_dataset()
    assert "floe_id" in floes.variables
    assert floes.sizes["record"] == 40  # 20 floes at steps 0 and 5
    assert sorted(set(floes.floe_id.values.tolist())) == list(range(20))
    assert tree["summary"].to_dataset().sizes["time"] == 2


def test_installed_nares_scene_and_plot_command(installed):
    """The shipped coastline resolves from the installed package; floesim-plot runs from the wheel."""
    _, python, site, work = installed
    store = work / "nares.zarr"
    out = _run([python.parent / "floesim", "scene=nares", "run.steps=2", "output.every=1", f"output.path={store}"],
               cwd=work, check=False)
    assert out.returncode == 0, f"exit {out.returncode}\nstdout:\n{out.stdout}\nstderr:\n{out.stderr}"
    config = _run([python, "-I", "-c", "import floesim.engine.config as c; print(c.data_path('nares_coast.geojson'))"],
                  cwd=work).stdout.strip()
    assert _inside(Path(config), site), config
    png = work / "nares.png"
    out = _run([python.parent / "floesim-plot", "frame", store, "-o", png], cwd=work, check=False)
    assert out.returncode == 0, f"exit {out.returncode}\nstdout:\n{out.stdout}\nstderr:\n{out.stderr}"
    assert png.stat().st_size > 10_000
