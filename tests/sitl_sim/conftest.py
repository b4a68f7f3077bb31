"""Shared fixtures for the emulator tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.sitl_sim.helpers import OPEN_CLIENTS


@pytest.fixture(autouse=True)
def _close_clients() -> Iterator[None]:
    """Close every test client socket even when the test fails half-way (no ResourceWarning later)."""
    yield
    for client in list(OPEN_CLIENTS):
        client.close()
