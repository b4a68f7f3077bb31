"""Fly vehicle 1 of a mission on a running ``sitl-sim`` with plain pymavlink, then read the referee.

    sitl-sim missions/fleet5.yaml &                 # one UDP port per vehicle from 14560
    python -m sitl_sim.examples.fly_one missions/fleet5.yaml --port 14560 \
        --summary sitl_sim_summary.json

It plans the drone's route with the planner (the known world), uploads it as the documented mission
(home, NAV_TAKEOFF, one NAV_WAYPOINT per route step, NAV_LAND), waits until the vehicle is ready to arm,
switches to GUIDED, arms, switches to AUTO, follows MISSION_ITEM_REACHED until it has landed, and prints
the referee's summary for the drone. See docs/emulator.md.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ["MAVLINK20"] = "1"  # before pymavlink is imported: MAVLink 2, like the emulator

from collections.abc import Sequence
from dataclasses import dataclass

import click
from pymavlink import mavutil  # noqa: E402

from planner.missionfile.loader import load_mission  # noqa: E402
from planner.search.astar import plan_route  # noqa: E402
from planner.world.route import Route, RouteQuery  # noqa: E402
from planner.world.types import WAIT, Cell  # noqa: E402
from sitl_sim.command_line import read_command_line

GUIDED, AUTO = 4, 3
mavlink = mavutil.mavlink


class FlyError(RuntimeError):
    """A step of the flight did not happen in time."""


def mission_items(route: Route, frame: Any, start: Cell, goal: Cell, step_s: float) -> list[Any]:
    """The documented upload for a planned route (relative altitudes, frame 6)."""
    items: list[Any] = []

    def add(command: int, cell: Cell, hold_s: float = 0.0, on_ground: bool = False) -> None:
        lat, lon, alt = frame.cell_to_geo(cell)
        rel = 0.0 if on_ground else alt - frame.origin_alt_m
        items.append(
            mavlink.MAVLink_mission_item_int_message(
                0,
                0,
                len(items),
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                command,
                0,
                1,
                hold_s,
                0,
                0,
                0,
                round(lat * 1e7),
                round(lon * 1e7),
                rel,
                mavlink.MAV_MISSION_TYPE_MISSION,
            )
        )

    add(mavlink.MAV_CMD_NAV_WAYPOINT, start, on_ground=True)  # item 0: home (the vehicle overwrites it)
    add(mavlink.MAV_CMD_NAV_TAKEOFF, start)  # climbs to the start cell
    for step in route.steps[1:]:
        add(mavlink.MAV_CMD_NAV_WAYPOINT, step.cell, hold_s=step_s if step.action == WAIT else 0.0)
    add(mavlink.MAV_CMD_NAV_LAND, goal, on_ground=True)
    return items


def upload(conn: Any, items: list[Any], timeout_s: float = 30.0) -> None:
    """Mission upload with the ground station's retries (repeat the last message on silence)."""
    last: Any = mavlink.MAVLink_mission_count_message(conn.target_system, 1, len(items), 0)
    conn.mav.send(last)
    sent_at = deadline = time.monotonic()
    deadline += timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(
            type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True, timeout=0.2
        )
        if msg is None:
            if time.monotonic() - sent_at > 1.0:
                conn.mav.send(last)
                sent_at = time.monotonic()
            continue
        if msg.get_type() == "MISSION_ACK":
            if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                raise FlyError(f"mission refused: {msg.type}")
            return
        last = items[msg.seq]
        last.target_system, last.target_component = conn.target_system, 1
        conn.mav.send(last)
        sent_at = time.monotonic()
    raise FlyError("mission upload timed out")


def command(conn: Any, cmd: int, *params: float, tries: int = 5) -> int:
    """COMMAND_LONG until its COMMAND_ACK; the MAV_RESULT."""
    p = [*params, *([0.0] * (7 - len(params)))]
    for attempt in range(tries):
        conn.mav.command_long_send(conn.target_system, 1, cmd, attempt, *p)
        ack = conn.recv_match(
            type="COMMAND_ACK", blocking=True, timeout=1.0, condition=f"COMMAND_ACK.command=={cmd}"
        )
        if ack is not None:
            return int(ack.result)
    raise FlyError(f"no COMMAND_ACK for command {cmd}")


def wait_ready(conn: Any, timeout_s: float = 60.0) -> None:
    """Until SYS_STATUS has the prearm-check health bit (GPS fix, EKF, home)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        command(conn, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_SYS_STATUS)
        msg = conn.recv_match(type="SYS_STATUS", blocking=True, timeout=1.0)
        if msg is not None and msg.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK:
            return
    raise FlyError("vehicle never became ready to arm")


def fly(
    mission_path: str, port: int, summary: Path, drone_index: int = 0, timeout_s: float = 600.0
) -> dict[str, Any]:
    """Plan, upload, arm and fly one drone; return its entry of the referee's summary."""
    mission = load_mission(mission_path)
    world, drone = mission.world, mission.drones[drone_index]
    result = plan_route(
        world,
        RouteQuery(
            Cell(*drone.start),
            Cell(*drone.goal),
            drone.start_step,
            horizon=mission.options.horizon,
            objective=mission.options.objective,
        ),
    )
    if result.route is None:
        raise FlyError(f"no route for {drone.id}: {result.infeasible}")
    route = result.route
    print(f"{drone.id}: planned {route.length} steps, fuel {route.fuel_burned:g}")
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)  # say hello first
    if conn.wait_heartbeat(timeout=10) is None:
        raise FlyError(f"no HEARTBEAT on port {port}")
    items = mission_items(route, world.frame, Cell(*drone.start), Cell(*drone.goal), mission.options.step_s)
    upload(conn, items)
    print(f"{drone.id}: uploaded {len(items)} items")
    wait_ready(conn)
    for what, result_code in (
        ("GUIDED", command(conn, mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED)),
        ("arm", command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)),
        ("AUTO", command(conn, mavlink.MAV_CMD_DO_SET_MODE, 1, AUTO)),
    ):
        if result_code != mavlink.MAV_RESULT_ACCEPTED:
            raise FlyError(f"{what} refused (MAV_RESULT {result_code})")
    print(f"{drone.id}: flying in AUTO")
    last_item = len(items) - 1
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=["MISSION_ITEM_REACHED", "STATUSTEXT"], blocking=True, timeout=1.0)
        if msg is None:
            continue
        if msg.get_type() == "STATUSTEXT":
            print(f"{drone.id}: {msg.text}")
            if msg.text.startswith("Crash"):
                break
        elif msg.seq == last_item:
            print(f"{drone.id}: landed")
            break
    time.sleep(0.5)  # the summary is rewritten within a step of the landing
    data = json.loads(summary.read_text())
    return {"counts": data["counts"], "vehicle": data["vehicles"][drone.id]}


@dataclass(frozen=True)
class FlyOneOptions:
    """The command line, as click read it."""

    mission: str
    port: int
    summary: Path


def parse_command_line(argv: Sequence[str] | None = None) -> FlyOneOptions:
    """Read ``argv`` (None: the process's arguments); a usage error exits 2 with one line, --help exits 0."""
    context: dict[str, object] = {"help_option_names": ["-h", "--help"]}

    @click.command(help=__doc__, context_settings=context)
    @click.argument("mission")
    @click.option("--port", type=int, default=14560, show_default=True,
                  help="the UDP port of vehicle 1 (sitl-sim --base-port)")
    @click.option("--summary", type=click.Path(path_type=Path), default=Path("sitl_sim_summary.json"),
                  show_default=True)
    def read(mission: str, port: int, summary: Path) -> FlyOneOptions:
        return FlyOneOptions(mission, port, summary)

    return read_command_line(read, argv, "python -m sitl_sim.examples.fly_one", FlyOneOptions)


def main(argv: list[str] | None = None) -> int:
    args = parse_command_line(argv)
    try:
        result = fly(args.mission, args.port, args.summary)
    except FlyError as exc:
        print(f"fly_one: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(result, indent=1))
    return 0 if result["vehicle"]["state"] == "arrived" else 1


if __name__ == "__main__":
    sys.exit(main())
