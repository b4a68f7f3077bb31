"""Dependencies point one way: planner imports no Textual, pymavlink or project package; groundctl and
sitl_sim never import each other (they meet only over MAVLink on a socket)."""

from __future__ import annotations

import ast
import subprocess
import sys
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
for info in pkgutil.iter_modules(planner.__path__):
    importlib.import_module(f"planner.{info.name}")
print("imported", len(list(pkgutil.iter_modules(planner.__path__))))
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


KNOWN_CYCLES = [
    sorted(["groundctl.controller", "groundctl.controller_host", "groundctl.fleet_links", "groundctl.guard",
            "groundctl.launch", "groundctl.low_fuel", "groundctl.operator_commands", "groundctl.replanning",
            "groundctl.report", "groundctl.vehicle_runtime"]),
]
"""The one cycle left: FleetController's mixins and the modules that take the controller as an argument (type
only). It goes with the mixins (docs/architecture.md, 'Next'); the list must shrink, never grow."""


def test_no_import_cycle_but_the_known_one() -> None:
    assert cycles(import_graph()) == KNOWN_CYCLES


def test_no_import_cycle_at_run_time() -> None:
    """Without the type-only imports the graph has no cycle at all."""
    graph = import_graph()
    for name in graph:
        path = ROOT / (name.replace(".", "/") + ".py")
        if not path.exists():
            path = ROOT / name.replace(".", "/") / "__init__.py"
        tree = ast.parse(path.read_text())
        type_only = [n for n in ast.walk(tree) if isinstance(n, ast.If) and "TYPE_CHECKING" in ast.unparse(n.test)]
        for block in type_only:
            for node in ast.walk(block):
                if isinstance(node, ast.ImportFrom) and node.module:
                    graph[name].discard(node.module)
                    graph[name].difference_update(f"{node.module}.{a.name}" for a in node.names)
    assert cycles(graph) == []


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
