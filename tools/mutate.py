#!/usr/bin/env python
"""Mutation harness: does the test suite catch small, plausible physics bugs?

Each curated mutant (:mod:`mutants`, next to this file) is one exact source
snippet replaced by a plausible bug (a coefficient off by 1 %, a term
dropped, an index swapped, an old value used instead of a new one) plus the
tests that should catch it.  For each mutant the harness

1. copies a scratch tree (``floesim/`` built from ``core/``, ``plugins/``,
   ``conf/``; ``tests/``; ``pyproject.toml``; a generated ``.dist-info``
   holding the plugin entry points) into a temporary directory — the working
   tree is never touched, so Ctrl-C leaves it as it was;
2. replaces the snippet (it must occur exactly once: a snippet no longer in
   the file is ``stale``, an error, never a kill);
3. runs the mutant's tests with ``PYTHONPATH`` on the scratch tree, with
   ``NUMBA_DISABLE_JIT=1`` unless the mutant says ``jit=True`` (then the
   numba caches of the mutated module and of every module importing it are
   deleted, since numba does not invalidate a cached caller when a callee in
   another file changes);
4. records ``killed`` (a selected test failed), ``timeout`` (counted as
   killed), ``survived`` (all passed), or ``error`` (stale snippet, baseline
   failure, collection error).

Before the mutants, a baseline run of every selection on the unmutated tree
must pass (it also warms the numba caches that the ``jit`` mutants start
from).  A survivor marked ``equivalent`` in :mod:`mutants` (with the reason
it cannot change anything observable) is left out of the score.

Usage (from the repository root, with the project's environment)::

    python tools/mutate.py                 # all mutants; writes tools/mutation_results.json
    python tools/mutate.py --list          # the mutants, their files and tests
    python tools/mutate.py --only NAME ... # some mutants (results file untouched unless --output)
    python tools/mutate.py --jobs 2        # mutants in parallel (default 1)
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_RESULTS = REPO / "tools" / "mutation_results.json"
# Package directories of the scratch tree: floesim/ is core/, floesim/plugins/ plugins/, floesim/conf/ conf/.
PACKAGE_MAP = {"core": "floesim", "plugins": "floesim/plugins", "conf": "floesim/conf"}
COPIED = ("tests", "benchmarks", "scripts")
KILLED, SURVIVED, TIMEOUT, ERROR, EQUIVALENT = "killed", "survived", "timeout", "error", "equivalent"


@dataclass
class Mutant:
    """One curated bug: replace ``find`` (exact, once) by ``replace`` in ``file`` (repository path)."""

    name: str
    area: str  # the process or layer it belongs to (collision, drag, output, ...)
    file: str
    find: str
    replace: str
    tests: list  # pytest node ids (files or file::test)
    jit: bool = False  # run with numba compiling (the tests are too slow in pure Python)
    note: str = ""  # what the bug is
    equivalent: str = ""  # why no observable behaviour changes (excluded from the score if it survives)


@dataclass
class Result:
    name: str
    area: str
    file: str
    status: str
    seconds: float
    detail: str = ""
    tests: list = field(default_factory=list)


# ----------------------------------------------------------------- scratch tree
def tree_path(repo_path: str) -> str:
    """Where a repository file lives in the scratch tree (``core/x.py`` → ``floesim/x.py``)."""
    top, _, rest = repo_path.partition("/")
    if top in PACKAGE_MAP:
        return f"{PACKAGE_MAP[top]}/{rest}"
    return repo_path


def build_base_tree(dest: Path) -> None:
    """The unmutated scratch tree: the package laid out for import, tests, a dist-info with entry points."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".pytest_cache", "*.zarr", "results")
    for top, target in sorted(PACKAGE_MAP.items(), key=lambda kv: kv[1].count("/")):
        shutil.copytree(REPO / top, dest / target, ignore=ignore, dirs_exist_ok=True)
    for top in COPIED:
        if (REPO / top).exists():
            shutil.copytree(REPO / top, dest / top, ignore=ignore)
    shutil.copy2(REPO / "pyproject.toml", dest / "pyproject.toml")
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    info = dest / f"floesim-{project['version']}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: floesim\nVersion: {project['version']}\n")
    lines = []
    for group, entries in project.get("entry-points", {}).items():
        lines.append(f"[{group}]")
        lines += [f"{name} = {value}" for name, value in entries.items()]
    for group, entries in (("console_scripts", project.get("scripts", {})),):
        lines.append(f"[{group}]")
        lines += [f"{name} = {value}" for name, value in entries.items()]
    (info / "entry_points.txt").write_text("\n".join(lines) + "\n")


def module_name(tree_file: str) -> str:
    return tree_file[:-3].replace("/", ".") if tree_file.endswith(".py") else ""


def dependents(tree: Path, tree_file: str) -> set:
    """Scratch-tree files that import the module of ``tree_file``, transitively (and itself)."""
    sources = {str(p.relative_to(tree)): p.read_text() for p in (tree / "floesim").rglob("*.py")}
    found = {tree_file}
    frontier = [tree_file]
    while frontier:
        leaf = Path(frontier.pop()).stem
        pattern = re.compile(rf"^\s*(from|import)\s.*\b{re.escape(leaf)}\b", re.M)
        for path, text in sources.items():
            if path not in found and pattern.search(text):
                found.add(path)
                frontier.append(path)
    return found


def drop_numba_caches(tree: Path, files) -> None:
    for f in files:
        cache = (tree / f).parent / "__pycache__"
        stem = Path(f).stem
        for p in cache.glob(f"{stem}.*.nb[ic]"):
            p.unlink()


def apply_mutant(tree: Path, m: Mutant) -> str | None:
    """Apply ``m`` in ``tree``; return an error text if it cannot be applied."""
    target = tree / tree_path(m.file)
    if not target.exists():
        return f"stale: {m.file} does not exist"
    text = target.read_text()
    count = text.count(m.find)
    if count == 0:
        return f"stale: snippet not found in {m.file}"
    if count > 1:
        return f"ambiguous: snippet occurs {count} times in {m.file}"
    new = text.replace(m.find, m.replace)
    tmp = target.with_suffix(".mutating")
    tmp.write_text(new)
    os.replace(tmp, target)  # a new inode (and mtime): numba sees a changed source
    return None


# ------------------------------------------------------------------- running
_running: set = set()
_running_lock = threading.Lock()


def run_pytest(tree: Path, tests, jit: bool, timeout: float, junit: Path | None = None):
    """Run ``tests`` in ``tree``; return ``(returncode or None on timeout, output, seconds)``."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env["PYTHONPATH"] = str(tree)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    if jit:
        env.pop("NUMBA_DISABLE_JIT", None)
    else:
        env["NUMBA_DISABLE_JIT"] = "1"
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-p", "no:randomly",
           "-o", "addopts=-rf", *tests]
    if junit is not None:
        cmd[cmd.index("-x")] = "--tb=short"  # the baseline runs everything
        cmd.append(f"--junitxml={junit}")
    start = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=tree, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    with _running_lock:
        _running.add(proc)
    try:
        out, _ = proc.communicate(timeout=timeout)
        code = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        code = None
    finally:
        with _running_lock:
            _running.discard(proc)
    return code, out, time.monotonic() - start


def first_failure(output: str) -> str:
    for line in output.splitlines():
        if line.startswith(("FAILED ", "ERROR ")):
            return line[:300]
    tail = [line for line in output.splitlines() if line.strip()]
    return tail[-1][:300] if tail else ""


def baseline(base: Path, mutants, log) -> dict:
    """Run every selection once on the unmutated tree; return ``{(jit, test): seconds or None if it failed}``."""
    import xml.etree.ElementTree as ET

    status = {}
    for jit in (True, False):
        tests = sorted({t for m in mutants if m.jit == jit for t in m.tests})
        if not tests:
            continue
        junit = base / f".baseline-{'jit' if jit else 'nojit'}.xml"
        log(f"baseline ({'numba' if jit else 'NUMBA_DISABLE_JIT=1'}): {len(tests)} selections ...")
        code, out, seconds = run_pytest(base, tests, jit, timeout=6 * 3600, junit=junit)
        cases = []
        if junit.exists():
            for case in ET.parse(junit).getroot().iter("testcase"):
                file = case.get("classname", "").replace(".", "/") + ".py"
                failed = any(child.tag in ("failure", "error") for child in case)
                cases.append((f"{file}::{case.get('name')}", float(case.get("time", 0)), failed))
        for t in tests:
            mine = [c for c in cases if c[0] == t or c[0].startswith(t + "::") or c[0].startswith(t + "[")]
            ok = bool(mine) and not any(c[2] for c in mine)
            status[(jit, t)] = sum(c[1] for c in mine) if ok else None
            if not ok:
                log(f"  baseline FAILS or collects nothing: {t}")
        log(f"  {seconds:.0f} s (pytest exit {code})")
    return status


def run_mutant(base: Path, m: Mutant, base_status: dict, scratch_root: Path) -> Result:
    start = time.monotonic()
    result = Result(m.name, m.area, m.file, ERROR, 0.0, tests=list(m.tests))
    times = [base_status.get((m.jit, t)) for t in m.tests]
    if any(t is None for t in times):
        result.detail = "baseline: a selected test fails or is not collected on the unmutated tree"
        return result
    tree = Path(tempfile.mkdtemp(prefix=f"{m.name[:40]}-", dir=scratch_root))
    try:
        shutil.copytree(base, tree, dirs_exist_ok=True, ignore=shutil.ignore_patterns(".baseline-*"))
        problem = apply_mutant(tree, m)
        if problem:
            result.detail = problem
            return result
        if m.jit:
            drop_numba_caches(tree, dependents(tree, tree_path(m.file)))
        # Generous: numba recompiles the mutated module's kernels (and their callers) when jit.
        timeout = 10 * sum(times) + (900 if m.jit else 120)
        code, out, _ = run_pytest(tree, m.tests, m.jit, timeout)
        if code is None:
            result.status, result.detail = TIMEOUT, f"no result within {timeout:.0f} s"
        elif code == 0:
            result.status = EQUIVALENT if m.equivalent else SURVIVED
            result.detail = m.equivalent
        elif code == 1:
            result.status, result.detail = KILLED, first_failure(out)
        else:
            result.detail = f"pytest exit {code}: {first_failure(out)}"
    finally:
        result.seconds = round(time.monotonic() - start, 1)
        shutil.rmtree(tree, ignore_errors=True)
    return result


def score(results) -> dict:
    counted = [r for r in results if r.status != EQUIVALENT]
    killed = sum(r.status in (KILLED, TIMEOUT) for r in counted)
    return {"mutants": len(results), "killed": killed, "timeout": sum(r.status == TIMEOUT for r in results),
            "survived": sum(r.status == SURVIVED for r in results), "equivalent": len(results) - len(counted),
            "errors": sum(r.status == ERROR for r in results),
            "score": round(killed / len(counted), 4) if counted else None}


def table(results) -> str:
    rows = [("mutant", "area", "status", "s", "detail")]
    rows += [(r.name, r.area, r.status, f"{r.seconds:.0f}", r.detail[:90]) for r in results]
    widths = [max(len(row[k]) for row in rows) for k in range(4)]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row[:4], widths)) + "  " + row[4] for row in rows)


def git_commit() -> str:
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "core", "plugins", "conf", "tests"], cwd=REPO,
                               capture_output=True, text=True).stdout.strip()
        return head + ("+modified" if dirty else "")
    except OSError:
        return "unknown"


def main(argv=None) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from mutants import MUTANTS

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--only", nargs="+", metavar="NAME", help="run these mutants (names or fnmatch patterns)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--jobs", type=int, default=1, help="mutants run in parallel (default 1)")
    ap.add_argument("--output", type=Path, help=f"results file (default for a full run: {DEFAULT_RESULTS})")
    ap.add_argument("--keep", action="store_true", help="keep the scratch directory")
    args = ap.parse_args(argv)

    names = [m.name for m in MUTANTS]
    if len(set(names)) != len(names):
        raise SystemExit("mutants.py: duplicate mutant names")
    selected = MUTANTS
    if args.only:
        import fnmatch

        selected = [m for m in MUTANTS if any(fnmatch.fnmatch(m.name, pat) for pat in args.only)]
        if not selected:
            raise SystemExit(f"no mutant matches {args.only}; see --list")
    if args.list:
        for m in selected:
            found = (REPO / m.file).read_text().count(m.find) if (REPO / m.file).exists() else 0
            flag = "" if found == 1 else f"  [STALE: snippet found {found} times]"
            print(f"{m.name:40s} {m.area:16s} {m.file}  [{'numba' if m.jit else 'no-jit'}] {' '.join(m.tests)}{flag}")
            if m.note:
                print(f"{'':40s} {m.note}")
        print(f"{len(selected)} mutants")
        return 0
    output = args.output or (None if args.only else DEFAULT_RESULTS)

    def log(text):
        print(text, flush=True)

    scratch_root = Path(tempfile.mkdtemp(prefix="floesim-mutate-"))
    results = []
    pool = None
    try:
        base = scratch_root / "base"
        base.mkdir()
        build_base_tree(base)
        started = time.monotonic()
        base_status = baseline(base, selected, log)
        log(f"{len(selected)} mutants, {args.jobs} at a time (scratch {scratch_root})")
        pool = concurrent.futures.ThreadPoolExecutor(max_workers=max(1, args.jobs))
        futures = {pool.submit(run_mutant, base, m, base_status, scratch_root): m for m in selected}
        for fut in concurrent.futures.as_completed(futures):
            r = fut.result()
            results.append(r)
            log(f"[{len(results)}/{len(selected)}] {r.status:10s} {r.name} ({r.seconds:.0f} s) {r.detail[:120]}")
        pool.shutdown()
        order = {m.name: k for k, m in enumerate(selected)}
        results.sort(key=lambda r: order[r.name])
        s = score(results)
        print()
        print(table(results))
        print()
        print(f"score: {s['killed']} killed (timeouts included: {s['timeout']}) of {s['mutants'] - s['equivalent']} "
              f"non-equivalent mutants = {100 * (s['score'] or 0):.1f} %; {s['survived']} survived, "
              f"{s['equivalent']} equivalent, {s['errors']} errors")
        if output is not None:
            by_name = {m.name: m for m in selected}
            payload = {
                "commit": git_commit(),
                "command": "python tools/mutate.py" + (f" --only {' '.join(args.only)}" if args.only else ""),
                "wall_seconds": round(time.monotonic() - started),
                "summary": s,
                "mutants": [{**asdict(r), "note": by_name[r.name].note, "jit": by_name[r.name].jit,
                             "equivalent_reason": by_name[r.name].equivalent} for r in results],
            }
            output.write_text(json.dumps(payload, indent=1) + "\n")
            print(f"results: {output}")
        return 0 if s["survived"] == 0 and s["errors"] == 0 else 1
    except KeyboardInterrupt:
        print("\ninterrupted: stopping the running tests", file=sys.stderr)
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
        with _running_lock:
            for proc in list(_running):
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        return 130
    finally:
        if args.keep:
            print(f"scratch kept: {scratch_root}")
        else:
            shutil.rmtree(scratch_root, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
