"""``sitl-sim MISSION``: serve the mission's fleet as ArduCopter-like MAVLink vehicles on loopback UDP."""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

import click

from planner.missionfile.model import Mission
from sitl_sim.command_line import read_command_line
from sitl_sim.engine import SimOptions, Simulation
from sitl_sim.faults import FaultModel
from sitl_sim.signing import KEY_ENV, env_keys, load_keys
from sitl_sim.udp import UdpServer

EXIT_BAD_INPUT = 2


def parse_kill(text: str) -> tuple[str, int]:
    """``ID@STEP`` -> (drone id, mission step)."""
    drone, sep, step = text.rpartition("@")
    if not sep or not drone:
        raise click.BadParameter(f"--kill wants ID@STEP, got {text!r}")
    try:
        return drone, int(step)
    except ValueError:
        raise click.BadParameter(f"--kill wants an integer step, got {text!r}") from None


def parse_key(text: str) -> bytes:
    """A 32-byte signing key in hex."""
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise click.BadParameter("--signing-key must be hex") from None
    if len(key) != 32:
        raise click.BadParameter(f"--signing-key must be 32 bytes (64 hex digits), got {len(key)}")
    return key


@dataclass(frozen=True)
class CommandLine:
    """The command line, as click read it."""

    mission: str
    base_port: int
    rate: float | None
    loss: float
    latency_ms: float
    seed: int
    signing_key: bytes | None
    signing_key_file: Path | None
    signing_key_env: str
    kill: list[tuple[str, int]]
    log: Path | None
    summary: Path | None
    boot_s: float
    kinematics: str
    upload_brake_s: float
    stream_defaults: bool
    duration: float | None


def _read_signing_key(_ctx: click.Context, _param: click.Parameter, value: str | None) -> bytes | None:
    return None if value is None else parse_key(value)


def _read_kill(_ctx: click.Context, _param: click.Parameter, values: tuple[str, ...]) -> list[tuple[str, int]]:
    return [parse_kill(v) for v in values]


def parse_command_line(argv: Sequence[str] | None = None) -> CommandLine:
    """Read ``argv`` (None: the process's arguments); a usage error exits 2 with one line, --help exits 0."""
    context: dict[str, object] = {"help_option_names": ["-h", "--help"]}

    @click.command(help=__doc__, context_settings=context)
    @click.argument("mission")
    @click.option("--base-port", type=int, default=14560, show_default=True,
                  help="UDP port of vehicle 1 (sysid 1); +index")
    @click.option("--rate", type=float, default=None, help="steps per wall second (default: run.rate)")
    @click.option("--loss", type=float, default=0.0, show_default=True, help="drop probability per datagram, each way")
    @click.option("--latency-ms", type=float, default=0.0, show_default=True, help="delay per datagram, each way")
    @click.option("--seed", type=int, default=0, show_default=True, help="seed of the loss generator")
    @click.option("--signing-key", callback=_read_signing_key, default=None,
                  help="MAVLink 2 signing key (64 hex; visible to other users in ps: prefer the file or env)")
    @click.option("--signing-key-file", type=click.Path(path_type=Path), default=None,
                  help="signing keys: one KEY line (fleet-wide) or ID KEY lines (* for the rest); "
                            f"or a fleet-wide key in ${KEY_ENV}")
    @click.option("--signing-key-env", default=KEY_ENV, show_default=True, metavar="VAR",
                  help=f"read the fleet-wide key (64 hex) from this environment variable (default {KEY_ENV})")
    @click.option("--kill", callback=_read_kill, multiple=True, metavar="ID@STEP",
                  help="drone ID stops answering from mission step STEP (repeatable)")
    @click.option("--log", type=click.Path(path_type=Path), default=None, help="JSON-lines incident and event log")
    @click.option("--summary", type=click.Path(path_type=Path), default=None,
                  help="referee summary JSON (default sitl_sim_summary.json here, or beside --log)")
    @click.option("--boot-s", type=float, default=1.0, show_default=True, help="wall seconds until ready to arm")
    @click.option("--kinematics", type=click.Choice(("grid", "ardupilot")), default="grid", show_default=True,
                  help="grid: one cell per step; ardupilot: continuous flight in GUIDED as ArduCopter SITL (measured)")
    @click.option("--upload-brake-s", type=float, default=0.0, show_default=True,
                  help="mission seconds an AUTO vehicle loses to a mission uploaded in flight (ArduCopter SITL: 3)")
    @click.option("--stream-defaults", is_flag=True, help="stream telemetry at 4 Hz without being asked")
    @click.option("--duration", type=float, default=None, help="stop after this many wall seconds")
    def read(mission: str, base_port: int, rate: float | None, loss: float, latency_ms: float,
             seed: int, signing_key: bytes | None, signing_key_file: Path | None,
             signing_key_env: str, kill: list[tuple[str, int]], log: Path | None,
             summary: Path | None, boot_s: float, kinematics: str, upload_brake_s: float,
             stream_defaults: bool, duration: float | None) -> CommandLine:
        return CommandLine(mission, base_port, rate, loss, latency_ms, seed, signing_key, signing_key_file,
                           signing_key_env, kill, log, summary, boot_s, kinematics, upload_brake_s, stream_defaults,
                           duration)

    return read_command_line(read, argv, "sitl-sim", CommandLine)


def main(argv: list[str] | None = None) -> int:
    """Console script ``sitl-sim``; returns the exit code (2 for bad input)."""
    args = parse_command_line(argv)
    from planner.world.errors import MissionError

    try:
        from planner.missionfile.loader import load_mission
    except ImportError:
        print("sitl-sim: planner.missionfile.loader (the mission loader) is not available", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        mission = load_mission(args.mission)
    except MissionError as exc:
        print(f"sitl-sim: {exc.one_line()}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        print(f"sitl-sim: {args.mission}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return serve(mission, args)
    except (ValueError, OSError) as exc:
        print(f"sitl-sim: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def serve(mission: Mission, args: CommandLine) -> int:
    kills = dict(args.kill)
    known = {d.id for d in mission.drones}
    for drone in kills:
        if drone not in known:
            raise ValueError(f"--kill: no drone {drone!r} in the mission")
    if args.rate is not None and args.rate <= 0:
        raise ValueError("--rate must be > 0")
    summary = args.summary or (
        (args.log.parent / "sitl_sim_summary.json") if args.log else Path("sitl_sim_summary.json")
    )
    log = open(args.log, "a") if args.log else None  # noqa: SIM115 - closed in the finally below
    try:
        keys = (load_keys(args.signing_key_file) if args.signing_key_file is not None
                else env_keys(args.signing_key_env))
        options = SimOptions(
            rate=args.rate,
            boot_s=args.boot_s,
            stream_defaults=args.stream_defaults,
            signing_key=args.signing_key,
            signing_keys=keys,
            kills=kills,
            summary_path=summary,
            log=log,
            upload_brake_s=max(0.0, args.upload_brake_s),
            kinematics=args.kinematics,
        )
        sim = Simulation(mission, options, time.monotonic())
        faults = FaultModel(args.loss, args.latency_ms / 1000.0, args.seed)
        try:
            server = UdpServer(sim, args.base_port, faults)
        except OSError as exc:
            raise ValueError(f"cannot bind 127.0.0.1:{args.base_port}+: {exc.strerror or exc}") from None

        def on_signal(_signum: int, _frame: FrameType | None) -> None:
            server.stop()

        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
        n = len(sim.vehicles)
        print(
            f"sitl-sim: {n} vehicles on 127.0.0.1:{server.ports[0]}-{server.ports[-1]} (sysid 1-{n}), "
            f"{sim.rate:g} steps/s, step {sim.step_s:g} s, summary {summary}",
            flush=True,
        )
        try:
            server.run(duration_s=args.duration)
        finally:
            sim.write_summary(final=True)
            server.close()
    finally:
        if log is not None:
            log.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
