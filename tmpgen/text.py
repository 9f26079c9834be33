"""Text that is safe to print: what a file or a planner wrote never drives the user's terminal.

:func:`printable` is the one place that escapes it.  The CLI passes every line it prints about
a run through it (``Error: ...`` lines, ``tmpgen solve``'s summary), and the planner-output
excerpts in messages and ``result.json`` are escaped when they are cut
(:mod:`tmpgen.planners.enhsp_output`): a planner that prints ``ESC ] 0 ; title BEL``, a cursor
move or a NUL shows up as ``\\x1b]0;title\\x07``, never as a terminal command.
"""

from __future__ import annotations


def _escape(c: str) -> str:
    n = ord(c)
    return f"\\x{n:02x}" if n < 0x100 else f"\\u{n:04x}" if n < 0x10000 else f"\\U{n:08x}"


def printable(text: str, limit: int | None = None, *, newlines: bool = False) -> str:
    """``text`` with every character Python would not print as is (``str.isprintable``: control
    characters, ESC, NUL, DEL, C1 controls, bidirectional overrides, zero-width and other format
    characters, line separators) written as an escape (``\\x1b``, ``\\u202e``); space stays,
    and newlines with ``newlines``.  At most ``limit`` characters of ``text`` are kept
    (``limits.MESSAGE_CHARS`` by default), the cut marked with ``...``."""
    from .limits import MESSAGE_CHARS

    limit = MESSAGE_CHARS if limit is None else limit
    cut = len(text) > limit
    text = text[:limit]
    if not text.isprintable():
        text = "".join(c if c.isprintable() or c == " " or (newlines and c == "\n") else _escape(c) for c in text)
    return text + "..." if cut else text
