"""Forward flight end to end on a smoke-size record: estimate -> reconstruct-lift -> report.

``configs/forward.yaml`` (mu = 0.2, Drees inflow) shortened to 1.5 s with the controls held
(no trim, a fixed cyclic), one layout, no figures: the identification stages take forward
flight, the lift artefact carries the reconstructed inflow and hub coefficients, and the
report's forward metrics are present and sane. The accuracy targets are measured on the
full record (docs/results.md), not here.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from rotorid import artefacts
from rotorid.cli import app
from rotorid.config import read_yaml
from rotorid.report.forward import FORWARD_METRIC_KEYS
from rotorid.report.inputs import SCHEMA_VERSIONS
from tests.conftest import ROOT

runner = CliRunner()


@pytest.fixture(scope="module")
def forward_run(tmp_path_factory):
    cfg = read_yaml(ROOT / "configs" / "forward.yaml")
    cfg["flight"]["trim"] = None
    cfg["flight"]["cyclic_deg"] = {"cos": 0.5, "sin": -1.0}
    cfg["simulation"].update({"duration": 1.5, "aero_ramp": 0.25, "gravity_ramp": 0.25})
    layouts = cfg["sensors"]["layouts"]
    name = "table3" if "table3" in layouts else next(iter(layouts))
    cfg["sensors"]["layouts"] = {name: layouts[name]}
    dummy = cfg["filter"].get("dummy_measurements")
    if isinstance(dummy, list):  # only the layouts kept
        cfg["filter"]["dummy_measurements"] = [x for x in dummy if x == name] or False
    cfg.setdefault("report", {})["figures"] = False
    tmp = tmp_path_factory.mktemp("forward")
    path = tmp / "forward_smoke.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    wd = tmp / "wd"
    base = ["--config", str(path), "--workdir", str(wd), "--quiet"]
    for cmd in (["simulate"], ["estimate", "--layout", name],
                ["reconstruct-lift", "--layout", name], ["report"]):
        res = runner.invoke(app, [*cmd, *base])
        assert res.exit_code == 0, (cmd, res.output)
    return wd, name


def test_forward_metrics_exist_and_are_sane(forward_run):
    wd, lay = forward_run
    m = json.loads((wd / "report" / "metrics.json").read_text())
    for key in FORWARD_METRIC_KEYS:  # per layout, or flat "<layout>.<input>.<h>" keys
        assert lay in m[key] or any(k.startswith(f"{lay}.") for k in m[key]), key
    disk = m["lift_disk_rms_error_pct"][lay]
    assert 0.0 < disk < 50.0  # a 1.5 s record: the filter has barely converged
    h = m["lift_harmonics_error_pct"][lay]
    assert set(h) == {"0", "1", "2"}
    assert all(np.isfinite(v) for v in h.values())
    assert abs(h["0"]) < 50.0


def test_lift_artefact_carries_the_forward_flight_reconstruction(forward_run):
    wd, lay = forward_run
    d = artefacts.read_datasets(wd / f"lift_{lay}.h5", "reconstruct-lift",
                                SCHEMA_VERSIONS["reconstruct-lift"],
                                ["forward/inflow", "forward/hub_coefficients", "forward/pitch",
                                 "forward/controls", "thrust", "time"], layout=lay)
    t = d["time"]
    late = t > t[-1] - 1.0  # the last revolution, after the ramps
    # the reconstructed mean inflow and thrust are those of a loaded rotor, C_T = T / q
    assert np.all(d["forward/inflow"][late, 0] > 0.0)
    pb = read_yaml(ROOT / "configs" / "forward.yaml")
    R = pb["rotor"]["radius"]
    om = pb["flight"]["rotor_speed_rpm"] * np.pi / 30.0
    q = pb["flight"]["air_density"] * np.pi * R**2 * (om * R) ** 2
    np.testing.assert_allclose(d["forward/hub_coefficients"][late, 0], d["thrust"][late] / q,
                               rtol=1e-9, atol=1e-12)
    # the pitch follows the known controls' cyclic: theta0 + 0.5 deg cos psi - 1 deg sin psi
    p = np.degrees(d["forward/pitch"][late])
    assert p.max() - p.min() == pytest.approx(2 * np.hypot(0.5, 1.0), rel=0.02)
