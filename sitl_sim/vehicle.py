"""One emulated vehicle: its state and the step of flight it makes per emulator step (no I/O, no clock)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from planner.missionfile.model import DroneSpec
from planner.world.autopilot import HOVER_BURN, choose_move
from planner.world.cost import fuel_after, transition
from planner.world.grid import World
from planner.world.types import WAIT, Cell
from sitl_sim.continuous import GRID_MODES, fly_step, sync_to_grid
from sitl_sim.items import StoredItem, item_cell
from sitl_sim.kinematics import Kinematics
from sitl_sim.mav import AUTO, GUIDED, LAND, NAV_COMMANDS, RTL, STABILIZE, mavlink
from sitl_sim.world_truth import TrueWorld

SEVERITY_INFO = mavlink.MAV_SEVERITY_INFO
SEVERITY_WARNING = mavlink.MAV_SEVERITY_WARNING
SEVERITY_CRITICAL = mavlink.MAV_SEVERITY_CRITICAL

DISARM_AFTER_LANDING_STEPS = 2
"""ArduCopter disarms about 2 s after touchdown; the emulator does it this many steps later."""


@dataclass(frozen=True, slots=True)
class Notice:
    """Something a vehicle's step produced that its link reports (and the referee may count).

    kind: ``reached`` (seq), ``current`` (seq), ``text`` (severity, text), ``landed`` (cell),
    ``fuel_out`` (cell), ``takeoff`` (cell).
    """

    kind: str
    seq: int = 0
    text: str = ""
    severity: int = SEVERITY_INFO
    cell: Cell | None = None


@dataclass
class Vehicle:
    """The mutable state of one vehicle. ``fly`` advances it by one step; protocol commands edit it."""

    index: int
    drone: DroneSpec
    capacity: float
    fuel: float
    cell: Cell
    """The airborne cell; on the ground, the cell above which it stands (its x, y are what matter)."""
    home_cell: Cell
    """The start cell: home is on the ground below it."""
    mode: int = STABILIZE
    armed: bool = False
    airborne: bool = False
    crashed: bool = False
    crash_kind: str = ""
    landed: bool = False
    """Touched down after a flight (arrived or elsewhere)."""
    items: list[StoredItem] = field(default_factory=list)
    current: int = 0
    """Current mission item (MISSION_CURRENT)."""
    reached: bool = False
    """The current item has been reached (its hold may still be running)."""
    hold_left: int = 0
    last_move: tuple[int, int, int] = (0, 0, 0)
    """Displacement of the last step, for velocities and heading."""
    heading_deg: float = 0.0
    armed_on_ground_since: int | None = None
    """Emulator step at which it was armed on the ground (auto-disarm after DISARM_DELAY)."""
    disarm_at: int | None = None
    guided_target: Cell | None = None
    step_s: float = 1.0
    """Mission seconds per step: hold times in seconds become steps."""
    speed_m_s: float = 10.0
    """Remembered from MAV_CMD_DO_CHANGE_SPEED; the emulator always flies one cell per step."""
    kin: Kinematics | None = None
    """Continuous flight (``--kinematics ardupilot``); None: one cell per step."""
    clock_s: Callable[[], float] | None = None
    """Sim time now, for the continuous kinematics between ticks."""
    left_start: bool = False
    """Continuous kinematics: it has left its start cell since the take-off (burning from then on)."""
    land_column: Cell | None = None
    """Where a continuous LAND began: the cell it lands from (the referee's arrival cell)."""
    upload_brake_steps: int = 0
    """Steps an upload in AUTO costs it (``--upload-brake-s``: ArduCopter slows down after one, measured)."""
    braking: int = 0
    """Steps of such a slowdown still to go: it hovers where it is (burning), then flies on."""

    @property
    def sysid(self) -> int:
        return self.index + 1

    # --- commands --------------------------------------------------------------------------------------

    def take_off(self, alt_above_home_m: float, world: World) -> Notice:
        """Climb from the ground to the cell at ``alt_above_home_m`` above home in one step tick (with the
        continuous kinematics: spool up and climb at ArduCopter's rate, from the ground cell)."""
        frame = world.frame
        if self.kin is not None and self.clock_s is not None:
            self.kin.take_off(alt_above_home_m, self.clock_s())
            self.cell = Cell(self.cell[0], self.cell[1], 0)
            self.airborne, self.landed, self.land_column, self.left_start = True, False, None, False
            self.armed_on_ground_since = self.disarm_at = None
            self.last_move = (0, 0, 0)
            return Notice("takeoff", cell=self.cell)
        z = math.floor((alt_above_home_m + 1e-6) / frame.cell_up_m)
        z = max(0, min(world.size[2] - 1, z))
        self.cell = Cell(self.cell[0], self.cell[1], z)
        self.airborne = True
        self.landed = False
        self.armed_on_ground_since = None
        self.disarm_at = None
        self.last_move = (0, 0, 0)
        return Notice("takeoff", cell=self.cell)

    def set_items(self, items: list[StoredItem]) -> None:
        """Install a fully accepted mission; the current item stays where it was (clamped). In AUTO in the air
        it then loses ``upload_brake_steps`` (ArduCopter 4.5.6 slows from 4.4 to 0.9 m/s and needs about 5 s
        to get back to speed)."""
        if self.mode == AUTO and self.airborne and self.items:
            self.braking = self.upload_brake_steps
        self.items = items
        if self.current >= len(items):
            self.current = max(0, len(items) - 1)
        self.reached = False
        self.hold_left = 0

    def set_current(self, seq: int) -> None:
        self.current = seq
        self.reached = False
        self.hold_left = 0

    def land_now(self, step: int) -> Notice:
        """Leave the airspace at the current cell (touchdown); disarm a couple of steps later."""
        self.airborne = False
        self.landed = True
        self.last_move = (0, 0, 0)
        self.disarm_at = step + DISARM_AFTER_LANDING_STEPS
        return Notice("landed", cell=self.cell)

    def crash(self, kind: str) -> None:
        """Fall out of the airspace for good (fuel-out, collision, obstacle)."""
        self.crashed = True
        self.crash_kind = kind
        self.airborne = False
        self.armed = False
        self.last_move = (0, 0, 0)

    # --- one step of flight ----------------------------------------------------------------------------

    def fly(self, truth: TrueWorld, step: int, sim_step: int) -> list[Notice]:
        """Advance one step from mission ``step`` to ``step + 1`` (``sim_step`` is the emulator step S)."""
        notes: list[Notice] = []
        if not self.airborne or self.crashed:
            return notes
        world = truth.world
        if self.kin is not None and self.mode not in GRID_MODES:
            fly_step(self, truth, step, sim_step, notes)
            return notes
        if self.mode == AUTO and self.braking > 0 and step >= self.drone.start_step:
            self.braking -= 1
            self._hold(world, step, notes)
        elif self.mode == AUTO:
            self._auto(truth, step, sim_step, notes)
        elif self.mode == RTL:
            self._go_and_land(
                truth, step, sim_step, Cell(self.home_cell[0], self.home_cell[1], self.cell[2]), notes
            )
        elif self.mode == LAND:
            notes.append(self.land_now(sim_step))
        elif self.mode == GUIDED and self.guided_target is not None and self.guided_target != self.cell:
            self._move_toward(truth, step, self.guided_target, notes)
        else:
            self._hold(world, step, notes)
        if self.kin is not None:
            sync_to_grid(self, world, (sim_step + 1) * self.step_s)
        return notes

    def hold_in_place(self, world: World, step: int, notes: list[Notice]) -> None:
        self._hold(world, step, notes)

    def fuel_out(self, notes: list[Notice]) -> None:
        self._fuel_out(notes)

    def _auto(self, truth: TrueWorld, step: int, sim_step: int, notes: list[Notice]) -> None:
        if step < self.drone.start_step:
            return  # holds at its start cell until its route begins: the plan assumes a full tank then
        world = truth.world
        for _ in range(len(self.items) + 1):
            if self.current >= len(self.items) or self.current < 1:
                self._hold(world, step, notes)
                return
            item = self.items[self.current]
            if item.command not in NAV_COMMANDS or item.command == mavlink.MAV_CMD_NAV_TAKEOFF:
                self._advance(notes, report=item.command == mavlink.MAV_CMD_NAV_TAKEOFF)
                continue
            if item.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self._go_and_land(
                    truth, step, sim_step, Cell(self.home_cell[0], self.home_cell[1], self.cell[2]), notes
                )
                return
            target = item_cell(item, world.frame, world.frame.origin_alt_m, self.cell)
            if item.command == mavlink.MAV_CMD_NAV_LAND:
                self._go_and_land(truth, step, sim_step, Cell(target[0], target[1], self.cell[2]), notes)
                if not self.airborne:
                    notes.append(Notice("reached", seq=self.current))
                    notes.append(Notice("text", text=f"Reached command #{self.current}"))
                return
            if self.cell == target:
                if not self.reached:
                    self._mark_reached(item, world, notes)
                if self.hold_left > 0:
                    self._hold(world, step, notes)
                    if item.command != mavlink.MAV_CMD_NAV_LOITER_UNLIM:
                        self.hold_left -= 1
                        if self.hold_left == 0:
                            self._advance(notes, report=False)
                    return
                self._advance(notes, report=False)
                continue
            self._move_toward(truth, step, target, notes)
            if self.airborne and self.cell == target:
                self._mark_reached(item, world, notes)
                if self.hold_left == 0:
                    self._advance(notes, report=False)
                    self._land_if_here(world, sim_step, notes)
            return

    def _land_if_here(self, world: World, sim_step: int, notes: list[Notice]) -> None:
        """A NAV_LAND right after the waypoint just reached, over this column, lands in the same step.

        The route's last waypoint is the goal and the drone leaves the airspace at the step it is there.
        """
        while self.current < len(self.items) and self.items[self.current].command not in NAV_COMMANDS:
            self._advance(notes, report=False)
        if self.current >= len(self.items):
            return
        item = self.items[self.current]
        if item.command != mavlink.MAV_CMD_NAV_LAND:
            return
        target = item_cell(item, world.frame, world.frame.origin_alt_m, self.cell)
        if (target[0], target[1]) == (self.cell[0], self.cell[1]):
            notes.append(self.land_now(sim_step))
            notes.append(Notice("reached", seq=self.current))
            notes.append(Notice("text", text=f"Reached command #{self.current}"))

    def _mark_reached(self, item: StoredItem, world: World, notes: list[Notice]) -> None:
        self.reached = True
        step_s = self.step_s
        hold_s = (
            item.param1
            if item.command in (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME)
            else 0.0
        )
        self.hold_left = max(0, round(hold_s / step_s)) if hold_s > 0 else 0
        if item.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
            self.hold_left = 1
        notes.append(Notice("reached", seq=self.current))
        notes.append(Notice("text", text=f"Reached command #{self.current}"))

    def _advance(self, notes: list[Notice], *, report: bool) -> None:
        if report:
            notes.append(Notice("reached", seq=self.current))
            notes.append(Notice("text", text=f"Reached command #{self.current}"))
        self.current += 1
        self.reached = False
        self.hold_left = 0
        notes.append(Notice("current", seq=self.current))

    def _go_and_land(
        self, truth: TrueWorld, step: int, sim_step: int, column: Cell, notes: list[Notice]
    ) -> None:
        if (self.cell[0], self.cell[1]) == (column[0], column[1]):
            notes.append(self.land_now(sim_step))
            return
        self._move_toward(truth, step, column, notes)

    def _move_toward(self, truth: TrueWorld, step: int, target: Cell, notes: list[Notice]) -> None:
        world = truth.world
        choice = choose_move(world, self.cell, target, step)
        if choice.outcome is None:
            b = choice.blocked_cell or self.cell
            notes.append(
                Notice(
                    "text",
                    text=f"Obstacle at {b[0]},{b[1]},{b[2]}: holding",
                    severity=SEVERITY_WARNING,
                    cell=b,
                )
            )
            self._hold(world, step, notes)
            return
        left = fuel_after(world, self.fuel, choice.outcome)
        if left is None:
            self._fuel_out(notes)
            return
        landing = choice.outcome.landing
        self.last_move = (landing[0] - self.cell[0], landing[1] - self.cell[1], landing[2] - self.cell[2])
        if self.last_move[0] or self.last_move[1]:
            self.heading_deg = math.degrees(math.atan2(self.last_move[0], self.last_move[1])) % 360.0
        self.cell = landing
        self.fuel = left

    def _hold(self, world: World, step: int, notes: list[Notice]) -> None:
        """Hold position for one step: a planner wait on a pad, a hover burning 1.0 * alpha elsewhere."""
        self.last_move = (0, 0, 0)
        if world.is_pad(self.cell):
            result = transition(world, self.cell, self.fuel, step, WAIT)
            if not isinstance(result, str):
                self.fuel = result.fuel
            return  # a pad that closes under it is the referee's business (obstacle crash)
        left = round(self.fuel - HOVER_BURN * world.alpha_at(self.cell), 9)
        if left < 0:
            self._fuel_out(notes)
            return
        self.fuel = left

    def _fuel_out(self, notes: list[Notice]) -> None:
        self.crash("fuel_out")
        self.fuel = 0.0
        notes.append(Notice("fuel_out", cell=self.cell))
        notes.append(Notice("text", text="Crash: out of fuel", severity=SEVERITY_CRITICAL))
