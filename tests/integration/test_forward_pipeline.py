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


def _harmonic_amplitudes(psi: np.ndarray, values: np.ndarray, n: int = 2) -> np.ndarray:
    """Least-squares a0 + sum a_h cos(h psi) + b_h sin(h psi): amplitudes |a0|, hypot."""
    cols = [np.ones_like(psi)]
    for h in range(1, n + 1):
        cols += [np.cos(h * psi), np.sin(h * psi)]
    c = np.linalg.lstsq(np.stack(cols, axis=1), values, rcond=None)[0]
    return np.array([abs(c[0]), *(np.hypot(c[2 * h - 1], c[2 * h]) for h in range(1, n + 1))])


def test_a_forward_flight_record_gets_its_disk_azimuth_and_input_figures(forward_run, tmp_path):
    """Issue 14, "fix what users hit": the report of a user's record in forward flight shows
    the reconstructed disk, the lift against azimuth with its band and the inputs over a
    revolution, says what is missing (no reference lift), and reports the reconstruction's
    own harmonics (checked against an independent least-squares fit)."""
    wd, lay = forward_run
    cfg_path = next(wd.parent.glob("*.yaml"))
    cfg = read_yaml(cfg_path)
    cfg["report"]["figures"] = True
    path = tmp_path / "record.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    rec = tmp_path / "rec.csv"
    res = runner.invoke(app, ["measurements", "export", str(rec), "--layout", lay,
                              "--config", str(cfg_path), "--workdir", str(wd), "--quiet"])
    assert res.exit_code == 0, res.output
    own = tmp_path / "own"
    base = ["--config", str(path), "--workdir", str(own), "--quiet"]
    for cmd in (["estimate", "--layout", lay, "--measurements", str(rec)],
                ["reconstruct-lift", "--layout", lay], ["report"]):
        res = runner.invoke(app, [*cmd, *base])
        assert res.exit_code == 0, (cmd, res.output)
    page = (own / "report" / "index.html").read_text()
    for kind in ("lift_disk", "lift_azimuth", "inputs_azimuth"):
        assert f"figures/{kind}_{lay}.png" in page, kind
        assert (own / "report" / "figures" / f"{kind}_{lay}.png").stat().st_size > 10_000
    assert "No reference lift" in page and "Forward flight" in page
    m = json.loads((own / "report" / "metrics.json").read_text())
    for key in FORWARD_METRIC_KEYS:  # graded against a truth the record does not have
        assert key not in m, key
    amps = m["lift_harmonics_amplitude_N_per_m"][lay]
    d = artefacts.read_datasets(own / f"lift_{lay}.h5", "reconstruct-lift",
                                SCHEMA_VERSIONS["reconstruct-lift"],
                                ["time", "lift", "stations/radius"], layout=lay)
    t, r = d["time"], d["stations/radius"]
    om = cfg["flight"]["rotor_speed_rpm"] * np.pi / 30.0
    last = t > t[-1] - 2 * np.pi / om + 1e-12
    at = np.array([[np.interp(0.865 * r[-1], r, d["lift"][k, b]) for b in range(2)]
                   for k in np.flatnonzero(last)])
    want = np.mean([_harmonic_amplitudes(om * t[last] + np.pi * b, at[:, b])
                    for b in range(2)], axis=0)
    # the same least-squares problem solved two ways: round-off only
    np.testing.assert_allclose([amps[str(h)] for h in range(3)], want, rtol=1e-6, atol=1e-6)
    assert want[1] > 0.05 * want[0]  # a real 1/rev in forward flight (mu = 0.2)
