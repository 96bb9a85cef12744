"""Euler parameters (unit quaternions): products, rotation matrices and their derivatives.

Convention: ``p = (p0, p1, p2, p3)`` with the scalar first; ``R(p)`` maps body-frame
components to the fixed frame; the body-frame angular velocity ``omega`` enters the
kinematics as ``dp/dt = 1/2 p (x) (0, omega) = 1/2 L(p) omega``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "qmul",
    "rotation_matrix",
    "rotation_matrix_derivatives",
    "lmat",
    "right_omega_matrix",
    "lt_times_derivative",
    "axis_quaternion",
]


@njit(cache=True)
def qmul(a, b):
    """Hamilton product ``a (x) b``; shapes (4,), (4,) -> (4,)."""
    out = np.empty(4)
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    return out


@njit(cache=True)
def rotation_matrix(p):
    """Rotation matrix (3, 3) of the quaternion ``p`` (4,) (homogeneous quadratic form)."""
    p0, p1, p2, p3 = p[0], p[1], p[2], p[3]
    r = np.empty((3, 3))
    r[0, 0] = p0 * p0 + p1 * p1 - p2 * p2 - p3 * p3
    r[0, 1] = 2.0 * (p1 * p2 - p0 * p3)
    r[0, 2] = 2.0 * (p1 * p3 + p0 * p2)
    r[1, 0] = 2.0 * (p1 * p2 + p0 * p3)
    r[1, 1] = p0 * p0 - p1 * p1 + p2 * p2 - p3 * p3
    r[1, 2] = 2.0 * (p2 * p3 - p0 * p1)
    r[2, 0] = 2.0 * (p1 * p3 - p0 * p2)
    r[2, 1] = 2.0 * (p2 * p3 + p0 * p1)
    r[2, 2] = p0 * p0 - p1 * p1 - p2 * p2 + p3 * p3
    return r


@njit(cache=True)
def rotation_matrix_derivatives(p):
    """``dR/dp_k`` of :func:`rotation_matrix`, shape (4, 3, 3) (linear in ``p``)."""
    p0, p1, p2, p3 = 2.0 * p[0], 2.0 * p[1], 2.0 * p[2], 2.0 * p[3]
    d = np.empty((4, 3, 3))
    d[0] = np.array([[p0, -p3, p2], [p3, p0, -p1], [-p2, p1, p0]])
    d[1] = np.array([[p1, p2, p3], [p2, -p1, -p0], [p3, p0, -p1]])
    d[2] = np.array([[-p2, p1, p0], [p1, p2, p3], [-p0, p3, -p2]])
    d[3] = np.array([[-p3, -p0, p1], [p0, -p3, p2], [p1, p2, p3]])
    return d


@njit(cache=True)
def lmat(p):
    """``L(p)``, shape (4, 3): ``p (x) (0, w) = L(p) w``."""
    p0, p1, p2, p3 = p[0], p[1], p[2], p[3]
    out = np.empty((4, 3))
    out[0, 0], out[0, 1], out[0, 2] = -p1, -p2, -p3
    out[1, 0], out[1, 1], out[1, 2] = p0, -p3, p2
    out[2, 0], out[2, 1], out[2, 2] = p3, p0, -p1
    out[3, 0], out[3, 1], out[3, 2] = -p2, p1, p0
    return out


@njit(cache=True)
def right_omega_matrix(w):
    """``W(w)``, shape (4, 4): ``p (x) (0, w) = W(w) p`` (the derivative of ``L(p) w``)."""
    out = np.empty((4, 4))
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = 0.0, -w[0], -w[1], -w[2]
    out[1, 0], out[1, 1], out[1, 2], out[1, 3] = w[0], 0.0, w[2], -w[1]
    out[2, 0], out[2, 1], out[2, 2], out[2, 3] = w[1], -w[2], 0.0, w[0]
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = w[2], w[1], -w[0], 0.0
    return out


@njit(cache=True)
def lt_times_derivative(y):
    """``d (L(p)^T y) / dp``, shape (3, 4), for ``y`` (4,) (``L(p)^T y`` is linear in p)."""
    out = np.empty((3, 4))
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = y[1], -y[0], -y[3], y[2]
    out[1, 0], out[1, 1], out[1, 2], out[1, 3] = y[2], y[3], -y[0], -y[1]
    out[2, 0], out[2, 1], out[2, 2], out[2, 3] = y[3], -y[2], y[1], -y[0]
    return out


@njit(cache=True)
def axis_quaternion(axis, angle):
    """Quaternion (4,) of a rotation by ``angle`` (rad) about the unit ``axis`` (3,)."""
    out = np.empty(4)
    c, s = np.cos(0.5 * angle), np.sin(0.5 * angle)
    out[0] = c
    out[1], out[2], out[3] = s * axis[0], s * axis[1], s * axis[2]
    return out
