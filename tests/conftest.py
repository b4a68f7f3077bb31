"""Fixtures shared by tests in several folders."""

from __future__ import annotations

import pytest

from tests.fresh_clone import ReadmeFlight, fly_readme_line


@pytest.fixture(scope="session")
def readme_flight(tmp_path_factory: pytest.TempPathFactory) -> ReadmeFlight:
    """The README's headless fly line, flown once per test session in a fresh clone (its tests and the tests of
    the outputs it leaves share the one flight)."""
    return fly_readme_line(tmp_path_factory.mktemp("readme") / "clone")
