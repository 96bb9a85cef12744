"""Compiled blade step and blade filter loop of :mod:`rotorid.estimation.rotor_filter`.

One numba call per blade step (:func:`blade_step`: modified Newton, exact Jacobian at the
converged state, ``F`` and ``G`` by the implicit function theorem) and one per stretch of
filter steps (:func:`filter_steps`: model step, covariance prediction, measurement,
Joseph update and constraint projection for many steps). They compute what
``BladeFilterModel.step`` and :func:`rotorid.estimation.akf.predict` /
:func:`~rotorid.estimation.akf.update` compute in Python, with the same compiled
kernels (:func:`rotorid.multibody.system.blade_residual`,
:mod:`rotorid.estimation._kernels`), and release the GIL so blades can run on
different threads. The maths is documented in :mod:`rotorid.estimation.rotor_filter`;
these functions are private.

Status codes returned by :func:`filter_steps` (the step is then redone in Python, which
raises the canonical error or handles the case): ``STOP_NONE`` (all steps done),
``STOP_FALLBACK`` (a measurement is missing: the Python path handles dropouts),
``STOP_FAILED`` (Newton, a non-finite value or a covariance check failed).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rotorid.estimation._kernels import propagate_covariance, symmetrise_and_scan
from rotorid.multibody.stepper import generator_blade_vector, rotate_blade_vector
from rotorid.multibody.system import blade_residual, blade_residual_only

STOP_NONE = 0
STOP_FALLBACK = 1
STOP_FAILED = 2

# a covariance diagonal below -_DIAG_RTOL * max diagonal is divergence (as akf._DIAG_RTOL)
_DIAG_RTOL = 1e-10


@njit(cache=True, nogil=True)
def _bdf_rate(zb, hrot, a0, a1, h, w, nh, N, gen, zdot):  # pragma: no cover
    """``zdot = (a0 z + a1 G(w h) z_k) / h + w K z`` (``hrot = G(w h) z_k``)."""
    n = zb.shape[0]
    for i in range(n):
        zdot[i] = (a0 * zb[i] + a1 * hrot[i]) / h
    if w != 0.0:
        generator_blade_vector(zb, nh, N, gen)
        for i in range(n):
            zdot[i] += w * gen[i]


@njit(cache=True, nogil=True)
def invert(A, out):  # pragma: no cover
    """``out = A^{-1}`` by Gauss-Jordan elimination with partial pivoting; False if singular.

    About 1.5 x faster than LAPACK ``getrf`` + ``getri`` at n = 60 (no call overhead, two
    rows per sweep); the row-scaled accuracy is the same (the blade Jacobians are badly
    scaled, not badly conditioned).
    """
    n = A.shape[0]
    out[:, :] = A
    perm = np.empty(n, np.int64)
    rk = np.empty(n)
    for k in range(n):
        piv = k
        best = abs(out[k, k])
        for i in range(k + 1, n):
            v = abs(out[i, k])
            if v > best:
                best = v
                piv = i
        if not best > 0.0:
            return False
        perm[k] = piv
        if piv != k:
            for j in range(n):
                t = out[k, j]
                out[k, j] = out[piv, j]
                out[piv, j] = t
        d = 1.0 / out[k, k]
        out[k, k] = 1.0
        for j in range(n):
            rk[j] = out[k, j] * d
            out[k, j] = rk[j]
        # eliminate column k from the other rows, two at a time
        i = 0
        while i < n:
            if i == k:
                i += 1
                continue
            i2 = i + 1
            if i2 == k:
                i2 += 1
            if i2 < n:
                f1 = out[i, k]
                f2 = out[i2, k]
                out[i, k] = 0.0
                out[i2, k] = 0.0
                if f1 != 0.0 or f2 != 0.0:
                    for j in range(n):
                        r = rk[j]
                        out[i, j] -= f1 * r
                        out[i2, j] -= f2 * r
                i = i2 + 1
            else:
                f1 = out[i, k]
                out[i, k] = 0.0
                if f1 != 0.0:
                    for j in range(n):
                        out[i, j] -= f1 * rk[j]
                i = i2
    # the row interchanges become column interchanges of the inverse, in reverse order
    for k in range(n - 1, -1, -1):
        piv = perm[k]
        if piv != k:
            for i in range(n):
                t = out[i, k]
                out[i, k] = out[i, piv]
                out[i, piv] = t
    return True


@njit(cache=True, nogil=True)
def _newton_inverse(zb, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in, c_out, kst,
                    beta, chain_par, hinge_damp, P_body, c_ac, a0, h, w, E, Kgen,
                    jinv):  # pragma: no cover
    """Exact ``J_new = dr/dz + (a0/h) E + w E K`` at ``zb``; its inverse into ``jinv``.

    Returns ``dr/dP`` of the bodies, shape (n, N), and False if ``J_new`` is singular.
    """
    N = mass.shape[0]
    n = zb.shape[0]
    _, J, Jp, _ = blade_residual(zb, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in,
                                 c_out, kst, beta, chain_par, hinge_damp, P_body, c_ac,
                                 np.zeros((N, 3)), np.zeros((N, 3, 3)), np.zeros(3), False,
                                 True)
    for i in range(n):
        J[i, i] += (a0 / h) * E[i]
    if w != 0.0:
        for i in range(n):
            for j in range(n):
                J[i, j] += w * (E[i] * Kgen[i, j])
    return Jp, invert(J, jinv)


@njit(cache=True, nogil=True)
def blade_step(x, P_body, t_new, h, psi_b, g_eff, omega, w, a0, a1, nh, mass, inertia,
               c_in, c_out, kst, beta, chain_par, hinge_damp, c_ac, input_bodies, E, Kgen,
               tol, max_iter, jinv, ref, z, F, G):  # pragma: no cover
    """One BDF1 step of one blade from ``x`` (time ``t_new - h``) with inputs held.

    Parameters
    ----------
    x : (n,) blade state at ``t_k``
    P_body : (N,) input force per body, N
    t_new, h : s; psi_b : rad, blade azimuth at ``t_new``; g_eff : m/s^2
    omega : rad/s hub speed; w : rad/s rate of the BDF frame (0: plain BDF1)
    a0, a1 : BDF1 coefficients
    nh ... c_ac : model arrays (see :func:`rotorid.multibody.system.blade_residual`)
    input_bodies : (n_p,) int; E : (n,) mass diagonal; Kgen : (n, n) shaft generator
    tol : Newton tolerance; max_iter : iteration limit (4 x the model's)
    jinv : (n, n) in/out, stored inverse Newton matrix, evaluated at hub angle ``ref[0]``
    ref : (2,) in/out, ``[hub angle of jinv, jinv valid (1.0) or not (0.0)]``
    z : (n,) out, converged state at ``t_new``
    F : (n, n) out, ``dz/dx``; G : (n, n_p) out, ``dz/dp``

    Returns
    -------
    ok : bool
        False if Newton did not converge (``jinv`` then holds its last matrix).

    Notes
    -----
    Modified Newton with ``G(delta) J^{-1} G(delta)^T`` (model equivariance under shaft
    rotations, :mod:`rotorid.multibody.stepper`); the predictor is ``x`` turned with the
    hub. At the converged state ``J_new`` is evaluated exactly and inverted (it is also
    the next step's Newton matrix); with ``J_prev = (a1/h) E G(w h)``

    .. math:: F = -J_{new}^{-1} J_{prev}, \\qquad G = -J_{new}^{-1} J_p,

    the rows of ``F`` being ``-(a1/h) G(w h)^T (E J^{-1}_{i,:})`` (``G^T = G(-w h)``).
    """
    N = mass.shape[0]
    n = x.shape[0]
    psi = omega * t_new
    hrot = np.empty(n)
    rotate_blade_vector(x, nh, N, w * h, hrot)  # the BDF history term, G(w h) x_k
    rotate_blade_vector(x, nh, N, omega * h, z)  # predictor: x turned with the hub
    zdot = np.empty(n)
    gen = np.empty(n)
    r = np.empty(n)
    work = np.empty(n)
    dz = np.empty(n)
    if ref[1] == 0.0:
        _bdf_rate(z, hrot, a0, a1, h, w, nh, N, gen, zdot)
        _, good = _newton_inverse(z, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in, c_out,
                                kst, beta, chain_par, hinge_damp, P_body, c_ac, a0, h, w, E,
                                Kgen, jinv)
        if not good:
            return False
        ref[0] = psi
        ref[1] = 1.0
    u0 = np.zeros(3)
    f0 = np.zeros((N, 3))
    last = np.inf
    ok = False
    for it in range(1, max_iter + 1):
        _bdf_rate(z, hrot, a0, a1, h, w, nh, N, gen, zdot)
        blade_residual_only(z, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in, c_out,
                            kst, beta, chain_par, hinge_damp, P_body, c_ac, f0, u0, False, r)
        delta = psi - ref[0]
        rotate_blade_vector(r, nh, N, -delta, work)
        y = np.dot(jinv, work)
        rotate_blade_vector(y, nh, N, delta, dz)
        size = 0.0
        for i in range(n):
            z[i] -= dz[i]
            v = abs(dz[i]) / (1.0 + abs(z[i]))
            if v > size:
                size = v
        if size <= tol:
            ok = True
            break
        if size > 0.25 * last or it % 6 == 0:
            _bdf_rate(z, hrot, a0, a1, h, w, nh, N, gen, zdot)
            _, good = _newton_inverse(z, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in,
                                    c_out, kst, beta, chain_par, hinge_damp, P_body, c_ac, a0,
                                    h, w, E, Kgen, jinv)
            if not good:
                ref[1] = 0.0
                return False
            ref[0] = psi
        last = size
    if not ok:
        return False
    # exact Jacobians at the converged state
    _bdf_rate(z, hrot, a0, a1, h, w, nh, N, gen, zdot)
    Jp, good = _newton_inverse(z, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in, c_out,
                             kst, beta, chain_par, hinge_damp, P_body, c_ac, a0, h, w, E, Kgen,
                             jinv)
    if not good:
        ref[1] = 0.0
        return False
    ref[0] = psi
    c = -a1 / h
    row = np.empty(n)
    out = np.empty(n)
    for i in range(n):
        for j in range(n):
            F[i, j] = c * (jinv[i, j] * E[j])
        if w != 0.0:
            # F_i = -(a1/h) (J^-1_i E) G(w h) = G(-w h) applied to the row
            row[:] = F[i]
            rotate_blade_vector(row, nh, N, -w * h, out)
            F[i, :] = out
    n_p = input_bodies.shape[0]
    Jpi = np.empty((n, n_p))
    for j in range(n_p):
        Jpi[:, j] = Jp[:, input_bodies[j]]
    G[:, :] = -np.dot(jinv, Jpi)
    return True


@njit(cache=True, nogil=True)
def joseph_update_sparse(P, hi, hv, nu, r_diag, n_real):  # pragma: no cover
    """:func:`rotorid.estimation._kernels.joseph_update` for a sparse ``H``, diagonal ``R``.

    Row ``r`` of ``H`` is ``sum_c hv[r, c] e_{hi[r, c]}^T`` (``hi``, ``hv`` shape (m, 3):
    the blade's sensors select at most three state components); ``r_diag`` (m,) is the
    diagonal of ``R``. Same algebra and returns (``P+, dx_a, nis, ok, total, dmin,
    dmax``); the products with ``H`` cost ``O(n m)`` instead of ``O(n^2 m)``.
    """
    m = hi.shape[0]
    n_a = P.shape[0]
    Mt = np.empty((m, n_a))  # M^T = H P
    for r in range(m):
        for j in range(n_a):
            Mt[r, j] = (hv[r, 0] * P[hi[r, 0], j] + hv[r, 1] * P[hi[r, 1], j]) + hv[r, 2] * P[
                hi[r, 2], j
            ]
    S = np.empty((m, m))
    for r in range(m):
        for q in range(m):
            S[r, q] = (hv[q, 0] * Mt[r, hi[q, 0]] + hv[q, 1] * Mt[r, hi[q, 1]]) + hv[q, 2] * Mt[
                r, hi[q, 2]
            ]
        S[r, r] += r_diag[r]
    for i in range(m):
        for j in range(i + 1, m):
            a = 0.5 * (S[i, j] + S[j, i])
            S[i, j] = a
            S[j, i] = a
    # Cholesky S = L L^T
    L = np.zeros((m, m))
    for j in range(m):
        acc = S[j, j]
        for c in range(j):
            acc -= L[j, c] * L[j, c]
        if not acc > 0.0:
            return P, nu, np.nan, False, 0.0, 0.0, 0.0
        L[j, j] = np.sqrt(acc)
        for i in range(j + 1, m):
            acc = S[i, j]
            for c in range(j):
                acc -= L[i, c] * L[j, c]
            L[i, j] = acc / L[j, j]
    # X = S^{-1} [M^T | nu] by forward and back substitution (rows of X are contiguous)
    X = np.empty((m, n_a + 1))
    X[:, :n_a] = Mt
    X[:, n_a] = nu
    for i in range(m):
        for c in range(i):
            f = L[i, c]
            for col in range(n_a + 1):
                X[i, col] -= f * X[c, col]
        d = 1.0 / L[i, i]
        for col in range(n_a + 1):
            X[i, col] *= d
    nis = 0.0
    for i in range(n_real):
        nis += X[i, n_a] * X[i, n_a]
    if n_real == 0:
        nis = np.nan
    for i in range(m - 1, -1, -1):
        for c in range(i + 1, m):
            f = L[c, i]
            for col in range(n_a + 1):
                X[i, col] -= f * X[c, col]
        d = 1.0 / L[i, i]
        for col in range(n_a + 1):
            X[i, col] *= d
    # K = M S^{-1} = X[:, :n_a]^T;  K nu = M S^{-1} nu
    dxa = np.zeros(n_a)
    for r in range(m):
        xr = X[r, n_a]
        for i in range(n_a):
            dxa[i] += Mt[r, i] * xr
    # P = (I-KH) P (I-KH)^T + K R K^T  (Joseph form), as W = (I-KH) P = P - K M^T,
    # P+ = W (I-KH)^T + K R K^T = W - (W H^T - K R) K^T
    W = P.copy()
    for i in range(n_a):
        for r in range(m):
            f = X[r, i]
            for j in range(n_a):
                W[i, j] -= f * Mt[r, j]
    V = np.empty((n_a, m))  # W H^T - K R
    for i in range(n_a):
        for q in range(m):
            V[i, q] = ((hv[q, 0] * W[i, hi[q, 0]] + hv[q, 1] * W[i, hi[q, 1]])
                       + hv[q, 2] * W[i, hi[q, 2]]) - X[q, i] * r_diag[q]
    for i in range(n_a):
        for q in range(m):
            f = V[i, q]
            for j in range(n_a):
                W[i, j] -= f * X[q, j]
    total, dmin, dmax = symmetrise_and_scan(W)
    return W, dxa, nis, True, total, dmin, dmax


@njit(cache=True, nogil=True)
def filter_steps(k0, k1, ys, X, Pp, Pdiag, Pin, Pv, ypred, innov, nis, P, status,
                 jinv_save, ref_save, blade, n_blades, h, omega, w, a0, a1, g_eff, nh, mass,
                 inertia, c_in, c_out, kst, beta, chain_par, hinge_damp, c_ac, input_bodies,
                 E, Kgen, tol, max_iter, jinv, ref, Qd, Rd, idx3, axis, rotating, dummy,
                 dummy_std, quat, vidx):  # pragma: no cover
    """Filter steps ``k0 .. k1-1`` of one blade (predict, update, project, record).

    ``ys`` (n_t, n_s) are this blade's measurements; ``X .. Pv`` the records of
    :func:`rotorid.estimation.rotor_filter.run_rotor_filter` with the blade axis (row
    ``k`` holds the posterior at step ``k``); ``ypred``, ``innov``, ``nis`` per blade
    (n_t, n_s), (n_t,); ``P`` (n_a, n_a) in/out the posterior covariance at the current
    step; ``g_eff`` (n_t,) ramped gravity at ``t_k``. On a stop at step ``k``
    (``status = [code, k]``) every record up to ``k`` and ``P`` are the posterior at step
    ``k``, and ``jinv``/``ref`` are restored to their values at the start of the step,
    so the step can be redone from there; this also holds when a kernel raises.
    """
    n_x = X.shape[2]
    n_a = P.shape[0]
    n_p = n_a - n_x
    N = mass.shape[0]
    n_s = ys.shape[1]
    n_d = dummy.shape[0]
    m = n_s + n_d
    x = X[k0, blade].copy()
    p = Pp[k0, blade].copy()
    z = np.empty(n_x)
    F = np.empty((n_x, n_x))
    G = np.empty((n_x, n_p))
    P_body = np.zeros(N)
    EMPTY2 = np.zeros((0, 0))
    # H in the sparse form of joseph_update_sparse; dummy rows select one state
    hi = np.zeros((m, 3), np.int64)
    hv = np.zeros((m, 3))
    nu = np.empty(m)
    r_diag = np.empty(m)
    for i in range(n_s):
        r_diag[i] = Rd[i]
        for cc in range(3):
            hi[i, cc] = idx3[i, cc]
    for i in range(n_d):
        hi[n_s + i, :] = dummy[i]
        hv[n_s + i, 0] = 1.0
        r_diag[n_s + i] = dummy_std**2
    rows = np.empty((n_s, 3))
    y_pred = np.empty(n_s)
    offset = 2.0 * np.pi * blade / n_blades
    for k in range(k0, k1):
        status[1] = k
        jinv_save[:, :] = jinv
        ref_save[:] = ref
        for i in range(n_s):
            if not np.isfinite(ys[k + 1, i]):
                status[0] = STOP_FALLBACK
                return
        # -- prediction: one model step with p held (akf.predict)
        t_new = (k + 1) * h
        for j in range(n_p):
            P_body[input_bodies[j]] = p[j]
        ok = blade_step(x, P_body, t_new, h, omega * t_new + offset, g_eff[k + 1], omega, w,
                        a0, a1, nh, mass, inertia, c_in, c_out, kst, beta, chain_par,
                        hinge_damp, c_ac, input_bodies, E, Kgen, tol, max_iter, jinv, ref, z,
                        F, G)
        if not ok or not np.isfinite(np.dot(z, z)):
            jinv[:, :] = jinv_save
            ref[:] = ref_save
            status[0] = STOP_FAILED
            return
        Pn, total, dmin, dmax = propagate_covariance(F, G, P, Qd, EMPTY2)
        if not (np.isfinite(np.dot(z, z) + np.dot(p, p)) and np.isfinite(total)) or (
            dmin < -_DIAG_RTOL * dmax
        ):
            jinv[:, :] = jinv_save
            ref[:] = ref_save
            status[0] = STOP_FAILED
            return
        # -- measurement at t_{k+1} (BladeFilterModel.measure) and update (akf.update)
        psi_m = omega * t_new + offset
        c, s = np.cos(psi_m), np.sin(psi_m)
        for i in range(n_s):
            rows[i, :] = 0.0
            if rotating[i]:
                # row axis[i] of R_z(psi)^T
                if axis[i] == 0:
                    rows[i, 0], rows[i, 1] = c, s
                elif axis[i] == 1:
                    rows[i, 0], rows[i, 1] = -s, c
                else:
                    rows[i, 2] = 1.0
            else:
                rows[i, axis[i]] = 1.0
            y_pred[i] = (rows[i, 0] * z[idx3[i, 0]] + rows[i, 1] * z[idx3[i, 1]]) + rows[
                i, 2
            ] * z[idx3[i, 2]]
            for cc in range(3):
                hv[i, cc] = rows[i, cc]
            nu[i] = ys[k + 1, i] - y_pred[i]
        for i in range(n_d):
            nu[n_s + i] = -z[dummy[i]]
        Pu, dxa, nis_b, ok2, total, dmin, dmax = joseph_update_sparse(Pn, hi, hv, nu, r_diag,
                                                                       n_s)
        if not ok2:
            jinv[:, :] = jinv_save
            ref[:] = ref_save
            status[0] = STOP_FAILED
            return
        x_new = z + dxa[:n_x]
        p_new = p + dxa[n_x:]
        if not (np.isfinite(np.dot(x_new, x_new) + np.dot(p_new, p_new)) and np.isfinite(total)) or (
            dmin < -_DIAG_RTOL * dmax
        ):
            jinv[:, :] = jinv_save
            ref[:] = ref_save
            status[0] = STOP_FAILED
            return
        # -- constraint projection: normalise the Euler parameters
        for i in range(quat.shape[0]):
            nrm = 0.0
            for cc in range(4):
                nrm += x_new[quat[i, cc]] ** 2
            nrm = np.sqrt(nrm)
            for cc in range(4):
                x_new[quat[i, cc]] /= nrm
        x[:] = x_new
        p[:] = p_new
        P[:, :] = Pu
        X[k + 1, blade] = x
        Pp[k + 1, blade] = p
        for i in range(n_a):
            Pdiag[k + 1, blade, i] = Pu[i, i]
        Pin[k + 1, blade] = Pu[n_x:, n_x:]
        for i in range(vidx.shape[0]):
            for j in range(vidx.shape[0]):
                Pv[k + 1, blade, i, j] = Pu[vidx[i], vidx[j]]
        ypred[k + 1] = y_pred
        innov[k + 1] = nu[:n_s]
        nis[k + 1] = nis_b
    status[0] = STOP_NONE
    status[1] = k1
