"""Airfoil force coefficients C_L(alpha), C_D(alpha) and their slopes (seed Section 4).

Two lift models are available (:class:`rotorid.spec.AeroSpec`):

* ``linear`` (the seed): ``C_L = a alpha`` with ``a = aero.lift_slope``, valid at small
  angles of attack and low Mach number;
* ``polar``: a tabulated polar (:class:`rotorid.spec.PolarSpec`) interpolated with a
  shape-preserving piecewise cubic Hermite interpolant (PCHIP). PCHIP passes through the
  table points, has a continuous first derivative (good enough for Newton) and does not
  overshoot between points the way a cubic spline does near stall.

Drag is either the constant profile drag ``aero.drag_coefficient`` or the polar's C_D.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from rotorid.spec import AeroSpec, PolarSpec

__all__ = ["coefficients", "polar_interpolants"]

# One interpolant pair per PolarSpec object. PolarSpec holds ndarrays and is therefore not
# hashable; we key on id() and keep a reference to the spec so that the id cannot be reused
# by another object while the entry lives.
_INTERPOLANT_CACHE: dict[int, tuple[PolarSpec, PchipInterpolator, PchipInterpolator]] = {}
_CACHE_MAX = 16


def polar_interpolants(polar: PolarSpec) -> tuple[PchipInterpolator, PchipInterpolator]:
    """PCHIP interpolants of C_L(alpha) and C_D(alpha) for a tabulated polar.

    Parameters
    ----------
    polar : PolarSpec
        ``alpha`` strictly increasing, rad.

    Returns
    -------
    cl_interp, cd_interp : scipy.interpolate.PchipInterpolator
        Callables of alpha (rad); ``.derivative()`` gives the slope, 1/rad.
    """
    entry = _INTERPOLANT_CACHE.get(id(polar))
    if entry is not None and entry[0] is polar:
        return entry[1], entry[2]
    alpha = np.asarray(polar.alpha, dtype=float)
    cl = PchipInterpolator(alpha, np.asarray(polar.cl, dtype=float), extrapolate=False)
    cd = PchipInterpolator(alpha, np.asarray(polar.cd, dtype=float), extrapolate=False)
    if len(_INTERPOLANT_CACHE) >= _CACHE_MAX:
        _INTERPOLANT_CACHE.clear()
    _INTERPOLANT_CACHE[id(polar)] = (polar, cl, cd)
    return cl, cd


def _polar_eval(
    interp: PchipInterpolator, alpha: np.ndarray, lo: float, hi: float
) -> tuple[np.ndarray, np.ndarray]:
    """Value and slope of a polar interpolant, held constant outside ``[lo, hi]``."""
    a = np.clip(alpha, lo, hi)
    value = interp(a)
    slope = interp.derivative()(a)
    # Outside the table the coefficient is frozen at its end value: zero slope.
    slope = np.where((alpha < lo) | (alpha > hi), 0.0, slope)
    return value, slope


def _wrap_angle(alpha: np.ndarray) -> np.ndarray:
    """Wrap an angle to [-pi, pi) rad."""
    return (alpha + np.pi) % (2.0 * np.pi) - np.pi


def coefficients(
    alpha: np.ndarray | float, aero: AeroSpec
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Lift and drag coefficients and their derivatives with respect to alpha.

    Parameters
    ----------
    alpha : ndarray, shape (n,) (or any shape, or a float), rad
        Angle of attack, ``alpha = theta - phi`` (seed Section 4).
    aero : AeroSpec
        ``lift_model`` / ``drag_model`` select linear / constant or the tabulated polar.

    Returns
    -------
    cl, cd : ndarray, same shape as ``alpha``
        Lift and drag coefficients (dimensionless).
    dcl_dalpha, dcd_dalpha : ndarray, same shape as ``alpha``, 1/rad
        Exact derivatives of the model used (PCHIP derivative for the polar).

    Notes
    -----
    Linear model (seed Section 4, text after eq. 12):

    .. math:: C_L = a \\alpha, \\qquad C_D = C_{D0}.

    Polar model: ``alpha`` is first wrapped to [-pi, pi); outside the tabulated range the
    coefficients are held at their end values (slope zero). A polar covering
    [-180, 180] deg (e.g. a symmetric Sheldahl & Klimas table mirrored by
    :func:`rotorid.aero.polar.read_polar_csv`) never reaches that branch.
    """
    alpha = np.asarray(alpha, dtype=float)
    needs_polar = aero.lift_model == "polar" or aero.drag_model == "polar"
    if needs_polar:
        if aero.polar is None:
            raise ValueError("AeroSpec asks for a polar lift or drag model but polar is None")
        cl_i, cd_i = polar_interpolants(aero.polar)
        lo, hi = float(aero.polar.alpha[0]), float(aero.polar.alpha[-1])
        alpha_w = _wrap_angle(alpha)

    if aero.lift_model == "linear":
        cl = aero.lift_slope * alpha
        dcl = np.full_like(alpha, aero.lift_slope)
    elif aero.lift_model == "polar":
        cl, dcl = _polar_eval(cl_i, alpha_w, lo, hi)
    else:
        raise ValueError(f"unknown lift_model {aero.lift_model!r}")

    if aero.drag_model == "constant":
        cd = np.full_like(alpha, aero.drag_coefficient)
        dcd = np.zeros_like(alpha)
    elif aero.drag_model == "polar":
        cd, dcd = _polar_eval(cd_i, alpha_w, lo, hi)
    else:
        raise ValueError(f"unknown drag_model {aero.drag_model!r}")
    return cl, cd, dcl, dcd
