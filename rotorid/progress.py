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

import os
import re
import string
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
from rich.text import Text

#: Status lines, progress bars and errors.
console = Console(stderr=True)
#: Results (a command's answer): stdout.
results = Console(soft_wrap=True)


def markup(template: str, *args: object) -> Text:
    """``template.format(*args)`` as rich text: the template's markup applies, the
    arguments print exactly as they are.

    ``markup("[green]✓[/] wrote {}", "runs[/b]/x.csv")`` prints the path as it is. The
    arguments never pass through the markup parser (escaping them is not enough: rich
    reads a backslash before ``[`` as an escape wherever it stands).
    """
    skeleton: list[str] = []
    values: list[str] = []
    auto = iter(args)
    for literal, field, spec, conv in string.Formatter().parse(template):
        skeleton.append(literal)
        if field is None:
            continue
        value = next(auto) if field == "" else args[int(field)]
        if conv == "r":
            value = repr(value)
        elif conv:
            value = str(value)
        values.append(format(value, spec or ""))
        skeleton.append(f"\x00{len(values) - 1}\x00")
    rendered = Text.from_markup("".join(skeleton))
    out = Text()
    pos = 0
    for m in re.finditer("\x00([0-9]+)\x00", rendered.plain):
        out.append_text(rendered[pos : m.start()])
        value = Text(values[int(m[1])])
        for span in rendered[m.start() : m.end()].spans:  # the styles around the field
            value.stylize(span.style, 0, len(value))
        out.append_text(value)
        pos = m.end()
    out.append_text(rendered[pos:])
    return out


#: Set in worker processes (:mod:`rotorid.parallel`): several bars from several processes
#: would overwrite each other on one terminal; their status lines still print.
NO_BARS_ENV = "ROTORID_NO_PROGRESS_BARS"


def _enabled(quiet: bool) -> bool:
    return not quiet and sys.stderr.isatty() and not os.environ.get(NO_BARS_ENV)


def _columns(*extra: TextColumn) -> tuple:
    """The columns of every bar: description, bar, ``k/N``, ``extra``, elapsed, left.

    The description is printed without markup (it may hold user text: a layout name).
    """
    return (
        TextColumn("{task.description}", style="bold", markup=False),
        BarColumn(),
        MofNCompleteColumn(),
        *extra,
        TextColumn("elapsed"),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
    )


@contextmanager
def progress_bar(description: str, total: int, quiet: bool = False) -> Iterator[Callable[[int], None]]:
    """Yield ``advance_to(k)``: a callable the numerical loop calls with the current step.

    The loop itself stays I/O-free: it only receives this callable.
    """
    if not _enabled(quiet):
        yield lambda k: None
        return
    with Progress(*_columns(), console=console, transient=False) as bar:
        task = bar.add_task(description, total=total)
        stride = max(1, total // 200)

        def advance_to(k: int) -> None:
            if k % stride == 0 or k >= total:
                bar.update(task, completed=k)

        yield advance_to
        bar.update(task, completed=total)


@contextmanager
def variants_bar(total: int, quiet: bool = False) -> Iterator[Callable[[int, int, int], None]]:
    """Yield ``update(done, running, failed)``: a bar over a study's variants.

    ``done`` counts finished variants (failed ones included, and those an earlier run
    finished); ``running`` the variants the workers are running now.
    """
    if not _enabled(quiet):
        yield lambda done, running, failed: None
        return
    extra = (TextColumn("{task.fields[running]} running"),
             TextColumn("[red]{task.fields[failed]} failed"))
    with Progress(*_columns(*extra), console=console, transient=False) as bar:
        task = bar.add_task("variants", total=total, running=0, failed=0)

        def update(done: int, running: int, failed: int) -> None:
            bar.update(task, completed=done, running=running, failed=failed)

        yield update
