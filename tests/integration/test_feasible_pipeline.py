"""`rotorid run` end to end on a strain-gauge + accelerometer layout (issue 12): the
estimate stage filters station channels, writes per-channel units and the observability
group, and the report grades the layout like the kinematic ones."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from rotorid.cli import app
from tests.conftest import ROOT

pytestmark = pytest.mark.exudyn
pytest.importorskip("exudyn")

runner = CliRunner()

LAYOUT = [
    {"quantity": "strain", "direction": "flap", "radius": 1.5},
    {"quantity": "strain", "direction": "flap", "radius": 4.0},
    {"quantity": "strain", "direction": "lag", "radius": 3.0},
    {"quantity": "acceleration", "direction": "normal", "radius": 6.0},
]


def test_run_on_feasible_sensors(tmp_path):
    cfg = yaml.safe_load((ROOT / "configs" / "smoke.yaml").read_text())
    cfg["simulation"].update(duration=0.3, gravity_ramp=0.1, aero_ramp=0.1)
    cfg["sensors"]["layouts"] = {"feasible": LAYOUT}
    path = tmp_path / "feasible.yaml"
    path.write_text(yaml.safe_dump(cfg))
    res = runner.invoke(app, ["run", "--config", str(path), "--workdir", str(tmp_path),
                              "--quiet"])
    assert res.exit_code == 0, res.output
    with h5py.File(tmp_path / "estimate_feasible.h5", "r") as f:
        units = [u.decode() if isinstance(u, bytes) else str(u)
                 for u in f["channels/units"][()]]
        assert units == ["1", "1", "1", "m/s2"] * 2
        meas = f["channels/measured"][1:]
        post = f["channels/estimated"][1:]
        assert f["observability/target_weak_energy"].shape == f["observability/target_names"].shape
        assert f["observability/weak_energy"].shape == f["observability/state_names"].shape
    # the posterior accelerations follow the measurements to within the noise; the strains
    # to 50 microstrain only: in the first 0.3 s the reference rings axially
    # after the spin-up (~150 Hz, docs/sensors.md), which the user model's damped axial
    # springs do not (the 12 s paper runs agree to the noise, docs/results.md)
    rms = np.sqrt(np.mean((post - meas) ** 2, axis=0))
    assert np.all(rms[[3, 7]] < 2 * 0.5)
    assert np.all(rms[[0, 1, 2, 4, 5, 6]] < 5e-5)
    assert np.all(rms[[0, 1, 2, 4, 5, 6]] > 0.0)
    metrics = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert np.isfinite(metrics["lift_reconstructed_rel_error_pct"]["feasible"])
