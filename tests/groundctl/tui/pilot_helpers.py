"""Helpers for Pilot tests: run a coroutine from a plain test, wait for a condition on the app's loop."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Coroutine
from typing import Any

from textual.pilot import Pilot


def run(coro: Coroutine[Any, Any, None]) -> None:
    """Run a Pilot scenario from a synchronous test (the suite has no asyncio plugin)."""
    asyncio.run(coro)


async def wait_until(pilot: Pilot[Any], condition: Callable[[], bool], timeout_s: float = 10.0,
                     what: str = "condition") -> None:
    """Let the app run until ``condition()`` holds; fail with ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        await pilot.pause(0.02)
