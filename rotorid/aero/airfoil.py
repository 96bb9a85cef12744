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

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.interpolate import PchipInterpolator

from rotorid.spec import AeroSpec, PolarSpec

__all__ = ["coefficients", "polar_interpolants", "AirfoilTables", "airfoil_tables",
           "coefficients_at", "LIFT_LINEAR", "LIFT_POLAR"]

#: ``lift_kind`` / ``drag_kind`` codes of the compiled kernels: the linear lift (constant
#: drag) model, or the tabulated polar.
LIFT_LINEAR = 0
LIFT_POLAR = 1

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


@dataclass(frozen=True)
class AirfoilTables:
    """An :class:`~rotorid.spec.AeroSpec` airfoil as plain arrays for compiled kernels.

    Attributes
    ----------
    lift_kind, drag_kind : int
        :data:`LIFT_LINEAR` (``C_L = slope alpha``, ``C_D = cd0``) or :data:`LIFT_POLAR`.
    slope : float, 1/rad
    cd0 : float
    x : ndarray, shape (n,), rad
        PCHIP breakpoints of the polar (two dummy points without a polar).
    cl, cd : ndarray, shape (4, n - 1)
        PCHIP coefficients of ``C_L`` and ``C_D``: on ``[x_i, x_{i+1})`` the interpolant
        is ``sum_m c[m, i] (a - x_i)^(3 - m)`` (scipy's ``PchipInterpolator.c``).
    """

    lift_kind: int
    drag_kind: int
    slope: float
    cd0: float
    x: np.ndarray
    cl: np.ndarray
    cd: np.ndarray


_TABLES_CACHE: dict[int, tuple[AeroSpec, AirfoilTables]] = {}


def airfoil_tables(aero: AeroSpec) -> AirfoilTables:
    """The airfoil of ``aero`` for :func:`coefficients_at` (the same models as
    :func:`coefficients`, the polar's PCHIP as its coefficients); cached per spec."""
    entry = _TABLES_CACHE.get(id(aero))
    if entry is not None and entry[0] is aero:
        return entry[1]
    tables = _airfoil_tables(aero)
    if len(_TABLES_CACHE) >= _CACHE_MAX:
        _TABLES_CACHE.clear()
    _TABLES_CACHE[id(aero)] = (aero, tables)
    return tables


def _airfoil_tables(aero: AeroSpec) -> AirfoilTables:
    needs_polar = aero.lift_model == "polar" or aero.drag_model == "polar"
    x, ccl, ccd = np.array([-np.pi, np.pi]), np.zeros((4, 1)), np.zeros((4, 1))
    if needs_polar:
        if aero.polar is None:
            raise ValueError("AeroSpec asks for a polar lift or drag model but polar is None")
        cl_i, cd_i = polar_interpolants(aero.polar)
        x = np.ascontiguousarray(cl_i.x, dtype=float)
        ccl = np.ascontiguousarray(cl_i.c, dtype=float)
        ccd = np.ascontiguousarray(cd_i.c, dtype=float)
    return AirfoilTables(
        lift_kind=LIFT_POLAR if aero.lift_model == "polar" else LIFT_LINEAR,
        drag_kind=LIFT_POLAR if aero.drag_model == "polar" else LIFT_LINEAR,
        slope=float(aero.lift_slope), cd0=float(aero.drag_coefficient), x=x, cl=ccl, cd=ccd,
    )


@njit(cache=True)
def _pchip_at(alpha, x, c):  # pragma: no cover
    """Value and slope of a polar interpolant at ``alpha`` (rad), as :func:`_polar_eval`:
    wrapped to [-pi, pi), held constant (slope 0) outside the table."""
    a = (alpha + np.pi) % (2.0 * np.pi) - np.pi
    lo, hi = x[0], x[x.shape[0] - 1]
    inside = lo <= a <= hi
    a = min(max(a, lo), hi)
    i = np.searchsorted(x, a, side="right") - 1
    i = min(max(i, 0), x.shape[0] - 2)
    d = a - x[i]
    value = ((c[0, i] * d + c[1, i]) * d + c[2, i]) * d + c[3, i]
    slope = (3.0 * c[0, i] * d + 2.0 * c[1, i]) * d + c[2, i] if inside else 0.0
    return value, slope


@njit(cache=True)
def coefficients_at(alpha, lift_kind, slope, drag_kind, cd0, x, ccl, ccd):  # pragma: no cover
    """:func:`coefficients` at one angle (rad) for compiled code: ``(C_L, C_D, dC_L/dalpha,
    dC_D/dalpha)``; the airfoil arguments are the fields of :class:`AirfoilTables` in the order
    ``lift_kind, slope, drag_kind, cd0, x, cl, cd``."""
    if lift_kind == LIFT_LINEAR:
        cl, dcl = slope * alpha, slope
    else:
        cl, dcl = _pchip_at(alpha, x, ccl)
    if drag_kind == LIFT_LINEAR:
        cd, dcd = cd0, 0.0
    else:
        cd, dcd = _pchip_at(alpha, x, ccd)
    return cl, cd, dcl, dcd
