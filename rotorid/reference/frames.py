"""Rotation helpers for the reference models (pure numpy, no Exudyn).

Conventions follow :mod:`rotorid.spec`: a rotation matrix ``R`` maps components in a
body (section) frame to the fixed frame, its columns being the body axes in fixed
components. Everything here is vectorised over leading axes.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "rot_x",
    "rot_y",
    "rot_z",
    "euler_parameters_to_matrix",
    "matrix_to_euler_parameters",
    "tait_bryan_xyz_to_matrix",
    "rotation_log",
    "rotation_exp",
    "interpolate_rotation",
    "rotating_axes",
    "to_rotating",
]


def rot_x(a: float) -> np.ndarray:
    """Rotation by ``a`` (rad) about ``+x``, shape (3, 3)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation by ``a`` (rad) about ``+y``, shape (3, 3)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation by ``a`` (rad) about ``+z``, shape (3, 3)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_parameters_to_matrix(ep: np.ndarray) -> np.ndarray:
    """Rotation matrices from Euler parameters ``(e0, e1, e2, e3)`` (Exudyn's ordering).

    Parameters
    ----------
    ep : ndarray, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    e0, e1, e2, e3 = np.moveaxis(np.asarray(ep, dtype=float), -1, 0)
    r = np.empty(e0.shape + (3, 3))
    r[..., 0, 0] = 1.0 - 2.0 * (e2 * e2 + e3 * e3)
    r[..., 0, 1] = 2.0 * (e1 * e2 - e0 * e3)
    r[..., 0, 2] = 2.0 * (e1 * e3 + e0 * e2)
    r[..., 1, 0] = 2.0 * (e1 * e2 + e0 * e3)
    r[..., 1, 1] = 1.0 - 2.0 * (e1 * e1 + e3 * e3)
    r[..., 1, 2] = 2.0 * (e2 * e3 - e0 * e1)
    r[..., 2, 0] = 2.0 * (e1 * e3 - e0 * e2)
    r[..., 2, 1] = 2.0 * (e2 * e3 + e0 * e1)
    r[..., 2, 2] = 1.0 - 2.0 * (e1 * e1 + e2 * e2)
    return r


def matrix_to_euler_parameters(r: np.ndarray) -> np.ndarray:
    """Euler parameters ``(e0, e1, e2, e3)`` with ``e0 >= 0`` of one rotation matrix."""
    r = np.asarray(r, dtype=float)
    tr = np.trace(r)
    # Shepperd's method: pivot on the largest of (tr, r00, r11, r22) for round-off.
    k = int(np.argmax([tr, r[0, 0], r[1, 1], r[2, 2]]))
    if k == 0:
        e0 = 0.5 * np.sqrt(1.0 + tr)
        ep = np.array([e0, (r[2, 1] - r[1, 2]) / (4 * e0), (r[0, 2] - r[2, 0]) / (4 * e0),
                       (r[1, 0] - r[0, 1]) / (4 * e0)])
    else:
        i = k - 1
        j, m = (i + 1) % 3, (i + 2) % 3
        ei = 0.5 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[m, m])
        ep = np.empty(4)
        ep[1 + i] = ei
        ep[0] = (r[m, j] - r[j, m]) / (4 * ei)
        ep[1 + j] = (r[j, i] + r[i, j]) / (4 * ei)
        ep[1 + m] = (r[m, i] + r[i, m]) / (4 * ei)
    return ep if ep[0] >= 0 else -ep


def tait_bryan_xyz_to_matrix(angles: np.ndarray) -> np.ndarray:
    """``R = R_x(a0) R_y(a1) R_z(a2)`` (Exudyn's ``NodeRigidBodyRxyz``), shape (..., 3, 3)."""
    a = np.asarray(angles, dtype=float)
    c0, c1, c2 = np.cos(a[..., 0]), np.cos(a[..., 1]), np.cos(a[..., 2])
    s0, s1, s2 = np.sin(a[..., 0]), np.sin(a[..., 1]), np.sin(a[..., 2])
    r = np.empty(a.shape[:-1] + (3, 3))
    r[..., 0, 0] = c1 * c2
    r[..., 0, 1] = -c1 * s2
    r[..., 0, 2] = s1
    r[..., 1, 0] = s0 * s1 * c2 + c0 * s2
    r[..., 1, 1] = -s0 * s1 * s2 + c0 * c2
    r[..., 1, 2] = -s0 * c1
    r[..., 2, 0] = -c0 * s1 * c2 + s0 * s2
    r[..., 2, 1] = c0 * s1 * s2 + s0 * c2
    r[..., 2, 2] = c0 * c1
    return r


def rotation_log(r: np.ndarray) -> np.ndarray:
    """Rotation vector of rotation matrices (angle < pi), shape (..., 3)."""
    r = np.asarray(r, dtype=float)
    cos_a = np.clip(0.5 * (np.trace(r, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    a = np.arccos(cos_a)
    axial = 0.5 * np.stack(
        [r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]],
        axis=-1,
    )
    small = a < 1e-8
    # theta / sin(theta), with its series near 0
    factor = np.where(small, 1.0 + a * a / 6.0, a / np.where(small, 1.0, np.sin(a)))
    return axial * factor[..., None]


def rotation_exp(v: np.ndarray) -> np.ndarray:
    """Rotation matrices of rotation vectors ``v`` (Rodrigues), shape (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    a = np.linalg.norm(v, axis=-1)
    small = a < 1e-8
    a_safe = np.where(small, 1.0, a)
    s1 = np.where(small, 1.0 - a * a / 6.0, np.sin(a) / a_safe)
    s2 = np.where(small, 0.5 - a * a / 24.0, (1.0 - np.cos(a)) / a_safe**2)
    k = np.zeros(v.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2] = -v[..., 2], v[..., 1]
    k[..., 1, 0], k[..., 1, 2] = v[..., 2], -v[..., 0]
    k[..., 2, 0], k[..., 2, 1] = -v[..., 1], v[..., 0]
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + s1[..., None, None] * k + s2[..., None, None] * (k @ k)


def interpolate_rotation(r0: np.ndarray, r1: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """Geodesic interpolation ``R0 exp(xi log(R0^T R1))``.

    Parameters
    ----------
    r0, r1 : ndarray, shape (..., 3, 3)
        End rotations.
    xi : ndarray, shape (m,)
        Fractions in [0, 1] from ``r0``.

    Returns
    -------
    ndarray, shape (..., m, 3, 3)
    """
    rel = rotation_log(np.swapaxes(r0, -1, -2) @ r1)  # (..., 3)
    inc = rotation_exp(rel[..., None, :] * np.asarray(xi)[:, None])  # (..., m, 3, 3)
    return r0[..., None, :, :] @ inc


def rotating_axes(psi: np.ndarray) -> np.ndarray:
    """Hub-rotating axes of a blade at azimuth ``psi``: columns i1, i2, i3, shape (..., 3, 3)."""
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    a = np.zeros(psi.shape + (3, 3))
    a[..., 0, 0], a[..., 1, 0] = c, s
    a[..., 0, 1], a[..., 1, 1] = -s, c
    a[..., 2, 2] = 1.0
    return a


def to_rotating(vec: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Components along (i1, i2, i3) of fixed-frame vectors.

    Parameters
    ----------
    vec : ndarray, shape (n_t, n_blades, ..., 3)
    psi : ndarray, shape (n_t, n_blades)
        Blade azimuths, rad.
    """
    a = rotating_axes(psi)  # (n_t, n_b, 3, 3)
    extra = vec.ndim - 3
    a = a.reshape(a.shape[:2] + (1,) * extra + (3, 3))
    return np.einsum("...ji,...j->...i", a, vec)
