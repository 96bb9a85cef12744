"""Body-centre kinematics for sensors, and mechanical energy and momentum.

Hub-rotating frame of blade ``b`` at azimuth ``psi_b``: ``i1`` radial, ``i2 = i3 x i1``,
``i3 = z``. "Rotating" positions are ``R_z(psi_b)^T x`` and "rotating" velocities are
their time derivative, the velocity relative to the rotating frame,

.. math:: \\dot x_{rot} = R_z(\\psi_b)^T (\\dot x - \\Omega e_z \\times x).

All functions are linear in the state (positions and velocities are states), so the
Jacobians are exact constant selections/rotations.
"""

from __future__ import annotations

import numpy as np

from rotorid.multibody.quaternion import rotation_matrix
from rotorid.multibody.system import UserModel, blade_azimuth

__all__ = ["body_kinematics", "mechanical_energy", "shaft_angular_momentum", "hub_matrix"]


def hub_matrix(psi: float) -> np.ndarray:
    """``R_z(psi)``, shape (3, 3)."""
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def body_kinematics(model: UserModel, zb: np.ndarray, blade: int, t: float, frame: str = "fixed"):
    """Body-centre positions and velocities of one blade with their state Jacobians.

    Parameters
    ----------
    model : UserModel
    zb : ndarray, shape (n_blade_state,)
        The blade's state block.
    blade : int
    t : float, s
    frame : {"fixed", "rotating"}

    Returns
    -------
    pos, vel : ndarray, shape (N_b, 3), m and m/s
    dpos_dz, dvel_dz : ndarray, shape (N_b, 3, n_blade_state)
        Exact Jacobians (the rows of ``H = [C, D]`` for position/velocity sensors).
    """
    N = model.n_bodies
    n = model.n_blade_state
    oq = model.n_hinges + 7 * np.arange(N)
    ov = model.n_q + model.n_hinges + 6 * np.arange(N)
    x = zb[oq[:, None] + np.arange(3)]
    xd = zb[ov[:, None] + np.arange(3)]
    dx = np.zeros((N, 3, n))
    dxd = np.zeros((N, 3, n))
    for i in range(N):
        dx[i, :, oq[i] : oq[i] + 3] = np.eye(3)
        dxd[i, :, ov[i] : ov[i] + 3] = np.eye(3)
    if frame == "fixed":
        return x, xd, dx, dxd
    if frame != "rotating":
        raise ValueError(f"unknown frame {frame!r}")
    Rt = hub_matrix(blade_azimuth(model, blade, t)).T
    pos = x @ Rt.T
    vel = xd @ Rt.T
    dpos = np.einsum("ab,nbk->nak", Rt, dx)
    dvel = np.einsum("ab,nbk->nak", Rt, dxd)
    return pos, vel, dpos, dvel


def _bodies(model: UserModel, zb: np.ndarray):
    N = model.n_bodies
    oq = model.n_hinges + 7 * np.arange(N)
    ov = model.n_q + model.n_hinges + 6 * np.arange(N)
    x = zb[oq[:, None] + np.arange(3)]
    p = zb[oq[:, None] + 3 + np.arange(4)]
    xd = zb[ov[:, None] + np.arange(3)]
    w = zb[ov[:, None] + 3 + np.arange(3)]
    return x, p, xd, w


def mechanical_energy(model: UserModel, zb: np.ndarray, g: float) -> tuple[float, float]:
    """Kinetic energy and gravitational potential of one blade's bodies, J.

    ``T = sum 1/2 m |xd|^2 + 1/2 w^T J w``, ``U = sum m g z`` (the elastic energy comes
    from the residual kernel's diagnostics).
    """
    x, _, xd, w = _bodies(model, zb)
    m = model.bodies.mass
    kin = 0.5 * float(np.sum(m * np.sum(xd * xd, axis=1)))
    kin += 0.5 * float(np.sum(model.bodies.inertia * w * w))
    return kin, float(np.sum(m * g * x[:, 2]))


def shaft_angular_momentum(model: UserModel, zb: np.ndarray) -> float:
    """Angular momentum of one blade's bodies about the shaft (z), kg m^2/s."""
    x, p, xd, w = _bodies(model, zb)
    m = model.bodies.mass
    hz = float(np.sum(m * (x[:, 0] * xd[:, 1] - x[:, 1] * xd[:, 0])))
    for i in range(model.n_bodies):
        R = rotation_matrix(np.ascontiguousarray(p[i]))
        hz += float((R @ (model.bodies.inertia[i] * w[i]))[2])
    return hz
