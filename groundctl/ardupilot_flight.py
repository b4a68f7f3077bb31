"""Flying real ArduCopter vehicles (SITL or hardware): limits, launch, GUIDED steering, conformance, battery.

The emulator flies one cell per step; a real copter flies continuously, and a mission uploaded while it
flies in AUTO slows it to about 1 m/s for seconds, while a line of waypoints 10-20 m apart is flown far
below WPNAV_SPEED (measured, ../shared/ardupilot/README.md). So a real vehicle is flown in GUIDED: the
ground station streams SET_POSITION_TARGET_GLOBAL_INT with position, velocity and acceleration of the
route's blended trajectory (groundctl.trajectory) at the vehicle's own time, four times a vehicle second.
A replan changes the trajectory the station streams from the next target on, so the copter continues at
speed from where it is; the uploaded mission stays the record of the route (and what a GCS shows).

One object per flight, ``ArdupilotFleet``; the controller calls ``prepare`` (before the upload), ``launch``
(take off, climb to the start cell, fix T0, start steering), ``on_message`` (telemetry), ``report`` (figures).
docs/links.md states the tolerances and the measured figures.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl import bringup, commands, conformance
from groundctl.errors import GroundctlError, LinkError
from groundctl.link import Message, VehicleLink
from groundctl.missionclock import MissionClock, VehicleClock
from groundctl.separation import SeparationMonitor
from groundctl.sitl_launcher import SitlFleet, SitlOptions, home_of_cell, wind_params
from groundctl.telemetry import VehicleTelemetry
from groundctl.tracking import DroneTrack
from groundctl.trajectory import ACC_BUDGET_M_S2, Trajectory
from planner.missionfile.model import BatteryMap, Mission
from planner.world.grid import World
from planner.world.route import Route, RouteStep
from planner.world.types import Cell

if TYPE_CHECKING:
    from groundctl.flight_actions import Action


class CoreEvents(Protocol):
    """The flight core's events this module gives (groundctl.flight_core.FlightCore; a protocol: the core's rules
    import the report, which reads this module's figures). Each returns the core's actions."""

    def launching(self, drone_id: str) -> list[Action]: ...

    def launch_failed(self, drone_id: str, why: str) -> list[Action]: ...

    def at_start_cell(self, drone_id: str) -> list[Action]: ...

    def landing_at_goal(self, drone_id: str) -> list[Action]: ...

    def trajectory_deviation(self, drone_id: str, observed: RouteStep, message: str, planned: Cell
                             ) -> list[Action]: ...

    def note(self, kind: str, drone_id: str | None, message: str) -> list[Action]: ...


class FlightHost(Protocol):
    """What this module needs of the flight controller (a protocol: the controller imports this module).

    Its decisions about a drone (a deviation, a phase) are the core's events; ``act`` carries out what the core
    answers (log lines, a replan wake-up)."""

    @property
    def world(self) -> World: ...

    @property
    def step_s(self) -> float: ...

    @property
    def clock(self) -> MissionClock: ...

    @property
    def paused(self) -> bool: ...

    @property
    def core(self) -> CoreEvents: ...

    def act(self, actions: list[Action]) -> None: ...


def _note(ctl: FlightHost, kind: str, drone: str | None, message: str) -> None:
    """A line of this module's I/O for the event log (through the core, which stamps it with the step)."""
    ctl.act(ctl.core.note(kind, drone, message))


class FlownDrone(Protocol):
    """What this module needs of one drone of the controller (groundctl.vehicle_runtime.DroneRuntime)."""

    link: VehicleLink
    telemetry: VehicleTelemetry
    route: Route | None
    flying: Route | None
    track: DroneTrack
    deviation: RouteStep | None
    was_airborne: bool

    @property
    def id(self) -> str: ...

    @property
    def state(self) -> str: ...

    @property
    def ended(self) -> bool: ...

STEER_PERIOD_S = 0.25
"""Vehicle seconds between two position targets (ArduCopter advances a target by its velocity meanwhile)."""
POSITION_HZ = 5.0
"""GLOBAL_POSITION_INT and SIMSTATE rate asked for, in vehicle Hz (ArduPilot schedules on its own clock)."""
AT_START_HORIZONTAL_M = 2.0
AT_START_VERTICAL_M = 1.0
CLIMB_TIMEOUT_S = 120.0
"""Vehicle seconds a takeoff may take to reach the start cell (SITL: about 0.8 m/s to the first metres)."""
T0_MARGIN_STEPS = 2
"""Mission step 0 begins this many steps after the last vehicle is at its start cell."""
PSC_JERK_XY = 20.0
"""Horizontal jerk limit (m/s^3) set on the vehicle: with ArduCopter's default 5 the copter overshoots a 90
degree corner of the trajectory by 5.9 m; with 20 by 2.1 m (SITL, measured)."""

FAILSAFE_PARAMS: dict[str, float] = {"FS_GCS_ENABLE": 5.0}
"""Set on every vehicle once the launch knows its speedup: a copter that hears no station HEARTBEAT for
FS_GCS_TIMEOUT lands where it is (5: "Enabled always Land"). With ArduCopter's default 0 it brakes when the
guided timeout stops its last target and hovers there for good (SITL, measured, docs/links.md); RTL (1) would
fly straight home across the others' routes at RTL_ALT, while landing keeps the copter in its own column."""
FS_GCS_TIMEOUT_HEARTBEATS = 3
"""FS_GCS_TIMEOUT is this many of the station's heartbeat periods in vehicle time (at least ArduCopter's default
5 s, at most its 120 s): only a HEARTBEAT resets ArduCopter's GCS timer, and at speedup 5 the station's 1 s
heartbeats are 5 vehicle seconds apart."""


def failsafe_params(heartbeat_period_s: float, speedup: float) -> dict[str, float]:
    """The GCS failsafe set on a vehicle whose clock runs ``speedup`` times the station's."""
    timeout_s = min(120.0, max(5.0, math.ceil(FS_GCS_TIMEOUT_HEARTBEATS * heartbeat_period_s * speedup)))
    return {**FAILSAFE_PARAMS, "FS_GCS_TIMEOUT": float(timeout_s)}

SPEED_MARGIN = 1.2
"""Speed limits are set 20 % above the route's need, so that a copter behind its target can catch up."""
ACCEL_MARGIN = 1.25

# (parameter, what, scale to the parameter's unit, the largest value ArduCopter accepts)
LIMITS: tuple[tuple[str, str, float, float], ...] = (
    ("WPNAV_SPEED", "horizontal_m_s", 100.0, 2000.0),
    ("WPNAV_SPEED_UP", "up_m_s", 100.0, 1000.0),
    ("WPNAV_SPEED_DN", "down_m_s", 100.0, 500.0),
    ("WPNAV_ACCEL", "horizontal_acc_m_s2", 100.0, 500.0),
    ("WPNAV_ACCEL_Z", "vertical_acc_m_s2", 100.0, 500.0),
)
WORDS = {"horizontal_m_s": ("horizontal speed", "m/s"), "up_m_s": ("climb rate", "m/s"),
         "down_m_s": ("descent rate", "m/s"), "horizontal_acc_m_s2": ("horizontal acceleration", "m/s^2"),
         "vertical_acc_m_s2": ("vertical acceleration", "m/s^2")}


class RouteNotFlyable(GroundctlError):
    """A route needs more than the vehicle can be set to do (one line: the leg, the need, the limit)."""


def sitl_options(mission: Mission, binary: str | None = None, speedup: float | None = None) -> SitlOptions | None:
    """The SITL instances to start: from the mission's ``ardupilot:`` section, overridden by ``fly`` options."""
    spec = mission.ardupilot
    if spec is None and binary is None:
        return None
    path = binary or (spec.binary if spec is not None else None) or os.environ.get("ARDUPILOT_BIN")
    if not path:
        raise GroundctlError("ardupilot: no SITL binary (give ardupilot.binary, --ardupilot or $ARDUPILOT_BIN)")
    defaults = (spec.defaults if spec is not None else None) or os.environ.get("ARDUPILOT_PARM")
    return SitlOptions(Path(path), speedup or (spec.speedup if spec is not None else 1.0),
                       Path(defaults) if defaults else None)


def plan_limits(route: Route, trajectory: Trajectory, current: dict[str, float], drone: str
                ) -> dict[str, float]:
    """The parameters to set so that the route can be flown; raises RouteNotFlyable beyond ArduCopter's range."""
    needs = trajectory.needs()
    wanted: dict[str, float] = {}
    for name, what, scale, most in LIMITS:
        margin = ACCEL_MARGIN if "acc" in what else SPEED_MARGIN
        need = getattr(needs, what) * scale
        if need <= 0:
            continue
        value = math.ceil(need * margin)
        if value > most:  # at its very limit a copter does not keep to the schedule: the margin is needed too
            leg = needs.worst_leg[what]
            a, b = route.steps[leg], route.steps[min(leg + 1, len(route.steps) - 1)]
            word, unit = WORDS[what]
            raise RouteNotFlyable(f"{drone}: leg {leg} (step {a.step} {tuple(a.cell)} -> {tuple(b.cell)}) needs "
                                  f"{word} {need / scale:.2f} {unit} (with the {margin:g}x margin "
                                  f"{value / scale:.2f}); the vehicle's limit {name} is at most "
                                  f"{most / scale:.2f} {unit}")
        if current.get(name, 0.0) < value:
            wanted[name] = float(value)
    cut_h, cut_v, at = trajectory.corner_cut()
    if cut_h > trajectory.max_cut_m[0] + 1e-9 or cut_v > trajectory.max_cut_m[1] + 1e-9:
        a, b = route.steps[max(0, at - 1)], route.steps[at]
        raise RouteNotFlyable(f"{drone}: the turn at step {b.step} ({tuple(a.cell)} -> {tuple(b.cell)} -> on) needs "
                              f"more than {ACC_BUDGET_M_S2:g} m/s^2 within a step; at that acceleration the path "
                              f"passes {max(cut_h, cut_v):.1f} m from the cell centre, outside the cell "
                              f"(at most {trajectory.max_cut_m[0]:.1f} m)")
    return wanted


@dataclass
class Tracked:
    """What the ground station keeps of one real vehicle."""

    judge: conformance.Conformance = field(default_factory=conformance.Conformance)
    trajectory: Trajectory | None = None
    route: Route | None = None
    land_sent: bool = False
    consumed_at_t0_mah: float | None = None
    remaining_at_t0_pct: float | None = None
    fuel_off_plan: bool = False
    worst_fuel_error: float = 0.0
    limits: dict[str, float] = field(default_factory=dict)
    targets_sent: int = 0
    arrival_s: float | None = None
    """Vehicle mission time at which it first was at its goal cell's centre (2 m horizontally, 1 m vertically)."""
    planned_arrival_s: float | None = None


class ArdupilotFleet:
    """The real-vehicle side of one flight (see the module docstring)."""

    def __init__(self, mission: Mission, sitl: SitlOptions | None, out_dir: Path) -> None:
        self.sitl_options = sitl
        self.battery: BatteryMap | None = mission.battery
        self.sitl: SitlFleet | None = None
        self.sitl_wind = wind_params(mission.world, mission.options.step_s)
        """The mission's wind as SITL's SIM_WIND_* parameters; None: SITL cannot simulate it and flies in calm air."""
        if sitl is not None:
            homes = [home_of_cell(mission.world.frame, Cell(*d.start)) for d in mission.drones]
            self.sitl = SitlFleet(sitl, homes, workdir=out_dir / "sitl", params=self.sitl_wind or {})
        self.tracked: dict[str, Tracked] = {d.id: Tracked() for d in mission.drones}
        self.separation = SeparationMonitor(mission.world)
        self._tasks: list[asyncio.Task[None]] = []
        self.speedup_s = sitl.speedup if sitl is not None else 1.0
        """Vehicle seconds per wall second, as the flight's clock had it at launch (for the report)."""

    def with_endpoints(self, mission: Mission) -> Mission:
        """The mission with each drone's endpoint filled in from the SITL instances (unchanged without them)."""
        if self.sitl is None:
            return mission
        drones = tuple(dataclasses.replace(d, endpoint=e) for d, e in zip(mission.drones, self.sitl.endpoints,
                                                                           strict=True))
        return dataclasses.replace(mission, drones=drones)

    def given_speedup(self) -> float | None:
        """The SITL speedup when the instances are started here; None: measured from the vehicles' clocks."""
        return self.sitl_options.speedup if self.sitl_options is not None else None

    # --- start and stop -----------------------------------------------------------------------------------

    def start(self) -> None:
        if self.sitl is not None:
            self.sitl.start()

    def check_started(self) -> None:
        """Raise SitlError naming the first SITL instance started here that has exited (and its log)."""
        if self.sitl is not None:
            self.sitl.check_alive()

    async def stop(self) -> None:
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        if self.sitl is not None:
            await asyncio.to_thread(self.sitl.stop)

    # --- before the upload ---------------------------------------------------------------------------------

    async def prepare(self, ctl: FlightHost, drone: FlownDrone) -> None:
        """Ask for the streams steering needs; read the vehicle's limits and set what the route needs.

        Raises:
            RouteNotFlyable: the route needs more than ArduCopter can be set to.
        """
        route = drone.route
        assert route is not None
        link = drone.link
        for msg_id, hz in ((mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, POSITION_HZ),
                           (mavlink2.MAVLINK_MSG_ID_SIM_STATE, POSITION_HZ),
                           (mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS, 2.0),
                           (mavlink2.MAVLINK_MSG_ID_SYSTEM_TIME, 2.0),
                           (mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 4.0)):
            with contextlib.suppress(GroundctlError):
                await commands.set_message_interval(link, msg_id, hz)
        tracked = self.tracked[drone.id]
        trajectory = Trajectory(route, ctl.world.frame, ctl.step_s)
        current = {}
        for name, _, _, _ in LIMITS:
            current[name] = await commands.param_get(link, name)
        wanted = plan_limits(route, trajectory, current, drone.id)
        wanted["PSC_JERK_XY"] = PSC_JERK_XY
        for name, value in wanted.items():
            await commands.param_set(link, name, value)
        tracked.limits = {**current, **wanted}
        _note(ctl, "info", drone.id, "limits " + ", ".join(f"{k} {v:g}" for k, v in sorted(tracked.limits.items())))

    # --- launch --------------------------------------------------------------------------------------------

    async def launch(self, ctl: FlightHost, drones: Sequence[FlownDrone]) -> None:
        """Take every vehicle off, wait until each is at its start cell, then fix T0 and start steering."""
        clock = ctl.clock
        assert isinstance(clock, VehicleClock)
        results = await asyncio.gather(*(self._climb(ctl, d) for d in drones), return_exceptions=True)
        ready = []
        for drone, result in zip(drones, results, strict=True):
            if isinstance(result, BaseException):
                ctl.act(ctl.core.launch_failed(drone.id, f"launch failed: {result}"))
            else:
                ready.append(drone)
        if not ready:
            raise GroundctlError("no vehicle reached its start cell")
        for _ in range(100):  # endpoints of the user's: the speedup is measured from the stamps (0.5 s)
            if clock.rate_known:
                break
            await asyncio.sleep(0.05)
        self.speedup_s = clock.speedup
        await asyncio.gather(*(self._set_failsafe(ctl, d) for d in ready))
        t0 = clock.emulator_step() + T0_MARGIN_STEPS
        clock.set_t0(t0)
        for drone in ready:
            # The emulator's truth (events, goals, wind) counts mission steps from its SIM_T0, on the same step
            # numbering as the vehicles' clocks; ArduCopter has no such parameter and ignores it (no answer).
            self._tasks.append(asyncio.get_running_loop().create_task(self._tell_t0(drone, t0)))
        for drone in ready:
            ctl.act(ctl.core.at_start_cell(drone.id))
            task = asyncio.get_running_loop().create_task(self._steer(ctl, drone))
            self._tasks.append(task)

    @staticmethod
    async def _tell_t0(drone: FlownDrone, t0: int) -> None:
        with contextlib.suppress(LinkError, GroundctlError):
            await commands.param_set(drone.link, "SIM_T0", float(t0))

    async def _set_failsafe(self, ctl: FlightHost, drone: FlownDrone) -> None:
        wanted = failsafe_params(drone.link.heartbeat_period_s, self.speedup_s)
        try:
            for name, value in wanted.items():
                await commands.param_set(drone.link, name, value)
        except (LinkError, GroundctlError) as exc:
            _note(ctl, "error", drone.id, f"GCS failsafe not set ({exc}): a copter that loses the station hovers")
            return
        self.tracked[drone.id].limits.update(wanted)
        _note(ctl, "info", drone.id, "failsafe " + ", ".join(f"{k} {v:g}" for k, v in wanted.items()))

    async def _climb(self, ctl: FlightHost, drone: FlownDrone) -> None:
        route = drone.route
        assert route is not None
        frame = ctl.world.frame
        east, north, up = frame.cell_to_local_m(route.start.cell)
        ctl.act(ctl.core.launching(drone.id))
        await bringup.launch(drone.link, drone.telemetry, up - self._home_up_m(ctl, drone))
        clock = ctl.clock
        assert isinstance(clock, VehicleClock)
        deadline_wall_s = CLIMB_TIMEOUT_S / max(clock.speedup, 1e-3)
        loop = asyncio.get_running_loop()
        began = loop.time()
        climb_from = None
        t = drone.telemetry
        while True:
            if t.lat_deg is not None and t.lon_deg is not None and t.alt_m is not None:
                e, n, u = frame.geo_to_local_m(t.lat_deg, t.lon_deg, t.alt_m)
                climb_from = climb_from if climb_from is not None else (t.time_boot_ms, u)
                if math.hypot(e - east, n - north) <= AT_START_HORIZONTAL_M and abs(u - up) <= AT_START_VERTICAL_M:
                    break
            if loop.time() - began > deadline_wall_s:
                raise GroundctlError(f"not at its start cell {tuple(route.start.cell)} after {CLIMB_TIMEOUT_S:.0f} "
                                     "vehicle s")
            await asyncio.sleep(0.05)
        if climb_from is not None and climb_from[0] is not None and t.time_boot_ms is not None:
            took_s = (t.time_boot_ms - climb_from[0]) / 1000.0
            _note(ctl, "launch", drone.id, f"at its start cell {tuple(route.start.cell)} after a {took_s:.1f} s climb "
                  "(vehicle time)")

    @staticmethod
    def _home_up_m(ctl: FlightHost, drone: FlownDrone) -> float:
        """Height of the vehicle's home above the mission frame's origin (0 when home is on the frame's ground)."""
        home = drone.telemetry.home
        return home[2] - ctl.world.frame.origin_alt_m if home is not None else 0.0

    # --- steering ------------------------------------------------------------------------------------------

    def trajectory_of(self, ctl: FlightHost, drone: FlownDrone) -> Trajectory | None:
        route = drone.flying
        tracked = self.tracked[drone.id]
        if route is None:
            return None
        if tracked.route is not route:
            first = tracked.route is None
            tracked.route, tracked.trajectory = route, Trajectory(route, ctl.world.frame, ctl.step_s)
            tracked.judge.reset()
            tracked.land_sent = False
            if not first:
                task = asyncio.get_running_loop().create_task(self._fit_limits(ctl, drone, route, tracked.trajectory))
                self._tasks.append(task)
        return tracked.trajectory

    async def _fit_limits(self, ctl: FlightHost, drone: FlownDrone, route: Route, trajectory: Trajectory
                          ) -> None:
        """A replanned route may need more than the first: raise the limits, or say which leg cannot be flown."""
        tracked = self.tracked[drone.id]
        try:
            wanted = plan_limits(route, trajectory, tracked.limits, drone.id)
        except RouteNotFlyable as exc:
            _note(ctl, "error", drone.id,
                  f"replanned route beyond the vehicle's limits, flown as well as it can: {exc}")
            return
        for name, value in wanted.items():
            try:
                await commands.param_set(drone.link, name, value)
                tracked.limits[name] = value
            except (LinkError, GroundctlError) as exc:
                _note(ctl, "error", drone.id, f"{name} {value:g} not set: {exc}")

    async def _steer(self, ctl: FlightHost, drone: FlownDrone) -> None:
        clock = ctl.clock
        assert isinstance(clock, VehicleClock)
        tracked = self.tracked[drone.id]
        guided = commands.COPTER_MODES["GUIDED"]
        while not drone.ended:
            await asyncio.sleep(STEER_PERIOD_S / max(clock.rate * ctl.step_s, 1e-3))
            trajectory = self.trajectory_of(ctl, drone)
            if trajectory is None or drone.state != "flying" or drone.telemetry.custom_mode != guided:
                continue
            now_s = clock.time_s()
            if now_s >= trajectory.end_s:
                if not tracked.land_sent:
                    tracked.land_sent = True
                    try:
                        await commands.set_mode(drone.link, "LAND")
                        ctl.act(ctl.core.landing_at_goal(drone.id))
                    except (LinkError, GroundctlError) as exc:
                        tracked.land_sent = False
                        _note(ctl, "error", drone.id, f"LAND not confirmed: {exc}")
                continue
            self._send_target(ctl, drone, trajectory, now_s)
            self._set_current_item(ctl, drone)

    @staticmethod
    def _set_current_item(ctl: FlightHost, drone: FlownDrone) -> None:
        """The item of the step it is steered towards, as the emulator's MISSION_CURRENT would say: the
        controller's predictions read the remaining waypoints from it (ArduCopter's own MISSION_CURRENT stays
        where AUTO left it while the station steers it in GUIDED)."""
        route = drone.flying
        if route is None:
            return
        drone.telemetry.mission_seq = max(1, min(len(route.steps) + 1, ctl.clock.step() + 1 - route.start.step + 1))

    def _send_target(self, ctl: FlightHost, drone: FlownDrone, trajectory: Trajectory, now_s: float) -> None:
        target = trajectory.at(now_s)
        frame = ctl.world.frame
        lat, lon, alt = frame.local_m_to_geo(*target.pos_m)
        home = drone.telemetry.home
        rel_alt = alt - (home[2] if home is not None else frame.origin_alt_m)
        (ve, vn, vu), (ae, an, au) = target.vel_m_s, target.acc_m_s2
        link = drone.link
        mask = (mavlink2.POSITION_TARGET_TYPEMASK_YAW_IGNORE | mavlink2.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
        link.send(link.mav.set_position_target_global_int_encode(
            0, link.target_system or 0, link.target_component, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask,
            int(round(lat * 1e7)), int(round(lon * 1e7)), rel_alt, vn, ve, -vu, an, ae, -au, 0.0, 0.0))
        self.tracked[drone.id].targets_sent += 1

    # --- telemetry -----------------------------------------------------------------------------------------

    def on_message(self, ctl: FlightHost, drone: FlownDrone, msg: Message) -> bool:
        """Handle what a real vehicle's telemetry means; True when the controller's own handling is to be skipped."""
        kind = msg.get_type()
        if kind == "WIND" and msg.speed == 0 and msg.direction == -180:
            # ArduCopter without a wind estimate (no EK3 drag fusion) reports this in any wind (SITL, measured):
            # it is not calm air, and learning it as calm replans routes into the real wind.
            return True
        clock = ctl.clock
        if not isinstance(clock, VehicleClock) or clock.t0_step is None:
            return kind in ("GLOBAL_POSITION_INT", "BATTERY_STATUS")
        if kind == "SIM_STATE":
            # The simulator's own truth (ArduPilot SITL only): lat_int/lon_int degE7, alt metres AMSL.
            if drone.was_airborne and not drone.ended:
                self.separation.truth(drone.id, clock.time_s(), ctl.world.frame.geo_to_local_m(
                    msg.lat_int / 1e7, msg.lon_int / 1e7, float(msg.alt)))
            return True
        if kind == "GLOBAL_POSITION_INT":
            self._on_position(ctl, drone, msg)
            return True
        if kind in ("MISSION_CURRENT", "MISSION_ITEM_REACHED") and drone.state == "flying":
            self._set_current_item(ctl, drone)
            return True
        if kind == "BATTERY_STATUS":
            self._on_battery(ctl, drone, msg)
            return True
        return False

    def _on_position(self, ctl: FlightHost, drone: FlownDrone, msg: Message) -> None:
        clock = ctl.clock
        assert isinstance(clock, VehicleClock)
        t = drone.telemetry
        if t.lat_deg is None or t.lon_deg is None or t.alt_m is None:
            return
        frame = ctl.world.frame
        pos = frame.geo_to_local_m(t.lat_deg, t.lon_deg, t.alt_m)
        t_s = clock.vehicle_time_s(msg.time_boot_ms, drone.id)
        step = math.floor(t_s / ctl.step_s + 1e-9)
        airborne = t.airborne or (t.relative_alt_m or 0.0) > 0.5
        drone.was_airborne = drone.was_airborne or airborne
        if not airborne:
            return
        self.separation.estimate(drone.id, t_s, pos)
        cell = frame.local_m_to_cell(*pos)
        if drone.state == "landing":
            return  # its route is flown: the descent is not part of its path (nor of its length in the report)
        if step not in drone.track.cells:
            drone.track.record(step, cell, None)  # the cell it is in as each step begins
        trajectory = self.trajectory_of(ctl, drone)
        route = drone.flying
        if (trajectory is None or route is None or drone.state != "flying" or drone.deviation is not None
                or ctl.paused):
            return
        tracked = self.tracked[drone.id]
        goal_m = ctl.world.frame.cell_to_local_m(route.end.cell)
        tracked.planned_arrival_s = route.end.step * ctl.step_s
        if tracked.arrival_s is None and math.hypot(pos[0] - goal_m[0], pos[1] - goal_m[1]) <= AT_START_HORIZONTAL_M \
                and abs(pos[2] - goal_m[2]) <= AT_START_VERTICAL_M and t_s >= route.start.step * ctl.step_s:
            tracked.arrival_s = t_s
        if not route.start.step * ctl.step_s <= t_s <= route.end.step * ctl.step_s:
            return  # before its start it holds at the start cell; from its last step on it lands
        err = conformance.error(pos, trajectory.at(t_s))
        if not tracked.judge.observe(t_s, err):
            return
        fuel = drone.track.last_fuel
        observed = RouteStep(step, cell, fuel if fuel is not None else route.steps[
            max(0, min(len(route.steps) - 1, step - route.start.step))].fuel)
        planned = route.cell_at(step) or route.end.cell
        ctl.act(ctl.core.trajectory_deviation(
            drone.id, observed, f"{err.horizontal_m:.1f} m off its trajectory horizontally, {err.vertical_m:.1f} m "
            f"vertically, {err.lateness_s:+.1f} s late at step {step}", planned))

    def fuel_of(self, ctl: FlightHost, drone: FlownDrone) -> float | None:
        """Fuel units by the mission's battery map, counted from the reading at the drone's start step (the plan
        starts with a full tank there; the takeoff and the wait at the start cell are not in the plan)."""
        t = drone.telemetry
        route = drone.flying
        if route is None or ctl.clock.step() < route.start.step:
            return None
        tracked = self.tracked[drone.id]
        battery = self.battery or BatteryMap(mah_per_unit=100.0)
        capacity = ctl.world.fuel.capacity
        if battery.mah_per_unit is not None and t.current_consumed_mah is not None and t.current_consumed_mah >= 0:
            if tracked.consumed_at_t0_mah is None:
                tracked.consumed_at_t0_mah = float(t.current_consumed_mah)
            return capacity - (t.current_consumed_mah - tracked.consumed_at_t0_mah) / battery.mah_per_unit
        if battery.percent_per_unit is not None and t.battery_remaining_pct is not None \
                and t.battery_remaining_pct >= 0:
            if tracked.remaining_at_t0_pct is None:
                tracked.remaining_at_t0_pct = float(t.battery_remaining_pct)
            return capacity - (tracked.remaining_at_t0_pct - t.battery_remaining_pct) / battery.percent_per_unit
        return None

    def _on_battery(self, ctl: FlightHost, drone: FlownDrone, msg: Message) -> None:
        fuel = self.fuel_of(ctl, drone)
        if fuel is None:
            return
        step = ctl.clock.step()
        route = drone.flying
        if route is None or drone.state != "flying" or step > route.end.step:
            return  # the plan ends at the goal cell: the landing's burn is not in it
        drone.track.record(step, None, fuel)
        planned = route.steps[max(0, min(len(route.steps) - 1, step - route.start.step))].fuel
        tracked = self.tracked[drone.id]
        off = fuel - planned
        tracked.worst_fuel_error = max(tracked.worst_fuel_error, abs(off))
        tolerance = (self.battery or BatteryMap(mah_per_unit=100.0)).tolerance
        if abs(off) > tolerance and not tracked.fuel_off_plan:
            tracked.fuel_off_plan = True
            _note(ctl, "fuel", drone.id, f"battery says fuel {fuel:.2f}, the plan {planned:.2f} at step {step} "
                  f"(tolerance {tolerance:g})")
        elif abs(off) <= tolerance:
            tracked.fuel_off_plan = False

    # --- report --------------------------------------------------------------------------------------------

    def report(self) -> dict[str, object]:
        per_drone = {}
        for name, tracked in self.tracked.items():
            judge = tracked.judge
            per_drone[name] = {"worst_horizontal_m": round(judge.worst_horizontal_m, 2),
                               "median_horizontal_m": round(judge.percentile_horizontal_m(0.5), 2),
                               "p90_horizontal_m": round(judge.percentile_horizontal_m(0.9), 2),
                               "worst_vertical_m": round(judge.worst_vertical_m, 2),
                               "worst_lateness_s": round(judge.worst_lateness_s, 2),
                               "worst_fuel_error": round(tracked.worst_fuel_error, 3),
                               "samples": judge.samples, "targets_sent": tracked.targets_sent,
                               "arrival_s": round(tracked.arrival_s, 2) if tracked.arrival_s is not None else None,
                               "planned_arrival_s": tracked.planned_arrival_s,
                               "limits": tracked.limits}
        return {"tolerance": {"horizontal_m": conformance.HORIZONTAL_TOLERANCE_M,
                              "vertical_m": conformance.VERTICAL_TOLERANCE_M, "raise_s": conformance.RAISE_S},
                "speedup": round(self.speedup_s, 3), "vehicles": per_drone, "separation": self.separation.report(),
                "sitl": {"endpoints": self.sitl.endpoints, "pids": self.sitl.pids(), "cpu_s": self.sitl.cpu_s(),
                         "workdir": str(self.sitl.workdir), "wind": self.sitl_wind} if self.sitl is not None else None}
