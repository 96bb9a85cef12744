"""Stage ``report``: figures, ``metrics.json`` and ``index.html`` from the artefacts.

The report is the one place where estimates meet the reference truth. It is cheap and
always rebuilt; it never reruns a solver. Layouts are reported in the config's order (the
first two play the seed's Table 2 and Table 3 figures), then any other estimate present.
"""

from __future__ import annotations

import time
from pathlib import Path

from rotorid.report.build import ReportResult, build_report
from rotorid.report.figures import ReportStyle
from rotorid.report.inputs import discover_layouts
from rotorid.report.planform import planform_from_rotor
from rotorid.stages.base import StageContext

REPORT_DIR = "report"


def _layout_order(ctx: StageContext) -> list[str]:
    found = set(discover_layouts(ctx.workdir))
    ordered = [lay.name for lay in ctx.problem.layouts if lay.name in found]
    return ordered + sorted(found - set(ordered))


def report_stage(ctx: StageContext, layouts: list[str] | None = None) -> ReportResult:
    """Build ``<workdir>/report/`` (atomically replacing the previous one)."""
    t0 = time.perf_counter()
    config_yaml = Path(ctx.config_path).read_text(encoding="utf-8")
    res = build_report(
        ctx.workdir,
        ctx.path(REPORT_DIR),
        config_yaml,
        ReportStyle(**ctx.config.report.model_dump()),
        omega=ctx.problem.rotor.omega,
        layouts=layouts or _layout_order(ctx),
        planform=planform_from_rotor(ctx.problem.rotor),
    )
    ctx.say(
        f"[green]✓[/] report: {res.index} ({len(res.figures)} figures) "
        f"in {time.perf_counter() - t0:.1f} s"
    )
    return res
