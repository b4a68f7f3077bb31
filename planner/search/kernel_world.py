"""The search kernel's view of one world: its phase pairs as numba lists, and each step's pair slot.

Shared by the single search (planner.search.astar) and the cost-to-go's backward passes
(planner.search.cost_to_go), which walk the same outcome arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import planner.search.primitives as prim
from planner.search.jit_cache import ensure_fresh
from planner.search.kernel import divisor
from planner.search.tables import Tables, phase_pair
from planner.world.grid import World


@dataclass
class KernelWorld:
    """Per world: the kernel views of the phase pairs reached so far, and each step's pair slot."""

    pairs: object
    """The search kernel's list: one (landing, burn, override, patch landing, patch burn) tuple per slot."""
    lands: object
    """The same arrays one list per kind (what the cost-to-go's passes read)."""
    burns: object
    overs: object
    patch_lands: object
    patch_burns: object
    pair_slot: np.ndarray
    """int64 per step t <= last change: slot of the pair of (phase t, phase t+1), -1 until first needed."""
    phase_keys: list[tuple[int, int]]
    """(phase t, phase t+1) per step t <= last change."""
    coords: np.ndarray
    """[Y, Z] of the grid (the kernel turns flat indices back into coordinates)."""
    divisors: tuple[int, int, int, int]
    """(m, k) for Y, then for Z: the kernel's division by multiplication (planner.search.kernel.divisor)."""
    slots: dict[int, int] = field(default_factory=dict)
    """id(pair) -> slot (pairs shared by several phase keys get one slot)."""


def kernel_world(world: World, tables: Tables) -> KernelWorld:
    """The kernel views of ``world`` (made on first use, kept with its search tables)."""
    ensure_fresh()  # before the first kernel call reads numba's cache
    found = tables.kernel
    if found is None:
        last = world.last_change_step
        found = KernelWorld(prim.new_pair_list(), prim.new_list_2d_int(), prim.new_list_2d_float(),
                             prim.new_list_1d_int(), prim.new_list_2d_int(), prim.new_list_2d_float(),
                             np.full(last + 1, -1, dtype=np.int64),
                             [(world.phase(t), world.phase(t + 1)) for t in range(last + 1)],
                             np.asarray(world.size[1:], dtype=np.int64),
                             (*divisor(world.size[1]), *divisor(world.size[2])))
        tables.kernel = found
    return found  # type: ignore[return-value]


def resolve_pair(world: World, tables: Tables, kw: KernelWorld, t: int) -> None:
    """Give step ``t`` (and every step with the same phase pair) its pair's kernel slot."""
    pair = phase_pair(world, tables, t)
    slot = kw.slots.get(id(pair))
    if slot is None:
        slot = prim.append_pair(kw.pairs, kw.lands, kw.burns, kw.overs, kw.patch_lands, kw.patch_burns,
                                  *pair.kernel_view())
        kw.slots[id(pair)] = slot
    key = kw.phase_keys[t]
    for other, other_key in enumerate(kw.phase_keys):
        if other_key == key:
            kw.pair_slot[other] = slot
