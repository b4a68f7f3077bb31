"""The flight's safety rules, one table per rule: state in, actions out, with a fake clock and no sockets.

Deviation, closure holds and landings, meeting holds, low fuel, link loss, planner death and a launch that did
not take are each driven through the flight core's event handlers (tests/groundctl/flight_harness.py); the
real-time flights over UDP stay in test_controller_e2e.py, test_safety.py and test_controller_guard.py.
"""

from __future__ import annotations

from concurrent.futures.process import BrokenProcessPool
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from groundctl.deviation import GridDeviation, Observation
from groundctl.drone_life import DroneLife, IllegalTransition, Phase
from groundctl.tracking import wind_from_deviation
from planner.replan.replanner import ClosureChange
from planner.world.grid import Closure, World
from planner.world.route import Route, RouteStep
from planner.world.types import Cell
from planner.world.wind import WindEpoch, WindSchedule
from tests.groundctl.flight_harness import SIZE, flight, seen, straight, world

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


TFC01 = 0x4B1801
"""The ICAO address of the traffic tests' aircraft (dynamic.yaml's TFC01)."""

B_THROUGH_THE_HOLD = [(3, 4, 1), (3, 3, 1), (3, 2, 1), (3, 1, 1), (2, 1, 1), (1, 1, 1)]
"""From step 1: through (3, 1, 1) at step 4, the cell c stops in when it is held at step 3."""


@pytest.mark.parametrize(("seen_at", "other", "effects"), [
    # At step 5 the aircraft is at (5, 1, 1) and c, flying its route from (3, 1, 1), at (5, 0, 1): never in
    # the aircraft's cell, but in its buffer at steps 5 and 6. The wind that put c at (3, 1, 1) pushes it
    # north once more, or holds it back a step, and it is in the aircraft's cell (dynamic.yaml: c's crash).
    (1, None, ["hold c"]),
    (1, B_THROUGH_THE_HOLD, ["land c"]),  # b flies through where c would hold: no clear hold, it lands
    (3, None, []),  # seen two steps later, the aircraft passes two cells behind c: nothing to do
])
def test_a_flight_into_an_aircraft_buffer_sooner_than_an_upload_is_held_or_landed(seen_at, other,
                                                                                   effects) -> None:
    routes = {"c": straight(0, EAST)}
    if other is not None:
        routes["b"] = straight(1, other)
    f = flight(routes)
    f.state.upload_latency_ms = [2000.0]  # 20% loss: no route replanned now is flown before step 6
    f.state.airspace.report_traffic(TFC01, "TFC01", Cell(5, 5, 1), seen_at, (0, -1, 0))  # south along x = 5
    seen(f, "c", 3, (3, 1, 1), 36.0)  # pushed north by a wind nobody reported
    if other is not None:
        seen(f, "b", 3, other[2], 38.0)
    f.step(3)
    assert f.effects == effects
    if effects:
        assert any("predicted to meet TFC01" in e.message for e in f.events if e.kind == "safety")


def test_a_kept_prefix_the_replan_cannot_change_is_acted_on_when_its_result_comes() -> None:
    """c, held back a step by a headwind at step 3, is replanned from its state 3 steps ahead; the flight until
    then is kept and enters the buffer of TFC01 (flying east a row north, two cells behind c's route) at step 4:
    the replanner's "cannot be replanned away". Its result is applied mid-step: c is held at once."""
    f = flight({"c": straight(0, EAST)})
    f.state.upload_latency_ms = [2000.0]
    f.state.airspace.report_traffic(TFC01, "TFC01", Cell(1, 1, 1), 3, (1, 0, 0))  # (s - 2, 1, 1) at step s
    seen(f, "c", 2, (2, 0, 1), 38.0)
    f.step(3)  # on its route c stays two cells ahead of the aircraft: nothing to do
    assert f.effects == []
    seen(f, "c", 3, (2, 0, 1), 37.0)
    f.core.watch._check(f.drone("c"), 3, Cell(2, 0, 1), None)
    job, actions = f.core.replan_job()
    f.run(actions)
    assert [(s.step, tuple(s.cell)) for s in f.drone("c").prefix or ()][:2] == [(3, (2, 0, 1)), (4, (3, 0, 1))]
    new = straight(6, [(5, 0, 1), (6, 0, 1), (7, 0, 1)], 34.0)
    result = SimpleNamespace(plan=SimpleNamespace(routes={"c": new}, goals={}, parked={}),
                             world=f.state.airspace.world, replanned={"c": "deviation"}, parked={}, failed={},
                             notes=("c: its flight until step 6 enters traffic's buffer at (3, 0, 1) at step 4",))
    f.run(f.core.replan_succeeded(job, result, 50.0))
    assert f.effects == ["upload c", "hold c"]
    assert any("predicted to meet TFC01 at (3, 0, 1) at step 4" in e.message for e in f.events)


def test_a_kept_prefix_is_judged_while_its_replan_runs() -> None:
    """The replan of c's deviation predicts its kept flight with a wind learnt meanwhile (north at (4, 0, 1), not
    applied to the believed world until the result): into (4, 1, 1) at step 5, beside TFC01 flying west along
    y = 2. The guard's own prediction (calm) keeps c two cells away; the kept prefix, a fact, holds it."""
    f = flight({"c": straight(0, EAST)})
    f.state.upload_latency_ms = [2000.0]
    f.state.airspace.report_traffic(TFC01, "TFC01", Cell(6, 2, 1), 3, (-1, 0, 0))  # (4, 2, 1) at step 5
    f.state.airspace.report_wind(Cell(4, 0, 1), 3, (0, 1, 0))
    seen(f, "c", 2, (2, 0, 1), 38.0)
    f.step(3)
    seen(f, "c", 3, (2, 0, 1), 37.0)
    f.core.watch._check(f.drone("c"), 3, Cell(2, 0, 1), None)  # a step behind its route
    _, actions = f.core.replan_job()
    f.run(actions)
    assert f.effects == []
    f.step(4)  # the job is still running
    assert f.effects == ["hold c"]
    assert any("predicted to meet TFC01 at (4, 1, 1) at step 5" in e.message for e in f.events)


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


# --- a deviation's wind, and the deviation livelock --------------------------------------------------------

def believed_world(winds: dict[tuple[int, int, int], tuple[int, int, int]]) -> World:
    field = np.zeros((*SIZE, 3), dtype=np.int8)
    for cell, wind in winds.items():
        field[cell] = wind
    return world().with_wind(WindSchedule(SIZE, (WindEpoch(0, field),)))


@pytest.mark.parametrize(("winds", "before", "target", "observed", "learnt"), [
    ({}, (3, 0, 1), (4, 0, 1), (5, 0, 1), ((4, 0, 1), (1, 0, 0))),  # a tailwind carried it on
    ({}, (4, 0, 1), (4, 1, 1), (4, 2, 1), ((4, 1, 1), (0, 1, 0))),  # blown north out of the cell it entered
    # The diagonal lands there in the belief: the autopilot may have taken it because (4, 0, 1) is not calm,
    # but what its wind is, is not known.
    ({}, (3, 0, 1), (4, 0, 1), (4, 1, 1), None),
    # (1, 1, 1) at (4, 0, 1) would explain it, but an autopilot measuring that wind would not go east there (a
    # move landing nearer the waypoint exists): not believed.
    ({}, (3, 0, 1), (4, 0, 1), (5, 1, 2), None),
    ({}, (3, 0, 1), (4, 0, 1), (4, 0, 1), None),  # where the model has it: nothing new
    ({}, (3, 0, 1), (4, 0, 1), (6, 0, 1), None),  # two cells on: no wind does that
    ({}, (3, 0, 1), (4, 0, 1), (3, 0, 1), None),  # a stall (it held): no move to blame
    ({}, (3, 0, 1), (3, 0, 1), (4, 0, 1), None),  # holding at its waypoint: no move to blame
    # East is the model's move (least burn), but the diagonal through (4, 1, 1) lands there too: an autopilot
    # measuring north at (4, 0, 1) would have taken the diagonal, so that wind alone does not explain it.
    ({(4, 1, 1): (0, -1, 0)}, (3, 0, 1), (4, 0, 1), (4, 1, 1), None),
    ({(4, 0, 1): (1, 0, 0)}, (3, 0, 1), (4, 0, 1), (5, 0, 1), None),  # its wind is believed already
])
def test_the_wind_a_deviation_reveals(winds, before, target, observed, learnt) -> None:
    got = wind_from_deviation(believed_world(winds), Cell(*before), 3, Cell(*target), False, Cell(*observed))
    assert got == (None if learnt is None else (Cell(*learnt[0]), learnt[1]))


@pytest.mark.parametrize(("route_action", "before", "observed", "learnt"), [
    ((1, 0, 0), (3, 0, 1), (5, 0, 1), {(4, 0, 1): (1, 0, 0)}),  # seen on its route a step before
    # The route's action says diagonal (it would blame (4, 1, 1)): the move is the model's.
    ((1, 1, 0), (3, 0, 1), (5, 0, 1), {(4, 0, 1): (1, 0, 0)}),
    ((1, 0, 0), (3, 1, 1), (5, 0, 1), {}),  # off its route a step before: its waypoint then is not known
    ((1, 0, 0), None, (5, 0, 1), {}),  # not seen a step before (a lost report, a stalled link)
])
def test_a_deviation_teaches_the_airspace_the_wind_of_the_cell_it_entered(route_action, before, observed,
                                                                          learnt) -> None:
    route = straight(0, EAST)
    steps = list(route.steps)
    steps[4] = replace(steps[4], action=route_action)
    f = flight({"a": Route(tuple(steps))})
    if before is not None:
        seen(f, "a", 3, before)
    seen(f, "a", 4, observed)
    f.clock.at = 4
    f.core.watch._check(f.drone("a"), 4, Cell(*observed), None)
    f.run(f.state.take())
    changes = [c for kind, c, _ in f.state.airspace.take_changes() if kind == "wind"]
    told = {tuple(c): tuple(map(int, changes[0].epoch.field[c])) for c in map(Cell._make, learnt)} if changes else {}
    assert told == learnt
    assert (changes[0].epoch.from_step if changes else 3) == 3  # the wind of the move from step 3
    assert ("airspace" in f.kinds("a")) == bool(learnt) and f.replan_asked("a") is not None


@pytest.mark.parametrize(("deviation_steps", "effects", "held_at"), [
    ([4, 5, 6], ["hold a"], 6),  # three in a row, each inside the prefix the last replan kept
    ([4, 5], [], None),  # two: replanned as usual
    ([4, 5, 20], [], None),  # the third after the kept prefix ended: a new deviation, counted from 1
    ([4, 20, 21, 22], ["hold a"], 22),
])
def test_deviations_in_a_row_inside_the_kept_prefix_hold_it(deviation_steps, effects, held_at) -> None:
    f = flight({"a": straight(0, EAST * 3)})
    drone = f.drone("a")
    for step in deviation_steps:
        drone.deviation = None  # the last replan's route is on board
        f.clock.at = step
        seen(f, "a", step, (step % 12, 1, 1))
        f.core.watch._check(drone, step, Cell(step % 12, 1, 1), None)
        f.run(f.state.take())
        f.core.replanning.deviation_change(drone, step)  # the replan job: it keeps a prefix of `lead` steps
    assert f.effects == effects
    held = [e for e in f.events if e.kind == "safety" and "deviations in a row" in e.message]
    assert len(held) == len(effects)
    if held_at is not None:
        # The deviation waits for the hold: the replan starts from where it holds once LOITER is confirmed.
        assert f.replan_asked("a") is None and drone.guard_busy
        f.core.hold_confirmed("a", None, None, 100.0)
        f.run(f.state.take())
        asked = f.replan_asked("a")
        assert drone.state == "holding" and asked is not None and asked.cell == Cell(held_at % 12, 1, 1)


def test_a_livelock_hold_that_is_not_confirmed_asks_the_replan_from_where_it_flies() -> None:
    f = flight({"a": straight(0, EAST * 3)})
    drone = f.drone("a")
    for step in (4, 5, 6):
        drone.deviation = None
        f.clock.at = step
        seen(f, "a", step, (step, 1, 1))
        f.core.watch._check(drone, step, Cell(step, 1, 1), None)
        f.run(f.state.take())
        f.core.replanning.deviation_change(drone, step)
    assert f.effects == ["hold a"] and f.replan_asked("a") is None
    f.core.guard.hold_failed(drone, "timeout")
    assert f.replan_asked("a") == drone.deviation and drone.deviation.cell == Cell(6, 1, 1)


# --- a real ArduPilot vehicle (groundctl.ardupilot_flight judges it; the core decides) ------------------------


@pytest.mark.parametrize(("phase", "paused", "pending", "kinds", "replanned"), [
    (Phase.FLYING, False, False, ["deviation"], True),  # off its trajectory: logged, replanned from there
    (Phase.FLYING, True, False, [], False),  # paused: behind its plan by the operator's hold, not deviating
    (Phase.FLYING, False, True, [], False),  # a deviation already waits for its route: the first one stands
    (Phase.HOLDING, False, False, [], False),  # held by a safety rule: its route from the hold comes anyway
    (Phase.LANDING, False, False, [], False),  # landing at its goal: no route any more
])
def test_a_trajectory_deviation_is_logged_and_replanned_from_where_it_is(phase, paused, pending, kinds,
                                                                        replanned) -> None:
    f = flight({"a": straight(0, EAST)})
    drone = f.drone("a")
    drone.life = DroneLife(phase)
    f.state.paused = paused
    earlier = RouteStep(2, Cell(2, 1, 1), 38.0)
    if pending:
        drone.replan_from(earlier)
    observed = RouteStep(4, Cell(4, 2, 1), 36.5)
    actions = f.core.trajectory_deviation("a", observed, "3.1 m off its trajectory horizontally", Cell(4, 0, 1))
    f.run(actions)
    assert f.kinds("a") == kinds
    assert (f.replan_asked("a") == observed) == replanned
    assert any(type(a).__name__ == "WakeReplanner" for a in actions) == replanned
    if pending:
        assert f.replan_asked("a") == earlier
    if replanned:
        assert drone.deviation_seq is None  # steered in GUIDED: no mission item predicts it meanwhile
        assert f.events[0].data == {"what": "position", "observed": Cell(4, 2, 1), "planned": Cell(4, 0, 1)}
        assert f.events[0].message == "3.1 m off its trajectory horizontally"


@pytest.mark.parametrize(("before", "event", "after", "said"), [
    (Phase.UPLOADING, lambda core: core.launching("a"), Phase.TAKEOFF, []),  # it takes off
    (Phase.TAKEOFF, lambda core: core.launch_failed("a", "launch failed: no GPS"), Phase.FAILED,
     [("failed", "launch failed: no GPS")]),  # its climb did not reach the start cell
    (Phase.TAKEOFF, lambda core: core.at_start_cell("a"), Phase.FLYING, []),  # at its start cell, T0 fixed
    (Phase.FLYING, lambda core: core.landing_at_goal("a"), Phase.LANDING,
     [("info", "landing at (11, 0, 1) at step 12")]),  # its trajectory is flown, LAND acknowledged
])
def test_a_real_vehicle_s_launch_and_landing(before, event, after, said) -> None:
    f = flight({"a": straight(0, EAST)})
    drone = f.drone("a")
    drone.life = DroneLife(before)
    f.clock.at = 12
    f.run(event(f.core))
    assert drone.life.phase is after
    assert [(e.kind, e.message) for e in f.events] == said


def test_a_real_vehicle_at_its_start_cell_is_not_judged_by_the_emulator_s_re_arm_rule() -> None:
    f = flight({"a": straight(0, EAST)})
    drone = f.drone("a")
    drone.life = DroneLife(Phase.TAKEOFF)
    drone.was_airborne = False
    drone.telemetry.heartbeats = 5
    f.run(f.core.at_start_cell("a"))
    drone.telemetry.heartbeats += 4  # disarmed heartbeats: it climbs in GUIDED, steered by the station
    f.step(1)
    assert f.effects == [] and drone.life.phase is Phase.FLYING


def test_a_line_of_the_shell_s_own_io_is_stamped_with_the_core_s_step() -> None:
    f = flight({"a": straight(0, EAST)})
    f.step(3)
    f.run(f.core.note("error", "a", "LAND not confirmed: timeout"))
    assert [(e.step, e.kind, e.drone, e.message) for e in f.events] == [(3, "error", "a",
                                                                       "LAND not confirmed: timeout")]


@pytest.mark.parametrize(("event", "after", "said"), [
    (lambda core: core.brought_up("a", "udp:127.0.0.1:14550"), Phase.READY,
     [("info", "ready on udp:127.0.0.1:14550")]),  # its link is up and it may arm
    (lambda core: core.bring_up_failed("a", "no heartbeat in 10 s"), Phase.FAILED,
     [("failed", "bring-up failed: no heartbeat in 10 s")]),  # it takes no part in the flight
])
def test_bring_up(event, after, said) -> None:
    f = flight({"a": straight(0, EAST)})
    drone = f.drone("a")
    drone.life = DroneLife()
    f.run(event(f.core))
    assert drone.life.phase is after
    assert [(e.kind, e.message) for e in f.events] == said
