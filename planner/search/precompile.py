"""Compile (or load) every numba function of the search now: the README's install command runs this once.

numba compiles on first use, 30-120 s on a new machine, and caches the machine code beside the sources
(planner/search/__pycache__). Run at install time, it makes a new clone's first ``groundctl plan`` load that
cache in about a second instead of compiling.
"""

from __future__ import annotations

import sys
import time

import click


@click.command(help=__doc__, context_settings={"help_option_names": ["-h", "--help"]})
def main() -> None:
    """Load every compiled function once (planner.search.astar.load_kernels) and say how long it took."""
    from planner.search.astar import load_kernels

    begin_s = time.perf_counter()
    load_kernels()
    print(f"planner: search kernels compiled or loaded in {time.perf_counter() - begin_s:.1f} s")


if __name__ == "__main__":
    sys.exit(main(prog_name="python -m planner.search.precompile"))
