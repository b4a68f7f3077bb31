"""Tests that fly the shared ArduCopter SITL: only inside ../shared/ardupilot/loopback (a namespace with only lo).

Outside it (``ARDUPILOT_BIN`` unset: the loopback script sets it) they are skipped with the reason; .ci/run runs
them inside the namespace and prints the reason when none can be made on that machine.
"""

from __future__ import annotations

import os

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    binary = os.environ.get("ARDUPILOT_BIN")
    if binary and os.access(binary, os.X_OK):
        return
    skip = pytest.mark.skip(reason="ArduCopter SITL runs only inside ../shared/ardupilot/loopback "
                                   "(ARDUPILOT_BIN unset); .ci/run runs these there")
    for item in items:
        if "ardupilot" in item.keywords:
            item.add_marker(skip)
