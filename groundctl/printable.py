"""Text from the wire or a file made safe for a terminal: control characters shown as escapes."""

from __future__ import annotations


def printable(text: str) -> str:
    """``text`` with control characters (from the wire or a file) shown as escapes, never sent to a terminal.

    ``"\\x1b[2J"`` becomes the eight characters ``\\x1b[2J``: an ESC, BEL or NUL in a callsign, a STATUSTEXT or
    an id cannot clear the screen, ring the bell or move the cursor of the operator's terminal.
    """
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
