"""Assembly of the finite-segment rotor into the GGL index-2 DAE (seed eq. 5 and 11).

Unknowns of blade ``b`` (contiguous in the global state, see :func:`blade_state_slices`)::

    z_b = [ q_b (n_q), v_b (n_v), mu_b (N_b) ]
    q_b = [ a_1 .. a_nh,  x_1 p_1, ..., x_N p_N ]        n_q = n_h + 7 N_b
    v_b = [ u_1 .. u_nh,  xd_1 w_1, ..., xd_N w_N ]      n_v = n_h + 6 N_b

with ``a_h`` the free hinge angles (rad) and ``u_h`` their rates, ``x_i`` the body centre
(m, fixed frame), ``p_i`` its Euler parameters, ``xd_i`` its velocity (m/s, fixed frame) and
``w_i`` its body-frame angular velocity (rad/s). The residual rows have the same layout::

    kinematics  (n_q):  qdot - T(q) v + B(q)^T mu            (hinge, x: T = I; p: T = L(p)/2)
    dynamics    (n_v):  M vdot + f(q, v, t) - Q(q, v, t, P)
    constraints (N_b):  g(q) = p_i^T p_i - 1

``B = dg/dq`` (``2 p_i^T``). The seed's velocity-level multipliers ``lambda_s`` belong to
velocity constraints ``B v = 0``; with the Euler-parameter kinematics ``B T = 0``
identically (``p^T L(p) = 0``), so no such multiplier exists and the state is
``x = [q, v, mu]`` (seed eq. 9 with an empty ``lambda_s``). The hinge chain is massless:
the dynamic rows of the hinges have a zero mass row and balance the damper against the
root element's generalised force.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from rotorid.multibody._strain_kernels import inner_strain, inner_strain_grad
from rotorid.multibody.bodies import SegmentBodies, segment_bodies
from rotorid.multibody.joints import HingeChain, chain_pose, chain_pose_into, hinge_chain
from rotorid.multibody.loads import add_aero_load, add_input_load, skew
from rotorid.multibody.quaternion import (
    lmat,
    lt_times_derivative,
    right_omega_matrix,
    rotation_matrix,
)
from rotorid.multibody.springs import element_stiffness, spring_core
from rotorid.spec import RotorSpec, UserModelSpec, user_rotor

__all__ = [
    "UserModel",
    "build_user_model",
    "blade_state_slices",
    "initial_state",
    "blade_residual",
    "blade_azimuth",
    "blade_residual_only",
    "mass_diagonal",
    "blade_tangent_basis",
]


@dataclass(frozen=True)
class UserModel:
    """The assembled finite-segment rotor (constant data only; the state lives outside).

    Attributes
    ----------
    rotor : RotorSpec
    spec : UserModelSpec
    bodies : SegmentBodies
    chain : HingeChain
    stiffness : ndarray, shape (N_b, 6)
        Root element (row 0) and inner elements, see :func:`element_stiffness`.
    c_inner, c_outer : ndarray, shape (N_b, 3), m
        Body-frame offsets of each body's inboard and outboard segment end.
    c_ac : ndarray, shape (3,), m
        Body-frame offset of the aerodynamic centre (and of the input loads).
    input_bodies : tuple of int
        0-based indices of the bodies carrying an input force (same on every blade).
    corotating : bool
        Apply the BDF formula in the hub-rotating frame (exact for rigid rotation) instead
        of to the fixed-frame components (False, default: the seed's plain BDF).
    """

    rotor: RotorSpec
    spec: UserModelSpec
    bodies: SegmentBodies
    chain: HingeChain
    stiffness: np.ndarray
    c_inner: np.ndarray
    c_outer: np.ndarray
    c_ac: np.ndarray
    input_bodies: tuple[int, ...]
    corotating: bool = False

    @property
    def frame_rate(self) -> float:
        """Rate (rad/s) of the frame the BDF formula works in: ``omega`` or 0."""
        return self.rotor.omega if self.corotating else 0.0

    @property
    def n_blades(self) -> int:
        return self.rotor.n_blades

    @property
    def n_bodies(self) -> int:
        return self.bodies.n_bodies

    @property
    def n_hinges(self) -> int:
        return self.chain.n_hinges

    @property
    def n_q(self) -> int:
        """Coordinates per blade."""
        return self.n_hinges + 7 * self.n_bodies

    @property
    def n_v(self) -> int:
        """Velocities per blade."""
        return self.n_hinges + 6 * self.n_bodies

    @property
    def n_blade_state(self) -> int:
        """State size per blade, ``n_q + n_v + N_b``."""
        return self.n_q + self.n_v + self.n_bodies

    @property
    def n_state(self) -> int:
        """Global state size."""
        return self.n_blades * self.n_blade_state

    @property
    def n_inputs_per_blade(self) -> int:
        return len(self.input_bodies)

    @property
    def n_inputs(self) -> int:
        """Global input vector size (blade-major)."""
        return self.n_blades * self.n_inputs_per_blade

    def q_index(self, body: int) -> int:
        """Offset of body ``body``'s ``x`` inside ``q_b``."""
        return self.n_hinges + 7 * body

    def v_index(self, body: int) -> int:
        """Offset of body ``body``'s velocity inside ``v_b``."""
        return self.n_hinges + 6 * body


def build_user_model(
    rotor: RotorSpec,
    spec: UserModelSpec,
    input_bodies: tuple[str, ...] | tuple[int, ...] = (),
    aero_centre_offset: float = 0.0,
    corotating: bool = False,
) -> UserModel:
    """Assemble the finite-segment model of ``rotor``.

    Parameters
    ----------
    rotor : RotorSpec
    spec : UserModelSpec
    input_bodies : tuple of str or int
        Bodies (``"elem3"`` or 0-based 2) carrying an input force along their local z.
    aero_centre_offset : float, m
        Chordwise offset of the aerodynamic centre from the blade axis (towards the
        leading edge). 0: loads on the axis.
    corotating : bool
        Co-rotating BDF, or the seed's plain fixed-frame BDF (default), see
        :mod:`rotorid.multibody.integrator` (plain BDF1 at dt = 1 ms adds a numerical drag
        on the rotating blades).

    Returns
    -------
    UserModel
    """
    # the user's model error (user_model.parameter_scale); the reference never comes here
    rotor = user_rotor(rotor, spec.parameter_scale)
    bodies = segment_bodies(rotor.blade, spec.bodies_per_blade)
    idx = tuple(
        int(b.removeprefix("elem")) - 1 if isinstance(b, str) else int(b) for b in input_bodies
    )
    for i in idx:
        if not 0 <= i < bodies.n_bodies:
            raise ValueError(f"input body index {i} outside 0..{bodies.n_bodies - 1}")
    n = bodies.n_bodies
    c_inner = np.zeros((n, 3))
    c_outer = np.zeros((n, 3))
    c_inner[:, 0] = bodies.s_start - bodies.s_cm
    c_outer[:, 0] = bodies.s_end - bodies.s_cm
    return UserModel(
        rotor=rotor,
        spec=spec,
        bodies=bodies,
        chain=hinge_chain(rotor),
        stiffness=element_stiffness(rotor.blade, bodies),
        c_inner=c_inner,
        c_outer=c_outer,
        c_ac=np.array([0.0, aero_centre_offset, 0.0]),
        input_bodies=idx,
        corotating=corotating,
    )


def blade_state_slices(model: UserModel) -> tuple[slice, ...]:
    """Slices of each blade's contiguous block ``z_b`` in the global state."""
    n = model.n_blade_state
    return tuple(slice(b * n, (b + 1) * n) for b in range(model.n_blades))


def blade_azimuth(model: UserModel, blade: int, t: float) -> float:
    """Azimuth of blade ``blade`` at time ``t``: ``omega t + 2 pi b / n_blades`` (rad)."""
    return model.rotor.omega * t + 2.0 * np.pi * blade / model.n_blades


def initial_state(
    model: UserModel, t0: float = 0.0, hinge_angles: tuple[float, ...] | None = None,
    azimuth: float | None = None, omega: float | None = None,
) -> np.ndarray:
    """Undeformed blades turning rigidly with the hub at ``t0``, shape (n_state,).

    Hinge angles (rad, default zero; the same on every blade) and rates zero, body frames
    equal to the pitch-bearing frame, body centres on the undeformed axis, velocities of
    the rigid rotation about the shaft. This is a consistent state of the DAE (zero
    strain, unit Euler parameters, ``mu = 0``). ``azimuth`` (rad, blade 0) and ``omega``
    (rad/s) override the config's ``omega t0`` and ``omega`` (a measured hub rotation).
    """
    z = np.zeros(model.n_state)
    omega = model.rotor.omega if omega is None else float(omega)
    a = np.zeros(2)
    if hinge_angles is not None:
        a[: model.n_hinges] = hinge_angles
    for b, sl in enumerate(blade_state_slices(model)):
        psi_b = (blade_azimuth(model, b, t0) if azimuth is None
                 else azimuth + 2.0 * np.pi * b / model.n_blades)
        y = np.array([psi_b, a[0], a[1]])
        pose, _, _ = chain_pose(y, model.chain.params)
        R = _rot(pose[3:])
        zb = z[sl]
        zb[: model.n_hinges] = a[: model.n_hinges]
        for i in range(model.n_bodies):
            o = model.q_index(i)
            x = pose[:3] + R @ np.array([model.bodies.s_cm[i], 0.0, 0.0])
            zb[o : o + 3] = x
            zb[o + 3 : o + 7] = pose[3:]
            w = model.n_q + model.v_index(i)
            zb[w : w + 3] = np.cross([0.0, 0.0, omega], x)
            zb[w + 3 : w + 6] = R.T @ np.array([0.0, 0.0, omega])
    return z


def _rot(p: np.ndarray) -> np.ndarray:
    from rotorid.multibody.quaternion import rotation_matrix

    return rotation_matrix(np.ascontiguousarray(p))


@njit(cache=True)
def _scatter_spring(r, J, nq, fq, dfq_dq, dfq_dqdot, qmap, vmap, pblocks, vlen, qdot, vloc,
                    qloc, want_jac):
    """Map an element's coordinate-space force to velocity space and add it to (r, J).

    ``pblocks`` lists the local coordinate offsets of Euler-parameter blocks; each has the
    matching local velocity offset of its angular velocity in ``pblocks`` column 1.
    ``qmap``/``vmap`` give the global q/v index of each local coordinate/velocity (-1:
    not a state of this blade, e.g. the prescribed hub azimuth).
    """
    nc = fq.shape[0]
    # T (nc, vlen): identity for scalars/x, L(p)/2 for p blocks
    T = np.zeros((nc, vlen))
    dqd = np.zeros((nc, nc))
    dTty = np.zeros((vlen, nc))
    isp = np.zeros(nc, dtype=np.bool_)
    for b in range(pblocks.shape[0]):
        isp[pblocks[b, 0] : pblocks[b, 0] + 4] = True
    # Non-p coordinates map one-to-one onto velocities, in order.
    lv = 0
    c = 0
    while c < nc:
        if isp[c]:
            c += 4
            lv += 3
        else:
            T[c, lv] = 1.0
            c += 1
            lv += 1
    for b in range(pblocks.shape[0]):
        cp, vw = pblocks[b, 0], pblocks[b, 1]
        p = qloc[cp : cp + 4].copy()
        w = vloc[vw : vw + 3].copy()
        T[cp : cp + 4, vw : vw + 3] = 0.5 * lmat(p)
        dqd[cp : cp + 4, cp : cp + 4] = 0.5 * right_omega_matrix(w)
        dTty[vw : vw + 3, cp : cp + 4] = 0.5 * lt_times_derivative(fq[cp : cp + 4].copy())
    Q = T.T @ fq
    for a in range(vlen):
        ga = vmap[a]
        if ga >= 0:
            r[nq + ga] -= Q[a]
    if want_jac:
        dQdq = T.T @ (dfq_dq + dfq_dqdot @ dqd) + dTty
        dQdv = T.T @ dfq_dqdot @ T
        for a in range(vlen):
            ga = vmap[a]
            if ga < 0:
                continue
            for cc in range(nc):
                gc = qmap[cc]
                if gc >= 0:
                    J[nq + ga, gc] -= dQdq[a, cc]
            for bb in range(vlen):
                gb = vmap[bb]
                if gb >= 0:
                    J[nq + ga, nq + gb] -= dQdv[a, bb]
    return Q


@njit(cache=True)
def blade_residual(z, zdot, psi, omega, g_eff, nh, mass, inertia, c_in, c_out, k, beta,
                   chain_par, hinge_damp, P, c_ac, aero_f, aero_D, u_air, use_aero,
                   want_jac, air_grad=None, g_x=0.0):
    """Residual of one blade's DAE and its Jacobian w.r.t. ``z`` at fixed ``zdot``.

    Parameters
    ----------
    z, zdot : ndarray, shape (n,)
        Blade state and its time derivative (from the BDF formula, seed eq. 7).
    psi, omega : float
        Hub azimuth (rad) and speed (rad/s) of this blade.
    g_eff : float, m/s^2
        Ramped gravity ``g c1(t)`` along ``-z`` (with a tilted shaft: its ``z``
        component ``g c1(t) cos(alpha_s)``).
    nh : int
        Number of free hinges.
    mass : (N,), inertia : (N, 3), c_in, c_out : (N, 3), k : (N, 6), beta : float
    chain_par : (16,), hinge_damp : (nh,)
    P : (N,) input force magnitudes, N; c_ac : (3,)
    aero_f : (N, 3), aero_D : (N, 3, 3), use_aero : bool
    u_air : (3,), m/s
        Air velocity at the hub centre (uniform field unless ``air_grad`` is given).
    want_jac : bool
    air_grad : (3, 3), 1/s, optional
        Gradient of the linear air field ``u_air + air_grad x`` (forward flight,
        :mod:`rotorid.multibody.loads`); its position derivative enters ``J``.
    g_x : float, m/s^2
        Gravity component along ``-x`` (shaft tilt: ``g c1(t) sin(alpha_s)``).

    Returns
    -------
    r : ndarray, shape (n,)
    J : ndarray, shape (n, n)
        ``dr/dz`` at fixed ``zdot`` (the BDF Newton matrix is ``J + (a0/h) E``).
    Jp : ndarray, shape (n, N)
        ``dr/dP``.
    diag : ndarray, shape (3,)
        Generalised force of the root element on the hub azimuth ``Q_psi`` (N m), total
        elastic energy (J) and total dissipated power (springs + hinge dampers, W).
    """
    N = mass.shape[0]
    nq = nh + 7 * N
    nv = nh + 6 * N
    n = nq + nv + N
    r = np.zeros(n)
    J = np.zeros((n, n)) if want_jac else np.zeros((1, 1))
    Jp = np.zeros((n, N))
    diag = np.zeros(3)
    q = z[:nq]
    v = z[nq : nq + nv]
    mu = z[nq + nv :]
    # hinges: kinematics and damper
    for h in range(nh):
        r[h] = zdot[h] - v[h]
        r[nq + h] = hinge_damp[h] * v[h]
        diag[2] += hinge_damp[h] * v[h] * v[h]
        if want_jac:
            J[h, nq + h] = -1.0
            J[nq + h, nq + h] = hinge_damp[h]
    # bodies
    for i in range(N):
        oq = nh + 7 * i
        ov = nh + 6 * i
        p = q[oq + 3 : oq + 7].copy()
        xd = v[ov : ov + 3].copy()
        w = v[ov + 3 : ov + 6].copy()
        Jd = inertia[i]
        Lp = lmat(p)
        pd = 0.5 * (Lp @ w)
        for a in range(3):
            r[oq + a] = zdot[oq + a] - xd[a]
        for a in range(4):
            r[oq + 3 + a] = zdot[oq + 3 + a] - pd[a] + 2.0 * p[a] * mu[i]
        Jw = Jd * w
        gyro = np.cross(w, Jw)
        for a in range(3):
            r[nq + ov + a] = mass[i] * zdot[nq + ov + a]
            r[nq + ov + 3 + a] = Jd[a] * zdot[nq + ov + 3 + a] + gyro[a]
        r[nq + ov + 2] += mass[i] * g_eff
        if g_x != 0.0:
            r[nq + ov] += mass[i] * g_x
        r[nq + nv + i] = p @ p - 1.0
        if want_jac:
            for a in range(3):
                J[oq + a, nq + ov + a] = -1.0
            W = right_omega_matrix(w)
            for a in range(4):
                for b in range(4):
                    J[oq + 3 + a, oq + 3 + b] = -0.5 * W[a, b]
                J[oq + 3 + a, oq + 3 + a] += 2.0 * mu[i]
                for b in range(3):
                    J[oq + 3 + a, nq + ov + 3 + b] = -0.5 * Lp[a, b]
                J[oq + 3 + a, nq + nv + i] = 2.0 * p[a]
                J[nq + nv + i, oq + 3 + a] = 2.0 * p[a]
            G = skew(w) @ np.diag(Jd) - skew(Jw)
            for a in range(3):
                for b in range(3):
                    J[nq + ov + 3 + a, nq + ov + 3 + b] = G[a, b]
        # input loads along local z at the aerodynamic centre
        if P[i] != 0.0 or want_jac:
            add_input_load(r, J, nq + ov, nq + ov + 3, oq + 3, p, P[i], c_ac, want_jac)
        # dr/dP: -R e_z (force rows) and -(c_ac x e_z) (moment rows)
        rp = np.zeros(n)
        add_input_load(rp, J, nq + ov, nq + ov + 3, oq + 3, p, 1.0, c_ac, False)
        Jp[:, i] = rp
        if use_aero:
            if air_grad is None:
                add_aero_load(r, J, nq + ov, nq + ov + 3, oq + 3, nq + ov, nq + ov + 3, p, xd,
                              aero_f[i].copy(), aero_D[i].copy(), c_ac, u_air, want_jac)
            else:
                u_i = u_air + air_grad @ q[oq : oq + 3]
                add_aero_load(r, J, nq + ov, nq + ov + 3, oq + 3, nq + ov, nq + ov + 3, p, xd,
                              aero_f[i].copy(), aero_D[i].copy(), c_ac, u_i, want_jac, oq,
                              air_grad)
    # root element: local coords (psi, a1, a2, x_1, p_1), velocities (psi_dot, u1, u2, xd_1, w_1)
    fq, dfq, dfqd, en, dis, qdot, vloc, qloc = _root_element(q, v, psi, omega, nh, c_in[0].copy(),
                                                             k[0], beta, chain_par)
    diag[1] += en
    diag[2] += dis
    qmap = -np.ones(10, dtype=np.int64)
    vmap = -np.ones(9, dtype=np.int64)
    for h in range(nh):
        qmap[1 + h] = h
        vmap[1 + h] = h
    for c7 in range(7):
        qmap[3 + c7] = nh + c7
    for c6 in range(6):
        vmap[3 + c6] = nh + c6
    pblocks = np.array([[6, 6]], dtype=np.int64)
    Q = _scatter_spring(r, J, nq, fq, dfq, dfqd, qmap, vmap, pblocks, 9, qdot, vloc, qloc,
                        want_jac)
    diag[0] = Q[0]
    # inner elements
    s = np.zeros(6)
    G14 = np.zeros((6, 14))
    H14 = np.zeros((6, 14, 14))
    qmap14 = np.zeros(14, dtype=np.int64)
    vmap12 = np.zeros(12, dtype=np.int64)
    pb2 = np.array([[3, 3], [10, 9]], dtype=np.int64)
    for j in range(1, N):
        oa = nh + 7 * (j - 1)
        va = nh + 6 * (j - 1)
        qa = q[oa : oa + 7].copy()
        qb = q[oa + 7 : oa + 14].copy()
        inner_strain(qa, qb, c_out[j - 1].copy(), c_in[j].copy(), s, G14, H14)
        qloc = q[oa : oa + 14].copy()
        vloc = v[va : va + 12].copy()
        qdot = np.zeros(14)
        qdot[0:3] = vloc[0:3]
        qdot[3:7] = 0.5 * (lmat(qa[3:]) @ vloc[3:6])
        qdot[7:10] = vloc[6:9]
        qdot[10:14] = 0.5 * (lmat(qb[3:]) @ vloc[9:12])
        fq, dfq, dfqd, en, dis = spring_core(s, G14, H14, k[j], beta, qdot)
        diag[1] += en
        diag[2] += dis
        for c in range(14):
            qmap14[c] = oa + c
        for c in range(12):
            vmap12[c] = va + c
        _scatter_spring(r, J, nq, fq, dfq, dfqd, qmap14, vmap12, pb2, 12, qdot, vloc, qloc,
                        want_jac)
    return r, J, Jp, diag


def mass_diagonal(model: UserModel) -> np.ndarray:
    """``E = dr/dzdot`` of one blade, a constant diagonal, shape (n_blade_state,)."""
    e = np.zeros(model.n_blade_state)
    e[: model.n_q] = 1.0
    for i in range(model.n_bodies):
        o = model.n_q + model.v_index(i)
        e[o : o + 3] = model.bodies.mass[i]
        e[o + 3 : o + 6] = model.bodies.inertia[i]
    return e


@njit(cache=True)
def _body_moment(p, fp):
    """``1/2 L(p)^T fp``: a coordinate-space force on Euler parameters as a body moment."""
    out = np.empty(3)
    out[0] = 0.5 * (-p[1] * fp[0] + p[0] * fp[1] + p[3] * fp[2] - p[2] * fp[3])
    out[1] = 0.5 * (-p[2] * fp[0] - p[3] * fp[1] + p[0] * fp[2] + p[1] * fp[3])
    out[2] = 0.5 * (-p[3] * fp[0] + p[2] * fp[1] - p[1] * fp[2] + p[0] * fp[3])
    return out


@njit(cache=True)
def blade_residual_only(z, zdot, psi, omega, g_eff, nh, mass, inertia, c_in, c_out, k, beta,
                        chain_par, hinge_damp, P, c_ac, aero_f, u_air_unused, use_aero, r,
                        g_x=0.0):
    """The residual of :func:`blade_residual` alone, written into ``r`` (fast path).

    Same arguments as :func:`blade_residual` (no Jacobians; the strip forces ``aero_f``
    already carry the air field); used by the modified-Newton iterations. Returns the
    diagnostics ``(Q_psi, elastic energy, dissipated power)`` of :func:`blade_residual`.
    """
    N = mass.shape[0]
    nq = nh + 7 * N
    nv = nh + 6 * N
    r[:] = 0.0
    energy = 0.0
    dissip = 0.0
    for h in range(nh):
        r[h] = zdot[h] - z[nq + h]
        r[nq + h] = hinge_damp[h] * z[nq + h]
        dissip += hinge_damp[h] * z[nq + h] ** 2
    ez_m = np.cross(c_ac, np.array([0.0, 0.0, 1.0]))
    for i in range(N):
        oq = nh + 7 * i
        ov = nq + nh + 6 * i
        p0, p1, p2, p3 = z[oq + 3], z[oq + 4], z[oq + 5], z[oq + 6]
        w0, w1, w2 = z[ov + 3], z[ov + 4], z[ov + 5]
        mu = z[nq + nv + i]
        for a in range(3):
            r[oq + a] = zdot[oq + a] - z[ov + a]
        # pdot - 1/2 L(p) w + 2 p mu
        r[oq + 3] = zdot[oq + 3] - 0.5 * (-p1 * w0 - p2 * w1 - p3 * w2) + 2.0 * p0 * mu
        r[oq + 4] = zdot[oq + 4] - 0.5 * (p0 * w0 - p3 * w1 + p2 * w2) + 2.0 * p1 * mu
        r[oq + 5] = zdot[oq + 5] - 0.5 * (p3 * w0 + p0 * w1 - p1 * w2) + 2.0 * p2 * mu
        r[oq + 6] = zdot[oq + 6] - 0.5 * (-p2 * w0 + p1 * w1 + p0 * w2) + 2.0 * p3 * mu
        J0, J1, J2 = inertia[i, 0], inertia[i, 1], inertia[i, 2]
        for a in range(3):
            r[ov + a] = mass[i] * zdot[ov + a]
        # J wdot + w x J w
        r[ov + 3] = J0 * zdot[ov + 3] + (J2 - J1) * w1 * w2
        r[ov + 4] = J1 * zdot[ov + 4] + (J0 - J2) * w2 * w0
        r[ov + 5] = J2 * zdot[ov + 5] + (J1 - J0) * w0 * w1
        r[ov + 2] += mass[i] * g_eff
        if g_x != 0.0:
            r[ov] += mass[i] * g_x
        r[nq + nv + i] = p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3 - 1.0
        if P[i] != 0.0 or use_aero:
            R = rotation_matrix(z[oq + 3 : oq + 7])
            for a in range(3):
                r[ov + a] -= P[i] * R[a, 2]
                r[ov + 3 + a] -= P[i] * ez_m[a]
            if use_aero:
                f = aero_f[i]
                F = R @ f
                M = np.cross(c_ac, f)
                for a in range(3):
                    r[ov + a] -= F[a]
                    r[ov + 3 + a] -= M[a]
    # root element
    y = np.zeros(3)
    y[0] = psi
    qdot = np.zeros(14)
    for h in range(nh):
        y[1 + h] = z[h]
    pose = np.empty(7)
    jc = np.empty((7, 3))
    chain_pose_into(y, chain_par, pose, jc, np.empty((7, 3, 3)), np.empty(126), False)
    s = np.zeros(6)
    G14 = np.zeros((6, 14))  # the generated kernel writes only structural non-zeros
    inner_strain_grad(pose, z[nh : nh + 7], np.zeros(3), c_in[0], s, G14)
    # coordinate rates of the chain end and of body 1
    yd = np.zeros(3)
    yd[0] = omega
    for h in range(nh):
        yd[1 + h] = z[nq + h]
    qdot[:7] = jc @ yd
    _pose_rate(z, nh, nq, 0, qdot, 7)
    sdot = G14 @ qdot
    energy += 0.5 * np.sum(k[0] * s * s)
    dissip += beta * np.sum(k[0] * sdot * sdot)
    f = k[0] * (s + beta * sdot)
    fq = -(G14.T @ f)
    # generalised force on the hinge angles and hub azimuth: fq_A . d pose / d y
    fy = jc.T @ fq[:7]
    for h in range(nh):
        r[nq + h] -= fy[1 + h]
    _add_body_force(r, z, nh, nq, 0, fq, 7)
    q_psi = fy[0]
    for j in range(1, N):
        oa = nh + 7 * (j - 1)
        inner_strain_grad(z[oa : oa + 7], z[oa + 7 : oa + 14], c_out[j - 1], c_in[j], s, G14)
        _pose_rate(z, nh, nq, j - 1, qdot, 0)
        _pose_rate(z, nh, nq, j, qdot, 7)
        sdot = G14 @ qdot
        energy += 0.5 * np.sum(k[j] * s * s)
        dissip += beta * np.sum(k[j] * sdot * sdot)
        f = k[j] * (s + beta * sdot)
        fq = -(G14.T @ f)
        _add_body_force(r, z, nh, nq, j - 1, fq, 0)
        _add_body_force(r, z, nh, nq, j, fq, 7)
    return q_psi, energy, dissip


@njit(cache=True)
def _pose_rate(z, nh, nq, i, qdot, off):
    """Coordinate rates (xdot, pdot = L(p) w / 2) of body ``i`` into ``qdot[off:off+7]``."""
    oq = nh + 7 * i
    ov = nq + nh + 6 * i
    p0, p1, p2, p3 = z[oq + 3], z[oq + 4], z[oq + 5], z[oq + 6]
    w0, w1, w2 = z[ov + 3], z[ov + 4], z[ov + 5]
    qdot[off] = z[ov]
    qdot[off + 1] = z[ov + 1]
    qdot[off + 2] = z[ov + 2]
    qdot[off + 3] = 0.5 * (-p1 * w0 - p2 * w1 - p3 * w2)
    qdot[off + 4] = 0.5 * (p0 * w0 - p3 * w1 + p2 * w2)
    qdot[off + 5] = 0.5 * (p3 * w0 + p0 * w1 - p1 * w2)
    qdot[off + 6] = 0.5 * (-p2 * w0 + p1 * w1 + p0 * w2)


@njit(cache=True)
def _add_body_force(r, z, nh, nq, i, fq, off):
    """Subtract the coordinate-space force ``fq[off:off+7]`` on body ``i`` from its rows."""
    oq = nh + 7 * i
    ov = nq + nh + 6 * i
    for a in range(3):
        r[ov + a] -= fq[off + a]
    m = _body_moment(z[oq + 3 : oq + 7], fq[off + 3 : off + 7])
    for a in range(3):
        r[ov + 3 + a] -= m[a]


@njit(cache=True)
def _root_element(q, v, psi, omega, nh, c_in0, k0, beta, chain_par):
    """Root element in its local coordinates ``(psi, a1, a2, x_1, p_1)``.

    Returns the coordinate-space force and derivatives of :func:`spring_core`, the
    energy and dissipation, and the local ``qdot``, velocities and coordinates.
    """
    y = np.zeros(3)
    y[0] = psi
    ydot = np.zeros(3)
    ydot[0] = omega
    for h in range(nh):
        y[1 + h] = q[h]
        ydot[1 + h] = v[h]
    pose, jc, hc = chain_pose(y, chain_par)
    qb = q[nh : nh + 7].copy()
    s = np.zeros(6)
    G14 = np.zeros((6, 14))
    H14 = np.zeros((6, 14, 14))
    inner_strain(pose, qb, np.zeros(3), c_in0, s, G14, H14)
    G = np.zeros((6, 10))
    H = np.zeros((6, 10, 10))
    jct = np.ascontiguousarray(jc.T)
    for m in range(6):
        GA = G14[m, :7]
        G[m, :3] = GA @ jc
        G[m, 3:] = G14[m, 7:]
        HAA = np.ascontiguousarray(H14[m, :7, :7])
        H[m, :3, :3] = jct @ HAA @ jc
        for c7 in range(7):
            H[m, :3, :3] += GA[c7] * hc[c7]
        HAB = jct @ np.ascontiguousarray(H14[m, :7, 7:])
        H[m, :3, 3:] = HAB
        H[m, 3:, :3] = HAB.T
        H[m, 3:, 3:] = H14[m, 7:, 7:]
    qloc = np.zeros(10)
    qloc[:3] = y
    qloc[3:] = qb
    vloc = np.zeros(9)
    vloc[:3] = ydot
    vloc[3:] = v[nh : nh + 6]
    qdot = np.zeros(10)
    qdot[:3] = ydot
    qdot[3:6] = vloc[3:6]
    qdot[6:] = 0.5 * (lmat(qb[3:].copy()) @ vloc[6:9])
    fq, dfq, dfqd, en, dis = spring_core(s, G, H, k0, beta, qdot)
    return fq, dfq, dfqd, en, dis, qdot, vloc, qloc


@njit(cache=True)
def root_hub_coupling(z, psi, omega, nh, N, c_in0, k0, beta, chain_par):
    """Coupling of one blade with a free hub azimuth through its root element.

    Returns
    -------
    dr_dpsi, dr_domega : ndarray, shape (n,)
        Derivatives of the blade residual w.r.t. the hub azimuth and speed.
    q_psi : float, N m
        Generalised force of the root element on the hub azimuth.
    dq_dz : ndarray, shape (n,)
        ``d Q_psi / d z_b``.
    dq_dpsi, dq_domega : float
    """
    nq = nh + 7 * N
    nv = nh + 6 * N
    n = nq + nv + N
    q = z[:nq]
    v = z[nq : nq + nv]
    fq, dfq, dfqd, _, _, qdot, vloc, qloc = _root_element(q, v, psi, omega, nh, c_in0, k0,
                                                          beta, chain_par)
    # augmented layout [q, psi, v, omega, mu]: psi is coordinate nq, omega velocity nv
    na = n + 2
    ra = np.zeros(na)
    Ja = np.zeros((na, na))
    qmap = -np.ones(10, dtype=np.int64)
    vmap = -np.ones(9, dtype=np.int64)
    qmap[0] = nq
    vmap[0] = nv
    for h in range(nh):
        qmap[1 + h] = h
        vmap[1 + h] = h
    for c7 in range(7):
        qmap[3 + c7] = nh + c7
    for c6 in range(6):
        vmap[3 + c6] = nh + c6
    pblocks = np.array([[6, 6]], dtype=np.int64)
    Q = _scatter_spring(ra, Ja, nq + 1, fq, dfq, dfqd, qmap, vmap, pblocks, 9, qdot, vloc,
                        qloc, True)
    dr_dpsi = np.zeros(n)
    dr_domega = np.zeros(n)
    dq_dz = np.zeros(n)
    for a in range(nv):
        dr_dpsi[nq + a] = Ja[nq + 1 + a, nq]
        dr_domega[nq + a] = Ja[nq + 1 + a, nq + 1 + nv]
    row = nq + 1 + nv  # -Q_psi row
    for c in range(nq):
        dq_dz[c] = -Ja[row, c]
    for a in range(nv):
        dq_dz[nq + a] = -Ja[row, nq + 1 + a]
    return dr_dpsi, dr_domega, Q[0], dq_dz, -Ja[row, nq], -Ja[row, row]


def blade_tangent_basis(model: UserModel, zb: np.ndarray) -> np.ndarray:
    """Null-space basis of one blade's constraints: ``dq = T dtheta``, shape (n_q, n_v).

    The independent coordinates ``theta`` follow the velocity layout ``v_b``: hinge angles
    and body positions map one-to-one; each body's Euler parameters move along
    ``dp = L(p) dphi / 2`` (a small body-frame rotation ``dphi``, the kinematics
    ``pdot = L(p) w / 2``), orthogonal to ``p``, so ``B T = 2 p^T L(p) / 2 = 0``.

    Parameters
    ----------
    model : UserModel
    zb : ndarray, shape (n_blade_state,) or (n_q,)
        The blade state (only its Euler parameters are read).
    """
    from rotorid.multibody.quaternion import lmat

    nh, N = model.n_hinges, model.n_bodies
    T = np.zeros((model.n_q, model.n_v))
    for h in range(nh):
        T[h, h] = 1.0
    for i in range(N):
        oq, ov = model.q_index(i), model.v_index(i)
        T[oq : oq + 3, ov : ov + 3] = np.eye(3)
        T[oq + 3 : oq + 7, ov + 3 : ov + 6] = 0.5 * lmat(np.ascontiguousarray(zb[oq + 3 : oq + 7]))
    return T
