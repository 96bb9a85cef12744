"""A rig record end to end through the CLI: its own jittered time base and a rotor speed
swinging by 4 %, with a wrapped `azimuth` and a `rotor_speed` column."""

from __future__ import annotations

import json

import h5py
import numpy as np
from typer.testing import CliRunner

from rotorid.cli import app
from rotorid.config import load_problem
from rotorid.multibody.kinematics import hub_matrix
from rotorid.multibody.system import build_user_model
from tests.conftest import ROOT
from tests.unit.test_filter_timebase import _simulate, _varying_timebase

SMOKE = ROOT / "configs" / "smoke.yaml"


def test_estimate_follows_the_records_hub(tmp_path):
    pb = load_problem(SMOKE)
    tb = _varying_timebase(pb, 801, t0=37.0)
    x_true, ys = _simulate(pb, "table3", tb)
    names = [s.channel_name(b) for b in range(pb.rotor.n_blades)
             for s in pb.layout("table3").sensors]
    wrapped = np.angle(np.exp(1j * tb.psi))
    lines = ["# a rig run", "time,rotor_speed,azimuth," + ",".join(names)]
    lines += [",".join(repr(float(v)) for v in (tb.time[k], tb.omega[k], wrapped[k], *ys[k]))
              for k in range(tb.time.size)]
    rig = tmp_path / "rig.csv"
    rig.write_text("\n".join(lines) + "\n")
    wd = tmp_path / "wd"
    res = CliRunner().invoke(app, ["estimate", "--layout", "table3", "--config", str(SMOKE),
                                   "--workdir", str(wd), "--measurements", str(rig), "--quiet"])
    assert res.exit_code == 0, res.output
    with h5py.File(wd / "estimate_table3.h5") as f:
        extra = json.loads(f.attrs["extra"])
        np.testing.assert_array_equal(f["time"][()], tb.time)
        psi = f["hub/azimuth"][()]
        np.testing.assert_allclose(psi - psi[0], tb.psi - tb.psi[0], atol=1e-12)
        np.testing.assert_array_equal(f["hub/rotor_speed"][()], tb.omega)
        v_est = f["bodies/velocity_rotating"][()][:, :, 3, 1]
    assert extra["azimuth_source"] == "azimuth" and extra["t_start"] == 37.0
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    ov = um.n_q + um.v_index(3)
    v_true = np.array([[(hub_matrix(tb.psi[k] + np.pi * b).T @ x_true[k, b, ov:ov + 3])[1]
                        for b in range(2)] for k in range(tb.time.size)])
    assert np.abs(v_est[200:] - v_true[200:]).max() < 0.02


def test_estimate_places_the_hub_from_once_per_rev_pulses_and_speed(tmp_path):
    """The same kind of record with a once-per-revolution pulse (rising edge at azimuth 0)
    and the rotor speed instead of an azimuth: the estimate's azimuth is the true one (up
    to whole turns) to the pulse's sampling jitter."""
    pb = load_problem(SMOKE)
    tb = _varying_timebase(pb, 2201, t0=3.0, psi0=-0.3)
    _, ys = _simulate(pb, "table2", tb)
    names = [s.channel_name(b) for b in range(pb.rotor.n_blades)
             for s in pb.layout("table2").sensors]
    pulse = (np.mod(tb.psi, 2 * np.pi) < 0.2).astype(float)
    lines = ["time,once_per_rev,rotor_speed," + ",".join(names)]
    lines += [",".join(repr(float(v)) for v in (tb.time[k], pulse[k], tb.omega[k], *ys[k]))
              for k in range(tb.time.size)]
    rig = tmp_path / "rig.csv"
    rig.write_text("\n".join(lines) + "\n")
    wd = tmp_path / "wd"
    res = CliRunner().invoke(app, ["estimate", "--layout", "table2", "--config", str(SMOKE),
                                   "--workdir", str(wd), "--measurements", str(rig), "--quiet"])
    assert res.exit_code == 0, res.output
    with h5py.File(wd / "estimate_table2.h5") as f:
        extra = json.loads(f.attrs["extra"])
        psi = f["hub/azimuth"][()]
    assert extra["azimuth_source"] == "once_per_rev+rotor_speed"
    d = psi - tb.psi
    turns = np.round(np.median(d) / (2 * np.pi))
    h_max = np.diff(tb.time).max()
    assert np.abs(d - 2 * np.pi * turns).max() < pb.rotor.omega * 1.05 * h_max
