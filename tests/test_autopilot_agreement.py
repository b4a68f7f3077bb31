"""The station predicts the flight the emulator makes: one autopilot model on random worlds with wind and turbulence.

The emulator's vehicle (`sitl_sim.vehicle.Vehicle`) and the ground station's prediction
(`groundctl.tracking.predict_flight`) fly the same waypoints in the same world; their cells must agree step
by step up to the first hold (a blocked autopilot; the station predicts no further than that).
"""

from __future__ import annotations

import numpy as np
import pytest

from groundctl.tracking import predict_flight
from planner.missionfile.model import DroneSpec, Mission, RunOptions
from planner.world.grid import FuelParams, World
from planner.world.route import RouteStep
from planner.world.types import Cell
from planner.world.wind import WindEpoch, WindSchedule
from sitl_sim.mav import AUTO
from sitl_sim.vehicle import Notice, Vehicle
from sitl_sim.world_truth import TrueWorld

SIZE = (6, 6, 4)
STEPS = 6


def random_world(rng: np.random.Generator) -> World:
    blocked = rng.random(SIZE) < 0.15
    alpha = np.where(rng.random(SIZE) < 0.4, rng.choice([1.5, 2.0], size=SIZE), 1.0)
    epochs = tuple(WindEpoch(step, rng.integers(-1, 2, size=(*SIZE, 3), dtype=np.int8)) for step in (0, 3))
    free = np.argwhere(~blocked)
    stations = frozenset(Cell(*map(int, free[i])) for i in rng.choice(len(free), size=2, replace=False))
    return World(size=SIZE, blocked=blocked, stations=stations, alpha=alpha, wind=WindSchedule(SIZE, epochs),
                 fuel=FuelParams(capacity=40.0))


def free_cell(rng: np.random.Generator, world: World) -> Cell:
    free = np.argwhere(~world.blocked)
    return Cell(*map(int, free[rng.integers(len(free))]))


def emulator_flight(world: World, start: Cell, target: Cell) -> list[Cell]:
    """The emulator's vehicle flying towards ``target`` for STEPS steps, up to its first hold."""
    mission = Mission("<test>", "agreement", world, (DroneSpec("a", start, target),), (), RunOptions())
    truth = TrueWorld(mission)
    vehicle = Vehicle(0, mission.drones[0], 40.0, 40.0, start, start, mode=AUTO, armed=True, airborne=True)
    cells = []
    for step in range(STEPS):
        if vehicle.cell == target:
            break
        notes: list[Notice] = []
        vehicle._move_toward(truth, step, target, notes)
        if any(n.text.startswith("Obstacle at") for n in notes):
            break  # blocked: it holds
        cells.append(vehicle.cell)
    return cells


def station_flight(world: World, start: Cell, target: Cell) -> list[Cell]:
    """The ground station's prediction of the same flight (it ends where the autopilot is blocked)."""
    predicted, _ = predict_flight(world, RouteStep(0, start, 40.0), [(target, False)], STEPS)
    return [s.cell for s in predicted]


@pytest.mark.parametrize("seed", range(8))
def test_emulator_and_station_fly_the_same_moves(seed: int) -> None:
    rng = np.random.default_rng(seed)
    compared = 0
    for _ in range(400):
        world = random_world(rng)
        start = free_cell(rng, world)
        target = free_cell(rng, world)
        if start == target:
            continue
        assert emulator_flight(world, start, target) == station_flight(world, start, target), (seed, start, target)
        compared += 1
    assert compared > 350
