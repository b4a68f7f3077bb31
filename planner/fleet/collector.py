"""The garbage collector paused around fleet-level work, whose only garbage is acyclic (docs/fleet.md)."""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def collector_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector inside the block (restored after, also on an exception).

    The search keeps large caches of small objects alive; each full collection scans all of them. plan_route
    pauses the collector for a search, but the allocations between searches (routes, tables, results) still
    set it off: measured with gc.callbacks, 84 collections paused a fleet100 plan_fleet for 1.35 s in all.
    Nothing the fleet layer builds is cyclic garbage worth collecting mid-call; reference counting frees it.
    """
    collecting = gc.isenabled()
    if collecting:
        gc.disable()
    try:
        yield
    finally:
        if collecting:
            gc.enable()
