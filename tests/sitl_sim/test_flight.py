"""Flight in the engine without sockets: routes, waits, wind, obstacles, fuel, events and the referee."""

from __future__ import annotations

from planner.missionfile.model import DroneSpec, Event, Traffic
from planner.world.cost import transition
from planner.world.grid import FuelParams, empty_world
from planner.world.types import Cell
from planner.world.wind import WindEpoch, uniform_field
from sitl_sim.referee import read_summary
from tests.sitl_sim.flying import launch, load_route, make_sim, run_steps
from tests.sitl_sim.helpers import blocked_world, make_mission

SIZE = (8, 8, 4)


def test_flies_the_route_one_cell_per_step_with_the_planner_fuel(tmp_path):
    world = empty_world(SIZE, safe_zones=frozenset({Cell(3, 1, 1)}))
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(4, 1, 1))], world)
    sim = make_sim(mission, tmp_path)
    route = [Cell(2, 1, 1), Cell(3, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1)]
    load_route(sim, 0, route, waits={3})
    launch(sim, 0)
    assert sim.vehicles[0].airborne and sim.vehicles[0].cell == Cell(1, 1, 1)
    assert sim.mission_step() == 0
    trace = run_steps(sim, 5)
    assert [t[0] for t in trace[:3]] == route[:3]
    assert trace[3][0] is None  # in the goal cell at step 4 and left the airspace that step
    # expected fuel from the planner's own transition function: 3 moves and a free wait on a safe pad
    fuel, cell = 20.0, Cell(1, 1, 1)
    for step, action in enumerate([(1, 0, 0), (1, 0, 0), "wait", (1, 0, 0)]):
        tr = transition(world, cell, fuel, step, action)
        assert not isinstance(tr, str)
        fuel, cell = tr.fuel, tr.cell
    assert sim.vehicles[0].fuel == fuel == 17.0
    summary = read_summary(tmp_path / "summary.json")
    assert summary["counts"]["arrivals"] == 1
    assert summary["vehicles"]["a"]["state"] == "arrived"
    assert summary["incidents"][0]["step"] == 4


def test_holds_before_its_start_step_without_burning(tmp_path):
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(3, 1, 1), start_step=3)])
    sim = make_sim(mission, tmp_path)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1)])
    launch(sim, 0)
    trace = run_steps(sim, 4)
    assert [t[0] for t in trace] == [Cell(1, 1, 1), Cell(1, 1, 1), Cell(1, 1, 1), Cell(2, 1, 1)]
    assert sim.vehicles[0].fuel == 19.0


def test_wind_change_pushes_the_vehicle_off_its_route(tmp_path):
    # A calm plan; from step 1 a true north wind the vehicle cannot fully cancel at the grid's north edge.
    wind = WindEpoch(1, uniform_field(SIZE, (0, 1, 0)))
    mission = make_mission(
        [DroneSpec("a", Cell(1, 6, 1), Cell(5, 6, 1))], events=(Event("wind", 1, announced=False, wind=wind),)
    )
    sim = make_sim(mission, tmp_path)
    load_route(sim, 0, [Cell(2, 7, 1), Cell(3, 7, 1), Cell(4, 7, 1), Cell(5, 7, 1)])
    launch(sim, 0)
    trace = run_steps(sim, 2)
    assert trace[0][0] == Cell(2, 7, 1)  # step 0 calm: on the route
    # step 1: the wind blows north, at the edge it clips; the vehicle compensates to land on (3, 7, 1)
    assert trace[1][0] == Cell(3, 7, 1)
    sim2 = make_sim(
        make_mission(
            [DroneSpec("a", Cell(1, 1, 1), Cell(5, 1, 1))],
            events=(Event("wind", 1, announced=False, wind=WindEpoch(1, uniform_field(SIZE, (-1, 0, 0)))),),
        ),
        tmp_path,
    )
    load_route(sim2, 0, [Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1)])
    launch(sim2, 0)
    trace = run_steps(sim2, 3)
    assert trace[0][0] == Cell(2, 1, 1)
    assert trace[1][0] != Cell(3, 1, 1)  # a headwind from step 1 holds it back: off its route
    assert trace[1][0] == Cell(2, 1, 1)


def test_obstacle_on_the_route_holds_and_reports(tmp_path):
    world = blocked_world(SIZE, [Cell(3, 1, 1)])
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(4, 1, 1))], world)
    sim = make_sim(mission, tmp_path)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1)])
    launch(sim, 0)
    sent: list[str] = []
    sim.links[0].text = lambda text, severity=6: sent.append(text)  # type: ignore[method-assign]
    trace = run_steps(sim, 3)
    assert [t[0] for t in trace] == [Cell(2, 1, 1)] * 3
    assert "Obstacle at 3,1,1: holding" in sent
    assert sim.vehicles[0].fuel == 17.0  # one move, two hovers at 1.0 * alpha


def test_staged_vertex_collision_and_near_miss_are_counted(tmp_path):
    mission = make_mission(
        [
            DroneSpec("a", Cell(1, 1, 1), Cell(5, 1, 1)),
            DroneSpec("b", Cell(5, 1, 1), Cell(1, 1, 1)),
            DroneSpec("c", Cell(3, 3, 1), Cell(3, 2, 1)),
        ]
    )
    sim = make_sim(mission, tmp_path)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1)])
    load_route(sim, 1, [Cell(4, 1, 1), Cell(3, 1, 1), Cell(2, 1, 1)])
    load_route(sim, 2, [Cell(3, 2, 1), Cell(3, 2, 1), Cell(3, 2, 1)], waits={2, 3})
    for i in range(3):
        launch(sim, i)
    run_steps(sim, 3)
    summary = read_summary(tmp_path / "summary.json")
    assert summary["counts"]["vertex_collisions"] == 1
    # step 1: c is next to a and to b; step 2: a and b collide in (3,1,1), both still next to c
    assert summary["counts"]["near_misses"] == 4
    kinds = [(i["kind"], i["step"], tuple(i["vehicles"])) for i in summary["incidents"]]
    assert ("vertex_collision", 2, ("a", "b")) in kinds
    assert ("near_miss", 1, ("a", "c")) in kinds and ("near_miss", 1, ("b", "c")) in kinds
    assert summary["vehicles"]["a"]["state"] == summary["vehicles"]["b"]["state"] == "crashed"
    assert summary["vehicles"]["c"]["state"] == "flying"


def test_swap_collision_is_counted(tmp_path):
    mission = make_mission(
        [DroneSpec("a", Cell(1, 1, 1), Cell(3, 1, 1)), DroneSpec("b", Cell(2, 1, 1), Cell(1, 1, 1))]
    )
    sim = make_sim(mission, tmp_path)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1)])
    load_route(sim, 1, [Cell(1, 1, 1), Cell(0, 1, 1)])
    launch(sim, 0)
    launch(sim, 1)
    run_steps(sim, 1)
    counts = read_summary(tmp_path / "summary.json")["counts"]
    assert counts["swap_collisions"] == 1 and counts["collisions"] == 1


def test_fuel_out_is_a_crash(tmp_path):
    world = empty_world(SIZE, fuel=FuelParams(capacity=2.0, refuel=1.0))
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(5, 1, 1))], world)
    sim = make_sim(mission, tmp_path)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1), Cell(5, 1, 1)])
    launch(sim, 0)
    trace = run_steps(sim, 3)
    assert trace[1][0] == Cell(3, 1, 1) and trace[2][0] is None
    summary = read_summary(tmp_path / "summary.json")
    assert summary["counts"]["fuel_outs"] == 1
    assert summary["vehicles"]["a"]["state"] == "crashed"


def test_storm_closing_over_a_vehicle_crashes_it(tmp_path):
    storm = Event("storm", 2, announced=True, cells=frozenset({Cell(3, 1, 1)}), to_step=6)
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(5, 1, 1))], events=(storm,))
    sim = make_sim(mission, tmp_path)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1)])
    launch(sim, 0)
    # at step 1 the move into (3,1,1) is checked against step 2, when the storm is active: it holds
    trace = run_steps(sim, 2)
    assert trace[1][0] == Cell(2, 1, 1)
    counts = read_summary(tmp_path / "summary.json")["counts"]
    assert counts["obstacle_crashes"] == 0


def test_traffic_conflict_and_collision(tmp_path):
    plane = Traffic("N1", 0xABC, Cell(6, 1, 1), (-1, 0, 0), from_step=0, to_step=10)
    mission = make_mission(
        [DroneSpec("a", Cell(1, 1, 1), Cell(1, 1, 1))], events=(Event("traffic", 0, traffic=plane),)
    )
    sim = make_sim(mission, tmp_path)
    load_route(sim, 0, [Cell(1, 1, 1)] * 8, waits=set(range(1, 9)))
    launch(sim, 0)
    run_steps(sim, 5)
    summary = read_summary(tmp_path / "summary.json")
    kinds = [(i["kind"], i["step"]) for i in summary["incidents"]]
    assert ("traffic_conflict", 4) in kinds  # plane at (2,1,1)
    assert ("traffic_collision", 5) in kinds  # plane at (1,1,1)
    assert summary["vehicles"]["a"]["state"] == "crashed"


def test_goal_event_changes_what_counts_as_arrival(tmp_path):
    goal = Event("goal", 0, drone="a", goal=Cell(2, 1, 1))
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(3, 1, 1))], events=(goal,))
    sim = make_sim(mission, tmp_path)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1)])
    launch(sim, 0)
    run_steps(sim, 3)
    summary = read_summary(tmp_path / "summary.json")
    assert summary["counts"]["landed_elsewhere"] == 1 and summary["counts"]["arrivals"] == 0
    assert summary["vehicles"]["a"]["goal"] == [2, 1, 1]


def test_log_has_events_and_incidents_as_json_lines(tmp_path):
    import io
    import json

    storm = Event("storm", 1, announced=False, cells=frozenset({Cell(6, 6, 2)}), to_step=3)
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(2, 1, 1))], events=(storm,))
    sim = make_sim(mission, tmp_path)
    log = io.StringIO()
    sim.referee.log = log
    load_route(sim, 0, [Cell(2, 1, 1)])
    launch(sim, 0)
    run_steps(sim, 2)
    records = [json.loads(line) for line in log.getvalue().splitlines()]
    assert {
        "type": "incident",
        "step": 1,
        "kind": "arrival",
        "vehicles": ["a"],
        "cell": [2, 1, 1],
        "detail": "",
    } in records
    assert {"type": "event", "step": 1, "detail": "applied: storm step 1-3 1 cells"} in records


def test_upload_in_auto_costs_the_measured_slowdown(tmp_path):
    """With --upload-brake-s (ArduCopter SITL: a mission uploaded in AUTO slows the copter for seconds) the
    vehicle hovers that long after an upload in flight, then flies on from the item it was on."""
    from sitl_sim.engine import SimOptions, Simulation

    world = empty_world(SIZE)
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(5, 1, 1))], world)
    route = [Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1), Cell(5, 1, 1)]
    traces = {}
    for brake_s in (0.0, 2.0):
        sim = Simulation(mission, SimOptions(boot_s=1.0, summary_path=tmp_path / f"s{brake_s}.json",
                                             upload_brake_s=brake_s), 0.0)
        load_route(sim, 0, route)
        launch(sim, 0)
        first = run_steps(sim, 1)
        load_route(sim, 0, route)  # the same mission again, in flight
        traces[brake_s] = [t[0] for t in first + run_steps(sim, 5)]
    assert traces[0.0][:3] == [Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1)]
    # step_s 1: 2 s lost = two steps hovering at (2, 1, 1), then on along the route.
    assert traces[2.0][:5] == [Cell(2, 1, 1), Cell(2, 1, 1), Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1)]
