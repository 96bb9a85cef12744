"""Measurement CSV files: exact round trip, and every bad input named."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.measurements import MeasurementError, read_measurement_csv, write_measurement_csv

NAMES = ["blade0/elem3/position/z/fixed", "blade1/elem4/velocity/y/rotating"]
TIME = np.arange(6) * 1e-3


def _values():
    v = np.random.default_rng(1).normal(size=(TIME.size, 2)) * np.array([1e-3, 1e-1])
    v[2, 1] = np.nan  # a dropped sample
    return v


def _problems(path, names=NAMES, time=TIME):
    with pytest.raises(MeasurementError) as exc:
        read_measurement_csv(path, names, time)
    return exc.value.problems


def test_round_trip_is_exact_and_keeps_dropouts(tmp_path):
    p = tmp_path / "m.csv"
    v = _values()
    write_measurement_csv(p, TIME, NAMES, v, comment="two lines\nof comment")
    back = read_measurement_csv(p, NAMES, TIME)
    np.testing.assert_array_equal(np.isnan(back), np.isnan(v))
    np.testing.assert_array_equal(back[~np.isnan(v)], v[~np.isnan(v)])
    # columns in any order, extra columns ignored
    rev = read_measurement_csv(p, NAMES[::-1], TIME)
    np.testing.assert_array_equal(rev[:, 0][~np.isnan(v[:, 1])], v[:, 1][~np.isnan(v[:, 1])])
    assert not list(tmp_path.glob(".*tmp"))


def _csv(tmp_path, text):
    p = tmp_path / "m.csv"
    p.write_text(text)
    return p


def test_missing_column_is_named(tmp_path):
    p = _csv(tmp_path, "time," + NAMES[0] + "\n" + "\n".join(f"{t},0" for t in TIME) + "\n")
    (where, value, reason), = _problems(p)
    assert where == f"column {NAMES[1]}" and value == "missing"


def test_bad_cells_and_times_are_named_with_their_line(tmp_path):
    lines = ["# rig 7", "time," + ",".join(NAMES)] + [f"{t},0,0" for t in TIME]
    lines[4] = f"{TIME[2]},abc,0"            # not a number, data line 3 = file line 5
    lines[5] = f"{TIME[3] + 5e-4},0,inf"     # half a step off, and infinite
    problems = _problems(_csv(tmp_path, "\n".join(lines) + "\n"))
    got = {(w, r.split(":")[0].split(" here")[0]) for w, _v, r in problems}
    assert ("line 5, column " + NAMES[0], "not a number") in got
    assert ("line 6, column time", "the config's grid has t = 0.003 s") in got
    assert ("line 6, column " + NAMES[1], "infinite") in got


def test_wrong_number_of_rows_names_the_grid(tmp_path):
    p = _csv(tmp_path, "time," + ",".join(NAMES) + "\n0,0,0\n0.001,0,0\n")
    (where, value, reason), = _problems(p)
    assert where == "rows" and value == "2" and "6 samples" in reason


def test_missing_file_and_empty_file(tmp_path):
    assert _problems(tmp_path / "nope.csv")[0][2] == "no such file"
    assert "empty file" in _problems(_csv(tmp_path, "# nothing\n"))[0][2]


def test_spreadsheet_habits_are_read(tmp_path):
    """A byte-order mark, blank ',,,' lines, CRLF, spaces and '-nan' are what spreadsheet
    exports contain; they read as the data they mean."""
    rows = [f"{t}, 1e-3 ,-nan" for t in TIME]
    text = "\ufefftime," + ",".join(NAMES) + "\r\n" + "\r\n".join(rows) + "\r\n,,\r\n"
    p = tmp_path / "m.csv"
    p.write_bytes(text.encode("utf-8"))
    back = read_measurement_csv(p, NAMES, TIME)
    assert np.all(back[:, 0] == 1e-3) and np.all(np.isnan(back[:, 1]))


def test_ambiguous_or_damaged_files_are_refused(tmp_path):
    head = "time," + ",".join(NAMES)
    good = [f"{t},0,0" for t in TIME]
    dup = _problems(_csv(tmp_path, head + f",{NAMES[0]}\n" + "\n".join(r + ",1" for r in good)))
    assert "appears twice" in dup[0][2]
    short = good.copy()
    short[3] = f"{TIME[3]},0"
    (where, value, reason), = _problems(_csv(tmp_path, head + "\n" + "\n".join(short) + "\n"))
    assert where == "line 5" and "short row" in reason
    under = good.copy()
    under[1] = f"{TIME[1]},1_0,0"
    assert _problems(_csv(tmp_path, head + "\n" + "\n".join(under)))[0][2] == "not a number"
    semi = head.replace(",", ";") + "\n" + "\n".join(r.replace(",", ";") for r in good)
    assert "separated by commas" in _problems(_csv(tmp_path, semi))[0][2]
