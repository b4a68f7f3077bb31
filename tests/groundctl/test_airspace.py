"""The airspace as learned: announced events at their known step, WIND, ADS-B and obstacle reports."""

from __future__ import annotations

import numpy as np

from groundctl.airspace import Airspace
from planner.missionfile.model import DroneSpec, Event, Mission, Traffic
from planner.replan.replanner import ClosureChange, GoalChange, TrafficChange, WindChange
from planner.world.grid import Closure, empty_world
from planner.world.types import Cell
from planner.world.wind import WindEpoch, WindSchedule, uniform_field

SIZE = (8, 8, 4)


def mission(events=(), wind: WindSchedule | None = None) -> Mission:
    world = empty_world(SIZE, wind=wind, stations=frozenset({Cell(0, 0, 0)}))
    return Mission("m.yaml", "m", world, (DroneSpec("d1", Cell(1, 1, 1), Cell(6, 6, 1)),), tuple(events))


def test_announced_events_arrive_at_their_known_step_unannounced_never() -> None:
    storm = Event("storm", 10, announced=True, notice_steps=4, cells=frozenset({Cell(3, 3, 1)}), to_step=15)
    hidden = Event("obstacle", 5, announced=False, cells=frozenset({Cell(2, 2, 1)}))
    goal = Event("goal", 7, drone="d1", goal=Cell(5, 5, 1))
    airspace = Airspace(mission([storm, hidden, goal]))
    assert airspace.events_due(5) == []
    assert airspace.take_changes() == []
    assert airspace.events_due(6) == [storm]
    ((reason, change, _),) = airspace.take_changes()
    assert reason == "storm"
    assert change == ClosureChange(Closure(10, 15, frozenset({Cell(3, 3, 1)}), "storm"))
    assert airspace.events_due(30) == [goal]
    assert [c for _, c, _ in airspace.take_changes()] == [GoalChange("d1", Cell(5, 5, 1))]
    assert airspace.events_due(40) == []


def test_announced_traffic_and_wind_events() -> None:
    traffic = Traffic("AC1", 0xABC, Cell(0, 4, 2), (1, 0, 0), 3, 12)
    field = uniform_field(SIZE, (1, 0, 0))
    events = [Event("traffic", 3, traffic=traffic), Event("wind", 6, wind=WindEpoch(6, field))]
    airspace = Airspace(mission(events))
    airspace.events_due(6)
    changes = [c for _, c, _ in airspace.take_changes()]
    assert changes[0] == TrafficChange(traffic)
    assert isinstance(changes[1], WindChange) and changes[1].epoch.from_step == 6


def test_wind_report_is_learnt_for_its_cell_and_epoch_keeping_later_epochs() -> None:
    calm_then_east = WindSchedule(SIZE, (WindEpoch(0, uniform_field(SIZE, (0, 0, 0))),
                                         WindEpoch(10, uniform_field(SIZE, (1, 0, 0)))))
    airspace = Airspace(mission(wind=calm_then_east))
    assert not airspace.report_wind(Cell(2, 2, 1), 3, (0, 0, 0))  # agrees with the belief: nothing new
    assert airspace.report_wind(Cell(2, 2, 1), 3, (0, 1, 0))
    assert airspace.report_wind(Cell(3, 2, 1), 3, (0, 1, 0))
    assert not airspace.report_wind(Cell(3, 2, 1), 3, (0, 1, 0))  # heard on another pass: known already
    changes = airspace.take_changes()
    assert [reason for reason, _, _ in changes] == ["wind", "wind"]
    learnt, later = changes[0][1], changes[1][1]
    assert learnt.epoch.from_step == 3
    assert tuple(learnt.epoch.field[2, 2, 1]) == (0, 1, 0) and tuple(learnt.epoch.field[3, 2, 1]) == (0, 1, 0)
    assert tuple(learnt.epoch.field[5, 5, 1]) == (0, 0, 0)
    assert later.epoch.from_step == 10  # with_epoch would drop it: it is handed back unchanged
    assert "(2, 2, 1)" in changes[0][2]
    assert airspace.take_changes() == []


def test_obstacle_report_closes_the_cell_once() -> None:
    airspace = Airspace(mission())
    assert airspace.report_obstacle("Obstacle at 4,5,1: holding", 7) == Cell(4, 5, 1)
    assert airspace.report_obstacle("Obstacle at 4,5,1: holding", 8) is None
    assert airspace.report_obstacle("Reached command #3", 8) is None
    ((reason, change, _),) = airspace.take_changes()
    assert reason == "obstacle"
    assert change == ClosureChange(Closure(7, None, frozenset({Cell(4, 5, 1)}), "obstacle"))


def test_obstacle_reports_can_be_taken_mid_step_leaving_the_rest_queued() -> None:
    # The replan worker takes the obstacles reported during a step into its job (a deviating drone holds short
    # of one); traffic and wind wait for the step loop's take_changes.
    airspace = Airspace(mission(), traffic_horizon_steps=10)
    assert airspace.report_obstacle("Obstacle at 4,5,1: holding", 7) == Cell(4, 5, 1)
    assert airspace.report_traffic(0xABC, "AC1", Cell(0, 4, 2), 7, (1, 0, 0)) is not None
    ((reason, change, _),) = airspace.take_obstacles()
    assert reason == "obstacle"
    assert change == ClosureChange(Closure(7, None, frozenset({Cell(4, 5, 1)}), "obstacle"))
    assert airspace.take_obstacles() == []
    assert [reason for reason, _, _ in airspace.take_changes()] == ["traffic"]


def test_adsb_track_is_predicted_from_consecutive_reports_and_reissued_only_when_it_turns() -> None:
    airspace = Airspace(mission(), traffic_horizon_steps=10)
    assert airspace.report_traffic(0x10, "AC1", Cell(0, 4, 2), 5, None) is None  # one report: no velocity yet
    assert airspace.report_traffic(0x10, "AC1", Cell(0, 4, 2), 5, None) is None  # same broadcast, other link
    predicted = airspace.report_traffic(0x10, "AC1", Cell(1, 4, 2), 6, None)
    assert predicted == Traffic("AC1", 0x10, Cell(1, 4, 2), (1, 0, 0), 6, 16)
    assert airspace.report_traffic(0x10, "AC1", Cell(2, 4, 2), 7, None) is None  # on its predicted track
    turned = airspace.report_traffic(0x10, "AC1", Cell(3, 5, 2), 8, (1, 1, 0))
    assert turned is not None and turned.velocity == (1, 1, 0) and turned.from_step == 8
    assert [reason for reason, _, _ in airspace.take_changes()] == ["traffic", "traffic"]
    assert airspace.traffic_at(9) == (("AC1", Cell(4, 6, 2)),)


def test_view_shows_closures_traffic_and_wind_lazily() -> None:
    wind = WindSchedule(SIZE, (WindEpoch(0, uniform_field(SIZE, (0, 0, 0))),))
    world_mission = mission(wind=wind)
    airspace = Airspace(world_mission)
    field = np.zeros((*SIZE, 3), dtype=np.int8)
    field[1, 2, 3] = (1, 0, 0)
    airspace.adopt(world_mission.world.with_closure(Closure(2, 6, frozenset({Cell(3, 3, 1)})))
                   .with_wind(WindSchedule(SIZE, (WindEpoch(0, field),))))
    view = airspace.view(4)
    assert view.closed == frozenset({Cell(3, 3, 1)})
    assert dict(view.wind) == {Cell(1, 2, 3): (1, 0, 0)}
    assert len(view.wind) == 1 and Cell(1, 2, 3) in view.wind
    assert airspace.view(6).closed == frozenset()
    assert view.stations == frozenset({Cell(0, 0, 0)})
