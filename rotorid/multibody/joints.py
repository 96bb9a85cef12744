"""The hub and the root hinge chain of each blade.

The hub turns at the prescribed speed about ``+z``; blade ``b`` sits at azimuth
``psi_b = omega t + 2 pi b / n_blades``. From the hub the chain runs radially through up
to two free revolute hinges (lag about local ``+z``, flap about local ``-y``, in the order
of :attr:`rotorid.spec.RotorSpec.hinges`) to the pitch bearing at ``root_radius``, where
the blade is rotated by the collective ``theta`` about local ``+x``. The chain is
massless: its end frame (the *pitch-bearing frame*) is a function of ``(psi, a_1, a_2)``
and the hinge angles ``a_h`` are coordinates of the model, balanced by the root elastic
element and the hinge dampers (:mod:`rotorid.multibody.system`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from rotorid.multibody.quaternion import axis_quaternion, qmul
from rotorid.spec import RotorSpec

__all__ = ["HingeChain", "hinge_chain", "chain_pose", "HINGE_AXES"]

#: Local rotation axis of each hinge kind (spec.py conventions).
HINGE_AXES = {
    "lag": np.array([0.0, 0.0, 1.0]),
    "flap": np.array([0.0, -1.0, 0.0]),
    "pitch": np.array([1.0, 0.0, 0.0]),
}


@dataclass(frozen=True)
class HingeChain:
    """Geometry of the root chain of one blade (identical for all blades).

    Attributes
    ----------
    kinds : tuple of str
        The free hinges, hub outwards (``()``, ``("lag",)``, ``("flap",)``, ``("lag",
        "flap")`` or ``("flap", "lag")``).
    damping : ndarray, shape (n_h,), N m s/rad
    params : ndarray, shape (13,)
        Packed for the kernels: axis 1 (3), axis 2 (3), offsets ``e1, e2, e3`` (m), pitch
        quaternion (4). Absent hinges get zero angle and coincident offsets.
    """

    kinds: tuple[str, ...]
    damping: np.ndarray
    params: np.ndarray

    @property
    def n_hinges(self) -> int:
        """Number of free hinges ``n_h``."""
        return len(self.kinds)


def hinge_chain(rotor: RotorSpec) -> HingeChain:
    """Build the hinge chain of ``rotor``.

    The blade root (pitch bearing) is always at ``rotor.root_radius``; a ``pitch`` entry
    in ``rotor.hinges`` only documents it. Lag and flap hinges must lie inboard of it.
    """
    free = [h for h in rotor.hinges if h.kind in ("lag", "flap")]
    if len(free) > 2 or len({h.kind for h in free}) != len(free):
        raise ValueError("at most one lag and one flap hinge are supported")
    for h in free:
        if not 0.0 <= h.offset <= rotor.root_radius:
            raise ValueError(f"{h.kind} hinge offset {h.offset} m outside [0, root_radius]")
    axes = [HINGE_AXES[h.kind] for h in free] + [HINGE_AXES["lag"]] * (2 - len(free))
    offsets = [h.offset for h in free]
    while len(offsets) < 2:
        offsets.append(offsets[-1] if offsets else rotor.root_radius)
    c, s = np.cos(0.5 * rotor.collective), np.sin(0.5 * rotor.collective)
    params = np.concatenate(
        [axes[0], axes[1], [offsets[0], offsets[1], rotor.root_radius], [c, s, 0.0, 0.0]]
    )
    return HingeChain(
        kinds=tuple(h.kind for h in free),
        damping=np.array([h.damping for h in free], dtype=float),
        params=params,
    )


@njit(cache=True)
def _axis_rotation_derivs(n, a):
    """Rotation matrix about unit axis ``n`` by ``a`` and its first two derivatives."""
    nx = np.array([[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]])
    nx2 = nx @ nx
    c, s = np.cos(a), np.sin(a)
    out = np.empty((3, 3, 3))
    out[0] = np.eye(3) + s * nx + (1.0 - c) * nx2
    out[1] = c * nx + s * nx2
    out[2] = -s * nx + c * nx2
    return out


@njit(cache=True)
def _axis_quaternion_derivs(n, a):
    """Quaternion of the axis rotation and its first two derivatives, shape (3, 4)."""
    out = np.empty((3, 4))
    q = axis_quaternion(n, a)
    out[0] = q
    c, s = np.cos(0.5 * a), np.sin(0.5 * a)
    out[1, 0] = -0.5 * s
    out[1, 1:] = 0.5 * c * n
    out[2] = -0.25 * q
    return out


@njit(cache=True)
def chain_pose(y, par, with_hessian=True):
    """Pose of the pitch-bearing frame and its derivatives w.r.t. ``y = (psi, a1, a2)``.

    Parameters
    ----------
    y : ndarray, shape (3,)
        Hub azimuth and the two hinge angles, rad.
    par : ndarray, shape (13,)
        :attr:`HingeChain.params`.
    with_hessian : bool

    Returns
    -------
    pose : ndarray, shape (7,)
        Position (m, fixed frame) and Euler parameters of the pitch-bearing frame.
    jac : ndarray, shape (7, 3)
        ``d pose / d y``.
    hess : ndarray, shape (7, 3, 3)
        Second derivatives (left uninitialised when ``with_hessian`` is False).
    """
    zaxis = np.array([0.0, 0.0, 1.0])
    axes = (zaxis, par[0:3].copy(), par[3:6].copy())
    e1, e2, e3 = par[6], par[7], par[8]
    qt = par[9:13].copy()
    u = np.zeros((3, 3))
    u[0, 0], u[1, 0], u[2, 0] = e1, e2 - e1, e3 - e2
    rd = np.empty((3, 3, 3, 3))
    qd = np.empty((3, 3, 4))
    for f in range(3):
        rd[f] = _axis_rotation_derivs(axes[f], y[f])
        qd[f] = _axis_quaternion_derivs(axes[f], y[f])
    pose = np.empty(7)
    jac = np.empty((7, 3))
    hess = np.empty((7, 3, 3))
    order = np.zeros(3, dtype=np.int64)
    for i in range(-1, 3):
        for j in range(-1, 3):
            if i == -1 and j != -1:
                continue
            if i != -1 and j != -1 and (j < i or not with_hessian):
                continue
            order[:] = 0
            if i >= 0:
                order[i] += 1
            if j >= 0:
                order[j] += 1
            # position r = R0 u0 + R0 R1 u1 + R0 R1 R2 u2 with factor derivatives of order o_f
            r = np.zeros(3)
            m = np.eye(3)
            for f in range(3):
                m = m @ rd[f, order[f]]
                live = True
                for g in range(f + 1, 3):
                    if order[g] > 0:
                        live = False
                if live:
                    r += m @ u[f]
            q = qmul(qmul(qmul(qd[0, order[0]], qd[1, order[1]]), qd[2, order[2]]), qt)
            if i == -1:
                pose[:3] = r
                pose[3:] = q
            elif j == -1:
                jac[:3, i] = r
                jac[3:, i] = q
            else:
                hess[:3, i, j] = r
                hess[3:, i, j] = q
                hess[:3, j, i] = r
                hess[3:, j, i] = q
    return pose, jac, hess

