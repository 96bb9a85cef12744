"""Shared stage machinery: the run context, cache check and artefact paths.

A stage function takes a :class:`StageContext`, reads its input artefacts, calls the
numerical core and writes exactly one artefact. Nothing else touches files.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.text import Text

from rotorid import artefacts
from rotorid.config import Config, section_hash, to_problem
from rotorid.progress import console, markup
from rotorid.spec import Problem


@dataclass(frozen=True)
class StageContext:
    """What every stage receives from the CLI."""

    config: Config
    config_path: Path
    workdir: Path
    force: bool = False
    quiet: bool = False
    _problem: list[Problem] = field(default_factory=list, repr=False)

    @property
    def problem(self) -> Problem:
        """The frozen numerical problem (converted once)."""
        if not self._problem:
            self._problem.append(to_problem(self.config))
        return self._problem[0]

    def path(self, name: str) -> Path:
        """Path of an artefact in the work directory."""
        return self.workdir / name

    def say(self, message: str | Text) -> None:
        """Print a status line unless quiet (rich markup, or :func:`rotorid.progress.markup`)."""
        if not self.quiet:
            console.print(message)


@dataclass(frozen=True)
class StageOutcome:
    """What a stage did: ``ran`` or ``skipped`` (up to date), and its artefact."""

    stage: str
    path: Path
    ran: bool
    wall_seconds: float


def run_cached(
    ctx: StageContext,
    *,
    stage: str,
    schema_version: int,
    output: Path,
    inputs: Mapping[str, Path],
    compute: Callable[[], tuple[Mapping[str, Any], Mapping[str, Any]]],
    layout: str | None = None,
) -> StageOutcome:
    """Run ``compute`` unless ``output`` is up to date, then write it atomically.

    ``compute`` returns ``(datasets, attrs)`` for :func:`rotorid.artefacts.write_artefact`.
    Input artefacts are checked (one clear line if missing or foreign) by the caller before.
    """
    fmt = {"layout": layout} if layout else {}
    chash = section_hash(ctx.config, stage, **fmt)
    label = f"{stage}" + (f" [{layout}]" if layout else "")
    if not ctx.force and artefacts.is_up_to_date(output, stage, schema_version, chash, inputs):
        prov = artefacts.read_provenance(output, stage, schema_version)
        ctx.say(markup("[green]✓[/] {}: up to date ({})", label, output))
        return StageOutcome(stage, output, False, prov.wall_seconds)
    t0 = time.perf_counter()
    datasets, attrs = compute()
    wall = time.perf_counter() - t0
    artefacts.write_artefact(
        output,
        stage=stage,
        schema_version=schema_version,
        config_hash=chash,
        inputs=inputs,
        datasets=datasets,
        attrs=attrs,
        wall_seconds=wall,
    )
    ctx.say(markup("[green]✓[/] {}: wrote {} in {:.1f} s", label, output, wall))
    return StageOutcome(stage, output, True, wall)
