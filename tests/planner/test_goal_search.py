"""The resumable reverse Dijkstra: every value it settles, in any order, is scipy's full Dijkstra's."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

import planner.search.heuristic as heuristic
from planner.search.goal_search import GoalState, new_multi_state, new_state, new_via_state, settle, settle_all
from planner.world.grid import World
from tests.planner.worlds import random_world

TOLERANCE = 1e-9


def random_graph(seed: int, count: int, edges: int, weights: str = "float") -> csr_matrix:
    """A directed graph of ``count`` nodes with about ``edges`` distinct edges (often disconnected)."""
    rng = np.random.default_rng(seed)
    pairs = np.unique(rng.integers(0, count, size=(edges, 2)), axis=0)
    if weights == "dyadic":
        # Multiples of 1/4 up to 4, like the relaxed graph's burns: every sum is exact in float64.
        data = rng.integers(1, 17, size=len(pairs)) / 4.0
    else:
        data = rng.uniform(0.01, 10.0, size=len(pairs))
    return csr_matrix((data, (pairs[:, 0], pairs[:, 1])), shape=(count, count))


def flat(world_size: tuple[int, int, int], cell: tuple[int, int, int]) -> int:
    _, ny, nz = world_size
    return (cell[0] * ny + cell[1]) * nz + cell[2]


def ask_in_order(state: GoalState, graph: csr_matrix, unweighted: bool, order: np.ndarray) -> np.ndarray:
    """settle() for each cell of ``order``: the answers, indexed by cell."""
    answers = np.full(graph.shape[0], np.nan)
    for cell in order:
        answers[cell] = settle(state, graph.indptr, graph.indices, graph.data, unweighted, int(cell))
    return answers


def assert_settled_match(state: GoalState, reference: np.ndarray) -> None:
    """Every settled distance equals the reference; every unsettled cell is farther than every settled one."""
    done = state.settled.astype(bool)
    np.testing.assert_allclose(state.dist[done], reference[done], rtol=0, atol=TOLERANCE)
    if done.any() and not done.all():
        assert reference[~done].min() >= reference[done].max()


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("unweighted", [False, True])
def test_random_order_matches_scipy(seed: int, unweighted: bool) -> None:
    count = [50, 300, 1000][seed % 3]
    graph = random_graph(seed, count, count * [2, 3, 8][seed % 3])
    source = seed * 7 % count
    reference = dijkstra(graph, directed=True, indices=source, unweighted=unweighted)
    rng = np.random.default_rng(seed)
    state = new_state(count, source)
    # A few questions first, checked as a paused state, then all the rest in random order.
    for cell in rng.choice(count, size=5, replace=False):
        answer = settle(state, graph.indptr, graph.indices, graph.data, unweighted, int(cell))
        assert answer == pytest.approx(reference[cell], abs=TOLERANCE) or answer == reference[cell] == np.inf
        assert_settled_match(state, reference)
    answers = ask_in_order(state, graph, unweighted, rng.permutation(count))
    finite = np.isfinite(reference)
    assert np.array_equal(np.isfinite(answers), finite)
    np.testing.assert_allclose(answers[finite], reference[finite], rtol=0, atol=TOLERANCE)
    assert state.counters[1] == finite.sum() and state.counters[0] == 0


def test_unreachable_cells_are_inf_and_do_not_break_the_state() -> None:
    # Two components: 0 -> 1 -> 2 and 3 <-> 4; the source 0 cannot reach 3 or 4.
    graph = csr_matrix((np.array([1.0, 2.0, 1.0, 1.0]), (np.array([0, 1, 3, 4]), np.array([1, 2, 4, 3]))),
                       shape=(5, 5))
    state = new_state(5, 0)
    assert settle(state, graph.indptr, graph.indices, graph.data, False, 3) == np.inf
    assert state.counters[0] == 0 and state.counters[1] == 3  # the heap ran dry after settling 0, 1, 2
    assert settle(state, graph.indptr, graph.indices, graph.data, False, 2) == 3.0
    assert settle(state, graph.indptr, graph.indices, graph.data, False, 4) == np.inf
    assert settle(state, graph.indptr, graph.indices, graph.data, False, 0) == 0.0


@pytest.mark.parametrize("seed", range(3))
def test_resuming_after_many_calls_equals_a_fresh_full_run(seed: int) -> None:
    graph = random_graph(100 + seed, 2000, 12000)
    rng = np.random.default_rng(seed)
    resumed = new_state(2000, 0)
    for cell in rng.choice(2000, size=300, replace=False):
        settle(resumed, graph.indptr, graph.indices, graph.data, False, int(cell))
    total = settle_all(resumed, graph.indptr, graph.indices, graph.data, False)
    fresh = new_state(2000, 0)
    assert settle_all(fresh, graph.indptr, graph.indices, graph.data, False) == total
    # The same settled values in the same order of finality: bit-identical, not merely close.
    assert np.array_equal(resumed.dist, fresh.dist) and np.array_equal(resumed.settled, fresh.settled)
    reference = dijkstra(graph, directed=True, indices=0)
    np.testing.assert_allclose(fresh.dist[np.isfinite(reference)], reference[np.isfinite(reference)],
                               rtol=0, atol=TOLERANCE)
    assert np.array_equal(np.isinf(fresh.dist), np.isinf(reference))


@pytest.mark.parametrize("seed", range(4))
def test_dyadic_weights_are_bit_identical_to_scipy(seed: int) -> None:
    # Exact sums leave no room for evaluation order: any correct Dijkstra gives these very bits.
    graph = random_graph(200 + seed, 1500, 9000, weights="dyadic")
    state = new_state(1500, seed)
    settle_all(state, graph.indptr, graph.indices, graph.data, False)
    assert np.array_equal(state.dist, dijkstra(graph, directed=True, indices=seed))


def test_multi_source_keeps_the_smallest_offset_of_a_repeated_source() -> None:
    graph = random_graph(7, 400, 2000)
    sources = np.array([3, 10, 3, 50], dtype=np.int64)
    offsets = np.array([5.0, 0.5, 2.0, 1.25])
    state = new_multi_state(400, sources, offsets)
    settle_all(state, graph.indptr, graph.indices, graph.data, False)
    # The same as a super-source (node 400) with one edge per distinct source, weighted by its offset.
    indptr = np.concatenate((graph.indptr, [graph.indptr[-1] + 3]))
    indices = np.concatenate((graph.indices, [3, 10, 50]))
    data = np.concatenate((graph.data, [2.0, 0.5, 1.25]))
    augmented = csr_matrix((data, indices, indptr), shape=(401, 401))
    reference = dijkstra(augmented, directed=True, indices=400)[:400]
    np.testing.assert_allclose(state.dist[np.isfinite(reference)], reference[np.isfinite(reference)],
                               rtol=0, atol=TOLERANCE)
    assert np.array_equal(np.isinf(state.dist), np.isinf(reference))


def test_cells_outside_the_graph_are_refused() -> None:
    graph = random_graph(1, 10, 20)
    state = new_state(10, 0)
    with pytest.raises(IndexError):
        settle(state, graph.indptr, graph.indices, graph.data, False, 10)
    with pytest.raises(IndexError):
        settle(state, graph.indptr, graph.indices, graph.data, False, -1)
    with pytest.raises(IndexError):
        new_state(10, 12)


WORLD_SEEDS = range(5)


def windy_world(seed: int) -> World:
    return random_world(seed, min_size=(8, 8, 4), max_size=(12, 12, 6), epochs=3)


@pytest.mark.parametrize("seed", WORLD_SEEDS)
@pytest.mark.parametrize("objective", ["fuel", "steps"])
def test_relaxed_graphs_of_windy_worlds_match_the_goal_tables(seed: int, objective: str) -> None:
    world = windy_world(seed)
    rng = np.random.default_rng(seed)
    free = np.argwhere(~world.blocked)
    for from_step in (0, 4):
        graph = heuristic.relaxed_graph(world, from_step).fuel
        goal = tuple(int(v) for v in free[rng.integers(len(free))])
        table = heuristic.goal_table(world, goal, objective, from_step)  # type: ignore[arg-type]
        assert table is not None
        state = new_state(graph.shape[0], flat(world.size, goal))
        answers = ask_in_order(state, graph, objective == "steps", rng.permutation(graph.shape[0]))
        # Burns are multiples of 1/4 (alpha 1 or 1.5, dw -0.5, 0 or 1): sums are exact, so bit-identical.
        assert np.array_equal(answers, table)


@pytest.mark.parametrize("seed", WORLD_SEEDS)
def test_via_state_matches_via_array(seed: int) -> None:
    world = windy_world(seed)
    rng = np.random.default_rng(seed + 50)
    free = np.argwhere(~world.blocked)
    graph = heuristic.relaxed_graph(world, 1).fuel
    count = graph.shape[0]
    stations = np.array(sorted(flat(world.size, s) for s in world.stations if world.in_bounds(s)), np.int64)
    # A station as the goal too: via_array leaves the goal itself out.
    goals = [tuple(int(v) for v in free[rng.integers(len(free))]), next(iter(sorted(world.stations)))]
    for goal in goals:
        expected = np.frombuffer(heuristic.via_array(world, goal, 1), dtype=np.float64)  # type: ignore[arg-type]
        goal_state = new_state(count, flat(world.size, goal))
        via = new_via_state(goal_state, graph.indptr, graph.indices, graph.data, stations, flat(world.size, goal))
        answers = ask_in_order(via, graph, False, rng.permutation(count))
        assert np.array_equal(answers, expected)
