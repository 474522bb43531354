"""The progress line on stderr: what a fit or design is doing, once it has taken more than
about a second, on a terminal only. Off a terminal (a file, a CI log) and with ``--quiet``
it says nothing; on a terminal it is one line, redrawn in place a few times a second and
erased when the work is done, so what is printed after it is as it would be without it."""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable
from types import TracebackType
from typing import IO

from auvid.progress import ProgressEvent
from auvid.report.console import is_terminal

__all__ = ["ProgressLine", "DELAY_S"]

DELAY_S = 1.0  # work that ends sooner shows no progress
REDRAW_S = 0.1


class ProgressLine:
    """A :data:`auvid.progress.Progress` callback that draws the events; a context manager
    that erases the line at the end."""

    def __init__(
        self,
        quiet: bool = False,
        stream: IO[str] | None = None,
        clock: Callable[[], float] = time.monotonic,
        delay_s: float = DELAY_S,
    ) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.on = not quiet and is_terminal(self.stream)
        self.clock = clock
        self.t0 = clock()
        self.delay_s = delay_s
        self.last = -1.0
        self.shown = False

    def __call__(self, ev: ProgressEvent) -> None:
        if not self.on:
            return
        now = self.clock()
        if now - self.t0 < self.delay_s or now - self.last < REDRAW_S:
            return
        self.last = now
        width = shutil.get_terminal_size((80, 24)).columns
        line = f"{ev.text()} ({now - self.t0:.0f} s)"
        self._write("\r\x1b[2K" + line[: max(width - 1, 10)])
        self.shown = True

    def clear(self) -> None:
        if self.shown:
            self._write("\r\x1b[2K")
            self.shown = False

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):  # a closed or full terminal: progress is not worth failing
            self.on = False

    def __enter__(self) -> ProgressLine:
        return self

    def __exit__(
        self, et: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.clear()
