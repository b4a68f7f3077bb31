"""`groundctl fly` signs end to end: per-vehicle keys from a file, or a fleet-wide key from the environment;
the key never appears on a command line (marked sitl)."""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path

import pytest
from click.testing import CliRunner

from groundctl.cli import groundctl

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.timeout(240)]


def signed_frames(tlog: Path) -> tuple[int, int]:
    """(MAVLink 2 frames, of which signed) in a .tlog (8-byte timestamp before each frame)."""
    data = tlog.read_bytes()
    total = signed = i = 0
    while i + 10 < len(data):
        if data[i + 8] == 0xFD:
            length = data[i + 9]
            flags = data[i + 10]
            total += 1
            signed += bool(flags & 0x01)
            i += 8 + 12 + length + (13 if flags & 0x01 else 0)
        else:
            i += 1
    return total, signed


def test_fly_signed_with_per_vehicle_keys_from_a_file(tmp_path: Path) -> None:
    keys = {drone: secrets.token_hex(32) for drone in ("a", "b")}
    key_file = tmp_path / "fleet.keys"
    key_file.write_text("".join(f"{d} {k}\n" for d, k in keys.items()))
    out = tmp_path / "out"
    result = CliRunner().invoke(groundctl, ["fly", str(ROOT / "tests" / "data" / "missions" / "tiny.yaml"),
                                            "--headless", "--rate", "10", "--out", str(out), "--signing-key-file",
                                            str(key_file)])
    assert result.exit_code == 0, result.output
    report = json.loads((out / "report.json").read_text())
    assert report["referee"]["arrivals"] == 2
    total, signed = signed_frames(out / "flight.tlog")
    assert total > 300 and signed == total, (total, signed)
    stdout = (out / "emulator" / "sitl_sim.stdout").read_text()
    assert not any(k in stdout for k in keys.values())
    print(f"signed flight: {signed}/{total} frames in the tlog signed, 2/2 arrived")


def test_a_bad_key_is_one_line_exit_2(tmp_path: Path) -> None:
    result = CliRunner().invoke(groundctl, ["fly", str(ROOT / "missions" / "fleet1.yaml"), "--headless",
                                            "--out", str(tmp_path)], env={**os.environ,
                                                                          "GROUNDCTL_SIGNING_KEY": "abc"})
    assert result.exit_code == 2
    assert result.output.strip() == "groundctl fly: GROUNDCTL_SIGNING_KEY: a signing key must be 64 hex digits"
