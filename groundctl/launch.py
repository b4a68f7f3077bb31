"""Launch of the fleet: streams and first uploads, the world-wide T0, arming and AUTO (a mixin of
groundctl.controller.FleetController, which owns the state and runs ``_launch``)."""

from __future__ import annotations

import asyncio

from groundctl import bringup, commands
from groundctl import fleet_links as links
from groundctl.controller_host import ControllerMixin
from groundctl.drone_life import Phase
from groundctl.errors import CommandFailed, GroundctlError, LinkError
from groundctl.missionclock import WallClock
from groundctl.vehicle_runtime import DroneRuntime

LAUNCH_ATTEMPTS = 3


class LaunchMixin(ControllerMixin):
    """Per-vehicle launch steps."""

    async def _prepare(self, drone: DroneRuntime) -> None:
        try:
            await links.start_streams(self, drone)
        except (LinkError, GroundctlError) as exc:
            self._emit("error", drone.id, f"telemetry streams not confirmed: {exc}")
        await self._upload(drone, drone.route, initial=True)  # type: ignore[arg-type]

    async def _set_t0(self, t0: int) -> None:
        """PARAM_SET SIM_T0 on every vehicle at once (it applies to the whole world; the first answer wins)."""
        async def one(drone: DroneRuntime) -> bool:
            try:
                await commands.param_set(drone.link, "SIM_T0", float(t0))
                return True
            except (LinkError, GroundctlError):
                return False

        pending = {asyncio.ensure_future(one(d)) for d in self.drones.values() if not d.ended}
        try:
            while pending:
                done, pending = await asyncio.wait(pending, return_when=asyncio.FIRST_COMPLETED)
                if any(task.result() for task in done):
                    return
        finally:
            for task in pending:
                task.cancel()
        raise GroundctlError("no vehicle accepted SIM_T0")

    async def _takeoff(self, drone: DroneRuntime) -> None:
        route = drone.route
        assert route is not None
        alt_m = self.world.frame.cell_to_local_m(route.start.cell)[2]
        speed = self.world.frame.cell_m / self.step_s
        drone.life.to(Phase.TAKEOFF)
        for attempt in range(1, LAUNCH_ATTEMPTS + 1):
            try:
                if drone.spec.endpoint is None:
                    # The emulator takes off by item 1 when AUTO comes while armed on the ground: no hovering
                    # in GUIDED (burning fuel the plan does not know of) between takeoff and AUTO.
                    began = self._clock()
                    await links.set_mode(drone, "GUIDED")
                    self.command_latency_ms.append((self._clock() - began) * 1000.0)
                    await links.arm(drone)
                else:
                    await bringup.launch(drone.link, drone.telemetry, alt_m)
                    if isinstance(self.clock, WallClock):
                        await asyncio.sleep(max(0.0, self.clock.wall_time_of_step(0) - self._clock()))
                await links.set_mode(drone, "AUTO")
                if drone.life.phase is Phase.TAKEOFF:  # not if it was told to land meanwhile
                    drone.life.to(Phase.FLYING)
                self._spawn(links.change_speed(drone, speed), f"{drone.id} speed")
                if self.clock.step() > route.start.step:
                    self._emit("launch", drone.id, f"in AUTO late, at step {self.clock.step()}")
                return
            except (LinkError, CommandFailed) as exc:
                self._emit("error", drone.id, f"launch attempt {attempt} failed: {exc}")
        if not drone.ended:
            drone.life.to(Phase.FAILED)
        self._emit("failed", drone.id, "could not be launched")
