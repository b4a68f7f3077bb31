"""Reading a click command line the way every sitl_sim entry point does: a usage error is one line and exit 2,
an abort (Ctrl-C at a prompt) exit 1, --help exit 0; otherwise what the command returned."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TypeVar

import click

T = TypeVar("T")


def read_command_line(command: click.Command, argv: Sequence[str] | None, prog: str, result_type: type[T]) -> T:
    """Run ``command`` on ``argv`` (None: the process's arguments) and return its ``result_type`` result.

    Raises:
        SystemExit: 2 after a one-line usage error naming ``prog``, 1 on an abort, 0 (or the code) on --help.
    """
    try:
        result = command.main(args=list(argv) if argv is not None else None, prog_name=prog, standalone_mode=False)
    except click.ClickException as exc:
        print(f"{prog}: {exc.format_message()}", file=sys.stderr)
        raise SystemExit(2) from None
    except click.Abort:
        raise SystemExit(1) from None
    if not isinstance(result, result_type):
        raise SystemExit(result or 0)
    return result
