"""Single-drone A* over (cell, fuel, step): wind epochs, closures, refuelling, reservations, a horizon."""

from __future__ import annotations

import gc
import math
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any
from weakref import WeakKeyDictionary

import numpy as np

import planner.search.cost_to_go as ctg
import planner.search.kernel as kernel
import planner.search.primitives as prim
from planner.search.goal_table import goal_state, via_state
from planner.search.heuristic import has_relaxed_graph, use_goal_table, world_bounds
from planner.search.jit_cache import ensure_fresh
from planner.search.kernel_world import kernel_world, resolve_pair
from planner.search.reservations import Reservations
from planner.search.tables import action_row, phase_pair, reachable, warm, world_tables
from planner.world.cost import BATCH_ACTIONS, FUEL_DIGITS, burn
from planner.world.grid import World
from planner.world.route import Infeasible, Route, RouteQuery, RouteResult, RouteStep
from planner.world.types import WAIT, Action, Cell, Wind

__all__ = ["CHECK_REACH_AFTER", "SEARCH_BUDGET", "TABLE_EPOCHS", "USE_COST_TO_GO", "clear_search_caches", "lazy_tables",
           "load_kernels",
           "plan_route", "prepare_heuristic", "reachable", "search_budget", "warm"]
# _pair, _row and _tables are re-exported for tests/planner/test_replan_speed.py, which inspects the cache.
_REEXPORTED = (phase_pair, action_row)

_ACTIONS: tuple[Action, ...] = BATCH_ACTIONS
_WAIT_COL = _ACTIONS.index(WAIT)

TABLE_EPOCHS = 2
"""Goal tables follow the wind epochs for this many epoch starts after the start step, then jump to the final
one (each later table is tighter but costs a Dijkstra: on the bench every epoch halves the worst query's
expansions, on fleet100 1 is fastest in total; 2 is the compromise, see docs/search.md)."""

USE_COST_TO_GO = True
"""True: windy grids of TABLE_MIN_CELLS or more use the time-dependent cost-to-go (planner.search.cost_to_go) instead of
the relaxed goal tables and the station bound, where the fuel arithmetic is exact: the whole-grid tables of a
fleet plan on grids up to cost_to_go.PREPARE_MAX_CELLS cells, the focused table of the query elsewhere
(planner.search.focused). False: the relaxed goal tables everywhere (the benchmarks' peer, docs/search.md)."""

CHECK_REACH_AFTER = 20_000
"""Expansions after which a failing-looking search first checks reachability (so "unreachable" is fast)."""


def _dyadic(value: float) -> bool:
    """Infinite, or a multiple of 1/256 small enough that sums of such values stay exact."""
    return math.isinf(value) or (value * 256 == round(value * 256) and abs(value) < 1e9)


def _skip_through(world: World, start_step: int, later: list[int], last_change: int) -> int:
    """The last epoch index whose steps search without a goal table (-2: none), after a wind change.

    Only inside ``lazy_tables()`` (the fleet replanner). A wind change leaves the relaxed graphs of the
    unchanged later epoch suffixes cached but not those of the suffixes that contain the changed epoch;
    building those (and their goal tables) costs hundreds of ms, while a replan should take a few. So when
    the final suffix's graph is cached, the steps up to the last epoch with an uncached graph use the
    closed-form bounds alone and the later steps their tables.
    Still consistent: h_t = max(closed-form_t, table_t or 0) stays nondecreasing in t, since a table of G(t)
    is never below the closed-form bound of t (each relaxed edge costs at least the bound's weighted norm
    of its displacement) and both grow with t (see planner.search.heuristic).
    """
    if not _LAZY_TABLES.get() or not has_relaxed_graph(world, last_change):
        return -2  # a first query: build everything (the initial plan's drones share it)
    missing = [s for s in (start_step + 1, *later) if s <= last_change and not has_relaxed_graph(world, s)]
    return world.wind.epoch_index(max(missing)) if missing else -2


SEARCH_BUDGET = 150_000
"""Expansions one search may take (a few seconds); past it plan_route answers "search-budget" rather than
spend minutes proving a verdict (a fleet parks such a drone)."""

_BUDGET: ContextVar[int | None] = ContextVar("search_budget", default=None)


@contextmanager
def search_budget(expansions: int) -> Iterator[None]:
    """Searches run inside this block stop after ``expansions`` expansions instead of SEARCH_BUDGET.

    The fleet replanner uses a smaller budget: a drone in flight must get an answer in time.
    """
    token = _BUDGET.set(expansions)
    try:
        yield
    finally:
        _BUDGET.reset(token)


_LAZY_TABLES: ContextVar[bool] = ContextVar("lazy_tables", default=False)


@contextmanager
def lazy_tables() -> Iterator[None]:
    """Searches inside skip goal tables whose relaxed graph is not cached yet when later ones are (see
    ``_skip_through``): for replans after a wind change, where building them costs more than the search.

    Not the default: an initial plan builds each graph once for all its drones, so it pays to build them.
    """
    token = _LAZY_TABLES.set(True)
    try:
        yield
    finally:
        _LAZY_TABLES.reset(token)


def _budget() -> int:
    found = _BUDGET.get()
    return SEARCH_BUDGET if found is None else found


@dataclass
class _Found:
    node: int | None
    """The goal node's id in ``state`` (None: no route)."""
    expansions: int
    unreachable: bool = False
    exhausted: bool = False
    """Stopped at SEARCH_BUDGET expansions: nothing is proven."""
    state: kernel.Scratch | None = None
    """With a node: the tables holding it (give them back with ``_release`` once the route is read)."""


_SCRATCH: list[kernel.Scratch] = []
"""Search tables not in use: a search takes one (or makes one) and gives it back when done with it."""


def _give_back(state: kernel.Scratch) -> None:
    """Keep ``state`` for the next search (trimmed if it grew too large to keep)."""
    state.trim()
    _SCRATCH.append(state)


def _release(found: _Found) -> None:
    """Give ``found``'s tables back once its route is read (a search that did not find one gives them back
    itself)."""
    state, found.state = found.state, None
    if state is not None:
        _give_back(state)


_NO_SET = np.full(16, -1, dtype=np.int64)
_NO_FOREVER = np.zeros(1, dtype=np.int64)
_NO_HSTAR = np.zeros((0, 1))
_NO_STATION_BURN = np.zeros(1)
_PLACEHOLDERS: list[Any] = []
"""A one-cell goal state and an empty graph: slot 0 of the per-query lists (made on first use: numba)."""


def _placeholders() -> tuple[Any, np.ndarray, np.ndarray, np.ndarray]:
    if not _PLACEHOLDERS:
        from planner.search.goal_search import new_state

        _PLACEHOLDERS.extend((new_state(1, 0), np.zeros(2, dtype=np.int32), np.zeros(0, dtype=np.int32),
                              np.zeros(0)))
    return tuple(_PLACEHOLDERS)  # type: ignore[return-value,unused-ignore]


def _goal_lists() -> tuple[Any, Any]:
    """Fresh typed lists for one query's goal states (with their graphs) and station states (placeholders at slot
    0)."""
    placeholder = _placeholders()
    return prim.new_goal_list(*placeholder), prim.new_state_list(placeholder[0])


_SHARED: list[tuple[Any, Any]] = []


def _shared_lists() -> tuple[Any, Any]:
    if not _SHARED:
        _SHARED.append(_goal_lists())
    return _SHARED[0]


_UNTABLED: WeakKeyDictionary[World, dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]] = (
    WeakKeyDictionary())
"""Per world and base step: an untabled query's bounds, ready, tslot and vslot (see _Steps)."""


class _Steps:
    """Per-query, per step index c (transitions into step base + c, clamped at the last change): the bounds,
    the goal table and the station table, resolved lazily when the kernel first asks (NEED_STEP/NEED_VIA).

    The tables are paused reverse Dijkstras (planner.search.goal_table), which the kernel advances as it asks for
    cells: they give the full tables' values, at the cost of the cells reached only."""

    def __init__(self, world: World, query: RouteQuery, tabled: bool) -> None:
        start_step, last_change = query.start_step, world.last_change_step
        self.world, self.goal, self.objective, self.tabled = world, query.goal, query.objective, tabled
        self.base = min(start_step + 1, last_change)
        if not tabled:
            # Nothing is resolved later (the kernel only reads these): one set per world and base serves every
            # untabled query from that step (a calm query's set-up is a tenth of its time).
            per_world = _UNTABLED.get(world)
            if per_world is None:
                per_world = _UNTABLED[world] = {}
            found = per_world.get(self.base)
            if found is not None:
                self.bounds, self.ready, self.tslot, self.vslot = found
                self.goals, self.vias = _shared_lists()
                self._states: dict[int, Any] = {}
                return
        count = last_change - self.base + 1
        self.bounds = np.zeros((count, 5))
        self.ready = np.zeros(count, dtype=np.uint8)
        self.tslot = np.full(count, -1, dtype=np.int64)
        self.vslot = np.full(count, -1, dtype=np.int64)
        # Lists of goal states: fresh per tabled query (it appends to them); one shared pair of placeholder
        # lists for the others, which never append (building typed lists costs ~20 us, a calm query ~100).
        self.goals, self.vias = _goal_lists() if tabled else _shared_lists()
        self._states = {}
        self._table_done = np.zeros(count, dtype=bool) | (not tabled)
        wind = world.wind
        steps = range(self.base, last_change + 1)
        # The bounds are cached per world and epoch (cheap): all of them now, so that the kernel does not
        # pause for them; the goal states, which cost a relaxed graph on a cold cache, on demand.
        epochs = [wind.epoch_index(s) for s in steps]
        for epoch in sorted(set(epochs)):
            b = world_bounds(world, steps[epochs.index(epoch)])
            self.bounds[np.asarray(epochs) == epoch] = (b.zcheb, b.cheb, b.cheb_xy, b.z, 1.0 / b.step_reach)
        self.ready[self._table_done] = 1
        if not tabled:
            _UNTABLED[world][self.base] = (self.bounds, self.ready, self.tslot, self.vslot)
        if tabled:
            # Tables per epoch suffix for the first TABLE_EPOCHS epoch starts after the start step, then the
            # one of the cap step until the last change, then the final one: nondecreasing in t, so consistent.
            later = [e.from_step for e in wind.epochs if e.from_step > start_step]
            cap = later[TABLE_EPOCHS - 1] if len(later) >= TABLE_EPOCHS else last_change
            self.skip_through = _skip_through(world, start_step, later, last_change)
            self.tkeys = [s if s < cap else (cap if s < last_change else last_change) for s in steps]
            self._table_epoch = np.asarray([wind.epoch_index(k) for k in self.tkeys], dtype=np.int64)

    def resolve(self, c: int) -> None:
        """The goal table of step index ``c`` (and of every index sharing its epoch)."""
        if not self._table_done[c]:
            tkey = self.tkeys[c]
            epoch = self._table_epoch[c]
            found = goal_state(self.world, self.goal, self.objective, tkey) if epoch > self.skip_through else None
            same = self._table_epoch == epoch
            if found is not None:
                state, (indptr, indices, data) = found
                slot = prim.append_goal(self.goals, state, indptr, indices, data)
                self._states[slot] = state
                self.tslot[same] = slot
            self._table_done |= same
        self.ready[self._table_done] = 1

    def resolve_via(self, c: int) -> None:
        """The station table (planner.search.heuristic.via_array) of step index ``c`` and its epoch."""
        via = via_state(self.world, self.goal, self.tkeys[c], self._states[int(self.tslot[c])])
        self.vslot[self._table_epoch == self._table_epoch[c]] = prim.append_state(self.vias, via)


_LOADED: list[bool] = []


def load_kernels() -> None:
    """Load (or on a new machine compile) every compiled function of the search once per process.

    numba compiles on first call, 30-120 s on a new machine, and then loads its cache in about a second;
    plan_fleet calls this before it starts its clocks, so that no report counts that as planning time.
    """
    if _LOADED:
        return
    ensure_fresh()
    import planner.search.heuristic as heuristic
    from planner.world.grid import FuelParams, empty_world
    from planner.world.types import Cell
    from planner.world.wind import WindEpoch, WindSchedule, uniform_field

    size = (4, 4, 2)
    world = empty_world(size, wind=WindSchedule(size, (WindEpoch(0, uniform_field(size, (1, 0, 0))),
                                                       WindEpoch(2, uniform_field(size, (0, 1, 0))))),
                        stations=frozenset({Cell(2, 0, 0)}), fuel=FuelParams(4.0, 2.0))
    start, goal = Cell(0, 0, 0), Cell(3, 3, 1)
    global USE_COST_TO_GO
    saved = heuristic.TABLE_MIN_CELLS, USE_COST_TO_GO
    try:
        heuristic.TABLE_MIN_CELLS = 0  # the tabled paths too, on a world far too small for them otherwise
        ctg.prepare(world, [(start, 0, goal, "fuel")])
        for on in (True, False):
            USE_COST_TO_GO = on
            for held in (None, _one_held(start)):
                for objective in ("fuel", "steps"):
                    plan_route(world, RouteQuery(start, goal, horizon=20, objective=objective), held)
    finally:
        heuristic.TABLE_MIN_CELLS, USE_COST_TO_GO = saved
        ctg.clear()
        heuristic.clear_goal_tables()
    # The tables' growth (compiled code too), which so small a search never needs: on the tables of its last search.
    grown = _SCRATCH[-1]
    for which in (kernel.ROOM_POOL, kernel.ROOM_LABELS, kernel.ROOM_CLOSED, kernel.ROOM_BEST):
        grown.grow(which)
    grown.trim()
    _LOADED.append(True)


def _one_held(start: Cell) -> Reservations:
    held = Reservations()
    held.hold(start, 5)
    return held


def clear_search_caches() -> None:
    """Forget every table the searches built (outcome arrays, relaxed graphs, goal and station tables,
    cost-to-go tables): benchmarks that plan the same world twice, each from cold caches."""
    import planner.search.heuristic as heuristic
    import planner.search.tables as tables
    from planner.search.goal_table import clear_goal_caches

    ctg.clear()
    clear_goal_caches()
    heuristic.clear_relaxed_graphs()
    tables.clear_static_parts()
    _UNTABLED.clear()


def prepare_heuristic(world: World, queries: list[RouteQuery]) -> None:
    """Build the cost-to-go tables of many queries at once (planner.search.cost_to_go.prepare): a fleet plan's drones.

    Only the queries that plan_route would use such a table for; the others build nothing. Optional: a search
    builds its own table on first use, for its box only.
    """
    wanted = [(q.start, q.start_step, q.goal, q.objective) for q in queries
              if USE_COST_TO_GO and use_goal_table(world, q.start_step) and world_tables(world).dyadic]
    if wanted:
        ctg.prepare(world, wanted)  # type: ignore[arg-type]


def _search(world: World, query: RouteQuery, reservations: Reservations | None, start_fuel: float,
            capacity: float, limit_step: int | None) -> _Found:
    """The one A* (planner.search.kernel.run), fed from here; returns the goal node id or None.

    Lexicographic cost (g1, g2): (burn, steps) for objective "fuel", (steps, burn) for "steps". States at the
    same (cell, folded step) are pruned by dominance: an expanded state with at least as much fuel and no
    later step (its g is no larger, since it was popped first under a consistent heuristic) dominates.
    After ``fold`` nothing in the world or the reservations changes, so steps fold there.
    """
    start, start_step = query.start, query.start_step
    if reservations is not None and not reservations.is_free(start, start_step):
        return _Found(None, 0)
    tables = world_tables(world)
    kw = kernel_world(world, tables)
    last_change = world.last_change_step
    flat = reservations.flat(world.size) if reservations is not None else None
    fold = max(last_change, flat.last_step) if flat is not None else last_change
    tabled = use_goal_table(world, start_step)
    refuel = world.fuel.refuel
    exact = tables.dyadic and _dyadic(start_fuel) and _dyadic(refuel) and _dyadic(capacity)
    # The cost-to-go sums burns in another order than the search's g: only with exact arithmetic (or unit
    # costs) are the two sides of f = g + h exact, so that a tight h cannot tip a tie the wrong way.
    hstar = None
    if tabled and USE_COST_TO_GO and (exact or query.objective == "steps"):
        # A replan (lazy_tables) uses a table it finds (after a closure: the plan's), else the relaxed goal
        # tables when their graphs are cached (a wind replan: 10 ms against 30-60 ms for a new box table),
        # else a box table (building the relaxed graphs cold costs 0.5 s).
        hstar = ctg.lookup(world, start_step, query.goal, query.objective) if _LAZY_TABLES.get() else None
        if hstar is None and not (_LAZY_TABLES.get() and has_relaxed_graph(world, world.last_change_step)):
            hstar = (ctg.focused(world, start, start_step, query.goal, query.objective, start_fuel,
                                 not _LAZY_TABLES.get()) if ctg.FOCUSED
                     else ctg.cost_to_go(world, start, start_step, query.goal, query.objective))
        tabled = hstar is None
    steps = _Steps(world, query, tabled)
    # Fuel-aware bound (planner.search.heuristic.via_array): its "must refuel" test needs exact fuel arithmetic.
    fuel_aware = tabled and query.objective == "fuel" and exact and math.isfinite(start_fuel) and bool(
        world.stations)
    keys = (fold + 1) * len(tables.cells)
    dense = keys <= kernel.DENSE_KEYS
    hbox, hoff = (hstar[0].box, hstar[1]) if hstar is not None else ((0, 0, 0, 0, 0, 0), 0)
    gx, gy, gz = query.goal
    _, ny, nz = world.size
    # The kernel's integer parameters, in the order of kernel.P_GOAL ... P_KZ.
    ip = np.array([(gx * ny + gy) * nz + gz, gx, gy, gz, start_step, last_change, fold,
                   0 if limit_step is None else limit_step, limit_step is not None, query.objective == "fuel",
                   exact, fuel_aware, _budget(), CHECK_REACH_AFTER, steps.base, flat is not None, len(tables.cells),
                   query.objective == "steps", hstar is not None, *hbox, hoff,
                   (start[0] * ny + start[1]) * nz + start[2], ny, nz, dense, *kw.divisors], dtype=np.int64)
    fuels = float(refuel), float(capacity), float(start_fuel)  # one compiled signature: always float64
    held, swaps, forever = (flat.held, flat.swaps, flat.forever) if flat is not None else (
        _NO_SET, _NO_SET, _NO_FOREVER)
    hvalues, station_burn = (_NO_HSTAR, _NO_STATION_BURN) if hstar is None else (hstar[0].values,
                                                                                ctg.station_burn(world))
    state = _SCRATCH.pop() if _SCRATCH else kernel.Scratch()
    state.ints[0] = 0  # a new search
    if dense:
        state.fit_keys(keys)
    station = tables.static.station_flags
    while True:
        if tabled:
            status, arg = kernel.run(state.ints, ip, *fuels, state.pool, state.heap, state.closed, state.labels,
                                     state.best, kw.pairs, kw.pair_slot, station, steps.bounds, steps.ready,
                                     steps.tslot, steps.goals, steps.vslot, steps.vias, forever, held, swaps, hvalues,
                                     station_burn)
        else:
            status, arg = kernel.run_untabled(state.ints, ip, *fuels, state.pool, state.heap, state.closed,
                                              state.labels, state.best, kw.pairs, kw.pair_slot, station,
                                              steps.bounds, steps.ready, steps.tslot, steps.vslot, forever, held,
                                              swaps, hvalues, station_burn)
        if status == kernel.NEED_ROOM:
            state.grow(arg)
            continue
        if status == kernel.FOUND:
            return _Found(arg, state.expansions, state=state)
        if status == kernel.NEED_PAIR:
            resolve_pair(world, tables, kw, arg)
        elif status == kernel.NEED_STEP:
            steps.resolve(arg)
        elif status == kernel.NEED_VIA:
            steps.resolve_via(arg)
        elif status == kernel.NEED_REACH:
            if not reachable(world, start, start_step, query.goal):
                _give_back(state)
                return _Found(None, state.expansions, unreachable=True)
        else:
            _give_back(state)
            return _Found(None, state.expansions, exhausted=status == kernel.EXHAUSTED)


def _route(world: World, state: kernel.Scratch, node: int) -> Route:
    """The route ending at ``node`` of ``state``'s pool. Wind and burn come from the same physics
    (planner.world.cost.burn and the wind field in force), without re-running outcome() per step."""
    cells = world_tables(world).cells
    chain, fuel_array = kernel.route_nodes(state.pool, node)
    rows, fuels = chain.tolist(), fuel_array.tolist()
    alphas = world.alpha.reshape(-1)[chain[:, 0]].tolist()  # type: ignore[union-attr]  # = world.alpha_at(cell)
    wind = world.wind
    windy, calm = bool(wind.epochs), (0, 0, 0)
    # Burns per (action column, wind, alpha): most steps of a route repeat one, so each is computed once.
    burns: dict[tuple[int, Wind, float], float] = {}
    origin, from_step = rows[0][0], rows[0][1]
    out: list[RouteStep] = [RouteStep(from_step, cells[origin], fuels[0])]
    for i in range(1, len(rows)):
        idx, step, col = rows[i]
        if col == _WAIT_COL:
            out.append(RouteStep(step, cells[idx], fuels[i], WAIT, calm, 0.0))
        else:
            action = _ACTIONS[col]
            blowing = calm
            if windy:
                x, y, z = cells[origin]
                blowing = wind.at((x + action[0], y + action[1], z + action[2]), from_step)  # type: ignore[arg-type]
            key = (col, blowing, alphas[i])
            burned = burns.get(key)
            if burned is None:
                burned = burns[key] = burn(action, blowing, alphas[i])
            out.append(RouteStep(step, cells[idx], fuels[i], action, blowing, burned))
        origin, from_step = idx, step
    return Route(tuple(out))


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
    # The collector's generation scans cost a few % of a calm query (numba boxing and the route's objects
    # allocate, none of it cyclic), so it pauses while we search.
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
        route = _route(world, found.state, found.node)  # type: ignore[arg-type]
        _release(found)
        return RouteResult(route, None, total)
    if found.unreachable:
        return RouteResult(None, Infeasible("unreachable", f"no path from {tuple(query.start)} to "
                                            f"{tuple(query.goal)} even ignoring fuel and time"), total)
    if found.exhausted:
        return _over_budget("the search", total)
    if reservations is not None:
        free = _search(world, query, None, start_fuel, capacity, limit)
        total += free.expansions
        if free.node is not None:
            _release(free)
            return RouteResult(None, Infeasible("blocked-by-traffic",
                                                "a route exists without the other drones' reservations"), total)
        if free.exhausted:
            return _over_budget("the search without reservations", total)
    relaxed = _search(world, query, None, math.inf, math.inf, None)
    total += relaxed.expansions
    if relaxed.exhausted:
        return _over_budget("the reachability proof (no fuel limit, no horizon)", total)
    _release(relaxed)
    if relaxed.node is None or relaxed.unreachable:
        return RouteResult(None, Infeasible("unreachable", f"no path from {tuple(query.start)} to "
                                            f"{tuple(query.goal)} even ignoring fuel and time"), total)
    untimed = _search(world, query, None, start_fuel, capacity, None)
    total += untimed.expansions
    if untimed.exhausted:
        return _over_budget("the fuel proof (no horizon)", total)
    if untimed.node is not None:
        arrival = int(untimed.state.pool[untimed.node, 1])  # type: ignore[union-attr]
        _release(untimed)
        return RouteResult(None, Infeasible("beyond-horizon", f"the cheapest fuel-feasible route arrives "
                                            f"at step {arrival}, after the horizon step {limit}"), total)
    return RouteResult(None, Infeasible("not-enough-fuel", "every path runs the tank dry, even with refuelling"),
                       total)


def _over_budget(which: str, total: int) -> RouteResult:
    """The "search-budget" answer: no route found and no verdict proven within SEARCH_BUDGET expansions."""
    return RouteResult(None, Infeasible("search-budget", f"{which} stopped after {_budget()} expansions "
                                        f"without a route or a proof that there is none"), total)
