"""The station's GUIDED steering flown in-process on the emulator's continuous kinematics (no sockets, no clock).

Targets from groundctl.trajectory every STEER_PERIOD_S of vehicle time, as groundctl.ardupilot_flight streams
them, on sitl_sim.kinematics in the mission's true wind; errors sampled at the station's position rate and
judged as groundctl.conformance judges a real copter. Used to fit the kinematics to ArduCopter SITL's
tracking (docs/emulator.md) and by the tests that keep it there.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundctl import conformance
from groundctl.ardupilot_flight import POSITION_HZ, PSC_JERK_XY, STEER_PERIOD_S, plan_limits
from groundctl.trajectory import Trajectory
from planner.fleet import DroneTask, plan_fleet
from planner.missionfile.model import Mission
from planner.world.route import Route
from sitl_sim.kinematics import Kinematics, Limits

SETTLE_S = 8.0


@dataclass(frozen=True)
class Tracking:
    """One drone's horizontal errors against its trajectory over its route (metres)."""

    median_m: float
    p90_m: float
    worst_m: float
    samples_m: tuple[float, ...]
    """Every error, in order, at the station's position rate from the route's start."""


def routes_of(mission: Mission) -> dict[str, Route]:
    tasks = [DroneTask(d.id, d.start, d.goal, d.start_step) for d in mission.drones]
    plan = plan_fleet(mission.world, tasks, horizon=mission.options.horizon, objective=mission.options.objective)
    return {k: r for k, r in plan.routes.items() if r is not None}


def fly_route(mission: Mission, route: Route, drone: str) -> Tracking:
    """Fly ``route`` on the kinematics as the station steers a real copter; the conformance judge's statistics."""
    world, step_s = mission.world, mission.options.step_s
    frame = world.frame
    trajectory = Trajectory(route, frame, step_s)
    limits = {name: value for name, value in plan_limits(route, trajectory, {}, drone).items()}
    got = Limits(limits.get("WPNAV_SPEED", 1000) / 100, limits.get("WPNAV_SPEED_UP", 250) / 100,
                 limits.get("WPNAV_SPEED_DN", 150) / 100, max(250, limits.get("WPNAV_ACCEL", 250)) / 100,
                 max(100, limits.get("WPNAV_ACCEL_Z", 100)) / 100, PSC_JERK_XY)
    start_s, end_s = route.start.step * step_s, route.end.step * step_s
    kin = Kinematics(frame.cell_to_local_m(route.start.cell), start_s - SETTLE_S, lambda: got)
    kin.phase = "hold"  # at its start cell, long enough before its start for the integrator to hold the wind
    kin.hover(kin.t_s)
    judge = conformance.Conformance()
    t_s, next_target_s, next_sample_s = kin.t_s, kin.t_s, kin.t_s
    while t_s < end_s:
        step = int(t_s // step_s)
        w = world.wind_at(frame.local_m_to_cell(*kin.pos), max(0, step))
        kin.wind = (w[0] * frame.cell_m / step_s, w[1] * frame.cell_m / step_s, 0.0)
        if t_s >= next_target_s - 1e-9:
            target = trajectory.at(t_s)
            kin.set_target(target.pos_m, target.vel_m_s, target.acc_m_s2, t_s)
            next_target_s += STEER_PERIOD_S
        if t_s >= next_sample_s - 1e-9:
            if t_s >= start_s:
                judge.observe(t_s, conformance.error(kin.pos, trajectory.at(t_s)))
            next_sample_s += 1.0 / POSITION_HZ
        t_s = min(next_target_s, next_sample_s)
        kin.advance(t_s)
    return Tracking(judge.percentile_horizontal_m(0.5), judge.percentile_horizontal_m(0.9), judge.worst_horizontal_m,
                    tuple(judge.horizontal_m))
