"""numba's on-disk cache of the search kernel, dropped when any of the kernel's modules changes.

numba keys a cached function on its own file's modification time and size only (numba issue #1833): a
cached function that calls (or inlines) compiled code from another file keeps its old machine code after that
other file changes. The search kernel spans three files, so an edit to planner/search/goal_search.py alone would
leave planner/search/kernel.py running the old settle(). This module hashes the three sources and, when the
hash differs from the one recorded beside the cache, deletes their cache files before numba reads them.

numba reads a cache on a function's first call, not at import; so the check is an explicit call,
``ensure_fresh``, made (once per process) where the kernels load: planner.search.kernel_world.kernel_world
(every search and cost-to-go table goes through it first), planner.search.goal_table's states and
planner.search.astar.load_kernels. Code that calls goal_search's functions directly (a benchmark) calls it first.
Importing a module deletes nothing.

Only the cache numba keeps in ``planner/search/__pycache__`` (its default for an importable source tree) is
checked; with NUMBA_CACHE_DIR set, clearing it after editing the kernel is up to whoever set it.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

KERNEL_MODULES = ("goal_search", "primitives", "kernel")
"""The modules whose njit functions call one another (their caches are dropped together)."""

_HERE = Path(__file__).resolve().parent
_STAMP_NAME = "numba-kernel-sources.sha256"


def sources_digest(root: Path = _HERE) -> str:
    """SHA-256 over the kernel modules' sources, in a fixed order."""
    digest = hashlib.sha256()
    for name in KERNEL_MODULES:
        digest.update((root / f"{name}.py").read_bytes())
    return digest.hexdigest()


def drop_stale_cache(root: Path = _HERE) -> bool:
    """Delete the kernel modules' numba cache files if their sources changed since they were written.

    Returns:
        True when cache files were looked for and deleted (the sources changed, or no stamp existed).
    """
    cache = root / "__pycache__"
    stamp = cache / _STAMP_NAME
    digest = sources_digest(root)
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass  # no stamp yet: whatever cache exists is of unknown sources
    for name in KERNEL_MODULES:
        for path in (*cache.glob(f"{name}.*.nbi"), *cache.glob(f"{name}.*.nbc")):
            path.unlink(missing_ok=True)
    try:
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        pass  # a read-only tree: numba caches elsewhere (or not at all), nothing stale to guard here
    return True


_checked = False


def ensure_fresh() -> None:
    """Drop the kernel's stale cache files before the first kernel call of this process (later calls: nothing)."""
    global _checked
    if not _checked:
        _checked = True
        drop_stale_cache()
