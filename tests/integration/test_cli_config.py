"""CLI end to end: config commands and bad-input behaviour."""

from __future__ import annotations

import json

import pytest
import yaml
from typer.testing import CliRunner

from rotorid import __version__
from rotorid.cli import app
from tests.conftest import ROOT

runner = CliRunner()


def test_version():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0
    assert __version__ in res.stdout


def test_show_fills_defaults():
    res = runner.invoke(app, ["config", "show", "--config", str(ROOT / "configs" / "smoke.yaml")])
    assert res.exit_code == 0, res.output
    shown = yaml.safe_load(res.stdout)
    assert shown["user_model"]["bodies_per_blade"] == 4
    assert shown["aero"]["inflow"]["max_iterations"] == 50  # a default filled in
    assert shown["simulation"]["duration"] == 3.0


def test_schema_is_json_schema():
    res = runner.invoke(app, ["config", "schema"])
    assert res.exit_code == 0
    schema = json.loads(res.stdout)
    assert "rotor" in schema["properties"]
    assert schema["additionalProperties"] is False


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d["blade"].__setitem__("EIyy", "stiff"), "blade.EIyy"),
        (lambda d: d["blade"].__setitem__("mass", 0.0), "blade.mass"),
        (lambda d: d.__setitem__("extra_section", {}), "extra_section"),
        (lambda d: d["sensors"]["layouts"]["table2"][0].__setitem__("body", "elem12"),
         "sensors.layouts.table2.0.body"),
    ],
)
def test_validate_bad_config_exits_2_and_names_field(paper_dict, write_config, mutate, field):
    mutate(paper_dict)
    path = write_config(paper_dict)
    res = runner.invoke(app, ["config", "validate", str(path)])
    assert res.exit_code == 2
    assert field in res.output
    assert "Traceback" not in res.output


def test_malformed_yaml_exits_2(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("rotor: {n_blades: 2\n")
    res = runner.invoke(app, ["config", "validate", str(p)])
    assert res.exit_code == 2
    assert "malformed YAML" in res.output
    assert "Traceback" not in res.output


def test_missing_config_exits_2(tmp_path):
    res = runner.invoke(app, ["config", "validate", str(tmp_path / "nope.yaml")])
    assert res.exit_code == 2
    assert "cannot read" in res.output


def test_missing_exudyn_is_one_clear_line(tmp_path, monkeypatch):
    """Without the reference engine the stage says how to install it, exit 1, no traceback."""
    import sys

    monkeypatch.setitem(sys.modules, "exudyn", None)  # import exudyn -> ImportError
    res = runner.invoke(
        app, ["simulate-reference", "--config", str(ROOT / "configs" / "smoke.yaml"),
              "--workdir", str(tmp_path / "wd")],
    )
    assert res.exit_code == 1
    assert "pip install exudyn" in res.output
    assert "Traceback" not in res.output
    assert not (tmp_path / "wd" / "reference.h5").exists()
