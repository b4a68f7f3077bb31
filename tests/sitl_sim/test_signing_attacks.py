"""Signing end to end on the emulator's side: unsigned noise cannot take the telemetry away from a signed
ground station, a signed frame captured on one vehicle's link is refused by the others, forged timestamps
cannot lock a stream out, and every refused frame is counted (marked sitl)."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import pytest

from planner.missionfile.model import DroneSpec
from planner.world.types import Cell
from sitl_sim.mav import GUIDED, STABILIZE, mavlink
from tests.sitl_sim.helpers import Client, make_mission, running_emulator

pytestmark = pytest.mark.sitl
KEY = bytes(range(32))


def fleet3():
    return make_mission([DroneSpec(n, Cell(i, 1, 1), Cell(i, 5, 1)) for i, n in enumerate("abc")])


def test_unsigned_one_byte_datagrams_do_not_steal_the_telemetry(tmp_path: Path) -> None:
    with running_emulator(fleet3(), tmp_path, signing_key=KEY) as run:
        gcs = Client(run.base_port, signing_key=KEY)
        gcs.heartbeat()
        assert gcs.recv("HEARTBEAT", 2.0) is not None
        beats = 0
        next_heartbeat = time.monotonic()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as noise:
            end = time.monotonic() + 4.0
            while time.monotonic() < end:  # 25 Hz of unsigned one-byte datagrams from another port
                noise.sendto(b"\x00", ("127.0.0.1", run.base_port))
                if time.monotonic() >= next_heartbeat:  # the station heartbeats at 1 Hz, as groundctl does
                    gcs.heartbeat()
                    next_heartbeat += 1.0
                if gcs.recv("HEARTBEAT", 0.04) is not None:
                    beats += 1
        assert beats >= 3, beats  # 1 Hz heartbeats kept coming to the signed station
        gcs.close()


def test_a_signed_frame_replayed_to_another_vehicle_is_refused_and_counted(tmp_path: Path) -> None:
    with running_emulator(fleet3(), tmp_path, signing_key=KEY) as run:
        gcs1 = Client(run.base_port, signing_key=KEY)
        sent: list[bytes] = []
        original_write = gcs1.write
        gcs1.write = lambda data: (sent.append(bytes(data)), original_write(data))  # type: ignore[method-assign]
        ack = gcs1.command(0, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED  # broadcast, signed, to vehicle 1
        assert run.sim.vehicles[0].mode == GUIDED
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
            for frame in sent:
                attacker.sendto(frame, ("127.0.0.1", run.base_port + 2))  # to vehicle 3
                attacker.sendto(frame, ("127.0.0.1", run.base_port))  # and again to vehicle 1
            time.sleep(0.3)
        assert run.sim.vehicles[2].mode == STABILIZE
        assert run.sim.links[2].rejected >= len(sent) and run.sim.links[0].rejected >= len(sent)
        gcs1.close()


def test_a_forged_far_future_timestamp_does_not_lock_the_station_out(tmp_path: Path) -> None:
    with running_emulator(fleet3(), tmp_path, signing_key=KEY) as run:
        gcs = Client(run.base_port, signing_key=KEY)
        forger = mavlink.MAVLink(None, srcSystem=255, srcComponent=0)
        forger.signing.secret_key = bytes(32)  # the wrong key
        forger.signing.sign_outgoing = True
        forger.signing.link_id = gcs.mav.signing.link_id
        forger.signing.timestamp = 2**48 - 10
        msg = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
        gcs.mav.srcComponent = 0
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
            attacker.sendto(bytes(msg.pack(forger)), ("127.0.0.1", run.base_port))
        time.sleep(0.2)
        gcs.mav.srcComponent = 0
        ack = gcs.command(1, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        gcs.close()
