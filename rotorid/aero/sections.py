"""Blade-element (strip) loads on airfoil sections (seed eq. 12-13).

Every section is described in its own frame (see :mod:`rotorid.spec`): ``x`` along the
span (outward), ``y`` along the chord towards the leading edge, ``z`` normal to the chord.
The input is ``w``, the velocity of the AIR RELATIVE to the section (air velocity minus
section velocity) in that frame. A section moving forward through still air at speed V
sees ``w = (0, -V, 0)``.

Conventions
-----------
* Only the in-plane part ``w_perp = (0, w_y, w_z)`` matters (2-D strip theory: the
  spanwise component is discarded), ``V = |w_perp|``.
* Angle of attack ``alpha = atan2(w_z, -w_y)``: air coming at the leading edge from
  below (``w_z > 0``) is a positive angle.
* Drag acts along the relative air velocity, ``d = w_perp / V``; lift is perpendicular to
  it, ``l = d x e_x = (0, d_z, -d_y)``. Check: ``w = (0, -V, 0)`` gives ``l = +z``.
* Loads act at the quarter chord; the profile (NACA 0012) is symmetric, so there is no
  pitching moment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotorid.aero.airfoil import coefficients
from rotorid.spec import AeroSpec

__all__ = ["SectionLoads", "section_loads", "induced_air_velocity", "SPEED_THRESHOLD"]

#: Below this in-plane relative speed (m/s) the section load and its derivative are set to
#: exactly zero: the force is O(V^2) and its derivative O(V), so this is continuous to
#: within round-off and avoids the 0/0 of the direction vectors.
SPEED_THRESHOLD = 1e-9


@dataclass(frozen=True)
class SectionLoads:
    """Aerodynamic loads on ``n`` blade sections.

    Attributes
    ----------
    force : ndarray, shape (n, 3), N
        Resultant lift + drag force in the section frame (x component is zero).
    lift, drag : ndarray, shape (n,), N
        Signed lift ``q C_L c dr`` and drag ``q C_D c dr`` with ``q = rho V^2 / 2``.
    alpha : ndarray, shape (n,), rad
        Angle of attack ``atan2(w_z, -w_y)``.
    dforce_dw : ndarray, shape (n, 3, 3), N/(m/s)
        Exact Jacobian ``d force[k, i] / d w[k, j]``.
    """

    force: np.ndarray
    lift: np.ndarray
    drag: np.ndarray
    alpha: np.ndarray
    dforce_dw: np.ndarray


def section_loads(
    w: np.ndarray,
    chord: np.ndarray,
    dr: np.ndarray,
    rho: float,
    aero: AeroSpec,
) -> SectionLoads:
    """Lift and drag on blade sections from the air velocity relative to them.

    Parameters
    ----------
    w : ndarray, shape (n, 3), m/s
        Air velocity relative to each section (air minus section), in the section frame.
    chord : ndarray, shape (n,), m
    dr : ndarray, shape (n,), m
        Spanwise length represented by each section (``dr = 1`` gives loads per metre).
    rho : float, kg/m^3
    aero : AeroSpec

    Returns
    -------
    SectionLoads

    Notes
    -----
    Seed eq. 12 with ``V^2 = w_perp^T w_perp``:

    .. math::

        dL = \\tfrac12 \\rho V^2 C_L(\\alpha) c\\,dr, \\qquad
        dD = \\tfrac12 \\rho V^2 C_D(\\alpha) c\\,dr,

    and the force ``F = dL l + dD d`` which, with ``k = rho c dr / 2``, is

    .. math::

        F_y = k V (C_L w_z + C_D w_y), \\qquad F_z = k V (-C_L w_y + C_D w_z).

    The Jacobian uses ``dV/dw_y = w_y / V``, ``dV/dw_z = w_z / V``,
    ``dalpha/dw_y = w_z / V^2``, ``dalpha/dw_z = -w_y / V^2``.
    """
    w = np.atleast_2d(np.asarray(w, dtype=float))
    n = w.shape[0]
    chord = np.broadcast_to(np.asarray(chord, dtype=float), (n,))
    dr = np.broadcast_to(np.asarray(dr, dtype=float), (n,))
    wy, wz = w[:, 1], w[:, 2]
    speed = np.hypot(wy, wz)
    moving = speed > SPEED_THRESHOLD
    # Safe speed for the divisions; rows with moving == False are zeroed at the end.
    v = np.where(moving, speed, 1.0)

    alpha = np.arctan2(wz, -wy)
    cl, cd, dcl, dcd = coefficients(alpha, aero)
    k = 0.5 * rho * chord * dr

    fy = k * v * (cl * wz + cd * wy)
    fz = k * v * (-cl * wy + cd * wz)

    dv_dy, dv_dz = wy / v, wz / v
    da_dy, da_dz = wz / v**2, -wy / v**2
    # Product rule on k V (C_L w_z + C_D w_y) and k V (-C_L w_y + C_D w_z).
    dfy_dy = k * (dv_dy * (cl * wz + cd * wy) + v * (da_dy * (dcl * wz + dcd * wy) + cd))
    dfy_dz = k * (dv_dz * (cl * wz + cd * wy) + v * (da_dz * (dcl * wz + dcd * wy) + cl))
    dfz_dy = k * (dv_dy * (-cl * wy + cd * wz) + v * (da_dy * (-dcl * wy + dcd * wz) - cl))
    dfz_dz = k * (dv_dz * (-cl * wy + cd * wz) + v * (da_dz * (-dcl * wy + dcd * wz) + cd))

    force = np.zeros((n, 3))
    force[:, 1] = np.where(moving, fy, 0.0)
    force[:, 2] = np.where(moving, fz, 0.0)
    jac = np.zeros((n, 3, 3))
    jac[:, 1, 1] = np.where(moving, dfy_dy, 0.0)
    jac[:, 1, 2] = np.where(moving, dfy_dz, 0.0)
    jac[:, 2, 1] = np.where(moving, dfz_dy, 0.0)
    jac[:, 2, 2] = np.where(moving, dfz_dz, 0.0)
    q_area = np.where(moving, k * speed**2, 0.0)
    return SectionLoads(
        force=force,
        lift=q_area * cl,
        drag=q_area * cd,
        alpha=np.where(moving, alpha, 0.0),
        dforce_dw=jac,
    )


def induced_air_velocity(lambda_i: float, omega: float, radius: float) -> np.ndarray:
    """Uniform induced air velocity at the disk (seed eq. 13-15).

    Parameters
    ----------
    lambda_i : float
        Induced inflow ratio ``u_i / (Omega R)`` (positive: flow down through the disk).
    omega : float, rad/s
    radius : float, m

    Returns
    -------
    ndarray, shape (3,), m/s
        ``(0, 0, -lambda_i Omega R)``: identical in the fixed and the hub-rotating frame,
        whose ``z`` axes coincide (z up, so induced flow is along ``-z``).
    """
    return np.array([0.0, 0.0, -lambda_i * omega * radius])
