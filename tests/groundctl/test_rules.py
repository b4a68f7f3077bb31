"""The flight's safety rules, one table per rule: state in, actions out, with a fake clock and no sockets.

Deviation, closure holds and landings, meeting holds, low fuel, link loss, planner death and a launch that did
not take are each driven through the flight core's event handlers (tests/groundctl/flight_harness.py); the
real-time flights over UDP stay in test_controller_e2e.py, test_safety.py and test_controller_guard.py.
"""

from __future__ import annotations

from concurrent.futures.process import BrokenProcessPool
from types import SimpleNamespace

import pytest

from groundctl.deviation import GridDeviation, Observation
from groundctl.drone_life import DroneLife, IllegalTransition, Phase
from planner.replan.replanner import ClosureChange
from planner.world.grid import Closure
from planner.world.route import RouteStep
from planner.world.types import Cell
from tests.groundctl.flight_harness import flight, seen, straight, world

EAST = [(x, 0, 1) for x in range(12)]
"""A route flying east along y = 0, one cell a step from step 0."""

# --- deviation ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("step", "cell", "fuel", "landing", "seq", "expected"), [
    (3, (3, 0, 1), None, False, None, None),  # on its route
    (3, (3, 1, 1), None, False, None, "position"),  # off it
    (3, None, 37.0, False, None, None),  # the planned fuel
    (3, None, 36.8, False, None, None),  # within the tolerance
    (3, None, 36.7, False, None, "fuel"),  # beyond it
    (-1, (5, 5, 1), None, False, None, None),  # before its route starts
    (11, (11, 0, 0), None, False, None, None),  # landing over its landing spot
    (11, (9, 0, 1), None, False, None, "position"),  # late: not there when the plan lands it
    (9, (8, 1, 1), None, True, None, None),  # the vehicle says it is landing
    (9, (11, 0, 1), None, False, 13, None),  # at the LAND item (13), over its spot early
])
def test_grid_deviation(step, cell, fuel, landing, seq, expected) -> None:
    route = straight(0, EAST)
    deviation = GridDeviation().judge("a", route, Observation(step, Cell(*cell) if cell else None, fuel,
                                                               landing, seq))
    assert (deviation.kind if deviation else None) == expected


def test_a_deviation_is_logged_and_replanned_from_where_it_is_seen() -> None:
    f = flight({"a": straight(0, EAST)})
    f.clock.at = 3
    f.core.watch._check(f.drone("a"), 3, Cell(3, 1, 1), None)
    f.run(f.state.take())
    assert f.kinds("a") == ["deviation"]
    assert f.replan_asked("a") is not None and f.replan_asked("a").cell == Cell(3, 1, 1)


def test_no_deviation_is_judged_while_paused_or_for_a_deviation_pending() -> None:
    f = flight({"a": straight(0, EAST)})
    f.state.paused = True
    f.core.watch._check(f.drone("a"), 3, Cell(3, 1, 1), None)
    f.run(f.state.take())
    assert f.kinds() == [] and f.replan_asked("a") is None


# --- closures: hold before, land inside -------------------------------------------------------------------

STORM_AT_6 = Closure(5, 50, frozenset({Cell(6, 0, 1)}))
"""Closes the route's cell of step 6 from step 5: the hold cell is (5, 0, 1) at step 5."""


@pytest.mark.parametrize(("step", "effects", "replan", "said"), [
    (2, [], True, "no avoiding route: replan asked"),  # early: a replan can still land in time
    (4, [], True, "no avoiding route: replan asked"),  # 4 + need (0.35) <= hold step 5: still waits
    (5, ["hold a"], False, "holding (LOITER) before it"),  # the last moment
])
def test_closure_ahead(step, effects, replan, said) -> None:
    f = flight({"a": straight(0, EAST)}, world(closures=(STORM_AT_6,)))
    seen(f, "a", step, EAST[step])
    f.step(step)
    assert f.effects == effects
    assert (f.replan_asked("a") is not None) == replan
    assert any(said in e.message for e in f.events if e.kind == "safety")


def test_no_closure_no_safety_action() -> None:
    f = flight({"a": straight(0, EAST)})
    for step in range(6):
        seen(f, "a", step, EAST[step])
        f.step(step)
    assert f.effects == [] and "safety" not in f.kinds()


def test_inside_an_area_about_to_close_it_lands() -> None:
    row = Closure(3, 50, frozenset(Cell(*c) for c in EAST))  # its whole route closes at step 3: no hold cell
    f = flight({"a": straight(0, EAST)}, world(closures=(row,)))
    seen(f, "a", 1, EAST[1])
    f.step(1)
    assert f.effects == ["land a"]
    assert f.drone("a").life.phase is Phase.LANDING


def test_a_held_drone_resumes_once_its_route_from_the_hold_is_on_board() -> None:
    f = flight({"a": straight(0, EAST)}, world(closures=(STORM_AT_6,)))
    drone = f.drone("a")
    drone.life.to(Phase.HOLDING)
    drone.hold_cell, drone.hold_since = Cell(5, 0, 1), 5
    drone.hold_plan = drone.flying
    f.step(6)
    assert f.effects == ["resume a"]


@pytest.mark.parametrize(("seen_at", "now", "holds_at"), [
    ((5, (5, 0, 1)), 5, (5, 0, 1)),  # seen at this step: there
    ((4, (4, 0, 1)), 5, (5, 0, 1)),  # on its route a step ago: where its route has it now
    ((4, (4, 1, 1)), 5, (4, 1, 1)),  # off its route a step ago (its autopilot held short): where it was seen
])
def test_a_confirmed_hold_is_replanned_from_where_it_holds(seen_at, now, holds_at) -> None:
    f = flight({"a": straight(0, EAST)}, world(closures=(STORM_AT_6,)))
    seen(f, "a", seen_at[0], seen_at[1], 35.0)
    f.clock.at = now
    f.run(f.core.hold_confirmed("a", None, None, 120.0))
    drone = f.drone("a")
    assert drone.life.phase is Phase.HOLDING and drone.hold_cell == Cell(*holds_at)
    assert f.replan_asked("a") == RouteStep(now, Cell(*holds_at), 35.0)
    assert f.state.command_latency_ms[-1] == 120.0  # it counts in the next hold's timing


def test_a_hold_seen_elsewhere_is_replanned_from_there() -> None:
    f = flight({"a": straight(0, EAST)}, world(closures=(STORM_AT_6,)))
    f.run(f.core.hold_confirmed("a", None, None, 100.0))  # assumed at its start cell
    f.drone("a").deviation = None  # that replan went out
    f.core.guard.held_seen(f.drone("a"), 1, Cell(1, 0, 1))
    f.run(f.state.take())
    assert f.drone("a").hold_cell == Cell(1, 0, 1) and f.replan_asked("a").cell == Cell(1, 0, 1)


def test_a_hold_confirmed_after_a_landing_was_ordered_leaves_it_landing() -> None:
    f = flight({"a": straight(0, EAST)})
    f.run(f.core.land("a"))
    f.run(f.core.hold_confirmed("a", None, None, 100.0))
    assert f.drone("a").life.phase is Phase.LANDING and f.replan_asked("a") is None


@pytest.mark.parametrize(("hold_until", "now", "resume", "replan"), [
    (8, 6, True, False),  # the route from the hold is on board in time: AUTO again
    (None, 9, True, False),  # the avoiding route it was held for: flown late on purpose
    (8, 9, False, True),  # it should have left the hold already: it holds on and is replanned
])
def test_a_route_from_the_hold_on_board(hold_until, now, resume, replan) -> None:
    f = flight({"a": straight(0, EAST)}, world(closures=(STORM_AT_6,)))
    drone = f.drone("a")
    f.clock.at = now
    drone.life.to(Phase.HOLDING)
    drone.hold_cell, drone.hold_since = Cell(5, 0, 1), 5
    from_hold = straight(0, EAST[:6] + [(5, 0, 1), (5, 1, 1), (6, 1, 1)])
    drone.hold_plan, drone.hold_until = from_hold, hold_until
    drone.uploading, drone.upload_serial = True, 1
    f.run(f.core.upload_confirmed("a", from_hold, 1, False, 12, 300.0))
    assert (f.effects == ["resume a"]) == resume
    assert drone.uploading == resume  # until its AUTO is answered the route counts as on its way
    assert drone.flying is from_hold and f.state.upload_latency_ms[-1] == 300.0
    assert (f.replan_asked("a") is not None) == replan


def test_a_new_route_on_board_ends_the_deviation() -> None:
    f = flight({"a": straight(0, EAST)})
    drone = f.drone("a")
    drone.replan_from(RouteStep(3, Cell(3, 1, 1), 37.0))
    new = straight(0, EAST[:3] + [(3, 1, 1), (4, 0, 1)])
    f.run(f.core.upload_confirmed("a", new, 0, False, 8, 200.0))
    assert f.effects == [] and not drone.uploading
    assert drone.deviation is None and drone.flying is new and f.kinds("a") == ["upload"]


def test_a_newer_plan_waits_for_the_upload_in_flight_and_a_deviation_replaces_it() -> None:
    f = flight({"a": straight(0, EAST)})
    drone = f.drone("a")
    first, second, third = (straight(0, EAST[:n]) for n in (9, 10, 11))
    f.state.start_upload(drone, first)
    f.state.start_upload(drone, second)  # queued behind the one in flight, not cancelling it
    f.run(f.state.take())
    assert f.effects == ["upload a"] and drone.queued is second and drone.route is second
    f.run(f.core.upload_confirmed("a", first, 1, False, 10, 500.0))
    assert f.effects == ["upload a", "upload a"] and drone.queued is None and drone.uploading  # the queued one
    f.state.start_upload(drone, third, fresh=True)  # after a deviation: the one in flight starts wrong
    actions = f.state.take()
    assert [(a.serial, a.replace) for a in actions] == [(3, True)]
    f.run(f.core.upload_failed("a", second, 2, False, "timed out"))  # the replaced one's outcome: stale
    assert drone.uploading and drone.unsent is second


# --- meetings sooner than an upload ------------------------------------------------------------------------

B_ACROSS = straight(1, [(3, 3, 1), (3, 2, 1), (3, 1, 1), (3, 0, 1), (4, 1, 1), (5, 2, 1)])
"""Crosses a's row at (3, 0, 1) at step 4, a step after a's plan has passed it."""


@pytest.mark.parametrize(("step", "late", "effects"), [
    (2, True, ["hold a"]),  # a seen a step late: predicted into (3, 0, 1) at step 4 with b; a is held
    (1, True, []),  # the meeting is still beyond the last moment: b may yet be replanned
    (2, False, []),  # a on its route: no meeting
])
def test_meeting(step, late, effects) -> None:
    f = flight({"a": straight(0, EAST), "b": B_ACROSS})
    seen(f, "a", step, EAST[step - 1] if late else EAST[step], 40.0 - step)
    f.step(step)
    assert f.effects == effects
    if effects:
        assert any("predicted to meet b" in e.message for e in f.events)


def test_a_meeting_with_a_drone_whose_flight_starts_later_holds_the_other() -> None:
    """b's predicted flight starts at step 5 (a delayed launch), after any stop it could make: a is held."""
    f = flight({"b": straight(5, [(5, 0, 1), (6, 0, 1), (7, 0, 1)]), "a": straight(0, EAST)})
    for step in range(4):
        seen(f, "a", step, EAST[step], 40.0 - step)
        f.step(step)
    assert f.effects == ["hold a"]
    assert any("predicted to meet b at (5, 0, 1) at step 5" in e.message for e in f.events)


# --- low fuel ----------------------------------------------------------------------------------------------

PAD = Cell(11, 5, 1)
"""Nine cells from (2, 0, 1): the pad reserve there is 2.0 + 1.5 * 9 = 15.5."""


@pytest.mark.parametrize(("fuel", "planner_state", "effects"), [
    (10.0, "restarting", ["rescue a"]),  # below the pad reserve, the replanner down: the rescue planner
    (20.0, "restarting", []),  # enough for the pad: it waits for its replan
    (10.0, "ok", []),  # the replanner answers soon: no second search
    (1.5, "restarting", ["land a"]),  # below the landing reserve: it lands where it is
])
def test_low_fuel(fuel, planner_state, effects) -> None:
    f = flight({"a": straight(0, EAST)}, world(stations=frozenset({PAD})))
    f.state.planner_state = planner_state
    seen(f, "a", 2, (2, 1, 1), fuel)
    f.drone("a").replan_from(RouteStep(2, Cell(2, 1, 1), fuel))  # off its plan, no route yet
    f.step(2)
    assert f.effects == effects


@pytest.mark.parametrize(("found", "effects", "said"), [
    (None, ["land a"], "safety"),  # the pad search failed (timeout, dead process): it lands where it is
    ("pad", ["upload a"], "parked"),  # a pad in reach: its route there is uploaded, it is pinned to it
])
def test_the_rescue_search_result(found, effects, said) -> None:
    f = flight({"a": straight(0, EAST)}, world(stations=frozenset({PAD})))
    drone = f.drone("a")
    drone.life.to(Phase.HOLDING)
    drone.hold_cell = Cell(2, 1, 1)
    prefix = [RouteStep(2, Cell(2, 1, 1), 10.0), RouteStep(3, Cell(2, 1, 1), 9.0, (0, 0, 0))]
    to_pad = straight(3, [(2, 1, 1), (3, 2, 1), (4, 3, 1)], 9.0)
    result = None if found is None else SimpleNamespace(
        plan=SimpleNamespace(routes={"a": to_pad}, parked={"a": to_pad.end.cell}), failed=set())
    f.core.low_fuel.take_rescue(drone, result, prefix, 800.0)
    f.run(f.state.take())
    assert f.effects == effects and said in f.kinds("a")
    assert ("a" in f.state.rescued) == (found is not None)


# --- link loss ---------------------------------------------------------------------------------------------


def test_link_loss_and_rejoin() -> None:
    f = flight({"a": straight(0, EAST)})
    f.drone("a").link.is_up = False
    f.step(2)
    assert f.kinds("a") == ["link-lost"]
    assert f.state.pinned_drones() == frozenset({"a"})  # its uploaded route stays reserved as it is
    f.drone("a").link.is_up = True
    f.step(3)
    assert f.kinds("a") == ["link-lost", "link-restored"] and f.state.pinned_drones() == frozenset()


@pytest.mark.parametrize(("step", "lost"), [(18, True), (17, False)])
def test_a_silent_drone_is_given_up_past_its_planned_landing(step, lost) -> None:
    f = flight({"a": straight(0, EAST)})  # lands at step 11; given up more than 6 steps later
    f.drone("a").link.is_up = False
    f.run(f.core.give_up_silent(step))
    assert (f.drone("a").life.phase is Phase.LOST) == lost


# --- planner death -----------------------------------------------------------------------------------------


def test_a_dead_planner_is_restarted_and_its_job_kept() -> None:
    f = flight({"a": straight(0, EAST)})
    batch = [("closure", ClosureChange(STORM_AT_6), "storm")]
    f.core.replanning.failed(batch, BrokenProcessPool("killed"))
    f.run(f.state.take())
    assert f.state.planner_state == "restarting"
    assert f.kinds() == ["planner", "error"] and f.state.changes == batch  # tried again from the last plan
    assert f.effects == ["wake in 1 s"]  # a step later


def test_a_planner_that_keeps_dying_is_down_and_the_changes_are_dropped() -> None:
    f = flight({"a": straight(0, EAST)})
    for _ in range(4):
        f.core.replanning.failed([], BrokenProcessPool("killed"))
    f.run(f.state.take())
    assert f.state.planner_state == "down"
    assert "changes dropped" in f.events[-1].message
    assert f.effects[-1] == "wake in 2 s"  # drones still waiting for a route ask again later


# --- a launch that did not take -------------------------------------------------------------------------------

ON_GROUND = 1  # MAV_LANDED_STATE_ON_GROUND


@pytest.mark.parametrize(("after_auto", "armed", "airborne", "landed_state", "rearms", "effects", "phase"), [
    (2, False, False, ON_GROUND, 0, ["re-arm a"], Phase.FLYING),  # disarmed on the ground after its AUTO
    (2, False, False, None, 0, ["re-arm a"], Phase.FLYING),  # no EXTENDED_SYS_STATE yet: the heartbeat says it
    (1, False, False, ON_GROUND, 0, [], Phase.FLYING),  # one heartbeat may have been sent before the arm
    (2, True, False, ON_GROUND, 0, [], Phase.FLYING),  # armed: it is taking off
    (2, False, True, ON_GROUND, 0, [], Phase.LANDED),  # it has flown: a landing, not a launch to retry
    (2, False, False, 2, 0, [], Phase.FLYING),  # in the air
    (2, False, False, ON_GROUND, 3, [], Phase.FAILED),  # re-armed three times already: not launched
])
def test_a_launch_that_did_not_take_is_armed_again(after_auto, armed, airborne, landed_state, rearms, effects,
                                                    phase) -> None:
    f = flight({"a": straight(0, EAST)})
    drone = f.drone("a")
    drone.was_airborne = airborne
    drone.telemetry.heartbeats = 5
    drone.life = DroneLife(Phase.TAKEOFF)
    f.run(f.core.mode_command_measured(80.0))
    f.run(f.core.auto_confirmed("a"))
    assert drone.life.phase is Phase.FLYING and f.state.command_latency_ms[-1] == 80.0
    drone.rearms = rearms
    drone.telemetry.heartbeats += after_auto
    drone.telemetry.armed, drone.telemetry.landed_state = armed, landed_state
    f.step(1)
    assert f.effects == effects and drone.life.phase is phase


def test_a_re_arm_is_sent_once_and_judged_again_from_its_answer() -> None:
    f = flight({"a": straight(0, EAST)})
    drone = f.drone("a")
    drone.was_airborne, drone.auto_heartbeats = False, 5
    drone.telemetry.heartbeats = 7
    f.step(1)
    f.step(2)  # on its way: not sent twice
    assert f.effects == ["re-arm a"] and drone.rearms == 1
    f.run(f.core.rearm_done("a", None))
    drone.telemetry.heartbeats += 1
    f.step(3)  # one heartbeat since the answer: not yet
    assert f.effects == ["re-arm a"]
    drone.telemetry.heartbeats += 1
    f.step(4)
    assert f.effects == ["re-arm a", "re-arm a"] and drone.rearms == 2


def test_a_drone_launched_elsewhere_is_not_re_armed() -> None:
    """No AUTO answered through the core (a real vehicle's own launch): the rule does not judge it."""
    f = flight({"a": straight(0, EAST)})
    drone = f.drone("a")
    drone.was_airborne = False
    drone.telemetry.heartbeats = 9
    f.step(1)
    assert f.effects == []


# --- the drone's life ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(("path", "legal"), [
    ([Phase.READY, Phase.UPLOADING, Phase.TAKEOFF, Phase.FLYING, Phase.HOLDING, Phase.FLYING, Phase.ARRIVED], True),
    ([Phase.READY, Phase.NOT_LAUNCHED], True),
    ([Phase.READY, Phase.FLYING], False),  # never launched
    ([Phase.READY, Phase.UPLOADING, Phase.TAKEOFF, Phase.FLYING, Phase.LANDED, Phase.FLYING], False),  # final
    ([Phase.READY, Phase.UPLOADING, Phase.TAKEOFF, Phase.LANDING, Phase.HOLDING], False),
])
def test_drone_life_transitions(path, legal) -> None:
    life = DroneLife()
    if legal:
        for phase in path:
            life.to(phase)
        assert life.phase is path[-1]
    else:
        with pytest.raises(IllegalTransition):
            for phase in path:
                life.to(phase)


def test_the_documented_table_is_the_code_s() -> None:
    from pathlib import Path

    from groundctl.drone_life import TRANSITIONS

    doc = (Path(__file__).resolve().parents[2] / "docs" / "architecture.md").read_text()
    rows = {}
    for line in doc.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if line.startswith("| ") and len(cells) == 2 and cells[0] in {p.value for p in Phase}:
            rows[Phase(cells[0])] = {Phase(v.strip()) for v in cells[1].split(",")}
    assert rows == {phase: set(to) for phase, to in TRANSITIONS.items() if to}
