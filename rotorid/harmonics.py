"""Azimuthal harmonic analysis of rotor signals (issue 14), pure numpy.

In forward flight a blade's loads and the filter's estimated inputs vary around the
azimuth. This module decomposes a signal over the last whole revolution into its
azimuthal harmonics ``0 .. H`` per revolution and compares an estimate with a reference
harmonic by harmonic (amplitude error and phase lag), as flight-test airloads are usually
compared.

The fit is a linear least-squares fit on the blade azimuth ``psi(t)`` (not on time), so a
slowly varying rotor speed and non-uniform sampling are both handled:

.. math::

   v(\\psi) \\approx a_0 + \\sum_{h=1}^{H} \\left[a_h \\cos h\\psi + b_h \\sin h\\psi\\right]
            = A_0 + \\sum_{h=1}^{H} A_h \\cos(h\\psi - \\varphi_h),

with ``A_h = sqrt(a_h^2 + b_h^2)`` and ``phi_h = atan2(b_h, a_h)``. ``A_0 = a_0`` keeps its
sign (the mean). A larger ``phi_h`` puts the harmonic's peak at a later azimuth, so the
phase lag of an estimate behind a reference is ``phi_est - phi_ref`` (wrapped to
(-180, 180] deg), and its time lag is ``(phi_est - phi_ref) / (h Omega)`` with ``Omega``
the mean rotor speed over the window.

Nothing here reads files or knows where the signals come from; the caller (metrics,
benchmarks) passes arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "HarmonicComparison",
    "Harmonics",
    "compare_harmonics",
    "harmonic_analysis",
    "last_revolution",
]


@dataclass(frozen=True)
class Harmonics:
    """Azimuthal harmonics of one or more signals over one window.

    Attributes
    ----------
    order : ndarray of int, shape (H + 1,)
        Harmonic numbers ``0 .. H`` (per revolution).
    amplitude : ndarray, shape (H + 1, ...)
        ``A_h``, in the signal's unit; ``A_0`` is the signed mean, ``A_h >= 0`` for h >= 1.
        Trailing dimensions are the signal's channels.
    phase : ndarray, shape (H + 1, ...)
        ``phi_h`` in rad, in (-pi, pi]; zero for h = 0.
    rotor_speed : float
        Mean ``d psi / d t`` over the window, rad/s.
    t_start, t_end : float
        The window, s.
    rms_residual : ndarray, shape (...)
        RMS of the signal minus the fitted harmonics over the window, in the signal's unit.
    """

    order: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    rotor_speed: float
    t_start: float
    t_end: float
    rms_residual: np.ndarray


@dataclass(frozen=True)
class HarmonicComparison:
    """Per-harmonic comparison of an estimate with a reference.

    Attributes
    ----------
    order : ndarray of int, shape (H + 1,)
        Harmonic numbers.
    amplitude_error_pct : ndarray, shape (H + 1, ...)
        ``100 (A_est - A_ref) / |A_ref|`` (signed: negative is an attenuated estimate);
        NaN where ``|A_ref|`` is below ``amplitude_floor``.
    phase_lag_deg : ndarray, shape (H + 1, ...)
        ``phi_est - phi_ref`` in deg of the harmonic's phase, wrapped to (-180, 180];
        positive means the estimate lags. NaN for h = 0 and where either amplitude is below
        ``amplitude_floor``.
    lag_ms : ndarray, shape (H + 1, ...)
        The same lag as time, ``phase lag / (h Omega)``, ms.
    """

    order: np.ndarray
    amplitude_error_pct: np.ndarray
    phase_lag_deg: np.ndarray
    lag_ms: np.ndarray


def last_revolution(t: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Boolean mask of the samples in the last whole revolution.

    Parameters
    ----------
    t : ndarray, shape (n_t,)
        Time, s, increasing.
    psi : ndarray, shape (n_t,)
        Blade azimuth, rad; wrapped or unwrapped (it is unwrapped here), increasing
        overall (positive rotor speed).

    Returns
    -------
    ndarray of bool, shape (n_t,)
        True for ``psi_end - 2 pi < psi <= psi_end`` (unwrapped), ``psi_end`` the last
        sample's azimuth.

    Raises
    ------
    ValueError
        If the record is shorter than one revolution or the shapes differ.
    """
    t = np.asarray(t, dtype=float)
    psi_u = np.unwrap(np.asarray(psi, dtype=float))
    if t.shape != psi_u.shape or t.ndim != 1:
        raise ValueError(f"t and psi must be 1-D of the same length, got {t.shape} and {psi_u.shape}")
    if psi_u[-1] - psi_u[0] < 2.0 * np.pi:
        raise ValueError(
            f"the record covers {np.degrees(psi_u[-1] - psi_u[0]):.1f} deg of azimuth, "
            "less than one whole revolution"
        )
    return psi_u > psi_u[-1] - 2.0 * np.pi


def harmonic_analysis(
    t: np.ndarray,
    psi: np.ndarray,
    values: np.ndarray,
    n_harmonics: int = 2,
    mask: np.ndarray | None = None,
) -> Harmonics:
    """Amplitude and phase of the azimuthal harmonics ``0 .. n_harmonics`` of a signal.

    Parameters
    ----------
    t : ndarray, shape (n_t,)
        Time, s.
    psi : ndarray, shape (n_t,)
        Blade azimuth, rad (wrapped or unwrapped).
    values : ndarray, shape (n_t, ...)
        The signal(s), any unit; trailing dimensions are independent channels.
    n_harmonics : int
        Highest harmonic ``H`` (per revolution) fitted.
    mask : ndarray of bool, shape (n_t,), optional
        The samples fitted; default :func:`last_revolution`.

    Returns
    -------
    Harmonics
        Amplitudes and phases of shape ``(H + 1,) + values.shape[1:]``.

    Raises
    ------
    ValueError
        On mismatched shapes, a negative ``n_harmonics`` or too few samples
        (fewer than ``2 H + 2``) in the window.
    """
    t = np.asarray(t, dtype=float)
    psi = np.asarray(psi, dtype=float)
    values = np.asarray(values, dtype=float)
    if n_harmonics < 0:
        raise ValueError(f"n_harmonics must be >= 0, got {n_harmonics}")
    if values.shape[0] != t.shape[0]:
        raise ValueError(f"values has {values.shape[0]} samples, t has {t.shape[0]}")
    if mask is None:
        mask = last_revolution(t, psi)
    mask = np.asarray(mask, dtype=bool)
    tw, pw = t[mask], np.unwrap(psi)[mask]
    n_basis = 2 * n_harmonics + 1
    if tw.size < n_basis + 1:
        raise ValueError(f"{tw.size} samples in the window, need at least {n_basis + 1}")
    orders = np.arange(n_harmonics + 1)
    basis = np.empty((tw.size, n_basis))
    basis[:, 0] = 1.0
    for h in orders[1:]:
        basis[:, 2 * h - 1] = np.cos(h * pw)
        basis[:, 2 * h] = np.sin(h * pw)
    vw = values[mask].reshape(tw.size, -1)
    coef, *_ = np.linalg.lstsq(basis, vw, rcond=None)
    resid = vw - basis @ coef
    trailing = values.shape[1:]
    amp = np.empty((n_harmonics + 1, vw.shape[1]))
    phase = np.zeros_like(amp)
    amp[0] = coef[0]
    a, b = coef[1::2], coef[2::2]
    amp[1:] = np.hypot(a, b)
    phase[1:] = np.arctan2(b, a)
    speed = float((pw[-1] - pw[0]) / (tw[-1] - tw[0])) if tw[-1] > tw[0] else float("nan")
    return Harmonics(
        order=orders,
        amplitude=amp.reshape((n_harmonics + 1,) + trailing),
        phase=phase.reshape((n_harmonics + 1,) + trailing),
        rotor_speed=speed,
        t_start=float(tw[0]),
        t_end=float(tw[-1]),
        rms_residual=np.sqrt(np.mean(resid**2, axis=0)).reshape(trailing),
    )


def compare_harmonics(
    estimate: Harmonics, reference: Harmonics, amplitude_floor: float = 0.0
) -> HarmonicComparison:
    """Per-harmonic amplitude error and phase lag of an estimate against a reference.

    Parameters
    ----------
    estimate, reference : Harmonics
        From :func:`harmonic_analysis` over the same window with the same harmonics and
        channel shape.
    amplitude_floor : float
        Reference (for the amplitude error) or either (for the lag) amplitudes at or below
        this, in the signal's unit, give NaN: a phase of a vanishing harmonic means nothing.

    Returns
    -------
    HarmonicComparison
    """
    if estimate.amplitude.shape != reference.amplitude.shape:
        raise ValueError(
            f"estimate harmonics {estimate.amplitude.shape} and reference harmonics "
            f"{reference.amplitude.shape} differ in shape"
        )
    a_est, a_ref = estimate.amplitude, reference.amplitude
    small_ref = np.abs(a_ref) <= amplitude_floor
    with np.errstate(divide="ignore", invalid="ignore"):
        err = 100.0 * (a_est - a_ref) / np.abs(a_ref)
    err = np.where(small_ref, np.nan, err)
    dphi = np.angle(np.exp(1j * (estimate.phase - reference.phase)))
    dphi = np.where(dphi <= -np.pi, dphi + 2.0 * np.pi, dphi)
    lag = np.where(small_ref | (np.abs(a_est) <= amplitude_floor), np.nan, dphi)
    lag[0] = np.nan
    h = estimate.order.reshape((-1,) + (1,) * (a_est.ndim - 1)).astype(float)
    with np.errstate(divide="ignore", invalid="ignore"):
        lag_s = lag / (h * reference.rotor_speed)
    return HarmonicComparison(
        order=estimate.order,
        amplitude_error_pct=err,
        phase_lag_deg=np.degrees(lag),
        lag_ms=1e3 * lag_s,
    )
