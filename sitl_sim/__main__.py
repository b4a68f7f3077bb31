"""``sitl-sim MISSION``: serve the mission's fleet as ArduCopter-like MAVLink vehicles on loopback UDP."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path
from types import FrameType

from planner.mission_model import Mission
from sitl_sim.engine import SimOptions, Simulation
from sitl_sim.faults import FaultModel
from sitl_sim.signing import KEY_ENV, env_keys, load_keys
from sitl_sim.udp import UdpServer

EXIT_BAD_INPUT = 2


def parse_kill(text: str) -> tuple[str, int]:
    """``ID@STEP`` -> (drone id, mission step)."""
    drone, sep, step = text.rpartition("@")
    if not sep or not drone:
        raise argparse.ArgumentTypeError(f"--kill wants ID@STEP, got {text!r}")
    try:
        return drone, int(step)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--kill wants an integer step, got {text!r}") from None


def parse_key(text: str) -> bytes:
    """A 32-byte signing key in hex."""
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise argparse.ArgumentTypeError("--signing-key must be hex") from None
    if len(key) != 32:
        raise argparse.ArgumentTypeError(f"--signing-key must be 32 bytes (64 hex digits), got {len(key)}")
    return key


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sitl-sim", description=__doc__)
    p.add_argument("mission", help="mission YAML file")
    p.add_argument("--base-port", type=int, default=14560, help="UDP port of vehicle 1 (sysid 1); +index")
    p.add_argument("--rate", type=float, default=None, help="steps per wall second (default: run.rate)")
    p.add_argument("--loss", type=float, default=0.0, help="drop probability per datagram, each way")
    p.add_argument("--latency-ms", type=float, default=0.0, help="delay per datagram, each way")
    p.add_argument("--seed", type=int, default=0, help="seed of the loss generator")
    p.add_argument("--signing-key", type=parse_key, default=None,
                   help="MAVLink 2 signing key (64 hex; visible to other users in ps: prefer the file or env)")
    p.add_argument("--signing-key-file", type=Path, default=None,
                   help="signing keys: one KEY line (fleet-wide) or ID KEY lines (* for the rest); "
                        f"or a fleet-wide key in ${KEY_ENV}")
    p.add_argument("--signing-key-env", default=KEY_ENV, metavar="VAR",
                   help=f"read the fleet-wide key (64 hex) from this environment variable (default {KEY_ENV})")
    p.add_argument(
        "--kill",
        type=parse_kill,
        action="append",
        default=[],
        metavar="ID@STEP",
        help="drone ID stops answering from mission step STEP (repeatable)",
    )
    p.add_argument("--log", type=Path, default=None, help="JSON-lines incident and event log")
    p.add_argument(
        "--summary",
        type=Path,
        default=None,
        help="referee summary JSON (default sitl_sim_summary.json here, or beside --log)",
    )
    p.add_argument("--boot-s", type=float, default=1.0, help="wall seconds until ready to arm")
    p.add_argument(
        "--stream-defaults", action="store_true", help="stream telemetry at 4 Hz without being asked"
    )
    p.add_argument("--duration", type=float, default=None, help="stop after this many wall seconds")
    return p


def main(argv: list[str] | None = None) -> int:
    """Console script ``sitl-sim``; returns the exit code (2 for bad input)."""
    args = build_parser().parse_args(argv)
    from planner.errors import MissionError

    try:
        from planner.mission import load_mission
    except ImportError:
        print("sitl-sim: planner.mission (the mission loader) is not available", file=sys.stderr)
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


def serve(mission: Mission, args: argparse.Namespace) -> int:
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
