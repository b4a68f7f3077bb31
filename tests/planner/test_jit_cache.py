"""planner.search.jit_cache drops the kernel's numba cache exactly when one of the kernel's sources changed."""

from __future__ import annotations

from pathlib import Path

from planner.search.jit_cache import KERNEL_MODULES, drop_stale_cache


def _tree(root: Path) -> list[Path]:
    for name in KERNEL_MODULES:
        (root / f"{name}.py").write_text(f"# {name}\n")
    (root / "__pycache__").mkdir()
    cached = [root / "__pycache__" / f"{name}.run-42.py311.{ext}" for name in KERNEL_MODULES for ext in ("nbi", "nbc")]
    for path in cached:
        path.write_bytes(b"machine code")
    return cached


def test_an_edit_to_any_kernel_module_drops_every_kernel_cache_file(tmp_path: Path) -> None:
    cached = _tree(tmp_path)
    other = tmp_path / "__pycache__" / "cost.outcome-7.py311.nbi"
    other.write_bytes(b"not the kernel's")
    assert drop_stale_cache(tmp_path)  # no stamp yet: the cache is of unknown sources
    assert not any(path.exists() for path in cached) and other.exists()

    for path in cached:  # numba compiles again and writes new files
        path.write_bytes(b"machine code")
    assert not drop_stale_cache(tmp_path)  # same sources: kept
    assert all(path.exists() for path in cached)

    (tmp_path / "goal_search.py").write_text("# goal_search, edited\n")  # a callee only
    assert drop_stale_cache(tmp_path)
    assert not any(path.exists() for path in cached)


def test_a_missing_cache_directory_is_created_with_its_stamp(tmp_path: Path) -> None:
    for name in KERNEL_MODULES:
        (tmp_path / f"{name}.py").write_text(f"# {name}\n")
    assert drop_stale_cache(tmp_path)
    assert not drop_stale_cache(tmp_path)


CHECK_ON_FIRST_USE = """
import importlib, pathlib, pkgutil

reads = []
read_text = pathlib.Path.read_text
def spy(self, *args, **kwargs):
    if self.name == "numba-kernel-sources.sha256":
        reads.append(str(self))
    return read_text(self, *args, **kwargs)
pathlib.Path.read_text = spy

import planner.search
for info in pkgutil.walk_packages(planner.search.__path__, "planner.search."):
    importlib.import_module(info.name)
assert reads == [], "an import checked the cache"

from planner.search.astar import plan_route
from planner.world.grid import FuelParams, empty_world
from planner.world.route import RouteQuery
from planner.world.types import Cell

world = empty_world((4, 4, 2), fuel=FuelParams(20.0, 2.0))
for _ in range(2):
    plan_route(world, RouteQuery(Cell(0, 0, 0), Cell(3, 3, 1), horizon=30))
assert len(reads) == 1, reads
print("ok")
"""


def test_the_cache_is_checked_once_at_the_first_kernel_call_not_at_import() -> None:
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", CHECK_ON_FIRST_USE], capture_output=True, text=True, timeout=300,
                          cwd=Path(__file__).resolve().parents[2])
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-2000:]
