"""The package's layers follow the data flow, and no module imports a later layer
(issue 32 item 4): every `import` and `from ... import` in every module under
jaxwing/, at the top level and inside functions, is read with `ast` and checked
against the order below. A module may import its own layer and the layers below it;
the two physics packages of one layer, structures and aerodynamics, also do not import
each other (they meet in coupling)."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "jaxwing"

#: Bottom to top. A name stands for the module or sub-package and everything below it;
#: "jaxwing._*" for the private helpers (`_checks`, `_status`, `_compile`, ...).
LAYERS = (
    ("jaxwing", "jaxwing._*", "jaxwing.parallel", "jaxwing.data"),
    ("jaxwing.geometry",),
    ("jaxwing.structures", "jaxwing.aerodynamics"),
    ("jaxwing.coupling",),
    ("jaxwing.loads",),
    ("jaxwing.io", "jaxwing.aircraft"),
    ("jaxwing.design",),
    ("jaxwing.optimisation",),
    ("jaxwing.cli", "jaxwing.plots"),
)
#: Units of one layer that must not import each other.
PEERS = ({"jaxwing.structures", "jaxwing.aerodynamics"},)


def _unit(module: str) -> tuple[int, str]:
    """(layer, unit) of a jaxwing module: the unit is the entry of `LAYERS` it falls
    under (the longest that matches)."""
    best = None
    for rank, names in enumerate(LAYERS):
        for name in names:
            if name.endswith("._*"):
                parts = module.split(".")
                hit = len(parts) >= 2 and parts[0] == "jaxwing" and parts[1].startswith("_")
                unit = ".".join(parts[:2]) if hit else None
            else:
                hit = module == name or module.startswith(name + ".")
                unit = name
            if hit and (best is None or len(unit) > len(best[1])):
                best = (rank, unit)
    assert best is not None, f"{module} is in no layer: add it to LAYERS in {__file__}"
    return best


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(module: str, path: Path, known: dict[str, Path]):
    """(line, imported jaxwing module) of every import statement in the file, wherever
    it stands; `from pkg import name` counts as importing `pkg.name` where that is a
    module."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                yield node.lineno, sub if sub in known else source


def upward_imports() -> list[str]:
    known = _modules()
    found = []
    for module, path in known.items():
        rank, unit = _unit(module)
        for line, target in _imports(module, path, known):
            if target != "jaxwing" and not target.startswith("jaxwing."):
                continue
            t_rank, t_unit = _unit(target)
            if t_rank < rank or (t_rank == rank and {unit, t_unit} not in PEERS):
                continue
            found.append(f"{path.relative_to(PACKAGE.parent)}:{line}: {module} imports {target}")
    return sorted(set(found))


def test_every_module_has_a_layer():
    for module in _modules():
        _unit(module)


def test_no_module_imports_a_higher_layer():
    assert upward_imports() == []


def test_the_check_sees_lazy_and_relative_imports(tmp_path):
    """The reader itself: an import inside a function and a relative one are seen."""
    src = "def f():\n    from jaxwing.cli import main\n\nfrom ..design import build\n"
    path = tmp_path / "mesh.py"
    path.write_text(src)
    known = {"jaxwing.design.build": path, "jaxwing.cli": path}
    assert sorted(t for _, t in _imports("jaxwing.geometry.mesh", path, known)) == [
        "jaxwing.cli", "jaxwing.design.build"]
