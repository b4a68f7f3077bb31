"""command_long retries and results, mode/arm helpers, message intervals and parameters, on fake vehicles."""

from __future__ import annotations

import asyncio
from collections.abc import Coroutine
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from groundctl import commands
from groundctl.errors import CommandFailed, LinkTimeout, ParamRejected
from tests.groundctl.fakes import FakeVehicle, memory_link


def run(coro: Coroutine[Any, Any, Any], timeout_s: float = 20.0) -> Any:
    async def guarded() -> Any:
        async with asyncio.timeout(timeout_s):
            return await coro
    return asyncio.run(guarded())


async def connected(vehicle: FakeVehicle, **kwargs: Any) -> Any:
    link = memory_link(vehicle, **kwargs)
    await link.start(timer=False)
    await link.wait_state("up", 1.0)
    return link


def sent_commands(vehicle: FakeVehicle, cmd: int) -> list[Any]:
    return [m for m in vehicle.of_type("COMMAND_LONG") if m.command == cmd]


def test_mode_arm_takeoff_speed_reach_the_vehicle() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link = await connected(vehicle)
        await commands.set_mode(link, "GUIDED")
        assert vehicle.custom_mode == 4
        await commands.arm(link)
        assert vehicle.armed
        await commands.takeoff(link, 12.5)
        assert sent_commands(vehicle, M.MAV_CMD_NAV_TAKEOFF)[0].param7 == 12.5
        await commands.change_speed(link, 10.0)
        speed = sent_commands(vehicle, M.MAV_CMD_DO_CHANGE_SPEED)[0]
        assert (speed.param1, speed.param2, speed.param3) == (1, 10.0, -1)
        await commands.set_mode(link, 3)
        assert vehicle.custom_mode == 3
        await commands.land(link)
        assert vehicle.custom_mode == 9
        await commands.rtl(link)
        assert vehicle.custom_mode == 6
        await commands.disarm(link)
        assert not vehicle.armed
        mode_cmd = sent_commands(vehicle, M.MAV_CMD_DO_SET_MODE)[0]
        assert (mode_cmd.param1, mode_cmd.param2) == (1, 4)
        assert mode_cmd.target_system == 1 and mode_cmd.target_component == 1
        await link.close()
    run(body())


def test_refusal_raises_command_failed_with_result_and_statustext() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(command_results={M.MAV_CMD_COMPONENT_ARM_DISARM: M.MAV_RESULT_FAILED})
        link = await connected(vehicle)
        with pytest.raises(CommandFailed) as info:
            await commands.arm(link)
        err = info.value
        assert (err.command, err.result) == (M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_RESULT_FAILED)
        assert err.result_name == "MAV_RESULT_FAILED" and err.command_name == "MAV_CMD_COMPONENT_ARM_DISARM"
        assert "PreArm" in err.statustext
        assert len(sent_commands(vehicle, M.MAV_CMD_COMPONENT_ARM_DISARM)) == 1  # a refusal is not retried
        await link.close()
    run(body())


def test_resend_on_lost_ack_increments_confirmation() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link = await connected(vehicle)
        drops = iter([True, True, False])
        link.transport.peer.drop = lambda data, direction: direction == "up" and next(drops, False)
        await commands.command_long(link, M.MAV_CMD_DO_SET_MODE, (1, 5), timeout_s=0.05)
        assert vehicle.confirmations == [(M.MAV_CMD_DO_SET_MODE, 2)]
        assert vehicle.custom_mode == 5
        await link.close()
    run(body())


def test_unanswered_command_times_out_after_retries() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(silent_cmds={M.MAV_CMD_NAV_TAKEOFF})
        link = await connected(vehicle)
        with pytest.raises(LinkTimeout):
            await commands.command_long(link, M.MAV_CMD_NAV_TAKEOFF, (), retries=3, timeout_s=0.03)
        assert [c for _, c in vehicle.confirmations] == [0, 1, 2, 3]
        await link.close()
    run(body())


def test_in_progress_waits_for_the_final_result() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(in_progress={M.MAV_CMD_NAV_TAKEOFF})
        link = await connected(vehicle)
        ack = await commands.command_long(link, M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 5))
        assert ack.result == M.MAV_RESULT_ACCEPTED
        assert len(sent_commands(vehicle, M.MAV_CMD_NAV_TAKEOFF)) == 1
        await link.close()
    run(body())


def test_concurrent_commands_on_one_link_do_not_take_each_others_acks() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(command_results={M.MAV_CMD_NAV_TAKEOFF: M.MAV_RESULT_DENIED})
        link = await connected(vehicle)
        results = await asyncio.gather(commands.set_mode(link, "GUIDED"), commands.takeoff(link, 5.0),
                                       commands.change_speed(link, 3.0), return_exceptions=True)
        assert results[0] is None and results[2] is None
        assert isinstance(results[1], CommandFailed) and results[1].result == M.MAV_RESULT_DENIED
        await link.close()
    run(body())


def test_set_message_interval_and_request_message() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link = await connected(vehicle)
        await commands.set_message_interval(link, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 4.0)
        await commands.set_message_interval(link, M.MAVLINK_MSG_ID_WIND, 0)
        sent = sent_commands(vehicle, M.MAV_CMD_SET_MESSAGE_INTERVAL)
        assert [(c.param1, c.param2) for c in sent] == [(33, 250000.0), (168, -1.0)]
        home = await commands.request_message(link, M.MAVLINK_MSG_ID_HOME_POSITION)
        assert home.get_type() == "HOME_POSITION" and home.latitude == vehicle.home[0]
        await link.close()
    run(body())


def test_param_set_get_and_rejection() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(read_only={"WPNAV_SPEED"})
        link = await connected(vehicle)
        assert await commands.param_set(link, "SIM_T0", 42.0) == 42.0
        assert vehicle.params["SIM_T0"] == 42.0
        assert await commands.param_get(link, "SIM_T0") == 42.0
        with pytest.raises(ParamRejected) as info:
            await commands.param_set(link, "WPNAV_SPEED", 500.0, timeout_s=0.1)
        assert info.value.got == 1000.0
        with pytest.raises(LinkTimeout):
            await commands.param_get(link, "NO_SUCH", retries=1, timeout_s=0.02)
        await link.close()
    run(body())


def test_param_set_survives_loss() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link = await connected(vehicle)
        drops = iter([True, False, True])  # the set is lost, then the echo is lost
        link.transport.peer.drop = lambda data, direction: next(drops, False)
        assert await commands.param_set(link, "SIM_T0", 7.0, timeout_s=0.05) == 7.0
        await link.close()
    run(body())
