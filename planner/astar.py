"""Single-drone A* over (cell, fuel, step): wind epochs, closures, refuelling, reservations, a horizon."""

from __future__ import annotations

import gc
import math
from dataclasses import dataclass
from heapq import heappop, heappush
from weakref import WeakKeyDictionary

import numpy as np

from planner.cost import BATCH_ACTIONS, FUEL_DIGITS, burn, outcome_arrays, pad_masks
from planner.grid import World
from planner.heuristic import Bounds, _goal_array, use_goal_table, via_array, world_bounds
from planner.reservations import Reservations
from planner.route import Infeasible, Route, RouteQuery, RouteResult, RouteStep
from planner.types import WAIT, Action, Cell

_ACTIONS: tuple[Action, ...] = BATCH_ACTIONS

TABLE_EPOCHS = 2
"""Goal tables follow the wind epochs for this many epoch starts after the start step, then jump to the final
one (each later table is tighter but costs a Dijkstra: on the bench every epoch halves the worst query's
expansions, on fleet100 1 is fastest in total; 2 is the compromise, see docs/search.md)."""

Row = list[tuple[int, Cell, float, bool, int]]
"""Legal actions from one cell under one phase pair: (landing index, landing, burn, station?, action column)."""


@dataclass
class _Pair:
    """The batch outcome arrays of one (phase of t, phase of t+1) and the rows built from them so far."""

    landing: np.ndarray
    burn: np.ndarray
    rows: list[Row | None]


@dataclass
class _Tables:
    """Per-world cache: flat cell list, station flags and, per phase pair, the outcome arrays and rows."""

    cells: list[Cell]
    station: list[bool]
    pairs: dict[tuple[int, int], _Pair]
    dyadic: bool
    """Every burn is a multiple of 1/256 (alpha values are): sums are exact in binary floating point."""


_TABLES: WeakKeyDictionary[World, _Tables] = WeakKeyDictionary()


def _tables(world: World) -> _Tables:
    found = _TABLES.get(world)
    if found is None:
        nx, ny, nz = world.size
        cells = [Cell(x, y, z) for x in range(nx) for y in range(ny) for z in range(nz)]
        alpha = world.alpha if world.alpha is not None else np.ones(1)
        station = pad_masks(world)[0].reshape(-1).tolist()
        found = _Tables(cells, station, {},
                        bool(np.all(alpha * 64 == np.round(alpha * 64))) and float(np.max(alpha)) < 1e6)
        _TABLES[world] = found
    return found


def _dyadic(value: float) -> bool:
    """Infinite, or a multiple of 1/256 small enough that sums of such values stay exact."""
    return math.isinf(value) or (value * 256 == round(value * 256) and abs(value) < 1e9)


def _index(world: World, cell: Cell) -> int:
    _, ny, nz = world.size
    return (cell[0] * ny + cell[1]) * nz + cell[2]


def _pair(world: World, tables: _Tables, step: int) -> _Pair:
    """The outcome arrays for the phases of ``step`` and ``step + 1`` (built once per world and phase pair)."""
    key = (world.phase(step), world.phase(step + 1))
    found = tables.pairs.get(key)
    if found is None:
        landing, burned = outcome_arrays(world, step)
        found = _Pair(landing, burned, [None] * len(tables.cells))
        tables.pairs[key] = found
    return found


def _row(tables: _Tables, pair: _Pair, idx: int) -> Row:
    """The legal actions from cell ``idx`` (built from the batch arrays on first use)."""
    cells, station = tables.cells, tables.station
    burns = pair.burn[idx].tolist()
    row: Row = [(lidx, cells[lidx], burns[column], station[lidx], column)
                for column, lidx in enumerate(pair.landing[idx].tolist()) if lidx >= 0]
    pair.rows[idx] = row
    return row


def warm(world: World, rows: bool = False) -> None:
    """Build the outcome arrays for every phase pair (optional: they are built on first use anyway).

    Benchmarks call this so per-query timings exclude the one-off table build, as networkx's do.

    Args:
        world: the world.
        rows: also build every cell's Python row (what the search reads; otherwise built on first expansion).
    """
    tables = _tables(world)
    for step in range(world.last_change_step + 1):
        pair = _pair(world, tables, step)
        if rows:
            for idx, row in enumerate(pair.rows):
                if row is None:
                    _row(tables, pair, idx)


def reachable(world: World, start: Cell, start_step: int, goal: Cell) -> bool:
    """Whether any sequence of legal actions leads from ``start`` at ``start_step`` to ``goal``, ignoring
    fuel, the horizon and reservations (the "unreachable" verdict), by vectorized forward sets of cells.

    Before the last change the set is stepped one step at a time; after it the world is time-invariant, so the
    closure of that set under the final phase pair decides. About a hundred ms on 30^3, so the search calls it
    only once it has expanded CHECK_REACH_AFTER states.
    """
    tables = _tables(world)
    goal_idx, last = _index(world, goal), world.last_change_step
    current = np.zeros(len(tables.cells), dtype=bool)
    current[_index(world, start)] = True
    step = start_step
    while True:
        if current[goal_idx]:
            return True
        landing = _pair(world, tables, min(step, last)).landing[current].reshape(-1)
        after = np.zeros_like(current)
        after[landing[landing >= 0]] = True
        if step >= last:  # time-invariant from here: grow the union to its closure
            after |= current
            if np.array_equal(after, current):
                return False
        current, step = after, step + 1


CHECK_REACH_AFTER = 20_000
"""Expansions after which a failing-looking search first checks reachability (so "unreachable" is fast)."""


@dataclass
class _Found:
    node: tuple[object, ...] | None
    expansions: int
    unreachable: bool = False


def _search(world: World, query: RouteQuery, reservations: Reservations | None, start_fuel: float,
            capacity: float, limit_step: int | None) -> _Found:
    """The one A*: returns the goal node (idx, fuel, step, g1, g2, parent, outcome) or None.

    Lexicographic cost (g1, g2): (burn, steps) for objective "fuel", (steps, burn) for "steps". States at the
    same (cell, folded step) are pruned by dominance: an expanded state with at least as much fuel and no
    later step (its g is no larger, since it was popped first under a consistent heuristic) dominates.
    After ``fold`` nothing in the world or the reservations changes, so steps fold there.
    """
    tables = _tables(world)
    cells = tables.cells
    refuel = world.fuel.refuel
    last_change = world.last_change_step
    fold = max(last_change, reservations.last_step) if reservations is not None else last_change
    by_fuel = query.objective == "fuel"
    gx, gy, gz = query.goal
    goal_idx = _index(world, query.goal)
    start = query.start
    start_step = query.start_step
    if reservations is not None and not reservations.is_free(start, start_step):
        return _Found(None, 0)
    bounds_by_step: dict[int, Bounds] = {}
    tabled = use_goal_table(world, start_step)
    tables_by_step: dict[int, object] = {}
    # Tables per epoch suffix for the first TABLE_EPOCHS epoch starts after the start step, then the one of
    # the cap step until the last change, then the final one: a nondecreasing choice in t, so consistent.
    later = [e.from_step for e in world.wind.epochs if e.from_step > start_step]
    cap_step = later[TABLE_EPOCHS - 1] if len(later) >= TABLE_EPOCHS else last_change
    vias_by_step: dict[int, object] = {}
    inf = math.inf
    phase = world.phase
    pairs = tables.pairs
    closed: dict[tuple[int, int], list[tuple[float, int]]] = {}
    best: dict[tuple[int, float, int], tuple[float, float, int]] = {}
    start_node = (_index(world, start), start_fuel, start_step, 0.0, 0.0, None, None)
    heap: list[tuple[float, float, int, int, tuple[object, ...]]] = [(0.0, 0.0, 0, 0, start_node)]
    counter = 1
    expansions = 0
    timed = limit_step is not None
    exact = tables.dyadic and all(_dyadic(v) for v in (start_fuel, refuel, capacity))
    # Fuel-aware bound (planner.heuristic.via_array): its "must refuel" test needs exact fuel arithmetic.
    fuel_aware = tabled and by_fuel and exact and math.isfinite(start_fuel) and bool(world.stations)
    while heap:
        entry = heappop(heap)
        node = entry[4]
        idx, fuel, step, g1, g2 = node[0], node[1], node[2], node[3], node[4]
        key = (idx, step if step < fold else fold)
        labels = closed.get(key)
        if labels is None:
            closed[key] = [(fuel, step, g1, g2)]  # type: ignore[list-item]
        else:
            # The cost test matters only with the fuel-aware bound (it makes h depend on fuel, so a state
            # popped first may carry a larger g); with a fuel-independent h it always holds.
            if any(lf >= fuel and (ls <= step or not timed) and (lg1 < g1 or (lg1 == g1 and lg2 <= g2))
                   for lf, ls, lg1, lg2 in labels):  # type: ignore[operator]
                continue
            labels.append((fuel, step, g1, g2))  # type: ignore[arg-type]
        expansions += 1
        if idx == goal_idx:
            return _Found(node, expansions)
        if expansions == CHECK_REACH_AFTER and not reachable(world, start, start_step, query.goal):
            return _Found(None, expansions, unreachable=True)
        if timed and step >= limit_step:  # type: ignore[operator]
            continue
        t = step if step < last_change else last_change  # type: ignore[operator]
        pkey = (phase(t), phase(t + 1))
        pair = pairs.get(pkey)
        if pair is None:
            pair = _pair(world, tables, t)
        row = pair.rows[idx]  # type: ignore[index]
        if row is None:
            row = _row(tables, pair, idx)  # type: ignore[arg-type]
        nstep = step + 1  # type: ignore[operator]
        bounds = bounds_by_step.get(nstep if nstep < last_change else last_change)
        if bounds is None:
            bounds = world_bounds(world, nstep)
            bounds_by_step[nstep if nstep < last_change else last_change] = bounds
        nfold = nstep if nstep < fold else fold
        table = None
        if tabled:  # h(c, t) = goal table of G(t): nondecreasing in t, hence consistent (planner.heuristic)
            tkey = nstep if nstep < cap_step else (cap_step if nstep < last_change else last_change)
            table = tables_by_step.get(tkey)  # type: ignore[assignment]
            if table is None and tkey not in tables_by_step:
                table = _goal_array(world, query.goal, query.objective, tkey)
                tables_by_step[tkey] = table
            via = vias_by_step.get(tkey) if fuel_aware else None
        depth = nstep - start_step
        origin = cells[idx]
        wzc, wc, wxy, wz = bounds.zcheb, bounds.cheb, bounds.cheb_xy, bounds.z
        plain = wc <= wzc and wxy <= wzc and wz <= 2 * wzc  # then |dz| + cheb >= each other norm
        inv_reach = 1.0 / bounds.step_reach
        for lidx, landing, cost, station, column in row:
            if table is not None:
                ht = table[lidx]
                if ht == inf:  # no relaxed path to the goal, so no real one
                    continue
            if reservations is not None and not reservations.move_allowed(step, origin, landing):  # type: ignore[arg-type]
                continue
            # Same arithmetic as planner.cost.fuel_after (inlined: this loop is the hot path). Dyadic
            # values (multiples of 1/256) are exact in binary, so rounding them changes nothing.
            nfuel = fuel - cost if exact else round(fuel - cost, FUEL_DIGITS)  # type: ignore[operator]
            if nfuel < 0:
                continue
            if station:
                nfuel = min(nfuel + refuel if exact else round(nfuel + refuel, FUEL_DIGITS), capacity)
            if by_fuel:
                n1 = g1 + cost if exact else round(g1 + cost, FUEL_DIGITS)  # type: ignore[operator]
                n2 = g2 + 1.0  # type: ignore[operator]
            else:
                n1 = g1 + 1.0  # type: ignore[operator]
                n2 = g2 + cost if exact else round(g2 + cost, FUEL_DIGITS)  # type: ignore[operator]
            if fuel_aware and table is not None and nfuel < ht:  # too little fuel to reach the goal without refuelling first
                if via is None:
                    via = via_array(world, query.goal, tkey)
                    vias_by_step[tkey] = via
                hv = via[lidx]  # type: ignore[index]
                if hv == inf:
                    continue
                if hv > ht:
                    ht = hv
            bkey = (lidx, nfuel, nfold)
            old = best.get(bkey)
            if old is not None and (old[0] < n1 or (old[0] == n1 and old[1] <= n2)) and (
                    old[2] <= nstep or not timed):
                continue
            best[bkey] = (n1, n2, nstep)
            # Inlined Bounds.fuel_to_go / steps_to_go (see planner.heuristic for the proof).
            adx = landing[0] - gx
            if adx < 0:
                adx = -adx
            ady = landing[1] - gy
            if ady < 0:
                ady = -ady
            adz = landing[2] - gz
            if adz < 0:
                adz = -adz
            hxy = adx if adx > ady else ady
            c3 = hxy if hxy > adz else adz
            hf = wzc * (adz + c3)
            if not plain:
                hf = max(hf, wc * c3, wxy * hxy, wz * adz)
            hs = c3 * inv_reach
            if table is not None:  # max of consistent bounds is consistent (planner.heuristic)
                if by_fuel:
                    if ht > hf:
                        hf = ht
                elif ht > hs:
                    hs = ht
            if by_fuel:
                f1 = n1 + hf
                f2 = n2 + hs
            else:
                f1 = n1 + hs
                f2 = n2 + hf
            # Ties on f go to the deeper node: on integer costs that cuts expansions many-fold.
            heappush(heap, (f1, f2, -depth, counter, (lidx, nfuel, nstep, n1, n2, node, column)))
            counter += 1
    return _Found(None, expansions)


def _route(world: World, node: tuple[object, ...]) -> Route:
    """The route ending at ``node``. Wind and burn come from the same physics (planner.cost.burn and the
    wind field in force), without re-running outcome() per step (that was a quarter of a calm query)."""
    tables = _tables(world)
    cells = tables.cells
    steps: list[RouteStep] = []
    current: tuple[object, ...] | None = node
    while current is not None:
        idx, fuel, step, _, _, parent, column = current
        cell = cells[idx]  # type: ignore[index]
        if parent is None:
            steps.append(RouteStep(step, cell, fuel))  # type: ignore[arg-type]
        else:
            action = _ACTIONS[column]  # type: ignore[index]
            if action == WAIT:
                steps.append(RouteStep(step, cell, fuel, WAIT, (0, 0, 0), 0.0))  # type: ignore[arg-type]
            else:
                origin = cells[parent[0]]  # type: ignore[index]
                intended = Cell(origin[0] + action[0], origin[1] + action[1], origin[2] + action[2])  # type: ignore[index]
                wind = world.wind_at(intended, parent[2])  # type: ignore[arg-type]
                steps.append(RouteStep(step, cell, fuel, action, wind,  # type: ignore[arg-type]
                                       burn(action, wind, world.alpha_at(cell))))  # type: ignore[arg-type]
        current = parent  # type: ignore[assignment]
    return Route(tuple(reversed(steps)))


def _check(world: World, query: RouteQuery) -> None:
    if not world.in_bounds(query.start):
        raise ValueError(f"start {tuple(query.start)} is outside the grid {world.size}")
    if not world.in_bounds(query.goal):
        raise ValueError(f"goal {tuple(query.goal)} is outside the grid {world.size}")
    if query.objective not in ("fuel", "steps"):
        raise ValueError(f"objective must be 'fuel' or 'steps', not {query.objective!r}")
    if query.horizon < 0:
        raise ValueError(f"horizon must be >= 0, not {query.horizon}")
    if query.fuel is not None and not query.fuel >= 0:
        raise ValueError(f"start fuel must be >= 0, not {query.fuel}")


def plan_route(world: World, query: RouteQuery, reservations: Reservations | None = None) -> RouteResult:
    """The optimal route for one drone, or why there is none.

    The route starts at ``query.start`` at ``query.start_step`` (the start cell is occupied then) with
    ``query.fuel`` (None: a full tank) and ends at the first step it lands in ``query.goal``, at the latest at
    ``start_step + horizon``. Objective "fuel" minimises total burn, ties by fewer steps; "steps" minimises
    steps, ties by less burn.

    When the search fails, the reason is found by re-searching relaxed problems (only then, so feasible
    queries pay nothing): without the reservations (success: "blocked-by-traffic"); with unlimited fuel and no
    horizon (failure: "unreachable"); with fuel but no horizon (success: "beyond-horizon", failure:
    "not-enough-fuel"). Every search terminates: steps fold once nothing changes and fuel levels are finite.

    Args:
        world: the world as the planner knows it (its wind schedule is used as given).
        query: start, goal, start step, start fuel, horizon and objective.
        reservations: cells and swaps held by other drones and traffic; None or empty for none.

    Returns:
        A RouteResult with the route, or with ``infeasible`` set; ``expansions`` counts all searches run.

    Raises:
        ValueError: start or goal outside the grid, an unknown objective, negative horizon or fuel.
    """
    _check(world, query)
    if reservations is not None and not (reservations.cells or reservations.swaps or reservations.forever):
        reservations = None
    # The search allocates many small tuples that are never cyclic garbage; the collector's generation scans
    # over them took up to half of a windy query (measured in planner.bench), so it pauses while we search.
    collecting = gc.isenabled()
    if collecting:
        gc.disable()
    try:
        return _plan(world, query, reservations)
    finally:
        if collecting:
            gc.enable()


def _plan(world: World, query: RouteQuery, reservations: Reservations | None) -> RouteResult:
    """plan_route after the input checks (see there)."""
    capacity = world.fuel.capacity
    start_fuel = capacity if query.fuel is None else round(float(query.fuel), FUEL_DIGITS)
    limit = query.start_step + query.horizon
    found = _search(world, query, reservations, start_fuel, capacity, limit)
    total = found.expansions
    if found.node is not None:
        return RouteResult(_route(world, found.node), None, total)
    if found.unreachable:
        return RouteResult(None, Infeasible("unreachable", f"no path from {tuple(query.start)} to "
                                            f"{tuple(query.goal)} even ignoring fuel and time"), total)
    if reservations is not None:
        free = _search(world, query, None, start_fuel, capacity, limit)
        total += free.expansions
        if free.node is not None:
            return RouteResult(None, Infeasible("blocked-by-traffic",
                                                "a route exists without the other drones' reservations"), total)
    relaxed = _search(world, query, None, math.inf, math.inf, None)
    total += relaxed.expansions
    if relaxed.node is None or relaxed.unreachable:
        return RouteResult(None, Infeasible("unreachable", f"no path from {tuple(query.start)} to "
                                            f"{tuple(query.goal)} even ignoring fuel and time"), total)
    untimed = _search(world, query, None, start_fuel, capacity, None)
    total += untimed.expansions
    if untimed.node is not None:
        arrival = untimed.node[2]
        return RouteResult(None, Infeasible("beyond-horizon", f"the cheapest fuel-feasible route arrives "
                                            f"at step {arrival}, after the horizon step {limit}"), total)
    return RouteResult(None, Infeasible("not-enough-fuel", "every path runs the tank dry, even with refuelling"),
                       total)
