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
