"""The mission, as loaded from YAML: world, fleet, timed events and run options (see docs/missions.md)."""

from __future__ import annotations

from dataclasses import dataclass, field

from planner.world.grid import World
from planner.world.types import Cell, Objective, Wind
from planner.world.wind import WindEpoch


@dataclass(frozen=True)
class DroneSpec:
    """One drone of the fleet."""

    id: str
    start: Cell
    goal: Cell
    start_step: int = 0
    endpoint: str | None = None
    """A pymavlink connection string (udpin:/udpout:/tcp:/serial); None: fly it on the bundled emulator."""


@dataclass(frozen=True)
class Traffic:
    """A non-cooperative aircraft (seen over ADS-B) flying a straight line, one velocity step per step."""

    ident: str
    icao: int
    start: Cell
    velocity: Wind
    """Cells per step, components in {-1, 0, 1}."""
    from_step: int
    to_step: int
    """The aircraft is in the airspace for from_step <= s < to_step (or until it leaves the grid)."""

    def cell_at(self, step: int) -> Cell | None:
        if not (self.from_step <= step < self.to_step):
            return None
        k = step - self.from_step
        return Cell(self.start[0] + k * self.velocity[0], self.start[1] + k * self.velocity[1],
                    self.start[2] + k * self.velocity[2])


@dataclass(frozen=True)
class Event:
    """A timed change of the airspace or the tasking.

    ``kind`` is one of ``wind`` (``wind`` set: a new field from ``step`` on), ``storm`` (``cells`` closed for
    ``step <= s < to_step``), ``obstacle`` (``cells`` closed from ``step`` on), ``traffic`` (``traffic`` set),
    ``goal`` (``drone`` gets ``goal``).

    An announced event reaches the ground station at ``step - notice_steps`` (a weather or traffic feed, or a
    tasking order); an unannounced one only shows in telemetry. The emulator applies every event at ``step``.
    """

    kind: str
    step: int
    announced: bool = True
    notice_steps: int = 0
    line: int = 0
    """Line in the mission file, for messages."""
    cells: frozenset[Cell] = frozenset()
    to_step: int | None = None
    wind: WindEpoch | None = None
    traffic: Traffic | None = None
    drone: str | None = None
    goal: Cell | None = None

    @property
    def known_step(self) -> int:
        """The step at which the ground station learns of it (announced events only)."""
        return self.step - self.notice_steps


@dataclass(frozen=True)
class RunOptions:
    """How the mission is flown."""

    step_s: float = 1.0
    """Mission time per step."""
    rate: float = 1.0
    """Emulator steps per wall-clock second (1.0 = real time when step_s is 1)."""
    horizon: int = 200
    """Every route must arrive within this many steps of its start."""
    objective: Objective = "fuel"
    lead_steps: int = 2
    """Replans keep each drone's route unchanged for this many steps ahead (it is already flying them)."""
    seed: int = 0


@dataclass(frozen=True)
class ArdupilotSpec:
    """The mission's ``ardupilot:`` section: fly ArduCopter SITL instances the ground station starts itself."""

    binary: str | None = None
    """The SITL binary (relative paths are resolved against the mission file); None: ``$ARDUPILOT_BIN``."""
    speedup: float = 1.0
    defaults: str | None = None
    """Default parameter file (copter.parm); None: ``$ARDUPILOT_PARM`` or the one beside the binary."""


@dataclass(frozen=True)
class BatteryMap:
    """How a fuel unit maps to a real battery (the mission's ``battery:`` section)."""

    mah_per_unit: float | None = None
    """BATTERY_STATUS.current_consumed mAh per fuel unit."""
    percent_per_unit: float | None = None
    """BATTERY_STATUS.battery_remaining percent per fuel unit (used when mah_per_unit is not given)."""
    tolerance: float = 1.0
    """Measured fuel may differ from the plan by this many units before it is reported as off plan."""


@dataclass(frozen=True)
class Mission:
    """A loaded, checked mission."""

    path: str
    name: str
    world: World
    """The world as known before flight: no events applied (the emulator's truth adds them at their step)."""
    drones: tuple[DroneSpec, ...]
    events: tuple[Event, ...] = ()
    options: RunOptions = field(default_factory=RunOptions)
    ardupilot: ArdupilotSpec | None = None
    battery: BatteryMap | None = None
