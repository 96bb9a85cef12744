"""The report stage's core: metrics, the seed's Figs. 6-16 and ``index.html``.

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
