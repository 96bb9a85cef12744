"""The lift and report stages refuse forward-flight configs (issue 14 lifts it; the estimate
stage runs in forward flight): exit 2, nothing written."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from rotorid.cli import app

runner = CliRunner()


@pytest.mark.parametrize(
    ("command", "flight", "inflow", "field"),
    [
        ("reconstruct-lift", {"advance_ratio": 0.2}, "uniform", "flight.advance_ratio"),
        ("report", {"cyclic_deg": {"cos": 0.0, "sin": -1.0}}, "uniform", "flight.cyclic_deg"),
        ("reconstruct-lift", {"shaft_tilt_deg": 3.0}, "uniform", "flight.shaft_tilt_deg"),
        ("reconstruct-lift", {}, "drees", "aero.inflow.model"),
        ("report", {"trim": {}}, "uniform", "flight.trim"),
        ("run", {"advance_ratio": 0.1}, "pitt_peters", "aero.inflow.model"),
    ],
)
def test_identification_refuses_forward_flight(paper_dict, write_config, tmp_path, command,
                                               flight, inflow, field):
    from rotorid import progress

    paper_dict["flight"].update(flight)
    paper_dict["aero"]["inflow"]["model"] = inflow
    path = write_config(paper_dict)
    wd = tmp_path / "wd"
    args = [command, "--config", str(path), "--workdir", str(wd), "--quiet"]
    if command in ("estimate", "reconstruct-lift"):
        args += ["--layout", "table2"]
    old = progress.console.width
    progress.console.width = 400  # one table row per line
    try:
        res = runner.invoke(app, args)
    finally:
        progress.console.width = old
    assert res.exit_code == 2, res.output
    assert field in res.output
    assert "identification in forward flight is not supported yet" in res.output
    assert "Traceback" not in res.output
    assert not wd.exists() or not any(wd.iterdir())
