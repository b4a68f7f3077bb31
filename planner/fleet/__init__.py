"""The fleet plan: prioritised planning against a shared reservation table, who yields, parking on a pad, the paper's
Table 1 metrics.

The names below are the package's surface (what the rest of the project takes from it); each is imported from
its module on first use, so that importing one module of the package does not load the others.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planner.lazy import lazy_surface

if TYPE_CHECKING:
    from planner.fleet.collector import collector_paused as collector_paused
    from planner.fleet.coordination import plan_fleet as plan_fleet
    from planner.fleet.metrics import compute_metrics as compute_metrics
    from planner.fleet.metrics import format_table1 as format_table1
    from planner.fleet.parking import park_route as park_route
    from planner.fleet.plan import DroneTask as DroneTask
    from planner.fleet.plan import FleetPlan as FleetPlan
    from planner.fleet.plan import check_plan as check_plan
    from planner.fleet.plan import route_cost as route_cost
    from planner.fleet.plan import route_tail as route_tail
    from planner.fleet.plan import task_query as task_query
    from planner.fleet.priorities import MAX_LAUNCH_DELAY as MAX_LAUNCH_DELAY
    from planner.fleet.priorities import can_launch as can_launch
    from planner.fleet.priorities import delayed_launch as delayed_launch
    from planner.fleet.table import TRAFFIC_BUFFER as TRAFFIC_BUFFER
    from planner.fleet.table import FleetTable as FleetTable
    from planner.fleet.table import hold_traffic as hold_traffic

_SURFACE = {
    "DroneTask": "planner.fleet.plan",
    "FleetPlan": "planner.fleet.plan",
    "FleetTable": "planner.fleet.table",
    "MAX_LAUNCH_DELAY": "planner.fleet.priorities",
    "TRAFFIC_BUFFER": "planner.fleet.table",
    "can_launch": "planner.fleet.priorities",
    "check_plan": "planner.fleet.plan",
    "collector_paused": "planner.fleet.collector",
    "compute_metrics": "planner.fleet.metrics",
    "delayed_launch": "planner.fleet.priorities",
    "format_table1": "planner.fleet.metrics",
    "hold_traffic": "planner.fleet.table",
    "park_route": "planner.fleet.parking",
    "plan_fleet": "planner.fleet.coordination",
    "route_cost": "planner.fleet.plan",
    "route_tail": "planner.fleet.plan",
    "task_query": "planner.fleet.plan",
}


__getattr__ = lazy_surface(_SURFACE, __name__)


__all__ = [
    "DroneTask",
    "FleetPlan",
    "FleetTable",
    "MAX_LAUNCH_DELAY",
    "TRAFFIC_BUFFER",
    "can_launch",
    "check_plan",
    "collector_paused",
    "compute_metrics",
    "delayed_launch",
    "format_table1",
    "hold_traffic",
    "park_route",
    "plan_fleet",
    "route_cost",
    "route_tail",
    "task_query",
]
