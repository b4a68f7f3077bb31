"""Dependencies point one way: planner imports no Textual, pymavlink or project package; groundctl and
sitl_sim never import each other (they meet only over MAVLink on a socket)."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

BLOCKER = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in {"textual", "pymavlink", "groundctl", "sitl_sim", "click"}:
            raise ImportError(f"planner must not import {name}")
        return None
sys.meta_path.insert(0, Block())
import pkgutil, importlib, planner
found = list(pkgutil.walk_packages(planner.__path__, "planner."))
for info in found:
    importlib.import_module(info.name)
print("imported", len(found))
"""


def test_planner_imports_without_textual_pymavlink_or_the_other_packages() -> None:
    result = subprocess.run([sys.executable, "-c", BLOCKER], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("imported ")


def imported_packages(package: str) -> set[str]:
    found: set[str] = set()
    for path in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.add(node.module.split(".")[0])
    return found


@pytest.mark.parametrize(("package", "forbidden"), [("sitl_sim", "groundctl"), ("groundctl", "sitl_sim")])
def test_groundctl_and_sitl_sim_do_not_import_each_other(package: str, forbidden: str) -> None:
    assert forbidden not in imported_packages(package)


PACKAGES = ("planner", "sitl_sim", "groundctl")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """Every project module and the project modules it imports: top-level, inside functions and under
    TYPE_CHECKING alike (a cycle through type-only imports is still two modules that need each other)."""
    modules = {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(parent + ([node.module] if node.module else []))
                targets = [base] + [f"{base}.{alias.name}" for alias in node.names]
            found.update(t for t in targets if t in modules and t != name)
        graph[name] = found
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in sorted(graph[node]):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_cycles_finds_a_cycle() -> None:
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle() -> None:
    """No cycle in the whole import graph: top-level, function-local and type-only imports alike."""
    assert cycles(import_graph()) == []


IMPORT_ALL = """
import os, pkgutil, importlib
os.environ.pop("MAVLINK20", None)
before = dict(os.environ)
for package in ("planner", "sitl_sim", "groundctl"):
    for info in pkgutil.walk_packages(importlib.import_module(package).__path__, package + "."):
        if not info.name.startswith("sitl_sim.examples"):  # scripts: each sets up its own process
            importlib.import_module(info.name)
assert dict(os.environ) == before, set(os.environ.items()) ^ set(before.items())
print("ok")
"""


def test_importing_the_packages_changes_no_environment() -> None:
    """No import-time switch (pymavlink's MAVLINK20): every module speaks MAVLink 2 through the v20 dialect."""
    result = subprocess.run([sys.executable, "-c", IMPORT_ALL], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"


def test_one_class_per_name() -> None:
    """A class name means one thing across the three packages (two ``VehicleLink`` were two different things)."""
    seen: dict[str, list[str]] = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.ClassDef):
                    seen.setdefault(node.name, []).append(str(path.relative_to(ROOT)))
    assert {name: where for name, where in seen.items() if len(where) > 1} == {}


@pytest.mark.parametrize("package", ["groundctl", "sitl_sim"])
def test_no_module_named_like_the_standard_library(package: str) -> None:
    shadowing = sorted(p.stem for p in (ROOT / package).rglob("*.py") if p.stem in sys.stdlib_module_names)
    assert shadowing == []


PROJECT = ("planner", "groundctl", "sitl_sim", "benchmarks")


def module_aliases(tree: ast.Module, root: Path) -> dict[str, str]:
    """Local name -> project module, for the names a module binds to other project modules."""
    aliases: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in PROJECT and alias.asname:
                    aliases[alias.asname] = alias.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                if full.split(".")[0] in PROJECT and (root / (full.replace(".", "/") + ".py")).exists():
                    aliases[alias.asname or alias.name] = full
    return aliases


def private_cross_imports(root: Path) -> list[str]:
    """Private names (leading underscore) one module takes from a module of another (sub)package.

    Both ``from pkg.mod import _name`` and ``mod._name`` through an imported module count. Tests may look
    inside; the shipped packages and the benchmarks may not.
    """
    found: list[str] = []
    for package in PROJECT:
        for path in sorted((root / package).rglob("*.py")):
            here = ".".join(path.relative_to(root).with_suffix("").parts)
            home = here.rpartition(".")[0] if path.name != "__init__.py" else here
            tree = ast.parse(path.read_text(), str(path))
            aliases = module_aliases(tree, root)
            for node in ast.walk(tree):
                if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                        and node.module.split(".")[0] in PROJECT and node.module.rpartition(".")[0] != home:
                    found += [f"{here}: from {node.module} import {a.name}" for a in node.names
                              if a.name.startswith("_") and not a.name.startswith("__")]
                elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                        and node.attr.startswith("_") and not node.attr.startswith("__"):
                    target = aliases.get(node.value.id)
                    if target is not None and target.rpartition(".")[0] != home:
                        found.append(f"{here}: {target}.{node.attr}")
    return found


def test_no_module_takes_a_private_name_from_another_package() -> None:
    assert private_cross_imports(ROOT) == []


def test_the_private_import_check_sees_both_forms(tmp_path: Path) -> None:
    (tmp_path / "planner" / "a").mkdir(parents=True)
    (tmp_path / "planner" / "b").mkdir()
    (tmp_path / "planner" / "a" / "x.py").write_text("_hidden = 1\nshown = 2\n")
    (tmp_path / "planner" / "a" / "y.py").write_text("from planner.a.x import _hidden\n")  # same package: allowed
    (tmp_path / "planner" / "b" / "z.py").write_text(
        "from planner.a.x import _hidden, shown\nfrom planner.a import x\nx._hidden\nx.shown\n")
    assert private_cross_imports(tmp_path) == [
        "planner.b.z: from planner.a.x import _hidden",
        "planner.b.z: planner.a.x._hidden",
    ]


def wheel_packages() -> list[str]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    packages: list[str] = config["tool"]["hatch"]["build"]["targets"]["wheel"]["packages"]
    return packages


def test_benchmarks_are_outside_the_wheel() -> None:
    shipped = wheel_packages()
    assert "benchmarks" not in shipped
    benches = [str(p.relative_to(ROOT)) for package in shipped for p in (ROOT / package).rglob("bench*.py")]
    assert benches == []
    # networkx is a test-only extra: nothing that ships may import it.
    assert all("networkx" not in imported_packages(package) for package in shipped)
    assert "networkx" in imported_packages("benchmarks")


def test_every_benchmark_command_in_the_docs_names_a_module() -> None:
    texts = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    named = {m for path in texts for m in re.findall(r"python -m (benchmarks\.\w+)", path.read_text())}
    assert named, "the README shows how to run the benchmarks"
    missing = [m for m in sorted(named) if not (ROOT / (m.replace(".", "/") + ".py")).exists()]
    assert missing == []


@pytest.mark.parametrize("package", ["planner", "groundctl", "sitl_sim", "benchmarks", "tests"])
def test_every_command_line_is_click(package: str) -> None:
    assert "argparse" not in imported_packages(package)
