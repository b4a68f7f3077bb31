"""Fleet benchmark: ``python -m benchmarks.fleet`` (Table 1 metrics, timings, replan latency p50/p95)."""

from __future__ import annotations

import math
import pickle
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import click
import numpy as np

from benchmarks.command_line import read_options
from benchmarks.fleet_scale import Point, default_points
from benchmarks.fleet_scale import sweep as scale_sweep
from benchmarks.fleet_storm import bench_storm
from planner.fleet.coordination import DroneTask, FleetPlan, check_plan, plan_fleet
from planner.fleet.metrics import compute_metrics, format_table1
from planner.missionfile.fleetgen import seeded_obstacles, spread_cells
from planner.replan.replanner import Change, ClosureChange, FleetReplanner, ReplanResult, WindChange
from planner.world.grid import Closure, FuelParams, World
from planner.world.route import Route
from planner.world.types import WAIT, Cell
from planner.world.wind import WindEpoch, seeded_schedule

TARGETS = {"fleet100_total_s": 0.5, "replan_p95_ms": 5.0, "scale_total_s": 10.0, "optimality_ratio": 1.02}
"""The issue's targets on a 2-core machine."""


def percentile(values: Sequence[float], q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return math.nan
    return ordered[min(len(ordered) - 1, max(0, math.ceil(q * len(ordered)) - 1))]


def scale_case(
    drones: int, size: tuple[int, int, int], seed: int, calm: bool, distance: tuple[int, int]
) -> tuple[World, list[DroneTask]]:
    """The scale case: 15% seeded obstacles, spread stations, seeded wind (every 5 steps) unless calm.

    Starts and goals are distinct free cells at Chebyshev distance ``distance`` (inclusive) from each other,
    below a third of the height, so routes are about as long as the paper's (25 moves).
    """
    blocked = np.zeros(size, dtype=bool)
    stations = spread_cells(blocked, max(3, drones // 60), seed)
    blocked = seeded_obstacles(blocked, 0.15, seed + 1, stations)
    wind = None if calm else seeded_schedule(size, seed=seed + 2, period=5, epochs=10)
    world = World(
        size=size,
        blocked=blocked,
        stations=frozenset(stations),
        wind=wind,  # type: ignore[arg-type]
        fuel=FuelParams(20.0, 10.0),
    )
    rng = np.random.default_rng(seed + 3)
    free = np.argwhere(~blocked)
    free = free[free[:, 2] < max(2, size[2] // 3)]
    used: set[Cell] = set(stations)
    tasks: list[DroneTask] = []
    while len(tasks) < drones:
        start = Cell(*(int(v) for v in free[rng.integers(len(free))]))
        lo, hi = distance
        offset = rng.integers(-hi, hi + 1, size=3)
        offset[2] = int(np.clip(offset[2], -2, 2))
        goal = Cell(*(int(v) for v in np.asarray(start) + offset))
        if (
            not world.in_bounds(goal)
            or blocked[goal]
            or start in used
            or goal in used
            or start == goal
            or not lo <= max(abs(int(v)) for v in offset) <= hi
        ):
            continue
        used |= {start, goal}
        tasks.append(DroneTask(f"s{len(tasks)}", start, goal))
    return world, tasks


def report(name: str, world: World, plan: FleetPlan, horizon: int) -> dict[str, float]:
    """Print the Table 1 metrics of ``plan`` (re-validated here, outside the timing)."""
    problems = check_plan(world, plan, None, horizon)
    metrics = compute_metrics(plan, problems=problems)
    search_ms = sorted(plan.planning_ms.values())
    print(f"\n== {name}: {len(plan.tasks)} drones on {world.size[0]}x{world.size[1]}x{world.size[2]} ==")
    print(format_table1(metrics))
    print(
        f"per-drone search+check ms: p50 {percentile(search_ms, 0.5):.1f}, "
        f"p95 {percentile(search_ms, 0.95):.1f}, "
        f"max {search_ms[-1] if search_ms else 0:.1f}; sum {sum(search_ms) / 1000:.2f} s of "
        f"{plan.elapsed_ms / 1000:.2f} s wall "
        f"(fleet overhead {max(0.0, plan.elapsed_ms - sum(search_ms)):.0f} ms)"
    )
    return {
        "total_s": metrics.total_planning_s,
        "ratio": metrics.optimality_ratio,
        "valid": float(metrics.valid),
    }


def _flying(plan: FleetPlan, step: int) -> list[str]:
    return sorted(
        d for d, r in plan.routes.items() if d not in plan.parked and r.start.step <= step < r.end.step - 4
    )


Disturb = Callable[[World, Route, int], "list[Change] | None"]
"""Makes the change of one trial near a flying drone's route (None: no change fits this drone)."""


def closure_ahead(world: World, route: Route, now: int) -> list[Change] | None:
    """Close the cell the drone is planned in 4 steps after ``now``, from 3 steps after ``now`` on."""
    ahead = route.cell_at(now + 4)
    return [ClosureChange(Closure(now + 3, None, frozenset({ahead}), "obstacle"))]  # type: ignore[arg-type]


def gust_ahead(world: World, route: Route, now: int) -> list[Change] | None:
    """Change the wind in one cell the drone steers into 3+ steps after ``now``.

    A new epoch replaces the schedule from its start on, so the change is the modified epoch followed by
    every later epoch unchanged (a local gust report, not a new forecast): only drones that steer into the
    changed cell while that epoch is in force are affected.
    """
    epochs = world.wind.epochs
    entry = next((s for s in route.steps if s.step > now + 3 and s.action not in (None, WAIT)), None)
    if entry is None:
        return None
    before = route.steps[entry.step - route.start.step - 1]
    index = world.wind.epoch_index(before.step)
    if index < 0:
        return None
    move: tuple[int, int, int] = entry.action  # type: ignore[assignment]
    intended = (before.cell[0] + move[0], before.cell[1] + move[1], before.cell[2] + move[2])
    field = epochs[index].field.copy()
    old = tuple(int(v) for v in field[intended])
    field[intended] = (-1, 0, 0) if old != (-1, 0, 0) else (1, 0, 0)
    changes: list[Change] = [WindChange(WindEpoch(epochs[index].from_step, field))]
    return changes + [WindChange(e) for e in epochs[index + 1 :]]


@dataclass
class Trials:
    """One replan benchmark's figures, a list entry per trial."""

    elapsed_ms: list[float] = field(default_factory=list)
    search_ms: list[float] = field(default_factory=list)
    """Of elapsed_ms, the time inside the searches (ReplanResult.search_ms)."""
    replanned: list[int] = field(default_factory=list)
    results: list[tuple[FleetReplanner, ReplanResult]] = field(default_factory=list)
    """Each trial's replanner and result (kept only with ``keep``, for the optimality check)."""


def replan_trials(
    world: World,
    plan: FleetPlan,
    horizon: int,
    trials: int,
    now: int,
    rng: np.random.Generator,
    validation: str,
    disturb: Disturb,
    keep: bool = False,
    **options: Any,
) -> Trials:
    """Disturb a random flying drone's route ``trials`` times, each on a fresh replanner, and time the replan.

    Args:
        world: the world of ``plan``.
        plan: the fleet plan.
        horizon: the planning horizon.
        trials: how many draws (a draw whose drone ``disturb`` finds nothing for is skipped).
        now: the step the changes become known.
        rng: draws the drones.
        validation: the replanner's validation mode.
        disturb: makes the change near the drawn drone's route.
        keep: keep every replanner and result in the figures.
        options: passed on to FleetReplanner (``repair``, ...).
    """
    figures = Trials()
    flying = _flying(plan, now + 4)
    for _ in range(min(trials, len(flying))):
        drone = flying[int(rng.integers(len(flying)))]
        changes = disturb(world, plan.routes[drone], now)
        if changes is None:
            continue
        replanner = FleetReplanner(world, plan, horizon=horizon, validation=validation, **options)
        result = replanner.apply(changes, now_step=now, lead_steps=2)
        figures.elapsed_ms.append(result.elapsed_ms)
        figures.search_ms.append(result.search_ms)
        figures.replanned.append(len(result.replanned))
        if keep:
            figures.results.append((replanner, result))
    return figures


def bench_replans(name: str, world: World, plan: FleetPlan, horizon: int, trials: int, seed: int) -> float:
    """Print replan latency (p50/p95) after closures and wind changes in both validation modes.

    Besides the whole replan, the fleet layer's own share (the replan minus its searches) is printed: the
    part this module's callers own, as opposed to planner.search.astar's.

    Returns:
        The worst p95 of the incremental mode.
    """
    worst = 0.0
    for offset, validation in enumerate(("incremental", "full")):
        # Different draws per mode: the search caches by world content, so repeating a change is warm.
        rng = np.random.default_rng(seed + 1000 * offset)
        for label, disturb in (("closure", closure_ahead), ("wind", gust_ahead)):
            if disturb is gust_ahead and not world.wind.epochs:
                figures = Trials()
            else:
                figures = replan_trials(world, plan, horizon, trials, 2, rng, validation, disturb)
            times = figures.elapsed_ms
            if not times:
                print(f"{name} replan after {label} ({validation}): no flying drone to disturb")
                continue
            p95 = percentile(times, 0.95)
            if validation == "incremental":
                worst = max(worst, p95)
            own = [t - s for t, s in zip(times, figures.search_ms, strict=True)]
            print(
                f"{name} replan after {label} ({validation} validation): {len(times)} trials, "
                f"p50 {statistics.median(times):.2f} ms, p95 {p95:.2f} ms, max {max(times):.2f} ms; "
                f"fleet layer without searches p50 {statistics.median(own):.2f} ms, "
                f"p95 {percentile(own, 0.95):.2f} ms; "
                f"drones replanned per trial: mean {statistics.mean(figures.replanned):.2f}, "
                f"max {max(figures.replanned)}"
            )
    return worst


@dataclass(frozen=True)
class FleetOptions:
    """The command line, as click read it."""

    cases: str
    missions: str
    scale_drones: int
    scale_size: str
    scale_calm: bool
    replans: int
    seed: int
    plans: str | None
    cost_to_go: bool
    sweep_timeout_s: float
    sweep_points: str | None
    sweep_workers: str


def parse_points(text: str) -> list[Point]:
    """``D@XxYxZ,...`` (e.g. ``10@64x64x32,100@30x30x30``) as sweep points; ValueError names the bad one."""
    points = []
    for item in (t.strip() for t in text.split(",") if t.strip()):
        drones, _, size = item.partition("@")
        dims = size.split("x")
        if not drones.isdigit() or len(dims) != 3 or not all(d.isdigit() for d in dims):
            raise click.BadParameter(f"{item!r} is not DRONES@XxYxZ", param_hint="--sweep-points")
        points.append(Point(int(drones), (int(dims[0]), int(dims[1]), int(dims[2]))))
    return points


def parse_command_line(argv: Sequence[str] | None = None) -> FleetOptions:
    """Read ``argv`` (None: the process's arguments); a usage error exits 2 with one line, --help exits 0."""
    context: dict[str, object] = {"help_option_names": ["-h", "--help"]}

    @click.command(help=__doc__, context_settings=context)
    @click.option("--cases", default="fleet5,fleet100,scale", show_default=True,
                  help="comma-separated: fleet5, fleet100 (missions/*.yaml), scale and scale-sweep")
    @click.option("--missions", default=str(Path(__file__).resolve().parent.parent / "missions"), show_default=True)
    @click.option("--scale-drones", type=int, default=1000, show_default=True)
    @click.option("--scale-size", default="64,64,32", show_default=True)
    @click.option("--scale-calm", is_flag=True, help="no wind in the scale case")
    @click.option("--replans", type=int, default=30, show_default=True, help="trials per replan benchmark")
    @click.option("--seed", type=int, default=7, show_default=True)
    @click.option("--plans", help="directory to keep planned cases in (pickles) and reuse them from")
    @click.option("--cost-to-go/--old-heuristic", default=True, show_default=True,
                  help="guide the searches by the time-dependent cost-to-go (planner.search.cost_to_go, the default) "
                  "or by the relaxed goal tables")
    @click.option("--sweep-timeout", "sweep_timeout_s", type=float, default=60.0, show_default=True,
                  help="scale-sweep: seconds a point may take before it is reported as no result")
    @click.option("--sweep-points", help="scale-sweep: DRONES@XxYxZ,... (default: 10-1000 drones on 64x64x32, "
                  "100 drones on 30x30x30, 64x64x64 and 100x100x30)")
    @click.option("--sweep-workers", default="1", show_default=True,
                  help="scale-sweep: comma-separated process counts for the independent searches, each point run "
                  "once per count (e.g. 1,2: the speed-up of two cores)")
    def read(cases: str, missions: str, scale_drones: int, scale_size: str, scale_calm: bool,
             replans: int, seed: int, plans: str | None, cost_to_go: bool, sweep_timeout_s: float,
             sweep_points: str | None, sweep_workers: str) -> FleetOptions:
        if sweep_points is not None:
            parse_points(sweep_points)
        if not all(w.strip().isdigit() and int(w) > 0 for w in sweep_workers.split(",")):
            raise click.BadParameter(f"{sweep_workers!r} is not a list of positive counts",
                                     param_hint="--sweep-workers")
        return FleetOptions(cases, missions, scale_drones, scale_size, scale_calm, replans, seed, plans, cost_to_go,
                            sweep_timeout_s, sweep_points, sweep_workers)

    return read_options(read, argv, "python -m benchmarks.fleet", FleetOptions)


def _peer(args: FleetOptions, case: str, tasks: list[DroneTask], horizon: int) -> str:
    """Plan ``case`` with the other heuristic first (its peer in this run), both from cold caches: a line."""
    import planner.search.astar as astar
    from planner.missionfile.loader import load_mission

    astar.load_kernels()
    astar.USE_COST_TO_GO = not args.cost_to_go
    astar.clear_search_caches()
    world = load_mission(Path(args.missions) / f"{case}.yaml").world
    began = time.perf_counter()
    plan = plan_fleet(world, tasks, horizon=horizon, seed=args.seed)
    wall = time.perf_counter() - began
    metrics = compute_metrics(plan, problems=check_plan(world, plan, None, horizon))
    astar.USE_COST_TO_GO = args.cost_to_go
    astar.clear_search_caches()
    guide = "relaxed goal tables (old)" if args.cost_to_go else "cost-to-go"
    return (f"{case} peer, {guide}: plan {wall:.2f} s, ratio {metrics.optimality_ratio:.4f}, "
            f"valid {metrics.valid}, {sum(plan.expansions.values())} expansions")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the fleet benchmark; returns 0 (figures are printed, targets compared, nothing asserted)."""
    args = parse_command_line(argv)
    import planner.search.astar as astar

    astar.USE_COST_TO_GO = args.cost_to_go
    from planner.missionfile.loader import load_mission

    summary: list[str] = []
    for case in [c.strip() for c in args.cases.split(",") if c.strip()]:
        if case == "scale-sweep":
            points = parse_points(args.sweep_points) if args.sweep_points else default_points()
            summary += scale_sweep(points, args.seed, args.scale_calm, args.cost_to_go, args.sweep_timeout_s,
                                   [int(w) for w in args.sweep_workers.split(",")])
            continue
        if case == "scale":
            size = tuple(int(v) for v in args.scale_size.split(","))
            world, tasks = scale_case(args.scale_drones, size, args.seed, args.scale_calm, (6, 14))  # type: ignore[arg-type]
            horizon = 150
            name = f"scale{args.scale_drones}" + ("-calm" if args.scale_calm else "")
        else:
            mission = load_mission(Path(args.missions) / f"{case}.yaml")
            world, horizon, name = mission.world, mission.options.horizon, case
            tasks = [DroneTask(d.id, d.start, d.goal, d.start_step) for d in mission.drones]
        if case == "fleet100":
            summary.append(_peer(args, case, tasks, horizon))
        cached = Path(args.plans) / f"{name}.pickle" if args.plans else None
        if cached is not None and cached.exists():
            plan = pickle.loads(cached.read_bytes())
            wall = plan.elapsed_ms / 1000.0
        else:
            astar.load_kernels()  # numba's cache load is not planning time (plan_fleet says the same)
            began = time.perf_counter()
            plan = plan_fleet(world, tasks, horizon=horizon, seed=args.seed)
            wall = time.perf_counter() - began
            if cached is not None:
                cached.parent.mkdir(parents=True, exist_ok=True)
                cached.write_bytes(pickle.dumps(plan))
        figures = report(name, world, plan, horizon)
        guide = "cost-to-go" if args.cost_to_go else "relaxed goal tables (old)"
        line = (f"{name}, {guide}: plan {wall:.2f} s, ratio {figures['ratio']:.4f}, valid {bool(figures['valid'])}, "
                f"{sum(plan.expansions.values())} expansions")
        if case == "fleet100":
            line += f" (target <= {TARGETS['fleet100_total_s']} s, ratio <= {TARGETS['optimality_ratio']})"
        if case == "scale":
            line += f" (target <= {TARGETS['scale_total_s']} s)"
        if case != "scale" and args.replans > 0:
            worst = bench_replans(name, world, replace(plan), horizon, args.replans, args.seed)
            if case == "fleet100":
                bench_storm(name, world, replace(plan), horizon)
            target = TARGETS["replan_p95_ms"]
            line += f"; replan p95 {worst:.2f} ms (incremental validation; target <= {target} ms)"
        summary.append(line)
    print("\n== summary ==")
    print("\n".join(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
