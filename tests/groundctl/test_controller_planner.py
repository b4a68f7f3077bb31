"""The planner process dying (before and during a flight) and drones whose link is down being left alone."""

from __future__ import annotations

import asyncio
import json
import os
import signal
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pytest
from click.testing import CliRunner

import groundctl.controller as controller_module
from groundctl import planner_process as replanning
from groundctl.cli import groundctl
from groundctl.planner_process import PlannerFailed, ReplannerProcess
from planner.fleet.coordination import DroneTask, plan_fleet
from planner.missionfile.loader import load_mission
from planner.replan.replanner import ClosureChange
from planner.world.grid import Closure
from planner.world.route import RouteStep
from planner.world.types import Cell

ROOT = Path(__file__).resolve().parents[2]
WALL_MISSION = ROOT / "tests" / "data" / "missions" / "storm_wall.yaml"
TINY_MISSION = ROOT / "tests" / "data" / "missions" / "tiny.yaml"


def tasks_of(mission) -> list[DroneTask]:
    return [DroneTask(d.id, d.start, d.goal, d.start_step) for d in mission.drones]


class KilledWhilePlanning(ReplannerProcess):
    """Its process is killed (SIGKILL) as soon as it exists, while the initial plan waits for it."""

    async def plan(self, tasks):  # type: ignore[no-untyped-def]
        job = asyncio.ensure_future(super().plan(tasks))
        while self.pid is None and not job.done():
            await asyncio.sleep(0.002)
        if self.pid is not None:
            os.kill(self.pid, signal.SIGKILL)
        return await job


@pytest.mark.timeout(60)
def test_a_dead_planner_during_the_initial_plan_is_a_one_line_error(tmp_path: Path) -> None:
    mission = load_mission(WALL_MISSION)

    async def plan() -> None:
        process = KilledWhilePlanning(mission.world, horizon=60, objective="fuel")
        await process.plan(tasks_of(mission))

    with pytest.raises(PlannerFailed, match="planner process died during the initial plan"):
        asyncio.run(plan())


@pytest.mark.sitl
@pytest.mark.timeout(90)
def test_groundctl_fly_stops_cleanly_when_the_planner_dies_before_launch(tmp_path: Path,
                                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(controller_module, "ReplannerProcess", KilledWhilePlanning)
    out = tmp_path / "out"
    result = CliRunner().invoke(groundctl, ["fly", str(WALL_MISSION), "--headless", "--out", str(out),
                                            "--timeout-s", "60"])
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    errors = [line for line in result.output.splitlines() if "flight aborted" in line]
    assert errors and "the planner process died during the initial plan" in errors[0], result.output
    assert "] upload" not in result.output and "] launch" not in result.output  # nothing sent to a vehicle
    referee = json.loads((out / "referee.json").read_text())  # the emulator was stopped: its final summary
    assert referee["final"] is True
    assert {v["state"] for v in referee["vehicles"].values()} == {"ground"}


class SlowToStart(ReplannerProcess):
    """A planner process that takes a second to come up (a loaded machine, a first compile) and plans in 40 ms."""

    async def plan(self, tasks):  # type: ignore[no-untyped-def]
        await asyncio.sleep(1.0)
        plan = await super().plan(tasks)
        plan.elapsed_ms = 40.0
        return plan


@pytest.mark.sitl
@pytest.mark.timeout(90)
def test_the_planning_time_reported_is_the_plans_not_the_planner_process_start(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(controller_module, "ReplannerProcess", SlowToStart)
    out = tmp_path / "out"
    result = CliRunner().invoke(groundctl, ["fly", str(TINY_MISSION), "--headless", "--rate", "20", "--out",
                                            str(out), "--timeout-s", "60"])
    assert result.exit_code == 0, result.output
    assert "fleet planned in 40 ms" in result.output
    table = json.loads((out / "report.json").read_text())["table1"]
    assert table["average_path_planning_time_s"] == pytest.approx(0.040 / 2)


def test_a_killed_planner_process_is_restarted_from_the_last_plan() -> None:
    mission = load_mission(WALL_MISSION)
    storm = mission.events[0]

    async def fly() -> tuple[object, object]:
        process = ReplannerProcess(mission.world, horizon=60, objective="fuel")
        try:
            await process.plan(tasks_of(mission))
            assert process.pid is not None
            os.kill(process.pid, signal.SIGKILL)
            change = ClosureChange(Closure(storm.step, storm.to_step, storm.cells, "storm"))
            with pytest.raises(BrokenProcessPool):
                await process.apply([change], 1, 2)
            result = await process.apply([change], 1, 2)  # a new process, rebuilt from the last plan
            return result, process.pid
        finally:
            process.close()

    result, pid = asyncio.run(fly())
    assert pid is not None
    assert set(result.replanned) == {"a", "b"}  # type: ignore[attr-defined]
    assert all(route.end.cell == mission.drones[i].goal  # type: ignore[attr-defined]
               for i, route in enumerate(result.plan.routes[d] for d in ("a", "b")))  # type: ignore[attr-defined]


def test_a_pinned_drone_keeps_its_route_and_the_others_avoid_it() -> None:
    mission = load_mission(WALL_MISSION)
    storm = mission.events[0]
    plan = plan_fleet(mission.world, tasks_of(mission), horizon=60)
    replanning._make_child_replanner(mission.world, plan, 60, "fuel")
    try:
        before = plan.routes["b"]
        change = ClosureChange(Closure(storm.step, storm.to_step, storm.cells, "storm"))
        result = replanning._child_apply([change], 1, 2, frozenset({"b"}))
        assert "b" not in result.replanned and "a" in result.replanned  # both routes cross the storm
        assert result.plan.routes["b"] is before
        assert replanning._child_replanner.plan.routes["b"] is before  # the replanner keeps it too
        a = result.plan.routes["a"]
        for step in range(a.start.step, a.end.step + 1):  # planned around b's route as it is
            assert a.cell_at(step) is None or a.cell_at(step) != before.cell_at(step)
        # Pinned only for that call: with the link back, the next change reaches it again.
        again = replanning._child_apply([change], 2, 2)
        assert "b" in again.replanned
    finally:
        replanning._child_replanner = None


def test_the_low_fuel_rule_asks_the_replanner_for_the_nearest_pad() -> None:
    from groundctl.low_fuel import pad_reserve
    from groundctl.rescue_planner import park_search
    from planner.replan.replanner import StateChange

    mission = load_mission(WALL_MISSION)
    world = mission.world
    plan = plan_fleet(world, tasks_of(mission), horizon=60)
    # a at (10, 8, 1) with 2.5 units: its goal (12, 2, 1) and the station (3, 9, 1) are out of reach, the
    # safe zone (10, 9, 1) is next door.
    cell = (10, 8, 1)
    assert pad_reserve(world, cell) == pytest.approx(2.0 + 1.5)
    assert pad_reserve(world, (12, 2, 1)) > pad_reserve(world, cell)  # farther from a pad: asks earlier
    result = park_search(world, plan, [StateChange("a", cell, 2.5, 4)], 2, 60, "fuel")
    route = result.plan.routes["a"]
    assert result.parked.get("a") == (10, 9, 1) and route.end.cell == (10, 9, 1)
    assert route.start.step == 4 and route.start.cell == cell
    b = result.plan.routes["b"]  # the others' routes are reserved: no collision with them
    assert all(route.cell_at(s) != b.cell_at(s) for s in range(route.start.step, route.end.step + 1))


def test_a_silent_drone_is_pinned_and_rejoins_when_its_link_is_back() -> None:
    from groundctl.drone_life import Phase
    from planner.replan.replanner import GoalChange
    from tests.groundctl.flight_harness import flight, straight

    f = flight({name: straight(0, [(x, y, 1) for x in range(6)]) for y, name in enumerate("abc")})
    a, b, c = f.drone("a"), f.drone("b"), f.drone("c")
    b.link.is_up = c.link.is_up = False  # type: ignore[misc]
    c.life.to(Phase.LANDED)
    f.state.deferred = [("goal", GoalChange("b", (1, 1, 1)), "operator")]
    assert f.state.pinned_drones() == frozenset({"b"})
    b.link.is_up = True  # type: ignore[misc]
    b.unsent = b.route
    b.deviation, b.deviation_sent = RouteStep(2, Cell(2, 2, 1), 30.0), True  # seen off its route
    f.core.replanning.rejoin(b)
    f.run(f.state.take())
    assert f.state.changes == [("goal", GoalChange("b", (1, 1, 1)), "operator")] and f.state.deferred == []
    assert f.effects == ["upload b"] and a.queued is None
    assert b.deviation_sent is False  # judged again from where it is now
    assert f.state.pinned_drones() == frozenset()
