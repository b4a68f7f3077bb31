"""A fresh ``git clone`` of this repository, and the README's headless flight run in one, as a new user would."""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def readme_fly_headless_command() -> str:
    """The README's ``groundctl fly ... --headless --out out/`` line, without its comment (there is one)."""
    readme = (ROOT / "README.md").read_text()
    lines = {ln.split("#", 1)[0].strip() for ln in readme.splitlines()
             if ln.startswith("groundctl fly ") and "--headless" in ln and "--out out/" in ln}
    assert len(lines) == 1, lines
    return lines.pop()


def fresh_clone(dest: Path) -> Path:
    """``git clone`` of this repository's HEAD into ``dest``, with planner's numba caches copied in.

    numba keys a cached function on its source file's mtime and size, so each source whose bytes match gets the
    original mtime: the clone then loads the kernels in about a second instead of compiling them for 30-120 s.
    """
    subprocess.run(["git", "clone", "-q", str(ROOT), str(dest)], check=True, timeout=120)
    for cache in (ROOT / "planner").rglob("__pycache__"):
        package = cache.parent.relative_to(ROOT)
        if not (dest / package).is_dir():
            continue  # a stale cache of a package the clone does not have
        target = dest / package / "__pycache__"
        target.mkdir(exist_ok=True)
        for path in [*cache.glob("*.nbi"), *cache.glob("*.nbc"), *cache.glob("numba-kernel-sources.sha256")]:
            shutil.copy2(path, target / path.name)
        for source in cache.parent.glob("*.py"):
            clone_source = dest / package / source.name
            if clone_source.is_file() and clone_source.read_bytes() == source.read_bytes():
                stat = source.stat()
                os.utime(clone_source, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    return dest


def clone_env(clone: Path) -> dict[str, str]:
    """The environment a command runs in from the clone's root: the clone's packages, not this tree's."""
    return {**os.environ, "PYTHONPATH": str(clone)}


@dataclass(frozen=True)
class ReadmeFlight:
    """The README's headless fly line, run once with bash from the root of a fresh clone."""

    command: str
    clone: Path
    run: subprocess.CompletedProcess[str]

    @property
    def out(self) -> Path:
        """The flight's output folder (the line's ``--out out/``, relative to the clone's root)."""
        return self.clone / "out"


def fly_readme_line(dest: Path) -> ReadmeFlight:
    command = readme_fly_headless_command()
    clone = fresh_clone(dest)
    run = subprocess.run(["bash", "-c", command], cwd=clone, env=clone_env(clone), capture_output=True, text=True,
                         timeout=400)
    return ReadmeFlight(command, clone, run)
