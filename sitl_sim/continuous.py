"""Glue between a ContinuousVehicle and its continuous kinematics (``--kinematics ardupilot``): limits from its
parameters, one step of continuous flight turned into the grid's cell, burn and notices, and the position
and velocity its telemetry reports."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

from planner.world.cost import burn
from planner.world.grid import World
from planner.world.types import Cell
from sitl_sim.kinematics import Kinematics, Limits, Vec
from sitl_sim.mav import AUTO, GUIDED, LAND, RTL
from sitl_sim.params import ParamTable

if TYPE_CHECKING:
    from sitl_sim.world_truth import TrueWorld


class ContinuousVehicle(Protocol):
    """What continuous flight needs of a sitl_sim.vehicle.Vehicle (a protocol: the vehicle imports this module)."""

    kin: Kinematics | None
    clock_s: Callable[[], float] | None
    mode: int
    cell: Cell
    land_column: Cell | None
    left_start: bool
    fuel: float
    capacity: float
    step_s: float
    airborne: bool
    last_move: tuple[int, int, int]

    def land_now(self, step: int) -> Any: ...

    def hold_in_place(self, world: World, step: int, notes: list[Any]) -> None: ...

    def fuel_out(self, notes: list[Any]) -> None: ...

CONTINUOUS_MODES = (GUIDED, LAND)
"""Flown continuously; LOITER, BRAKE, ALT_HOLD, STABILIZE hover where they are (continuously too)."""
GRID_MODES = (AUTO, RTL)
"""Flown on the grid as without the kinematics (one cell per step), the continuous state snapped to it."""


def continuous_flight(world: World, start: Cell, params: ParamTable) -> Kinematics:
    """The kinematics of a vehicle standing below ``start``, limited by its WPNAV_* and PSC_JERK_XY."""
    east, north, _ = world.frame.cell_to_local_m(start)

    def limits() -> Limits:
        def get(name: str, default: float) -> float:
            value = params.get(name)
            return float(value) if value is not None else default

        return Limits(get("WPNAV_SPEED", 1000) / 100, get("WPNAV_SPEED_UP", 250) / 100,
                      get("WPNAV_SPEED_DN", 150) / 100, get("WPNAV_ACCEL", 250) / 100,
                      get("WPNAV_ACCEL_Z", 100) / 100, get("PSC_JERK_XY", 5), get("GUID_TIMEOUT", 3))

    return Kinematics((east, north, 0.0), 0.0, limits)


def cell_of(world: World, pos: Vec) -> Cell:
    cell = world.frame.local_m_to_cell(*pos)
    return Cell(*(max(0, min(world.size[j] - 1, cell[j])) for j in range(3)))


def fly_step(v: ContinuousVehicle, truth: TrueWorld, step: int, sim_step: int, notes: list[Any]) -> None:
    """One emulator step of continuous flight (GUIDED targets, LAND): to the end of the step in sim time."""
    kin = v.kin
    assert kin is not None
    world = truth.world
    end_s = (sim_step + 1) * v.step_s
    # The weather is there before the launch: a vehicle waiting for T0 already hangs in step 0's wind.
    wind = world.wind_at(v.cell, max(0, step))
    kin.wind = (wind[0] * world.frame.cell_m / v.step_s, wind[1] * world.frame.cell_m / v.step_s, 0.0)
    if v.mode not in CONTINUOUS_MODES:
        kin.hover(min(end_s, v.clock_s() if v.clock_s else end_s))  # LOITER, BRAKE, ALT_HOLD: it holds
    if v.mode == LAND and kin.phase not in ("land", "ground"):
        kin.land(min(end_s, v.clock_s() if v.clock_s else end_s))
        v.land_column = v.cell
    kin.advance(end_s)
    if kin.on_ground:
        landed_in = v.land_column or v.cell
        v.cell = landed_in
        notes.append(v.land_now(sim_step))
        return
    new = cell_of(world, kin.pos)
    move = (new[0] - v.cell[0], new[1] - v.cell[1], new[2] - v.cell[2])
    if kin.phase in ("spool", "climb", "land") or (not v.left_start and move == (0, 0, 0)):
        # The take-off, the wait at the start cell and the landing are not in the plan (the grid emulator
        # takes off and lands in no time, and holds before the start step without burning): no burn.
        v.cell = new if kin.phase != "land" else v.cell
        return
    v.left_start = True
    if move == (0, 0, 0):
        v.hold_in_place(world, step, notes)
        return
    # The planner's burn for the move the vehicle made through the air: its displacement less the wind's.
    own = (max(-1, min(1, move[0] - wind[0])), max(-1, min(1, move[1] - wind[1])), max(-1, min(1, move[2] - wind[2])))
    burned = burn(own, wind, world.alpha_at(new))
    if v.fuel - burned < 0:
        v.fuel_out(notes)
        return
    v.fuel = round(v.fuel - burned, 9)
    v.last_move = (max(-1, min(1, move[0])), max(-1, min(1, move[1])), max(-1, min(1, move[2])))
    v.cell = new
    if world.is_station(new):
        v.fuel = min(v.capacity, v.fuel + world.fuel.refuel)  # the planner's rule: landing on a station refuels


def sync_to_grid(v: ContinuousVehicle, world: World, t_s: float) -> None:
    """A grid-flown step (AUTO, RTL): the continuous state sits at the cell centre the grid put it in."""
    kin = v.kin
    if kin is None or kin.phase in ("ground", "spool", "climb", "land"):
        return
    kin.advance(t_s)
    kin.pos, kin.vel, kin.acc = world.frame.cell_to_local_m(v.cell), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    kin.hover(t_s)


def reported(v: ContinuousVehicle, world: World) -> tuple[Vec, Vec] | None:
    """(position, velocity) in the mission frame that telemetry reports now; None: the grid's cell centre."""
    kin = v.kin
    if kin is None or v.clock_s is None or not v.airborne:
        return None
    kin.advance(v.clock_s())
    return kin.pos, kin.vel


VEL_IGNORED = 0b111 << 3
ACC_IGNORED = 0b111 << 6


def guided_target_continuous(v: ContinuousVehicle, world: World, msg: object, alt_amsl_m: float) -> None:
    """SET_POSITION_TARGET_GLOBAL_INT in GUIDED with continuous kinematics: position, velocity and
    acceleration (NED in the message) as the vehicle's target from now on."""
    assert v.kin is not None and v.clock_s is not None
    pos = world.frame.geo_to_local_m(msg.lat_int / 1e7, msg.lon_int / 1e7, alt_amsl_m)  # type: ignore[attr-defined]
    mask = int(msg.type_mask)  # type: ignore[attr-defined]
    vel: Vec = (0.0, 0.0, 0.0)
    acc: Vec = (0.0, 0.0, 0.0)
    if not mask & VEL_IGNORED:
        vel = (float(msg.vy), float(msg.vx), -float(msg.vz))  # type: ignore[attr-defined]
    if not mask & ACC_IGNORED:
        acc = (float(msg.afy), float(msg.afx), -float(msg.afz))  # type: ignore[attr-defined]
    v.kin.set_target(pos, vel, acc, v.clock_s())
