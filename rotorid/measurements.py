"""Measurement files: your own sensor signals in, the reference's synthetic ones out.

A measurement file is a CSV table, one row per time step of the config's grid
(``simulation.dt``, from ``t = 0`` to ``simulation.duration``), SI units:

.. code-block:: text

    # any comment lines first
    time,blade0/elem3/position/z/fixed,blade0/elem4/position/z/fixed,...
    0.000,0.0,0.0,...
    0.001,-1.2e-05,,...

* ``time`` (s) must be the config's grid (to a thousandth of a step);
* one column per channel the layout needs, named ``blade<b>/<body>/<quantity>/<direction>/
  <frame>`` (:meth:`rotorid.spec.SensorSpec.channel_name`), positions in m, velocities in
  m/s, in the fixed or the blade's hub-rotating axes as the name says, or
  ``blade<b>/r<radius>/<quantity>/<direction>/local`` for strain (1), bending moment
  (N m) and acceleration (specific force, m/s2) at a radial station (``docs/sensors.md``);
  other columns are ignored, so one file can serve several layouts;
* an empty cell or ``nan`` is a dropped sample (the filter skips that channel's update);
  every row has as many cells as the header (a short row is an error);
* UTF-8 (a byte-order mark is accepted), comma-separated; lines starting with ``#`` and
  blank lines are skipped wherever they are.

:func:`read_measurement_csv` validates a file against a layout and a time grid and
collects every problem (column, row, value, reason) into one :class:`MeasurementError`;
:func:`write_measurement_csv` writes the same format (``rotorid measurements export``
writes the reference's noisy channels, a ready-made example).
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["MeasurementError", "read_measurement_csv", "write_measurement_csv"]

#: Problems listed in one error at most (a wrong file usually is wrong everywhere).
_MAX_PROBLEMS = 12


class MeasurementError(Exception):
    """An unusable measurement file.

    Attributes
    ----------
    path : str
    problems : list of (str, str, str)
        ``(where, given value, reason)``, ``where`` a column and/or row.
    """

    def __init__(self, path: str | Path, problems: list[tuple[str, str, str]]):
        self.path = str(path)
        self.problems = problems
        lines = "; ".join(f"{w}: {reason} (given: {value})" for w, value, reason in problems)
        super().__init__(f"invalid measurements {self.path}: {lines}")


def _rows(path: Path):
    """``(line number, stripped cells)`` of the non-blank, non-comment lines."""
    with path.open(newline="", encoding="utf-8-sig") as fh:
        for line_no, row in enumerate(csv.reader(fh), start=1):
            cells = [c.strip() for c in row]
            if not any(cells) or cells[0].startswith("#"):
                continue  # blank (also ",,," as spreadsheets write it) or a comment
            yield line_no, cells


_NAN = {"nan", "+nan", "-nan"}


def read_measurement_csv(path: str | Path, names: Sequence[str], time: np.ndarray) -> np.ndarray:
    """The channels ``names`` of a measurement CSV on the time grid ``time``.

    Parameters
    ----------
    path : str or Path
    names : sequence of str
        Channel names, in the order of the returned columns.
    time : ndarray, shape (n_t,), s
        The config's time grid (uniform, from 0).

    Returns
    -------
    ndarray, shape (n_t, len(names))
        m or m/s; NaN where a sample was dropped.

    Raises
    ------
    MeasurementError
        Naming every missing column, malformed cell, wrong time and wrong row count (up
        to 12 problems).
    """
    path = Path(path)
    if not path.is_file():
        raise MeasurementError(path, [("file", str(path), "no such file")])
    problems: list[tuple[str, str, str]] = []
    try:
        rows = list(_rows(path))
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise MeasurementError(
            path, [("file", str(path), f"not a readable CSV table: {err}")]
        ) from None
    if not rows:
        raise MeasurementError(path, [("header", "", "empty file: expected a header line "
                                                     "'time,<channel>,...'")])
    header_line, header = rows[0]
    col: dict[str, int] = {}
    for i, name in enumerate(header):
        if name in col and name in ("time", *names):
            problems.append((f"header (line {header_line})", name,
                             f"column {name!r} appears twice (columns {col[name] + 1} and "
                             f"{i + 1})"))
        col.setdefault(name, i)
    if "time" not in col:
        hint = ("; cells must be separated by commas" if len(header) == 1 and ";" in header[0]
                else "")
        problems.append((f"header (line {header_line})", ",".join(header[:3]) + ",...",
                         f"no 'time' column{hint}"))
    for name in names:
        if name not in col:
            problems.append((f"column {name}", "missing", "the layout measures this channel"))
    if problems:
        raise MeasurementError(path, problems[:_MAX_PROBLEMS])
    body = rows[1:]
    n_t = time.shape[0]
    if len(body) != n_t:
        dt = float(time[1] - time[0]) if n_t > 1 else 0.0
        raise MeasurementError(path, [(
            "rows", str(len(body)),
            f"the config's grid has {n_t} samples (t = 0 ... {time[-1]:g} s, dt = {dt:g} s)",
        )])
    dt = float(time[1] - time[0]) if n_t > 1 else 1.0
    wanted = ["time", *names]
    out = np.empty((n_t, len(wanted)))
    for k, (line_no, row) in enumerate(body):
        if len(row) < len(header):
            problems.append((f"line {line_no}", f"{len(row)} cells",
                             f"the header has {len(header)} columns (an empty cell is a "
                             "dropped sample; a short row is a damaged file)"))
            continue
        for j, name in enumerate(wanted):
            cell = row[col[name]]
            where = f"line {line_no}, column {name}"
            if cell == "" or cell.lower() in _NAN:
                value = math.nan
            else:
                try:
                    if "_" in cell:
                        raise ValueError(cell)
                    value = float(cell)
                except ValueError:
                    problems.append((where, cell, "not a number"))
                    continue
                if not math.isfinite(value):
                    problems.append((where, cell, "infinite: leave the cell empty or write "
                                                  "nan for a dropped sample"))
                    continue
            if name == "time" and not abs(value - time[k]) <= 1e-3 * dt:
                problems.append((where, cell, f"the config's grid has t = {time[k]:.9g} s "
                                              f"here (dt = {dt:g} s)"))
            out[k, j] = value
        if len(problems) >= _MAX_PROBLEMS:
            break
    if problems:
        raise MeasurementError(path, problems[:_MAX_PROBLEMS])
    return out[:, 1:]


def write_measurement_csv(path: str | Path, time: np.ndarray, names: Sequence[str],
                          values: np.ndarray, comment: str = "") -> None:
    """Write channels in the format :func:`read_measurement_csv` reads (atomically).

    ``values`` (n_t, len(names)) in m or m/s; NaN is written as an empty cell. Numbers
    are written as the shortest decimal that reads back to the same double, so a round
    trip is exact. UTF-8; nothing is left behind if writing fails.
    """
    path = Path(path)
    # A fresh, unpredictable temporary name in the target folder, created exclusively
    # (O_CREAT | O_EXCL, mode 0600): a planted symlink or file at a guessable name is never
    # followed or overwritten. The rename then replaces ``path`` itself (a symlink at
    # ``path`` is replaced, not followed).
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "w", newline="", encoding="utf-8") as fh:
            for line in comment.splitlines():
                fh.write(f"# {line}\n")
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(["time", *names])
            for t, row in zip(time, values, strict=True):
                w.writerow([repr(float(t))]
                           + ["" if math.isnan(v) else repr(float(v)) for v in row])
        umask = os.umask(0)
        os.umask(umask)
        tmp.chmod(0o666 & ~umask)  # as an ordinary file written by the user
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
