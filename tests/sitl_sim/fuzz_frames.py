"""Random and mutated MAVLink 2 frames for fuzzing the emulator (NaN, inf and extreme values included)."""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Callable, Iterator
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

NASTY_FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, 0.5, 3.4e38, -3.4e38, 1e-45, 2.0**31,
                -(2.0**31), 1e9, 21196.0, 65535.0, 4.0, 9.0, 1e7, -1e7)
COMMANDS = (400, 176, 22, 21, 20, 300, 224, 511, 512, 410, 520, 178, 16, 17, 183, 179, 0, 65535)
PARAM_NAMES = (b"SIM_T0", b"SIM_RATE", b"BATT_CAPACITY", b"WPNAV_SPEED", b"SYSID_THISMAV", b"NOPE", b"")


def _float(rng: random.Random) -> float:
    return rng.choice(NASTY_FLOATS) if rng.random() < 0.6 else rng.uniform(-1e6, 1e6)


def _int(rng: random.Random, bits: int, signed: bool = False) -> int:
    if signed:
        return rng.choice((0, 1, -1, -(2 ** (bits - 1)), 2 ** (bits - 1) - 1, rng.randrange(-(2 ** (bits - 1)),
                                                                                                2 ** (bits - 1))))
    return rng.choice((0, 1, 2, 2**bits - 1, rng.randrange(2**bits)))


def _sys(rng: random.Random, sysids: int) -> int:
    return rng.choice((0, rng.randint(1, sysids), _int(rng, 8)))


MessageMaker = Callable[[random.Random, int], Any]


def _makers() -> list[MessageMaker]:
    m = mavlink
    f, i = _float, _int
    return [
        lambda r, n: m.MAVLink_command_long_message(_sys(r, n), i(r, 8), r.choice(COMMANDS), i(r, 8),
                                                    *(f(r) for _ in range(7))),
        lambda r, n: m.MAVLink_command_int_message(_sys(r, n), i(r, 8), i(r, 8), r.choice(COMMANDS), i(r, 8),
                                                   i(r, 8), *(f(r) for _ in range(4)), i(r, 32, True),
                                                   i(r, 32, True), f(r)),
        lambda r, n: m.MAVLink_set_mode_message(_sys(r, n), i(r, 8), i(r, 32)),
        lambda r, n: m.MAVLink_param_set_message(_sys(r, n), i(r, 8), r.choice(PARAM_NAMES), f(r), i(r, 8)),
        lambda r, n: m.MAVLink_param_request_read_message(_sys(r, n), i(r, 8), r.choice(PARAM_NAMES),
                                                          i(r, 16, True)),
        lambda r, n: m.MAVLink_param_request_list_message(_sys(r, n), i(r, 8)),
        lambda r, n: m.MAVLink_mission_count_message(_sys(r, n), i(r, 8), i(r, 16), r.choice((0, 1, 2, 255))),
        lambda r, n: m.MAVLink_mission_item_int_message(_sys(r, n), i(r, 8), i(r, 16), i(r, 8), r.choice(COMMANDS),
                                                        i(r, 8), i(r, 8), *(f(r) for _ in range(4)),
                                                        i(r, 32, True), i(r, 32, True), f(r),
                                                        r.choice((0, 1, 2, 255))),
        lambda r, n: m.MAVLink_mission_item_message(_sys(r, n), i(r, 8), i(r, 16), i(r, 8), r.choice(COMMANDS),
                                                    i(r, 8), i(r, 8), *(f(r) for _ in range(7)),
                                                    r.choice((0, 1, 2, 255))),
        lambda r, n: m.MAVLink_mission_request_int_message(_sys(r, n), i(r, 8), i(r, 16), r.choice((0, 1, 255))),
        lambda r, n: m.MAVLink_mission_request_message(_sys(r, n), i(r, 8), i(r, 16), r.choice((0, 1, 255))),
        lambda r, n: m.MAVLink_mission_request_list_message(_sys(r, n), i(r, 8), r.choice((0, 1, 255))),
        lambda r, n: m.MAVLink_mission_ack_message(_sys(r, n), i(r, 8), i(r, 8), r.choice((0, 1, 255))),
        lambda r, n: m.MAVLink_mission_set_current_message(_sys(r, n), i(r, 8), i(r, 16)),
        lambda r, n: m.MAVLink_mission_clear_all_message(_sys(r, n), i(r, 8), r.choice((0, 1, 255))),
        lambda r, n: m.MAVLink_request_data_stream_message(_sys(r, n), i(r, 8), i(r, 8), i(r, 16), i(r, 8)),
        lambda r, n: m.MAVLink_set_position_target_global_int_message(
            i(r, 32), _sys(r, n), i(r, 8), r.choice((0, 5, 6, 11, 255)), i(r, 16), i(r, 32, True),
            i(r, 32, True), f(r), *(f(r) for _ in range(8))),
        lambda r, n: m.MAVLink_file_transfer_protocol_message(i(r, 8), _sys(r, n), i(r, 8),
                                                              [r.randrange(256) for _ in range(251)]),
        lambda r, n: m.MAVLink_heartbeat_message(i(r, 8), i(r, 8), i(r, 8), i(r, 32), i(r, 8), 3),
        lambda r, n: m.MAVLink_system_time_message(i(r, 64), i(r, 32)),
        lambda r, n: m.MAVLink_statustext_message(i(r, 8), bytes(r.randrange(256) for _ in range(50))),
    ]


class FrameFuzzer:
    """Yields datagrams: valid frames with hostile field values, bit-flipped and truncated frames, noise."""

    def __init__(self, seed: int, sysids: int) -> None:
        self.rng = random.Random(seed)
        self.sysids = sysids
        self.makers = _makers()
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.kinds = {"valid": 0, "mutated": 0, "truncated": 0, "noise": 0, "batch": 0}

    def valid(self) -> bytes:
        rng = self.rng
        while True:
            msg = rng.choice(self.makers)(rng, self.sysids)
            try:
                return bytes(msg.pack(self.mav))
            except (struct.error, OverflowError, ValueError, TypeError):
                continue  # a value the wire format cannot hold: not a datagram anyone can send

    def frames(self, count: int) -> Iterator[bytes]:
        rng = self.rng
        for _ in range(count):
            roll = rng.random()
            if roll < 0.6:
                self.kinds["valid"] += 1
                yield self.valid()
            elif roll < 0.8:
                self.kinds["mutated"] += 1
                data = bytearray(self.valid())
                for _ in range(rng.randint(1, 4)):
                    data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
                yield bytes(data)
            elif roll < 0.9:
                self.kinds["truncated"] += 1
                data = self.valid()
                yield data[: rng.randrange(len(data))]
            elif roll < 0.95:
                self.kinds["batch"] += 1
                yield b"".join(self.valid() for _ in range(rng.randint(2, 5)))
            else:
                self.kinds["noise"] += 1
                yield bytes([0xFD]) + bytes(rng.randrange(256) for _ in range(rng.randint(0, 300)))
