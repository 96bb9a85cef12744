"""Reader for tabulated airfoil polars (the only I/O in :mod:`rotorid.aero`).

File format (CSV, UTF-8)::

    # source: <citation, may span several "# source:" lines>
    # symmetric: true          (optional: only alpha >= 0 is tabulated)
    # any other comment line starting with '#'
    alpha_deg,cl,cd
    0.0,0.0000,0.0064
    ...

* ``alpha_deg`` in degrees (converted to radians), strictly increasing.
* ``# symmetric: true`` declares a symmetric profile tabulated for alpha >= 0 only, as
  the Sheldahl & Klimas (1981) tables are; the reader mirrors it,
  C_L(-alpha) = -C_L(alpha), C_D(-alpha) = C_D(alpha), so the returned polar covers
  negative angles too. The file itself holds only the published numbers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rotorid.spec import PolarSpec

__all__ = ["read_polar_csv", "mirror_symmetric"]

_HEADER = ("alpha_deg", "cl", "cd")


def _quote(line: str) -> str:
    """A line for an error message, cut short (a wrong file's line can be anything)."""
    return repr(line) if len(line) <= 40 else repr(line[:37] + "...")


def mirror_symmetric(
    alpha: np.ndarray, cl: np.ndarray, cd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Extend a symmetric-profile polar tabulated for alpha >= 0 to negative alpha.

    Parameters
    ----------
    alpha : ndarray, shape (n,), rad
        Strictly increasing, ``alpha[0] == 0``.
    cl, cd : ndarray, shape (n,)

    Returns
    -------
    alpha, cl, cd : ndarray, shape (2 n - 1,)
        ``C_L`` odd and ``C_D`` even in alpha.
    """
    if alpha[0] != 0.0:
        raise ValueError("a symmetric polar must start at alpha = 0")
    return (
        np.concatenate([-alpha[:0:-1], alpha]),
        np.concatenate([-cl[:0:-1], cl]),
        np.concatenate([cd[:0:-1], cd]),
    )


def read_polar_csv(path: str | Path) -> PolarSpec:
    """Read a polar CSV file (alpha in degrees) into a :class:`PolarSpec` (alpha in rad).

    Parameters
    ----------
    path : str or Path
        File in the format described in the module docstring.

    Returns
    -------
    PolarSpec
        ``alpha`` rad (strictly increasing), ``cl``, ``cd``, ``source`` from the
        ``# source:`` comment lines.

    Raises
    ------
    ValueError
        Naming the file and the 1-based line number of the first bad line: missing or
        wrong header, wrong column count, non-numeric or non-finite value, negative C_D,
        alpha not strictly increasing, fewer than two rows.
    """
    path = Path(path)
    source_parts: list[str] = []
    symmetric = False
    header_seen = False
    rows: list[tuple[float, float, float]] = []
    with path.open(encoding="utf-8") as fh:
        for lineno, raw in enumerate(fh, start=1):
            line = raw.strip()
            if not line:
                continue
            if line.startswith("#"):
                body = line[1:].strip()
                key, _, value = body.partition(":")
                key = key.strip().lower()
                if key == "source":
                    source_parts.append(value.strip())
                elif key == "symmetric":
                    symmetric = value.strip().lower() in ("true", "yes", "1")
                continue
            fields = [f.strip() for f in line.split(",")]
            if not header_seen:
                if tuple(f.lower() for f in fields) != _HEADER:
                    raise ValueError(
                        f"{path}:{lineno}: expected header {','.join(_HEADER)!r}, got {_quote(line)}"
                    )
                header_seen = True
                continue
            if len(fields) != 3:
                raise ValueError(f"{path}:{lineno}: expected 3 columns, got {len(fields)}")
            try:
                values = tuple(float(f) for f in fields)
            except ValueError:
                raise ValueError(f"{path}:{lineno}: non-numeric value in {_quote(line)}") from None
            if not all(np.isfinite(values)):
                raise ValueError(f"{path}:{lineno}: non-finite value in {_quote(line)}")
            if values[2] < 0.0:
                raise ValueError(f"{path}:{lineno}: negative drag coefficient {values[2]}")
            if rows and values[0] <= rows[-1][0]:
                raise ValueError(
                    f"{path}:{lineno}: alpha must be strictly increasing "
                    f"({values[0]} deg after {rows[-1][0]} deg)"
                )
            rows.append(values)  # type: ignore[arg-type]
    if not header_seen:
        raise ValueError(f"{path}: no header line {','.join(_HEADER)!r} found")
    if len(rows) < 2:
        raise ValueError(f"{path}: need at least two data rows, found {len(rows)}")
    table = np.asarray(rows, dtype=float)
    alpha = np.deg2rad(table[:, 0])
    cl, cd = table[:, 1].copy(), table[:, 2].copy()
    if symmetric:
        if table[0, 0] != 0.0:
            raise ValueError(f"{path}: '# symmetric: true' needs the first alpha to be 0 deg")
        alpha, cl, cd = mirror_symmetric(alpha, cl, cd)
    return PolarSpec(alpha=alpha, cl=cl, cd=cd, source=" ".join(source_parts))
