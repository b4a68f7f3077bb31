"""Mission protocol client against scripted fake vehicles: order, repeats, loss, refusals, download."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Coroutine
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from groundctl import mission_client
from groundctl.errors import LinkTimeout, MissionRejected
from groundctl.mission_client import MissionItem, items_equivalent, mission_differences, route_to_items
from planner.world.grid import Frame
from planner.world.route import Route, RouteStep
from planner.world.types import WAIT, Cell
from tests.groundctl.fakes import FakeVehicle, memory_link

FAST = {"timeout_s": 0.2, "item_timeout_s": 0.05}
"""Short protocol timeouts so the loss tests stay quick (the fakes answer at once)."""


def run(coro: Coroutine[Any, Any, Any], timeout_s: float = 20.0) -> Any:
    async def guarded() -> Any:
        async with asyncio.timeout(timeout_s):
            return await coro
    return asyncio.run(guarded())


def sample_route() -> Route:
    cells = [Cell(1, 1, 2), Cell(2, 1, 2), Cell(2, 1, 2), Cell(3, 2, 3), Cell(4, 3, 3)]
    steps = [RouteStep(10, cells[0], 20.0)]
    for i, cell in enumerate(cells[1:], start=1):
        action = WAIT if cell == cells[i - 1] else (cell[0] - cells[i - 1][0], cell[1] - cells[i - 1][1],
                                                   cell[2] - cells[i - 1][2])
        steps.append(RouteStep(10 + i, cell, 20.0 - i, action=action, burn=1.0))
    return Route(tuple(steps))


FRAME = Frame(origin_lat_deg=47.0, origin_lon_deg=8.0, origin_alt_m=400.0, cell_m=10.0, cell_up_m=5.0)


async def connected(vehicle: FakeVehicle, **kwargs: Any) -> Any:
    link = memory_link(vehicle, **kwargs)
    await link.start(timer=False)
    await link.wait_state("up", 1.0)
    return link


# --- route_to_items -------------------------------------------------------------------------------

def test_route_to_items_layout() -> None:
    route = sample_route()
    items = route_to_items(route, FRAME, step_s=2.0)
    assert [it.seq for it in items] == list(range(len(route.steps) + 2))
    assert [it.command for it in items] == [M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF] + \
        [M.MAV_CMD_NAV_WAYPOINT] * 4 + [M.MAV_CMD_NAV_LAND]
    home = items[0]
    lat0, lon0, _ = FRAME.cell_to_geo(Cell(1, 1, 2))
    assert home.frame == M.MAV_FRAME_GLOBAL and home.z == 400.0
    assert (home.x, home.y) == (round(lat0 * 1e7), round(lon0 * 1e7))
    takeoff = items[1]
    assert takeoff.frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert math.isclose(takeoff.z, 2.5 * 5.0)  # centre of z=2 above the ground under the start cell
    assert [it.param1 for it in items[2:6]] == [0.0, 2.0, 0.0, 0.0]  # the wait holds one step
    for item, step in zip(items[2:6], route.steps[1:], strict=True):
        assert FRAME.geo_to_cell(item.lat_deg, item.lon_deg, item.z + 400.0) == step.cell
    land = items[-1]
    assert FRAME.geo_to_cell(land.lat_deg, land.lon_deg, 400.0)[:2] == (4, 3)


def test_items_equivalent_tolerates_ardupilot_rewrites_only() -> None:
    items = route_to_items(sample_route(), FRAME)
    rewritten = [MissionItem(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, x=1, y=2, z=3.0)] + [
        MissionItem(it.seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, it.command, it.param1, x=it.x + 1, y=it.y,
                    z=it.z + 0.001) for it in items[1:]]
    assert items_equivalent(items, rewritten)
    moved = list(rewritten)
    m3 = moved[3]
    moved[3] = MissionItem(3, m3.frame, m3.command, x=m3.x + 500, y=m3.y, z=m3.z)
    problems = mission_differences(items, moved)
    assert len(problems) == 2 and problems[0].startswith("item 3: position")  # position and the lost hold
    assert not items_equivalent(items, rewritten[:-1])


# --- upload ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("knobs", [{}, {"reorder": True}, {"old_requests": True},
                                   {"reorder": True, "old_requests": True}])
def test_upload_answers_every_request_in_any_order(knobs: dict[str, bool]) -> None:
    async def body() -> None:
        vehicle = FakeVehicle(**knobs)
        link = await connected(vehicle)
        items = route_to_items(sample_route(), FRAME)
        await mission_client.upload(link, items)
        assert [(m.seq, m.command) for m in vehicle.mission] == [(it.seq, it.command) for it in items]
        sent = vehicle.of_type("MISSION_ITEM_INT")
        assert len(sent) == len(items) + (1 if knobs.get("reorder") else 0)  # the repeated request answered
        assert all(m.frame == it.frame and m.x == it.x for m, it in zip(vehicle.mission, items, strict=True))
        await link.close()
    run(body())


class StaleTransferVehicle(FakeVehicle):
    """Misses the first MISSION_COUNT and finishes the older, 3-item transfer it was in with our items."""

    def handle(self, msg: Any) -> None:
        if msg.get_type() == "MISSION_COUNT" and not getattr(self, "stale_done", False):
            self.stale_done = True
            self._type = msg.mission_type
            self._incoming = [msg, None, None]  # item 0 came from the older upload
            self._incoming_count = 3
            self._order = [1, 2]
            self._request(1, self._type)
            return
        super().handle(msg)


def test_upload_restarts_when_the_vehicle_acks_another_transfer() -> None:
    async def body() -> None:
        vehicle = StaleTransferVehicle()
        link = await connected(vehicle)
        items = route_to_items(sample_route(), FRAME)
        await mission_client.upload(link, items, **FAST)
        assert len(vehicle.of_type("MISSION_COUNT")) == 2  # the early ACK was not taken for ours
        assert [(m.seq, m.command) for m in vehicle.mission] == [(it.seq, it.command) for it in items]
        await link.close()
    run(body())


def test_upload_survives_loss_and_download_compares() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(reorder=True)
        link = await connected(vehicle, loss=0.15, seed=3)
        items = route_to_items(sample_route(), FRAME)
        await mission_client.upload(link, items, **FAST)
        got = await mission_client.download(link, **FAST)
        assert got[1].frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT  # ArduPilot-style read-back
        assert items_equivalent(items, got), mission_differences(items, got)
        await link.close()
    run(body())


@pytest.mark.parametrize("code", [M.MAV_MISSION_NO_SPACE, M.MAV_MISSION_INVALID_SEQUENCE,
                                  M.MAV_MISSION_UNSUPPORTED_FRAME, M.MAV_MISSION_DENIED])
def test_upload_rejection_carries_the_result(code: int) -> None:
    async def body() -> None:
        vehicle = FakeVehicle(reject_upload=code)
        link = await connected(vehicle)
        with pytest.raises(MissionRejected) as info:
            await mission_client.upload(link, route_to_items(sample_route(), FRAME))
        assert info.value.result == code and info.value.operation == "upload"
        assert info.value.name == M.enums["MAV_MISSION_RESULT"][code].name
        assert vehicle.mission == []  # the old (empty) mission kept
        await link.close()
    run(body())


def test_one_refusal_starts_the_upload_over() -> None:
    """A single error ACK (ArduPilot's NO_SPACE just after boot, or a spoofed one) does not fail the upload."""
    async def body() -> None:
        vehicle = FakeVehicle(reject_upload=M.MAV_MISSION_ERROR)
        real_ack = vehicle._ack

        def once(result: int, *args: int) -> None:
            vehicle.reject_upload = None
            real_ack(result, *args)

        vehicle._ack = once  # type: ignore[method-assign]
        link = await connected(vehicle)
        items = route_to_items(sample_route(), FRAME)
        await mission_client.upload(link, items)
        assert len(vehicle.mission) == len(items)
        await link.close()
    run(body())


def test_upload_to_silent_vehicle_retries_then_times_out() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link = await connected(vehicle)
        lost: list[bytes] = []
        link.transport.peer.drop = lambda data, direction: direction == "up" and (lost.append(data) or True)
        with pytest.raises(LinkTimeout):
            await mission_client.upload(link, route_to_items(sample_route(), FRAME), timeout_s=0.02, retries=5)
        parser = M.MAVLink(None)
        kinds = [m.get_type() for data in lost for m in parser.parse_buffer(data) or ()]
        assert kinds.count("MISSION_COUNT") == 6  # the first COUNT plus five resends
        await link.close()
    run(body())


def test_upload_to_many_vehicles_in_parallel() -> None:
    async def body() -> None:
        vehicles = [FakeVehicle(sysid=i + 1, reorder=i % 2 == 1) for i in range(20)]
        links = [await connected(v) for v in vehicles]
        items = route_to_items(sample_route(), FRAME)
        vehicles[3].reject_upload = M.MAV_MISSION_NO_SPACE
        results = await mission_client.upload_many([(link, items) for link in links])
        assert [i for i, r in enumerate(results) if r is not None] == [3]
        assert isinstance(results[3], MissionRejected)
        vehicles[3].reject_upload = None
        await mission_client.upload(links[3], items)
        assert all(len(v.mission) == len(items) for v in vehicles)
        downloads = await asyncio.gather(*(mission_client.download(link) for link in links))
        assert all(items_equivalent(items, d) for d in downloads)
        for link in links:
            await link.close()
    run(body())


def test_download_accepts_old_float_mission_items() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(old_items=True)
        link = await connected(vehicle)
        items = route_to_items(sample_route(), FRAME)
        await mission_client.upload(link, items)
        got = await mission_client.download(link)
        # float32 degrees lose ~1e-7 deg: within the comparison's tolerance of a few units
        assert not mission_differences(items, got, pos_tol_e7=50)
        assert all(it.command == g.command for it, g in zip(items, got, strict=True))
        await link.close()
    run(body())


def test_fence_upload_keeps_its_mission_type() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link = await connected(vehicle)
        vertex = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
        fence = [MissionItem(i, M.MAV_FRAME_GLOBAL, vertex, 4.0, x=470000000 + i * 1000, y=80000000,
                             mission_type=mission_client.FENCE) for i in range(4)]
        await mission_client.upload(link, fence, mission_client.FENCE)
        assert all(m.mission_type == mission_client.FENCE for m in vehicle.mission)
        assert all(r.mission_type == mission_client.FENCE for r in vehicle.of_type("MISSION_COUNT"))
        got = await mission_client.download(link, mission_client.FENCE)
        assert [g.x for g in got] == [f.x for f in fence]
        with pytest.raises(ValueError):
            await mission_client.upload(link, fence, mission_client.MISSION)
        await link.close()
    run(body())


def test_empty_upload_and_clear() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link = await connected(vehicle)
        await mission_client.upload(link, route_to_items(sample_route(), FRAME))
        await mission_client.clear(link)
        assert vehicle.mission == []
        assert await mission_client.download(link) == []
        await mission_client.upload(link, [])
        await link.close()
    run(body())


def test_upload_checks_its_input() -> None:
    async def body() -> None:
        link = await connected(FakeVehicle())
        with pytest.raises(ValueError):
            await mission_client.upload(link, [MissionItem(1, 0, 16)])
        await link.close()
    run(body())


# --- set current ----------------------------------------------------------------------------------

def test_set_current_by_command_confirmed_by_mission_current() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link = await connected(vehicle)
        assert await mission_client.set_current(link, 4) is True
        assert vehicle.current_seq == 4
        assert vehicle.of_type("MISSION_SET_CURRENT") == []
        await link.close()
    run(body())


def test_set_current_falls_back_to_mission_set_current() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(support_mission_cmd_current=False)
        link = await connected(vehicle)
        assert await mission_client.set_current(link, 3) is True
        assert vehicle.current_seq == 3 and len(vehicle.of_type("MISSION_SET_CURRENT")) == 1
        await link.close()
    run(body())


def test_set_current_refused_is_mission_rejected() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(command_results={M.MAV_CMD_DO_SET_MISSION_CURRENT: M.MAV_RESULT_DENIED})
        link = await connected(vehicle)
        with pytest.raises(MissionRejected) as info:
            await mission_client.set_current(link, 99)
        assert info.value.operation == "set_current" and info.value.result == M.MAV_RESULT_DENIED
        await link.close()
    run(body())
