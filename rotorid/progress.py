"""The terminal: results on stdout, progress, status and errors on stderr.

:data:`results` (stdout) carries what a command answers: the metrics table, the report
path, a validation verdict; a script can capture it while the status lines and progress
bars on :data:`console` (stderr) go to the terminal. ``--quiet`` silences status and
progress, never results or errors.

Any text that comes from the user (a path, a layout name, a config value) is printed
through :func:`markup` or as a :class:`rich.text.Text`, never spliced into rich markup
as is: a work directory called ``runs[/b]`` must print as it is, not crash the line.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

#: Status lines, progress bars and errors.
console = Console(stderr=True)
#: Results (a command's answer): stdout.
results = Console(soft_wrap=True)


def markup(template: str, *args: object) -> str:
    """``template.format(*args)`` with every argument but numbers escaped for rich markup.

    ``markup("[green]✓[/] wrote {}", "runs[/b]/x.csv")`` prints the path as it is.
    """
    return template.format(*(a if isinstance(a, (int, float)) else escape(str(a)) for a in args))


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
        task = bar.add_task(escape(description), total=total)
        stride = max(1, total // 200)

        def advance_to(k: int) -> None:
            if k % stride == 0 or k >= total:
                bar.update(task, completed=k)

        yield advance_to
        bar.update(task, completed=total)
