"""Start ArduCopter SITL instances for a mission, one per drone, and stop them at the end.

Each instance runs in a working directory of its own (SITL writes ``eeprom.bin`` and ``logs/`` into its
current directory), boots on the ground below its drone's start cell (``--home``), has its own
``SYSID_THISMAV`` (drone index + 1, from a parameter file layered over the defaults) and its own instance
number ``-I N``, so its MAVLink is ``tcp:127.0.0.1:5760+10N``. Instance numbers are picked so that none of
the ports an instance binds (tcp 5760/5762/5763 + 10N, udp 5501 + 10N) is taken. SITL binds 0.0.0.0: run
it inside a loopback-only network namespace (``../shared/ardupilot/loopback``).
"""

from __future__ import annotations

import atexit
import contextlib
import math
import os
import shutil
import signal
import socket
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from groundctl.errors import GroundctlError
from planner.world.grid import Frame, World
from planner.world.types import Cell

HOST = "127.0.0.1"
TCP_BASE = 5760
STOP_TIMEOUT_S = 5.0
_running: set[SitlFleet] = set()


class SitlError(GroundctlError):
    """The SITL binary is missing or an instance would not start."""


@dataclass(frozen=True)
class SitlOptions:
    """Where the binary is and how fast it runs (the mission's ``ardupilot:`` section or ``fly`` options)."""

    binary: Path
    speedup: float = 1.0
    defaults: Path | None = None
    """ArduPilot's default copter parameters (``copter.parm``); None: the binary's directory's, if any."""
    model: str = "+"

    def defaults_file(self) -> Path | None:
        if self.defaults is not None:
            return self.defaults
        beside = self.binary.parent / "copter.parm"
        return beside if beside.is_file() else None


def _tcp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


def _udp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


def instance_free(instance: int) -> bool:
    """True when every port SITL instance ``instance`` binds is free now."""
    base = TCP_BASE + 10 * instance
    return all(_tcp_free(p) for p in (base, base + 2, base + 3)) and _udp_free(5501 + 10 * instance)


def free_instances(count: int, limit: int = 200) -> list[int]:
    """``count`` instance numbers whose ports are all free, lowest first."""
    found = [i for i in range(limit) if instance_free(i)][:count]
    if len(found) < count:
        raise SitlError(f"fewer than {count} SITL instances have free ports on this machine")
    return found


def wind_params(world: World, step_s: float) -> dict[str, float] | None:
    """SITL's wind parameters for the mission's true wind, when SITL can simulate it: one horizontal wind, the same
    in every cell, from the first step on. SIM_WIND_SPD in m/s (a cell per step is ``cell_m / step_s``),
    SIM_WIND_DIR the degrees it blows from, clockwise from north (as the emulator's WIND message). Calm air: {}
    (SITL's default). None: a wind SITL cannot simulate (it then flies in calm air)."""
    schedule = world.wind
    if schedule.is_calm():
        return {}
    if len(schedule.epochs) != 1 or schedule.epochs[0].from_step > 0:
        return None
    field = schedule.epochs[0].field
    wx, wy, wz = (int(v) for v in field[0, 0, 0])
    if wz != 0 or not bool((field == field[0, 0, 0]).all()):
        return None
    east_m_s, north_m_s = wx * world.frame.cell_m / step_s, wy * world.frame.cell_m / step_s
    return {"SIM_WIND_SPD": round(math.hypot(east_m_s, north_m_s), 3),
            "SIM_WIND_DIR": round((math.degrees(math.atan2(-east_m_s, -north_m_s)) + 360.0) % 360.0, 3),
            "SIM_WIND_TURB": 0.0}


def home_of_cell(frame: Frame, cell: Cell) -> tuple[float, float, float]:
    """The ground below a cell: its centre's lat/lon at the frame's origin altitude (AMSL)."""
    lat_deg, lon_deg, _ = frame.cell_to_geo(cell)
    return lat_deg, lon_deg, frame.origin_alt_m


class SitlFleet:
    """One ArduCopter SITL process per drone, started together, stopped together (SIGTERM, then SIGKILL)."""

    def __init__(self, options: SitlOptions, homes: Sequence[tuple[float, float, float]], *,
                 workdir: Path | None = None, instances: Sequence[int] | None = None,
                 params: dict[str, float] | None = None) -> None:
        if not options.binary.is_file() or not os.access(options.binary, os.X_OK):
            raise SitlError(f"ArduCopter SITL binary {options.binary}: not an executable file")
        if not options.speedup > 0:
            raise SitlError(f"SITL speedup must be > 0, not {options.speedup}")
        self.options = options
        self.homes = list(homes)
        self.params = dict(params or {})
        """Parameters every instance boots with (after the defaults), e.g. the mission's wind."""
        self.instances = list(instances) if instances is not None else free_instances(len(self.homes))
        self._own_dir = workdir is None
        # Absolute: each instance runs in a directory of its own, and reads its parameter files from there.
        self.workdir = (Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="groundctl-sitl-"))
                        ).resolve()
        self.processes: list[subprocess.Popen[bytes]] = []
        self.cpu_at_stop_s: dict[int, float] = {}

    @property
    def endpoints(self) -> list[str]:
        return [f"tcp:{HOST}:{TCP_BASE + 10 * i}" for i in self.instances]

    def command(self, index: int, defaults: str) -> list[str]:
        lat, lon, alt = self.homes[index]
        return [str(self.options.binary), "--model", self.options.model, "--speedup", f"{self.options.speedup:g}",
                "--defaults", defaults, f"-I{self.instances[index]}", "--home", f"{lat:.7f},{lon:.7f},{alt:.2f},0"]

    def start(self) -> None:
        """Start every instance (each waits for its first TCP client before it boots)."""
        _running.add(self)
        base = self.options.defaults_file()
        base = base.resolve() if base is not None else None
        try:
            for index in range(len(self.homes)):
                run_dir = self.workdir / f"sitl{index + 1}"
                run_dir.mkdir(parents=True, exist_ok=True)
                own = run_dir / "groundctl.parm"
                own.write_text(f"SYSID_THISMAV {index + 1}\n" + "".join(f"{k} {v:g}\n" for k, v in self.params.items()),
                               encoding="utf-8")
                defaults = f"{base},{own}" if base is not None else str(own)
                log = open(run_dir / "sitl.log", "wb")  # noqa: SIM115 (closed with the process)
                try:
                    proc = subprocess.Popen(self.command(index, defaults), cwd=run_dir, stdout=log,
                                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                            start_new_session=True)
                finally:
                    log.close()
                self.processes.append(proc)
        except OSError as exc:
            self.stop()
            raise SitlError(f"cannot start {self.options.binary}: {exc}") from None

    def check_alive(self) -> None:
        """Raise SitlError naming the first instance that has exited."""
        for index, proc in enumerate(self.processes):
            code = proc.poll()
            if code is not None:
                raise SitlError(f"SITL instance {index + 1} ({self.endpoints[index]}) exited with code {code}; "
                                f"see {self.workdir / f'sitl{index + 1}' / 'sitl.log'}")

    def pids(self) -> list[int]:
        return [p.pid for p in self.processes]

    def cpu_s(self) -> list[float]:
        """CPU seconds (user + system) each instance has used so far (Linux /proc; the last figure once stopped)."""
        ticks = os.sysconf("SC_CLK_TCK")
        out = []
        for index, proc in enumerate(self.processes):
            try:
                fields = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
                self.cpu_at_stop_s[index] = (int(fields[11]) + int(fields[12])) / ticks
            except (OSError, IndexError, ValueError):
                pass  # gone: its last reading stands
            out.append(self.cpu_at_stop_s.get(index, 0.0))
        return out

    def stop(self) -> None:
        """Stop every instance: SIGTERM, then SIGKILL after STOP_TIMEOUT_S; remove a temporary work dir."""
        self.cpu_s()  # their CPU, read while they still exist (the benchmark compares it with the station's)
        for proc in self.processes:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGTERM)
        for proc in self.processes:
            try:
                proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    proc.kill()
                proc.wait(timeout=STOP_TIMEOUT_S)
        _running.discard(self)
        if self._own_dir:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def __enter__(self) -> SitlFleet:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _stop_all() -> None:
    """Last resort: never leave a SITL instance behind when the ground station exits."""
    for fleet in list(_running):
        with contextlib.suppress(Exception):
            fleet.stop()


atexit.register(_stop_all)
