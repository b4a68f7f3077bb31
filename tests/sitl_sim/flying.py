"""Drive a Simulation without sockets: upload, arm and start vehicles by calling the protocol layer."""

from __future__ import annotations

from pathlib import Path

from planner.missionfile.model import Mission
from planner.world.types import Cell
from sitl_sim.engine import SimOptions, Simulation
from sitl_sim.items import StoredItem
from sitl_sim.mav import AUTO, GUIDED, mavlink
from tests.sitl_sim.helpers import route_items

NOW = 100.0
"""A wall time well past the boot delay (the simulation is created at 0.0)."""


def make_sim(mission: Mission, tmp_path: Path) -> Simulation:
    return Simulation(mission, SimOptions(boot_s=1.0, summary_path=tmp_path / "summary.json"), 0.0)


def load_route(sim: Simulation, index: int, cells: list[Cell], waits: set[int] | None = None) -> None:
    """Install the documented mission for a route (cells after each action) on vehicle ``index``."""
    v = sim.vehicles[index]
    msgs = route_items(
        v.sysid,
        sim.truth.world.frame,
        Cell(*v.drone.start),
        cells,
        cells[-1] if cells else Cell(*v.drone.start),
        waits=waits,
        step_s=sim.step_s,
    )
    sim.links[index].missions._commit(0, [StoredItem.from_message(m) for m in msgs])


def launch(sim: Simulation, index: int) -> None:
    link = sim.links[index]
    assert link.set_mode(GUIDED)
    assert (
        link.run_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0], NOW)
        == mavlink.MAV_RESULT_ACCEPTED
    )
    assert link.set_mode(AUTO)


def run_steps(sim: Simulation, n: int) -> list[list[Cell | None]]:
    """Tick n times; the airborne cell of every vehicle after each tick."""
    trace = []
    for _ in range(n):
        sim.tick(NOW)
        trace.append([v.cell if v.airborne else None for v in sim.vehicles])
    return trace
