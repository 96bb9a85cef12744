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

from rotorid.estimation._kernels import joseph_update, propagate_covariance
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
def _newton_inverse(zb, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in, c_out, kst,
                    beta, chain_par, hinge_damp, P_body, c_ac, a0, h, w, E, Kgen,
                    jinv):  # pragma: no cover
    """Exact ``J_new = dr/dz + (a0/h) E + w E K`` at ``zb``; its inverse into ``jinv``.

    Returns ``dr/dP`` of the bodies, shape (n, N).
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
    jinv[:, :] = np.linalg.inv(J)
    return Jp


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
        _newton_inverse(z, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in, c_out, kst,
                        beta, chain_par, hinge_damp, P_body, c_ac, a0, h, w, E, Kgen, jinv)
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
            _newton_inverse(z, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in, c_out,
                            kst, beta, chain_par, hinge_damp, P_body, c_ac, a0, h, w, E, Kgen,
                            jinv)
            ref[0] = psi
        last = size
    if not ok:
        return False
    # exact Jacobians at the converged state
    _bdf_rate(z, hrot, a0, a1, h, w, nh, N, gen, zdot)
    Jp = _newton_inverse(z, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in, c_out, kst,
                         beta, chain_par, hinge_damp, P_body, c_ac, a0, h, w, E, Kgen, jinv)
    ref[0] = psi
    c = -a1 / h
    row = np.empty(n)
    out = np.empty(n)
    for i in range(n):
        for j in range(n):
            row[j] = c * (jinv[i, j] * E[j])
        # F_i = -(a1/h) (J^-1_i E) G(w h) = G(-w h) applied to the row
        rotate_blade_vector(row, nh, N, -w * h, out)
        F[i, :] = out
    n_p = input_bodies.shape[0]
    Jpi = np.empty((n, n_p))
    for j in range(n_p):
        Jpi[:, j] = Jp[:, input_bodies[j]]
    G[:, :] = -np.dot(jinv, Jpi)
    return True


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
    Hu = np.zeros((m, n_a))
    nu = np.empty(m)
    Ru = np.zeros((m, m))
    for i in range(n_s):
        Ru[i, i] = Rd[i]
    for i in range(n_d):
        Hu[n_s + i, dummy[i]] = 1.0
        Ru[n_s + i, n_s + i] = dummy_std**2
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
            Hu[i, :] = 0.0
            for cc in range(3):
                Hu[i, idx3[i, cc]] = rows[i, cc]
            nu[i] = ys[k + 1, i] - y_pred[i]
        for i in range(n_d):
            nu[n_s + i] = -z[dummy[i]]
        Pu, dxa, _, nis_b, ok2, total, dmin, dmax = joseph_update(Pn, Hu, nu, Ru, n_s)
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
