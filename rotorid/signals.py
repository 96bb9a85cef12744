"""Operations on time histories shared by every stage (one definition of "steady")."""

from __future__ import annotations

import numpy as np


def last_revolution_mean(time: np.ndarray, values: np.ndarray, omega: float) -> np.ndarray:
    """Mean of ``values`` over the last full revolution: the seed's "steady" value.

    Parameters
    ----------
    time : ndarray, shape (n_t,), s
    values : ndarray, shape (n_t, ...)
    omega : float, rad/s
        Rotor speed. If ``omega <= 0`` (a non-rotating case) the window is the last 10 %
        of the run; if the run is shorter than one revolution, the whole run.

    Returns
    -------
    ndarray, shape ``values.shape[1:]``
        Trapezoidal time average over the window ``[t_end - 2 pi / omega, t_end]``.
    """
    time = np.asarray(time, dtype=float)
    span = time[-1] - time[0]
    window = 0.1 * span if omega <= 0.0 else min(2.0 * np.pi / omega, span)
    sel = time >= time[-1] - window - 1e-9 * max(window, 1.0)
    t = time[sel]
    if t.size < 2:
        return np.asarray(values[-1])
    return np.trapezoid(values[sel], t, axis=0) / (t[-1] - t[0])
