"""No dead code: every function of the shipped packages is used by the shipped packages.

An AST scan: a function counts as used when its name is read somewhere in planner, sitl_sim or groundctl
(a call, an attribute, an import, a name in a string such as a click entry point), when a framework calls
it by its name (dunder methods, Textual's compose/on_/watch_/action_ hooks, Message.can_replace), or when
its module dispatches to it by a name prefix (``getattr(self, "_on_" + kind)``). Use by tests alone does not
count: a function only the tests call is dead weight in the wheel.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("planner", "sitl_sim", "groundctl")
FRAMEWORK_HOOKS = re.compile(r"^(__\w+__|compose|render\w*|on_\w+|watch_\w+|action_\w+|validate_\w+|"
                             r"compute_\w+|main|can_replace)$")

PUBLIC_ONLY_TO_CALLERS_OUTSIDE = {
    "groundctl/commands.py": {"rtl", "request_message"},
    "groundctl/event_recorder.py": {"read_events"},
    "groundctl/mission_client.py": {"upload_many", "items_equivalent"},
    "groundctl/tui/widgets/event_log.py": {"lines_text"},
    "groundctl/tui/widgets/fleet_table.py": {"row_count", "cell_text"},
    "planner/search/heuristic.py": {"steps_to_go"},
    "planner/search/reservations.py": {"hold_path", "hold_forever"},
}
"""API kept for callers outside the packages: the MAVLink commands and mission client a script or a test
drives a vehicle with, the event-log reader, the widgets' text views the pilot tests read, the planner's
documented query functions (docs/search.md, docs/fleet.md)."""

IN_MODULES_UNDER_ANOTHER_CHANGE = {
    "groundctl/bringup.py": {"start_auto", "upload_verified"},
    "groundctl/cli.py": {"format_table"},
    "groundctl/link.py": {"silence_s"},
    "groundctl/transport.py": {"break_transport"},
}
"""Unused, in the modules the link-hardening and exit-code work is rewriting now: removed there."""


def unused_functions() -> dict[str, set[str]]:
    """For each module (path relative to the root), the functions nothing in the packages uses."""
    defined: dict[str, set[str]] = {}
    dispatched: dict[str, list[str]] = {}
    used: set[str] = set()
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            where = str(path.relative_to(ROOT))
            for node in ast.walk(ast.parse(path.read_text(), where)):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    if not any(isinstance(d, ast.Call) or (isinstance(d, ast.Attribute) and d.attr == "setter")
                               for d in node.decorator_list):  # registered by a decorator (click, Textual)
                        defined.setdefault(where, set()).add(node.name)
                elif isinstance(node, ast.Name):
                    used.add(node.id)
                elif isinstance(node, ast.Attribute):
                    used.add(node.attr)
                elif isinstance(node, ast.ImportFrom):
                    used.update(alias.name for alias in node.names)
                elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                    used.update(re.findall(r"[A-Za-z_]\w*", node.value))
                if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "getattr"
                        and len(node.args) >= 2 and isinstance(node.args[1], ast.BinOp)
                        and isinstance(node.args[1].left, ast.Constant)):
                    dispatched.setdefault(where, []).append(str(node.args[1].left.value))
    used.update(re.findall(r":(\w+)\"", (ROOT / "pyproject.toml").read_text()))  # console-script entry points
    result: dict[str, set[str]] = {}
    for where, names in defined.items():
        prefixes = dispatched.get(where, [])
        dead = {n for n in names if n not in used and not FRAMEWORK_HOOKS.match(n)
                and not any(n.startswith(p) for p in prefixes)}
        if dead:
            result[where] = dead
    return result


def test_the_scan_finds_an_unused_function(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    package = tmp_path / "planner"
    package.mkdir()
    (package / "m.py").write_text("def used():\n    return 1\n\n\ndef unused():\n    return used()\n")
    (tmp_path / "pyproject.toml").write_text("")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    for name in ("sitl_sim", "groundctl"):
        (tmp_path / name).mkdir()
    assert unused_functions() == {"planner/m.py": {"unused"}}


def test_no_unused_function() -> None:
    expected: dict[str, set[str]] = {}
    for table in (PUBLIC_ONLY_TO_CALLERS_OUTSIDE, IN_MODULES_UNDER_ANOTHER_CHANGE):
        for where, names in table.items():
            expected.setdefault(where, set()).update(names)
    assert unused_functions() == expected
