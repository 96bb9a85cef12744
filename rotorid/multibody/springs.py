"""Six-DoF elastic elements between neighbouring bodies (finite segment beam, seed eq. 6).

Strain measures
---------------
Element ``j`` joins side ``A`` (the inboard body, or the pitch-bearing frame for the root
element) and side ``B`` at their common interface point, located at the body-frame
offsets ``c_A`` and ``c_B`` from the two reference points. With ``R_A, R_B`` the body
rotation matrices and ``p_A, p_B`` the Euler parameters,

.. math::

    \\varepsilon_t = R_A^T (x_B + R_B c_B - x_A) - c_A, \\qquad
    \\varepsilon_r = 2\\,\\mathrm{vec}(\\bar p_A \\otimes p_B),

the relative translation of the interface points and the relative rotation
(``sin(phi/2) 2 n``, equal to the rotation vector to second order) both in A's axes.
The potential is ``V = 1/2 eps^T K eps`` with ``K = diag(EA, GA_y, GA_z, GJ, EI_yy,
EI_zz) / l`` and the stiffness-proportional damping derives from the Rayleigh function
``1/2 beta eps_dot^T K eps_dot``. Because the spring acts at the interface point itself,
the shear and bending blocks are uncoupled (no ``l/2`` lever-arm coupling terms).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rotorid.multibody.bodies import SegmentBodies
from rotorid.spec import BladeSpec

__all__ = ["element_stiffness", "spring_core", "STIFFNESS_NAMES"]

STIFFNESS_NAMES = ("EA", "GAy", "GAz", "GJ", "EIyy", "EIzz")
_QUADRATURE_POINTS = 201


def _half_compliance(blade: BladeSpec, a: float, b: float) -> np.ndarray:
    """Compliance ``int_a^b ds / k(s)`` of a piece of beam, shape (6,)."""
    s = np.linspace(a, b, _QUADRATURE_POINTS)
    return np.array([np.trapezoid(1.0 / blade.at(n, s), s) for n in STIFFNESS_NAMES])


def element_stiffness(blade: BladeSpec, bodies: SegmentBodies) -> np.ndarray:
    """Diagonal stiffnesses of the root and inner elastic elements.

    Parameters
    ----------
    blade : BladeSpec
    bodies : SegmentBodies

    Returns
    -------
    ndarray, shape (N_b, 6)
        Row 0: the root element (pitch bearing to ``elem1``); row ``j >= 1``: the element
        between ``elem{j}`` and ``elem{j+1}``. Columns: axial (N/m), shear y, shear z
        (N/m), torsion, bending about y, bending about z (N m/rad).

    Notes
    -----
    Seed eq. 6, ``k_12 = k_1b k_2a / (k_1b + k_2a)``: the half-segment springs of the two
    neighbours in series, i.e. their compliances ``int ds / EI`` add. For a uniform blade
    this is ``EI / l``. The root element is body 1's inboard half segment in series with
    an infinitely stiff hub side, ``EI / (l/2)``: with it the tip deflection of a clamped
    cantilever is a trapezoid-rule sum, second-order accurate in ``1/N_b``.
    """
    mid = 0.5 * (bodies.s_start + bodies.s_end)
    k = np.empty((bodies.n_bodies, 6))
    k[0] = 1.0 / _half_compliance(blade, bodies.s_start[0], mid[0])
    for j in range(1, bodies.n_bodies):
        c = _half_compliance(blade, mid[j - 1], bodies.s_end[j - 1])
        c = c + _half_compliance(blade, bodies.s_start[j], mid[j])
        k[j] = 1.0 / c
    return k


@njit(cache=True)
def spring_core(s, G, H, k, beta, qdot):
    """Generalised force of one element in its own coordinates and its derivatives.

    Parameters
    ----------
    s : ndarray, shape (6,)
        Strains (m, rad).
    G : ndarray, shape (6, n_c)
        ``d s / d c`` w.r.t. the element's coordinates ``c``.
    H : ndarray, shape (6, n_c, n_c)
        Second derivatives.
    k : ndarray, shape (6,)
        Diagonal stiffness.
    beta : float, s
        Stiffness-proportional damping coefficient.
    qdot : ndarray, shape (n_c,)
        Coordinate rates.

    Returns
    -------
    fq : ndarray, shape (n_c,)
        ``-G^T K (s + beta G qdot)``.
    dfq_dq : ndarray, shape (n_c, n_c)
        Derivative at fixed ``qdot``.
    dfq_dqdot : ndarray, shape (n_c, n_c)
        ``-beta G^T K G``.
    energy : float, J
        ``1/2 s^T K s``.
    dissipation : float, W
        ``beta sdot^T K sdot``.
    """
    nc = G.shape[1]
    sdot = G @ qdot
    f = k * (s + beta * sdot)
    fq = -(G.T @ f)
    # d sdot_i / d q_k = sum_j H_ijk qdot_j
    dsdot = np.zeros((6, nc))
    for i in range(6):
        dsdot[i] = H[i] @ qdot
    kg = np.empty((6, nc))
    for i in range(6):
        kg[i] = k[i] * G[i]
    dfq_dq = -(G.T @ (kg + beta * (k.reshape(6, 1) * dsdot)))
    for i in range(6):
        dfq_dq -= f[i] * H[i]
    dfq_dqdot = -beta * (G.T @ kg)
    energy = 0.5 * np.sum(k * s * s)
    dissipation = beta * np.sum(k * sdot * sdot)
    return fq, dfq_dq, dfq_dqdot, energy, dissipation
