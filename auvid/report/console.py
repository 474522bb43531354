"""The terminal: whether output goes to one, a rich Console for it (plain text off one:
no colour or control codes, no line broken at 80 columns), and text made safe to print."""

from __future__ import annotations

import sys
from typing import IO, Any

from rich.console import Console
from rich.markup import escape as _markup_escape

__all__ = ["is_terminal", "console", "printable", "escape", "print_renderable", "PLAIN_WIDTH"]


def is_terminal(stream: IO[str] | None = None) -> bool:
    """Whether ``stream`` (default stdout) is a terminal a person reads."""
    stream = sys.stdout if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):  # closed, or not a real stream
        return False


# Off a terminal a line is as long as what it says: a width no table reaches.
PLAIN_WIDTH = 10_000


def console(stderr: bool = False) -> Console:
    """A rich Console on stdout (or stderr): rich's own on a terminal; plain text off one."""
    stream = sys.stderr if stderr else sys.stdout
    if is_terminal(stream):
        return Console(stderr=stderr, highlight=False)
    return Console(
        stderr=stderr,
        width=PLAIN_WIDTH,
        color_system=None,
        no_color=True,
        highlight=False,
        soft_wrap=True,
        emoji=False,
        force_terminal=False,
    )


def printable(text: Any) -> str:
    """``text`` with control characters shown as escapes: names from a log (a CSV header, a
    topic) reach the terminal as text, never as terminal commands."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))


def escape(text: Any) -> str:
    """Printable, and safe from rich's markup."""
    return _markup_escape(printable(text))


def print_renderable(obj: Any, stderr: bool = False) -> None:
    console(stderr).print(obj)
