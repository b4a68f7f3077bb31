"""Tracking: telemetry to observed cell, fuel and step per drone; comparison with the plan; where it goes next.

Pure: no sockets, no clock. The controller feeds decoded telemetry values in and acts on what comes out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planner.world.autopilot import choose_move, hold_burn
from planner.world.cost import fuel_after, outcome
from planner.world.grid import Frame, World
from planner.world.route import Route, RouteStep
from planner.world.types import MOVES, WAIT, Action, Cell, Wind
from planner.world.wind import WindEpoch

SNAP_TOLERANCE_FRACTION = 0.35
"""A position snaps to the cell containing it when it lies within this fraction of the (horizontal) cell
size of the cell centre. The emulator reports cell centres exactly; a real vehicle between two cells (in
transit, or hovering off-centre in wind) is not judged at all rather than judged wrongly."""

FUEL_TOLERANCE = 0.25
"""Observed fuel may differ from the plan by this much before it counts as a deviation (DESIGN decision)."""

@dataclass(frozen=True)
class Snap:
    """A position snapped to the grid: ``cell`` is None when it lies too far from every cell centre."""

    cell: Cell | None
    offset_m: float
    """Distance from the centre of the containing cell."""


def snap_position(frame: Frame, lat_deg: float, lon_deg: float, alt_m: float,
                  tolerance_m: float | None = None) -> Snap:
    """Snap a geographic position (altitude AMSL) to its cell, within a tolerance of the cell centre.

    Args:
        frame: the mission's frame.
        lat_deg: latitude.
        lon_deg: longitude.
        alt_m: altitude above mean sea level (GLOBAL_POSITION_INT.alt / 1000).
        tolerance_m: largest accepted distance from the cell centre; default
            ``SNAP_TOLERANCE_FRACTION`` of the horizontal cell size.

    Returns:
        The snap; its cell may lie outside the grid (the caller decides what that means).
    """
    if tolerance_m is None:
        tolerance_m = SNAP_TOLERANCE_FRACTION * frame.cell_m
    local = frame.geo_to_local_m(lat_deg, lon_deg, alt_m)
    cell = frame.local_m_to_cell(*local)
    offset = frame.offset_from_centre_m(cell, *local)
    return Snap(cell if offset <= tolerance_m else None, offset)


@dataclass(frozen=True)
class Deviation:
    """A drone is not where (or not with the fuel) its plan says at ``step``."""

    drone: str
    step: int
    kind: str
    """``position`` or ``fuel``."""
    observed_cell: Cell
    planned_cell: Cell
    observed_fuel: float | None
    planned_fuel: float

    def describe(self) -> str:
        if self.kind == "position":
            return (f"at {tuple(self.observed_cell)} instead of {tuple(self.planned_cell)} "
                    f"at step {self.step}")
        return (f"fuel {self.observed_fuel:.2f} instead of {self.planned_fuel:.2f} at step {self.step}")


def route_step_at(route: Route, step: int) -> RouteStep | None:
    """The route's entry at ``step``; None outside it."""
    index = step - route.start.step
    if 0 <= index < len(route.steps):
        return route.steps[index]
    return None


def compare(drone: str, route: Route, step: int, cell: Cell | None, fuel: float | None,
            fuel_tolerance: float = FUEL_TOLERANCE) -> Deviation | None:
    """Compare an observation at mission ``step`` with the route the vehicle is flying.

    A position differing from the planned cell is a deviation; so is fuel differing from the planned fuel
    at that step by more than the tolerance. Either observation may be missing (None): BATTERY_STATUS
    carries no time stamp, so the caller passes fuel only when it can pin the reading to ``step``.

    Returns:
        The deviation (position first), or None when the observation agrees or there is nothing to compare
        (before the route's start, after its end, nothing observed).
    """
    planned = route_step_at(route, step)
    if planned is None:
        return None
    if cell is not None and tuple(cell) != tuple(planned.cell):
        return Deviation(drone, step, "position", Cell(*cell), planned.cell, fuel, planned.fuel)
    if fuel is not None and abs(fuel - planned.fuel) > fuel_tolerance:
        return Deviation(drone, step, "fuel", Cell(*(cell if cell is not None else planned.cell)), planned.cell,
                         fuel, planned.fuel)
    return None


@dataclass
class DroneTrack:
    """What has been observed of one drone, step by step (the record the report is computed from)."""

    id: str
    cells: dict[int, Cell] = field(default_factory=dict)
    fuel: dict[int, float] = field(default_factory=dict)
    last_step: int | None = None
    last_cell: Cell | None = None
    last_fuel: float | None = None
    refuels: int = 0

    def record(self, step: int, cell: Cell | None, fuel: float | None) -> bool:
        """Record an observation; returns True when the fuel went up (a refuel) since the previous one."""
        if cell is not None:
            self.cells[step] = cell
            self.last_cell = cell
        if self.last_step is None or step > self.last_step:
            self.last_step = step
        if fuel is None:
            return False
        self.fuel[step] = fuel
        return self.note_fuel(fuel)

    def note_fuel(self, fuel: float) -> bool:
        """A fuel reading that cannot be pinned to a step; True when it went up (a refuel)."""
        refuelled = self.last_fuel is not None and fuel > self.last_fuel + 1e-6
        if refuelled:
            self.refuels += 1
        self.last_fuel = fuel
        return refuelled


def autopilot_action(world: World, cell: Cell, step: int, target: Cell, hold: bool) -> Action | None:
    """The action the vehicle's autopilot takes at ``step`` towards waypoint ``target`` (DESIGN section 5).

    The move is `planner.world.autopilot.choose_move`'s, the model the emulator flies by. A hold item on the
    current cell of a pad is a wait. None: it holds in place (blocked, or at a waypoint off a pad).
    """
    if tuple(target) == tuple(cell):
        return WAIT if hold and world.is_pad(cell) else None
    choice = choose_move(world, cell, target, step)
    return None if choice.outcome is None else choice.outcome.action


def wind_from_deviation(world: World, before: Cell, step: int, target: Cell, hold: bool, observed: Cell
                        ) -> tuple[Cell, Wind] | None:
    """The wind a deviation reveals: the vehicle flew from ``before`` at ``step`` towards ``target`` and was seen
    at ``observed`` at ``step + 1``.

    Its autopilot's move is the model's (`autopilot_action`), not the route's planned action: after a fresh
    upload the two differ, and the route's would blame the wrong cell. The move enters c'; the wind there
    is ``observed - c'``. It is believed only when it is a wind (each component within [-1, 1]), differs from
    the believed one, and explains the deviation alone:
    - unambiguous: no other move (nor a hold) lands at ``observed`` in the believed world. Otherwise the
      autopilot, which ranks its moves by the winds it measures, may have taken that one because c' is not
      as believed, and what c' holds instead is not known;
    - self-consistent: in the world with that wind at c', the model still takes the same move and lands at
      ``observed``.
    Otherwise the deviation came from something else (winds of other cells, a late upload, a stall) and
    nothing is learnt.

    Returns:
        (c', its wind), or None when the deviation reveals no wind.
    """
    action = autopilot_action(world, before, step, target, hold)
    if action is None or action == WAIT:
        return None
    entered = Cell(before[0] + action[0], before[1] + action[1], before[2] + action[2])
    wind = (observed[0] - entered[0], observed[1] - entered[1], observed[2] - entered[2])
    if not world.in_bounds(entered) or any(abs(w) > 1 for w in wind) \
            or tuple(world.wind_at(entered, step)) == wind:
        return None
    if tuple(observed) == tuple(before):
        return None
    for other in MOVES:
        if other != action:
            result = outcome(world, before, other, step)
            if not isinstance(result, str) and tuple(result.landing) == tuple(observed):
                return None
    index = world.wind.epoch_index(step)
    field = (world.wind.epochs[index].field.copy() if index >= 0
             else np.zeros((*world.size, 3), dtype=np.int8))
    field[entered] = wind
    told = world.with_wind(world.wind.with_epoch(WindEpoch(step, field)))
    if autopilot_action(told, before, step, target, hold) != action:
        return None
    result = outcome(told, before, action, step)
    if isinstance(result, str) or tuple(result.landing) != tuple(observed):
        return None
    return entered, wind


def remaining_waypoints(route: Route, seq: int | None, seen_step: int) -> list[tuple[Cell, bool]]:
    """The waypoints of ``route`` (on board) still to be flown, each with its hold flag: from item ``seq`` on
    (the item telemetry reports), or, unknown, from the item of the step after ``seen_step`` (item 1 is the
    route's first entry)."""
    first = seq if seq is not None else seen_step - route.start.step + 2
    return [(s.cell, s.action == WAIT) for s in route.steps[max(0, first - 1):]]


def predict_flight(world: World, start: RouteStep, waypoints: list[tuple[Cell, bool]], until_step: int
                   ) -> tuple[list[RouteStep], int]:
    """Where a vehicle flying its uploaded waypoints goes from ``start`` until ``until_step``.

    Args:
        world: the world as the ground station believes it.
        start: the observed state (its action fields are ignored).
        waypoints: the remaining waypoints in order, the current one first, each with its hold flag.
        until_step: the last step to predict.

    Returns:
        The predicted entries for steps ``start.step + 1 .. until_step`` (legal by the model, so they can be
        uploaded as waypoints) and how many waypoints they consume.
    """
    steps: list[RouteStep] = []
    state = RouteStep(start.step, Cell(*start.cell), start.fuel)
    index = 0
    while state.step < until_step:
        while index < len(waypoints) and tuple(waypoints[index][0]) == tuple(state.cell) \
                and not waypoints[index][1]:
            index += 1  # already there: the item counts as reached
        if index >= len(waypoints):
            break
        target, hold = waypoints[index]
        if hold and tuple(target) == tuple(state.cell) and not world.is_pad(state.cell):
            # A hold item off a pad (a route from a hold, a prefix blocked on its way): the vehicle hovers there
            # for its step, as the emulator and ArduCopter's LOITER_TIME do, burning the hover's fuel.
            burn = hold_burn(world, state.cell)
            if state.fuel - burn < 0:
                break
            state = RouteStep(state.step + 1, state.cell, round(state.fuel - burn, 9), WAIT, (0, 0, 0), burn)
            steps.append(state)
            index += 1
            continue
        action = autopilot_action(world, state.cell, state.step, target, hold)
        if action is None:
            break
        result = outcome(world, state.cell, action, state.step)
        if isinstance(result, str):
            break
        left = fuel_after(world, state.fuel, result)
        if left is None:
            break  # the vehicle would run dry: the deviation check will have it replanned or parked
        state = RouteStep(state.step + 1, result.landing, left, action, result.wind, result.burn)
        steps.append(state)
        if tuple(result.landing) == tuple(target):
            index += 1
    return steps, index
