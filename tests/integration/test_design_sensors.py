"""``rotorid design-sensors`` end to end: validation, the design, the Monte Carlo check."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from rotorid.cli import app
from rotorid.config import load_config, parse_config, read_yaml, to_problem
from tests.conftest import ROOT
from tests.integration.study_helpers import TINY

runner = CliRunner()

CANDIDATES = [
    {"quantity": "strain", "directions": ["flap"], "radii": [1.5, 3.0, 5.0]},
    {"quantity": "position", "directions": ["z"], "frame": "fixed", "bodies": ["elem3", "elem4"]},
]


def _design(tmp_path, **over) -> object:
    data = {"base": str(ROOT / "configs" / "smoke.yaml"), "k": [2, 3],
            "candidates": CANDIDATES,
            "verify": {"draws": 1, "seed": 1, "compare": ["table2"], "set": dict(TINY)}}
    data.update(over)
    p = tmp_path / "design.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


@pytest.mark.parametrize(("over", "field"), [
    ({"kk": [2]}, "kk"),
    ({"k": [2, 2]}, "<root>"),
    ({"k": [1], "candidates": [{"quantity": "strain", "directions": ["flap"],
                                "bodies": ["elem1"]}]}, "candidates.0"),
    ({"k": [1], "candidates": [{"quantity": "position", "directions": ["x"], "frame": "fixed",
                                "bodies": ["elem4"]}]}, "candidates.0"),
    ({"k": [1], "candidates": [{"quantity": "strain", "directions": ["flap"],
                                "radii": [99.0]}]}, "candidates.0"),
    ({"verify": {"compare": ["nope"]}}, "verify.compare.0"),
    ({"k": [9]}, "k"),
])
def test_bad_design_file_exits_2_naming_the_field(tmp_path, over, field):
    p = _design(tmp_path, **over)
    res = runner.invoke(app, ["design-sensors", "--design", str(p), "-w", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert field in res.output
    assert "invalid design" in res.output
    assert not (tmp_path / "o").exists()


def test_forward_flight_base_is_refused(tmp_path):
    p = _design(tmp_path, base=str(ROOT / "configs" / "forward.yaml"))
    res = runner.invoke(app, ["design-sensors", "--design", str(p), "-w", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert "flight.advance_ratio" in res.output
    assert not (tmp_path / "o").exists()


def test_design_then_verify_on_the_study_engine(tmp_path):
    p = _design(tmp_path)
    out = tmp_path / "out"
    res = runner.invoke(app, ["design-sensors", "--design", str(p), "-w", str(out),
                              "--workers", "0", "--quiet"])
    assert res.exit_code == 0, res.output
    result = json.loads((out / "design.json").read_text())
    d2, d3 = result["designs"]["design_k2"], result["designs"]["design_k3"]
    # a sensor more never worsens the criterion
    assert d3["criterion"] <= d2["criterion"] + 1e-12
    assert d2["detectable"] and d3["detectable"]
    assert result["steady_state"]["residual"] < 1e-9
    # the layouts paste into the base config as they are
    pasted = read_yaml(out / "layouts.yaml")["sensors"]["layouts"]
    data = load_config(ROOT / "configs" / "smoke.yaml").model_dump(mode="json")
    data["sensors"]["layouts"].update(pasted)
    pb = to_problem(parse_config(data))
    assert len(pb.layout("design_k3").sensors) == 3
    # the check ran through the study engine: a row per noise draw, every layout
    ver = result["verify"]["layouts"]
    for lay in ("design_k2", "design_k3", "table2"):
        assert ver[lay]["lift_reconstructed_rel_error_pct"]["n"] == 1
        assert np.isfinite(ver[lay]["lift_reconstructed_rel_error_pct"]["median"])
    assert ver["_failed"] == 0
    study = read_yaml(out / "verify.yaml")
    assert study["layouts"] == ["design_k2", "design_k3", "table2"]
    assert (out / "verify" / "study.csv").is_file()
