"""What the mixins of groundctl.controller.FleetController take from it: its state and each other's methods.

FleetController is assembled from mixins (groundctl.guard, launch, low_fuel, operator, replanning) that share
the controller's state. ``ControllerHost`` declares, with real types, exactly the attributes and methods the
mixins use from the controller (or from one another), so that mypy checks every such use (a typo is an
error, not a silent ``Any``) and checks that FleetController provides them all.

Each mixin derives from ``ControllerMixin``: ``ControllerHost`` for mypy, plain ``object`` at run time, so
the controller's class hierarchy and method resolution are exactly what they would be without it (no stub
methods in the MRO that could hide a missing implementation). It is a base class with annotated attributes
and abstract methods rather than a ``Protocol``: mypy takes an assignment to a protocol attribute in an
explicit subclass (``self._changes = []`` in a mixin) for a new, inferred definition, not the declared one.
"""

from __future__ import annotations

import asyncio
from abc import abstractmethod
from collections.abc import Awaitable, Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from groundctl.airspace import Airspace, PendingChange
    from groundctl.ardupilot_flight import ArdupilotFleet
    from groundctl.deviation import DeviationPolicy
    from groundctl.event_recorder import EventRecorder
    from groundctl.fleet_state import EventRecord, FleetSnapshot
    from groundctl.low_fuel import RescuePlanner
    from groundctl.missionclock import MissionClock
    from groundctl.planner_process import ReplannerProcess
    from groundctl.safety import ClosureThreat
    from groundctl.vehicle_runtime import DroneRuntime
    from planner.missionfile.model import Mission
    from planner.world.grid import Closure, World
    from planner.world.route import Route, RouteStep


class ControllerHost:
    """The flight controller as its mixins see it (implemented by groundctl.controller.FleetController).

    Declarations only: the attributes are assigned in FleetController.__init__; mypy reports a FleetController
    that lacks one of the (abstract) methods where it is instantiated.
    """

    # --- configuration ----------------------------------------------------------------------------------
    mission: Mission
    world: World
    """The mission's world as planned (the learnt one is ``airspace.world``)."""
    step_s: float
    rate: float
    """Emulator steps per wall second."""
    lead: int
    """run.lead_steps (or the command line's): the floor of the replan lead."""
    use_emulator: bool
    ardupilot: ArdupilotFleet | None
    """Real ArduPilot vehicles: launch, steering, conformance, battery, separation (groundctl.ardupilot_flight)."""

    # --- the flight ---------------------------------------------------------------------------------------
    clock: MissionClock
    deviation_policy: DeviationPolicy
    _clock: Callable[[], float]
    airspace: Airspace
    drones: dict[str, DroneRuntime]
    events: EventRecorder
    step: int
    paused: bool
    finished: bool
    _stop: asyncio.Event
    _land_all: bool
    _message: str
    _tasks: set[asyncio.Task[object]]
    _snapshot_listeners: list[Callable[[FleetSnapshot], None]]
    _event_listeners: list[Callable[[EventRecord], None]]

    # --- replanning and uploads (groundctl.replanning) ----------------------------------------------------
    replanner: ReplannerProcess | None
    _changes: list[PendingChange]
    """(kind, planner.replan.replanner change, why) waiting for the next replan job."""
    _deferred: list[PendingChange]
    _replan_wakeup: asyncio.Event
    _replan_failures: int
    _diverge: dict[int, int | None]
    replan_running: bool
    replan_started_s: float
    planner_state: str
    replan_latency_ms: list[float]
    upload_latency_ms: list[float]
    replans_by_reason: dict[str, int]
    stale_steps: int

    # --- safety rules (groundctl.guard) and the low-fuel rule (groundctl.low_fuel) ---------------------------
    known_closures: list[Closure]
    _guard_cache: tuple[tuple[int, int], World] | None
    """(id of the believed world, closures known) -> the guard's world."""
    command_latency_ms: list[float]
    lag_ms: list[float]
    rescue: RescuePlanner
    rescued: dict[str, Route]
    rescue_latency_ms: list[float]
    _rescue_queue: list[DroneRuntime]
    _rescue_task: asyncio.Task[None] | None

    # --- methods of the controller ------------------------------------------------------------------------
    @abstractmethod
    def _emit(self, kind: str, drone: str | None, message: str, **data: object) -> None: ...

    @abstractmethod
    def _spawn(self, coro: Awaitable[object], what: str) -> None: ...

    @abstractmethod
    def _after(self, delay_s: float, callback: Callable[[], None]) -> None: ...

    @abstractmethod
    async def _all(self, action: Callable[[DroneRuntime], Awaitable[object]]) -> None: ...

    @abstractmethod
    def _wall_step_s(self) -> float: ...

    # --- methods of one mixin that another one calls --------------------------------------------------------
    @abstractmethod
    def wake_replanner(self) -> None: ...

    @abstractmethod
    def replan_from(self, drone: DroneRuntime, state: RouteStep, seq: int | None = None) -> None: ...

    @abstractmethod
    def effective_lead(self) -> int: ...

    @abstractmethod
    def hold_lead(self) -> int: ...

    @abstractmethod
    def reroute_steps(self) -> int: ...

    @abstractmethod
    def _start_upload(self, drone: DroneRuntime, route: Route, fresh: bool = False) -> None: ...

    @abstractmethod
    async def _upload(self, drone: DroneRuntime, route: Route, initial: bool = False) -> None: ...

    @abstractmethod
    def note_closures(self, changes: list[PendingChange]) -> None: ...

    @abstractmethod
    def guard_world(self) -> World: ...

    @abstractmethod
    async def _hold(self, drone: DroneRuntime, threat: ClosureThreat | None, awaiting: Route | None = None
                    ) -> None: ...

    @abstractmethod
    async def resume_auto(self, drone: DroneRuntime) -> None: ...

    @abstractmethod
    def land(self, drone_id: str) -> None: ...

    @abstractmethod
    def land_now(self, drone_id: str, kind: str, why: str) -> None: ...

    @abstractmethod
    def hold_clear_now(self, drone: DroneRuntime) -> bool: ...


# The base of every FleetController mixin: ControllerHost for mypy, ``object`` at run time.
if TYPE_CHECKING:
    ControllerMixin = ControllerHost
else:
    ControllerMixin = object
