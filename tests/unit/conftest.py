"""Fixtures shared by the report tests (one full report build per session)."""

from __future__ import annotations

import pytest

from rotorid.report.build import build_report
from rotorid.report.figures import ReportStyle
from tests.unit import report_fixtures as fx

REPORT_STYLE = ReportStyle(dpi=40, reference_color="black", estimate_color="tab:red",
                           user_model_color="tab:blue")
#: Layout names that assume nothing: rigC carries strain, moment and acceleration channels.
RIG_LAYOUTS = ("rigA", "rigB", "rigC")
#: Observability warnings of the rig's estimates (rigC records none: "not recorded").
RIG_WARNINGS = {"rigA": ["augmented system is poorly observable: <script>alert(1)</script> "
                         "& elem1.z"], "rigB": []}


@pytest.fixture(scope="session")
def rig_report(tmp_path_factory):
    """``(root, out, result, knobs)`` of a report on three layouts named rigA, rigB, rigC."""
    root = tmp_path_factory.mktemp("rig")
    knobs = fx.write_workdir(root / "work", layouts=RIG_LAYOUTS, station_layouts=("rigC",),
                             warnings=RIG_WARNINGS)
    out = root / "report"
    res = build_report(root / "work", out, fx.CONFIG_YAML, REPORT_STYLE, layouts=RIG_LAYOUTS)
    return root, out, res, knobs
