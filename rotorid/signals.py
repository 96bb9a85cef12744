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


def blade_azimuth(time: np.ndarray, omega: float, n_blades: int) -> np.ndarray:
    """Azimuth of each blade at a constant rotor speed, unwrapped.

    Parameters
    ----------
    time : ndarray, shape (n_t,), s
    omega : float, rad/s
    n_blades : int

    Returns
    -------
    ndarray, shape (n_t, n_blades), rad
        ``psi_b = omega t + 2 pi b / n_blades``: the angle of blade ``b``'s hub-rotating
        axis i1 from the fixed x axis (``np.mod(psi, 2 pi)`` wraps it).
    """
    time = np.asarray(time, dtype=float)
    return omega * time[:, None] + 2.0 * np.pi * np.arange(n_blades)[None, :] / n_blades
