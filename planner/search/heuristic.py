"""Admissible, consistent cost-to-go bounds for the search, derived from the step types a world allows.

Why not the paper's Euclidean distance: with a tailwind one step moves a drone two cells for 0.5 fuel, so the
Euclidean distance overestimates the fuel to go and A* loses optimality. Instead the bounds here are *norms*
of the remaining displacement, each scaled so that no single step the world can produce (from the step
being expanded on) decreases the norm by more than that step costs.

Proof of consistency. Let T_t be the set of step types (displacement d, lower bound c of its cost) that the
world can produce at any step >= t (all 26 moves against every wind vector present in the epoch in force at
t or any later epoch, every clipped variant of the displacement, with the minimum turbulence factor of the
grid; plus the wait, d = 0, cost 0). For a seminorm N let k = min over types with N(d) > 0 of c / N(d).
Then h_t(D) = k * N(D) satisfies, for any real step from s (step t) to s' (step t+1) of displacement d and
cost C >= c:  h_t(D) <= k N(d) + k N(D - d) <= C + h_t(D - d) <= C + h_{t+1}(D - d), the first by the
triangle inequality, the second by the choice of k, the third because T_{t+1} is a subset of T_t (the
minimum only grows). h = 0 at the goal, so it is consistent and therefore admissible. A maximum of
consistent heuristics is consistent, so we take the maximum over several norms:

* ``|dz| + cheb(D)``: in calm air with alpha_min = 1 this is *exact* free-space fuel to go
  (2|dz| + max(0, max(|dx|, |dy|) - |dz|)): every vertical unit needs a 2-fuel vertical move, which can
  carry one horizontal unit along.
* ``cheb(D)``, ``max(|dx|, |dy|)`` and ``|dz|``: better when the wind makes some directions cheap.

The step bound is ``cheb(D) / m`` where m (1 or 2) is the largest Chebyshev displacement of a type in T_t;
each step costs exactly 1, so the same argument applies.

Lexicographic objectives (fuel then steps, or steps then fuel) use one bound per component: if each
component is consistent, the pair is consistent under lexicographic order.
"""

from __future__ import annotations

import hashlib
import math
import weakref
from array import array
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from itertools import product
from typing import Any
from weakref import WeakKeyDictionary

import numpy as np

from planner.world.cost import batch_outcomes_by_action, burn, geometry
from planner.world.grid import World
from planner.world.types import MOVES, Cell, Wind


@dataclass(frozen=True, slots=True)
class Bounds:
    """Norm weights valid from some step on (see the module docstring)."""

    zcheb: float
    """Weight of |dz| + cheb(D)."""
    cheb: float
    """Weight of cheb(D) (3D Chebyshev)."""
    cheb_xy: float
    """Weight of max(|dx|, |dy|)."""
    z: float
    """Weight of |dz|."""
    step_reach: int
    """Largest Chebyshev displacement of one step (1 in calm air, 2 with wind)."""

    def fuel_to_go(self, dx: int, dy: int, dz: int) -> float:
        """Lower bound of the fuel needed to cover displacement (dx, dy, dz); dx etc. may be signed."""
        adx, ady, adz = abs(dx), abs(dy), abs(dz)
        hxy = adx if adx > ady else ady
        c3 = hxy if hxy > adz else adz
        return max(self.zcheb * (adz + c3), self.cheb * c3, self.cheb_xy * hxy, self.z * adz)

    def steps_to_go(self, dx: int, dy: int, dz: int) -> float:
        """Lower bound of the number of steps needed to cover (dx, dy, dz)."""
        return max(abs(dx), abs(dy), abs(dz)) / self.step_reach


def _clipped_variants(wind: Wind) -> set[Wind]:
    """The wind itself and every vector with some of its components zeroed (clipping at the grid edge)."""
    options = [(0, w) if w != 0 else (0,) for w in wind]
    return {(a, b, c) for a, b, c in product(*options)}


def step_types(winds: set[Wind], alpha_min: float) -> list[tuple[tuple[int, int, int], float]]:
    """Every (displacement, cost lower bound) a move can have under the given winds.

    Args:
        winds: the wind vectors that may be in force.
        alpha_min: the smallest turbulence factor of any landing cell.

    Returns:
        Pairs (displacement, cost); the displacement includes clipped variants, the cost uses the true wind.
    """
    types: dict[tuple[int, int, int], float] = {}
    for wind in winds:
        variants = _clipped_variants(wind)
        for move in MOVES:
            cost = burn(move, wind, alpha_min)
            for shown in variants:
                disp = (move[0] + shown[0], move[1] + shown[1], move[2] + shown[2])
                if disp != (0, 0, 0) and cost < types.get(disp, float("inf")):
                    types[disp] = cost
    return list(types.items())


def bounds_for(types: list[tuple[tuple[int, int, int], float]]) -> Bounds:
    """The largest weights for which each norm stays below the cost of every step type."""
    norms: tuple[Callable[[tuple[int, int, int]], int], ...] = (
        lambda d: abs(d[2]) + max(abs(d[0]), abs(d[1]), abs(d[2])),
        lambda d: max(abs(d[0]), abs(d[1]), abs(d[2])),
        lambda d: max(abs(d[0]), abs(d[1])),
        lambda d: abs(d[2]),
    )
    weights = []
    for norm in norms:
        ratios = [cost / norm(disp) for disp, cost in types if norm(disp) > 0]
        # No step changes this norm: weight 0 is trivially safe (such a goal is unreachable anyway).
        weights.append(max(0.0, min(ratios)) if ratios else 0.0)
    reach = max((max(abs(c) for c in disp) for disp, _ in types), default=1)
    return Bounds(weights[0], weights[1], weights[2], weights[3], max(1, reach))


_CACHE: WeakKeyDictionary[World, dict[int, Bounds]] = WeakKeyDictionary()


def _winds_of(field: np.ndarray) -> set[Wind]:
    # A code per vector and a bincount: np.unique(axis=0) sorts rows and costs tens of ms on 30^3.
    flat = field.reshape(-1, 3).astype(np.int64) + 1
    present = np.flatnonzero(np.bincount(flat[:, 0] * 9 + flat[:, 1] * 3 + flat[:, 2], minlength=27))
    return {(int(code // 9) - 1, int(code // 3 % 3) - 1, int(code % 3) - 1) for code in present}


def world_bounds(world: World, step: int) -> Bounds:
    """Bounds valid for every transition taken at ``step`` or later in ``world`` (cached per world and epoch).

    Args:
        world: the world searched (its wind schedule and turbulence).
        step: the step being expanded from.

    Returns:
        The norm weights for the epoch in force at ``step`` and all later epochs.
    """
    per_world = _CACHE.get(world)
    if per_world is None:
        per_world = {}
        _CACHE[world] = per_world
    epoch = world.wind.epoch_index(step)
    found = per_world.get(epoch)
    if found is not None:
        return found
    # A replan's new World shares most fields with the old one: look the bounds up by content first.
    _, alpha_digest, fields = world_digests(world)
    content = (alpha_digest, epoch < 0, fields[max(epoch, 0):])
    found = _BOUNDS.get(content)
    if found is not None:
        per_world[epoch] = found
        return found
    winds: set[Wind] = set()
    if epoch < 0:
        winds.add((0, 0, 0))
    first = max(epoch, 0)
    for digest, e in zip(fields[first:], world.wind.epochs[first:], strict=True):
        # Per field content: a wind replan changes one epoch, so the other fields' vectors are known.
        known = _WINDS.get(digest)
        if known is None:
            known = _WINDS[digest] = frozenset(_winds_of(e.field))
            while len(_WINDS) > 1024:
                _WINDS.popitem(last=False)
        winds |= known
    if not winds:
        winds.add((0, 0, 0))
    alpha_min = max(0.0, float(np.min(world.alpha))) if world.alpha is not None else 1.0
    # Per set of vectors: a local gust seldom adds a vector, so the bounds are those of the old suffix
    # (step_types + bounds_for cost ~0.5 ms per epoch suffix, several per replan before this cache).
    types_key = (frozenset(winds), alpha_min)
    found = _TYPE_BOUNDS.get(types_key)
    if found is None:
        found = _TYPE_BOUNDS[types_key] = bounds_for(step_types(winds, alpha_min))
        while len(_TYPE_BOUNDS) > 256:
            _TYPE_BOUNDS.popitem(last=False)
    per_world[epoch] = found
    _BOUNDS[content] = found
    while len(_BOUNDS) > 256:
        _BOUNDS.popitem(last=False)
    return found


_BOUNDS: OrderedDict[tuple[object, ...], Bounds] = OrderedDict()
_WINDS: OrderedDict[bytes, frozenset[Wind]] = OrderedDict()
"""_winds_of per wind field digest."""
_TYPE_BOUNDS: OrderedDict[tuple[frozenset[Wind], float], Bounds] = OrderedDict()
"""bounds_for(step_types(winds, alpha_min)) per (winds, alpha_min): pure functions of them."""


# --- per-goal table: backward Dijkstra over a relaxed graph -----------------------------------------------
#
# Proof that goal_table(world, goal, objective, s0) is admissible and consistent for every transition the
# search takes at a step t >= s0. The relaxed graph G(s0) has the cells as nodes and an edge c -> c'' for every
# move u and every field W in E(s0) = {the epochs in force at some step >= s0} (plus the calm field when s0
# precedes the first epoch) whose outcome, computed by planner.world.cost.batch_outcomes with the open mask P
# (not a static obstacle; closures are ignored, see relaxed_key), lands in c''. Its cost is
# the minimum over those (u, W) of the true burn (1 + [dz != 0] + dw) * alpha(c''). A real move at t >= s0
# uses the field in force at t, which is in E(s0); its c' and c'' are open at t + 1, hence in P; so it is an
# edge of G(s0) with relaxed cost at most its burn. Let h(c) be the shortest relaxed distance from c to the goal.
# For that move h(c) <= w(c, c'') +
# h(c'') <= C + h(c'') (triangle inequality of shortest paths); a wait has c'' = c and C >= 0, so h(c) <= C +
# h(c) trivially. h(goal) = 0. Hence h is consistent, and with h(goal) = 0 admissible; h(c) = inf only when no
# real route exists. Fuel, time, reservations and temporary closures only remove real transitions, never edges.
# For objective "steps" the same graph with unit costs (every action, waits included, costs one step) gives a
# consistent step bound. The table does not depend on t, so it stays consistent from step to step; the maximum
# with the closed-form bounds above (consistent too) is consistent.

TABLE_MIN_CELLS = 4096
"""plan_route uses goal tables from this many cells on (below it the closed-form bound is cheaper)."""

_TABLE_BUDGET_CELLS = 16_000_000
"""The goal-table LRU holds at most this many entries in total (8 bytes each)."""


def _digest(array: np.ndarray) -> bytes:
    return hashlib.blake2b(np.ascontiguousarray(array).tobytes(), digest_size=16).digest() + str(
        (array.shape, array.dtype.str)).encode()


_DIGESTS: WeakKeyDictionary[World, tuple[bytes, bytes, tuple[bytes, ...]]] = WeakKeyDictionary()
_ARRAY_DIGESTS: dict[int, tuple[weakref.ref[np.ndarray], bytes]] = {}
"""Digest per live array, by identity (the entry goes when the array does)."""
_ONES_DIGESTS: dict[tuple[int, ...], bytes] = {}
"""Digest of np.ones(size), the turbulence of a world without alpha."""


def _shared_digest(values: np.ndarray) -> bytes:
    """``_digest(values)``, computed once per array object.

    Every replan builds a new World (with_closure/with_wind) that shares its parent's obstacle, turbulence
    and unchanged wind arrays; hashing them again cost ~1.5 ms per replan on 30^3. Same assumption as the
    per-World cache above: a World's arrays are not mutated once it is built (the digests are its content).
    """
    key = id(values)
    entry = _ARRAY_DIGESTS.get(key)
    if entry is not None and entry[0]() is values:
        return entry[1]
    digest = _digest(values)

    def forget(_: weakref.ref[np.ndarray]) -> None:
        # Runs when the array is freed, before its id can be reused by another object.
        _ARRAY_DIGESTS.pop(key, None)

    _ARRAY_DIGESTS[key] = (weakref.ref(values, forget), digest)
    return digest


def world_digests(world: World) -> tuple[bytes, bytes, tuple[bytes, ...]]:
    """Content digests of the obstacles, turbulence and wind fields (a new World from with_* shares them)."""
    found = _DIGESTS.get(world)
    if found is None:
        if world.alpha is not None:
            alpha = _shared_digest(world.alpha)
        else:
            alpha = _ONES_DIGESTS.get(world.size) or _ONES_DIGESTS.setdefault(world.size,
                                                                                _digest(np.ones(world.size)))
        found = (_shared_digest(world.blocked), alpha, tuple(_shared_digest(e.field) for e in world.wind.epochs))
        _DIGESTS[world] = found
    return found


def relaxed_key(world: World, from_step: int) -> tuple[object, ...]:
    """What the relaxed graph G(from_step) depends on: equal keys, equal graphs (even across World objects)."""
    blocked, alpha, fields = world_digests(world)
    first = world.wind.epoch_index(from_step)
    # No closures in the key (nor in the graph): a closure only removes real transitions, so the graph of the
    # static obstacles stays a valid relaxation, and a replan after a closure reuses every cached goal table.
    return (world.size, blocked, alpha, first < 0, fields[max(first, 0):], ())


def has_relaxed_graph(world: World, from_step: int) -> bool:
    """Whether G(from_step) is cached already (then its goal tables cost one Dijkstra each, not a build)."""
    return relaxed_key(world, from_step) in _GRAPHS


@dataclass(frozen=True, eq=False)
class RelaxedGraph:
    """G(from_step) transposed (row = landing, column = origin), for Dijkstra from the goal."""

    fuel: Any
    """scipy.sparse csr_matrix of the minimum burns."""
    positive: bool
    """Every edge costs more than zero (scipy drops zero weights, so a zero-cost graph is not used)."""
    edges: int


_GRAPHS: OrderedDict[tuple[object, ...], RelaxedGraph] = OrderedDict()
_GOALS: OrderedDict[tuple[object, ...], array[float]] = OrderedDict()


def relaxed_graph(world: World, from_step: int) -> RelaxedGraph:
    """G(from_step) of the proof above, built once per relaxed key (LRU bounded by total edges).

    A miss builds G for every later epoch suffix too, from the last epoch back,
    keeping a running minimum, because the search asks for them as its steps pass the epoch starts.

    Args:
        world: the world searched.
        from_step: the earliest step a transition may be taken at.

    Returns:
        The transposed minimum-burn graph.
    """
    key = relaxed_key(world, from_step)
    found = _GRAPHS.get(key)
    if found is not None:
        _GRAPHS.move_to_end(key)
        return found
    nx, ny, nz = world.size
    count = nx * ny * nz
    size, blocked, alpha_digest, _, _, permanent = key  # permanent: () (closures are not in the key)
    open_perm = ~world.blocked
    first = world.wind.epoch_index(from_step)
    epochs = world.wind.epochs
    digests = world_digests(world)[2]
    alpha = world.alpha if world.alpha is not None else np.ones(world.size)
    no_pads = np.zeros(world.size, dtype=bool)
    # Minimum burn per (displacement code, origin): one landing per origin per (field, move), so no clashes.
    best = np.full(125 * count, np.inf)
    suffixes: list[tuple[int, np.ndarray | None]] = [(i, epochs[i].field) for i in range(len(epochs) - 1,
                                                                                        max(first, 0) - 1, -1)]
    if first < 0:
        suffixes.append((-1, None))
    for index, field in suffixes:
        _add_field(best, open_perm, field, alpha, no_pads)
        if index < 0 or not epochs:
            suffix_key = (size, blocked, alpha_digest, True, digests[max(first, 0):], permanent)
        else:
            suffix_key = (size, blocked, alpha_digest, False, digests[index:], permanent)
        if suffix_key not in _GRAPHS or suffix_key == key:
            _GRAPHS[suffix_key] = _to_graph(best, world.size)
    found = _GRAPHS[key]
    _GRAPHS.move_to_end(key)
    while len(_GRAPHS) > 2 and sum(g.edges for g in _GRAPHS.values()) > _GRAPH_BUDGET_EDGES:
        _GRAPHS.popitem(last=False)
    return found


_GRAPH_BUDGET_EDGES = 24_000_000
"""The relaxed-graph LRU keeps at most this many edges in total (about 12 bytes each), but always two graphs."""


def _add_field(best: np.ndarray, open_perm: np.ndarray, field: np.ndarray | None, alpha: np.ndarray,
               no_pads: np.ndarray) -> None:
    """Lower ``best`` (per displacement code and origin) to the burns of every move under ``field``."""
    count = open_perm.size
    origin = np.arange(count)
    xs, ys, zs = geometry(open_perm.shape).coords
    landing, burned = batch_outcomes_by_action(open_perm, field, alpha, no_pads)
    for column in range(len(MOVES)):
        land = landing[column]
        ok = land >= 0
        src, dst = origin[ok], land[ok]
        code = ((xs[dst] - xs[src] + 2) * 25 + (ys[dst] - ys[src] + 2) * 5 + (zs[dst] - zs[src] + 2)) * count + src
        best[code] = np.minimum(best[code], burned[column][ok])


def _to_graph(best: np.ndarray, size: tuple[int, int, int]) -> RelaxedGraph:
    """The transposed CSR graph of the finite entries of ``best``."""
    from scipy.sparse import csr_matrix

    _, ny, nz = size
    count = size[0] * ny * nz
    sources, targets, weights = [], [], []
    for code in range(125):
        dx, rest = divmod(code, 25)
        dy, dz = divmod(rest, 5)
        segment = best[code * count:(code + 1) * count]
        src = np.flatnonzero(segment < np.inf)
        if src.size:
            # Landings lie inside the grid, so the flat offset of a displacement is the same for every origin.
            sources.append(src)
            targets.append(src + ((dx - 2) * ny + dy - 2) * nz + dz - 2)
            weights.append(segment[src])
    src = np.concatenate(sources) if sources else np.zeros(0, dtype=np.int64)
    dst = np.concatenate(targets) if targets else np.zeros(0, dtype=np.int64)
    weight = np.concatenate(weights) if weights else np.zeros(0)
    graph = csr_matrix((weight, (dst, src)), shape=(count, count))
    return RelaxedGraph(graph, bool(weight.size == 0 or float(weight.min()) > 0.0), int(weight.size))


def goal_table(world: World, goal: Cell, objective: str, from_step: int) -> np.ndarray | None:
    """Consistent cost-to-go of every cell to ``goal`` for transitions at ``from_step`` or later (see proof).

    Cached per (relaxed graph, goal, objective) in an LRU, so replans and drones sharing a goal (and any World
    with the same obstacles, turbulence and remaining wind, whatever its closures) reuse it.

    Args:
        world: the world searched.
        goal: the goal cell.
        objective: "fuel" (minimum relaxed burn) or "steps" (minimum number of actions).
        from_step: the earliest step a transition may be taken at.

    Returns:
        float64 array over flat cell indices ``(x * Y + y) * Z + z`` (inf: the goal cannot be reached from
        there), or None when the relaxed graph has zero-cost edges (then use the closed-form bounds).
    """
    found = _goal_array(world, goal, objective, from_step)
    return None if found is None else np.array(found, dtype=np.float64)


def _goal_array(world: World, goal: Cell, objective: str, from_step: int) -> array[float] | None:
    """goal_table as an array('d') (fast scalar reads in the search's inner loop); None as there."""
    from scipy.sparse.csgraph import dijkstra

    key = (relaxed_key(world, from_step), tuple(goal), objective)
    found = _GOALS.get(key)
    if found is not None:
        _GOALS.move_to_end(key)
        return found
    graph = relaxed_graph(world, from_step)
    if not graph.positive:
        return None
    _, ny, nz = world.size
    source = (goal[0] * ny + goal[1]) * nz + goal[2]
    dist = dijkstra(graph.fuel, directed=True, indices=source, unweighted=objective == "steps")
    found = array("d")
    found.frombytes(np.ascontiguousarray(dist, dtype=np.float64).tobytes())
    _GOALS[key] = found
    limit = max(4, _TABLE_BUDGET_CELLS // max(1, len(found)))
    while len(_GOALS) > limit:
        _GOALS.popitem(last=False)
    return found


_WIND_AHEAD: WeakKeyDictionary[World, dict[int, bool]] = WeakKeyDictionary()


def use_goal_table(world: World, from_step: int) -> bool:
    """Whether plan_route uses a goal table: a grid of TABLE_MIN_CELLS or more with wind at or after from_step.

    In calm air the closed-form bound is already exact in free space and costs nothing to set up, so a
    Dijkstra per goal would only slow calm queries down (measured in benchmarks.search).
    """
    nx, ny, nz = world.size
    if nx * ny * nz < TABLE_MIN_CELLS:
        return False
    per_world = _WIND_AHEAD.get(world)
    if per_world is None:
        per_world = {}
        _WIND_AHEAD[world] = per_world
    first = max(world.wind.epoch_index(from_step), 0)
    found = per_world.get(first)
    if found is None:
        found = any(e.field.any() for e in world.wind.epochs[first:])
        per_world[first] = found
    return found


VIA_TABLES: OrderedDict[tuple[object, ...], array[float]] = OrderedDict()


def via_array(world: World, goal: Cell, from_step: int) -> array[float]:
    """Fuel-aware companion of the fuel goal table: min over stations s != goal of d(c, s) + d(s, goal).

    Proof that h(c, f) = max(d(c), v(c)) if f < d(c) else d(c) is admissible and consistent, with d the fuel
    goal table of G(t) and v this array (both for transitions at t or later). Admissible: a route from a
    state with f < d(c) burns at least d(c) > f before the goal, so it must land on a station s other than
    the goal first (the goal ends the route); its cost is at least d(c, s) + d(s, goal) >= v(c). Consistent,
    for a legal transition c -> c'' with burn C >= w(c, c''): if f >= d(c), h(c, f) = d(c) <= C + d(c'') <=
    C + h(c'', f'). If f < d(c) and c'' is a station, v(c) <= w + d(c'') (take s = c''); c'' cannot be the
    goal, since then d(c) <= w <= C <= f. If c'' is not a station, f' = f - C < d(c) - C <= d(c''), so
    h(c'', f') >= v(c'') and v(c) <= w + v(c'') (v is a shortest-path distance). A wait keeps c and f, or
    stands on a station (the station case). The tables of later steps are pointwise no smaller (fewer
    edges), so this stays consistent as t grows. The search enables it only with exact (dyadic) fuel
    arithmetic, where f' = f - C holds exactly; and since h now depends on fuel, its dominance test also
    compares costs.

    Args:
        world: the world searched (needs stations).
        goal: the goal cell.
        from_step: the earliest step a transition may be taken at.

    Returns:
        array('d') over flat cell indices; inf where no station leads on to the goal.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    key = (relaxed_key(world, from_step), tuple(goal))
    found = VIA_TABLES.get(key)
    if found is not None:
        VIA_TABLES.move_to_end(key)
        return found
    to_goal = _goal_array(world, goal, "fuel", from_step)
    graph = relaxed_graph(world, from_step).fuel
    count = graph.shape[0]
    _, ny, nz = world.size
    stations, offsets = [], []
    for cell in sorted(world.stations):
        if world.in_bounds(cell) and cell != goal:
            idx = (cell[0] * ny + cell[1]) * nz + cell[2]
            if to_goal is not None and 0.0 < to_goal[idx] < math.inf:
                stations.append(idx)
                offsets.append(to_goal[idx])
    if not stations:
        found = array("d", [math.inf]) * count
    else:
        # A super-source (index count) with an edge to each station weighted d(s, goal), on the reversed graph.
        indptr = np.concatenate((graph.indptr, [graph.indptr[-1] + len(stations)]))
        indices = np.concatenate((graph.indices, np.asarray(stations, dtype=graph.indices.dtype)))
        data = np.concatenate((graph.data, np.asarray(offsets)))
        augmented = csr_matrix((data, indices, indptr), shape=(count + 1, count + 1))
        dist = dijkstra(augmented, directed=True, indices=count)[:count]
        found = array("d")
        found.frombytes(np.ascontiguousarray(dist, dtype=np.float64).tobytes())
    VIA_TABLES[key] = found
    limit = max(4, _TABLE_BUDGET_CELLS // max(1, count))
    while len(VIA_TABLES) > limit:
        VIA_TABLES.popitem(last=False)
    return found


def clear_relaxed_graphs() -> None:
    """Forget every cached relaxed graph (benchmarks that plan a world again from cold caches)."""
    _GRAPHS.clear()


def clear_goal_tables() -> None:
    """Forget every cached full goal table and station array (the paused ones are
    `planner.search.goal_table.clear_goal_caches`'s; the relaxed graphs are kept)."""
    _GOALS.clear()
    VIA_TABLES.clear()
