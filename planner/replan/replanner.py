"""Incremental fleet replanning: apply a change, replan only the drones it touches (docs/fleet.md).

The replanner's parts have modules of their own: planner.replan.changes (the change types and the result),
planner.replan.detect (which routes a change touches, the kept prefix), planner.replan.push (lower-priority
drones yield), planner.replan.check (validation). This module runs them, and re-exports the public names.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace

from planner.fleet.collector import collector_paused
from planner.fleet.plan import DroneTask, FleetPlan, task_query
from planner.fleet.priorities import MAX_LAUNCH_DELAY, can_launch, delayed_launch
from planner.fleet.table import FleetTable, hold_traffic
from planner.missionfile.model import Traffic
from planner.replan.changes import (
    Change,
    ChangeSet,
    ClosureChange,
    GoalChange,
    ReplanAll,
    ReplanResult,
    StateChange,
    TrafficChange,
    WindChange,
    read_changes,
)
from planner.replan.check import check_replanned
from planner.replan.detect import Job, RouteIndex, goal_closed_for_good, kept_prefix, touched
from planner.replan.flown import flown_facts, flown_owner, flown_rest, meeting
from planner.replan.outcome import PARK_BUDGET, ReplanPass, settle
from planner.replan.push import push
from planner.replan.repair import rejoin, repairable
from planner.search.astar import lazy_tables, plan_route, search_budget
from planner.search.reservations import Reservations
from planner.world.grid import World
from planner.world.route import Infeasible, Route, RouteResult, RouteStep
from planner.world.types import Cell, Objective

__all__ = [
    "PARK_BUDGET", "REPLAN_BUDGET", "Change", "ClosureChange", "FleetReplanner", "GoalChange", "ReplanAll",
    "ReplanResult", "StateChange", "TrafficChange", "WindChange", "goal_closed_for_good",
]

REPLAN_BUDGET = 40_000
"""Expansions per search while replanning (about a second at worst); past it the drone is parked with the
reason "search-budget" (planner.search.astar.search_budget). A search that gives up costs its parking searches
too (up to six of PARK_BUDGET), so a budget below their sum saves little; a drone whose goal a storm covers when
it would land must wait on a pad or fly on tailwinds until it opens, and every airborne step until then is a
state of its own: on fleet100's storm (benchmarks.flight) two such drones need 28k and 33k expansions."""



class FleetReplanner:
    """Holds the current world and fleet plan and applies changes to them, replanning as little as it can.

    The reservation table of the whole fleet is kept between calls (a replan releases and re-holds only
    the drones it touches), and so is an index of the routes' cells and winds, so change detection looks
    only at what a change can affect (closure cells, wind vectors at the cells a route enters, traffic
    tracks): a replan costs a few searches, not a fleet plan.
    """

    def __init__(
        self,
        world: World,
        plan: FleetPlan,
        *,
        horizon: int = 200,
        objective: Objective = "fuel",
        traffic: Sequence[Traffic] = (),
        validation: str = "full",
        repair: bool = False,
        rescue: bool = True,
    ) -> None:
        """Start from ``plan`` in ``world``.

        Args:
            world: the world the plan was made in.
            plan: the current fleet plan.
            horizon: each replanned route must arrive within this many steps of its replanning start.
            objective: "fuel" or "steps".
            traffic: traffic already known (the plan avoids it).
            validation: "full" checks the whole plan's future with validate_fleet after every apply;
                "incremental" checks each replanned route with validate_route against everyone else's
                reservations (equivalent when unaffected routes are unchanged, and much faster).
            repair: try rejoining the old route before searching to the goal (planner.replan.repair), for
                drones flying their independent optimum while only closures and traffic have come. Off by
                default: on fleet100 it proved too few repairs to pay for the extra searches (docs/fleet.md).
                Its bound assumes ``plan.independent`` are optima in ``world`` or in a world with fewer
                closures and no other wind (true for the world ``plan_fleet`` made them in).
            rescue: when the search to the goal finds no route, try rejoining the old route (any legal
                rejoin, no bound) before parking the drone.
        """
        if validation not in ("full", "incremental"):
            raise ValueError(f"validation must be 'full' or 'incremental', not {validation!r}")
        self.world = world
        self.plan = plan
        self.horizon = horizon
        self.objective: Objective = objective
        self.validation = validation
        self.traffic: list[Traffic] = list(traffic)
        self._table = FleetTable(world.separation)
        hold_traffic(self._table, world, self.traffic, self._horizon_end(0))
        for drone, route in plan.routes.items():
            self._table.add_route(drone, route, parked=drone in plan.parked)
        self._traffic_table: Reservations = self._table.traffic_only()
        # The search reads the table as flat hash sets, updated by difference per search; building them for the
        # whole fleet costs a few ms, which belongs to the start of a flight, not to its first replan.
        flat = getattr(self._table, "flat", None)  # Reservations.flat came with the numba search
        if flat is not None:
            flat(world.size)
        self.cell_index = RouteIndex(world.size)
        self.cell_index.update(plan.routes)
        self.repair = repair
        self.rescue = rescue
        self._airborne: set[str] = set()
        """Drones reported off their route (StateChange): in the air, even where their route starts later."""
        self._restrictive = True
        """Every change since ``plan`` only removed options (closures, traffic): its independent optima still
        bound every new route from below (a wind change may open cheaper ones)."""

    def _horizon_end(self, now_step: int) -> int:
        ends = [r.end.step for r in self.plan.routes.values()]
        return max([now_step, *ends]) + self.horizon

    # --- the public call -------------------------------------------------------------------------------

    def apply(self, changes: Sequence[Change], now_step: int, lead_steps: int = 2) -> ReplanResult:
        """Apply ``changes`` known at ``now_step`` and replan the drones they touch.

        Args:
            changes: the changes (applied together).
            now_step: the current step.
            lead_steps: affected drones keep their route up to ``now_step + lead_steps`` (already flying).

        Returns:
            The ReplanResult; ``self.world`` and ``self.plan`` are updated to it.

        Raises:
            InfeasiblePlan: the result fails validation (a bug, never expected).
        """
        # The collector's scans of the search's large caches cost a replan 10-75 ms (docs/fleet.md).
        with collector_paused():
            return self._apply(changes, now_step, lead_steps)

    def _apply(self, changes: Sequence[Change], now_step: int, lead_steps: int) -> ReplanResult:
        """apply() with the collector paused (see there)."""
        began = time.perf_counter()
        keep_step = now_step + max(0, lead_steps)
        found = read_changes(self.world, changes)
        self._airborne.update(found.states)
        world = found.world
        plan = self.plan
        routes = dict(plan.routes)
        jobs: dict[str, Job] = {}

        def need(drone: str, reason: str, break_step: int | None = None) -> None:
            """A job for ``drone``; a second cause breaking its route sooner cuts the kept prefix sooner."""
            if drone not in routes:
                return
            job = jobs.get(drone)
            if job is not None and (job.reason in ("deviation", "retry") or break_step is None
                                    or break_step >= job.prefix.end.step):
                return
            prefix = kept_prefix(world, routes[drone], drone in plan.parked, now_step, keep_step, break_step)
            if prefix is not None:
                jobs[drone] = Job(drone, reason if job is None else job.reason, prefix)

        for drone, observed in found.states.items():
            # A drone whose route was dropped (no safe route last time) is still in the air: replan it too.
            if drone in routes or drone in plan.goals:
                start = RouteStep(observed.step, observed.cell, observed.fuel)
                jobs[drone] = Job(drone, "deviation", Route((start,)))
        flown = self._hold_flown(found.states, now_step)
        for drone, step in meeting(flown, routes, plan.parked, found.states, now_step):
            need(drone, "conflict", step - 1)
        landed: dict[str, Infeasible] = {}
        for drone in found.goals:
            need(drone, "goal")
            if drone in routes and drone not in jobs:
                landed[drone] = Infeasible(
                    "unreachable",
                    f"landed at step {routes[drone].end.step}, before the goal change at step {now_step}",
                )
        track = FleetTable(0)
        hold_traffic(track, world, found.traffic, self._horizon_end(now_step))
        for drone, step, reason in touched(found, plan, self.cell_index, track, now_step):
            need(drone, reason, step)
            if drone in jobs and jobs[drone].reason == reason:
                jobs[drone].break_step = step
        self._restrictive = self._restrictive and found.wind_from is None
        if found.everyone:
            for drone in routes:
                need(drone, "replan")
        retry = [
            d
            for d in plan.infeasible
            if (found.everyone or d in found.goals) and d in plan.tasks and plan.tasks[d].start_step >= now_step
        ]
        new_goals = {**plan.goals, **{d: g for d, g in found.goals.items() if d not in landed}}
        self.traffic.extend(found.traffic)
        hold_traffic(self._table, world, found.traffic, self._horizon_end(now_step))
        if found.traffic:
            self._traffic_table = self._table.traffic_only()
        flown_notes = flown_facts(flown, found.states, self._traffic_table, now_step)
        # A drone in flight needs an answer in time, not a proof; and tables it would wait for are skipped.
        with search_budget(REPLAN_BUDGET), lazy_tables():
            result = self._replan(world, routes, jobs, retry, new_goals, now_step, found, track)
        if landed:
            result = replace(result, failed={**result.failed, **landed})
        notes = check_replanned(
            world,
            result.plan,
            result.replanned,
            self._table,
            self._traffic_table,
            self.validation,
            self.horizon,
            now_step,
            airborne=self._airborne,
        )
        self.world = world
        self.plan = result.plan
        self.cell_index.update(result.plan.routes)
        return replace(result, elapsed_ms=(time.perf_counter() - began) * 1000.0, notes=(*flown_notes, *notes))

    def _hold_flown(self, states: dict[str, StateChange], now_step: int) -> FleetTable:
        """Hold each state's flight from now on (replacing the drone's last one); a table of these alone."""
        alone = FleetTable(self._table.radius)
        for drone, change in states.items():
            owner = flown_owner(drone)
            self._table.remove(owner)
            rest = flown_rest(change, now_step)
            if rest is not None:
                self._table.add_route(owner, rest)
                alone.add_route(owner, rest)
        return alone

    # --- replanning ------------------------------------------------------------------------------------

    def _replan(
        self,
        world: World,
        routes: dict[str, Route],
        jobs: dict[str, Job],
        retry: list[str],
        goals: dict[str, Cell],
        now_step: int,
        found: ChangeSet,
        track: FleetTable,
    ) -> ReplanResult:
        """Serve every job in priority order (pushed drones join the queue); the new plan."""
        plan = self.plan
        table = self._table
        rank = {d: i for i, d in enumerate(plan.order)}
        state = ReplanPass(
            routes, goals, dict(plan.parked), dict(plan.infeasible), dict(plan.planning_ms), plan.conflicts_resolved
        )
        state.found, state.track = found, track
        for job in jobs.values():
            table.remove(job.drone)
            table.add_route(job.drone, job.prefix)
        for drone in retry:
            base = plan.tasks[drone]
            fuel = world.fuel.capacity if base.fuel is None else base.fuel
            jobs[drone] = Job(drone, "retry", Route((RouteStep(base.start_step, base.start, fuel),)))
        queue = sorted(jobs, key=lambda d: rank.get(d, len(rank)))
        while queue:
            drone = queue.pop(0)
            began = time.perf_counter()
            pushed = self._serve(world, jobs[drone], jobs, rank, state, now_step)
            if pushed:
                state.conflicts += len(pushed)
                queue.extend(pushed)
                queue.sort(key=lambda d: rank.get(d, len(rank)))
            state.replanned[drone] = jobs[drone].reason
            state.planning_ms[drone] = state.planning_ms.get(drone, 0.0) + (time.perf_counter() - began) * 1000.0
        tasks = {d: replace(t, goal=goals[d]) if goals.get(d, t.goal) != t.goal else t for d, t in plan.tasks.items()}
        new_plan = FleetPlan(
            routes=state.routes,
            goals=state.goals,
            parked=state.parked,
            infeasible=state.infeasible,
            conflicts_resolved=state.conflicts,
            planning_ms=state.planning_ms,
            order=list(plan.order),
            independent=plan.independent,
            elapsed_ms=plan.elapsed_ms,
            restarts=plan.restarts,
            tasks=tasks,
            horizon=plan.horizon,
            objective=plan.objective,
        )
        return ReplanResult(
            new_plan,
            world,
            state.replanned,
            state.newly_parked,
            state.failed,
            0.0,
            repaired=tuple(state.repaired),
            rescued=tuple(state.rescued),
            search_ms=state.search_ms,
        )

    def _serve(
        self, world: World, job: Job, jobs: dict[str, Job], rank: dict[str, int], state: ReplanPass, now_step: int
    ) -> list[str]:
        """Replan one drone from the end of its kept prefix (goal, else a pad, else its old route, else
        nothing) and hold the result; returns the lower-priority drones it pushed to replan."""
        drone = job.drone
        table = self._table
        goals = state.goals
        table.remove(drone)
        arrived = next(
            (i for i, e in enumerate(job.prefix.steps) if e.step >= now_step and e.cell == goals[drone]), None
        )
        if arrived is not None:
            # The kept part already reaches the (new) goal: it lands there.
            job.prefix = Route(job.prefix.steps[: arrived + 1])
        start = job.prefix.end
        task = DroneTask(drone, start.cell, goals[drone], start.step, start.fuel)
        if len(job.prefix.steps) == 1 and start.step > now_step and drone not in state.parked \
                and job.reason != "deviation":
            # Not launched yet: it may wait on the ground until its start cell is free (a deviating drone is in
            # the air: it will be at its start then, whoever else holds the cell).
            later = delayed_launch(world, table, task)
            if later is not None:
                task = later
                start = replace(start, step=later.start_step)
                job.prefix = Route((start,))
            elif not can_launch(world, table, start.cell, start.step):
                # A closure or someone's hold covers its take-off cell then and for the whole delay allowed:
                # it stays on the ground with no route (a search, a rescue or a pad would take off into it).
                why = Infeasible(
                    "unreachable" if not world.is_open(start.cell, start.step) else "blocked-by-traffic",
                    f"replanning at step {now_step}: take-off cell {tuple(start.cell)} closed or held at step "
                    f"{start.step} and the {MAX_LAUNCH_DELAY} steps after",
                )
                state.failed[drone] = state.infeasible[drone] = why
                state.parked.pop(drone, None)
                state.routes.pop(drone, None)
                return []
        pushed: list[str] = []
        with table.excused(start.cell, start.step):
            closed = goal_closed_for_good(world, start.cell, start.step, goals[drone])
            if arrived is not None:
                result = RouteResult(Route((start,)))
            elif closed is not None:
                # Proving this by search can take the search seconds; it is a look-up here.
                result = RouteResult(None, Infeasible("unreachable", closed))
            else:
                searching = time.perf_counter()
                result = self._repaired(world, job, task, state, now_step) or plan_route(
                    world, task_query(task, self.horizon, self.objective), table
                )
                state.search_ms += (time.perf_counter() - searching) * 1000.0
            route = result.route
            if route is None and result.infeasible is not None and result.infeasible.reason == "blocked-by-traffic":
                searching = time.perf_counter()
                route, pushed = push(
                    world, table, self.plan, task, state.routes, jobs, rank, now_step, self.horizon, self.objective
                )
                state.search_ms += (time.perf_counter() - searching) * 1000.0
            if route is None and self.rescue:
                searching = time.perf_counter()
                route = self._rescued(world, job, task, state, now_step)
                state.search_ms += (time.perf_counter() - searching) * 1000.0
            merged = settle(world, self._table, self.plan, job, task, route, result.infeasible, state, now_step,
                            self.horizon, self.objective)
        if merged is not None:
            state.routes[drone] = merged
        else:
            state.routes.pop(drone, None)
        return pushed

    def _repaired(
        self, world: World, job: Job, task: DroneTask, state: ReplanPass, now_step: int
    ) -> RouteResult | None:
        """The old route repaired (planner.replan.repair) when that is provably near-optimal, else None."""
        old = self.plan.routes.get(job.drone)
        if not self.repair or not self._restrictive or old is None:
            return None
        if not repairable(self.plan, job.drone, old, job.reason, job.break_step):
            return None
        fixed = rejoin(world, self._table, old, job, task, state.found, state.track, now_step, self.objective)
        if fixed is None:
            return None
        state.repaired.append(job.drone)
        return RouteResult(fixed)

    def _rescued(self, world: World, job: Job, task: DroneTask, state: ReplanPass, now_step: int) -> Route | None:
        """When the search found no route: the old route rejoined past the change, with no bound, else None."""
        old = self.plan.routes.get(job.drone)
        if old is None or job.reason not in ("closure", "traffic", "wind") or job.drone in self.plan.parked:
            return None
        with search_budget(PARK_BUDGET):
            fixed = rejoin(world, self._table, old, job, task, state.found, state.track, now_step, self.objective,
                           slack=None)
        if fixed is not None:
            state.rescued.append(job.drone)
        return fixed
