"""Fast exact Jacobian of one blade's DAE residual (seed eq. 5 and 11).

:func:`blade_jacobian` computes the same ``J = dr/dz`` (at fixed ``zdot``) and
``Jp = dr/dP`` as :func:`rotorid.multibody.system.blade_residual` with ``use_aero=False``
and ``want_jac=True``, for the Kalman filter's step Jacobians (the filter evaluates one
exact Jacobian per blade and step, see :mod:`rotorid.estimation.rotor_filter`): about
9 us instead of 65 us per call on the paper blade (n = 60, one core;
``bench/bench_user_model.py``). The residual itself is not computed: that is
:func:`rotorid.multibody.system.blade_residual_only`. Gravity is a constant force and
does not enter the Jacobian, so ``g_eff`` is not an argument.

What makes it faster
--------------------
``blade_residual`` maps each elastic element's coordinate-space force ``fq`` (see
:func:`rotorid.multibody.springs.spring_core`) to velocity space with dense products by
the coordinate-rate map ``T`` (``qdot = T v``: the identity on hinge angles and body
positions, ``L(p)/2`` on Euler parameters) and dense ``dqdot/dq``. Here, with
``Gv = G T`` (the strain gradient w.r.t. the velocities, formed block by block) and
``A = G + beta (H qdot + G dqdot/dq)`` (``d s/dq + beta d sdot/dq`` at fixed ``v``),

.. math::

    Q = T^T f_q = -G_v^T f, \\qquad f = K (s + \\beta \\dot s),

    \\frac{\\partial Q}{\\partial q} = -G_v^T K A - T^T \\sum_m f_m H_m
        + \\frac{\\partial T^T}{\\partial q} f_q, \\qquad
    \\frac{\\partial Q}{\\partial v} = -\\beta\\, G_v^T K G_v,

where ``dqdot/dq`` is non-zero only in the 4x4 Euler-parameter blocks (``W(w)/2``) and
``d(T^T)/dq fq`` only in the (w, p) blocks (``1/2 d(L(p)^T fq_p)/dp``). The Hessian
contractions ``sum_m f_m H_m`` and ``H_m qdot`` skip the structural zeros of the strain
Hessian (the rotational strains are bilinear in ``p_A, p_B``; the translational ones have
no (x, x) or (x, p_B) terms). The residual carries ``-Q``, hence ``J -= dQ``.

The root element joins the pitch-bearing frame (a function of ``y = (psi, a_1, a_2)``,
:func:`rotorid.multibody.joints.chain_pose`) to body 1. Its strain in the local
coordinates ``(y, x_1, p_1)`` is composed with the chain pose by the chain rule, without
forming the 10x10 local Hessians: with ``jc = d pose/dy`` and ``hc`` its second
derivatives, ``G_y = G_A jc``, ``(H qdot)_y = jc^T (H qdot)_A + G_A (hc ydot)`` and
``(sum f H)_yy = jc^T (sum f H)_AA jc - fq_A . hc``. The chain pose and its derivatives
are computed by :func:`rotorid.multibody.joints.chain_pose_into` with scalar code: ``chain_pose`` builds them
from many small matrix products and costs more than the whole Jacobian (14 us with the
Hessian, 8 us without, against 0.5 us). The hub azimuth ``psi`` is prescribed (not a
state): its rows and columns are skipped, only its rate ``omega`` enters ``qdot``.

The work arrays are views of one float and one integer buffer allocated once per call;
the kernel releases the GIL (it runs one blade per thread).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rotorid.multibody._strain_kernels import inner_strain
from rotorid.multibody.joints import chain_pose_into
from rotorid.multibody.system import _pose_rate

__all__ = ["blade_jacobian"]

# Layout of the float work buffer of blade_jacobian (offsets, sizes).
_S, _NS = 0, 6
_G, _NG = _S + _NS, 6 * 14
_H, _NH = _G + _NG, 6 * 14 * 14
_QD, _NQD = _H + _NH, 14
_F, _NF = _QD + _NQD, 6
_HF, _NHF = _F + _NF, 14 * 14
_D, _ND = _HF + _NHF, 6 * 14
_FQ, _NFQ = _D + _ND, 14
_GV, _NGV = _FQ + _NFQ, 6 * 12
_KGV, _NKGV = _GV + _NGV, 6 * 12
_A, _NA = _KGV + _NKGV, 6 * 14
_X, _NX = _A + _NA, 12 * 14
_YV, _NYV = _X + _NX, 12 * 12
_GL, _NGL = _YV + _NYV, 6 * 10
_DL, _NDL = _GL + _NGL, 6 * 10
_HFL, _NHFL = _DL + _NDL, 10 * 10
_FQL, _NFQL = _HFL + _NHFL, 10
_POSE, _NPOSE = _FQL + _NFQL, 7
_JC, _NJC = _POSE + _NPOSE, 7 * 3
_HC, _NHC = _JC + _NJC, 7 * 3 * 3
_HCY, _NHCY = _HC + _NHC, 7 * 3
_CW, _NCW = _HCY + _NHCY, 3 * 3 * 3 * 3 + 3 * 3 * 4 + 9
_Y, _NY = _CW + _NCW, 6
_C0, _NC0 = _Y + _NY, 3
_NBUF = _C0 + _NC0


@njit(cache=True, nogil=True)
def _strain_contractions(H, f, qd, Hf, D):  # pragma: no cover
    """``Hf = sum_m f_m H_m`` (14, 14) and ``D[m] = H_m qd`` (6, 14) of an inner element.

    Only the structurally non-zero blocks of the strain Hessian are visited (coordinates
    ``x_A 0:3, p_A 3:7, x_B 7:10, p_B 10:14``): the translational strains (m < 3) have
    blocks ``(p_A, *)``, ``(x_A | x_B, p_A)``, ``(p_B, p_A | p_B)`` and their transposes;
    the rotational strains (m >= 3) only ``(p_A, p_B)`` and ``(p_B, p_A)``.
    """
    for c in range(14):
        for d in range(14):
            Hf[c, d] = 0.0
    for m in range(6):
        for c in range(14):
            D[m, c] = 0.0
    for m in range(3):
        fm = f[m]
        # rows p_A: every column
        for c in range(3, 7):
            acc = 0.0
            for d in range(14):
                h = H[m, c, d]
                Hf[c, d] += fm * h
                acc += h * qd[d]
            D[m, c] = acc
        # rows x_A, x_B: columns p_A only
        for c in (0, 1, 2, 7, 8, 9):
            acc = 0.0
            for d in range(3, 7):
                h = H[m, c, d]
                Hf[c, d] += fm * h
                acc += h * qd[d]
            D[m, c] = acc
        # rows p_B: columns p_A and p_B
        for c in range(10, 14):
            acc = 0.0
            for d in range(3, 7):
                h = H[m, c, d]
                Hf[c, d] += fm * h
                acc += h * qd[d]
            for d in range(10, 14):
                h = H[m, c, d]
                Hf[c, d] += fm * h
                acc += h * qd[d]
            D[m, c] = acc
    for m in range(3, 6):
        fm = f[m]
        for c in range(3, 7):
            acc = 0.0
            for d in range(10, 14):
                h = H[m, c, d]
                Hf[c, d] += fm * h
                Hf[d, c] += fm * h
                acc += h * qd[d]
            D[m, c] = acc
        for c in range(10, 14):
            acc = 0.0
            for d in range(3, 7):
                acc += H[m, c, d] * qd[d]
            D[m, c] = acc


@njit(cache=True, nogil=True)
def _strain_rate_force(s, G, qd, k, beta, f, fq):  # pragma: no cover
    """``f = K (s + beta G qd)`` (6,) and ``fq = -G^T f`` (14,) of an element."""
    for m in range(6):
        sd = 0.0
        for c in range(14):
            sd += G[m, c] * qd[c]
        f[m] = k[m] * (s[m] + beta * sd)
    for c in range(14):
        acc = 0.0
        for m in range(6):
            acc += G[m, c] * f[m]
        fq[c] = -acc


@njit(cache=True, nogil=True)
def _element_jacobian(J, z, nq, k, beta, nc, nvl, G, D, Hf, fq, sc, qmap, vmap, contiguous,
                      cp0, vw0, cp1, vw1, npb, Gv, KGv, A, X, Y):  # pragma: no cover
    """Subtract one element's ``dQ/dq`` and ``dQ/dv`` (velocity space) from ``J``.

    Parameters
    ----------
    J : ndarray, shape (n, n)
        Blade Jacobian, updated in the dynamic rows ``nq + vmap``.
    z : ndarray, shape (n,)
        Blade state (the element's Euler parameters and angular velocities are read from
        it through ``qmap`` and ``vmap``).
    nq : int
        Number of coordinates of the blade (offset of the velocities in ``z``).
    k : ndarray, shape (6,); beta : float, s
        Stiffness and damping coefficient.
    nc, nvl : int
        Number of local coordinates and velocities of the element.
    G, D : ndarray, shape (6, >= nc)
        Strain gradient ``ds/dc`` and ``H_m qdot`` in local coordinates.
    Hf : ndarray, shape (>= nc, >= nc)
        ``sum_m f_m H_m``.
    fq : ndarray, shape (>= nc,)
        Coordinate-space force ``-G^T f`` (read on the Euler-parameter blocks only).
    sc : ndarray of int, shape (>= nvl,)
        Local coordinate of each local velocity, -1 inside an Euler-parameter block.
    qmap, vmap : ndarray of int, shapes (>= nc,), (>= nvl,)
        Blade coordinate index of each local coordinate, blade velocity index of each
        local velocity (-1: not a state, e.g. the hub azimuth).
    contiguous : bool
        ``qmap`` and ``vmap`` are ranges (no -1): a faster scatter.
    cp0, vw0, cp1, vw1 : int
        Local coordinate offset of each Euler-parameter block and the local velocity
        offset of its angular velocity; ``npb`` (1 or 2) blocks.
    Gv, KGv, A, X, Y : ndarray
        Scratch, shapes (6, >= nvl), (6, >= nvl), (6, >= nc), (>= nvl, >= nc),
        (>= nvl, >= nvl).
    """
    hb = 0.5 * beta
    # Gv = G T, A = G + beta (D + G dqdot/dq)
    for m in range(6):
        for c in range(nc):
            A[m, c] = G[m, c] + beta * D[m, c]
        for a in range(nvl):
            if sc[a] >= 0:
                Gv[m, a] = G[m, sc[a]]
    for b in range(npb):
        cp = cp0 if b == 0 else cp1
        vw = vw0 if b == 0 else vw1
        p0, p1, p2, p3 = z[qmap[cp]], z[qmap[cp + 1]], z[qmap[cp + 2]], z[qmap[cp + 3]]
        w0 = z[nq + vmap[vw]]
        w1 = z[nq + vmap[vw + 1]]
        w2 = z[nq + vmap[vw + 2]]
        for m in range(6):
            g0, g1, g2, g3 = G[m, cp], G[m, cp + 1], G[m, cp + 2], G[m, cp + 3]
            # 1/2 L(p)^T g
            Gv[m, vw] = 0.5 * (-g0 * p1 + g1 * p0 + g2 * p3 - g3 * p2)
            Gv[m, vw + 1] = 0.5 * (-g0 * p2 - g1 * p3 + g2 * p0 + g3 * p1)
            Gv[m, vw + 2] = 0.5 * (-g0 * p3 + g1 * p2 - g2 * p1 + g3 * p0)
            # beta/2 W(w)^T g
            A[m, cp] += hb * (g1 * w0 + g2 * w1 + g3 * w2)
            A[m, cp + 1] += hb * (-g0 * w0 - g2 * w2 + g3 * w1)
            A[m, cp + 2] += hb * (-g0 * w1 + g1 * w2 - g3 * w0)
            A[m, cp + 3] += hb * (-g0 * w2 - g1 * w1 + g2 * w0)
    for m in range(6):
        km = k[m]
        for a in range(nvl):
            KGv[m, a] = km * Gv[m, a]
    # X = T^T Hf - d(T^T fq)/dq
    for a in range(nvl):
        ca = sc[a]
        if ca >= 0:
            for c in range(nc):
                X[a, c] = Hf[ca, c]
    for b in range(npb):
        cp = cp0 if b == 0 else cp1
        vw = vw0 if b == 0 else vw1
        p0, p1, p2, p3 = z[qmap[cp]], z[qmap[cp + 1]], z[qmap[cp + 2]], z[qmap[cp + 3]]
        for c in range(nc):
            h0, h1, h2, h3 = Hf[cp, c], Hf[cp + 1, c], Hf[cp + 2, c], Hf[cp + 3, c]
            X[vw, c] = 0.5 * (-h0 * p1 + h1 * p0 + h2 * p3 - h3 * p2)
            X[vw + 1, c] = 0.5 * (-h0 * p2 - h1 * p3 + h2 * p0 + h3 * p1)
            X[vw + 2, c] = 0.5 * (-h0 * p3 + h1 * p2 - h2 * p1 + h3 * p0)
        y0, y1, y2, y3 = 0.5 * fq[cp], 0.5 * fq[cp + 1], 0.5 * fq[cp + 2], 0.5 * fq[cp + 3]
        # 1/2 d (L(p)^T fq_p) / dp
        X[vw, cp] -= y1
        X[vw, cp + 1] += y0
        X[vw, cp + 2] += y3
        X[vw, cp + 3] -= y2
        X[vw + 1, cp] -= y2
        X[vw + 1, cp + 1] -= y3
        X[vw + 1, cp + 2] += y0
        X[vw + 1, cp + 3] += y1
        X[vw + 2, cp] -= y3
        X[vw + 2, cp + 1] += y2
        X[vw + 2, cp + 2] -= y1
        X[vw + 2, cp + 3] += y0
    # -dQ/dq = Gv^T K A + X, -dQ/dv = beta Gv^T K Gv (into Y)
    for a in range(nvl):
        for b in range(nvl):
            Y[a, b] = 0.0
    for m in range(6):
        for a in range(nvl):
            kg = KGv[m, a]
            for c in range(nc):
                X[a, c] += kg * A[m, c]
            kb = beta * kg
            for b in range(nvl):
                Y[a, b] += kb * Gv[m, b]
    # J -= dQ: scatter the live rows and columns
    if contiguous:
        q0 = qmap[0]
        v0 = nq + vmap[0]
        for a in range(nvl):
            for c in range(nc):
                J[v0 + a, q0 + c] += X[a, c]
            for b in range(nvl):
                J[v0 + a, v0 + b] += Y[a, b]
        return
    for a in range(nvl):
        ga = vmap[a]
        if ga < 0:
            continue
        row = nq + ga
        for c in range(nc):
            gc = qmap[c]
            if gc >= 0:
                J[row, gc] += X[a, c]
        for b in range(nvl):
            gb = vmap[b]
            if gb >= 0:
                J[row, nq + gb] += Y[a, b]


@njit(cache=True, nogil=True)
def blade_jacobian(z, zdot, psi, omega, nh, mass, inertia, c_in, c_out, k, beta,
                   chain_par, hinge_damp, P, c_ac, J, Jp):  # pragma: no cover
    """Exact Jacobians of one blade's residual, written into preallocated arrays.

    Writes ``J = dr/dz`` at fixed ``zdot`` and ``Jp = dr/dP`` of
    :func:`rotorid.multibody.system.blade_residual` without aerodynamics
    (``use_aero=False``); the same numbers as ``blade_residual(..., want_jac=True)[1:3]``
    up to rounding. The arrays are zeroed first.

    Parameters
    ----------
    z : ndarray, shape (n,)
        Blade state ``[q, v, mu]``, ``n = 2 n_h + 14 N``.
    zdot : ndarray, shape (n,)
        Its time derivative; the Jacobian does not depend on it (accepted for the
        signature of ``blade_residual``).
    psi : float, rad
        Hub azimuth of this blade.
    omega : float, rad/s
        Hub speed.
    nh : int
        Number of free hinges (0, 1 or 2).
    mass : ndarray, shape (N,), kg
    inertia : ndarray, shape (N, 3), kg m^2
        Principal body inertias.
    c_in, c_out : ndarray, shape (N, 3), m
        Body-frame offsets of the inboard and outboard segment ends.
    k : ndarray, shape (N, 6)
        Element stiffnesses (row 0: root element), N/m and N m/rad.
    beta : float, s
        Stiffness-proportional damping coefficient.
    chain_par : ndarray, shape (13,)
        :attr:`rotorid.multibody.joints.HingeChain.params`.
    hinge_damp : ndarray, shape (nh,), N m s/rad
    P : ndarray, shape (N,), N
        Input force magnitudes along each body's local ``z``.
    c_ac : ndarray, shape (3,), m
        Body-frame point of application of the input forces.
    J : ndarray, shape (n, n)
        Out: ``dr/dz``.
    Jp : ndarray, shape (n, N)
        Out: ``dr/dP``.
    """
    N = mass.shape[0]
    nq = nh + 7 * N
    nv = nh + 6 * N
    n = nq + nv + N
    for i in range(n):
        for j in range(n):
            J[i, j] = 0.0
        for j in range(N):
            Jp[i, j] = 0.0
    # Everything in buf is written before it is read except the structural zeros of the
    # strain kernels' G and H (the generated code writes only the non-zeros), the absent
    # hinges' angles and rates and the root element's zero offset: zero those only.
    buf = np.empty(_NBUF)
    buf[_G : _H + _NH] = 0.0
    buf[_Y : _NBUF] = 0.0
    s = buf[_S : _S + _NS]
    G14 = buf[_G : _G + _NG].reshape((6, 14))
    H14 = buf[_H : _H + _NH].reshape((6, 14, 14))
    qd = buf[_QD : _QD + _NQD]
    f = buf[_F : _F + _NF]
    Hf = buf[_HF : _HF + _NHF].reshape((14, 14))
    D = buf[_D : _D + _ND].reshape((6, 14))
    fq = buf[_FQ : _FQ + _NFQ]
    Gv = buf[_GV : _GV + _NGV].reshape((6, 12))
    KGv = buf[_KGV : _KGV + _NKGV].reshape((6, 12))
    A = buf[_A : _A + _NA].reshape((6, 14))
    X = buf[_X : _X + _NX].reshape((12, 14))
    Y = buf[_YV : _YV + _NYV].reshape((12, 12))
    imap = np.empty(66, dtype=np.int64)
    Gl = buf[_GL : _GL + _NGL].reshape((6, 10))
    Dl = buf[_DL : _DL + _NDL].reshape((6, 10))
    Hfl = buf[_HFL : _HFL + _NHFL].reshape((10, 10))
    fql = buf[_FQL : _FQL + _NFQL]
    pose = buf[_POSE : _POSE + _NPOSE]
    jc = buf[_JC : _JC + _NJC].reshape((7, 3))
    hc = buf[_HC : _HC + _NHC].reshape((7, 3, 3))
    hcy = buf[_HCY : _HCY + _NHCY].reshape((7, 3))
    cwork = buf[_CW : _CW + _NCW]
    y = buf[_Y : _Y + 3]
    ydot = buf[_Y + 3 : _Y + 6]
    zero3 = buf[_C0 : _C0 + _NC0]

    # hinges: kinematics qdot - u and the damper
    for h in range(nh):
        J[h, nq + h] = -1.0
        J[nq + h, nq + h] = hinge_damp[h]
    # bodies: kinematics, constraint, gyroscopic moment, input load
    m0, m1 = c_ac[1], -c_ac[0]  # c_ac x e_z
    for i in range(N):
        oq = nh + 7 * i
        ov = nq + nh + 6 * i
        im = nq + nv + i
        p0, p1, p2, p3 = z[oq + 3], z[oq + 4], z[oq + 5], z[oq + 6]
        w0, w1, w2 = z[ov + 3], z[ov + 4], z[ov + 5]
        mu2 = 2.0 * z[im]
        for a in range(3):
            J[oq + a, ov + a] = -1.0
        # pdot - L(p) w / 2 + 2 p mu: d/dp = -W(w)/2 + 2 mu I, d/dw = -L(p)/2, d/dmu = 2 p
        r = oq + 3
        J[r, r], J[r, r + 1], J[r, r + 2], J[r, r + 3] = mu2, 0.5 * w0, 0.5 * w1, 0.5 * w2
        J[r + 1, r], J[r + 1, r + 1] = -0.5 * w0, mu2
        J[r + 1, r + 2], J[r + 1, r + 3] = -0.5 * w2, 0.5 * w1
        J[r + 2, r], J[r + 2, r + 1] = -0.5 * w1, 0.5 * w2
        J[r + 2, r + 2], J[r + 2, r + 3] = mu2, -0.5 * w0
        J[r + 3, r], J[r + 3, r + 1] = -0.5 * w2, -0.5 * w1
        J[r + 3, r + 2], J[r + 3, r + 3] = 0.5 * w0, mu2
        cw = ov + 3
        J[r, cw], J[r, cw + 1], J[r, cw + 2] = 0.5 * p1, 0.5 * p2, 0.5 * p3
        J[r + 1, cw], J[r + 1, cw + 1], J[r + 1, cw + 2] = -0.5 * p0, 0.5 * p3, -0.5 * p2
        J[r + 2, cw], J[r + 2, cw + 1], J[r + 2, cw + 2] = -0.5 * p3, -0.5 * p0, 0.5 * p1
        J[r + 3, cw], J[r + 3, cw + 1], J[r + 3, cw + 2] = 0.5 * p2, -0.5 * p1, -0.5 * p0
        J[r, im], J[r + 1, im], J[r + 2, im], J[r + 3, im] = 2 * p0, 2 * p1, 2 * p2, 2 * p3
        J[im, r], J[im, r + 1], J[im, r + 2], J[im, r + 3] = 2 * p0, 2 * p1, 2 * p2, 2 * p3
        # w x (Jd w): d/dw = [w x] diag(Jd) - [(Jd w) x]
        J0, J1, J2 = inertia[i, 0], inertia[i, 1], inertia[i, 2]
        J[cw, cw + 1] = (J2 - J1) * w2
        J[cw, cw + 2] = (J2 - J1) * w1
        J[cw + 1, cw] = (J0 - J2) * w2
        J[cw + 1, cw + 2] = (J0 - J2) * w0
        J[cw + 2, cw] = (J1 - J0) * w1
        J[cw + 2, cw + 1] = (J1 - J0) * w0
        # input force -P R e_z (fixed frame) and moment -P c_ac x e_z (body frame)
        Pi = 2.0 * P[i]
        J[ov, r], J[ov, r + 1], J[ov, r + 2], J[ov, r + 3] = (
            -Pi * p2, -Pi * p3, -Pi * p0, -Pi * p1)
        J[ov + 1, r], J[ov + 1, r + 1], J[ov + 1, r + 2], J[ov + 1, r + 3] = (
            Pi * p1, Pi * p0, -Pi * p3, -Pi * p2)
        J[ov + 2, r], J[ov + 2, r + 1], J[ov + 2, r + 2], J[ov + 2, r + 3] = (
            -Pi * p0, Pi * p1, Pi * p2, -Pi * p3)
        Jp[ov, i] = -2.0 * (p1 * p3 + p0 * p2)
        Jp[ov + 1, i] = -2.0 * (p2 * p3 - p0 * p1)
        Jp[ov + 2, i] = -(p0 * p0 - p1 * p1 - p2 * p2 + p3 * p3)
        Jp[cw, i] = -m0
        Jp[cw + 1, i] = -m1

    # root element, local coordinates (psi, a1, a2, x_1, p_1), velocities
    # (psi_dot, u1, u2, xd_1, w_1)
    y[0] = psi
    ydot[0] = omega
    for h in range(nh):
        y[1 + h] = z[h]
        ydot[1 + h] = z[nq + h]
    chain_pose_into(y, chain_par, pose, jc, hc, cwork)
    inner_strain(pose, z[nh : nh + 7], zero3, c_in[0], s, G14, H14)
    for c in range(7):
        qd[c] = jc[c, 0] * ydot[0] + jc[c, 1] * ydot[1] + jc[c, 2] * ydot[2]
    _pose_rate(z, nh, nq, 0, qd, 7)
    _strain_rate_force(s, G14, qd, k[0], beta, f, fq)
    _strain_contractions(H14, f, qd, Hf, D)
    for c in range(7):
        for i in range(3):
            hcy[c, i] = hc[c, i, 0] * ydot[0] + hc[c, i, 1] * ydot[1] + hc[c, i, 2] * ydot[2]
    for m in range(6):
        for i in range(3):
            g = 0.0
            d = 0.0
            for c in range(7):
                g += G14[m, c] * jc[c, i]
                d += D[m, c] * jc[c, i] + G14[m, c] * hcy[c, i]
            Gl[m, i] = g
            Dl[m, i] = d
        for c in range(7):
            Gl[m, 3 + c] = G14[m, 7 + c]
            Dl[m, 3 + c] = D[m, 7 + c]
    # Hfl = [[jc^T Hf_AA jc - fq_A . hc, jc^T Hf_AB], [Hf_BA jc, Hf_BB]]; (Hf_AA jc) in X
    for c in range(7):
        for i in range(3):
            acc = 0.0
            for d in range(7):
                acc += Hf[c, d] * jc[d, i]
            X[c, i] = acc
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for c in range(7):
                acc += jc[c, i] * X[c, j] - fq[c] * hc[c, i, j]
            Hfl[i, j] = acc
        for d in range(7):
            acc = 0.0
            for c in range(7):
                acc += jc[c, i] * Hf[c, 7 + d]
            Hfl[i, 3 + d] = acc
            Hfl[3 + d, i] = acc
    for c in range(7):
        for d in range(7):
            Hfl[3 + c, 3 + d] = Hf[7 + c, 7 + d]
    for c in range(4):
        fql[6 + c] = fq[10 + c]
    # local -> blade indices (-1: the prescribed azimuth, absent hinges)
    qmap, vmap, sc = imap[0:10], imap[10:19], imap[19:28]
    qmap[0], vmap[0] = -1, -1
    for h in range(2):
        qmap[1 + h] = h if h < nh else -1
        vmap[1 + h] = h if h < nh else -1
    for c in range(7):
        qmap[3 + c] = nh + c
    for c in range(6):
        vmap[3 + c] = nh + c
        sc[c] = c
    sc[6], sc[7], sc[8] = -1, -1, -1
    _element_jacobian(J, z, nq, k[0], beta, 10, 9, Gl, Dl, Hfl, fql, sc, qmap, vmap, False,
                      6, 6, 0, 0, 1, Gv, KGv, A, X, Y)

    # inner elements between bodies j-1 and j: coordinates (x, p) of both, velocities
    # (xd, w) of both, contiguous in the blade state
    qmap, vmap, sc = imap[28:42], imap[42:54], imap[54:66]
    for a in range(3):
        sc[a], sc[3 + a], sc[6 + a], sc[9 + a] = a, -1, 7 + a, -1
    for j in range(1, N):
        oa = nh + 7 * (j - 1)
        va = nh + 6 * (j - 1)
        inner_strain(z[oa : oa + 7], z[oa + 7 : oa + 14], c_out[j - 1], c_in[j], s, G14,
                     H14)
        _pose_rate(z, nh, nq, j - 1, qd, 0)
        _pose_rate(z, nh, nq, j, qd, 7)
        _strain_rate_force(s, G14, qd, k[j], beta, f, fq)
        _strain_contractions(H14, f, qd, Hf, D)
        for c in range(14):
            qmap[c] = oa + c
        for c in range(12):
            vmap[c] = va + c
        _element_jacobian(J, z, nq, k[j], beta, 14, 12, G14, D, Hf, fq, sc, qmap, vmap,
                          True, 3, 3, 10, 9, 2, Gv, KGv, A, X, Y)
