"""The single-drone search: A* over (cell, step, fuel), its compiled kernel and tables, the admissible heuristic, the
reservation table it plans against, the route validator.

The names below are the package's surface (what the rest of the project takes from it); each is imported from
its module on first use, so that importing one module of the package does not load the others.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planner.lazy import lazy_surface

if TYPE_CHECKING:
    from planner.search.astar import lazy_tables as lazy_tables
    from planner.search.astar import load_kernels as load_kernels
    from planner.search.astar import plan_route as plan_route
    from planner.search.astar import prepare_heuristic as prepare_heuristic
    from planner.search.astar import search_budget as search_budget
    from planner.search.goal_search import GoalState as GoalState
    from planner.search.goal_search import new_state as new_state
    from planner.search.goal_search import new_via_state as new_via_state
    from planner.search.goal_search import settle as settle
    from planner.search.goal_search import settle_all as settle_all
    from planner.search.goal_table import clear_goal_caches as clear_goal_caches
    from planner.search.goal_table import clear_goal_states as clear_goal_states
    from planner.search.heuristic import clear_goal_tables as clear_goal_tables
    from planner.search.heuristic import goal_table as goal_table
    from planner.search.heuristic import relaxed_graph as relaxed_graph
    from planner.search.reservations import Reservations as Reservations
    from planner.search.reservations import neighbourhood as neighbourhood
    from planner.search.tables import warm as warm
    from planner.search.validate import FUEL_TOLERANCE as FUEL_TOLERANCE
    from planner.search.validate import validate_fleet as validate_fleet
    from planner.search.validate import validate_route as validate_route

_SURFACE = {
    "FUEL_TOLERANCE": "planner.search.validate",
    "GoalState": "planner.search.goal_search",
    "Reservations": "planner.search.reservations",
    "clear_goal_caches": "planner.search.goal_table",
    "clear_goal_states": "planner.search.goal_table",
    "clear_goal_tables": "planner.search.heuristic",
    "goal_table": "planner.search.heuristic",
    "lazy_tables": "planner.search.astar",
    "load_kernels": "planner.search.astar",
    "neighbourhood": "planner.search.reservations",
    "new_state": "planner.search.goal_search",
    "new_via_state": "planner.search.goal_search",
    "plan_route": "planner.search.astar",
    "prepare_heuristic": "planner.search.astar",
    "relaxed_graph": "planner.search.heuristic",
    "search_budget": "planner.search.astar",
    "settle": "planner.search.goal_search",
    "settle_all": "planner.search.goal_search",
    "validate_fleet": "planner.search.validate",
    "validate_route": "planner.search.validate",
    "warm": "planner.search.tables",
}


__getattr__ = lazy_surface(_SURFACE, __name__)


__all__ = [
    "FUEL_TOLERANCE",
    "GoalState",
    "Reservations",
    "clear_goal_caches",
    "clear_goal_states",
    "clear_goal_tables",
    "goal_table",
    "lazy_tables",
    "load_kernels",
    "neighbourhood",
    "new_state",
    "new_via_state",
    "plan_route",
    "prepare_heuristic",
    "relaxed_graph",
    "search_budget",
    "settle",
    "settle_all",
    "validate_fleet",
    "validate_route",
    "warm",
]
