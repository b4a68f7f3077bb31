"""The mission loader: every feature of the schema, precise errors, seeded generation and its guarantees."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.missionfile.loader import load_mission, parse_mission
from planner.world.errors import MissionError
from planner.world.grid import World
from planner.world.types import Cell

DATA = Path(__file__).resolve().parents[1] / "data" / "missions"
MISSIONS = Path(__file__).resolve().parents[2] / "missions"

BASE = """grid: {size: [10, 10, 5]}
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [9, 9, 0]}
"""


def test_small_mission_loads_every_feature() -> None:
    mission = load_mission(DATA / "small.yaml")
    world = mission.world
    assert mission.name == "small"
    assert world.size == (8, 8, 4)
    assert world.frame.origin_alt_m == 400.0 and world.frame.origin_lat_deg == 47.0
    assert world.blocked[3, 3, 0] and world.blocked[3, 3, 1] and world.blocked[5, 1, 3]
    assert int(world.blocked.sum()) == round(0.1 * 8 * 8 * 4)  # the seeded ones top the explicit 14 up
    assert world.stations == {Cell(2, 6, 0)}
    assert Cell(6, 6, 0) in world.safe_zones and len(world.safe_zones) == 2
    assert world.closures[0].cells == {Cell(4, 4, 1)}
    assert (world.closures[0].from_step, world.closures[0].to_step, world.closures[0].kind) == (2, 6, "storm")
    assert world.alpha_at(Cell(1, 5, 3)) == 2.0 and world.alpha_at(Cell(2, 5, 3)) == 1.0
    assert world.wind_at(Cell(0, 0, 0), 4) == (1, 0, 0)
    assert world.wind_at(Cell(0, 0, 0), 5) == (0, 0, 0) and world.wind_at(Cell(2, 2, 2), 9) == (0, 1, 0)
    assert (world.fuel.capacity, world.fuel.refuel, world.separation) == (20.0, 10.0, 1)
    ids = [d.id for d in mission.drones]
    assert ids == ["alpha", "7", "d1", "d2"]
    seven = mission.drones[1]
    assert (seven.start_step, seven.endpoint) == (2, "udpout:127.0.0.1:14560")
    assert all(d.start.z <= 1 and d.goal.z <= 1 for d in mission.drones[2:])
    kinds = [e.kind for e in mission.events]
    assert kinds == ["wind", "storm", "obstacle", "traffic", "goal"]
    wind, storm, obstacle, traffic, goal = mission.events
    assert not wind.announced and wind.wind is not None and wind.wind.from_step == 10
    assert storm.known_step == 1 and storm.to_step == 8 and len(storm.cells) == 4 and storm.line == 33
    assert obstacle.cells == {Cell(6, 3, 2)} and obstacle.to_step is None
    assert traffic.traffic is not None and traffic.traffic.icao == 0xABC123
    assert traffic.traffic.cell_at(3) == Cell(2, 3, 3) and traffic.traffic.cell_at(9) is None
    assert (goal.drone, goal.goal) == ("alpha", Cell(7, 6, 1))
    options = mission.options
    assert (
        options.step_s,
        options.rate,
        options.horizon,
        options.objective,
        options.lead_steps,
        options.seed,
    ) == (0.5, 4.0, 60, "steps", 3, 11)


def test_defaults_and_name_from_file() -> None:
    mission = parse_mission(BASE, "missions/plain.yaml")
    assert mission.name == "plain"
    assert mission.world.wind.is_calm() and mission.world.fuel.capacity == 20.0
    assert mission.options.horizon == 200 and mission.options.objective == "fuel"
    assert mission.events == ()


# (file, line, column, field, part of the message)
MALFORMED = [
    ("bad_yaml.yaml", 5, 1, "", "broken YAML"),
    ("bad_type.yaml", 3, 13, "fuel.capacity", "expected a number"),
    ("bad_unknown_key.yaml", 2, 1, "obstacels", "unknown key"),
    ("bad_outside_grid.yaml", 7, 14, "fleet.drones[2].goal", "cell (31, 4, 2) is outside the 30x30x30 grid"),
    ("bad_start_in_obstacle.yaml", 6, 22, "fleet.drones[0].start", "inside an obstacle"),
    ("bad_goal_in_obstacle.yaml", 8, 13, "fleet.drones[0].goal", "inside an obstacle"),
    ("bad_negative_fuel.yaml", 2, 30, "fuel.refuel", "must not be negative"),
    ("bad_duplicate_id.yaml", 5, 12, "fleet.drones[1].id", "duplicate drone id 'a'"),
    ("bad_missing_field.yaml", 4, 7, "fleet.drones[0].goal", "required field is missing"),
    ("bad_enum.yaml", 6, 14, "run.objective", "expected one of fuel, steps"),
    ("bad_alpha.yaml", 3, 33, "turbulence[0].alpha", "greater than 1"),
    ("bad_storm_steps.yaml", 3, 49, "storms[0].to_step", "must be greater than from_step 8"),
    ("bad_goal_event_drone.yaml", 6, 34, "events[0].drone", "unknown drone 'b'"),
    ("bad_duplicate_key.yaml", 3, 1, "fuel", "duplicate key"),
    ("bad_box.yaml", 4, 29, "obstacles.boxes[0].max", "below min"),
    ("bad_wind_component.yaml", 5, 34, "wind.epochs[0].prevailing", "components must be in"),
    ("bad_wind_order.yaml", 6, 19, "wind.epochs[1].from_step", "must increase"),
    ("bad_wind_model.yaml", 2, 15, "wind.model", "expected one of calm, seeded, schedule"),
    ("bad_top_list.yaml", 1, 1, "", "expected a mapping"),
    ("bad_separation.yaml", 2, 13, "separation", "expected one of 0, 1"),
    ("bad_generate_too_many.yaml", 3, 21, "fleet.generate.count", "no free cells"),
    ("bad_shared_start.yaml", 5, 22, "fleet.drones[1].start", "taken by drone 'a'"),
    ("bad_traffic_velocity.yaml", 11, 15, "events[0].velocity", "3 integers"),
    ("bad_density.yaml", 2, 22, "obstacles.density", "at most 0.9"),
    ("bad_no_grid.yaml", 1, 1, "grid", "required field is missing"),
    ("bad_empty.yaml", 1, 1, "grid", "required field is missing"),
]


@pytest.mark.parametrize(
    ("name", "line", "column", "field", "message"), MALFORMED, ids=[m[0] for m in MALFORMED]
)
def test_malformed_file_names_line_column_and_field(
    name: str, line: int, column: int, field: str, message: str
) -> None:
    path = DATA / name
    with pytest.raises(MissionError) as caught:
        load_mission(path)
    err = caught.value
    assert (err.path, err.line, err.column, err.field) == (str(path), line, column, field)
    assert message in err.message
    text = str(err)
    assert "\n" not in text
    assert text.startswith(f"{path}:{line}:{column}: ")


@pytest.mark.parametrize(
    ("snippet", "field", "message"),
    [
        ("stations: [[1, 1, 9]]\n", "stations[0]", "outside"),
        ("stations: {cells: [[1, 1, 1]], count: 1, colour: red}\n", "stations.colour", "unknown key"),
        ("turbulence: [{alpha: 2.0}]\n", "turbulence[0]", "at least one cell"),
        ("wind: {model: calm, seed: 3}\n", "wind.seed", "unknown key"),
        ("wind: {model: seeded, period: 0}\n", "wind.period", "less than 1"),
        ("run: {horizon: 10.5}\n", "run.horizon", "expected an integer"),
        ("run: {step_s: 0}\n", "run.step_s", "less than 0.01"),
        ("grid: {size: [10, 10, 5]}\n", "grid", "duplicate key"),
        ("events: [{type: storm, step: 3, cells: [[1, 1, 1]]}]\n", "events[0].to_step", "required"),
        ("events: [{type: landing, step: 3}]\n", "events[0].type", "expected one of"),
        ("events: [{type: obstacle, step: 3}]\n", "events[0]", "at least one cell"),
        ("events: [{type: wind, step: 1, notice_steps: 2}]\n", "events[0].notice_steps", "before step 0"),
        ("events: [{type: goal, step: 1, drone: a, goal: [9, 9, 5]}]\n", "events[0].goal", "outside"),
        ("obstacles: {seed: 3}\n", "obstacles.seed", "needs a density"),
        ("fuel: {capacity: 0}\n", "fuel.capacity", "greater than 0"),
    ("events: [[wind, 3]]\n", "events[0]", "expected a mapping"),
    ("events: {type: wind}\n", "events", "expected a list"),
    ("stations: 5\n", "stations", "expected a mapping"),
    ("fleet: {drones: [{id: [1], start: [0, 1, 0], goal: [1, 1, 0]}]}\n", "fleet", "duplicate key"),
        ("storms: [{cells: [[0, 0, 0]], to_step: 4}]\n", "fleet.drones[0].start", "inside a storm"),
    ],
)
def test_more_malformed_snippets(snippet: str, field: str, message: str) -> None:
    with pytest.raises(MissionError) as caught:
        parse_mission(BASE + snippet, "m.yaml")
    assert caught.value.field == field
    assert message in caught.value.message
    assert caught.value.line >= 1


def test_goal_equal_to_start_is_rejected() -> None:
    text = "grid: {size: [4, 4, 1]}\nfleet:\n  drones:\n    - {id: a, start: [1, 1, 0], goal: [1, 1, 0]}\n"
    with pytest.raises(MissionError, match="goal is the start cell"):
        parse_mission(text, "m.yaml")


def test_missing_file_is_one_mission_error(tmp_path: Path) -> None:
    with pytest.raises(MissionError) as caught:
        load_mission(tmp_path / "nope.yaml")
    assert str(caught.value) == f"{tmp_path / 'nope.yaml'}: no such file"


SEEDED = """grid: {size: [12, 12, 6]}
obstacles: {density: 0.3, seed: 4, cells: [[0, 0, 1]]}
stations: {cells: [[6, 6, 3]], count: 2, seed: 1}
safe_zones: [[1, 1, 1]]
fleet:
  drones:
    - {id: x, start: [0, 0, 0], goal: [11, 11, 5]}
  generate: {count: 12, seed: 8, min_distance: 4}
"""


def _calm_reachable(world: World, start: Cell) -> np.ndarray:
    """bool (X, Y, Z): cells reachable from ``start`` over open cells with the 26 moves (a flood fill)."""
    free = ~world.blocked
    reached = np.zeros(world.size, dtype=bool)
    reached[start] = True
    while True:
        grown = reached.copy()
        for axis in range(3):  # the 26 moves reach a 3x3x3 cube: three 1-D dilations (a move jumps, so
            grown = _dilate(grown, axis)  # the cells in between need not be open)
        grown &= free
        if np.array_equal(grown, reached):
            return reached
        reached = grown


def _dilate(mask: np.ndarray, axis: int) -> np.ndarray:
    out = mask.copy()
    front = [slice(None)] * 3
    back = [slice(None)] * 3
    front[axis], back[axis] = slice(1, None), slice(None, -1)
    out[tuple(front)] |= mask[tuple(back)]
    out[tuple(back)] |= mask[tuple(front)]
    return out


def test_seeded_generation_is_reproducible_and_keeps_protected_cells_free() -> None:
    first = parse_mission(SEEDED, "m.yaml")
    second = parse_mission(SEEDED, "m.yaml")
    world = first.world
    assert np.array_equal(world.blocked, second.world.blocked)
    assert first.drones == second.drones and world.stations == second.world.stations
    assert int(world.blocked.sum()) == round(0.3 * 12 * 12 * 6)
    assert world.blocked[0, 0, 1]
    protected = {
        *world.stations,
        *world.safe_zones,
        *(d.start for d in first.drones),
        *(d.goal for d in first.drones),
    }
    assert not any(world.blocked[c] for c in protected)
    assert len(world.stations) == 3 and Cell(6, 6, 3) in world.stations


def test_generated_goals_are_unique_distinct_and_reachable() -> None:
    mission = parse_mission(SEEDED, "m.yaml")
    generated = mission.drones[1:]
    assert [d.id for d in generated] == [f"d{i}" for i in range(1, 13)]
    cells = [c for d in mission.drones for c in (d.start, d.goal)]
    assert len(cells) == len(set(cells))
    pads = mission.world.stations | mission.world.safe_zones
    for drone in generated:
        assert drone.start not in pads and drone.goal not in pads
        assert max(abs(a - b) for a, b in zip(drone.start, drone.goal, strict=True)) >= 4
        assert _calm_reachable(mission.world, drone.start)[drone.goal]


def test_other_seed_gives_other_world() -> None:
    other = parse_mission(SEEDED.replace("seed: 4", "seed: 5"), "m.yaml")
    assert not np.array_equal(other.world.blocked, parse_mission(SEEDED, "m.yaml").world.blocked)


@pytest.mark.parametrize("name", ["fleet1.yaml", "fleet5.yaml", "fleet100.yaml"])
def test_shipped_missions_match_the_paper_setup(name: str) -> None:
    mission = load_mission(MISSIONS / name)
    world = mission.world
    assert world.size == (30, 30, 30)
    assert abs(world.blocked.mean() - 0.15) < 0.001
    assert len(world.stations) == 3
    assert world.wind.change_steps[:3] == [0, 5, 10] and not world.wind.is_calm()
    assert (world.fuel.capacity, world.fuel.refuel) == (20.0, 10.0)
    assert len(mission.drones) == {"fleet1.yaml": 1, "fleet5.yaml": 5, "fleet100.yaml": 100}[name]
    goals = [d.goal for d in mission.drones]
    assert len(set(goals)) == len(goals)
    for drone in mission.drones:
        assert _calm_reachable(world, drone.start)[drone.goal]


def test_fleet1_drone_gets_a_valid_planned_route() -> None:
    from planner.search.astar import plan_route
    from planner.search.validate import validate_route
    from planner.world.route import RouteQuery

    mission = load_mission(MISSIONS / "fleet1.yaml")
    (drone,) = mission.drones
    result = plan_route(
        mission.world, RouteQuery(drone.start, drone.goal, drone.start_step, horizon=mission.options.horizon)
    )
    assert result.route is not None, result.infeasible
    assert (
        validate_route(
            mission.world, result.route, start=drone.start, goal=drone.goal, start_step=drone.start_step
        )
        == []
    )


def test_calm_costs_match_an_independent_dijkstra() -> None:
    import networkx as nx

    from planner.missionfile.fleetgen import calm_costs

    rng = np.random.default_rng(3)
    size = (6, 5, 4)
    blocked = rng.random(size) < 0.25
    blocked[0, 0, 0] = False
    alpha = np.where(rng.random(size) < 0.2, 1.5, 1.0)
    graph = nx.DiGraph()
    for x, y, z in np.argwhere(~blocked):
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for dz in (-1, 0, 1):
                    to = (x + dx, y + dy, z + dz)
                    if (dx, dy, dz) != (0, 0, 0) and all(0 <= v < n for v, n in zip(to, size, strict=True)) \
                            and not blocked[to]:
                        graph.add_edge((x, y, z), to, weight=(1 + (dz != 0)) * alpha[to])
    expected = nx.single_source_dijkstra_path_length(graph, (0, 0, 0))
    limit = 6.0
    got = calm_costs(blocked, alpha, Cell(0, 0, 0), limit)
    for cell in np.argwhere(~blocked):
        want = expected.get(tuple(int(v) for v in cell), np.inf)
        want = want if want <= limit else np.inf
        assert got[tuple(cell)] == pytest.approx(want)


ANCHORED = """grid: {size: [10, 10, 5]}
x-defaults: &d {start_step: 2, goal: [9, 9, 0]}
fleet:
  drones:
    - {<<: *d, id: a, start: [0, 0, 0]}
    - {<<: *d, id: b, start: [0, 1, 0], goal: [9, 8, 0]}
"""


def test_anchors_and_merge_keys_work_with_x_extension_keys() -> None:
    a, b = parse_mission(ANCHORED, "m.yaml").drones
    assert (a.start_step, a.goal) == (2, Cell(9, 9, 0))
    assert (b.start_step, b.goal) == (2, Cell(9, 8, 0))


def test_error_in_a_merged_value_points_at_the_anchor() -> None:
    with pytest.raises(MissionError) as caught:
        parse_mission(ANCHORED.replace("goal: [9, 9, 0]}", "goal: [9, 9, 7]}"), "m.yaml")
    assert (caught.value.line, caught.value.field) == (2, "fleet.drones[0].goal")
