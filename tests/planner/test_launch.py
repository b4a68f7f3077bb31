"""Take-off: no route launches into a closed cell or a traffic buffer, delayed or not, and the validator says so."""

from __future__ import annotations

from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.fleet.coordination import DroneTask, check_plan, plan_fleet
from planner.fleet.priorities import new_table
from planner.missionfile.loader import load_mission
from planner.missionfile.model import Traffic
from planner.plandoc.fleet_io import plan_mission_fleet
from planner.replan.replanner import ClosureChange, FleetReplanner
from planner.search.reservations import Reservations
from planner.search.validate import validate_fleet, validate_route
from planner.world.cost import transition
from planner.world.grid import Closure, World, empty_world
from planner.world.route import Route, RouteStep
from planner.world.types import MOVES, Action, Cell

DATA = Path(__file__).resolve().parents[1] / "data" / "missions"
PAD = Cell(0, 0, 0)

SETTINGS = settings(
    max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


def replay(world: World, cell: Cell, step: int, actions: list[Action], fuel: float | None = None) -> Route:
    """The route that takes off in ``cell`` at ``step`` and flies ``actions`` by the model's transition."""
    steps = [RouteStep(step, cell, world.fuel.capacity if fuel is None else fuel)]
    for action in actions:
        last = steps[-1]
        moved = transition(world, last.cell, last.fuel, last.step, action)
        assert not isinstance(moved, str), moved
        steps.append(RouteStep(moved.step, moved.cell, moved.fuel, action, moved.outcome.wind, moved.outcome.burn))
    return Route(tuple(steps))


def buffer_cells(traffic: list[Traffic], step: int) -> set[Cell]:
    """The cells the aircraft hold at ``step``: each predicted cell and its Chebyshev neighbours."""
    held: set[Cell] = set()
    for item in traffic:
        at = item.cell_at(step)
        if at is not None:
            held |= {Cell(at[0] + dx, at[1] + dy, at[2] + dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1)
                     for dz in (-1, 0, 1)}
    return held


def test_the_issue_mission_launches_b_after_the_storm_on_its_pad() -> None:
    """Issue 12: b's pad is held by a until step 4 and closed for steps 5-6; b used to take off at step 5."""
    mission = load_mission(DATA / "delayed_launch_storm.yaml")
    plan = plan_mission_fleet(mission)
    a, b = plan.routes["a"], plan.routes["b"]
    assert [s.cell for s in a.steps[:5]] == [PAD] * 5 and a.cell_at(5) != PAD  # a waits out the storm wall
    assert b.start.step == 7 and b.start.cell == PAD and b.end.cell == mission.drones[1].goal
    assert plan.problems == [] and not plan.parked and not plan.infeasible
    into_storm = replay(mission.world, PAD, 5, [(1, 0, 0), (1, 0, 0), (1, 0, 0), (1, 1, 0)])
    assert mission.world.is_closed(PAD, 5) and into_storm.end.cell == mission.drones[1].goal
    found = validate_fleet(mission.world, {"a": a, "b": into_storm}, {"a": a.end.cell, "b": into_storm.end.cell})
    assert found == ["b: step 5: takes off in (0, 0, 0), which is closed then"]


def launch_case(
    width: int, wall_until: int, late: int, storm_from: int, storm_steps: int, traffic_at: int | None
) -> tuple[World, list[DroneTask], list[Traffic]]:
    """A strip world: a and b share the pad PAD, a storm wall at x = 1 keeps a waiting on it until
    ``wall_until``, b is due at ``late``, the pad is closed for ``storm_steps`` from ``storm_from``, and an
    aircraft may pass over the pad at ``traffic_at``."""
    world = empty_world(
        (width, 3, 2),
        safe_zones=frozenset({PAD, Cell(width - 1, 2, 0)}),
        closures=(
            Closure(0, wall_until, frozenset(Cell(1, y, z) for y in range(3) for z in range(2))),
            Closure(storm_from, storm_from + storm_steps, frozenset({PAD})),
        ),
    )
    tasks = [
        DroneTask("a", PAD, Cell(width - 1, 0, 0)),
        DroneTask("b", PAD, Cell(width - 1, 2, 1), start_step=late),
        DroneTask("c", Cell(width - 1, 2, 0), Cell(0, 2, 0), start_step=late // 2),
    ]
    traffic = [] if traffic_at is None else [Traffic("T1", 0xABC, Cell(0, 1, 1), (0, 0, 0), traffic_at, traffic_at + 2)]
    return world, tasks, traffic


@SETTINGS
@given(
    width=st.integers(4, 6),
    wall_until=st.integers(0, 6),
    late=st.integers(1, 5),
    storm_from=st.integers(1, 10),
    storm_steps=st.integers(1, 4),
    traffic_at=st.one_of(st.none(), st.integers(0, 10)),
)
def test_no_fleet_route_takes_off_into_a_storm_or_a_traffic_buffer(
    width: int, wall_until: int, late: int, storm_from: int, storm_steps: int, traffic_at: int | None
) -> None:
    """Every route's first entry (delayed on the ground or not) is open and outside every buffer, by this
    test's own reading of the world, and the validator accepts the plan; no launch comes before its task's."""
    world, tasks, traffic = launch_case(width, wall_until, late, storm_from, storm_steps, traffic_at)
    horizon = 24
    plan = plan_fleet(world, tasks, horizon=horizon, traffic=traffic, validate=False)
    for task in tasks:
        route = plan.routes.get(task.id)
        if route is None or len(route.steps) == 1:
            continue
        first = route.start
        assert first.cell == task.start and first.step >= task.start_step, task.id
        assert not any(c.active(first.step) and first.cell in c.cells for c in world.closures), (task.id, first)
        assert first.cell not in buffer_cells(traffic, first.step), (task.id, first)
    last_step = max(t.start_step for t in tasks) + horizon
    assert check_plan(world, plan, new_table(world, traffic, last_step).traffic_only(), horizon) == []


@SETTINGS
@given(
    storm=st.tuples(st.integers(0, 8), st.integers(1, 4)),
    launch=st.integers(0, 9),
    held_at=st.one_of(st.none(), st.integers(0, 9)),
    moves=st.lists(st.sampled_from(MOVES), min_size=1, max_size=3),
)
def test_the_validator_rejects_a_take_off_into_a_closed_or_held_cell(
    storm: tuple[int, int], launch: int, held_at: int | None, moves: list[Action]
) -> None:
    """A route legal in every transition is rejected exactly when its first cell is closed or held then."""
    storm_from, storm_steps = storm
    world = empty_world(
        (4, 4, 3),
        safe_zones=frozenset({Cell(1, 1, 1)}),
        closures=(Closure(storm_from, storm_from + storm_steps, frozenset({Cell(1, 1, 1)})),),
    )
    start = Cell(1, 1, 1)
    actions: list[Action] = []
    cell, fuel, step = start, world.fuel.capacity, launch
    for move in moves:
        moved = transition(world, cell, fuel, step, move)
        if isinstance(moved, str):
            continue
        actions.append(move)
        cell, fuel, step = moved.cell, moved.fuel, moved.step
    if not actions:
        return
    route = replay(world, start, launch, actions)
    held = Reservations()
    if held_at is not None:
        held.hold(start, held_at)
    expected = []
    if world.is_closed(start, launch):
        expected.append(f"step {launch}: takes off in {tuple(start)}, which is closed then")
    if held_at == launch:
        expected.append(f"step {launch}: start cell {tuple(start)} is reserved")
    # goal None: the route may end anywhere (a parked one also off a pad, which is a finding of its own).
    off_pad = [] if world.is_pad(route.end.cell) else [f"parked route ends off a pad in {tuple(route.end.cell)}"]
    assert validate_route(world, route, start=start, goal=None, start_step=launch, reservations=held) == [
        *expected,
        *off_pad,
    ]
    assert validate_fleet(world, {"d": route}, {}, reservations=held) == [f"d: {p}" for p in [*expected, *off_pad]]
    # A state in flight is not a take-off: a replan's present cannot be changed any more.
    assert validate_fleet(world, {"d": route}, {}, in_flight={"d"}) == [f"d: {p}" for p in off_pad]


def test_a_one_entry_route_stays_on_the_ground_under_a_storm() -> None:
    world = empty_world((3, 3, 1), safe_zones=frozenset({PAD}), closures=(Closure(0, 5, frozenset({PAD})),))
    stays = Route((RouteStep(2, PAD, world.fuel.capacity),))
    assert validate_route(world, stays, start=PAD, goal=None, start_step=2) == []


def corridor(closure: Closure) -> tuple[FleetReplanner, World]:
    world = empty_world((6, 1, 1), safe_zones=frozenset({PAD}))
    plan = plan_fleet(world, [DroneTask("a", PAD, Cell(5, 0, 0), start_step=3)], horizon=20)
    assert plan.routes["a"].start.step == 3
    replanner = FleetReplanner(world, plan, horizon=20)
    replanner.apply([ClosureChange(closure)], now_step=0)
    return replanner, world


def test_a_replan_waits_for_a_new_storm_over_the_take_off_cell_to_end() -> None:
    replanner, _ = corridor(Closure(2, 6, frozenset({PAD})))
    route = replanner.plan.routes["a"]
    assert route.start.step == 6 and route.start.cell == PAD and route.end.cell == Cell(5, 0, 0)


def test_a_replan_keeps_a_drone_on_the_ground_when_its_take_off_cell_stays_closed() -> None:
    replanner, _ = corridor(Closure(2, 40, frozenset({PAD})))
    assert "a" not in replanner.plan.routes
    assert replanner.plan.infeasible["a"].reason == "unreachable"
    assert "take-off cell (0, 0, 0) closed or held at step 3" in replanner.plan.infeasible["a"].detail
