"""Incremental fleet replanning: apply a change, replan only the drones it touches (docs/fleet.md)."""

from __future__ import annotations

import gc
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

from planner.astar import lazy_tables, plan_route, search_budget
from planner.coordination import (
    DroneTask,
    FleetPlan,
    FleetTable,
    check_plan,
    hold_traffic,
    park_route,
    route_tail,
    task_query,
)
from planner.cost import transition
from planner.errors import InfeasiblePlan
from planner.grid import Closure, World
from planner.mission_model import Traffic
from planner.priorities import delayed_launch
from planner.reservations import Reservations
from planner.route import Infeasible, Route, RouteResult, RouteStep
from planner.types import WAIT, Cell, Move, Objective
from planner.validate import validate_route
from planner.wind import WindEpoch

REPLAN_BUDGET = 20_000
"""Expansions per search while replanning (about a second at worst); past it the drone is parked with the
reason "search-budget" (planner.astar.search_budget)."""

PARK_BUDGET = 3_000
"""Expansions per search for a parking pad while replanning (the pads tried are the nearest ones)."""


@dataclass(frozen=True)
class WindChange:
    """A new wind epoch (a forecast or a measured field) replacing the schedule from its from_step on."""

    epoch: WindEpoch


@dataclass(frozen=True)
class ClosureChange:
    """Cells closed (storm, obstacle) for a span of steps."""

    closure: Closure


@dataclass(frozen=True)
class TrafficChange:
    """A predicted straight traffic track (blocked with a one-cell buffer)."""

    traffic: Traffic


@dataclass(frozen=True)
class GoalChange:
    """``drone`` is reassigned to ``goal``."""

    drone: str
    goal: Cell


@dataclass(frozen=True)
class StateChange:
    """``drone`` was observed AT ``cell`` with ``fuel`` at ``step`` (off its route)."""

    drone: str
    cell: Cell
    fuel: float
    step: int


@dataclass(frozen=True)
class ReplanAll:
    """Replan every drone still flying (an operator's request)."""


Change = WindChange | ClosureChange | TrafficChange | GoalChange | StateChange | ReplanAll


@dataclass(frozen=True)
class ReplanResult:
    """What one ``apply`` did."""

    plan: FleetPlan
    """The whole new fleet plan (unaffected routes unchanged)."""
    world: World
    """The world with the change applied."""
    replanned: dict[str, str]
    """Drone id -> reason: wind, closure, traffic, goal, deviation, conflict, replan, retry."""
    parked: dict[str, Cell]
    """Drones newly sent to a pad."""
    failed: dict[str, Infeasible]
    """Drones that could not even be parked (their route is dropped from the plan, or kept if still valid)."""
    elapsed_ms: float
    notes: tuple[str, ...] = ()
    """Facts of the present the replan could not undo (a drone already inside a new traffic buffer)."""


@dataclass
class _Job:
    """One drone to replan: keep ``prefix`` (its last entry is the replanning start), then search on."""

    drone: str
    reason: str
    prefix: Route


def goal_closed_for_good(world: World, start: Cell, start_step: int, goal: Cell) -> str | None:
    """Why ``goal`` can no longer be reached from ``start`` at ``start_step``, if a look-up shows it.

    A step covers at most two cells (a move plus the wind), so the drone cannot arrive before
    ``start_step + ceil(cheb / 2)``; an open-ended closure of the goal from that step or earlier, or an
    obstacle there, makes it unreachable.
    """
    if world.is_obstacle(goal):
        return f"the goal {tuple(goal)} is an obstacle"
    distance = max(abs(start[0] - goal[0]), abs(start[1] - goal[1]), abs(start[2] - goal[2]))
    earliest = start_step + (distance + 1) // 2
    for closure in world.closures:
        if closure.to_step is None and closure.from_step <= earliest and goal in closure.cells:
            return f"the goal {tuple(goal)} is closed for good from step {closure.from_step}"
    return None


class FleetReplanner:
    """Holds the current world and fleet plan and applies changes to them, replanning as little as it can.

    The reservation table of the whole fleet is kept between calls (a replan releases and re-holds only
    the drones it touches), and change detection looks only at what a change can affect (closure cells,
    wind vectors at the cells a route enters, traffic tracks), so a replan costs a few searches, not a
    fleet plan.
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
        # The collector's scans of the search's large caches cost a replan 10-75 ms (docs/fleet.md); nothing
        # here makes cyclic garbage worth collecting mid-call, so it pauses (as plan_route does).
        collecting = gc.isenabled()
        if collecting:
            gc.disable()
        try:
            return self._apply(changes, now_step, lead_steps)
        finally:
            if collecting:
                gc.enable()

    def _apply(self, changes: Sequence[Change], now_step: int, lead_steps: int) -> ReplanResult:
        """apply() with the collector paused (see there)."""
        began = time.perf_counter()
        keep_step = now_step + max(0, lead_steps)
        world, traffic, goals, states, everyone = self._world_after(changes)
        plan = self.plan
        routes = dict(plan.routes)
        jobs: dict[str, _Job] = {}

        def need(drone: str, reason: str, break_step: int | None = None) -> None:
            if drone in jobs or drone not in routes:
                return
            prefix = self._prefix(world, drone, routes[drone], now_step, keep_step, break_step)
            if prefix is not None:
                jobs[drone] = _Job(drone, reason, prefix)

        for drone, observed in states.items():
            if drone in routes:
                jobs[drone] = _Job(
                    drone, "deviation", Route((RouteStep(observed.step, observed.cell, observed.fuel),))
                )
        landed: dict[str, Infeasible] = {}
        for drone in goals:
            need(drone, "goal")
            if drone in routes and drone not in jobs:
                landed[drone] = Infeasible(
                    "unreachable",
                    f"landed at step {routes[drone].end.step}, before the goal change at step {now_step}",
                )
        for drone, step, reason in self._touched(world, changes, traffic, now_step):
            need(drone, reason, step)
        if everyone:
            for drone in routes:
                need(drone, "replan")
        retry = [
            d
            for d in plan.infeasible
            if (everyone or d in goals) and d in plan.tasks and plan.tasks[d].start_step >= now_step
        ]
        new_goals = {**plan.goals, **{d: g for d, g in goals.items() if d not in landed}}
        for item in traffic:
            self.traffic.append(item)
        hold_traffic(self._table, world, traffic, self._horizon_end(now_step))
        if traffic:
            self._traffic_table = self._table.traffic_only()
        # A drone in flight needs an answer in time, not a proof; and tables it would wait for are skipped.
        with search_budget(REPLAN_BUDGET), lazy_tables():
            result = self._replan(world, plan, routes, jobs, retry, new_goals, now_step)
        if landed:
            result = replace(result, failed={**result.failed, **landed})
        notes = self._check(world, result, now_step)
        self.world = world
        self.plan = result.plan
        return replace(result, elapsed_ms=(time.perf_counter() - began) * 1000.0, notes=notes)

    # --- what changed ----------------------------------------------------------------------------------

    def _world_after(
        self, changes: Sequence[Change]
    ) -> tuple[World, list[Traffic], dict[str, Cell], dict[str, StateChange], bool]:
        world = self.world
        traffic: list[Traffic] = []
        goals: dict[str, Cell] = {}
        states: dict[str, StateChange] = {}
        everyone = False
        for change in changes:
            if isinstance(change, WindChange):
                world = world.with_wind(world.wind.with_epoch(change.epoch))
            elif isinstance(change, ClosureChange):
                world = world.with_closure(change.closure)
            elif isinstance(change, TrafficChange):
                traffic.append(change.traffic)
            elif isinstance(change, GoalChange):
                goals[change.drone] = change.goal
            elif isinstance(change, StateChange):
                states[change.drone] = change
            elif isinstance(change, ReplanAll):
                everyone = True
            else:
                raise ValueError(f"unknown change {change!r}")
        return world, traffic, goals, states, everyone

    def _touched(
        self, world: World, changes: Sequence[Change], traffic: Sequence[Traffic], now_step: int
    ) -> list[tuple[str, int, str]]:
        """(drone, first step whose transition changes, reason) for every route a change breaks or alters.

        Only what a change can affect is looked at: a closure matters where a route enters one of its cells
        (intended or landing) while it is active; a wind epoch matters where the wind vector at a cell a
        route steers into differs from the one planned with; traffic matters where a route meets its
        buffered track. Anything else leaves the transition exactly as planned.
        """
        closures = [c.closure for c in changes if isinstance(c, ClosureChange)]
        wind_from = min((c.epoch.from_step for c in changes if isinstance(c, WindChange)), default=None)
        track = FleetTable(0)
        hold_traffic(track, world, traffic, self._horizon_end(now_step))
        found: list[tuple[str, int, str]] = []
        for drone, route in self.plan.routes.items():
            hit = self._first_touch(
                world, route, now_step, closures, wind_from, track, drone in self.plan.parked
            )
            if hit is not None:
                found.append((drone, *hit))
            elif drone in self.plan.parked and any(
                route.end.cell in c.cells and (c.to_step is None or c.to_step > route.end.step)
                for c in closures
            ):
                found.append((drone, max(now_step, route.end.step), "closure"))
        return found

    def _first_touch(
        self,
        world: World,
        route: Route,
        now_step: int,
        closures: list[Closure],
        wind_from: int | None,
        track: FleetTable,
        parked: bool,
    ) -> tuple[int, str] | None:
        """The step from which ``route`` must change, and why, or None when the changes leave it as it is.

        The entry at ``now_step`` is the drone's present: if a new closure or traffic buffer covers it, the
        drone must leave at once (the replan starts there). A parked drone also stays on its pad for good,
        so traffic passing over the pad later moves it.
        """
        steps = route.steps
        if track.cells or closures:
            here = route.cell_at(now_step)
            if here is None and parked and now_step > route.end.step:
                here = route.end.cell
            if here is not None and (
                not track.is_free(here, now_step)
                or any(c.active(now_step) and here in c.cells for c in closures)
            ):
                return now_step, "traffic" if not track.is_free(here, now_step) else "closure"
        first = steps[0]
        if first.step > now_step and (
            not track.is_free(first.cell, first.step)
            or any(c.active(first.step) and first.cell in c.cells for c in closures)
        ):
            # Not launched yet and its take-off cell is now held: it must launch differently or later.
            return first.step, "traffic" if not track.is_free(first.cell, first.step) else "closure"
        for prev, cur in zip(steps, steps[1:], strict=False):
            if prev.step < now_step:
                continue
            if cur.action is None or cur.action == WAIT:
                intended = cur.cell
            else:
                move: Move = cur.action
                intended = Cell(prev.cell[0] + move[0], prev.cell[1] + move[1], prev.cell[2] + move[2])
            for closure in closures:
                if closure.active(cur.step) and (intended in closure.cells or cur.cell in closure.cells):
                    return prev.step, "closure"
            if (
                wind_from is not None
                and prev.step >= wind_from
                and cur.action != WAIT
                and tuple(world.wind_at(intended, prev.step)) != tuple(cur.wind or (0, 0, 0))
            ):
                return prev.step, "wind"
            if track.cells and not track.is_free(cur.cell, cur.step):
                return prev.step, "traffic"
        if parked and track.cells:
            end = steps[-1]
            for step, held in track.cells.items():
                if step > end.step and step >= now_step and end.cell in held:
                    return max(now_step, end.step), "traffic"
        return None

    def _prefix(
        self, world: World, drone: str, route: Route, now_step: int, keep_step: int, break_step: int | None
    ) -> Route | None:
        """The part of ``route`` kept: up to ``keep_step``, or ``break_step`` if the change breaks it sooner.

        A route that ends before the keep step is extended by waiting on its pad when it is parked there;
        a route that already landed has nothing left to replan (None).
        """
        end = route.end
        parked = drone in self.plan.parked
        if end.step <= now_step and not parked:
            return None
        stop = keep_step if break_step is None else max(now_step, min(keep_step, break_step))
        stop = max(stop, route.start.step)
        if stop <= end.step:
            return Route(route.steps[: stop - route.start.step + 1])
        if not parked:
            # It arrives within the lead: the whole route is kept and the new part starts at its end.
            return route
        # A parked drone waits on its pad until the replanning start (refuelling on a station).
        steps = list(route.steps)
        while steps[-1].step < stop:
            last = steps[-1]
            moved = transition(world, last.cell, last.fuel, last.step, WAIT)
            if isinstance(moved, str):
                break
            steps.append(RouteStep(moved.step, last.cell, moved.fuel, WAIT, (0, 0, 0), 0.0))
        return Route(tuple(steps))

    # --- replanning ------------------------------------------------------------------------------------

    def _replan(
        self,
        world: World,
        plan: FleetPlan,
        routes: dict[str, Route],
        jobs: dict[str, _Job],
        retry: list[str],
        goals: dict[str, Cell],
        now_step: int,
    ) -> ReplanResult:
        table = self._table
        rank = {d: i for i, d in enumerate(plan.order)}
        parked = {d: c for d, c in plan.parked.items()}
        infeasible = dict(plan.infeasible)
        planning_ms = dict(plan.planning_ms)
        replanned: dict[str, str] = {}
        newly_parked: dict[str, Cell] = {}
        failed: dict[str, Infeasible] = {}
        conflicts = plan.conflicts_resolved
        for job in jobs.values():
            table.remove(job.drone)
            table.add_route(job.drone, job.prefix)
        for drone in retry:
            base = plan.tasks[drone]
            jobs[drone] = _Job(
                drone,
                "retry",
                Route(
                    (
                        RouteStep(
                            base.start_step,
                            base.start,
                            world.fuel.capacity if base.fuel is None else base.fuel,
                        ),
                    )
                ),
            )
        queue = sorted(jobs, key=lambda d: rank.get(d, len(rank)))
        while queue:
            drone = queue.pop(0)
            job = jobs[drone]
            began = time.perf_counter()
            table.remove(drone)
            arrived = next(
                (i for i, e in enumerate(job.prefix.steps) if e.step >= now_step and e.cell == goals[drone]),
                None,
            )
            if arrived is not None and drone in goals:
                # The kept part already reaches the (new) goal: it lands there.
                job.prefix = Route(job.prefix.steps[: arrived + 1])
            start = job.prefix.end
            task = DroneTask(drone, start.cell, goals[drone], start.step, start.fuel)
            if len(job.prefix.steps) == 1 and start.step > now_step and drone not in parked:
                # Not launched yet: it may wait on the ground until its start cell is free.
                later = delayed_launch(table, task)
                if later is not None:
                    task = later
                    start = replace(start, step=later.start_step)
                    job.prefix = Route((start,))
            with table.excused(start.cell, start.step):
                closed = goal_closed_for_good(world, start.cell, start.step, goals[drone])
                if arrived is not None:
                    result = RouteResult(Route((start,)))
                elif closed is not None:
                    # Proving this by search can take the search seconds; it is a look-up here.
                    result = RouteResult(None, Infeasible("unreachable", closed))
                else:
                    result = plan_route(world, task_query(task, self.horizon, self.objective), table)
                route = result.route
                if (
                    route is None
                    and result.infeasible is not None
                    and result.infeasible.reason == "blocked-by-traffic"
                ):
                    route, pushed = self._push(world, task, routes, jobs, rank, now_step)
                    for other in pushed:
                        conflicts += 1
                        queue.append(other)
                    queue.sort(key=lambda d: rank.get(d, len(rank)))
                merged: Route | None = None
                if route is not None:
                    merged = Route((*job.prefix.steps, *route.steps[1:]))
                    table.add_route(drone, merged)
                    parked.pop(drone, None)
                    infeasible.pop(drone, None)
                else:
                    with search_budget(PARK_BUDGET):  # up to six pads are tried: each must be quick
                        stay = park_route(world, table, task, self.horizon, self.objective)
                    if stay is not None:
                        merged = Route((*job.prefix.steps, *stay.steps[1:]))
                        table.add_route(drone, merged, parked=True)
                        parked[drone] = newly_parked[drone] = merged.end.cell
                        infeasible.pop(drone, None)
                    elif self._still_good(world, drone, now_step, job.reason):
                        # A new goal or an operator's replan that cannot be served: fly on as before.
                        merged = plan.routes[drone]
                        goals[drone] = plan.goals[drone]
                        table.add_route(drone, merged, parked=drone in parked)
                        why = result.infeasible or Infeasible("blocked-by-traffic")
                        failed[drone] = Infeasible(
                            why.reason,
                            f"replanning at step {start.step}: {why.detail}; kept its previous route",
                        )
                    else:
                        why = result.infeasible or Infeasible("blocked-by-traffic")
                        failed[drone] = infeasible[drone] = Infeasible(
                            why.reason, f"replanning at step {start.step}: {why.detail}; no reachable pad"
                        )
                        parked.pop(drone, None)
            if merged is not None:
                routes[drone] = merged
            else:
                routes.pop(drone, None)
            replanned[drone] = job.reason
            planning_ms[drone] = planning_ms.get(drone, 0.0) + (time.perf_counter() - began) * 1000.0
        tasks = {d: replace(t, goal=goals[d]) if d in goals else t for d, t in plan.tasks.items()}
        new_plan = FleetPlan(
            routes=routes,
            goals=goals,
            parked=parked,
            infeasible=infeasible,
            conflicts_resolved=conflicts,
            planning_ms=planning_ms,
            order=list(plan.order),
            independent=plan.independent,
            elapsed_ms=plan.elapsed_ms,
            restarts=plan.restarts,
            tasks=tasks,
        )
        return ReplanResult(new_plan, world, replanned, newly_parked, failed, 0.0)

    def _still_good(self, world: World, drone: str, now_step: int, reason: str) -> bool:
        """May ``drone`` keep its previous route (legal in ``world``, clear of everyone held now)?"""
        route = self.plan.routes.get(drone)
        if reason not in ("goal", "replan") or route is None:
            return False
        tail = route_tail(route, now_step, drone in self.plan.parked)
        if tail is None:
            return False
        goal = None if drone in self.plan.parked else self.plan.goals.get(drone)
        return (
            not validate_route(
                world,
                tail,
                start=tail.start.cell,
                goal=goal,
                start_step=tail.start.step,
                start_fuel=tail.start.fuel,
                reservations=self._table,
            )
            and self._table.first_conflict(tail, parked=drone in self.plan.parked) is None
        )

    def _push(
        self,
        world: World,
        task: DroneTask,
        routes: dict[str, Route],
        jobs: dict[str, _Job],
        rank: dict[str, int],
        now_step: int,
    ) -> tuple[Route | None, list[str]]:
        """Lower-priority drones yield: plan ``task`` ignoring them, then replan those it now clashes with.

        Returns the route (None if even that fails) and the drones pushed to replan, as few as the route
        needs: only those whose remaining route actually conflicts with it.
        """
        table = self._table
        mine = rank.get(task.id, len(rank))
        lower = [
            d
            for d in table.owners()
            if d in routes
            and d not in jobs
            and rank.get(d, len(rank)) > mine
            and (routes[d].end.step >= task.start_step or d in self.plan.parked)
        ]
        lifted = {d: routes[d] for d in lower}
        for drone in lower:
            table.remove(drone)
        result = plan_route(world, task_query(task, self.horizon, self.objective), table)
        for drone, route in lifted.items():
            table.add_route(drone, route, parked=drone in self.plan.parked)
        if result.route is None:
            return None, []
        mine_table = FleetTable(table.radius)
        mine_table.add_route(task.id, result.route)
        pushed: list[str] = []
        for drone in lower:
            if (
                mine_table.first_conflict(
                    routes[drone], from_step=task.start_step, parked=drone in self.plan.parked
                )
                is not None
            ):
                keep = max(task.start_step, now_step)
                prefix = self._prefix(world, drone, routes[drone], now_step, keep, None)
                if prefix is None or mine_table.first_conflict(prefix, from_step=task.start_step) is not None:
                    # It would have to leave its route inside the step it is already committed to.
                    continue
                jobs[drone] = _Job(drone, "conflict", prefix)
                table.remove(drone)
                table.add_route(drone, prefix)
                pushed.append(drone)
        if any(
            mine_table.first_conflict(routes[d], from_step=task.start_step, parked=d in self.plan.parked)
            is not None
            for d in lower
            if d not in pushed
        ):
            return None, pushed
        return result.route, pushed

    # --- validation ------------------------------------------------------------------------------------

    def _check(self, world: World, result: ReplanResult, now_step: int) -> tuple[str, ...]:
        """Validate the plan's future; raise InfeasiblePlan on a finding, return the present's facts.

        The present (``now_step``) cannot be replanned: a drone already inside a new traffic buffer, or
        observed next to another drone, is reported as a note, and its route must leave at once.
        """
        plan = result.plan
        notes: list[str] = []
        for drone in result.replanned:
            route = plan.routes.get(drone)
            here = route.cell_at(now_step) if route is not None else None
            if here is not None:
                self._table.remove(drone)
                if not self._table.is_free(here, now_step):
                    notes.append(f"{drone}: at step {now_step} already inside a held cell {tuple(here)}")
                self._table.add_route(drone, route, parked=drone in plan.parked)  # type: ignore[arg-type]
        if self.validation == "full":
            future = Reservations()
            for step, held in self._traffic_table.cells.items():
                if step > now_step:
                    future.cells[step] = set(held)
            problems = []
            for found in check_plan(world, plan, future, self.horizon, from_step=now_step):
                if f" at step {now_step}" in found and ("collision in" in found or "closer than" in found):
                    notes.append(found)
                else:
                    problems.append(found)
        else:
            problems = []
            for drone in result.replanned:
                route = plan.routes.get(drone)
                if route is None:
                    continue
                self._table.remove(drone)
                try:
                    tail = route_tail(route, now_step, drone in plan.parked)
                    if tail is not None:
                        goal = None if drone in plan.parked else plan.goals.get(drone)
                        with self._table.excused(tail.start.cell, tail.start.step):
                            problems += [
                                f"{drone}: {p}"
                                for p in validate_route(
                                    world,
                                    tail,
                                    start=tail.start.cell,
                                    goal=goal,
                                    start_step=tail.start.step,
                                    start_fuel=tail.start.fuel,
                                    reservations=self._table,
                                )
                            ]
                            if (
                                drone in plan.parked
                                and self._table.first_conflict(tail, parked=True) is not None
                            ):
                                problems.append(
                                    f"{drone}: parked cell {tuple(tail.end.cell)} is not free for good"
                                )
                finally:
                    self._table.add_route(drone, route, parked=drone in plan.parked)
        if problems:
            raise InfeasiblePlan(problems)
        return tuple(notes)
