"""`rotorid modes` end to end: the artefact, its cache, the table and bad input (issue 17)."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from rotorid.cli import app
from tests.conftest import ROOT

pytest.importorskip("exudyn")
runner = CliRunner()


def test_modes_writes_a_cached_artefact_and_prints_the_table(tmp_path):
    # the hingeless config with a smaller converged reference than its 25 nodes (test time)
    text = (ROOT / "configs" / "hingeless.yaml").read_text()
    assert "reference_nodes: 25" in text
    cfg = str(tmp_path / "hingeless9.yaml")
    (tmp_path / "hingeless9.yaml").write_text(text.replace("reference_nodes: 25",
                                                           "reference_nodes: 9"))
    args = ["modes", "--config", cfg, "--workdir", str(tmp_path), "--rpm-range", "0:60:3"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "flap1" in res.stdout and "lag1" in res.stdout
    assert "converged reference 9 nodes" in res.stdout
    path = tmp_path / "modes.h5"
    from rotorid.artefacts import read_datasets
    from rotorid.stages.modes import SCHEMA_VERSION

    d = read_datasets(path, "modes", SCHEMA_VERSION)
    np.testing.assert_allclose(d["rpm"], [0.0, 30.0, 60.0])
    f = d["user_model/natural_frequency"]
    assert f.shape == (3, 12)
    # centrifugal stiffening: the first flap frequency rises with the speed
    lab = d["user_model/label"]
    flap1 = [f[i][list(lab[i]).index("flap1")] for i in range(3)]
    assert flap1[0] < flap1[1] < flap1[2]
    # the converged reference beside the configured one: its second flap mode lower (the
    # linear beam elements converge from above), the first within 1 %
    op = {m: (list(d[f"{m}/operating/label"]), d[f"{m}/operating/natural_frequency"])
          for m in ("reference", "reference_converged")}
    hz = {m: {k: f[lab.index(k)] for k in ("flap1", "flap2")} for m, (lab, f) in op.items()}
    assert hz["reference_converged"]["flap2"] < 0.95 * hz["reference"]["flap2"]
    np.testing.assert_allclose(hz["reference_converged"]["flap1"], hz["reference"]["flap1"],
                               rtol=1e-2)
    from rotorid.artefacts import read_provenance

    assert read_provenance(path, "modes", SCHEMA_VERSION).extra["reference_converged_nodes"] == 9
    with h5py.File(path, "r") as fh:  # netCDF dimensions are attached
        ds = fh["reference/natural_frequency"]
        assert [dim[0].name.rsplit("/", 1)[-1] for dim in ds.dims] == ["rpm", "mode"]
        assert ds.attrs["units"] == "Hz"
    again = runner.invoke(app, args)
    assert again.exit_code == 0
    assert "up to date" in again.output
    # another range is another cache key: recomputed
    other = runner.invoke(app, args[:-1] + ["0:60:2"])
    assert other.exit_code == 0 and "wrote" in other.output


@pytest.mark.parametrize("bad", ["0:120", "a:b:3", "100:50:3", "0:60:0"])
def test_bad_rpm_range_is_refused_with_exit_2(tmp_path, bad):
    res = runner.invoke(app, ["modes", "--config", str(ROOT / "configs" / "smoke.yaml"),
                              "--workdir", str(tmp_path), "--rpm-range", bad])
    assert res.exit_code == 2
    assert "--rpm-range" in res.output
    assert not (tmp_path / "modes.h5").exists()


def test_report_reads_the_modes_schema_the_stage_writes():
    from rotorid.report.inputs import SCHEMA_VERSIONS
    from rotorid.stages.modes import SCHEMA_VERSION

    assert SCHEMA_VERSIONS["modes"] == SCHEMA_VERSION


def test_report_fan_and_shapes_from_modes_h5(tmp_path):
    from rotorid.report.modes import load_modes, mode_shape_figure, modes_figures, modes_metrics
    from rotorid.report.style import ReportStyle

    res = runner.invoke(app, ["modes", "--config", str(ROOT / "configs" / "paper.yaml"),
                              "--workdir", str(tmp_path), "--rpm-range", "30:90:3", "--quiet"])
    assert res.exit_code == 0, res.output
    data = load_modes(tmp_path)
    hz = modes_metrics(data)["modes_hz"]
    # the articulated rotor's flap hinge mode at 60 rpm: about 1.1/rev in both models
    for model in ("reference", "user_model"):
        assert 1.0 < hz[model]["flap1"] < 1.25, hz
        assert hz[model]["flap1"] < hz[model]["flap2"]
    figs = modes_figures(data, ReportStyle(dpi=50), tmp_path / "figures")
    assert [f.path.name for f in figs] == ["modes_fan.png", "modes_shapes.png"]
    assert all(f.path.stat().st_size > 1000 for f in figs)
    # the shapes start at the clamped or hinged root: flap amplitude grows to the tip
    fig = mode_shape_figure(data, ReportStyle(dpi=50))
    y = fig.axes[0].lines[0].get_ydata()
    assert abs(y[-1]) == pytest.approx(1.0) and abs(y[0]) < 0.2


def test_aerodynamic_modes_in_forward_flight_are_refused(tmp_path):
    from rotorid.config import ConfigError, load_config
    from rotorid.stages.base import StageContext
    from rotorid.stages.modes import modes_stage

    path = ROOT / "configs" / "paper.yaml"
    cfg = load_config(path)
    # (built past the validator: forward flight is issue 13's, in another branch)
    cfg = cfg.model_copy(update={
        "flight": cfg.flight.model_copy(update={"advance_ratio": 0.2}),
        "modes": cfg.modes.model_copy(update={"aerodynamics": True})})
    ctx = StageContext(config=cfg, config_path=path, workdir=tmp_path, quiet=True)
    with pytest.raises(ConfigError, match="modes.aerodynamics"):
        modes_stage(ctx)
    assert not (tmp_path / "modes.h5").exists()
