"""The fleet's links for the controller: bring-up, flight streams, MAVLink operations with endpoint timing.

The bundled emulator is reached over loopback, so its protocol timeouts are shorter than the spec's
defaults that real endpoints get (docs/flight.md).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Mapping
from functools import partial
from pathlib import Path
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl import bringup, commands, mission_client
from groundctl.ardupilot_flight import ArdupilotFleet
from groundctl.emulator import EmulatorProcess
from groundctl.errors import GroundctlError, LinkError, LinkTimeout
from groundctl.flight_actions import Action
from groundctl.link import Message, VehicleLink
from groundctl.mission_client import MissionItem
from groundctl.missionclock import MissionClock, TelemetryClock, one_way_latency_s
from groundctl.position_filter import PositionFilter
from groundctl.report import referee_counts
from groundctl.signing import key_for
from groundctl.telemetry import VehicleTelemetry
from groundctl.tlog import TlogWriter
from groundctl.tracking import DroneTrack
from groundctl.vehicle_runtime import DroneRuntime
from planner.missionfile.model import Mission
from planner.world.grid import World
from planner.world.types import Cell

READY_TIMEOUT_S = 60.0
UP_TIMEOUT_S = 15.0
STREAM_ATTEMPTS = 4
"""Stream requests are retried (each already resends 3 times): 20% loss must not fail a bring-up."""


# --- MAVLink operations with timeouts fitted to the endpoint ------------------------------------------------

LOOPBACK_TIMEOUTS = {"timeout_s": 0.4, "item_timeout_s": 0.1, "retries": 40}
"""Mission protocol timeouts towards the bundled emulator (loopback, sub-millisecond round trips): a lost
datagram costs 0.1 s instead of the spec's 0.25 s (1.5 s for COUNT and ACK). 40 consecutive silences end an
upload: at 50% loss each way 16 end one item wait in 100 (a 44-item route then rarely uploads), 41 end one
in 130,000. Real endpoints get the spec's defaults (groundctl.mission_client)."""
LOOPBACK_COMMAND = {"timeout_s": 0.3, "retries": 25}
"""COMMAND_LONG retry timing towards the emulator (real endpoints: 1 s, 3 retries). At 50% loss each way a
round trip succeeds one time in four: 11 sends fail a launch command one time in 24 (a drone then reaches
AUTO after its start step, behind its plan), 26 fail one in 1,800."""


async def set_mode(drone: DroneRuntime, mode: str) -> None:
    if not drone.fast:
        # A real vehicle flies its route in GUIDED, steered by the ground station (groundctl.ardupilot_flight).
        mode = "GUIDED" if mode == "AUTO" else mode
        await commands.set_mode(drone.link, mode)
        return
    await commands.command_long(drone.link, mavlink2.MAV_CMD_DO_SET_MODE,
                                (mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, commands.COPTER_MODES[mode]),
                                **LOOPBACK_COMMAND)  # type: ignore[arg-type]


async def arm(drone: DroneRuntime) -> None:
    if not drone.fast:
        await commands.arm(drone.link)
        return
    await commands.command_long(drone.link, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (1, 0),
                                **LOOPBACK_COMMAND)  # type: ignore[arg-type]


async def upload(drone: DroneRuntime, items: list[MissionItem]) -> None:
    await mission_client.upload(drone.link, items, **(LOOPBACK_TIMEOUTS if drone.fast else {}))  # type: ignore[arg-type]


async def set_current(drone: DroneRuntime, seq: int) -> None:
    timing = {"timeout_s": LOOPBACK_TIMEOUTS["timeout_s"], "retries": LOOPBACK_TIMEOUTS["retries"]}
    await mission_client.set_current(drone.link, seq, **(timing if drone.fast else {}))  # type: ignore[arg-type]


async def change_speed(drone: DroneRuntime, speed_m_s: float) -> None:
    """Best effort: the emulator flies one cell per step whatever it is told; a real copter needs it."""
    with contextlib.suppress(LinkError, GroundctlError):
        await commands.change_speed(drone.link, speed_m_s)


async def set_t0(drones: list[DroneRuntime], t0: int) -> None:
    """PARAM_SET SIM_T0 on every vehicle at once (it applies to the whole world; the first answer wins)."""
    async def one(drone: DroneRuntime) -> bool:
        try:
            await commands.param_set(drone.link, "SIM_T0", float(t0))
            return True
        except (LinkError, GroundctlError):
            return False

    pending = {asyncio.ensure_future(one(d)) for d in drones}
    try:
        while pending:
            done, pending = await asyncio.wait(pending, return_when=asyncio.FIRST_COMPLETED)
            if any(task.result() for task in done):
                return
    finally:
        for task in pending:
            task.cancel()
    raise GroundctlError("no vehicle accepted SIM_T0")


# --- links ------------------------------------------------------------------------------------------------


class BringUpEvents(Protocol):
    """The flight core's bring-up events (groundctl.flight_core.FlightCore); each returns the core's actions."""

    def brought_up(self, drone_id: str, link_name: str) -> list[Action]: ...

    def bring_up_failed(self, drone_id: str, why: str) -> list[Action]: ...


class LinkHost(Protocol):
    """What the link helpers need of the controller (groundctl.controller.FleetController)."""

    mission: Mission
    ardupilot: ArdupilotFleet | None
    use_emulator: bool
    emulator_args: tuple[str, ...]
    loss: float
    rate: float
    boot_s: float | None
    out_dir: Path
    signing_keys: Mapping[str, bytes]
    _emulator: object | None
    _tlog: TlogWriter | None
    referee_vehicles: dict[str, object]
    """The referee's record of each vehicle (its end state and cell), read from the emulator's summary."""

    @property
    def drones(self) -> dict[str, DroneRuntime]: ...

    @property
    def step_s(self) -> float: ...

    @property
    def world(self) -> World: ...

    @property
    def clock(self) -> MissionClock: ...

    @property
    def core(self) -> BringUpEvents: ...

    def act(self, actions: list[Action]) -> None: ...

    def _emit(self, kind: str, drone: str | None, message: str, **data: object) -> None: ...

    def on_message(self, drone: DroneRuntime, msg: Message) -> None: ...


class FleetLatency:
    """The fleet's one-way latency (``one_way_latency_s`` of every link's round trip), computed again only after a
    link measured a new round trip: the mission clock reads it for every stamped message (about 5,000 a second
    at 100 vehicles; a median over the fleet at each read was a third of the loop's time)."""

    def __init__(self) -> None:
        self._links: list[VehicleLink] = []
        self._one_way_s = 0.0
        self._stale = False

    def add(self, link: VehicleLink) -> None:
        self._links.append(link)
        link.round_trip_listeners.append(self._measured)

    def _measured(self) -> None:
        self._stale = True

    def __call__(self) -> float:
        if self._stale:
            self._stale = False
            self._one_way_s = one_way_latency_s(link.rtt_s for link in self._links)
        return self._one_way_s


async def open_links(ctl: LinkHost) -> None:
    """Start the emulator if needed, connect every vehicle, ask for its streams and wait until it is ready."""
    mission = ctl.mission
    endpoints: list[str | None] = [d.endpoint for d in mission.drones]
    if ctl.ardupilot is not None:
        ctl.ardupilot.start()  # the SITL instances, if the mission names a binary
    if ctl.use_emulator:
        extra = list(ctl.emulator_args) + (["--loss", repr(ctl.loss)] if ctl.loss > 0 else [])
        emulator = EmulatorProcess(mission.path, len(mission.drones), rate=ctl.rate, boot_s=ctl.boot_s,
                                   extra_args=extra, workdir=ctl.out_dir / "emulator",
                                   summary_path=ctl.out_dir / "referee.json")
        ctl._emulator = emulator
        emulator.start()
        await emulator.wait_heard()
        endpoints = [e or emulator.endpoints[i] for i, e in enumerate(endpoints)]
        ctl._emit("info", None, f"emulator up on {emulator.endpoints[0]} (+{len(endpoints) - 1})")
    latency = FleetLatency()
    if isinstance(ctl.clock, TelemetryClock):
        ctl.clock.use_latency(latency)
    for index, spec in enumerate(mission.drones):
        endpoint = endpoints[index]
        assert endpoint is not None
        link = VehicleLink(endpoint, name=spec.id, target_system=index + 1 if spec.endpoint is None else None,
                           tlog=ctl._tlog, signing_key=key_for(ctl.signing_keys, spec.id))
        latency.add(link)
        telemetry = VehicleTelemetry()
        telemetry.attach(link)
        PositionFilter.for_world(ctl.world.frame, ctl.step_s).attach(link)
        drone = DroneRuntime(spec, link, telemetry, Cell(*spec.goal), DroneTrack(spec.id))
        link.add_listener(partial(ctl.on_message, drone))
        ctl.drones[spec.id] = drone
    await asyncio.gather(*(_bring_up(ctl, d) for d in ctl.drones.values()))
    failed = [d.id for d in ctl.drones.values() if d.state == "failed"]
    if failed and ctl.ardupilot is not None:
        ctl.ardupilot.check_started()  # a SITL instance that exited says why (its log), not a bare timeout
    if len(failed) == len(ctl.drones):
        raise GroundctlError("no vehicle came up: " + ", ".join(failed))


async def _request(drone: DroneRuntime, rate_hz: float, messages: tuple[int, ...]) -> None:
    for attempt in range(STREAM_ATTEMPTS):
        try:
            await bringup.request_streams(drone.link, rate_hz, messages)
            return
        except LinkTimeout:
            if attempt + 1 == STREAM_ATTEMPTS:
                raise


async def _bring_up(ctl: LinkHost, drone: DroneRuntime) -> None:
    try:
        await drone.link.start()
        await drone.link.wait_state("up", UP_TIMEOUT_S)
        # Only what readiness needs for now: the flight streams start at launch, so that planning (a worker
        # thread) does not compete with 100 vehicles' telemetry for the interpreter.
        await _request(drone, 2.0, (mavlink2.MAVLINK_MSG_ID_SYS_STATUS, mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT,
                                    mavlink2.MAVLINK_MSG_ID_EKF_STATUS_REPORT))
        await bringup.wait_ready(drone.link, drone.telemetry, READY_TIMEOUT_S)
        ctl.act(ctl.core.brought_up(drone.id, drone.link.name))
    except (LinkError, GroundctlError) as exc:
        ctl.act(ctl.core.bring_up_failed(drone.id, str(exc)))


async def start_streams(ctl: LinkHost, drone: DroneRuntime) -> None:
    """The flight telemetry: position and battery at twice the step rate (every step seen, stamped), WIND
    at the step rate, the rest slowly (100 vehicles at 10 steps/s: about 5,400 messages a second)."""
    steps_hz = ctl.rate / ctl.step_s if ctl.use_emulator else 1.0 / ctl.step_s
    await _request(drone, max(2.0, 2.0 * steps_hz), (mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                                                    mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS))
    await _request(drone, max(1.0, steps_hz), (mavlink2.MAVLINK_MSG_ID_WIND, mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT))
    await _request(drone, max(2.0, min(steps_hz, 4.0)), (mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,))
    await _request(drone, 1.0, (mavlink2.MAVLINK_MSG_ID_SYS_STATUS, mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT,
                                mavlink2.MAVLINK_MSG_ID_EKF_STATUS_REPORT))


async def close_links(ctl: LinkHost) -> dict[str, object] | None:
    """Close every link, stop the emulator (it writes the referee summary) and return its counts."""
    for drone in ctl.drones.values():
        with contextlib.suppress(Exception):
            await drone.link.close()
    if ctl.ardupilot is not None:
        await ctl.ardupilot.stop()
    emulator = ctl._emulator
    if not isinstance(emulator, EmulatorProcess):
        return None
    await asyncio.to_thread(emulator.stop)
    try:
        summary = emulator.read_summary()
    except GroundctlError as exc:
        ctl._emit("error", None, str(exc))
        return None
    ctl.referee_vehicles = summary.get("vehicles", {})
    return referee_counts(summary)
