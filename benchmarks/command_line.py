"""The benchmarks' one way to read a click command line: a usage error exits 2 in one line, --help exits 0."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TypeVar

import click

Options = TypeVar("Options")


def read_options(command: click.Command, argv: Sequence[str] | None, prog: str, kind: type[Options]) -> Options:
    """Run ``command`` (whose callback returns a ``kind``) on ``argv`` (None: the process's arguments).

    Raises:
        SystemExit: 2 with one line ``prog: message`` on stderr for a usage error, 1 on an abort (Ctrl-C at a
            prompt), the command's own code (0 for --help) when it returned no ``kind``.
    """
    try:
        result = command.main(args=list(argv) if argv is not None else None, prog_name=prog, standalone_mode=False)
    except click.ClickException as exc:
        print(f"{prog}: {exc.format_message()}", file=sys.stderr)
        raise SystemExit(2) from None
    except click.Abort:
        raise SystemExit(1) from None
    if not isinstance(result, kind):
        raise SystemExit(result or 0)
    return result
