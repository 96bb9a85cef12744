"""Forward-flight report: the disk and harmonic metrics against closed forms, the figures.

The synthetic work directory (:mod:`tests.unit.report_fixtures`) has a reference lift
``L(r) (1 + 0.1 sin psi + 0.05 cos 2 psi)`` with ``L`` linear in ``r`` (so its
interpolation to the reconstruction's stations is exact) and, for the forward-flight
layouts, a reconstruction ``L(r) (a0 + 0.1 a1 sin psi + 0.05 a2 cos 2 psi)``: the 0, 1 and
2/rev amplitude errors are ``100 (a_h - 1)`` % and the disk RMS error has a closed form.
"""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.report.build import build_report
from rotorid.report.figures import FORWARD_FIGURE_KINDS
from rotorid.report.forward import FORWARD_METRIC_KEYS
from rotorid.report.metrics import METRIC_KEYS
from tests.unit import report_fixtures as fx
from tests.unit.conftest import REPORT_STYLE as STYLE

FORWARD = {"table2": (1.02, 0.96, 1.10)}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    wd = tmp_path_factory.mktemp("fwd")
    fx.write_workdir(wd, forward=FORWARD)
    return wd


@pytest.fixture(scope="module")
def report(workdir):
    return build_report(workdir, workdir / "report", fx.CONFIG_YAML, STYLE, omega=fx.OMEGA)


def test_forward_metrics_equal_the_closed_forms(report):
    m = report.metrics
    assert tuple(m) == (*METRIC_KEYS, *FORWARD_METRIC_KEYS)
    a0, a1, a2 = FORWARD["table2"]
    h = m["lift_harmonics_error_pct"]["table2"]
    # the fit is exact for these harmonics on a whole revolution of 100 samples
    np.testing.assert_allclose([h["0"], h["1"], h["2"]],
                               [100 * (a0 - 1), 100 * (a1 - 1), 100 * (a2 - 1)],
                               rtol=0, atol=1e-6)
    assert set(m["lift_disk_rms_error_pct"]) == {"table2"}  # table3 is a hover lift
    # RMS over psi of L (1 + 0.1 s + 0.05 c2) is L sqrt(1 + 0.01/2 + 0.0025/2) (orthogonal
    # harmonics over a whole revolution); the error is L sqrt(d0^2 + (0.1 d1)^2/2 + ...)
    r = fx.lift_station_radius()
    rs = fx.station_radius()
    r = r[(r >= rs[0]) & (r <= rs[-1])]
    L2 = np.mean(fx.reference_lift(r) ** 2)
    num = L2 * ((a0 - 1) ** 2 + (0.1 * (a1 - 1)) ** 2 / 2 + (0.05 * (a2 - 1)) ** 2 / 2)
    den = L2 * (1 + 0.01 / 2 + 0.0025 / 2)
    assert m["lift_disk_rms_error_pct"]["table2"] == pytest.approx(
        100 * np.sqrt(num / den), rel=1e-9)


def test_forward_figures_are_drawn_for_the_forward_layout_only(report):
    names = {p.name for p in report.figures}
    for kind in FORWARD_FIGURE_KINDS:
        assert any(n.startswith(kind) and n.endswith("_table2.png") for n in names), kind
        assert not any(n.startswith(kind) and n.endswith("_table3.png") for n in names), kind
    page = report.index.read_text(encoding="utf-8")
    assert "lift_disk_rms_error_pct" in page


def test_forward_band_metrics_grade_the_disk(workdir, report):
    """In forward flight lift_band_coverage / lift_band_sharpness and the lift rows of the
    calibration table are taken over the disk (last revolution, every blade, the
    reference's stations inside the reconstruction's range), computed here independently
    from the artefacts; the revolution-mean figures stay as *_mean (the hover layout keeps
    the revolution mean and has no *_mean key)."""
    from scipy.stats import norm

    from rotorid.report.inputs import load_inputs

    m = report.metrics
    inp = load_inputs(workdir)
    ref, lift = inp.reference, inp.lifts["table2"]
    t = lift.time
    last = t > t[-1] - 2.0 * np.pi / fx.OMEGA + 1e-12
    rs = ref.station_radius
    rs_in = (rs >= lift.station_radius[0]) & (rs <= lift.station_radius[-1])
    truth = ref.lift[last][..., rs_in]
    at = lambda a: np.apply_along_axis(  # noqa: E731
        lambda row: np.interp(rs[rs_in], lift.station_radius, row), -1, a[last])
    err, sd = at(lift.lift) - truth, at(lift.lift_std)
    for q in (50, 90, 95):
        cov = np.mean(np.abs(err) <= norm.ppf(0.5 + q / 200) * sd)
        assert m["coverage"][f"table2.lift.{q}"] == pytest.approx(cov, abs=1e-12)
    assert m["lift_band_coverage"]["table2"] == pytest.approx(m["coverage"]["table2.lift.95"])
    assert m["lift_band_sharpness"]["table2"] == pytest.approx(
        1.959963984540054 * np.mean(sd) / np.sqrt(np.mean(err**2)), rel=1e-9)
    # the revolution-mean band of the same layout is a different number, kept apart
    assert set(m["lift_band_coverage_mean"]) == {"table2"}
    assert m["lift_band_sharpness_mean"]["table2"] != pytest.approx(
        m["lift_band_sharpness"]["table2"], rel=1e-3)
    assert "table3" in m["lift_band_coverage"]
