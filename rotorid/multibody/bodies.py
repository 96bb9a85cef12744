"""Rigid segment bodies of the finite-segment blade (seed Section 3).

Each blade is cut into ``N_b`` segments of equal length ``l = L / N_b``; segment ``i``
becomes the rigid body ``elem{i+1}``. Its reference point is its centre of mass on the
blade axis and its axes are the blade section axes (``x`` span, ``y`` chord towards the
leading edge, ``z`` chord normal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotorid.spec import BladeSpec

__all__ = ["SegmentBodies", "segment_bodies"]

_QUADRATURE_POINTS = 201


@dataclass(frozen=True)
class SegmentBodies:
    """Mass properties of the ``N_b`` bodies of one blade.

    Attributes
    ----------
    s_start, s_end : ndarray, shape (N_b,), m
        Span coordinates (from the blade root) of each segment's ends.
    s_cm : ndarray, shape (N_b,), m
        Span coordinate of each body's centre of mass.
    mass : ndarray, shape (N_b,), kg
    inertia : ndarray, shape (N_b, 3), kg m^2
        Principal moments of inertia about the centre of mass, body axes (x, y, z).
    chord : ndarray, shape (N_b,), m
        Chord at the centre of mass (for the aerodynamic strip of the segment).
    """

    s_start: np.ndarray
    s_end: np.ndarray
    s_cm: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    chord: np.ndarray

    @property
    def n_bodies(self) -> int:
        """Number of bodies ``N_b``."""
        return int(self.mass.shape[0])

    @property
    def length(self) -> np.ndarray:
        """Segment lengths, shape (N_b,), m."""
        return self.s_end - self.s_start


def segment_bodies(blade: BladeSpec, n_bodies: int) -> SegmentBodies:
    """Integrate the spanwise distributions of ``blade`` over ``n_bodies`` equal segments.

    Parameters
    ----------
    blade : BladeSpec
    n_bodies : int
        ``N_b >= 1``.

    Returns
    -------
    SegmentBodies

    Notes
    -----
    With ``m'(s)`` the mass per length and ``i_x, i_y, i_z`` the section inertias per
    length, segment ``[a, b]`` has

    .. math::

        m = \\int_a^b m' ds, \\quad s_c = \\frac1m \\int_a^b m' s\\, ds, \\quad
        J_x = \\int_a^b i_x ds, \\quad
        J_{y,z} = \\int_a^b \\left(i_{y,z} + m' (s - s_c)^2\\right) ds,

    i.e. ``m l^2 / 12`` about y and z for a uniform segment. The integrals use the
    trapezoid rule on a fine grid (exact for the piecewise-linear tables up to round-off
    when the table knots fall on segment ends, and otherwise converged to ~1e-5).
    """
    edges = np.linspace(0.0, blade.length, n_bodies + 1)
    s_cm = np.empty(n_bodies)
    mass = np.empty(n_bodies)
    inertia = np.empty((n_bodies, 3))
    for i in range(n_bodies):
        s = np.linspace(edges[i], edges[i + 1], _QUADRATURE_POINTS)
        mp = blade.at("mass_per_length", s)
        mass[i] = np.trapezoid(mp, s)
        s_cm[i] = np.trapezoid(mp * s, s) / mass[i]
        arm2 = mp * (s - s_cm[i]) ** 2
        inertia[i, 0] = np.trapezoid(blade.at("inertia_x", s), s)
        inertia[i, 1] = np.trapezoid(blade.at("inertia_y", s) + arm2, s)
        inertia[i, 2] = np.trapezoid(blade.at("inertia_z", s) + arm2, s)
    return SegmentBodies(
        s_start=edges[:-1].copy(),
        s_end=edges[1:].copy(),
        s_cm=s_cm,
        mass=mass,
        inertia=inertia,
        chord=blade.at("chord", s_cm),
    )
