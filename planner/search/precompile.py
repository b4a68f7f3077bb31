"""Compile (or load) every numba function of the search now: the README's install command runs this once.

numba compiles on first use, 30-120 s on a new machine, and caches the machine code beside the sources
(planner/search/__pycache__). Run at install time, it makes a new clone's first ``groundctl plan`` load that
cache in about a second instead of compiling.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

USAGE = "usage: python -m planner.search.precompile [-h | --help]"


def main(argv: Sequence[str] | None = None) -> int:
    """Load every compiled function once (planner.search.astar.load_kernels) and say how long it took.

    Takes no arguments (planner imports no command-line library): ``-h``/``--help`` prints this module's
    docstring, anything else is a one-line usage error (exit 2).
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if args in (["-h"], ["--help"]):
        print(f"{USAGE}\n\n{__doc__}")
        return 0
    if args:
        print(f"python -m planner.search.precompile: takes no arguments, got {' '.join(args)!r}", file=sys.stderr)
        return 2
    from planner.search.astar import load_kernels

    begin_s = time.perf_counter()
    load_kernels()
    print(f"planner: search kernels compiled or loaded in {time.perf_counter() - begin_s:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
