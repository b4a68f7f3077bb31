"""Run the bundled emulator (``python -m sitl_sim``) as a child process on free loopback ports."""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import functools
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import groundctl
from groundctl.errors import EmulatorError, LinkTimeout
from groundctl.link import VehicleLink
from groundctl.signing import FLEET_WIDE, key_for, load_key_file, parse_key

HOST = "127.0.0.1"
PR_SET_PDEATHSIG = 1
_running: set[EmulatorProcess] = set()
_temp_dirs: set[str] = set()


def _ports_free(base: int, count: int) -> bool:
    socks: list[socket.socket] = []
    try:
        for port in range(base, base + count):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(s)
            s.bind((HOST, port))
        return True
    except OSError:
        return False
    finally:
        for s in socks:
            s.close()


def free_udp_base_port(count: int, attempts: int = 50) -> int:
    """A port P such that P .. P+count-1 are all free for UDP on 127.0.0.1 right now.

    The kernel picks P (bind to port 0), so parallel test runs do not collide; a later race is handled by
    the caller retrying the start.

    Raises:
        EmulatorError: no such run of ports found.
    """
    for _ in range(attempts):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind((HOST, 0))
            base = probe.getsockname()[1]
        if base + count < 65536 and _ports_free(base, count):
            return int(base)
    raise EmulatorError(f"no {count} consecutive free UDP ports on {HOST}")


def _die_with_parent(parent_pid: int) -> None:
    """In the child before exec: SIGTERM when the ground station dies, even by SIGKILL (Linux prctl).

    The emulator writes its summary and exits on SIGTERM. PR_SET_PDEATHSIG fires when the thread that forked
    the child ends, so the emulator is started from the ground station's main (event-loop) thread.
    """
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent_pid:
        os._exit(1)  # the parent died before prctl took effect


def _repo_root() -> Path:
    """The directory holding the groundctl package, where ``sitl_sim`` sits beside it (one distribution)."""
    return Path(groundctl.__file__).resolve().parent.parent


class EmulatorProcess:
    """The emulator as a child process: started on free ports, stopped cleanly (SIGINT, SIGTERM, SIGKILL).

    Use it as a context manager (sync or async); it is also stopped at interpreter exit as a last resort.
    Its stdout and stderr go to files in ``workdir``; the referee summary is read after it stopped.
    """

    def __init__(self, mission_path: str | Path, n_vehicles: int, *, rate: float | None = None,
                 boot_s: float | None = None, extra_args: Sequence[str] = (),
                 workdir: str | Path | None = None, summary_path: str | Path | None = None,
                 python: str = sys.executable, start_attempts: int = 3, base_port: int | None = None) -> None:
        if n_vehicles < 1:
            raise ValueError("the emulator needs at least one vehicle")
        self.mission_path = Path(mission_path).resolve()
        self.n_vehicles = n_vehicles
        self.rate = rate
        self.boot_s = boot_s
        self.extra_args = list(extra_args)
        self._tmp: str | None = None
        if workdir is None:
            # mkdtemp, not TemporaryDirectory: the summary must outlive stop(), and an implicit cleanup
            # would warn (warnings are errors in the tests). close() and atexit remove it.
            self._tmp = workdir = tempfile.mkdtemp(prefix="groundctl-sitl-")
            _temp_dirs.add(self._tmp)
        # Absolute: the child runs in ``workdir``, where a relative path would name another place.
        self.workdir = Path(workdir).resolve()
        self.summary_path = (Path(summary_path).resolve() if summary_path
                             else self.workdir / "sitl_sim_summary.json")
        self.python = python
        self.start_attempts = start_attempts
        self.fixed_base_port = base_port
        """Serve on these ports instead of free ones (e.g. to restart on the ports the links know)."""
        self.base_port = base_port or 0
        self.process: subprocess.Popen[bytes] | None = None
        self.returncode: int | None = None
        self._out: IO[bytes] | None = None
        self._err: IO[bytes] | None = None

    # --- addresses ---------------------------------------------------------------------------------------

    @property
    def endpoints(self) -> list[str]:
        """One connection string per vehicle, in fleet order (sysid = index + 1)."""
        return [f"udpout:{HOST}:{self.base_port + i}" for i in range(self.n_vehicles)]

    def command(self) -> list[str]:
        cmd = [self.python, "-m", "sitl_sim", str(self.mission_path), "--base-port", str(self.base_port),
               "--summary", str(self.summary_path)]
        if self.rate is not None:
            cmd += ["--rate", repr(float(self.rate))]
        if self.boot_s is not None:
            cmd += ["--boot-s", repr(float(self.boot_s))]
        return cmd + self.extra_args

    # --- lifecycle ---------------------------------------------------------------------------------------

    def _spawn(self) -> None:
        self.base_port = self.fixed_base_port or free_udp_base_port(self.n_vehicles)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self._out = open(self.workdir / "sitl_sim.stdout", "wb")  # noqa: SIM115 - closed in _cleanup
        self._err = open(self.workdir / "sitl_sim.stderr", "wb")  # noqa: SIM115
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(_repo_root()), env.get("PYTHONPATH", "")) if p)
        self.process = subprocess.Popen(self.command(), cwd=self.workdir, stdin=subprocess.DEVNULL,
                                        stdout=self._out, stderr=self._err, env=env,
                                        preexec_fn=functools.partial(_die_with_parent, os.getpid()))  # noqa: PLW1509 - async-signal-safe prctl
        _running.add(self)

    def start(self) -> None:
        """Spawn the emulator (retrying on a port race). Use ``wait_heard`` to know it answers.

        Raises:
            EmulatorError: it could not be started.
        """
        if self.process is not None:
            raise EmulatorError("the emulator is already running")
        try:
            self._spawn()
        except OSError as exc:
            self._cleanup()
            raise EmulatorError(f"cannot start the emulator: {exc}") from None

    def wait_started(self, timeout_s: float = 10.0) -> None:
        """Block until the emulator printed its banner (it has bound its ports and handles SIGINT).

        Raises:
            EmulatorError: it exited first or printed nothing in time.
        """
        deadline = time.monotonic() + timeout_s
        out = self.workdir / "sitl_sim.stdout"
        while time.monotonic() < deadline:
            with contextlib.suppress(OSError):
                if out.stat().st_size > 0:
                    return
            if self.process is None or self.process.poll() is not None:
                code = self.process.poll() if self.process is not None else None
                reason = self.error_tail()
                self.stop()
                raise EmulatorError(f"emulator exited with code {code}: {reason or 'no message'}")
            time.sleep(0.02)
        self.stop()
        raise EmulatorError(f"emulator did not start within {timeout_s:.0f} s")

    def error_tail(self) -> str:
        """The last non-empty line of the emulator's stderr (its one-line reason for failing)."""
        path = self.workdir / "sitl_sim.stderr"
        with contextlib.suppress(OSError):
            if self._err is not None:
                self._err.flush()
            lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
            return lines[-1] if lines else ""
        return ""

    async def wait_heard(self, timeout_s: float = 10.0, vehicle: int = 0) -> None:
        """Return once vehicle ``vehicle`` answered our heartbeat; restart on a lost port race.

        Raises:
            EmulatorError: it exited or stayed silent (one line, with its own last error line).
        """
        for attempt in range(self.start_attempts):
            if self.process is None:
                self.start()
            probe = VehicleLink(self.endpoints[vehicle], name=f"emulator vehicle {vehicle + 1}",
                                target_system=vehicle + 1, poll_period_s=0.05, heartbeat_period_s=0.2,
                                signing_key=self.probe_key(vehicle))
            deadline = time.monotonic() + timeout_s
            try:
                await probe.start()
                while time.monotonic() < deadline:
                    try:
                        await probe.wait_state("up", timeout_s=0.1)
                        return
                    except LinkTimeout:
                        pass
                    if self.process is not None and self.process.poll() is not None:
                        break
            finally:
                await probe.close()
            code = self.process.poll() if self.process is not None else None
            reason = self.error_tail()
            if (code is not None and "cannot bind" in reason and attempt + 1 < self.start_attempts
                    and self.fixed_base_port is None):
                self._cleanup()  # someone took a port between our check and its bind: new ports
                continue
            self.stop()
            if code is not None:
                raise EmulatorError(f"emulator exited with code {code}: {reason or 'no message'}")
            raise EmulatorError(f"emulator on {HOST}:{self.base_port} silent for {timeout_s:.0f} s")

    def probe_key(self, vehicle: int) -> bytes | None:
        """The signing key vehicle ``vehicle`` expects, from the same arguments the emulator got (a signed
        emulator does not answer an unsigned probe)."""
        args = self.extra_args
        if "--signing-key" in args:
            return parse_key(args[args.index("--signing-key") + 1], "--signing-key")
        if "--signing-key-file" in args:
            keys = load_key_file(Path(args[args.index("--signing-key-file") + 1]))
            if FLEET_WIDE in keys and len(keys) == 1:
                return keys[FLEET_WIDE]
            from planner.missionfile.loader import load_mission  # per-vehicle keys: the vehicle's drone id

            return key_for(keys, load_mission(self.mission_path).drones[vehicle].id)
        if "--signing-key-env" in args:
            text = os.environ.get(args[args.index("--signing-key-env") + 1], "")
            return parse_key(text, "signing key variable") if text else None
        return None

    def stop(self, sigint_timeout_s: float = 5.0, sigterm_timeout_s: float = 2.0) -> int | None:
        """Stop it: SIGINT (it writes its summary and exits 0), then SIGTERM, then SIGKILL.

        Returns:
            Its exit code (None if it was never started).
        """
        proc = self.process
        if proc is None:
            return self.returncode
        for sig, wait_s in ((signal.SIGINT, sigint_timeout_s), (signal.SIGTERM, sigterm_timeout_s),
                            (signal.SIGKILL, 5.0)):
            if proc.poll() is not None:
                break
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(wait_s)
        self.returncode = proc.poll()
        self._cleanup()
        return self.returncode

    def _cleanup(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        self.process = None
        _running.discard(self)
        for f in (self._out, self._err):
            if f is not None:
                f.close()
        self._out = self._err = None

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def read_summary(self) -> dict[str, Any]:
        """The referee's JSON summary (read it after ``stop``: the emulator rewrites it at exit).

        Raises:
            EmulatorError: missing or unreadable.
        """
        try:
            data = json.loads(self.summary_path.read_text())
        except (OSError, ValueError) as exc:
            raise EmulatorError(f"cannot read the emulator summary {self.summary_path}: {exc}") from None
        if not isinstance(data, dict):
            raise EmulatorError(f"emulator summary {self.summary_path} is not a JSON object")
        return data

    def close(self) -> None:
        """Stop and remove the temporary working directory (if we made one)."""
        self.stop()
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            _temp_dirs.discard(self._tmp)
            self._tmp = None

    def __enter__(self) -> EmulatorProcess:
        self.start()
        self.wait_started()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    async def __aenter__(self) -> EmulatorProcess:
        self.start()
        try:
            await self.wait_heard()
        except BaseException:
            self.stop()
            raise
        return self

    async def __aexit__(self, *exc: object) -> None:
        # stop() blocks for at most a few seconds while the child writes its summary: fine at shutdown.
        self.stop()


@atexit.register
def _stop_all() -> None:
    """Last resort: never leave an emulator behind when the ground station exits."""
    for emu in list(_running):
        with contextlib.suppress(Exception):
            emu.stop(sigint_timeout_s=2.0, sigterm_timeout_s=1.0)
    for path in list(_temp_dirs):
        shutil.rmtree(path, ignore_errors=True)
