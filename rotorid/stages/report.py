"""Stage ``report``: figures 6-16, ``metrics.json`` and ``index.html`` from the artefacts.

The report is the one place where estimates meet the reference truth. It is cheap and
always rebuilt; it never reruns a solver.
"""

from __future__ import annotations

import time
from pathlib import Path

from rotorid.progress import markup
from rotorid.report.build import ReportResult, build_report
from rotorid.report.figures import ReportStyle
from rotorid.stages.base import StageContext

REPORT_DIR = "report"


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
        layouts=layouts,
    )
    ctx.say(markup("[green]✓[/] report: {} ({} figures) in {:.1f} s", res.index,
                   len(res.figures), time.perf_counter() - t0))
    return res
