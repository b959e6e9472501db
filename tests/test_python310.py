"""Python 3.10, the oldest version pyproject.toml allows (issue 31 item 5).

`import tomllib` (3.11+) once made every real `jaxwing design` fail on 3.10. Checked
here on any interpreter: every source file parses with Python 3.10's grammar, and
`tomllib` is imported only under a `sys.version_info >= (3, 11)` guard (with tomli,
a dependency on 3.10, otherwise) or from `jaxwing.aircraft`, which holds that guard.
Where a Python 3.10 interpreter with jaxwing's dependencies is at hand (the
JAXWING_PYTHON310 environment variable, else `python3.10` on PATH), the definition
reader and a test module that reads TOML run on it.
"""

import ast
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted(p for d in ("jaxwing", "tests", "benchmarks", "optimise") for p in (ROOT / d).rglob("*.py"))
#: standard-library modules that Python 3.10 lacks
NEW_IN_311 = {"tomllib", "wsgiref.types"}


def test_every_source_file_parses_with_the_python_310_grammar():
    bad = []
    for p in SOURCES:
        try:
            ast.parse(p.read_text(encoding="utf-8"), str(p), feature_version=(3, 10))
        except SyntaxError as e:
            bad.append(f"{p.relative_to(ROOT)}:{e.lineno}: {e.msg}")
    assert not bad, bad


def _guarded(tree):
    """The nodes inside an `if sys.version_info >= (3, 11):` branch (not its else)."""
    inside = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "version_info" in ast.unparse(node.test):
            for child in node.body:
                inside.update(id(n) for n in ast.walk(child))
    return inside


def test_modules_new_in_python_311_are_imported_only_behind_a_version_guard():
    bad = []
    for p in SOURCES:
        tree = ast.parse(p.read_text(encoding="utf-8"))
        guarded = _guarded(tree)
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 else []
            if any(n in NEW_IN_311 for n in names) and id(node) not in guarded:
                bad.append(f"{p.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")
    assert not bad, f"unguarded imports (take tomllib from jaxwing.aircraft): {bad}"


def _python310():
    """A Python 3.10 interpreter that can import jaxwing's dependencies, or None."""
    for exe in (os.environ.get("JAXWING_PYTHON310"), shutil.which("python3.10")):
        if not exe:
            continue
        try:
            p = subprocess.run([exe, "-c", "import sys, jax, equinox, numpy, tomli; assert sys.version_info[:2] == "
                                "(3, 10)"], capture_output=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired):
            continue
        if p.returncode == 0:
            return exe
    return None


def test_the_definition_reader_runs_on_python_310():
    exe = _python310()
    if exe is None:
        pytest.skip("no Python 3.10 with jax, equinox, numpy and tomli (set JAXWING_PYTHON310)")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(ROOT / "tests")]))
    code = ("import jaxwing.aircraft as a, test_load_cases as t; print(a.load_aircraft('a320_200').name); "
            "t.test_roll_cases_need_an_aileron()")
    p = subprocess.run([exe, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.splitlines()[0] == "Airbus A320-200"
