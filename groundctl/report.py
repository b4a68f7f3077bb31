"""The flight report: the paper's Table 1 metrics from what was flown, the referee's counts, the exit code."""

from __future__ import annotations

import json
import math
import os
import statistics
import tempfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from groundctl.separation import separation_problem
from groundctl.tracking import DroneTrack
from planner.world.route import Route
from planner.world.types import Cell

if TYPE_CHECKING:
    from collections.abc import Callable

    from groundctl.ardupilot_flight import ArdupilotFleet
    from groundctl.event_recorder import EventRecorder
    from groundctl.vehicle_runtime import DroneRuntime
    from planner.missionfile.model import Mission
    from planner.world.grid import World


class ReportSource(Protocol):
    """What the report reads of a flight (groundctl.controller.FleetController)."""

    mission: Mission
    ardupilot: ArdupilotFleet | None
    events: EventRecorder
    referee: dict[str, object] | None
    initial_planning_ms: float
    _clock: Callable[[], float]
    _started_s: float
    _message: str

    @property
    def world(self) -> World: ...

    @property
    def drones(self) -> dict[str, DroneRuntime]: ...

    @property
    def step(self) -> int: ...

    @property
    def replan_latency_ms(self) -> list[float]: ...

    @property
    def replans_by_reason(self) -> dict[str, int]: ...

    def loop_figures(self) -> dict[str, float]: ...

SAFE_END_STATES = ("arrived", "parked")
"""A drone in one of these states at the end counts as a success for the exit code."""

REFEREE_FAILURE_KEYS = ("collisions", "vertex_collisions", "swap_collisions", "traffic_collisions", "crashes",
                        "obstacle_crashes", "fuel_outs")
"""Referee counts (docs/emulator.md) that must all be zero for exit 0; near-misses and traffic conflicts
(within the one-cell buffer) are reported but do not fail the flight."""


@dataclass
class DroneOutcome:
    """How one drone's flight ended, and its figures as flown."""

    id: str
    status: str
    """arrived, parked, lost, failed, flying (the flight ended first), landed (somewhere else)."""
    goal: Cell
    start_step: int
    end_step: int | None
    """The step it landed (arrived or parked); None if it never did."""
    path_length_steps: int
    fuel_burned: float
    refuels: int
    replans: int
    optimal_length_steps: int | None = None
    """Its independent optimum (alone in the initial world), for the optimality ratio."""
    optimal_cost: float | None = None
    flown_cost: float = 0.0
    """Cost by the mission's objective: fuel burned, or steps."""
    planning_ms: float = 0.0


@dataclass
class FlightReport:
    """Everything report.json holds; ``exit_code`` applies the rule of `groundctl fly`."""

    mission: str
    objective: str
    wall_time_s: float
    final_step: int
    drones: list[DroneOutcome]
    initial_planning_ms: float
    replan_latency_ms: list[float] = field(default_factory=list)
    """Wall time of each replan job, from submission to the new plan (before uploads)."""
    replans_by_reason: dict[str, int] = field(default_factory=dict)
    events: dict[str, int] = field(default_factory=dict)
    referee: dict[str, object] | None = None
    """The emulator's summary counts (None for real endpoints)."""
    timed_out: bool = False
    message: str = ""
    timing: dict[str, float] = field(default_factory=dict)
    """Loop figures: lag behind the emulator per step (p50/p95 ms), stale-plan steps, CPU seconds."""
    expected_drones: list[str] | None = None
    """Every drone of the mission (None: not known, the drones reported are taken as the fleet)."""
    uses_emulator: bool = False
    """The bundled emulator flew it: its referee must have answered for exit 0."""
    failure: str = ""
    """What ended the flight from outside the controller (a signal, a dead emulator), or why the referee's
    word cannot be trusted; any text here fails the flight."""
    real: dict[str, object] | None = None
    """Real vehicles (groundctl.ardupilot_flight): tolerances, worst errors, limits set, measured separation."""
    rejected_positions: dict[str, int] = field(default_factory=dict)
    """Per drone, positions not believed: farther than it can have flown (groundctl.position_filter)."""

    def metrics(self) -> dict[str, float]:
        """The paper's Table 1, from what was flown (averages over drones that have figures)."""
        drones = self.drones
        n = max(len(drones), 1)
        optimal = [d for d in drones if d.optimal_cost is not None and d.optimal_length_steps is not None]
        total_optimal_cost = sum(d.optimal_cost or 0.0 for d in optimal)
        total_flown_cost = sum(d.flown_cost for d in optimal)
        replan_ms = sum(self.replan_latency_ms)
        return {
            "total_simulation_time_s": round(self.wall_time_s, 3),
            "total_path_planning_time_s": round((self.initial_planning_ms + replan_ms) / 1000.0, 4),
            "average_path_planning_time_s": round(self.initial_planning_ms / 1000.0 / n, 5),
            "average_path_length_steps": round(sum(d.path_length_steps for d in drones) / n, 3),
            "average_optimal_length_steps": round(
                sum(d.optimal_length_steps or 0 for d in optimal) / max(len(optimal), 1), 3),
            "optimality_ratio": round(total_flown_cost / total_optimal_cost, 4) if total_optimal_cost > 0 else 1.0,
            "average_fuel_consumed": round(sum(d.fuel_burned for d in drones) / n, 3),
            "total_refuels": float(sum(d.refuels for d in drones)),
            "replans": float(len(self.replan_latency_ms)),
        }

    def referee_problems(self) -> dict[str, int]:
        """Non-zero referee counts that fail the flight."""
        if self.referee is None:
            return {}
        return {k: int(v) for k, v in self.referee.items()
                if k in REFEREE_FAILURE_KEYS and isinstance(v, (int, float)) and v}

    def verdict(self) -> tuple[int, str]:
        """(exit code, one line why): 0 only if every drone of the mission arrived or parked safely and the
        referee (when the emulator flew it) answered and saw nothing wrong, or (real vehicles) the measured
        separation was kept (groundctl.separation.separation_problem)."""
        if self.failure:
            return 1, self.failure
        if self.timed_out:
            return 1, self.message or "the flight timed out"
        if self.message.startswith("flight aborted"):
            return 1, self.message
        expected = self.expected_drones if self.expected_drones is not None else [d.id for d in self.drones]
        if not expected:
            return 1, "the fleet is empty: no drone flew"
        status = {d.id: d.status for d in self.drones}
        missing = [i for i in expected if i not in status]
        unsafe = [f"{i} {status[i]}" for i in expected if i in status and status[i] not in SAFE_END_STATES]
        if missing or unsafe:
            shown = unsafe + [f"{i} not flown" for i in missing]
            return 1, (f"{len(shown)} of {len(expected)} drones neither arrived nor parked: "
                       + ", ".join(shown[:6]) + (", ..." if len(shown) > 6 else ""))
        if self.uses_emulator and self.referee is None:
            return 1, "no referee summary from the emulator"
        problems = self.referee_problems()
        if problems:
            return 1, "referee: " + ", ".join(f"{k} {v}" for k, v in sorted(problems.items()))
        if self.real is not None:
            too_close = separation_problem(self.real.get("separation"), len(expected))
            if too_close:
                return 1, too_close
            return 0, "every drone arrived or parked, separation kept"
        return 0, "every drone arrived or parked, referee clean" if self.referee is not None else \
            "every drone arrived or parked"

    def exit_code(self) -> int:
        """0 only if every drone of the mission arrived or parked safely and the referee saw nothing wrong."""
        return self.verdict()[0]

    def to_json(self) -> dict[str, object]:
        body = asdict(self)
        body["table1"] = self.metrics()
        body["exit_code"], body["verdict"] = self.verdict()
        latency = self.replan_latency_ms
        body["replan_latency_p50_ms"] = round(statistics.median(latency), 3) if latency else None
        body["replan_latency_p95_ms"] = round(percentile(latency, 95), 3) if latency else None
        return body


def percentile(values: list[float], pct: float) -> float:
    """Nearest-rank percentile (0 for no values)."""
    if not values:
        return 0.0
    ordered = sorted(values)
    rank = max(0, min(len(ordered) - 1, math.ceil(pct / 100.0 * len(ordered)) - 1))
    return ordered[rank]


def with_truth(status: str, referee_state: str | None, referee_cell: Sequence[int] | None, goal: Cell) -> str:
    """A drone's final status, the referee's truth overriding what the ground station made of its telemetry.

    The referee says "arrived" (landed at the goal it knows) or "landed" (elsewhere): a drone whose link died
    may have arrived unseen, and a drone landed by a safety rule can look arrived to the ground station (its
    landing column or mission item matched its route's end) when the referee saw it come down elsewhere. The
    referee knows the mission's goals, not an operator's reassignment: where it says "landed", the cell it
    saw the drone land in is compared with the drone's goal as the ground station has it.
    """
    if referee_state == "arrived":
        return "arrived"
    if referee_state == "landed" and status == "arrived" and referee_cell is not None \
            and tuple(referee_cell[:2]) != (goal[0], goal[1]):
        return "landed"
    return status


def referee_counts(summary: dict[str, object]) -> dict[str, object]:
    """The counts of an emulator summary JSON (``counts`` if it nests them, else its top-level numbers)."""
    counts = summary.get("counts")
    if isinstance(counts, dict):
        return dict(counts)
    return {k: v for k, v in summary.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}


def flown_fuel(route: Route | None, track: DroneTrack, stations: frozenset[Cell], refuel: float) -> float:
    """Fuel burned as flown: the route's burn where the vehicle was seen on it, else the observed fuel drop.

    Telemetry may miss steps (loss), so where the vehicle was seen where the route says (or not seen at all)
    the route's burn is taken; where it was seen elsewhere the burn is recovered from the fuel readings
    (adding back a station's refuel, which the reading already contains).
    """
    if route is None:
        return 0.0
    total = 0.0
    for prev, cur in zip(route.steps, route.steps[1:], strict=False):
        seen = track.cells.get(cur.step)
        if seen is None or tuple(seen) == tuple(cur.cell):
            total += cur.burn
            continue
        before, after = track.fuel.get(prev.step), track.fuel.get(cur.step)
        if before is None or after is None:
            total += cur.burn
            continue
        drop = before - after + (refuel if seen in stations else 0.0)
        total += max(0.0, drop)
    return round(total, 6)


def format_table1(report: FlightReport) -> str:
    """The end-of-flight text: Table 1, replans, the referee's counts, the verdict."""
    m = report.metrics()
    lines = ["Table 1 (as flown)",
             f"  Total simulation time        {m['total_simulation_time_s']:.2f} s",
             f"  Total path planning time     {m['total_path_planning_time_s']:.3f} s",
             f"  Average path planning time   {m['average_path_planning_time_s']:.4f} s",
             f"  Average path length          {m['average_path_length_steps']:.2f} steps",
             f"  Average optimal length       {m['average_optimal_length_steps']:.2f} steps",
             f"  Optimality ratio             {m['optimality_ratio']:.3f} ({report.objective})",
             f"  Average fuel consumed        {m['average_fuel_consumed']:.2f} units",
             f"  Total refuels                {int(m['total_refuels'])}"]
    reasons = ", ".join(f"{k} {v}" for k, v in sorted(report.replans_by_reason.items())) or "none"
    lines.append(f"Replans: {len(report.replan_latency_ms)} ({reasons})")
    statuses: dict[str, int] = {}
    for drone in report.drones:
        statuses[drone.status] = statuses.get(drone.status, 0) + 1
    lines.append("Drones: " + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())))
    if report.referee is not None:
        shown = ", ".join(f"{k} {v}" for k, v in sorted(report.referee.items()) if isinstance(v, (int, float)))
        lines.append(f"Referee: {shown}")
    if report.message:
        lines.append(report.message)
    code, why = report.verdict()
    lines.append("Result: OK" if code == 0 else f"Result: FAILED: {why}")
    return "\n".join(lines)


def write_report(path: Path, report: FlightReport) -> None:
    """Write report.json atomically (temp file + rename: a reader never sees half a report)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".report-", suffix=".json", dir=path.parent)
    with os.fdopen(fd, "w", encoding="utf-8") as handle:
        json.dump(report.to_json(), handle, indent=2, default=str)
    os.replace(tmp, path)


def build_report(ctl: ReportSource, timed_out: bool) -> FlightReport:
    """The report of a flight from the controller's records (and the referee's truth where there is one)."""
    world = ctl.world
    objective = ctl.mission.options.objective
    referee_vehicles: dict[str, Any] = getattr(ctl, "referee_vehicles", {}) or {}
    outcomes = []
    for drone in ctl.drones.values():
        status = drone.status
        truth = referee_vehicles.get(drone.id, {})
        status = with_truth(status, truth.get("state"), truth.get("cell"), drone.goal)
        route = drone.flying or drone.route
        start = drone.spec.start_step
        end = truth.get("step") if status == "arrived" and truth.get("step") is not None else drone.landed_step
        last = end if end is not None else (drone.track.last_step if drone.track.last_step is not None else start)
        fuel = (measured_fuel(drone.track) if ctl.ardupilot is not None
                else flown_fuel(route, drone.track, world.stations, world.fuel.refuel))
        length = max(0, int(last) - start)
        optimal = drone.optimal
        outcomes.append(DroneOutcome(
            drone.id, status, drone.goal, start, end, length, fuel, drone.track.refuels, drone.replans,
            optimal.length if optimal else None,
            (optimal.fuel_burned if objective == "fuel" else float(optimal.length)) if optimal else None,
            fuel if objective == "fuel" else float(length), drone.planning_ms))
    report = FlightReport(ctl.mission.name, objective, ctl._clock() - ctl._started_s, ctl.step, outcomes,
                          ctl.initial_planning_ms, list(ctl.replan_latency_ms), dict(ctl.replans_by_reason),
                          {k: ctl.events.count(k) for k in ("deviation", "replan", "upload", "conflict", "refuel",
                                                            "arrival", "parked", "link-lost", "airspace")},
                          ctl.referee, timed_out, ctl._message, ctl.loop_figures(),
                          real=ctl.ardupilot.report() if ctl.ardupilot is not None else None,
                          rejected_positions={d.id: d.link.filtered_messages for d in ctl.drones.values()
                                              if d.link.filtered_messages})
    return report


def measured_fuel(track: DroneTrack) -> float:
    """Fuel burned by the battery readings (through the mission's map): the first reading minus the last."""
    readings = [track.fuel[s] for s in sorted(track.fuel)]
    return round(readings[0] - readings[-1], 3) if len(readings) > 1 else 0.0
