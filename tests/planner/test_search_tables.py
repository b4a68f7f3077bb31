"""Replan caches keep their answers: the packed field comparison finds exactly the cells that differ, array
digests are content digests, cached wind vectors and bounds equal fresh ones."""

from __future__ import annotations

import numpy as np
import pytest

from planner.search.tables import _Content, _field_diff, _packed, _Pair


def _content(field: np.ndarray, digest: bytes) -> _Content:
    pair = _Pair(np.zeros((1, 27), dtype=np.int64), np.zeros((1, 27)), [None])
    return _Content(digest, field, frozenset(), pair)


@pytest.mark.parametrize("dtype", [np.int8, np.int16, np.int32, np.int64])
def test_packed_diff_equals_the_componentwise_one(dtype: type) -> None:
    """Random fields with a few changed components, extreme values included (sign bits, -1 vs 255)."""
    rng = np.random.default_rng(3)
    info = np.iinfo(dtype)
    for trial in range(20):
        size = (4, 5, 3)
        old = rng.integers(-2, 3, size=(*size, 3)).astype(dtype)
        new = old.copy()
        cells = rng.integers(0, 4 * 5 * 3, size=trial % 6)
        for cell in cells:
            x, y, z = np.unravel_index(cell, size)
            new[x, y, z, rng.integers(3)] = rng.choice([info.min, info.max, -1, 0, 1])
        expected = np.flatnonzero(np.any(old != new, axis=-1))
        packed = _packed(new)
        assert (packed is None) == (np.dtype(dtype).itemsize > 2)
        found = _field_diff(_content(old, f"old{dtype}{trial}".encode()), new, f"new{dtype}{trial}".encode(),
                            packed)
        assert np.array_equal(found, expected), (dtype, trial)


def test_packed_equal_fields_have_no_diff() -> None:
    field = np.full((3, 3, 3, 3), -1, dtype=np.int8)
    packed = _packed(field)
    assert packed is not None and packed.size == 27
    assert _field_diff(_content(field.copy(), b"a-same"), field, b"b-same", packed).size == 0


def test_shared_digest_is_the_content_digest_and_forgets_freed_arrays() -> None:
    import gc

    import planner.search.heuristic as heuristic

    values = np.arange(60, dtype=np.int8).reshape(4, 5, 3)
    first = heuristic._shared_digest(values)
    assert first == heuristic._digest(values) == heuristic._shared_digest(values)
    assert heuristic._shared_digest(values.copy()) == first  # equal content, another object: same digest
    key = id(values)
    assert key in heuristic._ARRAY_DIGESTS
    del values
    gc.collect()
    assert key not in heuristic._ARRAY_DIGESTS


@pytest.mark.parametrize("seed", range(8))
def test_bounds_of_a_changed_wind_equal_fresh_ones(seed: int) -> None:
    """world_bounds of a world with one epoch changed (cached vectors and bounds reused) equal those computed
    with every cache empty."""
    import planner.search.heuristic as heuristic
    from planner.world.wind import WindEpoch, WindSchedule
    from tests.planner.worlds import random_world

    world = random_world(seed, epochs=3, period=2)
    steps = range(world.last_change_step + 2)
    for step in steps:
        heuristic.world_bounds(world, step)
    rng = np.random.default_rng(seed)
    epochs = list(world.wind.epochs)
    if epochs:
        index = int(rng.integers(len(epochs)))
        field = epochs[index].field.copy()
        cell = tuple(int(rng.integers(n)) for n in world.size)
        field[cell] = rng.integers(-1, 2, size=3)
        epochs[index] = WindEpoch(epochs[index].from_step, field)
    changed = world.with_wind(WindSchedule(world.size, tuple(epochs)))
    cached = [heuristic.world_bounds(changed, step) for step in steps]
    for cache in (heuristic._BOUNDS, heuristic._WINDS, heuristic._TYPE_BOUNDS):
        cache.clear()
    heuristic._CACHE.clear()
    assert cached == [heuristic.world_bounds(changed, step) for step in steps]
