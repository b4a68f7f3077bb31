"""A minimal C A* on the calm benchmark world, built with the system C compiler: the peer of ``bench single``.

Calm air, unlimited fuel, cost 1 per move (2 if dz != 0), the 26 moves, the same exact closed-form heuristic,
a binary heap with lazy deletion, arrays indexed by cell. No step dimension, no fuel, no reservations: the
floor for what a search of this world can cost per query. ``python -m benchmarks.search c`` prints its median
next to planner.search.astar's on the same queries (same costs asserted).
"""

from __future__ import annotations

import ctypes
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from planner.search.astar import plan_route
from planner.search.tables import warm
from planner.world.grid import World
from planner.world.route import RouteQuery
from planner.world.types import Cell

_SOURCE = r"""
#include <math.h>
#include <stdlib.h>
typedef struct { double f; double g; int node; } item;
/* Ties on f go to the larger g (the deeper node), as in planner.search.astar. */
static int before(const item *a, double f, double g) { return a->f < f || (a->f == f && a->g >= g); }
static void push(item *heap, int *size, double f, double g, int node) {
    int i = (*size)++;
    while (i > 0) { int p = (i - 1) / 2; if (before(&heap[p], f, g)) break; heap[i] = heap[p]; i = p; }
    heap[i].f = f; heap[i].g = g; heap[i].node = node;
}
static item pop(item *heap, int *size) {
    item top = heap[0], last = heap[--(*size)];
    int i = 0;
    for (;;) {
        int c = 2 * i + 1;
        if (c >= *size) break;
        if (c + 1 < *size && !before(&heap[c], heap[c + 1].f, heap[c + 1].g)) c++;
        if (before(&last, heap[c].f, heap[c].g)) break;
        heap[i] = heap[c]; i = c;
    }
    heap[i] = last;
    return top;
}
static double h(int x, int y, int z, int gx, int gy, int gz) {
    int dx = abs(x - gx), dy = abs(y - gy), dz = abs(z - gz), m = dx > dy ? dx : dy;
    return 2.0 * dz + (m > dz ? m - dz : 0);
}
/* Returns the optimal cost (-1: no path); *expanded: states expanded. Scratch arrays of nx*ny*nz cells;
   ``stamp`` marks the cells this query touched (query number ``run``, > 0), so nothing is cleared per query. */
double astar(int nx, int ny, int nz, const unsigned char *blocked, int s, int g, double *dist,
             unsigned char *closed, item *heap, int *expanded, int *stamp, int run) {
    int size = 0, gx = g / (ny * nz), gy = g / nz % ny, gz = g % nz;
    stamp[s] = run; dist[s] = 0; closed[s] = 0; *expanded = 0;
    push(heap, &size, h(s / (ny * nz), s / nz % ny, s % nz, gx, gy, gz), 0.0, s);
    while (size > 0) {
        item it = pop(heap, &size);
        int c = it.node;
        if (closed[c]) continue;
        closed[c] = 1; (*expanded)++;
        if (c == g) return dist[c];
        int x = c / (ny * nz), y = c / nz % ny, z = c % nz;
        for (int dx = -1; dx <= 1; dx++) for (int dy = -1; dy <= 1; dy++) for (int dz = -1; dz <= 1; dz++) {
            if (!dx && !dy && !dz) continue;
            int a = x + dx, b = y + dy, e = z + dz;
            if (a < 0 || b < 0 || e < 0 || a >= nx || b >= ny || e >= nz) continue;
            int l = (a * ny + b) * nz + e;
            if (blocked[l]) continue;
            if (stamp[l] != run) { stamp[l] = run; dist[l] = INFINITY; closed[l] = 0; }
            if (closed[l]) continue;
            double d = dist[c] + (dz ? 2.0 : 1.0);
            if (d < dist[l]) { dist[l] = d; push(heap, &size, d + h(a, b, e, gx, gy, gz), d, l); }
        }
    }
    return -1.0;
}
"""


def build(directory: Path) -> ctypes.CDLL:
    """Compile the C A* into ``directory`` with the system compiler (cc/gcc, -O2) and load it."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise RuntimeError("no C compiler (cc or gcc) on PATH")
    source, library = directory / "astar.c", directory / "astar.so"
    source.write_text(_SOURCE)
    subprocess.run([compiler, "-O2", "-shared", "-fPIC", "-o", str(library), str(source), "-lm"], check=True)
    lib = ctypes.CDLL(str(library))
    lib.astar.restype = ctypes.c_double
    pointer = ctypes.c_void_p
    lib.astar.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int, pointer, ctypes.c_int, ctypes.c_int, pointer,
                          pointer, pointer, ctypes.POINTER(ctypes.c_int), pointer, ctypes.c_int]
    return lib


def compare_with_c(world: World, pairs: list[tuple[Cell, Cell]]) -> int:
    """Time both on ``world`` (``bench single``'s calm world, unlimited fuel) and ``pairs``; exit 1 if a cost
    differs."""
    queries = len(pairs)
    warm(world, rows=True)
    plan_route(world, RouteQuery(pairs[0][0], pairs[0][1], horizon=10_000))  # loads the kernel
    nx, ny, nz = world.size
    count = nx * ny * nz
    blocked = np.ascontiguousarray(world.blocked, dtype=np.uint8)
    dist = np.empty(count)
    closed = np.empty(count, dtype=np.uint8)
    heap = np.empty(count * 27 * 3, dtype=np.float64)  # 24-byte items, room for every push
    stamp = np.zeros(count, dtype=np.int32)
    expanded = ctypes.c_int(0)
    with tempfile.TemporaryDirectory() as directory:
        lib = build(Path(directory))
        c_ms, c_exp, c_cost = [], [], []
        ours_ms, ours_exp, ours_cost = [], [], []
        for run, (start, goal) in enumerate(pairs, start=1):
            s, g = (start[0] * ny + start[1]) * nz + start[2], (goal[0] * ny + goal[1]) * nz + goal[2]
            began = time.perf_counter()
            cost = lib.astar(nx, ny, nz, blocked.ctypes.data, s, g, dist.ctypes.data, closed.ctypes.data,
                             heap.ctypes.data, ctypes.byref(expanded), stamp.ctypes.data, run)
            c_ms.append((time.perf_counter() - began) * 1000)
            c_exp.append(expanded.value)
            c_cost.append(None if cost < 0 else cost)
            began = time.perf_counter()
            result = plan_route(world, RouteQuery(start, goal, horizon=10_000))
            ours_ms.append((time.perf_counter() - began) * 1000)
            ours_exp.append(result.expansions)
            ours_cost.append(None if result.route is None else result.route.fuel_burned)
    same = sum(a == b for a, b in zip(c_cost, ours_cost, strict=True))
    c_med, ours_med = statistics.median(c_ms), statistics.median(ours_ms)
    print(f"calm 30^3, {queries} queries (python -m benchmarks.search single's world and pairs), interleaved:")
    print(f"C A* (cc -O2, ctypes call included): median {c_med:.3f} ms, expansions median "
          f"{statistics.median(c_exp):.0f}")
    print(f"planner.search.astar: median {ours_med:.3f} ms, expansions median {statistics.median(ours_exp):.0f}")
    print(f"planner.search.astar / C per query (medians): {ours_med / c_med:.1f}x (target <= 4x); "
          f"costs equal {same}/{queries}")
    return 0 if same == queries else 1

