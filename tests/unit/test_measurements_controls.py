"""Optional pitch-control channels of a measurement record (forward flight, issue 14)."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from rotorid.measurements import (
    CONTROL_SIGNALS,
    MeasurementError,
    read_record,
    write_measurement_h5,
)

NAMES = ["blade0/elem3/position/z/fixed", "blade1/elem4/position/z/fixed"]


def _ctrl(n):
    t = np.arange(n) * 1e-3
    return np.stack([0.05 + 0.01 * t, 0.01 * np.cos(t), -0.03 + 0.0 * t], axis=1)


def test_controls_round_trip_in_hdf5_and_csv(tmp_path):
    n = 7
    t = np.arange(n) * 1e-3
    c = _ctrl(n)
    p = tmp_path / "rig.h5"
    write_measurement_h5(p, t, NAMES, np.zeros((n, 2)),
                         hub={k: c[:, j] for j, k in enumerate(CONTROL_SIGNALS)})
    with h5py.File(p) as f:
        assert f["theta1c"].attrs["units"] == "rad"
    rec = read_record(p, NAMES)
    np.testing.assert_array_equal(rec.controls, c)  # float64 both ways: exact
    csv = tmp_path / "rig.csv"
    rows = ["time,theta1s," + ",".join(NAMES) + ",theta0,theta1c"]  # any column order
    rows += [",".join(repr(float(v)) for v in (t[k], c[k, 2], 0, 0, c[k, 0], c[k, 1]))
             for k in range(n)]
    csv.write_text("\n".join(rows) + "\n")
    np.testing.assert_array_equal(read_record(csv, NAMES).controls, c)
    # without control columns: none
    plain = tmp_path / "plain.csv"
    plain.write_text("time," + ",".join(NAMES) + "\n0,0,0\n0.001,0,0\n")
    assert read_record(plain, NAMES).controls is None


def test_bad_controls_are_refused_and_named(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("time,theta0,theta1c," + ",".join(NAMES) + "\n0,0.1,0,0,0\n0.001,0.1,0,0,0\n")
    with pytest.raises(MeasurementError, match="theta1s missing"):
        read_record(p, NAMES)
    p.write_text("time,theta0,theta1c,theta1s," + ",".join(NAMES)
                 + "\n0,0.1,0,0,0,0\n0.001,,0,0,0,0\n")
    with pytest.raises(MeasurementError, match=r"line 3, column theta0.*pitch control theta0 "
                                               "must be complete"):
        read_record(p, NAMES)
    h = tmp_path / "deg.h5"
    n = 3
    write_measurement_h5(h, np.arange(n) * 1e-3, NAMES, np.zeros((n, 2)),
                         hub={k: np.zeros(n) for k in CONTROL_SIGNALS})
    with h5py.File(h, "a") as f:
        f["theta0"].attrs["units"] = "deg"
    with pytest.raises(MeasurementError, match=r"units of theta0.*expected 'rad'"):
        read_record(h, NAMES)
