"""The batch progress bar (rich, on stderr): which configurations run, how long each took."""

from __future__ import annotations

import time
from types import TracebackType
from typing import TYPE_CHECKING

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

if TYPE_CHECKING:
    from auvid.batch.runner import JobResult

__all__ = ["BatchProgress"]


class BatchProgress:
    def __init__(self, total: int) -> None:
        self.console = Console(stderr=True, highlight=False)
        self.progress = Progress(
            TextColumn("[bold]auvid batch"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("{task.description}"),
            console=self.console,
            transient=False,
        )
        self.task = self.progress.add_task("", total=total)
        self.running: dict[str, float] = {}  # name -> submission time

    def __enter__(self) -> BatchProgress:
        self.progress.start()
        return self

    def __exit__(
        self, et: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.progress.stop()

    def _describe(self) -> None:
        names = ", ".join(self.running)
        self.progress.update(self.task, description=f"running: {names}" if names else "done")

    def started(self, name: str) -> None:
        self.running[name] = time.perf_counter()
        self._describe()

    def finished(self, result: JobResult) -> None:
        self.running.pop(result.name, None)
        mark = "ok" if result.ok else "FAILED"
        if result.ok and not result.gates_passed:
            mark = "gate failed"
        self.progress.console.print(f"  {result.name}: {mark} in {result.seconds:.1f} s")
        self.progress.advance(self.task)
        self._describe()
