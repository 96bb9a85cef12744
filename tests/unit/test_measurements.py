"""Measurement records (CSV and HDF5): exact round trip, own time base, absent channels,
per-channel noise, hub signals, and every bad input named."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rotorid.measurements import (
    MeasurementError,
    hub_motion,
    pulse_times,
    read_measurement_csv,
    read_record,
    write_measurement_csv,
    write_measurement_h5,
)

NAMES = ["blade0/elem3/position/z/fixed", "blade1/elem4/velocity/y/rotating"]
TIME = np.arange(6) * 1e-3


def _values():
    v = np.random.default_rng(1).normal(size=(TIME.size, 2)) * np.array([1e-3, 1e-1])
    v[2, 1] = np.nan  # a dropped sample
    return v


def _problems(path, names=NAMES):
    with pytest.raises(MeasurementError) as exc:
        read_record(path, names)
    return exc.value.problems


def test_round_trip_is_exact_and_keeps_dropouts(tmp_path):
    p = tmp_path / "m.csv"
    v = _values()
    write_measurement_csv(p, TIME, NAMES, v, comment="two lines\nof comment")
    back = read_measurement_csv(p, NAMES, TIME)
    np.testing.assert_array_equal(np.isnan(back), np.isnan(v))
    np.testing.assert_array_equal(back[~np.isnan(v)], v[~np.isnan(v)])
    rec = read_record(p, NAMES)
    np.testing.assert_array_equal(rec.time, TIME)
    assert rec.present.all() and np.isnan(rec.std).all() and rec.warnings == ()
    # columns in any order, extra columns ignored
    rev = read_measurement_csv(p, NAMES[::-1], TIME)
    np.testing.assert_array_equal(rev[:, 0][~np.isnan(v[:, 1])], v[:, 1][~np.isnan(v[:, 1])])
    assert not list(tmp_path.glob(".*tmp"))


def test_hdf5_round_trip_is_exact_in_both_layouts(tmp_path):
    v = _values()
    t = 12.0 + np.cumsum(np.r_[0.0, np.full(TIME.size - 1, 0.37e-3)])  # its own time base
    p2 = tmp_path / "rig.h5"
    write_measurement_h5(p2, t, NAMES, v, std=np.array([np.nan, 0.02]),
                         hub={"rotor_speed": np.full(t.size, 6.0)})
    rec = read_record(p2, NAMES)
    assert rec.format == "hdf5"
    np.testing.assert_array_equal(rec.time, t)
    np.testing.assert_array_equal(np.isnan(rec.values), np.isnan(v))
    np.testing.assert_array_equal(rec.values[~np.isnan(v)], v[~np.isnan(v)])
    assert np.isnan(rec.std[0]) and rec.std[1] == 0.02
    np.testing.assert_array_equal(rec.rotor_speed, 6.0)
    # one dataset per channel at its name, std as an attribute
    p1 = tmp_path / "per_channel.hdf5"
    with h5py.File(p1, "w") as f:
        f["time"] = t
        for j, n in enumerate(NAMES):
            f[n] = v[:, j]
        f[NAMES[0]].attrs["std"] = 5e-4
    rec1 = read_record(p1, NAMES[::-1])
    np.testing.assert_array_equal(rec1.values[:, 1], v[:, 0])
    assert rec1.std[1] == 5e-4 and np.isnan(rec1.std[0])


def test_hdf5_problems_are_named(tmp_path):
    p = tmp_path / "bad.h5"
    with h5py.File(p, "w") as f:
        f["channels"] = np.zeros((4, 2))
    assert _problems(p)[0][0] == "/time"
    with h5py.File(p, "w") as f:
        f["time"] = np.arange(4.0)
        f["channels"] = np.zeros((4, 2))
        f["channel_names"] = np.array(["a", "b", "c"], dtype=h5py.string_dtype())
    (where, _v, reason), = _problems(p)
    assert where == "/channel_names" and "expected 2 names" in reason
    with h5py.File(p, "w") as f:
        f["time"] = np.arange(4.0)
        f[NAMES[0]] = np.zeros(3)  # not as long as /time
        f[NAMES[1]] = np.array([0.0, np.inf, 0.0, 0.0])
    got = {w: r for w, _v, r in _problems(p)}
    assert "of 4 samples" in got["/" + NAMES[0]]
    assert "infinite" in got[f"/{NAMES[1]}[1]"]
    # declared units must be SI (a record in mm or microstrain is refused, not rescaled)
    with h5py.File(p, "w") as f:
        f["time"] = np.arange(4.0)
        f["time"].attrs["units"] = "s"
        f[NAMES[0]] = np.zeros(4)
        f[NAMES[0]].attrs["units"] = "mm"
        f[NAMES[1]] = np.zeros(4)
        f[NAMES[1]].attrs["units"] = "m/s"
    (where, value, reason), = _problems(p)
    assert where == f"units of {NAMES[0]}" and value == "mm" and "'m'" in reason
    v = np.zeros((4, 2))
    write_measurement_h5(p, np.arange(4.0), NAMES, v)
    with h5py.File(p, "a") as f:
        assert list(f["channel_units"].asstr()[()]) == ["m", "m/s"]  # written by the export
        del f["channel_units"]
        f["channel_units"] = np.array(["m", "m s-1"], dtype=h5py.string_dtype())
    assert read_record(p, NAMES).present.all()  # "m s-1" is m/s


def _csv(tmp_path, text):
    p = tmp_path / "m.csv"
    p.write_text(text)
    return p


def test_own_time_base_is_read_and_checked(tmp_path):
    lines = ["time," + ",".join(NAMES), "7.5,0,0", "7.5004,0,0", "7.5011,1,1"]
    rec = read_record(_csv(tmp_path, "\n".join(lines) + "\n"), NAMES)
    np.testing.assert_array_equal(rec.time, [7.5, 7.5004, 7.5011])
    lines[3] = "7.5003,1,1"  # goes back in time
    (where, value, reason), = _problems(_csv(tmp_path, "\n".join(lines) + "\n"))
    assert where == "line 4, column time" and "increase strictly" in reason
    lines[3] = ",1,1"
    assert "needs a time" in _problems(_csv(tmp_path, "\n".join(lines) + "\n"))[0][2]


def test_absent_and_empty_channels_warn_and_an_all_empty_file_is_refused(tmp_path):
    names = NAMES + ["blade1/elem3/position/z/fixed"]
    head = "time," + ",".join(NAMES)
    rec = read_record(_csv(tmp_path, head + "\n" + "\n".join(f"{t},1,2" for t in TIME)), names)
    assert list(rec.present) == [True, True, False]
    assert rec.warnings == (f"channels not in the record (absent: no update from them): "
                            f"{names[2]}",)
    assert np.isnan(rec.values[:, 2]).all()
    # a channel empty from start to end is named and treated as absent
    rec = read_record(_csv(tmp_path, f"{head},{names[2]}\n"
                           + "\n".join(f"{t},1,,3" for t in TIME)), names)
    assert list(rec.present) == [True, False, True]
    assert any(w.startswith("channels empty from start to end") and NAMES[1] in w
               for w in rec.warnings)
    # ... which leaves blade1 without any channel: refused
    (where, value, reason), = _problems(
        _csv(tmp_path, head + "\n" + "\n".join(f"{t},1," for t in TIME)))
    assert where == "blade1" and "cannot be estimated" in reason
    # every data cell empty or nan: refused
    (where, value, reason), = _problems(
        _csv(tmp_path, head + "\n" + "\n".join(f"{t},,nan" for t in TIME)))
    assert where == "data" and "nothing to estimate" in reason
    # none of the layout's channels at all (a wrong file or layout): refused
    (where, value, reason), = _problems(_csv(tmp_path, "time,x\n0,1\n1,2\n"))
    assert where == "columns" and "none of the layout's channels" in reason


def test_std_row_sets_the_noise_per_channel(tmp_path):
    head = "time," + ",".join(NAMES)
    body = "\n".join(f"{t},1,2" for t in TIME)
    rec = read_record(_csv(tmp_path, f"{head}\nstd,,0.05\n{body}\n"), NAMES)
    assert np.isnan(rec.std[0]) and rec.std[1] == 0.05 and rec.time.size == TIME.size
    (where, value, reason), = _problems(_csv(tmp_path, f"{head}\nstd,-1,x\n{body}\n"))[:1]
    assert where == f"line 2 (std), column {NAMES[0]}" and "positive finite" in reason


def test_bad_cells_are_named_with_their_line(tmp_path):
    lines = ["# rig 7", "time," + ",".join(NAMES)] + [f"{t},0,0" for t in TIME]
    lines[4] = f"{TIME[2]},abc,0"            # not a number, data line 3 = file line 5
    lines[5] = f"{TIME[3]},0,inf"            # infinite
    problems = _problems(_csv(tmp_path, "\n".join(lines) + "\n"))
    got = {(w, r.split(":")[0]) for w, _v, r in problems}
    assert ("line 5, column " + NAMES[0], "not a number") in got
    assert ("line 6, column " + NAMES[1], "infinite") in got


def test_missing_file_directory_and_empty_file(tmp_path):
    assert _problems(tmp_path / "nope.csv")[0][2] == "no such file"
    assert "directory" in _problems(tmp_path)[0][2]
    assert "empty file" in _problems(_csv(tmp_path, "# nothing\n"))[0][2]
    assert "at least two samples" in _problems(
        _csv(tmp_path, "time," + ",".join(NAMES) + "\n0,1,1\n"))[0][2]


def test_spreadsheet_habits_are_read(tmp_path):
    """A byte-order mark, blank ',,,' lines, CRLF, spaces and '-nan' are what spreadsheet
    exports contain; they read as the data they mean."""
    rows = [f"{t}, 1e-3 ,-nan" for t in TIME]
    text = "\ufefftime," + ",".join(NAMES) + "\r\n" + "\r\n".join(rows) + "\r\n,,\r\n"
    p = tmp_path / "m.csv"
    p.write_bytes(text.encode("utf-8"))
    rec = read_record(p, NAMES[:1])
    assert np.all(rec.values[:, 0] == 1e-3)


def test_ambiguous_or_damaged_files_are_refused(tmp_path):
    head = "time," + ",".join(NAMES)
    good = [f"{t},0,0" for t in TIME]
    dup = _problems(_csv(tmp_path, head + f",{NAMES[0]}\n" + "\n".join(r + ",1" for r in good)))
    assert "appears twice" in dup[0][2]
    short = good.copy()
    short[3] = f"{TIME[3]},0"
    (where, value, reason), = _problems(_csv(tmp_path, head + "\n" + "\n".join(short) + "\n"))
    assert where == "line 5" and "short row" in reason
    stray = good.copy()
    stray[2] = f"{TIME[2]},1,,2"  # a stray comma: 2 would land in the wrong channel
    (where, value, reason), = _problems(_csv(tmp_path, head + "\n" + "\n".join(stray) + "\n"))
    assert where == "line 4" and value == "4 cells" and "stray comma" in reason
    under = good.copy()
    under[1] = f"{TIME[1]},1_0,0"
    assert _problems(_csv(tmp_path, head + "\n" + "\n".join(under)))[0][2] == "not a number"
    semi = head.replace(",", ";") + "\n" + "\n".join(r.replace(",", ";") for r in good)
    assert "separated by commas" in _problems(_csv(tmp_path, semi))[0][2]


# ------------------------------------------------------------------------ hub signals


def _record(tmp_path, t, **hub):
    p = tmp_path / "hub.h5"
    write_measurement_h5(p, t, NAMES, np.zeros((t.size, 2)), hub=hub)
    return read_record(p, NAMES)


def _analytic(t):
    """A rotor speed varying by 4 % about 2 pi rad/s over 8 s, its exact azimuth."""
    om0, a, nu = 2 * np.pi, 0.04, 2 * np.pi / 8.0
    return om0 * (t + a / nu * (1 - np.cos(nu * t))), om0 * (1 + a * np.sin(nu * t))


def test_azimuth_from_a_pulse_train_equals_the_analytic_azimuth(tmp_path):
    """Oracle: a square once-per-revolution pulse sampled at h from a known varying speed;
    the pulse-derived azimuth is within the sampling jitter (Omega h / 2) plus the spline's
    interpolation error (2e-3 rad) of the analytic azimuth, the speed within 0.3 %."""
    h = 5e-4
    t = np.arange(0.0, 12.0, h) + 3.0
    psi, om = _analytic(t - 3.0)
    psi = psi - 1.0  # the record starts 1 rad before a pulse
    pulse = (np.mod(psi, 2 * np.pi) < 0.3).astype(float)
    edges = pulse_times(t, pulse)
    assert edges.size == 12  # 12 s at about one revolution per second
    hub = hub_motion("r", _record(tmp_path, t, once_per_rev=pulse), t, 2 * np.pi)
    assert hub.source == "once_per_rev"
    inside = (t >= edges[0]) & (t <= edges[-1])
    shift = psi[np.searchsorted(t, edges[0])] - hub.psi[np.searchsorted(t, edges[0])]
    k = np.round(shift / (2 * np.pi))  # the pulse numbering starts at the first pulse
    err = hub.psi + 2 * np.pi * k - psi
    assert np.abs(err[inside]).max() < np.pi * h + 2.5e-3
    assert np.abs(err).max() < 0.1  # extrapolated at the end speed outside the pulses
    assert np.abs(hub.omega[inside] / om[inside] - 1).max() < 3e-3
    # with the speed signal as well: psi gains exactly 2 pi between pulses
    hub2 = hub_motion("r", _record(tmp_path, t, once_per_rev=pulse, rotor_speed=om), t,
                      2 * np.pi)
    err2 = hub2.psi + 2 * np.pi * k - psi
    assert np.abs(err2).max() < 2 * np.pi * h
    np.testing.assert_allclose(np.interp(edges, t, hub2.psi), 2 * np.pi * np.arange(12),
                               atol=1e-6)


def test_rotor_speed_integrates_and_azimuth_unwraps(tmp_path):
    t = np.linspace(0.0, 2.0, 4001) + 0.25
    psi, om = _analytic(t - 0.25)
    hub = hub_motion("r", _record(tmp_path, t, rotor_speed=om), t, 2 * np.pi)
    assert hub.source == "rotor_speed"
    np.testing.assert_allclose(hub.psi, psi, atol=1e-6)  # trapezoid, h = 5e-4 s
    wrapped = np.angle(np.exp(1j * (psi + 0.3)))
    hub = hub_motion("r", _record(tmp_path, t, azimuth=wrapped), t, 2 * np.pi)
    np.testing.assert_allclose(hub.psi, psi + 0.3, atol=1e-12)
    np.testing.assert_allclose(hub.omega, om, rtol=1e-4)
    const = hub_motion("r", None, t, 2 * np.pi)
    assert const.source == "config" and const.psi[0] == 0.0 and np.all(const.omega == 2 * np.pi)
    assert const.warnings == ()
    coarse = hub_motion("r", None, np.linspace(0.0, 2.0, 41), 2 * np.pi)  # 0.31 rad/step
    assert len(coarse.warnings) == 1 and "0.314 rad of azimuth" in coarse.warnings[0]


def test_unusable_hub_signals_are_refused(tmp_path):
    t = np.linspace(0.0, 1.0, 101)
    with pytest.raises(MeasurementError, match="must increase with the rotation"):
        hub_motion("r", _record(tmp_path, t, azimuth=-3.0 * t), t, 3.0)
    with pytest.raises(MeasurementError, match="at least two"):
        hub_motion("r", _record(tmp_path, t, once_per_rev=(t > 0.5).astype(float)), t, 3.0)
    with pytest.raises(MeasurementError, match="must be positive"):
        hub_motion("r", _record(tmp_path, t, rotor_speed=np.zeros(t.size)), t, 3.0)
    p = tmp_path / "gap.csv"
    p.write_text("time,azimuth," + ",".join(NAMES) + "\n0,0,1,1\n1,,1,1\n")
    assert "must be complete" in _problems(p)[0][2]


def test_dev_null_is_not_a_regular_file():
    assert _problems("/dev/null")[0][2] == "not a regular file"


_CELL = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr), st.just(""), st.just("nan"),
    st.text(alphabet="0123456789.e-+_ ab,\"", max_size=6),
)


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rows=st.lists(st.lists(_CELL, min_size=1, max_size=5), min_size=0, max_size=8),
       header=st.sampled_from(["time," + ",".join(NAMES), "time,azimuth," + ",".join(NAMES),
                               "x,time," + NAMES[1], NAMES[0] + ",time"]))
def test_any_csv_is_read_or_refused_with_named_problems(tmp_path, rows, header):
    """Fuzz: whatever the cells, the reader returns a consistent record or raises a
    MeasurementError (never another exception), and never accepts a row whose cell count
    differs from the header's."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    buf.write(header + "\n")
    for r in rows:
        w.writerow(r)
    p = tmp_path / "fuzz.csv"
    p.write_text(buf.getvalue())
    try:
        rec = read_record(p, NAMES)
    except MeasurementError as err:
        problems = err.problems
    else:
        problems = None
    if problems is not None:
        assert problems and all(len(x) == 3 for x in problems)
        return
    n_head = len(header.split(","))
    parsed = [c for c in csv.reader(io.StringIO(buf.getvalue())) if any(x.strip() for x in c)]
    assert all(len(c) == n_head for c in parsed[1:] if not c[0].strip().startswith("#"))
    assert np.all(np.diff(rec.time) > 0) and np.all(np.isfinite(rec.time))
    assert not np.isinf(rec.values).any() and rec.present.any()
