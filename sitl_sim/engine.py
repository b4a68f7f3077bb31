"""The emulator's core: the fleet, the step clock (S and T0), the true world and the referee, no sockets."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from planner.missionfile.model import Mission
from planner.world.types import Cell
from sitl_sim.continuous import continuous_flight
from sitl_sim.mav import mavlink
from sitl_sim.protocol import VehicleEndpoint
from sitl_sim.referee import Airborne, Incident, Referee, VehicleRecord
from sitl_sim.vehicle import Notice, Vehicle
from sitl_sim.world_truth import TrueWorld, event_summary

DISARM_DELAY_S = 10.0
"""ArduCopter's DISARM_DELAY: armed on the ground this long (sim time) without taking off: disarm."""

POSITIONS_REFRESH_S = 1.0
"""When only cells and fuel changed, the summary is rewritten at most this often (wall clock)."""


@dataclass
class SimOptions:
    """How to run the emulator (the CLI flags)."""

    rate: float | None = None
    """Steps per wall second; None: the mission's run.rate."""
    boot_s: float = 1.0
    """Wall seconds before the vehicles are ready to arm."""
    stream_defaults: bool = False
    signing_key: bytes | None = None
    signing_keys: dict[str, bytes] = field(default_factory=dict)
    """Per drone id (``*``: every other drone), from --signing-key-file; ``signing_key`` is the fleet-wide one."""
    kills: dict[str, int] = field(default_factory=dict)
    """drone id -> mission step from which its link is dead."""
    summary_path: Path = Path("sitl_sim_summary.json")
    log: TextIO | None = None
    kinematics: str = "grid"
    """grid: one cell per step; ardupilot: continuous flight in GUIDED like ArduCopter (sitl_sim.kinematics)."""
    upload_brake_s: float = 0.0
    """Mission seconds an AUTO vehicle loses when a mission is uploaded while it flies (ArduCopter 4.5.6 SITL:
    about 3 s, docs/emulator.md); 0: none (the grid abstraction)."""


class Simulation:
    """N vehicles over one true world; ``tick`` advances the emulator step S by one."""

    def __init__(self, mission: Mission, options: SimOptions, now: float) -> None:
        self.mission = mission
        self.options = options
        self.truth = TrueWorld(mission)
        self.step_s = mission.options.step_s
        self.rate = options.rate if options.rate is not None else mission.options.rate
        self.start_wall = now
        self.step_started = now
        self.sim_step = 0
        self.t0: int | None = None
        self.referee = Referee(mission.name, log=options.log)
        world = self.truth.world
        self.vehicles: list[Vehicle] = []
        self.links: list[VehicleEndpoint] = []
        replay_tables: dict[bytes, dict[tuple[int, int, int], int]] = {}
        """One replay table per key: vehicles that share a key refuse each other's captured frames."""
        for index, drone in enumerate(mission.drones):
            start = Cell(*drone.start)
            v = Vehicle(
                index=index,
                drone=drone,
                capacity=world.fuel.capacity,
                fuel=world.fuel.capacity,
                cell=start,
                home_cell=start,
                step_s=self.step_s,
                upload_brake_steps=math.ceil(options.upload_brake_s / self.step_s - 1e-9),
            )
            self.vehicles.append(v)
            key = options.signing_keys.get(drone.id, options.signing_keys.get("*", options.signing_key))
            self.links.append(
                VehicleEndpoint(
                    self,
                    v,
                    signing_key=key,
                    signing_streams=replay_tables.setdefault(key, {}) if key is not None else None,
                    stream_defaults=options.stream_defaults,
                    now=now,
                )
            )
            if options.kinematics == "ardupilot":
                v.kin = continuous_flight(world, start, self.links[-1].params)
                v.clock_s = self.sim_now_s
            self.referee.vehicles[drone.id] = VehicleRecord(
                drone.id, v.sysid, start, v.fuel, goal=Cell(*drone.goal)
            )
        self._rejected_seen = 0
        self.timing: dict[str, float] = {"ticks": 0, "ticks_late": 0, "max_lag_s": 0.0}
        """Kept by the socket loop: steps run, steps begun more than a step late, the worst lag."""
        self.arrived: set[str] = set()
        self._written_at = now

    # --- clock -----------------------------------------------------------------------------------------

    def stream_time_scale(self) -> float:
        """Sim seconds per wall second that message intervals are read in: 1 (wall-clock intervals), or with
        the ArduPilot kinematics the sim's own speed (ArduCopter's intervals are in its own time)."""
        return self.rate * self.step_s if self.options.kinematics == "ardupilot" else 1.0

    def sim_now_s(self) -> float:
        """Sim time now (continuous kinematics integrate up to it between ticks)."""
        return self.time_boot_ms(time.monotonic()) / 1000.0

    def mission_step(self) -> int | None:
        """m = S - T0, or None before anyone launched."""
        return None if self.t0 is None else self.sim_step - self.t0

    def world_step(self) -> int:
        """The step to ask the true world at: the mission step, or -1 (nothing happened yet) before T0."""
        m = self.mission_step()
        return -1 if m is None else m

    def time_boot_ms(self, now: float) -> int:
        frac = min(max((now - self.step_started) * self.rate, 0.0), 0.999)
        return int((self.sim_step + frac) * self.step_s * 1000)

    def ready(self, now: float) -> bool:
        return now - self.start_wall >= self.options.boot_s

    def get_t0(self) -> float:
        return -1.0 if self.t0 is None else float(self.t0)

    def set_t0(self, value: float) -> None:
        self.t0 = None if value < 0 else int(round(value))
        self.referee.log_event(self.mission_step(), f"T0 set to {self.get_t0():.0f}")
        self.referee.dirty = True

    def entered_auto(self) -> None:
        if self.t0 is None:
            self.t0 = self.sim_step
            self.referee.log_event(0, f"T0 = {self.t0} (first AUTO)")
            self.referee.dirty = True

    def link_alive(self, index: int) -> bool:
        """False once the vehicle's --kill step has come: it neither sends nor receives."""
        kill = self.options.kills.get(self.vehicles[index].drone.id)
        m = self.mission_step()
        return kill is None or m is None or m < kill

    def vehicle_crashed(self, v: Vehicle, kind: str) -> None:
        """A crash caused by a command (forced disarm in flight)."""
        self.referee.record(Incident(self.mission_step(), "crash", (v.drone.id,), v.cell, kind))

    # --- one step --------------------------------------------------------------------------------------

    def tick(self, now: float) -> None:
        """Advance S by one: every vehicle flies, events take effect, the referee checks, reports go out."""
        ws = self.world_step()
        before = [v.cell if v.airborne else None for v in self.vehicles]
        notes: list[list[Notice]] = [v.fly(self.truth, ws, self.sim_step) for v in self.vehicles]
        self.sim_step += 1
        self.step_started = now
        m = self.mission_step()
        ws = self.world_step()
        world = self.truth.world
        if m is not None:
            for event in self.truth.events_at(m):
                self.referee.log_event(m, "applied: " + event_summary(event))
            for event in self.truth.events_at(m, known=True):
                for link in self.links:
                    link.text("Event: " + event_summary(event))
        self._auto_disarm()
        for link in self.links:
            link.gcs_failsafe(now)
        for index, v in enumerate(self.vehicles):
            for note in notes[index]:
                if note.kind == "fuel_out":
                    self.referee.record(Incident(m, "fuel_out", (v.drone.id,), note.cell), "fuel_outs")
                elif note.kind == "landed":
                    goal = self.truth.goal_of(v.drone, ws)
                    if note.cell == goal:
                        self.arrived.add(v.drone.id)
                        self.referee.record(Incident(m, "arrival", (v.drone.id,), note.cell), "arrivals")
                    else:
                        self.arrived.discard(v.drone.id)
                        self.referee.record(
                            Incident(
                                m,
                                "landed_elsewhere",
                                (v.drone.id,),
                                note.cell,
                                f"goal {goal[0]},{goal[1]},{goal[2]}",
                            ),
                            "landed_elsewhere",
                        )
        crashed_now: set[str] = set()
        for v in self.vehicles:
            if v.airborne and not world.is_open(v.cell, ws):
                self.referee.record(Incident(m, "obstacle_crash", (v.drone.id,), v.cell), "obstacle_crashes")
                v.crash("obstacle")
                crashed_now.add(v.drone.id)
        airborne = [
            Airborne(v.drone.id, v.cell, before[i]) for i, v in enumerate(self.vehicles) if v.airborne
        ]
        traffic = self.truth.traffic_at(ws) if m is not None else []
        crashes = self.referee.check_step(m, airborne, [(t.traffic.ident, t.cell) for t in traffic])
        by_id = {v.drone.id: v for v in self.vehicles}
        for drone_id, kind in crashes:
            if not by_id[drone_id].crashed:
                by_id[drone_id].crash(kind)
                crashed_now.add(drone_id)
        for index, v in enumerate(self.vehicles):
            self._update_record(v, m, ws)
            link = self.links[index]
            if not self.link_alive(index):
                continue
            for note in notes[index]:
                link.notice(note, now)
            if v.drone.id in crashed_now:
                link.text(f"Crash: {v.crash_kind}", mavlink.MAV_SEVERITY_CRITICAL)
            if traffic and link.has_client:
                for t in traffic:
                    link.send(self._adsb(t.traffic, t.cell))
        rejected = sum(link.rejected for link in self.links)
        if rejected != self._rejected_seen:
            self.referee.counts["rejected_messages"] = rejected
            self._rejected_seen = rejected
            self.referee.dirty = True
        if self.referee.dirty or (self.referee.moved and now - self._written_at >= POSITIONS_REFRESH_S):
            self.write_summary(final=False)
            self._written_at = now

    def _auto_disarm(self) -> None:
        limit = math.ceil(DISARM_DELAY_S / self.step_s)
        for index, v in enumerate(self.vehicles):
            if not v.armed or v.airborne:
                continue
            due = v.disarm_at
            if due is None and v.armed_on_ground_since is not None:
                due = v.armed_on_ground_since + limit
            if due is not None and self.sim_step >= due:
                v.armed = False
                v.armed_on_ground_since = None
                v.disarm_at = None
                if self.link_alive(index):
                    self.links[index].text("Disarming motors")

    def _update_record(self, v: Vehicle, m: int | None, ws: int) -> None:
        if v.crashed:
            state = "crashed"
        elif v.airborne:
            state = "flying"
        elif v.landed:
            state = "arrived" if v.drone.id in self.arrived else "landed"
        else:
            state = "ground"
        self.referee.update_vehicle(v.drone.id, v.cell, v.fuel, state, m, self.truth.goal_of(v.drone, ws))

    def _adsb(self, traffic: Any, cell: Cell) -> Any:
        frame = self.truth.world.frame
        lat, lon, alt = frame.cell_to_geo(cell)
        vx, vy, vz = traffic.velocity
        east, north = vx * frame.cell_m / self.step_s, vy * frame.cell_m / self.step_s
        up = vz * frame.cell_up_m / self.step_s
        heading = (math.degrees(math.atan2(east, north)) % 360.0) if (east or north) else 0.0
        flags = (
            mavlink.ADSB_FLAGS_VALID_COORDS
            | mavlink.ADSB_FLAGS_VALID_ALTITUDE
            | mavlink.ADSB_FLAGS_VALID_HEADING
            | mavlink.ADSB_FLAGS_VALID_VELOCITY
            | mavlink.ADSB_FLAGS_VALID_CALLSIGN
        )
        return mavlink.MAVLink_adsb_vehicle_message(
            traffic.icao,
            round(lat * 1e7),
            round(lon * 1e7),
            mavlink.ADSB_ALTITUDE_TYPE_GEOMETRIC,
            round(alt * 1000),
            round(heading * 100) % 36000,
            round(math.hypot(east, north) * 100),
            round(up * 100),
            traffic.ident.encode()[:8],
            mavlink.ADSB_EMITTER_TYPE_LIGHT,
            1,
            flags,
            0,
        )

    # --- summary ---------------------------------------------------------------------------------------

    def summary_extra(self, final: bool) -> dict[str, Any]:
        return {
            "final": final,
            "sim_step": self.sim_step,
            "t0": self.t0,
            "mission_step": self.mission_step(),
            "step_s": self.step_s,
            "rate": self.rate,
            "timing": dict(self.timing),
            "dropped_by_vehicle": {v.drone.id: link.dropped for v, link in zip(self.vehicles, self.links, strict=True)},
            "last_dropped": next((link.last_drop for link in reversed(self.links) if link.last_drop), ""),
            "rejected_by_vehicle": {
                v.drone.id: link.rejected for v, link in zip(self.vehicles, self.links, strict=True)
            },
        }

    def write_summary(self, *, final: bool) -> None:
        self.referee.write_summary(self.options.summary_path, self.summary_extra(final))
