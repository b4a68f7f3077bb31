"""The 3D world: grid, frame (cell <-> lat/lon/alt), obstacles, pads, closures, turbulence, wind, fuel."""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Iterable
from dataclasses import dataclass, field, replace

import numpy as np

from planner.world.types import Cell, Wind
from planner.world.wind import WindSchedule, calm

EARTH_RADIUS_M = 6378137.0
"""WGS-84 equatorial radius, used by the flat-earth frame."""


@dataclass(frozen=True)
class Frame:
    """Maps cells to the world with a flat-earth approximation around the origin.

    The origin is the south-west-bottom corner of cell (0, 0, 0). The centre of cell (x, y, z) lies
    ``(x + 0.5) * cell_m`` metres east, ``(y + 0.5) * cell_m`` metres north and
    ``(z + 0.5) * cell_up_m`` metres above the origin, whose altitude is ``origin_alt_m`` (AMSL).
    Latitude and longitude follow from the metres by ``lat = lat0 + degrees(north / R)`` and
    ``lon = lon0 + degrees(east / (R cos(lat0)))`` with R = 6378137 m.
    """

    origin_lat_deg: float = 47.3977
    origin_lon_deg: float = 8.5456
    origin_alt_m: float = 0.0
    cell_m: float = 10.0
    """Horizontal edge of a cell."""
    cell_up_m: float = 5.0
    """Vertical edge of a cell."""

    def cell_to_local_m(self, cell: Cell) -> tuple[float, float, float]:
        """Cell centre as (east_m, north_m, up_m) from the origin."""
        return ((cell[0] + 0.5) * self.cell_m, (cell[1] + 0.5) * self.cell_m, (cell[2] + 0.5) * self.cell_up_m)

    def local_m_to_geo(self, east_m: float, north_m: float, up_m: float) -> tuple[float, float, float]:
        """(east_m, north_m, up_m) from the origin to (lat_deg, lon_deg, alt_m AMSL)."""
        lat_deg = self.origin_lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
        lon_deg = self.origin_lon_deg + math.degrees(
            east_m / (EARTH_RADIUS_M * math.cos(math.radians(self.origin_lat_deg))))
        return lat_deg, lon_deg, self.origin_alt_m + up_m

    def geo_to_local_m(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m AMSL) to (east_m, north_m, up_m) from the origin."""
        north_m = math.radians(lat_deg - self.origin_lat_deg) * EARTH_RADIUS_M
        east_m = math.radians(lon_deg - self.origin_lon_deg) * EARTH_RADIUS_M * math.cos(
            math.radians(self.origin_lat_deg))
        return east_m, north_m, alt_m - self.origin_alt_m

    def cell_to_geo(self, cell: Cell) -> tuple[float, float, float]:
        """Cell centre as (lat_deg, lon_deg, alt_m AMSL)."""
        return self.local_m_to_geo(*self.cell_to_local_m(cell))

    def local_m_to_cell(self, east_m: float, north_m: float, up_m: float) -> Cell:
        """The cell containing a local point (it may lie outside the grid)."""
        return Cell(math.floor(east_m / self.cell_m), math.floor(north_m / self.cell_m),
                    math.floor(up_m / self.cell_up_m))

    def geo_to_cell(self, lat_deg: float, lon_deg: float, alt_m: float) -> Cell:
        """The cell containing a geographic point (it may lie outside the grid)."""
        return self.local_m_to_cell(*self.geo_to_local_m(lat_deg, lon_deg, alt_m))

    def offset_from_centre_m(self, cell: Cell, east_m: float, north_m: float, up_m: float) -> float:
        """Distance in metres from a local point to the centre of ``cell`` (for snapping with a tolerance)."""
        ce, cn, cu = self.cell_to_local_m(cell)
        return math.sqrt((east_m - ce) ** 2 + (north_m - cn) ** 2 + (up_m - cu) ** 2)


@dataclass(frozen=True)
class FuelParams:
    """Fuel model: tank capacity F and the amount R a station adds per step spent or arrived there."""

    capacity: float = 20.0
    refuel: float = 10.0


@dataclass(frozen=True)
class Closure:
    """Cells closed (storm, new obstacle, traffic) for steps ``from_step <= s < to_step`` (None: open-ended)."""

    from_step: int
    to_step: int | None
    cells: frozenset[Cell]
    kind: str = "storm"
    """What closed them: storm, obstacle, traffic (for reports only; all are impassable)."""

    def active(self, step: int) -> bool:
        return self.from_step <= step and (self.to_step is None or step < self.to_step)


@dataclass(frozen=True, eq=False)
class World:
    """Everything the physics needs, as known to whoever holds this object (planner, emulator, referee).

    Arrays are indexed ``[x, y, z]``. A World is immutable: ``with_*`` methods return a new one.
    """

    size: tuple[int, int, int]
    blocked: np.ndarray
    """bool (X, Y, Z): static obstacles."""
    stations: frozenset[Cell] = frozenset()
    """Refuelling pads: a drone may wait here, and gains ``fuel.refuel`` on arrival and per wait step."""
    safe_zones: frozenset[Cell] = frozenset()
    """Safe pads: a drone may wait here without burning fuel."""
    alpha: np.ndarray | None = None
    """float (X, Y, Z): turbulence cost factor of the landing cell (1.0 where calm). None: all 1.0."""
    closures: tuple[Closure, ...] = ()
    wind: WindSchedule = field(default=None)  # type: ignore[assignment]
    fuel: FuelParams = FuelParams()
    frame: Frame = Frame()
    separation: int = 0
    """0: drones may be adjacent; 1: no two airborne drones within Chebyshev distance 1."""

    def __post_init__(self) -> None:
        if self.blocked.shape != self.size:
            raise ValueError(f"blocked shape {self.blocked.shape} does not match size {self.size}")
        if self.wind is None:
            object.__setattr__(self, "wind", calm(self.size))
        if self.alpha is None:
            object.__setattr__(self, "alpha", np.ones(self.size, dtype=np.float64))
        if self.alpha.shape != self.size:  # type: ignore[union-attr]
            raise ValueError("alpha shape does not match size")
        breakpoints: set[int] = set(self.wind.change_steps)
        for closure in self.closures:
            breakpoints.add(closure.from_step)
            if closure.to_step is not None:
                breakpoints.add(closure.to_step)
        object.__setattr__(self, "_breakpoints", sorted(breakpoints))

    # --- cells -----------------------------------------------------------------------------------------

    def in_bounds(self, cell: Cell | tuple[int, int, int]) -> bool:
        x, y, z = cell
        nx, ny, nz = self.size
        return 0 <= x < nx and 0 <= y < ny and 0 <= z < nz

    def is_obstacle(self, cell: Cell) -> bool:
        """Static obstacle (True also outside the grid)."""
        return not self.in_bounds(cell) or bool(self.blocked[cell])

    def is_closed(self, cell: Cell, step: int) -> bool:
        """Closed by an active closure at ``step``."""
        return any(c.active(step) and cell in c.cells for c in self.closures)

    def is_open(self, cell: Cell, step: int) -> bool:
        """Inside the grid, not an obstacle, not closed at ``step``."""
        return not self.is_obstacle(cell) and not self.is_closed(cell, step)

    def is_station(self, cell: Cell) -> bool:
        return cell in self.stations

    def is_pad(self, cell: Cell) -> bool:
        """A station or a safe zone: the only cells where a drone may wait."""
        return cell in self.stations or cell in self.safe_zones

    def alpha_at(self, cell: Cell) -> float:
        return float(self.alpha[cell])  # type: ignore[index]

    def wind_at(self, cell: Cell, step: int) -> Wind:
        return self.wind.at(cell, step)

    def cells(self) -> Iterable[Cell]:
        nx, ny, nz = self.size
        for x in range(nx):
            for y in range(ny):
                for z in range(nz):
                    yield Cell(x, y, z)

    # --- time ------------------------------------------------------------------------------------------

    def phase(self, step: int) -> int:
        """An index that is the same for two steps exactly when wind and closures are the same at both."""
        return bisect_right(self._breakpoints, step)  # type: ignore[attr-defined]

    @property
    def last_change_step(self) -> int:
        """From this step on nothing changes (no wind epoch starts, no closure opens or closes)."""
        points = self._breakpoints  # type: ignore[attr-defined]
        return points[-1] if points else 0

    # --- changes ---------------------------------------------------------------------------------------

    def with_closure(self, closure: Closure) -> World:
        return replace(self, closures=(*self.closures, closure))

    def with_wind(self, wind: WindSchedule) -> World:
        return replace(self, wind=wind)


def empty_world(size: tuple[int, int, int], **kwargs: object) -> World:
    """A world with no obstacles (handy in tests)."""
    return World(size=size, blocked=np.zeros(size, dtype=bool), **kwargs)  # type: ignore[arg-type]
