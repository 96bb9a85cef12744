"""Measurement records: your own sensor signals in, the reference's synthetic ones out.

A record is a CSV table or an HDF5 file on **its own time base** (any sample rate, any
start time, steps need not be uniform), SI units. CSV:

.. code-block:: text

    # any comment lines first
    time,azimuth,blade0/elem3/position/z/fixed,blade1/elem3/position/z/fixed,...
    std,,2e-4,,...
    12.000,0.0,0.0,0.0,...
    12.0005,0.0031,-1.2e-05,,...

* ``time`` (s): strictly increasing, finite; the filter steps from sample to sample
  (``h_k = t_{k+1} - t_k``), so the config's ``simulation.dt``/``duration`` describe only
  the simulation, not the record;
* one column per channel, named ``blade<b>/<body>/<quantity>/<direction>/<frame>``
  (:meth:`rotorid.spec.SensorSpec.channel_name`) for positions (m) and velocities (m/s)
  in the fixed or the blade's hub-rotating axes as the name says, or
  ``blade<b>/r<radius>/<quantity>/<direction>/local`` for strain (1), bending moment
  (N m) and acceleration (specific force, m/s2) at a radial station (``docs/sensors.md``);
  other columns are ignored, so one file can serve several layouts. A layout channel
  missing on a blade (a failed gauge) is absent: that blade's filter has no update from it (a
  warning names it). Every blade needs at least one of the layout's channels;
* optional hub signals (:func:`hub_motion`): ``azimuth`` (rad, blade 0's azimuth, any
  unwrapping), ``once_per_rev`` (a pulse signal, its rising edge at azimuth 0) and/or
  ``rotor_speed`` (rad/s); without them the hub turns at the config's constant speed from
  azimuth 0 at the first sample;
* optional pitch controls (forward flight, ``docs/filter.md``): ``theta0``, ``theta1c``,
  ``theta1s`` (rad), the recorded swashplate commands ``theta0 + theta1c cos psi_b +
  theta1s sin psi_b`` at each sample (all three or none, complete like the hub signals);
  the filter's blade pitch follows them. Without them it holds the config's collective and
  cyclic (a warning says so in forward flight);
* optional row ``std`` right after the header (the word ``std`` in the time column):
  the noise standard deviation of each channel in its unit, overriding the config's
  ``noise`` for that channel in R (empty = the config's);
* an empty cell or ``nan`` is a dropped sample (the filter skips that channel's update);
  every row has exactly as many cells as the header (a short row or a stray comma is an
  error);
* UTF-8 (a byte-order mark is accepted), comma-separated; lines starting with ``#`` and
  blank lines are skipped wherever they are.

HDF5 (any file starting with the HDF5 signature): a 1-D dataset ``/time`` (s) and either
a 2-D dataset ``/channels`` (n_t, n_c) with ``/channel_names`` (n_c,) strings and an
optional ``/channel_std`` (n_c,) (NaN = the config's), or one 1-D dataset per channel at
its name as a path (``/blade0/elem3/position/z/fixed``) with an optional ``std``
attribute; the hub signals as 1-D datasets ``/azimuth``, ``/once_per_rev``,
``/rotor_speed``, the controls as ``/theta0``, ``/theta1c``, ``/theta1s`` (a ``units``
attribute, if any, must be ``rad``). NaN is a dropped sample (not in a hub signal or a
control).

:func:`read_record` validates a record against a layout's channel names and collects
every problem (column, row, value, reason) into one :class:`MeasurementError`;
:func:`write_measurement_csv` and :func:`write_measurement_h5` write the formats
(``rotorid measurements export`` writes the reference's noisy channels, a ready-made
example).
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["CONTROL_SIGNALS", "HUB_SIGNALS", "HubMotion", "MeasurementError", "MeasurementRecord", "hub_motion",
           "read_measurement_csv", "read_record", "write_measurement_csv",
           "write_measurement_h5"]

#: Problems listed in one error at most (a wrong file usually is wrong everywhere).
_MAX_PROBLEMS = 12
#: Optional hub-motion columns of a record.
HUB_SIGNALS = ("azimuth", "once_per_rev", "rotor_speed")
#: Optional pitch-control columns (rad): collective, cosine and sine cyclic, in the order of
#: the artefacts' ``control`` coordinate (``rotorid.stages.coords.forward_flight_coords``).
CONTROL_SIGNALS = ("theta0", "theta1c", "theta1s")
#: Every optional column that is not a channel (complete signals, no dropped samples).
_SIGNALS = (*HUB_SIGNALS, *CONTROL_SIGNALS)
_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"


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

    def __reduce__(self) -> tuple[Any, tuple[str, list[tuple[str, str, str]]]]:
        # picklable with its fields (a worker process raises it in the parent)
        return type(self), (self.path, self.problems)


@dataclass(frozen=True)
class MeasurementRecord:
    """A validated record, its channels in the order asked for.

    Attributes
    ----------
    path : str
    format : str
        ``csv`` or ``hdf5``.
    time : ndarray, shape (n_t,), s
        Strictly increasing sample times.
    names : tuple of str
        The channels asked for (``values`` columns).
    values : ndarray, shape (n_t, n_y)
        SI units; NaN where a sample was dropped or the channel is absent.
    present : ndarray of bool, shape (n_y,)
        False for a channel the record lacks or that is empty from start to end.
    std : ndarray, shape (n_y,)
        Noise standard deviation per channel from the record; NaN = the config's.
    azimuth, once_per_rev, rotor_speed : ndarray, shape (n_t,), or None
        The hub signals as read (rad, pulse, rad/s).
    warnings : tuple of str
    controls : ndarray, shape (n_t, 3), rad, or None
        The recorded pitch controls ``(theta0, theta1c, theta1s)``, None if the record
        has none.
    """

    path: str
    format: str
    time: np.ndarray
    names: tuple[str, ...]
    values: np.ndarray
    present: np.ndarray
    std: np.ndarray
    azimuth: np.ndarray | None
    once_per_rev: np.ndarray | None
    rotor_speed: np.ndarray | None
    warnings: tuple[str, ...]
    controls: np.ndarray | None = None


def _rows(path: Path):
    """``(line number, stripped cells)`` of the non-blank, non-comment lines."""
    with path.open(newline="", encoding="utf-8-sig") as fh:
        for line_no, row in enumerate(csv.reader(fh), start=1):
            cells = [c.strip() for c in row]
            if not any(cells) or cells[0].startswith("#"):
                continue  # blank (also ",,," as spreadsheets write it) or a comment
            yield line_no, cells


_NAN = {"nan", "+nan", "-nan"}


def _is_hdf5(path: Path) -> bool:
    with path.open("rb") as fh:
        return fh.read(8) == _HDF5_MAGIC


def read_record(path: str | Path, names: Sequence[str]) -> MeasurementRecord:
    """Read and validate a measurement record (CSV or HDF5) for the channels ``names``.

    Parameters
    ----------
    path : str or Path
    names : sequence of str
        Channel names ``blade<b>/...`` of the layout, in the order of the returned columns.

    Returns
    -------
    MeasurementRecord

    Raises
    ------
    MeasurementError
        Naming every problem (up to 12): unreadable file, missing or duplicated ``time``,
        malformed, infinite or mis-ordered cells, rows with too few or too many cells, a
        blade without any of the layout's channels, a record whose every channel sample
        is empty, bad ``std`` values and unusable hub signals.
    """
    path = Path(path)
    if not path.is_file():
        what = "a directory, not a file" if path.is_dir() else (
            "not a regular file" if path.exists() else "no such file")
        raise MeasurementError(path, [("file", str(path), what)])
    try:
        hdf5 = _is_hdf5(path)
    except OSError as err:
        raise MeasurementError(path, [("file", str(path), f"not readable: {err}")]) from None
    if hdf5:
        raw = _parse_hdf5(path, names)
    else:
        raw = _parse_csv(path, names)
    return _assemble(path, "hdf5" if hdf5 else "csv", names, *raw)


def read_measurement_csv(path: str | Path, names: Sequence[str],
                         time: np.ndarray | None = None) -> np.ndarray:
    """The channels ``names`` of a record, shape (n_t, len(names)) (NaN: dropped/absent).

    With ``time``, the record's sample times must equal it (to 1e-3 of a step).
    """
    rec = read_record(path, names)
    if time is not None:
        dt = float(time[1] - time[0]) if time.size > 1 else 1.0
        if rec.time.shape != time.shape or not np.all(np.abs(rec.time - time) <= 1e-3 * dt):
            raise MeasurementError(path, [("column time", f"{rec.time.size} samples",
                                           f"expected the grid of {time.size} samples")])
    return rec.values


# ---------------------------------------------------------------------------- units

#: Accepted spellings (spaces removed) of each quantity's SI unit in an HDF5 record.
_UNITS = {
    "position": ({"m"}, "m"), "velocity": ({"m/s", "ms-1", "m.s-1"}, "m/s"),
    "strain": ({"1", "-", "", "m/m"}, "1"),
    "bending_moment": ({"Nm", "N.m", "N*m"}, "N m"),
    "acceleration": ({"m/s2", "m/s^2", "ms-2", "m.s-2"}, "m/s2"),
    "azimuth": ({"rad"}, "rad"), "rotor_speed": ({"rad/s", "rads-1", "rad.s-1"}, "rad/s"),
    **{c: ({"rad"}, "rad") for c in CONTROL_SIGNALS},
    "time": ({"s"}, "s"),
}


def _unit_problem(name: str, unit) -> tuple[str, str, str] | None:
    """A problem if a declared unit is not the channel's SI unit (None if fine/unknown)."""
    if isinstance(unit, bytes):
        unit = unit.decode(errors="replace")
    quantity = name.split("/")[2] if name.count("/") >= 4 else name
    if quantity not in _UNITS:
        return None
    ok, si = _UNITS[quantity]
    if str(unit).replace(" ", "") in ok:
        return None
    return (f"units of {name}", str(unit), f"records are in SI units: expected {si!r}")


# ---------------------------------------------------------------------------- parsers
# Each parser returns (time, columns, std, where, problems): ``columns`` maps the names
# found (layout channels and hub signals) to float arrays (n_t,), NaN = empty; ``std``
# maps channel names to the record's std (NaN = none); ``where(i)`` names sample i.


def _parse_csv(path: Path, names: Sequence[str]):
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
    wanted_all = ("time", *_SIGNALS, *names)
    col: dict[str, int] = {}
    for i, name in enumerate(header):
        if name in col and name in wanted_all:
            problems.append((f"header (line {header_line})", name,
                             f"column {name!r} appears twice (columns {col[name] + 1} and "
                             f"{i + 1})"))
        col.setdefault(name, i)
    if "time" not in col:
        hint = ("; cells must be separated by commas" if len(header) == 1 and ";" in header[0]
                else "")
        problems.append((f"header (line {header_line})", ",".join(header[:3]) + ",...",
                         f"no 'time' column{hint}"))
    if problems:
        raise MeasurementError(path, problems[:_MAX_PROBLEMS])
    body = rows[1:]
    tcol = col["time"]
    std: dict[str, float] = {}
    if body and len(body[0][1]) > tcol and body[0][1][tcol].lower() == "std":
        line_no, row = body.pop(0)
        if len(row) != len(header):
            problems.append((f"line {line_no}", f"{len(row)} cells",
                             f"the std row must have the header's {len(header)} cells"))
        else:
            for name in names:
                if name in col and row[col[name]] != "":
                    cell = row[col[name]]
                    try:
                        v = float(cell) if "_" not in cell else math.nan
                    except ValueError:
                        v = math.nan
                    if not (math.isfinite(v) and v > 0.0):
                        problems.append((f"line {line_no} (std), column {name}", cell,
                                         "a noise std must be a positive finite number "
                                         "(leave it empty for the config's)"))
                    else:
                        std[name] = v
    used = ["time", *[n for n in (*_SIGNALS, *names) if n in col]]
    n_t = len(body)
    out = np.full((n_t, len(used)), np.nan)
    lines = [line_no for line_no, _ in body]
    for k, (line_no, row) in enumerate(body):
        if len(row) != len(header):
            if len(row) < len(header):
                reason = (f"the header has {len(header)} columns (an empty cell is a "
                          "dropped sample; a short row is a damaged file)")
            else:
                reason = (f"the header has {len(header)} columns: a stray comma would "
                          "shift values into the wrong channels")
            problems.append((f"line {line_no}", f"{len(row)} cells", reason))
            if len(problems) >= _MAX_PROBLEMS:
                break
            continue
        for j, name in enumerate(used):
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
            out[k, j] = value
        if len(problems) >= _MAX_PROBLEMS:
            break
    if problems:
        raise MeasurementError(path, problems[:_MAX_PROBLEMS])
    columns = {name: out[:, j] for j, name in enumerate(used) if name != "time"}
    return out[:, 0], columns, std, (lambda i: f"line {lines[i]}"), problems


def _parse_hdf5(path: Path, names: Sequence[str]):
    import h5py

    problems: list[tuple[str, str, str]] = []
    columns: dict[str, np.ndarray] = {}
    std: dict[str, float] = {}

    def vector(f, key, n=None):
        obj = f.get(key)
        if not isinstance(obj, h5py.Dataset):
            return None
        a = obj[()]
        if a.ndim != 1 or a.dtype.kind not in "fiu" or (n is not None and a.shape[0] != n):
            problems.append((f"/{key}", f"shape {a.shape}, dtype {a.dtype}",
                             "expected a 1-D numeric dataset" +
                             (f" of {n} samples (as /time)" if n is not None else "")))
            return None
        return a.astype(float)

    try:
        with h5py.File(path, "r") as f:
            time = vector(f, "time")
            if time is None:
                problems.append(("/time", "missing", "a 1-D dataset /time (s) is required"))
                raise MeasurementError(path, problems)
            n_t = time.shape[0]
            for key in ("time", *_SIGNALS):
                if key in f and "units" in f[key].attrs and (
                        bad := _unit_problem(key, f[key].attrs["units"])):
                    problems.append(bad)
            for key in _SIGNALS:
                if key in f:
                    a = vector(f, key, n_t)
                    if a is not None:
                        columns[key] = a
            if "channels" in f:
                data = f["channels"]
                cn = f.get("channel_names")
                if not isinstance(data, h5py.Dataset) or data.ndim != 2 or \
                        data.shape[0] != n_t or data.dtype.kind not in "fiu":
                    problems.append(("/channels", f"shape {getattr(data, 'shape', '?')}",
                                     f"expected a 2-D numeric dataset ({n_t}, n_channels)"))
                elif not isinstance(cn, h5py.Dataset) or cn.ndim != 1 or \
                        cn.shape[0] != data.shape[1]:
                    problems.append(("/channel_names", "missing" if cn is None else
                                     f"shape {cn.shape}", f"expected {data.shape[1]} names, "
                                     "one per column of /channels"))
                else:
                    cnames = [n.decode() if isinstance(n, bytes) else str(n) for n in cn[()]]
                    cu = f.get("channel_units")
                    if isinstance(cu, h5py.Dataset) and cu.ndim == 1 and \
                            cu.shape[0] == len(cnames):
                        for nm, u in zip(cnames, cu[()], strict=True):
                            if nm in names and (bad := _unit_problem(nm, u)):
                                problems.append(bad)
                    arr = data[()].astype(float)
                    sd = vector(f, "channel_std", len(cnames)) if "channel_std" in f else None
                    seen: dict[str, int] = {}
                    for j, nm in enumerate(cnames):
                        if nm in seen and nm in names:
                            problems.append(("/channel_names", nm, f"channel {nm!r} appears "
                                             f"twice (columns {seen[nm]} and {j})"))
                        seen.setdefault(nm, j)
                    for nm in names:
                        if nm in seen:
                            columns[nm] = arr[:, seen[nm]]
                            if sd is not None and not math.isnan(sd[seen[nm]]):
                                std[nm] = float(sd[seen[nm]])
            else:
                for nm in names:
                    if nm in f:
                        a = vector(f, nm, n_t)
                        if a is not None:
                            columns[nm] = a
                            if "units" in f[nm].attrs and (
                                    bad := _unit_problem(nm, f[nm].attrs["units"])):
                                problems.append(bad)
                            if "std" in f[nm].attrs:
                                v = float(np.asarray(f[nm].attrs["std"]).ravel()[0])
                                if not math.isnan(v):
                                    std[nm] = v
    except MeasurementError:
        raise
    except (OSError, KeyError, ValueError, TypeError) as err:
        raise MeasurementError(path, [("file", str(path), f"not a readable HDF5 record: "
                                                          f"{err}")]) from None
    for nm, v in std.items():
        if not (math.isfinite(v) and v > 0.0):
            problems.append((f"std of {nm}", repr(v), "a noise std must be a positive "
                                                      "finite number (NaN for the config's)"))
    for key, a in [("time", time), *columns.items()]:
        infinite = np.flatnonzero(np.isinf(a))
        if infinite.size:
            problems.append((f"/{key}[{infinite[0]}]", repr(float(a[infinite[0]])),
                             f"infinite ({infinite.size} samples): write NaN for a dropped "
                             "sample"))
    if problems:
        raise MeasurementError(path, problems[:_MAX_PROBLEMS])
    return time, columns, std, (lambda i: f"sample {i}"), problems


# ---------------------------------------------------------------------------- checks


def _blade_of(name: str) -> str:
    return name.split("/", 1)[0]


def _assemble(path, fmt, names, time, columns, std, where, problems) -> MeasurementRecord:
    """Checks common to both formats; the record or a :class:`MeasurementError`."""
    warnings: list[str] = []
    n_t = time.shape[0]
    if n_t < 2:
        problems.append(("rows", str(n_t), "a record needs at least two samples"))
        raise MeasurementError(path, problems)
    bad_t = np.flatnonzero(~np.isfinite(time))
    for i in bad_t[:4]:
        problems.append((f"{where(i)}, column time", "empty", "every sample needs a time"))
    if not bad_t.size:
        back = np.flatnonzero(np.diff(time) <= 0.0)
        for i in back[:4]:
            problems.append((f"{where(i + 1)}, column time", f"{time[i + 1]:.9g}",
                             f"not after the previous sample (t = {time[i]:.9g} s): times "
                             "must increase strictly"))
    for key in _SIGNALS:
        a = columns.get(key)
        if a is not None:
            gaps = np.flatnonzero(~np.isfinite(a))
            what = "hub signal" if key in HUB_SIGNALS else "pitch control"
            if gaps.size:
                problems.append((f"{where(gaps[0])}, column {key}", "empty",
                                 f"the {what} {key} must be complete ({gaps.size} empty "
                                 "samples)"))
    have_ctrl = [c for c in CONTROL_SIGNALS if c in columns]
    if have_ctrl and len(have_ctrl) < len(CONTROL_SIGNALS):
        missing = [c for c in CONTROL_SIGNALS if c not in columns]
        problems.append(("columns", ", ".join(have_ctrl),
                         f"the pitch controls come as all of {', '.join(CONTROL_SIGNALS)} "
                         f"(rad) or none: {', '.join(missing)} missing"))
    present = np.array([n in columns for n in names], dtype=bool)
    values = np.full((n_t, len(names)), np.nan)
    for j, n in enumerate(names):
        if present[j]:
            values[:, j] = columns[n]
    if not present.any():
        problems.append(("columns", ", ".join(names[:3]) + (", ..." if len(names) > 3 else ""),
                         "none of the layout's channels is in the record"))
    else:
        empty = present & ~np.isfinite(values).any(axis=0)
        if empty.all() or not np.isfinite(values[:, present]).any():
            problems.append(("data", "all empty", "every sample of the layout's channels is "
                             "empty or nan: there is nothing to estimate from"))
        elif empty.any():
            warnings.append("channels empty from start to end (treated as absent): "
                            + ", ".join(n for n, e in zip(names, empty, strict=True) if e))
            present = present & ~empty
        absent = [n for n, p in zip(names, present, strict=True) if n not in columns]
        if absent and present.any():
            warnings.append("channels not in the record (absent: no update from them): "
                            + ", ".join(absent))
        if present.any() and not problems:
            for blade in dict.fromkeys(_blade_of(n) for n in names):
                cols = [j for j, n in enumerate(names) if _blade_of(n) == blade]
                if not present[cols].any():
                    problems.append((blade, "no channel",
                                     f"none of the layout's {len(cols)} channels of {blade} "
                                     "has a sample: its loads cannot be estimated"))
    if problems:
        raise MeasurementError(path, problems[:_MAX_PROBLEMS])
    if n_t > 2:
        h = np.diff(time)
        med = float(np.median(h))
        if h.max() > 10.0 * med:
            i = int(np.argmax(h))
            warnings.append(f"a gap of {h[i]:.6g} s after t = {time[i]:.9g} s (the median "
                            f"step is {med:.3g} s): the filter takes one long step there")
    return MeasurementRecord(
        path=str(path), format=fmt, time=np.asarray(time, dtype=float), names=tuple(names),
        values=values, present=present,
        std=np.array([std.get(n, math.nan) for n in names], dtype=float),
        azimuth=columns.get("azimuth"), once_per_rev=columns.get("once_per_rev"),
        rotor_speed=columns.get("rotor_speed"), warnings=tuple(warnings),
        controls=(np.stack([columns[c] for c in CONTROL_SIGNALS], axis=1)
                  if have_ctrl else None),
    )


# ---------------------------------------------------------------------------- hub motion


@dataclass(frozen=True)
class HubMotion:
    """The hub's rotation at the record's samples.

    Attributes
    ----------
    psi : ndarray, shape (n_t,), rad
        Azimuth of blade 0 (blade ``b`` is at ``psi + 2 pi b / n_blades``).
    omega : ndarray, shape (n_t,), rad/s
        Rotor speed.
    source : str
        ``config`` (constant speed), ``azimuth``, ``once_per_rev``,
        ``once_per_rev+rotor_speed`` or ``rotor_speed``.
    warnings : tuple of str
    """

    psi: np.ndarray
    omega: np.ndarray
    source: str
    warnings: tuple[str, ...] = ()


def _cumtrapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(t)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


def pulse_times(time: np.ndarray, pulse: np.ndarray) -> np.ndarray:
    """Rising-edge times of a pulse signal (crossings of its mid level), s.

    The crossing is placed by linear interpolation between the two samples around it
    (a square pulse sampled at ``h`` is then located to within ``h / 2``).
    """
    lo, hi = float(np.min(pulse)), float(np.max(pulse))
    if not hi > lo:
        return np.zeros(0)
    thr = 0.5 * (lo + hi)
    i = np.flatnonzero((pulse[:-1] < thr) & (pulse[1:] >= thr))
    frac = (thr - pulse[i]) / (pulse[i + 1] - pulse[i])
    return time[i] + frac * (time[i + 1] - time[i])


def hub_motion(path: str | Path, rec: MeasurementRecord | None, time: np.ndarray,
               omega_config: float) -> HubMotion:
    """Hub azimuth and speed at ``time`` from a record's hub signals (or the config's).

    * ``azimuth``: ``psi`` is the unwrapped signal; ``omega`` is ``rotor_speed`` if the
      record has it, else ``d psi / d t`` (second-order differences on the record's
      times);
    * ``once_per_rev`` (rising edge = azimuth 0, one per revolution): with
      ``rotor_speed``, ``psi`` is its integral rescaled in each revolution so that it
      gains exactly ``2 pi`` between pulses, and ``omega = d psi / d t`` (the speed signal
      times that revolution's scale); without it, a cubic spline through
      ``(t_j, 2 pi j)`` and its derivative (a pulse cannot resolve speed changes within a
      revolution: a 4 % swing over 8 revolutions is placed to 2e-3 rad). Outside the first/last pulse the speed of the
      nearest revolution is held (or ``rotor_speed``'s integral, unscaled);
    * ``rotor_speed`` only: ``psi`` its integral (trapezoid) from 0 at the first sample;
    * none: the config's ``omega_config`` from azimuth 0 at the first sample.

    Raises
    ------
    MeasurementError
        An azimuth that decreases, fewer than two pulses, a speed that is not positive.
    """
    t = np.asarray(time, dtype=float)
    if rec is None or (rec.azimuth is None and rec.once_per_rev is None
                       and rec.rotor_speed is None):
        om = np.full(t.shape, float(omega_config))
        return HubMotion(omega_config * (t - t[0]), om, "config", _step_warning(t, om))
    warnings: list[str] = []
    speed = rec.rotor_speed
    if speed is not None and not np.all(speed > 0.0):
        i = int(np.flatnonzero(~(speed > 0.0))[0])
        raise MeasurementError(path, [(f"sample {i}, column rotor_speed", repr(float(speed[i])),
                                       "the rotor speed must be positive (rad/s, the "
                                       "config's sense of rotation)")])
    if rec.azimuth is not None:
        psi = np.unwrap(rec.azimuth)
        d = np.diff(psi)
        if np.median(d) <= 0.0:
            raise MeasurementError(path, [("column azimuth", "decreasing",
                                           "the azimuth must increase with the rotation "
                                           "(rad, positive about the shaft z axis)")])
        om = speed if speed is not None else np.gradient(psi, t)
        if rec.once_per_rev is not None:
            warnings.append("the record has both azimuth and once_per_rev: the azimuth is "
                            "used, the pulse ignored")
        if speed is not None:
            dev = np.median(np.abs(np.gradient(psi, t) - speed)) / np.median(speed)
            if dev > 0.02:
                warnings.append(f"azimuth and rotor_speed disagree ({100 * dev:.1f} % median "
                                "deviation of d(azimuth)/dt): psi from azimuth, omega from "
                                "rotor_speed")
        source = "azimuth"
    elif rec.once_per_rev is not None:
        tp = pulse_times(t, rec.once_per_rev)
        if tp.size < 2:
            raise MeasurementError(path, [("column once_per_rev", f"{tp.size} pulses",
                                           "at least two once-per-revolution pulses (rising "
                                           "edges) are needed to place the azimuth")])
        nodes = 2.0 * np.pi * np.arange(tp.size)
        if speed is not None:
            phi = _cumtrapz(speed, t)
            phi_p = np.interp(tp, t, phi)
            scale = 2.0 * np.pi / np.diff(phi_p)  # per revolution
            j = np.clip(np.searchsorted(tp, t, side="right") - 1, 0, tp.size - 2)
            inside = (t >= tp[0]) & (t <= tp[-1])
            s = np.where(inside, scale[j], 1.0)
            psi = np.where(inside, nodes[j] + scale[j] * (phi - phi_p[j]),
                           np.where(t < tp[0], phi - phi_p[0], nodes[-1] + phi - phi_p[-1]))
            om = speed * s
            dev = float(np.max(np.abs(scale - 1.0)))
            if dev > 0.01:
                warnings.append(f"rotor_speed integrates to {100 * dev:.1f} % off 2 pi per "
                                "revolution between once_per_rev pulses: rescaled per "
                                "revolution")
            source = "once_per_rev+rotor_speed"
        else:
            from scipy.interpolate import CubicSpline

            f = CubicSpline(tp, nodes, extrapolate=False)
            df = f.derivative()
            psi, om = f(t), df(t)
            if tp.size > 2 and not np.all(df(t[(t >= tp[0]) & (t <= tp[-1])]) > 0.0):
                raise MeasurementError(path, [("column once_per_rev", f"{tp.size} pulses",
                                               "the pulses imply a rotor that stops or turns "
                                               "back: add a rotor_speed column")])
            w0, w1 = df(tp[0]), df(tp[-1])
            before, after = t < tp[0], t > tp[-1]
            psi[before] = w0 * (t[before] - tp[0])
            om[before] = w0
            psi[after] = nodes[-1] + w1 * (t[after] - tp[-1])
            om[after] = w1
            outside = float(t[-1] - tp[-1] + tp[0] - t[0])
            if outside > 0.1 * float(tp[-1] - tp[0]):
                warnings.append(f"{outside:.3g} s of the record lie before the first or after "
                                "the last once_per_rev pulse: the azimuth is extrapolated "
                                "there at the nearest pulse's speed")
            source = "once_per_rev"
    else:
        assert speed is not None
        psi, om, source = _cumtrapz(speed, t), speed, "rotor_speed"
    mean = float(np.mean(om))
    if omega_config > 0 and abs(mean / omega_config - 1.0) > 0.1:
        warnings.append(f"the record's mean rotor speed {mean:.4g} rad/s differs from the "
                        f"config's {omega_config:.4g} rad/s by "
                        f"{100 * (mean / omega_config - 1):+.0f} %")
    warnings += _step_warning(t, np.asarray(om, float))
    return HubMotion(np.asarray(psi, float), np.asarray(om, float), source, tuple(warnings))


#: Azimuth per filter step above which a warning is given (the paper's: 0.006 rad).
_MAX_STEP_AZIMUTH = 0.1


def _step_warning(t: np.ndarray, om: np.ndarray) -> tuple[str, ...]:
    """A warning if the record's steps turn the rotor by more than 0.1 rad."""
    if t.size < 2:
        return ()
    turn = np.abs(om[1:]) * np.diff(t)
    worst = float(turn.max())
    if worst <= _MAX_STEP_AZIMUTH:
        return ()
    return (f"steps of up to {worst:.3g} rad of azimuth (at t = {t[int(np.argmax(turn))]:.6g} "
            f"s): the filter's BDF1 step damps and lags the blade dynamics at such steps "
            f"(the seed's 1 ms at 60 rpm is 0.006 rad); resample finer or expect a bias",)


def write_measurement_csv(path: str | Path, time: np.ndarray, names: Sequence[str],
                          values: np.ndarray, comment: str = "") -> None:
    """Write channels in the format :func:`read_measurement_csv` reads (atomically).

    ``values`` (n_t, len(names)) in m or m/s; NaN is written as an empty cell. Numbers
    are written as the shortest decimal that reads back to the same double, so a round
    trip is exact. UTF-8; nothing is left behind if writing fails.
    """
    with _atomic_output(Path(path)) as (fd, _tmp):
        with os.fdopen(fd, "w", newline="", encoding="utf-8") as fh:
            for line in comment.splitlines():
                fh.write(f"# {line}\n")
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(["time", *names])
            for t, row in zip(time, values, strict=True):
                w.writerow([repr(float(t))]
                           + ["" if math.isnan(v) else repr(float(v)) for v in row])


@contextmanager
def _atomic_output(path: Path) -> Iterator[tuple[int, Path]]:
    """A temporary file next to ``path``, renamed over it when the block succeeds.

    A fresh, unpredictable temporary name in the target folder, created exclusively
    (O_CREAT | O_EXCL, mode 0600): a planted symlink or file at a guessable name is never
    followed or overwritten. The rename then replaces ``path`` itself (a symlink at
    ``path`` is replaced, not followed). Yields the open descriptor and the temporary
    path; on any exception the temporary is removed and ``path`` is untouched.
    """
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp",
                                    dir=path.parent or Path("."))
    tmp = Path(tmp_name)
    try:
        yield fd, tmp
        umask = os.umask(0)
        os.umask(umask)
        tmp.chmod(0o666 & ~umask)  # as an ordinary file written by the user
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_measurement_h5(path: str | Path, time: np.ndarray, names: Sequence[str],
                         values: np.ndarray, std: np.ndarray | None = None,
                         hub: dict[str, np.ndarray] | None = None) -> None:
    """Write a record in the 2-D HDF5 layout :func:`read_record` reads (atomically).

    ``/time`` (n_t,) s, ``/channels`` (n_t, n_c), ``/channel_names`` (n_c,),
    ``/channel_units`` (n_c,) (SI, from the names), optional ``/channel_std`` (n_c,) and
    hub signals (``azimuth``, ``once_per_rev``,
    ``rotor_speed``) and pitch controls (``theta0``, ``theta1c``, ``theta1s``, rad) as 1-D
    datasets; float64, so a round trip is exact.
    """
    import h5py

    with _atomic_output(Path(path)) as (fd, tmp):
        os.close(fd)
        with h5py.File(tmp, "w") as f:
            f.create_dataset("time", data=np.asarray(time, dtype=float)).attrs["units"] = "s"
            f.create_dataset("channels", data=np.asarray(values, dtype=float))
            f.create_dataset("channel_names", data=np.array(list(names), dtype=h5py.string_dtype()))
            quantities = [n.split("/")[2] if n.count("/") >= 4 else "" for n in names]
            if all(q in _UNITS for q in quantities):
                f.create_dataset("channel_units", data=np.array(
                    [_UNITS[q][1] for q in quantities], dtype=h5py.string_dtype()))
            if std is not None:
                f.create_dataset("channel_std", data=np.asarray(std, dtype=float))
            for key, a in (hub or {}).items():
                if key not in _SIGNALS:
                    raise ValueError(f"unknown hub signal {key!r} (one of {_SIGNALS})")
                d = f.create_dataset(key, data=np.asarray(a, dtype=float))
                if key in CONTROL_SIGNALS:
                    d.attrs["units"] = "rad"
