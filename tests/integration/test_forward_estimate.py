"""The estimate stage in forward flight (issue 14), end to end on a short run: the filter
follows the reference's recorded pitch controls (``sensors/controls``) with a tilted shaft,
and its hinge angles and out-of-plane body velocities match the reference's truth (read
here, in the test, never by the estimator)."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from rotorid.cli import app
from rotorid.config import read_yaml
from tests.conftest import ROOT

runner = CliRunner()

#: Measured on this case: largest hinge-angle error 1.5e-3 rad (table3), 1.1e-2 rad
#: (gauges_accel: the rigid lag angle is weakly observable and still converging after 1 s);
#: RMS error of the out-of-plane body velocities 1.4 %, 7.1 %. The same run in hover (mu 0,
#: no tilt, no cyclic, uniform inflow) gives 1.4e-3 rad, 1.1e-2 rad, 2.6 %, 6.3 %: forward
#: flight costs the filter nothing measurable here. Bounds: about twice the measured values.
HINGE_BOUND_RAD = {"table3": 3e-3, "gauges_accel": 2e-2}
VELOCITY_BOUND_PCT = {"table3": 3.0, "gauges_accel": 12.0}


@pytest.fixture(scope="module")
def forward_run(tmp_path_factory):
    """configs/forward.yaml shortened: 1 s, a fixed cyclic and a 4 deg shaft tilt (the trim
    would only start after the run), table3 and gauges_accel."""
    tmp = tmp_path_factory.mktemp("fwd")
    data = read_yaml(ROOT / "configs" / "forward.yaml")
    data["flight"].update({"trim": None, "shaft_tilt_deg": 4.0,
                           "cyclic_deg": {"cos": 0.5, "sin": -2.0}})
    data["simulation"].update({"duration": 1.0, "gravity_ramp": 0.25, "aero_ramp": 0.25})
    data["sensors"]["layouts"] = {k: v for k, v in data["sensors"]["layouts"].items()
                                  if k in ("table3", "gauges_accel")}
    data["filter"]["dummy_measurements"] = False
    cfg = tmp / "fwd.yaml"
    cfg.write_text(yaml.safe_dump(data, sort_keys=False))
    wd = tmp / "wd"
    res = runner.invoke(app, ["simulate-reference", "--config", str(cfg), "--workdir", str(wd),
                              "--quiet"])
    assert res.exit_code == 0, res.output
    for lay in ("table3", "gauges_accel"):
        res = runner.invoke(app, ["estimate", "--config", str(cfg), "--workdir", str(wd),
                                  "--layout", lay, "--quiet"])
        assert res.exit_code == 0, res.output
    return cfg, wd


def _last_rev(t):
    return t > t[-1] - 0.5  # s: the last half revolution, after the ramps


@pytest.mark.parametrize("layout", ["table3", "gauges_accel"])
def test_forward_estimate_tracks_the_reference(forward_run, layout):
    """Over the last half revolution: the largest hinge-angle error and the RMS error of the
    out-of-plane (hub-rotating i3) body-centre velocities relative to their RMS."""
    _, wd = forward_run
    with h5py.File(wd / "reference.h5") as f:
        t = f["time"][()]
        ctrl = f["sensors/controls"][()]
        h_ref = f["aero/hinge_angles"][()]
        names = [n.decode() for n in f["aero/hinge_names"][()]]
        r_nodes = f["aero/nodes/radius"][()]
        v_nodes = f["aero/nodes/velocity_rotating"][()][..., 2]
    with h5py.File(wd / f"estimate_{layout}.h5") as f:
        h_est = f["hinge_angles"][()]
        est_names = [n.decode() for n in f["hinge"][()]]
        np.testing.assert_array_equal(f["controls"][()], ctrl)  # the recorded controls
        r_b = f["bodies/radius"][()]
        v_est = f["bodies/velocity_rotating"][()][..., 2]
        extra = json.loads(f.attrs["extra"])
    assert extra["controls_source"] == "reference.h5 sensors/controls"
    sel = _last_rev(t)
    worst = max(float(np.max(np.abs(h_est[sel][..., est_names.index(n)]
                                    - h_ref[sel][..., names.index(n)])))
                for n in ("flap", "lag"))
    v_ref = np.stack([[np.interp(r_b, r_nodes, v_nodes[k, b]) for b in range(2)]
                      for k in np.flatnonzero(sel)])
    rel = 100 * np.sqrt(np.mean((v_est[sel] - v_ref) ** 2)) / np.sqrt(np.mean(v_ref**2))
    print(f"{layout}: hinge error {worst:.2e} rad, velocity i3 RMS error {rel:.2f} %")
    assert worst < HINGE_BOUND_RAD[layout]
    assert rel < VELOCITY_BOUND_PCT[layout]


def test_exported_record_carries_the_controls_and_gives_the_same_estimate(forward_run,
                                                                          tmp_path):
    """`rotorid measurements export` writes the recorded controls in forward flight; the
    estimate from that CSV (no reference in its work directory) equals the one from
    reference.h5. Without the control columns it warns and holds the config's controls."""
    cfg, wd = forward_run
    csv_path = tmp_path / "rig.csv"
    res = runner.invoke(app, ["measurements", "export", str(csv_path), "--config", str(cfg),
                              "--workdir", str(wd), "--layout", "table3"])
    assert res.exit_code == 0, res.output
    header = next(ln for ln in csv_path.read_text().splitlines() if not ln.startswith("#"))
    assert header.split(",")[-3:] == ["theta0", "theta1c", "theta1s"]
    own = tmp_path / "own"
    res = runner.invoke(app, ["estimate", "--layout", "table3", "--config", str(cfg),
                              "--workdir", str(own), "--measurements", str(csv_path), "--quiet"])
    assert res.exit_code == 0, res.output
    with h5py.File(own / "estimate_table3.h5") as a, h5py.File(wd / "estimate_table3.h5") as b:
        np.testing.assert_array_equal(a["p"][()], b["p"][()])
        np.testing.assert_array_equal(a["controls"][()], b["controls"][()])
        assert json.loads(a.attrs["extra"])["controls_source"] == "record"
    lines = csv_path.read_text().splitlines()
    cut = [",".join(ln.split(",")[:-3]) if not ln.startswith("#") else ln for ln in lines]
    bare = tmp_path / "bare.csv"
    bare.write_text("\n".join(cut) + "\n")
    res = runner.invoke(app, ["estimate", "--layout", "table3", "--config", str(cfg),
                              "--workdir", str(tmp_path / "bare"), "--measurements", str(bare)])
    assert res.exit_code == 0, res.output
    assert "no pitch controls" in " ".join(res.output.split())
