"""Bring-up against fake vehicles: streams (and fallback), readiness, launch, AUTO, verify."""

from __future__ import annotations

import asyncio
from collections.abc import Coroutine
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from groundctl import bringup, mission_client
from groundctl.errors import CommandFailed, MissionRejected, NotReady
from groundctl.telemetry import VehicleTelemetry
from planner.world.grid import Frame
from planner.world.route import Route, RouteStep
from planner.world.types import Cell
from tests.groundctl.fakes import FakeVehicle, memory_link


def run(coro: Coroutine[Any, Any, Any], timeout_s: float = 20.0) -> Any:
    async def guarded() -> Any:
        async with asyncio.timeout(timeout_s):
            return await coro
    return asyncio.run(guarded())


async def connected(vehicle: FakeVehicle) -> tuple[Any, VehicleTelemetry]:
    link = memory_link(vehicle)
    telemetry = VehicleTelemetry()
    telemetry.attach(link)
    await link.start(timer=False)
    await link.wait_state("up", 1.0)
    return link, telemetry


def commands_sent(vehicle: FakeVehicle) -> list[tuple[int, float, float]]:
    return [(m.command, m.param1, m.param2) for m in vehicle.of_type("COMMAND_LONG")]


def test_request_streams_asks_for_each_message_at_its_rate() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link, _ = await connected(vehicle)
        accepted = await bringup.request_streams(link, rate_hz=5.0)
        asked = [(int(p1), p2) for cmd, p1, p2 in commands_sent(vehicle)
                 if cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL]
        assert asked == [(m, 200000.0) for m in bringup.STREAMED] + [(M.MAVLINK_MSG_ID_HOME_POSITION, 1e6)]
        assert all(accepted.values()) and len(accepted) == len(asked)
        await link.close()
    run(body())


def test_request_streams_falls_back_to_request_data_stream() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(command_results={M.MAV_CMD_SET_MESSAGE_INTERVAL: M.MAV_RESULT_UNSUPPORTED})
        link, _ = await connected(vehicle)
        accepted = await bringup.request_streams(link, rate_hz=4.0)
        await asyncio.sleep(0.01)
        streams = vehicle.of_type("REQUEST_DATA_STREAM")
        assert len(streams) == 5 and all(s.req_message_rate == 4 and s.start_stop == 1 for s in streams)
        assert all(accepted.values())
        assert len(commands_sent(vehicle)) == 1  # no point asking message by message after UNSUPPORTED
        await link.close()
    run(body())


def test_one_refused_message_is_recorded_not_fatal() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link, _ = await connected(vehicle)
        refuse = {M.MAVLINK_MSG_ID_WIND}
        original = vehicle._command

        def command(msg: Any) -> None:
            if msg.command == M.MAV_CMD_SET_MESSAGE_INTERVAL and int(msg.param1) in refuse:
                vehicle.send(vehicle.mav.command_ack_encode(msg.command, M.MAV_RESULT_DENIED, 0, 0, 255, 190))
                return
            original(msg)

        vehicle._command = command  # type: ignore[method-assign]
        accepted = await bringup.request_streams(link)
        assert accepted[M.MAVLINK_MSG_ID_WIND] is False
        assert sum(accepted.values()) == len(accepted) - 1
        await link.close()
    run(body())


def test_wait_ready_returns_once_ready_and_asks_for_home() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(send_home=False)
        link, telemetry = await connected(vehicle)
        loop = asyncio.get_running_loop()
        vehicle.send_ready_state(False)
        loop.call_later(0.05, vehicle.send_ready_state, True)
        await bringup.wait_ready(link, telemetry, timeout_s=3.0, home_request_period_s=0.1)
        assert telemetry.ready_to_arm and telemetry.home is not None
        home_asks = [c for c in commands_sent(vehicle) if c[0] == M.MAV_CMD_REQUEST_MESSAGE]
        assert home_asks and home_asks[0][1] == M.MAVLINK_MSG_ID_HOME_POSITION
        await link.close()
    run(body())


def test_wait_ready_times_out_with_reasons() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(send_home=False,
                              command_results={M.MAV_CMD_REQUEST_MESSAGE: M.MAV_RESULT_DENIED})
        link, telemetry = await connected(vehicle)
        vehicle.send_ready_state(False)
        with pytest.raises(NotReady) as info:
            await bringup.wait_ready(link, telemetry, timeout_s=0.3)
        assert any("GPS fix type 1" in r for r in info.value.reasons)
        assert any("HOME_POSITION" in r for r in info.value.reasons)
        await link.close()
    run(body())


def test_launch_is_guided_arm_takeoff_in_that_order() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link, telemetry = await connected(vehicle)
        await bringup.launch(link, telemetry, takeoff_alt_m=7.5, speed_m_s=10.0)
        sent = [m for m in vehicle.of_type("COMMAND_LONG")]
        assert [m.command for m in sent] == [M.MAV_CMD_DO_SET_MODE, M.MAV_CMD_COMPONENT_ARM_DISARM,
                                             M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_DO_CHANGE_SPEED]
        assert (sent[0].param1, sent[0].param2) == (1, 4) and sent[1].param1 == 1 and sent[2].param7 == 7.5
        await bringup.start_auto(link)
        assert vehicle.custom_mode == 3
        await link.close()
    run(body())


def test_refused_arm_stops_the_launch() -> None:
    async def body() -> None:
        refuse = {M.MAV_CMD_COMPONENT_ARM_DISARM: M.MAV_RESULT_TEMPORARILY_REJECTED}
        vehicle = FakeVehicle(command_results=refuse)
        link, telemetry = await connected(vehicle)
        with pytest.raises(CommandFailed) as info:
            await bringup.launch(link, telemetry, takeoff_alt_m=5.0)
        assert info.value.result == M.MAV_RESULT_TEMPORARILY_REJECTED
        assert M.MAV_CMD_NAV_TAKEOFF not in [c[0] for c in commands_sent(vehicle)]
        await link.close()
    run(body())


def _items() -> list[mission_client.MissionItem]:
    steps = (RouteStep(0, Cell(0, 0, 1), 10.0), RouteStep(1, Cell(1, 0, 1), 9.0, action=(1, 0, 0), burn=1.0))
    return mission_client.route_to_items(Route(steps), Frame())


def test_upload_verified_accepts_ardupilot_rewrites_and_rejects_real_differences() -> None:
    async def body() -> None:
        good = FakeVehicle(ardupilot_rewrites=True)
        link, _ = await connected(good)
        await bringup.upload_verified(link, _items())
        await link.close()
        bad = FakeVehicle(corrupt_download=True)
        link, _ = await connected(bad)
        with pytest.raises(MissionRejected) as info:
            await bringup.upload_verified(link, _items())
        assert info.value.operation == "verify" and "alt" in info.value.detail
        assert len(bad.of_type("MISSION_COUNT")) == 2  # retried once
        await link.close()
    run(body())
