"""The plan document (``groundctl plan --json``): writing and reading it, and planning a mission's fleet into it.

The names below are the package's surface (what the rest of the project takes from it); each is imported from
its module on first use, so that importing one module of the package does not load the others.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from planner.plandoc.document import plan_document as plan_document
    from planner.plandoc.document import read_plan_document as read_plan_document
    from planner.plandoc.document import write_plan_document as write_plan_document
    from planner.plandoc.fleet_io import fleet_plan_document as fleet_plan_document
    from planner.plandoc.fleet_io import plan_mission_fleet as plan_mission_fleet

_SURFACE = {
    "fleet_plan_document": "planner.plandoc.fleet_io",
    "plan_document": "planner.plandoc.document",
    "plan_mission_fleet": "planner.plandoc.fleet_io",
    "read_plan_document": "planner.plandoc.document",
    "write_plan_document": "planner.plandoc.document",
}


def __getattr__(name: str) -> object:
    module = _SURFACE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(module), name)


__all__ = [
    "fleet_plan_document",
    "plan_document",
    "plan_mission_fleet",
    "read_plan_document",
    "write_plan_document",
]
