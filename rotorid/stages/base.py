"""Shared stage machinery: the run context, cache check, provenance chain and artefact paths.

A stage function takes a :class:`StageContext`, reads its input artefacts, calls the
numerical core and writes exactly one artefact. Nothing else touches files.

The provenance chain: every artefact stores the config sections its stage read
(:func:`rotorid.config.section_values`); a stage refuses an input made from other values
of the sections they share (:func:`check_sections`), naming the fields, so that e.g. an
estimate at 66 rpm is never run on a reference simulated at 60 rpm.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.text import Text

from rotorid import artefacts
from rotorid.config import (
    ABSENT,
    Config,
    config_yaml,
    section_differences,
    section_hash,
    section_values,
    to_problem,
)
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
    #: Worker processes for the independent parts of a stage or run (None: the usable
    #: cores, as ``rotorid run``; 1: everything in this process). See
    #: :mod:`rotorid.parallel`.
    jobs: int | None = 1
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


def _short(value: Any) -> str:
    text = "absent" if value == ABSENT else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def describe_differences(diffs: list[tuple[str, Any, Any]], there: str, here: str) -> str:
    """``flight.rotor_speed_rpm: 60.0 in reference.h5, 66.0 in x.yaml (and 2 more: a, b)``."""
    shown = "; ".join(f"{k}: {_short(a)} in {there}, {_short(b)} in {here}"
                      for k, a, b in diffs[:2])
    more = diffs[2:]
    if more:
        names = ", ".join(k for k, _, _ in more[:4]) + (", ..." if len(more) > 4 else "")
        shown += f" (and {len(more)} more: {names})"
    return shown


def check_sections(
    ctx: StageContext,
    stage: str,
    path: Path,
    prov: artefacts.Provenance,
    remedy: str,
    layout: str | None = None,
) -> None:
    """Refuse an input artefact made from other values of the sections ``stage`` shares.

    Parameters
    ----------
    stage : the stage about to use the artefact (its config reads decide what is shared).
    path, prov : the input artefact and its provenance.
    remedy : what to run instead, for the message.

    Raises
    ------
    ProvenanceError
        One line naming the artefact, the differing fields with both values, and ``remedy``.
    """
    fmt = {"layout": layout} if layout else {}
    if not prov.sections:
        raise artefacts.ProvenanceError(
            f"{path.name} records no config sections, so it cannot be checked against "
            f"{ctx.config_path}; {remedy}"
        )
    diffs = section_differences(prov.sections, ctx.config, stage, **fmt)
    if diffs:
        raise artefacts.ProvenanceError(
            f"{path.name} was made with other config values than {ctx.config_path} for "
            f"what {stage} shares with it: "
            f"{describe_differences(diffs, path.name, str(ctx.config_path))}; {remedy}"
        )


def run_cached(
    ctx: StageContext,
    *,
    stage: str,
    schema_version: int,
    output: Path,
    inputs: Mapping[str, Path],
    compute: Callable[[], tuple[Mapping[str, Any], Mapping[str, Any]]],
    layout: str | None = None,
    summary_drop: tuple[str, ...] = (),
) -> StageOutcome:
    """Run ``compute`` unless ``output`` is up to date, then write it atomically.

    ``compute`` returns ``(datasets, attrs)`` for :func:`rotorid.artefacts.write_artefact`.
    The config's ``output`` section selects what is written (:func:`rotorid.artefacts.
    select_store`; ``summary_drop``: the stage's datasets a summary store leaves out), and
    the full validated config is stored as YAML text in the root attribute ``config_yaml``.
    Input artefacts are checked (one clear line if missing, foreign or made from other
    shared config sections, :func:`check_sections`) by the caller before. An output that
    fails its checksums is reported (even with ``--quiet``) and rebuilt.
    """
    fmt = {"layout": layout} if layout else {}
    chash = section_hash(ctx.config, stage, **fmt)
    label = f"{stage}" + (f" [{layout}]" if layout else "")
    fresh = artefacts.Freshness(False)
    if not ctx.force:
        fresh = artefacts.freshness(output, stage, schema_version, chash, inputs, layout)
    if fresh.up_to_date and fresh.provenance is not None:
        ctx.say(markup("[green]✓[/] {}: up to date ({})", label, output))
        return StageOutcome(stage, output, False, fresh.provenance.wall_seconds)
    if fresh.damaged:
        console.print(markup("[bold yellow]warning[/]: {}; rebuilding it now", fresh.reason),
                      soft_wrap=True)
    t0 = time.perf_counter()
    datasets, attrs = compute()
    out = ctx.config.output
    datasets = artefacts.select_store(
        datasets, store=out.store, float32=out.float32, summary_drop=summary_drop
    )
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
        config_sections=section_values(ctx.config, stage, **fmt),
        config_yaml=config_yaml(ctx.config),
    )
    ctx.say(markup("[green]✓[/] {}: wrote {} in {:.1f} s", label, output, wall))
    return StageOutcome(stage, output, True, wall)
