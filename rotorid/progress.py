"""Rich progress bars for long loops (off with ``--quiet`` and when not on a terminal)."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

console = Console(stderr=True)


def _enabled(quiet: bool) -> bool:
    return not quiet and sys.stderr.isatty()


@contextmanager
def progress_bar(description: str, total: int, quiet: bool = False) -> Iterator[Callable[[int], None]]:
    """Yield ``advance_to(k)``: a callable the numerical loop calls with the current step.

    The loop itself stays I/O-free: it only receives this callable.
    """
    if not _enabled(quiet):
        yield lambda k: None
        return
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("elapsed"),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    ) as bar:
        task = bar.add_task(description, total=total)
        stride = max(1, total // 200)

        def advance_to(k: int) -> None:
            if k % stride == 0 or k >= total:
                bar.update(task, completed=k)

        yield advance_to
        bar.update(task, completed=total)
