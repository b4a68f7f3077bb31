"""A bare ground station for the resume test: plan, upload, arm and AUTO every drone, then keep the links up
until it is killed (``python -m tests.groundctl.mini_station MISSION READY_FILE``)."""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path

from groundctl import commands, mission_client
from groundctl.link import VehicleLink
from planner.fleet.coordination import DroneTask, plan_fleet
from planner.missionfile.loader import load_mission


async def main(mission_path: str, ready: Path) -> None:
    mission = load_mission(mission_path)
    options = mission.options
    plan = plan_fleet(mission.world, [DroneTask(d.id, d.start, d.goal, d.start_step) for d in mission.drones],
                      horizon=options.horizon, objective=options.objective)
    links = []
    for drone in mission.drones:
        link = VehicleLink(drone.endpoint or "", name=drone.id)
        await link.start()
        await link.wait_state("up", 15.0)
        items = mission_client.route_to_items(plan.routes[drone.id], mission.world.frame, step_s=options.step_s)
        await mission_client.upload(link, items)
        links.append(link)
    await asyncio.sleep(1.5)  # the emulator's boot (ready to arm)
    for link in links:
        await commands.set_mode(link, "GUIDED")
        await commands.arm(link)
        await commands.set_mode(link, "AUTO")
    ready.write_text("flying\n")
    await asyncio.Event().wait()  # until killed


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1], Path(sys.argv[2])))
