"""``groundctl resume MISSION``: take over a fleet whose ground station died mid-flight and land everyone safely.

Only the vehicles know the truth now, so it comes from them: each vehicle's link, its telemetry (armed,
mode, landed state, position) and its own mission (downloaded). A vehicle flying AUTO on a mission that ends
in NAV_LAND at its drone's goal is left to finish it (it lands there); any other airborne vehicle is told to
LAND where it is. The command returns when every vehicle is on the ground (exit 0), or at the timeout
(exit 1), with one line per vehicle.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl import bringup, commands, mission_client
from groundctl.errors import GroundctlError
from groundctl.link import VehicleLink
from groundctl.signing import key_for
from groundctl.telemetry import VehicleTelemetry
from planner.missionfile.model import DroneSpec, Mission

AUTO = commands.COPTER_MODES["AUTO"]
UP_TIMEOUT_S = 15.0
GOAL_TOLERANCE_M = 2.0
"""A mission's final NAV_LAND counts as the drone's goal within this horizontal distance of the goal cell's
centre (the items carry 1e-7 degree integers)."""
STREAMS = (mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
           mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT)


@dataclass
class Resumed:
    """What became of one vehicle."""

    drone: str
    action: str
    """on the ground, finishing its mission, landing, unreachable."""
    landed: bool = False
    detail: str = ""


def _on_ground(telemetry: VehicleTelemetry) -> bool:
    """Landed (EXTENDED_SYS_STATE) or disarmed, by a HEARTBEAT that has come."""
    landed = telemetry.landed_state == mavlink2.MAV_LANDED_STATE_ON_GROUND
    return telemetry.custom_mode is not None and (landed or not telemetry.armed)


def _lands_at_goal(items: list[mission_client.MissionItem], mission: Mission, drone: DroneSpec) -> bool:
    if len(items) < 2 or items[-1].command != mavlink2.MAV_CMD_NAV_LAND:
        return False
    frame = mission.world.frame
    goal_e, goal_n, _ = frame.cell_to_local_m(drone.goal)
    east_m, north_m, _ = frame.geo_to_local_m(items[-1].x / 1e7, items[-1].y / 1e7, frame.origin_alt_m)
    return bool(((east_m - goal_e) ** 2 + (north_m - goal_n) ** 2) ** 0.5 <= GOAL_TOLERANCE_M)


async def _take_over(link: VehicleLink, telemetry: VehicleTelemetry, mission: Mission, drone: DroneSpec,
                     emit: Callable[[str], None]) -> Resumed:
    try:
        await link.start()
        await link.wait_state("up", UP_TIMEOUT_S)
        await bringup.request_streams(link, 2.0, STREAMS)
        deadline = time.monotonic() + 5.0
        while telemetry.landed_state is None and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        if _on_ground(telemetry):
            return Resumed(drone.id, "on the ground", True)
        items = await mission_client.download(link)
        if telemetry.custom_mode == AUTO and _lands_at_goal(items, mission, drone):
            emit(f"{drone.id}: flying its own mission to its goal (item {telemetry.mission_seq} of "
                 f"{len(items) - 1}): left to finish it")
            return Resumed(drone.id, "finishing its mission")
        await commands.land(link)
        emit(f"{drone.id}: airborne without a mission to its goal: LAND where it is")
        return Resumed(drone.id, "landing")
    except GroundctlError as exc:
        return Resumed(drone.id, "unreachable", detail=str(exc))


async def resume_fleet(mission: Mission, *, timeout_s: float = 600.0, signing_keys: Mapping[str, bytes] = {},
                       emit: Callable[[str], None] = print) -> list[Resumed]:
    """Reconnect to every drone of ``mission`` (all must have endpoints), and see each one to the ground."""
    links = {d.id: VehicleLink(d.endpoint or "", name=d.id, signing_key=key_for(signing_keys, d.id))
             for d in mission.drones}
    telemetry = {d.id: VehicleTelemetry() for d in mission.drones}
    for drone_id, link in links.items():
        telemetry[drone_id].attach(link)
    try:
        outcomes = list(await asyncio.gather(*(_take_over(links[d.id], telemetry[d.id], mission, d, emit)
                                               for d in mission.drones)))
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for outcome in outcomes:
                if not outcome.landed and outcome.action != "unreachable" and _on_ground(telemetry[outcome.drone]):
                    outcome.landed = True
                    emit(f"{outcome.drone}: on the ground")
            if all(o.landed or o.action == "unreachable" for o in outcomes):
                break
            await asyncio.sleep(0.2)
        return outcomes
    finally:
        for link in links.values():
            await link.close()
