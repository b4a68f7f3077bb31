"""The README's own headless fly command, exactly as written, from the root of a fresh clone (relative paths)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.timeout(420)]


def readme_fly_headless_command() -> str:
    """The README's ``groundctl fly ... --headless`` line, without its comment."""
    readme = (ROOT / "README.md").read_text()
    lines = [ln.split("#", 1)[0].strip() for ln in readme.splitlines()
             if ln.startswith("groundctl fly ") and "--headless" in ln and "--out out/" in ln]
    assert len(lines) == 1, lines
    return lines[0]


def fresh_clone(dest: Path) -> Path:
    """``git clone`` of this repository's HEAD into ``dest``, with the search kernel's numba cache copied in.

    The cache is keyed on each source file's mtime and size, so the copied sources get the original mtimes:
    the clone then loads the kernel in half a second instead of compiling it for 30-60 s.
    """
    subprocess.run(["git", "clone", "-q", str(ROOT), str(dest)], check=True, timeout=120)
    for cache in (ROOT / "planner").rglob("__pycache__"):
        files = [*cache.glob("*.nbi"), *cache.glob("*.nbc"), *cache.glob("numba-kernel-sources.sha256")]
        if not files:
            continue
        package = cache.parent.relative_to(ROOT)
        target = dest / package / "__pycache__"
        target.mkdir(exist_ok=True)
        for path in files:
            shutil.copy2(path, target / path.name)
        for source in cache.parent.glob("*.py"):
            clone_source = dest / package / source.name
            if clone_source.is_file() and clone_source.read_bytes() == source.read_bytes():
                stat = source.stat()
                os.utime(clone_source, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    return dest


def test_readme_fly_command_runs_as_written_in_a_fresh_clone(tmp_path: Path) -> None:
    command = readme_fly_headless_command()
    assert command == "groundctl fly missions/fleet5.yaml --headless --out out/"
    clone = fresh_clone(tmp_path / "clone")
    env = {**os.environ, "PYTHONPATH": str(clone)}
    run = subprocess.run(["bash", "-c", command], cwd=clone, env=env, capture_output=True, text=True,
                         timeout=400)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    report = json.loads((clone / "out" / "report.json").read_text())
    assert [d["status"] for d in report["drones"]] == ["arrived"] * 5
    assert report["referee"]["arrivals"] == 5
    assert (clone / "out" / "flight.tlog").stat().st_size > 0
    assert re.search(r"^Result: OK$", run.stdout, re.M)


def test_default_output_folder_is_relative_to_where_fly_runs(tmp_path: Path) -> None:
    """Without --out the files go to ./flight-out/<mission name>; the emulator writes its summary there too."""
    clone = fresh_clone(tmp_path / "clone")
    env = {**os.environ, "PYTHONPATH": str(clone)}
    run = subprocess.run(["groundctl", "fly", "missions/fleet1.yaml", "--headless", "--rate", "10"], cwd=clone,
                         env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    out = clone / "flight-out" / "fleet1"
    report = json.loads((out / "report.json").read_text())
    assert [d["status"] for d in report["drones"]] == ["arrived"]
    assert (out / "referee.json").is_file()
