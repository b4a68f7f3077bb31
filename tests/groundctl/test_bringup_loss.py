"""Bring-up through 50% datagram loss each way: every vehicle of fleet5 answers its stream requests and is
ready to arm (marked sitl)."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from groundctl import bringup
from groundctl.emulator import EmulatorProcess
from groundctl.errors import GroundctlError
from groundctl.link import VehicleLink
from groundctl.telemetry import VehicleTelemetry

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.timeout(180)]
READINESS = (M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_GPS_RAW_INT, M.MAVLINK_MSG_ID_EKF_STATUS_REPORT)


@pytest.mark.parametrize("seed", [1, 2])
def test_bring_up_completes_at_50_percent_loss(tmp_path: Path, seed: int) -> None:
    async def body() -> list[str]:
        emulator = EmulatorProcess(ROOT / "missions" / "fleet5.yaml", 5, rate=10.0, boot_s=0.3,
                                   extra_args=["--loss", "0.5", "--seed", str(seed)], workdir=tmp_path)
        async with emulator:
            async def one(index: int) -> str:
                link = VehicleLink(emulator.endpoints[index], target_system=index + 1)
                telemetry = VehicleTelemetry()
                telemetry.attach(link)
                try:
                    await link.start()
                    await link.wait_state("up", 15.0)
                    await bringup.request_streams(link, 2.0, READINESS)
                    await bringup.wait_ready(link, telemetry, 30.0)
                    return "ready"
                except GroundctlError as exc:
                    return f"failed: {exc}"
                finally:
                    await link.close()

            return list(await asyncio.gather(*(one(i) for i in range(5))))

    began = time.monotonic()
    outcomes = asyncio.run(body())
    print(f"seed {seed}: {outcomes.count('ready')}/5 ready at 50% loss in {time.monotonic() - began:.1f} s")
    assert outcomes == ["ready"] * 5, outcomes
