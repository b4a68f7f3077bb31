"""The plan document (``groundctl plan --json``): writing and reading it, and planning a mission's fleet into it.

The names below are the package's surface (what the rest of the project takes from it); each is imported from
its module on first use, so that importing one module of the package does not load the others.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planner.lazy import lazy_surface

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


__getattr__ = lazy_surface(_SURFACE, __name__)


__all__ = [
    "fleet_plan_document",
    "plan_document",
    "plan_mission_fleet",
    "read_plan_document",
    "write_plan_document",
]
