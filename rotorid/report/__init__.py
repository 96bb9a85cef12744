"""The report stage's core: metrics, the seed's Figs. 6-16, the per-layout checks and
``index.html``, for any layout names and sensor kinds.

Modules: ``inputs`` (reading the artefacts), ``metrics`` (the numbers), ``channels`` (what
a channel name says), ``style`` (colours, blade markers, saving), ``figures`` (the seed's
figures and the assembly of every figure), ``diagnostics`` (sensor signals, NIS,
innovations, hinge angles), ``planform`` (layout drawings), ``measured`` (the report of
your own measurements), ``html`` and ``build``.

This is the only place where estimates meet the reference's truth (house rule).
"""

from rotorid.report.build import ReportResult, build_report, metrics_table
from rotorid.report.figures import ReportStyle
from rotorid.report.inputs import SCHEMA_VERSIONS, ReportInputs, load_inputs
from rotorid.report.metrics import METRIC_KEYS, MetricError, compute_metrics

__all__ = [
    "METRIC_KEYS",
    "SCHEMA_VERSIONS",
    "MetricError",
    "ReportInputs",
    "ReportResult",
    "ReportStyle",
    "build_report",
    "compute_metrics",
    "load_inputs",
    "metrics_table",
]
