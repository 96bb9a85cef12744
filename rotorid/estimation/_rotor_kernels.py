"""Compiled blade step and blade filter loop of :mod:`rotorid.estimation.rotor_filter`.

One numba call per blade step (:func:`blade_step`: modified Newton on the block-eliminated
Newton matrix, the exact Jacobian evaluated within ``100 tol`` of the solution, the
``(v, mu)`` rows of ``F`` and ``G`` by the implicit function theorem) and one per stretch
of filter steps (:func:`filter_steps`: model step, covariance prediction from those rows
(:func:`propagate_structured`), measurement, update and constraint projection for
many steps). They compute what ``BladeFilterModel.step`` and
:func:`rotorid.estimation.akf.predict` / :func:`~rotorid.estimation.akf.update` compute
in Python (to rounding and the Newton tolerance), with the model's compiled kernels
(:func:`rotorid.multibody.jacobian.blade_jacobian`,
:func:`rotorid.multibody.system.blade_residual_only`), and release the GIL so blades can
run on different threads. The maths is documented in
:mod:`rotorid.estimation.rotor_filter` and in the functions below (block elimination:
:func:`factor_newton`); timings in ``docs/performance.md``. These functions are private.

Status codes returned by :func:`filter_steps` (the step is then redone in Python, which
raises the canonical error or handles the case): ``STOP_NONE`` (all steps done),
``STOP_FALLBACK`` (a measurement is missing: the Python path handles dropouts),
``STOP_FAILED`` (Newton, a non-finite value or a covariance check failed).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rotorid.estimation._kernels import symmetrise_and_scan
from rotorid.estimation.input_model import expand_columns, expand_inputs, harmonic_basis
from rotorid.multibody.jacobian import blade_jacobian
from rotorid.multibody.sensors import measure_with_dynamics
from rotorid.multibody.stepper import (
    generator_blade_vector,
    rotate_blade_vector,
    set_pitch_controls,
)
from rotorid.multibody.system import blade_residual_only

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
def _row_pattern(M, cols, counts):  # pragma: no cover
    """Column indices of the non-zeros of each row of ``M`` (m, m) into ``cols``/``counts``."""
    for i in range(M.shape[0]):
        k = 0
        for j in range(M.shape[1]):
            if M[i, j] != 0.0:
                cols[i, k] = j
                k += 1
        counts[i] = k


@njit(cache=True, nogil=True)
def factor_newton(J, blocks):  # pragma: no cover
    """Block elimination of the Newton matrix ``J`` (n, n) into ``blocks`` (4, m, m).

    With ``m = n_q`` (which equals ``n_v + N_b``) and ``J = [[A, B], [C, D]]`` split into
    coordinates ``q`` and the rest ``b = (v, mu)``, stores ``[A^{-1}, B, C A^{-1},
    S^{-1}]`` with the Schur complement ``S = D - C A^{-1} B``. ``A`` (the kinematic rows
    on ``q``) is block diagonal, one scalar per hinge and one 7 x 7 block per body, and is
    inverted block by block; ``S`` by :func:`invert` up to ``_GJ_MAX`` unknowns; above,
    ``blocks[3]`` holds instead the band LU factors of ``S`` in the chain order
    (:func:`band_factor`; ``S`` of a chain is a band matrix, its inverse is dense).
    Returns False if a block or ``S`` is singular.
    """
    m = blocks.shape[1]
    Ainv = blocks[0]
    Bm = blocks[1]
    CAi = blocks[2]
    Sinv = blocks[3]
    Ainv[:, :] = 0.0
    nh = m % 7
    for i in range(nh):
        if J[i, i] == 0.0:
            return False
        Ainv[i, i] = 1.0 / J[i, i]
    blk = np.empty((7, 7))
    inv = np.empty((7, 7))
    for o in range(nh, m, 7):
        for a in range(7):
            for b in range(7):
                blk[a, b] = J[o + a, o + b]
        if not invert(blk, inv):
            return False
        for a in range(7):
            for b in range(7):
                Ainv[o + a, o + b] = inv[a, b]
    for i in range(m):
        for j in range(m):
            Bm[i, j] = J[i, m + j]
    # C A^{-1}, block by block (rows contiguous)
    for i in range(m):
        for j in range(m):
            CAi[i, j] = 0.0
        for j in range(nh):
            CAi[i, j] = J[m + i, j] * Ainv[j, j]
        for o in range(nh, m, 7):
            for a in range(7):
                cia = J[m + i, o + a]
                if cia != 0.0:
                    for b in range(7):
                        CAi[i, o + b] += cia * Ainv[o + a, o + b]
    # S = D - (C A^{-1}) B, with the (sparse) rows of B
    bcols = np.empty((m, m), np.int64)
    bcnt = np.empty(m, np.int64)
    _row_pattern(Bm, bcols, bcnt)
    S = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            S[i, j] = J[m + i, m + j]
        for k in range(m):
            a = CAi[i, k]
            if a != 0.0:
                for kk in range(bcnt[k]):
                    j = bcols[k, kk]
                    S[i, j] -= a * Bm[k, j]
    if m <= _GJ_MAX:
        return invert(S, Sinv)
    return band_factor(S, nh, (m - nh) // 7, Sinv)


# Up to this size the Schur complement is inverted by :func:`invert` (the paper's 4
# bodies, m = 30: bit for bit as before); above, band-factorised (:func:`band_factor`; it
# was LAPACK's dense inverse before issue 20's chain work: CPU time per inverse, one core,
# 2026-12-15, ``bench/bench_update_forms.py`` second table, m = 58 (8 bodies) 41 µs,
# 114 (16) 217 µs, 226 (32) 1 279 µs, against a band factorisation of 10 / 26 / 60 µs).
_GJ_MAX = 40


# Above this many Schur-complement unknowns the covariance prediction uses the band
# factors of S (:func:`propagate_banded`), below the products with the dense ``[F_b, G_b]``
# (:func:`propagate_structured`, BLAS): CPU time per product, one core, 2026-12-15, load
# ~7 (``docs/performance.md``, issue 20 "The chain's band structure"): m = 58 (8 bodies)
# 24 µs BLAS against 26 µs band solve alone; m = 114 (16 bodies) 206 against 95 µs.
_BANDED_PREDICTION_MIN = 80


@njit(cache=True, nogil=True)
def _lapack_inverse(A, out):  # pragma: no cover
    """``out = A^{-1}`` by LAPACK (``np.linalg.inv``); False if singular or not finite."""
    try:
        out[:, :] = np.linalg.inv(A)
    except Exception:  # noqa: BLE001 - numba: LinAlgError for a singular or non-finite A
        return False
    return True


# -- the chain's Schur complement as a band matrix (issue 20) --------------------------
#
# Above ``_GJ_MAX`` unknowns ``factor_newton`` stores in ``blocks[3]``, instead of the
# dense ``S^{-1}``, the LU factors (partial pivoting) of ``S`` in the chain order
# (:func:`_chain_order`: the hinge unknowns, then each body's six velocities followed by
# its Euler-parameter multiplier), where ``S`` is a band matrix: a body's unknowns couple
# only to its neighbours' (lower / upper bandwidth 12 / 13 for the blade of
# ``rotorid.multibody``). Layout of ``blocks[3]`` (m, m), in the chain order:
# ``[0, 0] = kl``, ``[0, 1] = ku``; ``[1, k]`` the row swapped with row ``k`` at
# elimination step ``k``; ``[2 + r, k] = U[k, k + r]`` for ``r = 0 .. kl + ku``;
# ``[3 + kl + ku + s - 1, k] = L[k + s, k]`` for ``s = 1 .. kl`` (LAPACK ``gbtrf``'s
# factors in another packing). Solves cost ``O(m (2 kl + ku))`` a right-hand side
# instead of ``O(m^2)``, and the factorisation ``O(m kl (kl + ku))`` instead of ``O(m^3)``.


@njit(cache=True, nogil=True)
def _chain_order(nh, N):  # pragma: no cover
    """Index of the Schur-complement unknown (natural ``(v, mu)`` order) at each position
    of the chain order: hinges, then per body its 6 velocities and its multiplier."""
    m = nh + 7 * N
    nv = nh + 6 * N
    perm = np.empty(m, np.int64)
    for i in range(nh):
        perm[i] = i
    for b in range(N):
        o = nh + 7 * b
        for a in range(6):
            perm[o + a] = nh + 6 * b + a
        perm[o + 6] = nv + b
    return perm


@njit(cache=True, nogil=True)
def band_factor(S, nh, N, LB):  # pragma: no cover
    """LU factors with partial pivoting of ``S`` (m, m) in the chain order, packed into
    ``LB`` (r, m) (layout above; ``factor_newton`` passes ``blocks[3]``, r = m). False if
    ``S`` is singular or not finite.

    Raises ValueError if the band does not fit into ``LB`` (``2 kl + ku + 3 > r``; not
    the case for a chain of bodies above ``_GJ_MAX`` unknowns, where ``2 kl + ku + 3``
    is 40).
    """
    m = S.shape[0]
    perm = _chain_order(nh, N)
    A = np.empty((m, m))
    kl = 0
    ku = 0
    for i in range(m):
        pi = perm[i]
        for j in range(m):
            v = S[pi, perm[j]]
            A[i, j] = v
            if v != 0.0:
                if i - j > kl:
                    kl = i - j
                if j - i > ku:
                    ku = j - i
    if 2 * kl + ku + 3 > LB.shape[0]:
        raise ValueError("band_factor: the Schur complement's band does not fit")
    uw = kl + ku  # U's bandwidth after the row interchanges
    LB[:, :] = 0.0
    LB[0, 0] = kl
    LB[0, 1] = ku
    for k in range(m):
        p = k
        best = abs(A[k, k])
        for i in range(k + 1, min(k + kl + 1, m)):
            v = abs(A[i, k])
            if v > best:
                best = v
                p = i
        if not (best > 0.0 and best < np.inf):
            return False
        LB[1, k] = p
        jend = min(k + uw + 1, m)
        if p != k:
            for j in range(k, jend):
                t = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = t
        d = 1.0 / A[k, k]
        for i in range(k + 1, min(k + kl + 1, m)):
            f = A[i, k] * d
            LB[2 + uw + (i - k), k] = f
            if f != 0.0:
                for j in range(k + 1, jend):
                    A[i, j] -= f * A[k, j]
        for j in range(k, jend):
            LB[2 + j - k, k] = A[k, j]
    for k in range(m):
        if not np.isfinite(LB[2, k]):
            return False
    return True


@njit(cache=True, nogil=True)
def _band_solve_ordered(LB, X):  # pragma: no cover
    """``X <- S^{-1} X`` in place, ``X`` (m, k) already in the chain order."""
    m = X.shape[0]
    k_rhs = X.shape[1]
    kl = int(LB[0, 0])
    uw = kl + int(LB[0, 1])
    for k in range(m):
        p = int(LB[1, k])
        if p != k:
            for j in range(k_rhs):
                t = X[k, j]
                X[k, j] = X[p, j]
                X[p, j] = t
        for i in range(k + 1, min(k + kl + 1, m)):
            f = LB[2 + uw + (i - k), k]
            if f != 0.0:
                for j in range(k_rhs):
                    X[i, j] -= f * X[k, j]
    for k in range(m - 1, -1, -1):
        for r in range(k + 1, min(k + uw + 1, m)):
            f = LB[2 + r - k, k]
            if f != 0.0:
                for j in range(k_rhs):
                    X[k, j] -= f * X[r, j]
        d = 1.0 / LB[2, k]
        for j in range(k_rhs):
            X[k, j] *= d


@njit(cache=True, nogil=True)
def band_solve(LB, nh, N, R, out):  # pragma: no cover
    """``out = S^{-1} R`` from :func:`band_factor`'s ``LB``; ``R``, ``out`` (m, k) in the
    natural ``(v, mu)`` order (may be the same array)."""
    perm = _chain_order(nh, N)
    m, k_rhs = R.shape
    X = np.empty((m, k_rhs))
    for i in range(m):
        X[i, :] = R[perm[i], :]
    _band_solve_ordered(LB, X)
    for i in range(m):
        out[perm[i], :] = X[i, :]


@njit(cache=True, nogil=True)
def band_solve_vector(LB, nh, N, r, out):  # pragma: no cover
    """``out = S^{-1} r`` for one right-hand side ``r`` (m,) (natural order)."""
    m = r.shape[0]
    R = np.empty((m, 1))
    R[:, 0] = r
    band_solve(LB, nh, N, R, R)
    out[:] = R[:, 0]


@njit(cache=True, nogil=True)
def solve_newton(blocks, r, out):  # pragma: no cover
    """``out = J^{-1} r`` from :func:`factor_newton`'s blocks (r, out: (n,), distinct)."""
    m = blocks.shape[1]
    Ainv = blocks[0]
    Bm = blocks[1]
    CAi = blocks[2]
    Sinv = blocks[3]
    rb = r[m:] - np.dot(CAi, r[:m])
    if m <= _GJ_MAX:
        db = np.dot(Sinv, rb)
    else:
        nh = m % 7
        db = np.empty(m)
        band_solve_vector(Sinv, nh, (m - nh) // 7, rb, db)
    out[m:] = db
    out[:m] = np.dot(Ainv, r[:m] - np.dot(Bm, db))


@njit(cache=True, nogil=True)
def _newton_blocks(zb, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in, c_out, kst,
                   beta, chain_par, hinge_damp, P_body, c_ac, a0, h, w, E,
                   blocks, r, keep, J_keep, g_x=0.0):  # pragma: no cover
    """Exact ``J_new = dr/dz + (a0/h) E + w E K`` at ``zb``, factorised into ``blocks``.

    Writes the residual into ``r`` (n,), and with ``keep`` the plain ``dr/dz`` into
    ``J_keep`` (n, n) (the accelerometers' Jacobian). Returns ``dr/dP`` of the bodies,
    shape (n, N), and False if ``J_new`` is singular. Gravity is ``g_eff`` along ``-z``
    and ``g_x`` along ``-x`` of the hub (a tilted shaft); it does not enter ``J``.
    """
    N = mass.shape[0]
    n = zb.shape[0]
    J = np.empty((n, n))
    Jp = np.empty((n, N))
    blade_jacobian(zb, zdot, psi_b, omega, nh, mass, inertia, c_in, c_out, kst, beta,
                   chain_par, hinge_damp, P_body, c_ac, J, Jp)
    blade_residual_only(zb, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in, c_out, kst,
                        beta, chain_par, hinge_damp, P_body, c_ac, np.zeros((N, 3)),
                        np.zeros(3), False, r, g_x)
    if keep:
        J_keep[:, :] = J
    for i in range(n):
        J[i, i] += (a0 / h) * E[i]
    if w != 0.0:
        # + w E K with the shaft generator K (generator_blade_vector): x, y pairs of the
        # body positions and velocities, and the Euler-parameter pairs
        nq = nh + 7 * N
        for i in range(N):
            o = nh + 7 * i
            v = nq + nh + 6 * i
            for a, b, kab in ((o, o + 1, -1.0), (o + 1, o, 1.0), (o + 3, o + 6, -0.5),
                              (o + 4, o + 5, -0.5), (o + 5, o + 4, 0.5), (o + 6, o + 3, 0.5),
                              (v, v + 1, -1.0), (v + 1, v, 1.0)):
                J[a, b] += w * (E[a] * kab)
    return Jp, factor_newton(J, blocks)


@njit(cache=True, nogil=True)
def blade_step(x, P_body, t_new, h, psi_b, g_eff, omega, w, a0, a1, nh, mass, inertia,
               c_in, c_out, kst, beta, chain_par, hinge_damp, c_ac, input_bodies, E,
               tol, max_iter, blocks, ref, z, Phi, Gb, Gg, use_pred, dx, dp, dg,
               z_prev, keep, J_keep, Jp_keep, zdot_keep, psi_prev=0.0,
               jac_free=False, g_x=0.0, pred_err=None, lazy_rows=False,
               c_prev=0.0):  # pragma: no cover
    """One BDF1 step of one blade from ``x`` (time ``t_new - h``) with inputs held.

    Parameters
    ----------
    x : (n,) blade state at ``t_k``
    P_body : (N,) input force per body, N
    t_new, h : s; psi_b : rad, blade azimuth at ``t_new``; g_eff : m/s^2
    omega : rad/s hub speed at ``t_new`` (the guess turns ``x`` by ``omega h``);
    w : rad/s rate of the BDF frame (0: plain BDF1)
    a0, a1 : BDF1 coefficients
    nh ... c_ac : model arrays (see :func:`rotorid.multibody.system.blade_residual`)
    input_bodies : (n_p,) int; E : (n,) mass diagonal
    tol : Newton tolerance; max_iter : iteration limit (4 x the model's)
    blocks : (4, m, m) in/out, the factorised Newton matrix (:func:`factor_newton`) at
        hub angle ``ref[0]``
    ref : (5,) in/out, ``[hub angle of blocks, blocks valid (1.0) or not (0.0),
        modified-Newton iterations so far, Jacobian evaluations so far (two counters for
        benchmarks), the last observed contraction]``; the contraction is the ratio of
        two successive modified steps, or after a finishing step the ratio of the full
        Newton step to the modified step before it (clipped to ``[1e-6, 1]``)
    z : (n,) out, converged state at ``t_new``
    Phi : (m, n) in/out, the rows ``b = (v, mu)`` of ``F = dz/dx``
    Gb : (m, n_p) in/out, the rows ``b`` of ``G = dz/dp``
    Gg : (m,) in/out, the rows ``b`` of ``dz/dg_eff``
    use_pred : bool
        Start Newton from the linearised previous step (below) instead of ``x`` turned
        with the hub. Needs ``Phi``, ``Gb``, ``Gg``, ``blocks`` and ``ref`` of the
        previous step.
    dx : (n,) ``G(-omega h) x - x_prev``; dp : (n_p,) ``p - p_prev``; dg : m/s^2, the
        change of ``g_eff``; z_prev : (n,) the previous step's converged state (all only
        read with ``use_pred``)
    keep : bool
        Also return the step's exact ``dr/dz`` (``J_keep`` (n, n), the one that gives F
        and G), ``dr/dP`` (``Jp_keep`` (n, N)) and the converged BDF rate (``zdot_keep``
        (n,)): what the accelerometers need (:func:`rotorid.multibody.sensors.
        measure_with_dynamics`).
    psi_prev : rad
        Blade azimuth at ``t_new - h`` (the previous step's end): with ``use_pred`` the
        stored ``Phi``, ``Gb``, ``Gg`` linearise the step that ended at hub angle
        ``ref[0]``; the increment is turned by ``psi_prev - ref[0]`` (zero when they are
        the previous step's, as in the full filter).
    jac_free : bool
        The steady-state gain's step (:func:`filter_steps`): modified Newton on the stored
        matrix until a step is below ``tol``, no exact Jacobian unless the iterations
        stall, and then no ``F``, ``G`` (``Phi``, ``Gb``, ``Gg`` and ``blocks`` stay those
        of the last Jacobian, at hub angle ``ref[0]``).
    g_x : m/s^2
        Gravity along the hub's ``-x`` at ``t_new`` (a tilted shaft,
        :func:`rotorid.aero.forward.gravity_hub`; ``g_eff`` is then its ``-z`` part). It
        breaks the shaft-rotation equivariance of the residual, not of its Jacobian: the
        Newton matrix is reused as in hover, the predictor is first order in it and
        Newton converges to the tilted-gravity step. ``Gg`` is then ``dz/dg_eff`` with
        ``g_x / g_eff`` held (the gravity ramp scales both).
    pred_err : (n,) in/out, optional
        With ``use_pred``: a correction ``e`` added to the linearised prediction before
        it is turned with the hub (``z ~ G(omega h) (z_prev + F_prev dx + ... + e)``);
        on return this step's error of the linearised prediction (the converged state
        minus the prediction without ``e``), zeros when there was no prediction. What
        the linearisation leaves out and varies smoothly, the change of the blade pitch
        with the cyclic over the step and the tilted gravity turning in the blade's
        frame (forward flight: not equivariant under shaft rotations), is carried over
        from step to step this way (:func:`filter_steps` passes the last two errors'
        extrapolation, in forward flight only). Newton converges to the same root,
        within its tolerance, from either start.
    lazy_rows : bool
        Above ``_GJ_MAX`` unknowns (``blocks[3]`` the band factors of ``S``): do not form
        the dense ``Phi`` (``F_b``, an ``(m, 2m)`` band solve); the predictor applies the
        previous step's ``F_b`` by one band solve with the stored blocks instead
        (:func:`_phi_times_banded`), with ``c_prev = -a1 / h_prev`` of the step that
        factorised them. ``Phi`` is then not written (for :func:`propagate_banded`, which
        does not read it). ``Gb`` and ``Gg`` are written as always.

    The pitch controls (collective and cyclic, read by the chain at the blade azimuth
    ``psi_b``) are those in ``chain_par``: the caller writes the step's controls
    (:func:`rotorid.multibody.stepper.set_pitch_controls`).

    Returns
    -------
    ok : bool
        False if Newton did not converge (``blocks`` then hold its last matrix).

    Notes
    -----
    Modified Newton with ``G(delta) J^{-1} G(delta)^T`` (model equivariance under shaft
    rotations, :mod:`rotorid.multibody.stepper`). Predictor: the model is equivariant,
    so this step's map is the previous one turned with the hub, ``z(x) = G(omega h)
    z_prev(G(-omega h) x)``, and to first order ``z ~ G(omega h) (z_prev + F_prev dx +
    G_prev dp + dz/dg dg)``; its error is second order in the Kalman correction and the
    blade's motion over a step. Once the observed contraction ``rho`` of the modified
    iterations predicts the next step below ``50 tol``, the exact ``J`` is evaluated and
    factorised at the iterate and a full Newton step taken with it. If that step is
    below ``100 tol`` the state is converged: the error after a full Newton step is
    quadratic in the step (``~1e-16`` here), and this ``J``, evaluated within ``100 tol``
    of the solution, gives ``F`` and ``G`` (to that relative accuracy, ``1e-8`` by
    default) and is the next step's Newton matrix. Otherwise the iterations go on until
    a modified step is below ``tol`` and ``J`` is evaluated there. A step typically
    costs one residual evaluation and one Jacobian. With
    ``J F = -J_prev = c E G(w h)``, ``c = -a1/h``, and ``J G = -J_p``, the ``b`` rows are
    ``F_b = c [-S^{-1} C A^{-1}, S^{-1}] E G(w h)`` and ``G_b = -S^{-1} J_{p,b}`` (``J_p``
    has no ``q`` rows); the ``q`` rows follow from the kinematic rows,
    ``F_q = A^{-1} (c G(w h)_q - B F_b)`` (:func:`full_step_jacobians`).
    """
    N = mass.shape[0]
    n = x.shape[0]
    m = n // 2
    n_p = input_bodies.shape[0]
    psi = psi_b  # the hub angle of the equivariance (only differences matter)
    hrot = np.empty(n)
    rotate_blade_vector(x, nh, N, w * h, hrot)  # the BDF history term, G(w h) x_k
    c = -a1 / h
    work = np.empty(n)
    dz = np.empty(n)
    ref_valid = ref[1] != 0.0
    if use_pred and ref_valid:
        # F_prev dx + G_prev dp + dz/dg dg, the q rows through the kinematic rows; the
        # linearisation is at hub angle ref[0] (equivariance: F(G x) = G F(x) G^T)
        dl = psi_prev - ref[0]
        dxr = np.empty(n)
        if dl != 0.0:
            rotate_blade_vector(dx, nh, N, -dl, dxr)
        else:
            dxr[:] = dx
        if lazy_rows and m > _GJ_MAX:
            h_prev = -a1 / c_prev  # the step that factorised blocks (its G(w h_prev))
            u = _phi_times_banded(blocks, c_prev, E, w * h_prev, nh, N, dxr) + np.dot(Gb, dp)
        else:
            u = np.dot(Phi, dxr) + np.dot(Gb, dp)
        for i in range(m):
            u[i] += Gg[i] * dg
        rotate_blade_vector(dxr, nh, N, w * h, work)
        uq = np.dot(blocks[0], c * work[:m] - np.dot(blocks[1], u))
        for i in range(m):
            work[i] = uq[i]
            work[m + i] = u[i]
        if dl != 0.0:
            rotate_blade_vector(work, nh, N, dl, dxr)
            work[:] = dxr
        for i in range(n):
            work[i] += z_prev[i]
        if pred_err is not None:
            # the previous step's error carried over; pred_err then holds this step's
            # linearised prediction (its error is taken after Newton)
            for i in range(n):
                dxr[i] = work[i] + pred_err[i]
            rotate_blade_vector(dxr, nh, N, omega * h, z)
            rotate_blade_vector(work, nh, N, omega * h, pred_err)
        else:
            rotate_blade_vector(work, nh, N, omega * h, z)
    else:
        rotate_blade_vector(x, nh, N, omega * h, z)  # x turned with the hub
    zdot = np.empty(n)
    gen = np.empty(n)
    r = np.empty(n)
    y = np.empty(n)
    Jp = np.empty((n, N))
    refreshed = False  # an exact Jacobian was evaluated in this call
    if ref[1] == 0.0:
        _bdf_rate(z, hrot, a0, a1, h, w, nh, N, gen, zdot)
        ref[3] += 1.0
        refreshed = True
        Jp, good = _newton_blocks(z, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in,
                                  c_out, kst, beta, chain_par, hinge_damp, P_body, c_ac, a0,
                                  h, w, E, blocks, r, keep, J_keep, g_x)
        if not good:
            return False
        ref[0] = psi
        ref[1] = 1.0
    u0 = np.zeros(3)
    f0 = np.zeros((N, 3))
    last = np.inf
    ok = False
    fresh = False  # blocks hold the exact J at (within tol of) the converged state
    rho = ref[4] if ref[4] > 0.0 else 1.0  # contraction of the modified iterations
    jac_tol = 100.0 * tol  # J_new within this of the solution is exact for F and G
    for it in range(1, max_iter + 1):
        _bdf_rate(z, hrot, a0, a1, h, w, nh, N, gen, zdot)
        blade_residual_only(z, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in, c_out,
                            kst, beta, chain_par, hinge_damp, P_body, c_ac, f0, u0, False, r,
                            g_x)
        delta = psi - ref[0]
        rotate_blade_vector(r, nh, N, -delta, work)
        solve_newton(blocks, work, y)
        rotate_blade_vector(y, nh, N, delta, dz)
        size = 0.0
        for i in range(n):
            z[i] -= dz[i]
            v = abs(dz[i]) / (1.0 + abs(z[i]))
            if v > size:
                size = v
        ref[2] += 1.0
        if not np.isfinite(np.sum(dz)):
            return False
        if size <= tol:
            ok = True
            break
        if last < np.inf:
            rho = min(max(size / last, 1e-6), 1.0)
        # the next step would be below jac_tol (the steady gain needs no exact J)
        finish = (not jac_free) and rho * size <= 0.5 * jac_tol
        if finish or size > 0.25 * last or it % 6 == 0:
            # the exact Jacobian at the iterate; when finishing also a full Newton step
            _bdf_rate(z, hrot, a0, a1, h, w, nh, N, gen, zdot)
            ref[3] += 1.0
            refreshed = True
            Jp, good = _newton_blocks(z, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in,
                                      c_out, kst, beta, chain_par, hinge_damp, P_body, c_ac,
                                      a0, h, w, E, blocks, r, keep, J_keep, g_x)
            if not good:
                ref[1] = 0.0
                return False
            ref[0] = psi
            if finish:
                solve_newton(blocks, r, dz)
                step = 0.0
                for i in range(n):
                    z[i] -= dz[i]
                    v = abs(dz[i]) / (1.0 + abs(z[i]))
                    if v > step:
                        step = v
                if not np.isfinite(np.sum(dz)):
                    return False
                rho = min(max(step / size, 1e-6), 1.0)
                size = step
                if size <= jac_tol:
                    # converged: the error after a full Newton step is O(step^2)
                    ok = True
                    fresh = True
                    break
        last = size
    ref[4] = rho
    if not ok:
        return False
    if pred_err is not None:
        if use_pred and ref_valid:
            for i in range(n):
                pred_err[i] = z[i] - pred_err[i]
        else:
            pred_err[:] = 0.0
    if jac_free and not refreshed:
        # the stored matrix and F, G stay those of the last exact Jacobian
        if keep:
            _bdf_rate(z, hrot, a0, a1, h, w, nh, N, gen, zdot_keep)
        return True
    if not fresh:
        # exact Jacobians at the converged state
        _bdf_rate(z, hrot, a0, a1, h, w, nh, N, gen, zdot)
        ref[3] += 1.0
        Jp, good = _newton_blocks(z, zdot, psi_b, omega, g_eff, nh, mass, inertia, c_in,
                                  c_out, kst, beta, chain_par, hinge_damp, P_body, c_ac, a0,
                                  h, w, E, blocks, r, keep, J_keep, g_x)
        if not good:
            ref[1] = 0.0
            return False
        ref[0] = psi
    if keep:
        Jp_keep[:, :] = Jp
        _bdf_rate(z, hrot, a0, a1, h, w, nh, N, gen, zdot_keep)
    Sinv = blocks[3]
    tilt = g_x / g_eff if g_x != 0.0 and g_eff != 0.0 else 0.0
    if m > _GJ_MAX:
        _step_rows_banded(blocks, blocks[3], c, E, Jp, input_bodies, mass, tilt, nh, N, Phi,
                          Gb, Gg, not lazy_rows)
        if w != 0.0 and not lazy_rows:
            _rotate_matrix_rows(Phi, -w * h, nh, N)
        return True
    Y = np.dot(Sinv, blocks[2])  # S^{-1} C A^{-1}
    for i in range(m):
        for j in range(m):
            Phi[i, j] = -c * Y[i, j]
            Phi[i, m + j] = c * (Sinv[i, j] * E[m + j])
    if w != 0.0:
        # each row of F_b E-scaled, times G(w h) = G(-w h) applied to the row
        _rotate_matrix_rows(Phi, -w * h, nh, N)
    Jpb = np.empty((m, n_p))
    for j in range(n_p):
        for i in range(m):
            Jpb[i, j] = Jp[m + i, input_bodies[j]]
    Gb[:, :] = -np.dot(Sinv, Jpb)
    # dz/dg_eff = -J^{-1} dr/dg: dr/dg is the body masses on the vertical force rows
    # (and, on a tilted shaft, g_x / g_eff of them on the -x rows)
    for i in range(m):
        acc = 0.0
        for b in range(N):
            acc += Sinv[i, nh + 6 * b + 2] * mass[b]
        if tilt != 0.0:
            for b in range(N):
                acc += tilt * (Sinv[i, nh + 6 * b] * mass[b])
        Gg[i] = -acc
    return True


@njit(cache=True, nogil=True)
def _step_rows_banded(blocks, LB, c, E, Jp, input_bodies, mass, tilt, nh, N, Phi, Gb,
                      Gg, with_phi=True):  # pragma: no cover
    """:func:`blade_step`'s ``F_b`` (before the turn by ``G(w h)``), ``G_b`` and
    ``dz/dg_eff`` from the band factors ``LB`` of ``S`` (:func:`band_factor`;
    ``blocks[3]`` above ``_GJ_MAX``):
    one band solve with the right-hand sides ``[C A^{-1}, E_b, J_{p,b}, dr/dg]``
    instead of products with a dense ``S^{-1}`` (equal to round-off). Without
    ``with_phi`` only ``G_b`` and ``dz/dg_eff`` (``Phi`` not written)."""
    m = blocks.shape[1]
    n_p = input_bodies.shape[0]
    n = 2 * m
    o = n if with_phi else 0  # the column of G_b's right-hand sides
    R = np.zeros((m, o + n_p + 1))
    if with_phi:
        R[:, :m] = blocks[2]
    for i in range(m):
        if with_phi:
            R[i, m + i] = E[m + i]
        for j in range(n_p):
            R[i, o + j] = Jp[m + i, input_bodies[j]]
    for b in range(N):
        R[nh + 6 * b + 2, o + n_p] = mass[b]
        if tilt != 0.0:
            R[nh + 6 * b, o + n_p] = tilt * mass[b]
    band_solve(LB, nh, N, R, R)
    for i in range(m):
        if with_phi:
            for j in range(m):
                Phi[i, j] = -c * R[i, j]
                Phi[i, m + j] = c * R[i, m + j]
        for j in range(n_p):
            Gb[i, j] = -R[i, o + j]
        Gg[i] = -R[i, o + n_p]


@njit(cache=True, nogil=True)
def _phi_times_banded(blocks, c, E, wh, nh, N, x):  # pragma: no cover
    """``F_b x = c S^{-1} [-C A^{-1}, E_b] G(w h) x`` (m,) for one vector ``x`` (n,),
    from the band factors in ``blocks[3]``: what the dense ``Phi`` of
    :func:`_step_rows_banded` times ``x`` gives, to round-off."""
    m = blocks.shape[1]
    n = 2 * m
    xr = np.empty(n)
    rotate_blade_vector(x, nh, N, wh, xr)
    CAi = blocks[2]
    rhs = np.empty(m)
    for i in range(m):
        acc = E[m + i] * xr[m + i]
        for j in range(m):
            acc -= CAi[i, j] * xr[j]
        rhs[i] = c * acc
    out = np.empty(m)
    band_solve_vector(blocks[3], nh, N, rhs, out)
    return out


@njit(cache=True, nogil=True)
def full_step_jacobians(blocks, Phi, Gb, c, w, h, nh, N, F, G):  # pragma: no cover
    """Whole ``F`` (n, n) and ``G`` (n, n_p) from the ``b`` rows and the blocks.

    ``F_q = A^{-1} (c G(w h)_q - B F_b)`` and ``G_q = -A^{-1} B G_b`` (the kinematic rows
    of ``J F = c E G(w h)`` and ``J G = -J_p``; ``E = 1`` on ``q``).
    """
    m = blocks.shape[1]
    n = 2 * m
    Rq = np.empty((m, n))  # q rows of G(w h)
    e = np.zeros(n)
    col = np.empty(n)
    for j in range(n):
        e[:] = 0.0
        e[j] = 1.0
        rotate_blade_vector(e, nh, N, w * h, col)
        Rq[:, j] = col[:m]
    F[m:, :] = Phi
    F[:m, :] = np.dot(blocks[0], c * Rq - np.dot(blocks[1], Phi))
    G[m:, :] = Gb
    G[:m, :] = -np.dot(blocks[0], np.dot(blocks[1], Gb))


@njit(cache=True, nogil=True)
def _scaled_rotated_q(M, c, delta, nh, N, out):  # pragma: no cover
    """``out[i, j] = c (G(delta) M[:, j])_i`` for the ``m`` rows of ``out`` (the ``q`` part).

    ``M`` (n, k), any layout; ``out`` (m, k). ``delta = 0`` skips the rotation. The rows
    ``G`` turns (each body's x, y position pair and its Euler-parameter pairs, as
    :func:`rotorid.multibody.stepper.rotate_blade_vector`, the same expressions) are
    mixed in place of a per-column copy and rotation: the trigonometry once per call.
    """
    m, k = out.shape
    for i in range(m):
        for j in range(k):
            out[i, j] = c * M[i, j]
    if delta == 0.0:
        return
    cd, sd = np.cos(delta), np.sin(delta)
    qc, qs = np.cos(0.5 * delta), np.sin(0.5 * delta)
    for b in range(N):
        o = nh + 7 * b
        for j in range(k):
            a, bb = M[o, j], M[o + 1, j]
            out[o, j] = c * (cd * a - sd * bb)
            out[o + 1, j] = c * (sd * a + cd * bb)
            p0, p1, p2, p3 = M[o + 3, j], M[o + 4, j], M[o + 5, j], M[o + 6, j]
            out[o + 3, j] = c * (qc * p0 - qs * p3)
            out[o + 4, j] = c * (qc * p1 - qs * p2)
            out[o + 5, j] = c * (qc * p2 + qs * p1)
            out[o + 6, j] = c * (qc * p3 + qs * p0)


@njit(cache=True, nogil=True)
def _rotate_matrix_rows(M, delta, nh, N):  # pragma: no cover
    """Each row of ``M`` (r, n) replaced in place by ``G(delta)`` applied to it
    (:func:`rotorid.multibody.stepper.rotate_blade_vector`'s expressions, the
    trigonometry once per call)."""
    n = M.shape[1]
    nq = nh + 7 * N
    cd, sd = np.cos(delta), np.sin(delta)
    qc, qs = np.cos(0.5 * delta), np.sin(0.5 * delta)
    for i in range(M.shape[0]):
        for b in range(N):
            o = nh + 7 * b
            a, bb = M[i, o], M[i, o + 1]
            M[i, o] = cd * a - sd * bb
            M[i, o + 1] = sd * a + cd * bb
            p0, p1, p2, p3 = M[i, o + 3], M[i, o + 4], M[i, o + 5], M[i, o + 6]
            M[i, o + 3] = qc * p0 - qs * p3
            M[i, o + 4] = qc * p1 - qs * p2
            M[i, o + 5] = qc * p2 + qs * p1
            M[i, o + 6] = qc * p3 + qs * p0
            v = nq + nh + 6 * b
            if v + 1 < n:
                a, bb = M[i, v], M[i, v + 1]
                M[i, v] = cd * a - sd * bb
                M[i, v + 1] = sd * a + cd * bb


@njit(cache=True, nogil=True)
def _q_rows_of_prediction(RP, T, Bm, bcols, bcnt, Ainv, acols, acnt, m):  # pragma: no cover
    """``T_q = A^{-1} (RP - B T_b)`` into ``T[:m]`` (shared by :func:`propagate_structured`
    and :func:`propagate_banded`): ``RP`` (m, n_a) holds ``c (G(w h) P)_q`` and is changed
    in place, ``T[m:]`` holds ``T_b``; ``A^{-1}`` and ``B`` by their row patterns."""
    n_a = RP.shape[1]
    for i in range(m):
        for kk in range(bcnt[i]):
            k = bcols[i, kk]
            f = Bm[i, k]
            for j in range(n_a):
                RP[i, j] -= f * T[m + k, j]
    for i in range(m):
        k = acols[i, 0]
        f = Ainv[i, k]
        for j in range(n_a):
            T[i, j] = f * RP[k, j]
        for kk in range(1, acnt[i]):
            k = acols[i, kk]
            f = Ainv[i, k]
            for j in range(n_a):
                T[i, j] += f * RP[k, j]


@njit(cache=True, nogil=True)
def _assemble_prediction(W, Pxb, T, P, Pn, Bm, bcols, bcnt, Ainv, acols, acnt, q_diag,
                         n, m, n_p):  # pragma: no cover
    """The prediction's blocks into ``Pn`` (shared by :func:`propagate_structured` and
    :func:`propagate_banded`): ``P_qq = (W - P_qb B^T) A^{-T}`` from ``W = c (T_q
    G(w h)^T)_q`` (changed in place), the cross blocks from ``Pxb`` (n, m) and ``T``
    (n, n_a), the inputs' block from ``P``, plus ``Q``; symmetrised and scanned.

    Returns ``(Pn, total, dmin, dmax)`` as :func:`propagate_structured`.
    """
    n_a = n + n_p
    for j in range(m):
        for kk in range(bcnt[j]):
            k = bcols[j, kk]
            f = Bm[j, k]
            for i in range(m):
                W[i, j] -= Pxb[i, k] * f
    for i in range(m):
        for j in range(m):
            acc = 0.0
            for kk in range(acnt[j]):
                k = acols[j, kk]
                acc += W[i, k] * Ainv[j, k]
            Pn[i, j] = acc
    for i in range(n):
        for j in range(m):
            Pn[i, m + j] = Pxb[i, j]
        for j in range(n_p):
            Pn[i, n + j] = T[i, n + j]
    for i in range(m):
        for j in range(m):
            Pn[m + i, j] = Pxb[j, i]
    for i in range(n_p):
        for j in range(n):
            Pn[n + i, j] = T[j, n + i]
        for j in range(n_p):
            Pn[n + i, n + j] = P[n + i, n + j]
    for i in range(n_a):
        Pn[i, i] += q_diag[i]
    total, dmin, dmax = symmetrise_and_scan(Pn)
    return Pn, total, dmin, dmax


@njit(cache=True, nogil=True)
def propagate_structured(P, Phi, Gb, blocks, c, w, h, nh, N, q_diag):  # pragma: no cover
    """``F_a P F_a^T + Q`` (as :func:`rotorid.estimation._kernels.propagate_covariance`)
    from the ``b`` rows of ``[F G]`` and the Newton blocks, without forming ``F_q``.

    With ``Psi = [F_b, G_b]`` and ``[F G]_q = A^{-1} (c [G(w h)_q, 0] - B Psi)``:
    ``T = [F G] P`` is ``T_b = Psi P`` and ``T_q = A^{-1} (c (G(w h) P)_q - B T_b)``;
    ``P^-_{x,b} = T Psi^T``, ``P^-_{qq} = (c (T_q G(w h)^T)_q - P^-_{q,b} B^T) A^{-T}``,
    ``P^-_{x,p} = T_p``, ``P^-_{pp} = P_pp``. ``A^{-1}`` and ``B`` are sparse (block
    diagonal; at most 4 non-zeros a row), so the cost is two products with ``Psi``
    (m = n/2 rows) instead of two with the whole ``[F G]``.
    Returns the new covariance and the scan of ``symmetrise_and_scan``.
    """
    m = blocks.shape[1]
    n = 2 * m
    n_a = P.shape[0]
    n_p = n_a - n
    Ainv = blocks[0]
    Bm = blocks[1]
    acols = np.empty((m, m), np.int64)
    acnt = np.empty(m, np.int64)
    bcols = np.empty((m, m), np.int64)
    bcnt = np.empty(m, np.int64)
    _row_pattern(Ainv, acols, acnt)
    _row_pattern(Bm, bcols, bcnt)
    Psi = np.empty((m, n_a))
    Psi[:, :n] = Phi
    Psi[:, n:] = Gb
    T = np.empty((n, n_a))
    T[m:, :] = np.dot(Psi, P)  # T_b
    # T_q = A^{-1} (c (G(w h) P)_q - B T_b)
    RP = np.empty((m, n_a))
    _scaled_rotated_q(P[:n, :], c, w * h, nh, N, RP)
    _q_rows_of_prediction(RP, T, Bm, bcols, bcnt, Ainv, acols, acnt, m)
    Pxb = np.dot(T, np.ascontiguousarray(Psi.T))  # (n, m)
    Pn = np.empty((n_a, n_a))
    # P_qq = (c (T_q G(w h)^T)_q - P_qb B^T) A^{-T}
    Wt = np.empty((m, m))  # W^T: the rows of T_q are the columns of T_q^T
    _scaled_rotated_q(T[:m, :n].T, c, w * h, nh, N, Wt)
    W = np.ascontiguousarray(Wt.T)
    return _assemble_prediction(W, Pxb, T, P, Pn, Bm, bcols, bcnt, Ainv, acols, acnt,
                                q_diag, n, m, n_p)


@njit(cache=True, nogil=True)
def _scaled_rotated_b(M, c, delta, nh, N, out):  # pragma: no cover
    """``out[i, j] = c (G(delta) M[:, j])_{m + i}``, the ``b = (v, mu)`` rows of the turned
    columns (``M`` (n, k), ``out`` (m, k)); each body's x, y velocity pair turns, as in
    :func:`rotorid.multibody.stepper.rotate_blade_vector` (the same expressions)."""
    m, k = out.shape
    for i in range(m):
        for j in range(k):
            out[i, j] = c * M[m + i, j]
    if delta == 0.0:
        return
    cd, sd = np.cos(delta), np.sin(delta)
    for b in range(N):
        v = nh + 6 * b
        for j in range(k):
            a, bb = M[m + v, j], M[m + v + 1, j]
            out[v, j] = c * (cd * a - sd * bb)
            out[v + 1, j] = c * (sd * a + cd * bb)


@njit(cache=True, nogil=True)
def _chain_rows_times(CAi, ccols, ccnt, Rq, E, Rb, m, out):  # pragma: no cover
    """``out = -(C A^{-1}) Rq + E_b Rb`` (all (m, k); ``C A^{-1}`` by its row pattern)."""
    k = out.shape[1]
    for i in range(m):
        e = E[m + i]
        for j in range(k):
            out[i, j] = e * Rb[i, j]
        for kk in range(ccnt[i]):
            q = ccols[i, kk]
            f = CAi[i, q]
            for j in range(k):
                out[i, j] -= f * Rq[q, j]


@njit(cache=True, nogil=True)
def propagate_banded(P, Phi, Gb, blocks, c, w, h, nh, N, q_diag, E,
                     LB):  # pragma: no cover
    """:func:`propagate_structured` with the band factors ``LB`` of ``S``
    (:func:`band_factor`; ``blocks[3]`` of :func:`factor_newton` above ``_GJ_MAX``
    unknowns): the two products with the dense ``Psi = [F_b, G_b]`` become band solves.

    ``F_b = c S^{-1} [-C A^{-1}, E_b] G(w h)`` (:func:`blade_step`), so
    ``T_b = Psi P = S^{-1} (c [-C A^{-1}, E_b] G(w h) P_x) + G_b P_p`` and
    ``(T Psi^T)^T = S^{-1} (c [-C A^{-1}, E_b] G(w h) T_x^T) + G_b T_p^T``: products with
    the sparse ``C A^{-1}`` (about 21 non-zeros a row) and two band solves with ``n_a``
    and ``n`` right-hand sides, ``O(n_a^2 b)`` instead of ``O(n_a^2 m)``. ``Phi`` is
    not read (kept for the signature of :func:`propagate_structured`); ``E`` (n,) is the
    mass diagonal of the Newton matrix. Equal to :func:`propagate_structured` to
    round-off. Returns the new covariance and the scan of ``symmetrise_and_scan``.
    """
    m = blocks.shape[1]
    n = 2 * m
    n_a = P.shape[0]
    n_p = n_a - n
    Ainv = blocks[0]
    Bm = blocks[1]
    CAi = blocks[2]
    acols = np.empty((m, m), np.int64)
    acnt = np.empty(m, np.int64)
    bcols = np.empty((m, m), np.int64)
    bcnt = np.empty(m, np.int64)
    ccols = np.empty((m, m), np.int64)
    ccnt = np.empty(m, np.int64)
    _row_pattern(Ainv, acols, acnt)
    _row_pattern(Bm, bcols, bcnt)
    _row_pattern(CAi, ccols, ccnt)
    wh = w * h
    T = np.empty((n, n_a))
    # T_b = S^{-1} (c [-C A^{-1}, E_b] G(w h) P_x) + G_b P_p
    RP = np.empty((m, n_a))
    _scaled_rotated_q(P[:n, :], c, wh, nh, N, RP)  # c (G(w h) P)_q
    RB = np.empty((m, n_a))
    _scaled_rotated_b(P[:n, :], c, wh, nh, N, RB)
    X = np.empty((m, n_a))
    _chain_rows_times(CAi, ccols, ccnt, RP, E, RB, m, X)
    band_solve(LB, nh, N, X, X)
    if n_p > 0:
        X += np.dot(Gb, P[n:, :])
    T[m:, :] = X
    # T_q = A^{-1} (c (G(w h) P)_q - B T_b)
    _q_rows_of_prediction(RP, T, Bm, bcols, bcnt, Ainv, acols, acnt, m)
    # Pxb^T = Psi T^T = S^{-1} (c [-C A^{-1}, E_b] G(w h) T_x^T) + G_b T_p^T
    TxT = T[:, :n].T
    Wq = np.empty((m, n))
    _scaled_rotated_q(TxT, c, wh, nh, N, Wq)  # c (G(w h) T_x^T)_q; its first m columns
    Wb = np.empty((m, n))
    _scaled_rotated_b(TxT, c, wh, nh, N, Wb)
    PxbT = np.empty((m, n))
    _chain_rows_times(CAi, ccols, ccnt, Wq, E, Wb, m, PxbT)
    band_solve(LB, nh, N, PxbT, PxbT)
    if n_p > 0:
        PxbT += np.dot(Gb, np.ascontiguousarray(T[:, n:].T))
    Pxb = np.ascontiguousarray(PxbT.T)  # (n, m)
    Pn = np.empty((n_a, n_a))
    # P_qq = (c (T_q G(w h)^T)_q - P_qb B^T) A^{-T}; c (T_q G(w h)^T)_q^T = Wq[:, :m]
    W = np.ascontiguousarray(Wq[:, :m].T)
    return _assemble_prediction(W, Pxb, T, P, Pn, Bm, bcols, bcnt, Ainv, acols, acnt,
                                q_diag, n, m, n_p)


@njit(cache=True, nogil=True)
def _whitened_rows(P, hi, hv, cnt, nu, r_diag):  # pragma: no cover
    """``M^T = H P`` (m, n_a), the Cholesky factor ``L`` of ``S = H P H^T + R`` and
    ``X = L^{-1} [M^T | nu]`` (m, n_a + 1) for a sparse ``H`` (see
    :func:`joseph_update_sparse`); ``ok`` False if ``S`` is not positive definite."""
    m = hi.shape[0]
    n_a = P.shape[0]
    # M^T = H P, row r the sum over its entries of hv P[hi, :]: whole rows of P (the
    # inner loop contiguous and vectorised, no gather), each entry summed from zero in
    # the order of the row's entries, so the same numbers as an entry-by-entry dot product
    Mt = np.zeros((m, n_a))
    for r in range(m):
        for c in range(cnt[r]):
            a = hv[r, c]
            row = hi[r, c]
            for j in range(n_a):
                Mt[r, j] += a * P[row, j]
    S = np.empty((m, m))
    for r in range(m):
        for q in range(m):
            acc = 0.0
            for c in range(cnt[q]):
                acc += hv[q, c] * Mt[r, hi[q, c]]
            S[r, q] = acc
        S[r, r] += r_diag[r]
    for i in range(m):
        for j in range(i + 1, m):
            a = 0.5 * (S[i, j] + S[j, i])
            S[i, j] = a
            S[j, i] = a
    # Cholesky S = L L^T
    L = np.zeros((m, m))
    X = np.empty((m, n_a + 1))
    for j in range(m):
        acc = S[j, j]
        for c in range(j):
            acc -= L[j, c] * L[j, c]
        if not acc > 0.0:
            return Mt, L, X, False
        L[j, j] = np.sqrt(acc)
        for i in range(j + 1, m):
            acc = S[i, j]
            for c in range(j):
                acc -= L[i, c] * L[j, c]
            L[i, j] = acc / L[j, j]
    # X = L^{-1} [M^T | nu] by forward substitution (rows of X are contiguous)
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
    return Mt, L, X, True


@njit(cache=True, nogil=True)
def _whitened_nis(X, n_real):  # pragma: no cover
    """NIS ``nu^T S^-1 nu`` of the first ``n_real`` rows (the real channels; the dummy
    rows after them are not counted) from the whitened innovations ``w = L^-1 nu``, the
    last column of :func:`_whitened_rows`' ``X``: ``sum_i w_i^2``. NaN without real
    channels (``n_real = 0``: only dummies)."""
    if n_real == 0:
        return np.nan
    c = X.shape[1] - 1
    nis = 0.0
    for i in range(n_real):
        nis += X[i, c] * X[i, c]
    return nis


@njit(cache=True, nogil=True)
def _back_substitute(L, X):  # pragma: no cover
    """``X <- L^{-T} X`` in place (``L`` lower triangular, ``X`` (m, k), rows contiguous)."""
    m = L.shape[0]
    k = X.shape[1]
    for i in range(m - 1, -1, -1):
        for c in range(i + 1, m):
            f = L[c, i]
            for col in range(k):
                X[i, col] -= f * X[c, col]
        d = 1.0 / L[i, i]
        for col in range(k):
            X[i, col] *= d


@njit(cache=True, nogil=True)
def joseph_update_sparse(P, hi, hv, cnt, nu, r_diag, n_real, L_out, Kt_out):  # pragma: no cover
    """:func:`rotorid.estimation._kernels.joseph_update` for a sparse ``H``, diagonal ``R``.

    Row ``r`` of ``H`` is ``sum_{c < cnt[r]} hv[r, c] e_{hi[r, c]}^T`` (``hi``, ``hv`` shape
    (m, K), padded): a kinematic sensor selects three state components, a strain gauge
    the coordinates of two or three interface springs, an accelerometer the states of
    its body and neighbours and the inputs (feed-through). ``r_diag`` (m,) is the diagonal
    of ``R``. ``L_out`` (m, m) and ``Kt_out`` (m, n_a) receive the Cholesky factor of
    the innovation covariance ``S = L L^T`` and the gain ``K^T`` (what the steady-state
    gain of :func:`filter_steps` keeps). Same algebra and returns (``P+, dx_a, nis, ok,
    total, dmin, dmax``); the products with ``H`` cost ``O(n K m)`` instead of
    ``O(n^2 m)``. The sums run over the entries in order from zero, so a three-entry row
    gives exactly the numbers of the kinematic-only kernel this generalises.
    """
    m = hi.shape[0]
    n_a = P.shape[0]
    Mt, L, X, ok = _whitened_rows(P, hi, hv, cnt, nu, r_diag)
    if not ok:
        return P, nu, np.nan, False, 0.0, 0.0, 0.0
    nis = _whitened_nis(X, n_real)
    _back_substitute(L, X)
    # K = M S^{-1} = X[:, :n_a]^T;  K nu = M S^{-1} nu
    dxa = np.zeros(n_a)
    for r in range(m):
        xr = X[r, n_a]
        for i in range(n_a):
            dxa[i] += Mt[r, i] * xr
    # P = (I-KH) P (I-KH)^T + K R K^T  (Joseph form), as W = (I-KH) P = P - K M^T,
    # P+ = W (I-KH)^T + K R K^T = W - (W H^T - K R) K^T
    Kt = np.ascontiguousarray(X[:, :n_a])  # K^T
    W = P - np.dot(Kt.T, Mt)
    V = np.empty((n_a, m))  # W H^T - K R
    for i in range(n_a):
        for q in range(m):
            acc = 0.0
            for c in range(cnt[q]):
                acc += hv[q, c] * W[i, hi[q, c]]
            V[i, q] = acc - X[q, i] * r_diag[q]
    W -= np.dot(V, Kt)
    total, dmin, dmax = symmetrise_and_scan(W)
    L_out[:, :] = L
    Kt_out[:, :] = Kt
    return W, dxa, nis, True, total, dmin, dmax


@njit(cache=True, nogil=True)
def symmetric_update_sparse(P, hi, hv, cnt, nu, r_diag, n_real, L_out, Kt_out,
                            want_gain=True):  # pragma: no cover
    """:func:`joseph_update_sparse` in the optimal gain's symmetric form, half the work.

    With ``U = L^{-1} H P`` and ``w = L^{-1} nu`` (``S = L L^T``): ``K = U^T L^{-1}``,
    ``dx = K nu = U^T w``, ``P+ = P - K S K^T = P - U^T U``, equal to the Joseph form
    for the optimal gain (``filter.update_form: symmetric``, the default, and always with
    ``filter.gain: steady``; ``update_form: joseph`` keeps the Joseph form). One rank-m product with the ``n_a x n_a`` covariance instead of two and
    no ``W H^T``; the result is symmetrised and scanned as there (a variance below
    ``-1e-10`` of the largest stops the compiled loop, whose Python redo is Joseph's).
    Same arguments and returns; ``want_gain`` False leaves ``L_out`` and ``Kt_out``
    untouched (the full gain's steps keep no table: no ``L^{-T} U`` back substitution).
    """
    n_a = P.shape[0]
    Mt, L, X, ok = _whitened_rows(P, hi, hv, cnt, nu, r_diag)
    if not ok:
        return P, nu, np.nan, False, 0.0, 0.0, 0.0
    nis = _whitened_nis(X, n_real)
    U = np.ascontiguousarray(X[:, :n_a])
    w = np.ascontiguousarray(X[:, n_a])
    dxa = np.dot(U.T, w)
    Pn = P - np.dot(U.T, U)  # P+ = P - K S K^T = P - U^T U
    total, dmin, dmax = symmetrise_and_scan(Pn)
    if want_gain:
        L_out[:, :] = L
        _back_substitute(L, U)  # K^T = L^{-T} U
        Kt_out[:, :] = U
    return Pn, dxa, nis, True, total, dmin, dmax


# -- steady-state gain (filter.gain: steady) ----------------------------------------------
# Layout of the steady-gain state ``sst`` (float64) kept by run_rotor_filter per blade.
SST_FROZEN = 0  # 1.0: the steps use the table's gain and covariance
SST_CONV = 1  # consecutive full steps that agreed with the table's entry a period before
SST_COUNT = 2  # stationary steps since the last reset (the phase is COUNT mod n_tab)
SST_H = 3  # step, hub speed and gravity the table was made at
SST_OMEGA = 4
SST_G = 5
SST_SINCE_CHECK = 6  # fast steps since the last check step
SST_FAST = 7  # counters: fast steps, check steps, failed checks
SST_CHECKS = 8
SST_FAILED = 9
SST_PHASE = 10  # phase and blade azimuth (rad) of the last completed step
SST_PSI = 11
SST_RICCATI = 12  # 1.0: the table is filled by rotor_filter from the Riccati solution
#   (estimation/riccati.py): full steps write no entries, check steps compare at once
SST_SIZE = 13


@njit(cache=True, nogil=True)
def rotate_covariance(P, delta, nh, N, n_x, out):  # pragma: no cover
    """``out = G_a(delta) P G_a(delta)^T``, ``G_a`` the shaft rotation of the blade state
    (:func:`rotorid.multibody.stepper.rotate_blade_vector`) and the identity on the inputs.

    ``P``, ``out`` (n_a, n_a), distinct. The model is equivariant under ``G``, so a
    covariance turned with the hub is the covariance of the turned state. Both passes
    are :func:`_rotate_matrix_rows` (the rows of ``P``, then those of ``out^T``: the same
    expressions as ``rotate_blade_vector`` column by column, bit for bit); ``n_x`` is
    implied by ``nh``, ``N`` and kept for the callers.
    """
    out[:, :] = P
    _rotate_matrix_rows(out, delta, nh, N)  # P G^T: each row turned
    _rotate_matrix_rows(out.T, delta, nh, N)  # G (P G^T): each column turned


@njit(cache=True, nogil=True)
def _rotate_state_rows(Kt, delta, nh, N, n_x, out):  # pragma: no cover
    """Each row of ``Kt`` (m, n_a) turned by ``G_a(delta)`` into ``out`` (a gain's columns)."""
    col = np.empty(n_x)
    rot = np.empty(n_x)
    for r in range(Kt.shape[0]):
        for j in range(n_x):
            col[j] = Kt[r, j]
        rotate_blade_vector(col, nh, N, delta, rot)
        for j in range(n_x):
            out[r, j] = rot[j]
        for j in range(n_x, Kt.shape[1]):
            out[r, j] = Kt[r, j]


@njit(cache=True, nogil=True)
def materialize(Ptab, sst, nh, N, n_x, P):  # pragma: no cover
    """``P`` = the table's posterior covariance of the last completed step, turned to its
    azimuth (what the full filter needs to go on from a steady-gain step)."""
    rotate_covariance(Ptab[int(sst[SST_PHASE])], sst[SST_PSI], nh, N, n_x, P)


@njit(cache=True, nogil=True)
def _steady_error(Kt_new, L, P_new, Kt_old, P_old, floor):  # pragma: no cover
    """How far a full step's gain and covariance are from the table's entry.

    ``max(|dK_ir| s_r / sqrt(P_ii + f_i), |dP_ii| / (P_ii + f_i))`` with
    ``s_r = sqrt(S_rr)`` the innovation std: the change of the correction for a one-sigma
    innovation, in posterior standard deviations of each state, and the relative change
    of each variance. ``floor`` (n_a,) ``f_i`` is the resolution of the comparison in
    each state's own unit (``STEADY_FLOOR`` times the initial variance ``P0_ii``): the
    radial stretch of the stiff blade (variances ~1e-11 m^2, a few micrometres) keeps
    drifting by percents for many seconds without any effect on the estimates.
    """
    m, n_a = Kt_new.shape
    err = 0.0
    sd = np.empty(n_a)
    for i in range(n_a):
        d = P_new[i, i] + floor[i]
        if not d > 0.0:
            return np.inf
        sd[i] = np.sqrt(d)
        e = abs(P_new[i, i] - P_old[i, i]) / d
        if e > err:
            err = e
    for r in range(m):
        s2 = 0.0
        for c in range(r + 1):
            s2 += L[r, c] * L[r, c]
        s_r = np.sqrt(s2)
        for i in range(n_a):
            e = abs(Kt_new[r, i] - Kt_old[r, i]) * s_r / sd[i]
            if e > err:
                err = e
    return err


@njit(cache=True, nogil=True)
def rotating_velocity_cov(P, psi, vidx, Vc):  # pragma: no cover
    """``Vc`` (2N, 2N) = covariance of ``[v_i2 (bodies), v_i3 (bodies)]``, the body-centre
    velocities on the blade's hub-rotating axes at azimuth ``psi`` (``i2 = R_z(psi) e_y``,
    ``i3 = e_z``), from the fixed-frame velocity states ``vidx`` (3N,) of ``P``."""
    N = vidx.shape[0] // 3
    c, s = np.cos(psi), np.sin(psi)
    for a in range(N):
        va = vidx[3 * a]
        for b in range(N):
            vb = vidx[3 * b]
            # r2 = (-s, c, 0): row i2 of R_z(psi)^T
            p22 = (s * s * P[va, vb] - s * c * (P[va, vb + 1] + P[va + 1, vb])
                   + c * c * P[va + 1, vb + 1])
            p23 = -s * P[va, vb + 2] + c * P[va + 1, vb + 2]
            p32 = -s * P[va + 2, vb] + c * P[va + 2, vb + 1]
            Vc[a, b] = p22
            Vc[a, N + b] = p23
            Vc[N + a, b] = p32
            Vc[N + a, N + b] = P[va + 2, vb + 2]


@njit(cache=True, nogil=True)
def _record_posterior(Pu, psi, Pdiag, Pin, Vc, k, blade, n_x, vidx):  # pragma: no cover
    """The records of the posterior covariance ``Pu`` at step ``k`` (blade azimuth psi)."""
    n_a = Pu.shape[0]
    for i in range(n_a):
        Pdiag[k, blade, i] = Pu[i, i]
    Pin[k, blade] = Pu[n_x:, n_x:]
    rotating_velocity_cov(Pu, psi, vidx, Vc[k, blade])


@njit(cache=True, nogil=True)
def _record_turned(Pt, delta, Pdiag, Pin, Vc, k, blade, nh, N, n_x, vidx):  # pragma: no cover
    """:func:`_record_posterior` of ``G_a(delta) Pt G_a(delta)^T`` without forming it.

    ``G`` turns pairs of components (body x, y positions and velocities by ``delta``, the
    Euler-parameter pairs (p0, p3), (p1, p2) by ``delta / 2``): a pair's variances are
    ``c^2 P_aa -+ 2 c s P_ab + s^2 P_bb``. ``Pt`` is at zero azimuth, i.e. on the
    blade's hub-rotating axes: the rotating velocity covariance is read off it.
    """
    n_a = Pt.shape[0]
    for i in range(n_a):
        Pdiag[k, blade, i] = Pt[i, i]
    nq = nh + 7 * N
    c, s = np.cos(delta), np.sin(delta)
    qc, qs = np.cos(0.5 * delta), np.sin(0.5 * delta)
    for b in range(N):
        o = nh + 7 * b
        v = nq + nh + 6 * b
        for a, bb, cc, ss in ((o, o + 1, c, s), (o + 3, o + 6, qc, qs),
                              (o + 4, o + 5, qc, qs), (v, v + 1, c, s)):
            paa, pbb, pab = Pt[a, a], Pt[bb, bb], Pt[a, bb]
            Pdiag[k, blade, a] = cc * cc * paa - 2.0 * cc * ss * pab + ss * ss * pbb
            Pdiag[k, blade, bb] = ss * ss * paa + 2.0 * cc * ss * pab + cc * cc * pbb
    Pin[k, blade] = Pt[n_x:, n_x:]
    rotating_velocity_cov(Pt, 0.0, vidx, Vc[k, blade])


@njit(cache=True, nogil=True)
def _stationary(sst, h, omega, g, n_tab, periodic):  # pragma: no cover
    """Whether this step has the table's step, hub speed and gravity (and, for a periodic
    table, ``n_tab`` steps make one revolution): the operating point has not moved."""
    if n_tab == 0 or sst[SST_COUNT] == 0.0:
        return False
    if abs(h - sst[SST_H]) > 1e-9 * h or abs(omega - sst[SST_OMEGA]) > 1e-9 * abs(omega):
        return False
    if abs(g - sst[SST_G]) > 1e-12 * (1.0 + abs(g)):
        return False
    if periodic and abs(n_tab * omega * h - 2.0 * np.pi) > 1e-6 * abs(omega * h):
        return False
    return True


@njit(cache=True, nogil=True)
def filter_steps(k0, k1, ys, X, Pp, Pdiag, Pin, Vc, ypred, innov, nis, P, status,
                 blocks_save, ref_save, blade, n_blades, tt, psi_hub, om, w, a0, a1, g_eff,
                 nh, mass,
                 inertia, c_in, c_out, kst, beta, chain_par, hinge_damp, c_ac, input_bodies,
                 E, tol, max_iter, blocks, ref, Qd, Rd, kinds, sints, sfloats,
                 dummy_std, quat, vidx, n_tab, stride, n_agree, periodic, symmetric,
                 steady_tol, floor, n_check, Ktab, Ltab, Ptab, sst,
                 gain_err, rec_k0, rec_z, rec_Pf, rec_Pm, rec_F,
                 rec_G, g_x, ctrl, use_ctrl, n_harm=-1,
                 carry_error=-1):  # pragma: no cover
    """Filter steps ``k0 .. k1-1`` of one blade (predict, update, project, record).

    ``ys`` (n_t, n_s) are this blade's measurements; ``X .. Vc`` the records of
    :func:`rotorid.estimation.rotor_filter.run_rotor_filter` with the blade axis (row
    ``k`` holds the posterior at step ``k``); ``ypred``, ``innov``, ``nis`` per blade
    (n_t, n_s), (n_t,); ``P`` (n_a, n_a) in/out the posterior covariance at the current
    step; ``tt``, ``psi_hub``, ``om`` (n_t,) the sample times (s; step ``k`` has
    ``h = tt[k+1] - tt[k]``), hub azimuth of blade 0 (rad) and hub speed (rad/s) at them;
    ``g_eff`` (n_t,) ramped gravity at ``t_k``. On a stop at step ``k``
    (``status = [code, k]``) every record up to ``k`` and ``P`` are the posterior at step
    ``k``, and ``blocks``/``ref`` are restored to their values at the start of the step,
    so the step can be redone from there; this also holds when a kernel raises (with
    the steady gain engaged, ``P`` is then :func:`materialize`'s, done by the caller).
    The prediction is :func:`blade_step` (from the second step of a call on with its
    linearised-previous-step Newton predictor) and :func:`propagate_structured`; the
    measurement is :func:`rotorid.multibody.sensors.blade_measure` (the layout's
    :class:`~rotorid.multibody.sensors.SensorTable` ``kinds, sints, sfloats``) at the
    predicted state and inputs, its rows of ``[H_x, H_p]`` packed sparse for
    :func:`joseph_update_sparse`.

    Steady-state gain (``n_tab > 0``, ``filter.gain: steady``, ``docs/filter.md``): in
    hover the linearised blade problem is time-invariant in the hub-rotating frame (the
    model is equivariant under shaft rotations ``G``; a layout with fixed-frame x/y
    sensors makes it periodic over one revolution, ``periodic`` with ``n_tab`` steps a
    revolution). Every ``stride``-th full step of a stationary stretch (same ``h``, hub
    speed, gravity) stores its gain ``K^T``, the Cholesky factor of ``S`` and ``P+``,
    turned back to zero azimuth, in ``Ktab`` (n_tab, m, n_a), ``Ltab`` (n_tab, m, m),
    ``Ptab`` (n_tab, n_a, n_a) at phase ``(count // stride) mod n_tab``, and compares
    them with the entry ``n_tab stride`` steps before (:func:`_steady_error`). Once
    ``n_agree`` successive comparisons agree within ``steady_tol``, the steps use the
    table: the model step without exact Jacobians, the measurement without
    ``H``, ``dx = G K~ nu`` and the table's covariance, turned to the step's azimuth. Every
    ``n_check`` steps, at phase 0, a full step from the table's covariance checks that the
    operating point has not moved; a step with another ``h``, speed or gravity (a ramp, a
    speed change), a failed check or a stop goes back to the full filter. ``sst`` is the
    state of this machinery (``SST_*`` indices); ``gain_err`` (n_t,) records each
    compared step's :func:`_steady_error` with the resolution ``floor`` (n_a,) (NaN where
    none was made). ``symmetric``: the
    full steps update with :func:`symmetric_update_sparse` instead of
    :func:`joseph_update_sparse` (``filter.update_form: symmetric`` or ``gain: steady``).

    Smoother hook (:mod:`rotorid.estimation.smoother`, ``Replay``; ``rec_k0 = -1`` and
    size-1 arrays when nothing is recorded): with ``rec_k0 >= 0`` step ``k``
    also writes row ``j = k - rec_k0`` of ``rec_Pf`` (posterior covariance at ``k``),
    ``rec_z`` (prior state at ``k + 1``), ``rec_Pm`` (prior covariance at ``k + 1``) and
    ``rec_F``, ``rec_G`` (the step Jacobians, :func:`full_step_jacobians`).

    Input model (``filter.input_model``, :mod:`rotorid.estimation.input_model`):
    ``n_harm = -1`` the random walk, the state's inputs are the forces; ``n_harm = H >= 0``
    the harmonic model, the state's inputs (and ``Pp``, ``Pin`` and the input part of
    ``Pdiag``) are the coefficients ``c`` (n_p (2H + 1)): the step uses
    ``p = T(psi) c`` at the step's end, ``G_c = G T``, and the measurement ``D_c = D T``
    (no steady gain, ``n_tab = 0``).

    Forward flight (``docs/filter.md``): ``g_x`` (n_t,) is gravity along the hub's ``-x``
    at ``t_k`` (a tilted shaft; ``g_eff`` its ``-z`` part; zeros in hover); with
    ``use_ctrl`` the known pitch controls ``ctrl`` (n_t, 3) ``(theta_0, theta_1c,
    theta_1s)`` (rad) at ``t_k`` are written into ``chain_par`` (this blade's own copy)
    before step ``k``'s model step and measurement, so the blade pitch follows the
    collective and cyclic at its azimuth. There the Newton predictor also carries the
    last two steps' prediction errors over (:func:`blade_step`'s ``pred_err``);
    ``carry_error`` 1 forces this on, 0 off, -1 (default) in forward flight only (known
    controls given or a tilted shaft).
    """
    n_x = X.shape[2]
    n_a = P.shape[0]
    n_c = n_a - n_x  # the state's inputs: forces, or their harmonic coefficients
    harm = n_harm >= 0
    n_p = input_bodies.shape[0] if harm else n_c  # physical forces
    tb_h = np.empty(2 * n_harm + 1 if harm else 1)  # the basis t(psi) of T(psi)
    pf = np.empty(n_p)  # the forces the step and the measurement use
    Gc = np.empty((n_x // 2, n_c)) if harm else np.empty((1, 1))
    N = mass.shape[0]
    n_s = ys.shape[1]
    n_d = kinds.shape[0] - n_s  # the table's rows beyond the channels: dummies
    m = n_s + n_d
    x = X[k0, blade].copy()
    p = Pp[k0, blade].copy()
    m_half = n_x // 2
    z = np.empty(n_x)
    Phi = np.empty((m_half, n_x))
    Gb = np.empty((m_half, n_p))
    Gg = np.empty(m_half)
    P_body = np.zeros(N)
    # the predictor's history: previous posterior, inputs and converged state
    have_pred = False
    # Phi, Gb, Gg hold a linearisation made in this call (a table step without a fresh
    # Jacobian writes none: a chunk that starts on the table must not read them
    # uninitialised, which made gain: steady depend on the heap's contents)
    lin_ok = False
    x_prev = np.empty(n_x)
    p_prev = np.empty(n_p)
    z_prev = np.empty(n_x)
    dx = np.empty(n_x)
    dpv = np.empty(n_p)
    # forward flight (the cyclic pitch, a tilted shaft): the predictor also carries the
    # last steps' errors over (blade_step's pred_err; Newton iterations per step 1.32 ->
    # 1.03 on configs/forward.yaml, table3); in hover the step is equivariant, the error
    # is the Kalman correction's second-order term, not smooth, and carrying it over
    # costs iterations (measured): the linearised prediction is left as it is
    carry = use_ctrl
    for k in range(k0, k1 + 1):
        if g_x[k] != 0.0:
            carry = True
    if carry_error >= 0:  # forced on (1) or off (0), for the tests
        carry = carry_error == 1
    pred_err = np.zeros(n_x)  # in: the carried correction; out: this step's error
    e_last = np.zeros(n_x)
    e_old = np.zeros(n_x)  # the error of the step before
    e_rot = np.empty(n_x)
    # H in the sparse form of joseph_update_sparse; the dummy rows are pseudo-sensors
    # of the table (multibody.sensors.dummy_table) measured as 0
    K = n_a
    hi = np.zeros((m, K), np.int64)
    hv = np.zeros((m, K))
    cnt = np.zeros(m, np.int64)
    nu = np.empty(m)
    r_diag = np.empty(m)
    for i in range(n_s):
        r_diag[i] = Rd[i]
    for i in range(n_d):
        r_diag[n_s + i] = dummy_std**2
    Hd = np.zeros((m, n_x + n_p))
    Hc = np.zeros((m, n_a)) if harm else Hd  # [C, D T] of the harmonic model
    y_pred = np.empty(m)
    keep = False
    for i in range(n_s):
        if kinds[i] == 2:
            keep = True
    nk = n_x if keep else 1
    J_keep = np.zeros((nk, nk))
    Jp_keep = np.zeros((nk, N))
    zdot_keep = np.zeros(nk)
    r_acc = np.zeros(nk)
    offset = 2.0 * np.pi * blade / n_blades
    L = np.zeros((m, m))
    Kt = np.zeros((m, n_a))
    Kt_r = np.zeros((m, n_a))
    Pt = np.zeros((n_a, n_a))
    wv = np.empty(m)
    dxr = np.empty(n_x)
    dxg = np.empty(n_x)
    dxa = np.empty(n_a)
    dxa_u = np.zeros(n_a)
    Pn = P
    Pu = P
    # no dense F_b where the prediction is by band solves and nothing records F
    lazy = m_half > _BANDED_PREDICTION_MIN and rec_k0 < 0
    for k in range(k0, k1):
        status[1] = k
        blocks_save[:, :, :] = blocks
        ref_save[:] = ref
        for i in range(n_s):
            if not np.isfinite(ys[k + 1, i]):
                status[0] = STOP_FALLBACK
                return
        t_new = tt[k + 1]
        h = t_new - tt[k]
        c_hist = -a1 / h
        omega = om[k + 1]
        psi_new = psi_hub[k + 1] + offset
        psi_prev = psi_hub[k] + offset
        # -- steady-state gain: which kind of step (docstring)
        frozen = sst[SST_FROZEN] != 0.0
        stationary = _stationary(sst, h, omega, g_eff[k + 1], n_tab, periodic)
        if n_tab > 0 and not stationary:
            if frozen:
                materialize(Ptab, sst, nh, N, n_x, P)
                frozen = False
            # the operating point moved (or first step): a new table from this step
            sst[SST_FROZEN] = 0.0
            sst[SST_CONV] = 0.0
            sst[SST_COUNT] = 0.0
            sst[SST_H] = h
            sst[SST_OMEGA] = omega
            sst[SST_G] = g_eff[k + 1]
        count = int(sst[SST_COUNT])
        phase = (count // stride) % n_tab if n_tab > 0 else 0
        # a step that writes its table entry (not the first step of a stretch: a ramp
        # would pay for a table at every step)
        entry = stationary and count % stride == 0
        riccati = sst[SST_RICCATI] != 0.0
        check = frozen and entry and (riccati or phase == 0) and (
            sst[SST_SINCE_CHECK] >= n_check)
        if riccati and not check:
            entry = False  # the table is the Riccati solution: only checks compare
        fast = frozen and not check
        if check:
            # a full step from the table's covariance of the previous phase
            materialize(Ptab, sst, nh, N, n_x, P)
        # -- prediction: one model step with p held (akf.predict)
        if harm:
            harmonic_basis(psi_new, n_harm, tb_h)
            expand_inputs(p, tb_h, pf)  # p = T(psi_{k+1}) c
        else:
            pf[:] = p
        for j in range(n_p):
            P_body[input_bodies[j]] = pf[j]
        if have_pred:
            rotate_blade_vector(x, nh, N, -omega * h, dx)
            for i in range(n_x):
                dx[i] -= x_prev[i]
            for j in range(n_p):
                dpv[j] = pf[j] - p_prev[j]
        if use_ctrl:
            set_pitch_controls(chain_par, ctrl[k + 1])
        n_jac = ref[3]
        # (a separate statement: a short-circuit inside the long call makes numba's
        # bytecode analysis take minutes)
        use_pred = have_pred and lin_ok
        # c = -a1 / h of the step that factorised blocks (the predictor's, lazy_rows)
        c_prev = c_hist
        if k > 0:
            c_prev = -a1 / (tt[k] - tt[k - 1])
        if carry:
            # the predictor's error extrapolated from the last two steps' (second order,
            # the older turned with the hub): e_k + (e_k - G(omega h) e_{k-1})
            e_last[:] = pred_err
            if have_pred:
                rotate_blade_vector(e_old, nh, N, omega * h, e_rot)
                for i in range(n_x):
                    pred_err[i] = 2.0 * pred_err[i] - e_rot[i]
            ok = blade_step(x, P_body, t_new, h, psi_new, g_eff[k + 1], omega, w,
                            a0, a1, nh, mass, inertia, c_in, c_out, kst, beta, chain_par,
                            hinge_damp, c_ac, input_bodies, E, tol, max_iter, blocks, ref,
                            z, Phi, Gb, Gg, use_pred, dx, dpv, g_eff[k + 1] - g_eff[k],
                            z_prev, keep, J_keep, Jp_keep, zdot_keep, psi_prev, fast,
                            g_x[k + 1], pred_err, lazy_rows=lazy, c_prev=c_prev)
            e_old[:] = e_last
        else:
            ok = blade_step(x, P_body, t_new, h, psi_new, g_eff[k + 1], omega, w,
                            a0, a1, nh, mass, inertia, c_in, c_out, kst, beta, chain_par,
                            hinge_damp, c_ac, input_bodies, E, tol, max_iter, blocks, ref,
                            z, Phi, Gb, Gg, use_pred, dx, dpv, g_eff[k + 1] - g_eff[k],
                            z_prev, keep, J_keep, Jp_keep, zdot_keep, psi_prev, fast,
                            g_x[k + 1], lazy_rows=lazy, c_prev=c_prev)
        if not ok or not np.isfinite(np.dot(z, z)):
            blocks[:, :, :] = blocks_save
            ref[:] = ref_save
            status[0] = STOP_FAILED
            return
        x_prev[:] = x
        p_prev[:] = pf
        z_prev[:] = z
        have_pred = True
        if not fast or ref[3] != n_jac:  # blade_step wrote Phi, Gb, Gg (its docstring)
            lin_ok = True
        if harm:
            expand_columns(Gb, tb_h, Gc)  # G_c = G T(psi_{k+1})
        Gs = Gc if harm else Gb
        if not fast:
            if m_half > _BANDED_PREDICTION_MIN:  # band solves with blocks[3] (factor_newton)
                Pn, total, dmin, dmax = propagate_banded(P, Phi, Gs, blocks, c_hist, w, h,
                                                         nh, N, Qd, E, blocks[3])
            else:
                Pn, total, dmin, dmax = propagate_structured(P, Phi, Gs, blocks, c_hist, w,
                                                             h, nh, N, Qd)
            if rec_k0 >= 0:  # the smoother runs with the full gain: every step is full
                j_rec = k - rec_k0
                rec_Pf[j_rec] = P
                rec_z[j_rec] = z
                rec_Pm[j_rec] = Pn
                full_step_jacobians(blocks, Phi, Gs, c_hist, w, h, nh, N, rec_F[j_rec],
                                    rec_G[j_rec])
            if not (np.isfinite(np.dot(z, z) + np.dot(p, p)) and np.isfinite(total)) or (
                dmin < -_DIAG_RTOL * dmax
            ):
                blocks[:, :, :] = blocks_save
                ref[:] = ref_save
                status[0] = STOP_FAILED
                return
        # -- measurement at t_{k+1} (BladeFilterModel.measure) and update (akf.update)
        psi_m = psi_new  # the record's azimuth of this blade at t_{k+1}
        if keep:
            # the converged step's residual vanishes: the forces other than gravity are
            # E (zdot + g e_z) on the body rows (multibody.sensors.measure_with_dynamics)
            nq = nh + 7 * N
            for b in range(N):
                ov = nq + nh + 6 * b
                for a in range(3):
                    r_acc[ov + a] = -mass[b] * zdot_keep[ov + a]
                    r_acc[ov + 3 + a] = -inertia[b, a] * zdot_keep[ov + 3 + a]
                r_acc[ov + 2] -= mass[b] * g_eff[k + 1]
                if g_x[k + 1] != 0.0:
                    r_acc[ov] -= mass[b] * g_x[k + 1]
        measure_with_dynamics(z, psi_m, nh, mass, inertia, c_in, c_out, kst, chain_par,
                              input_bodies, kinds, sints, sfloats, r_acc, J_keep, Jp_keep,
                              y_pred, Hd, not fast)
        if harm:
            # [C, D] -> [C, D T(psi_{k+1})] (the measurement is at the step's end)
            Hc[:, :n_x] = Hd[:, :n_x]
            expand_columns(Hd[:, n_x:], tb_h, Hc[:, n_x:])
        for i in range(m):
            nu[i] = (ys[k + 1, i] if i < n_s else 0.0) - y_pred[i]
        if fast:
            # dx = G(psi) K~ nu, NIS from the table's factor of S (invariant under G)
            Kf = Ktab[phase]
            for i in range(n_a):
                acc = 0.0
                for r in range(m):
                    acc += Kf[r, i] * nu[r]
                dxa[i] = acc
            for i in range(n_x):
                dxr[i] = dxa[i]
            rotate_blade_vector(dxr, nh, N, psi_new, dxg)
            x_new = z + dxg
            Lf = Ltab[phase]
            for i in range(m):
                acc = nu[i]
                for c in range(i):
                    acc -= Lf[i, c] * wv[c]
                wv[i] = acc / Lf[i, i]
            nis_b = 0.0
            for i in range(n_s):
                nis_b += wv[i] * wv[i]
            if n_s == 0:
                nis_b = np.nan
            p_new = p + dxa[n_x:]
            total = 0.0
            dmin = 0.0
            dmax = 0.0
        else:
            for i in range(m):
                cc = 0
                if kinds[i] == 0:
                    # the three components of the measured vector, zeros included (the
                    # kinematic rows of the original kernel, same sums)
                    for a in range(3):
                        hi[i, a] = sints[i, 0] + a
                        hv[i, a] = Hc[i, sints[i, 0] + a]
                    cc = 3
                else:
                    for c in range(n_a):
                        v_ = Hc[i, c]
                        if v_ != 0.0:
                            hi[i, cc] = c
                            hv[i, cc] = v_
                            cc += 1
                cnt[i] = cc
            if symmetric:
                # the gain and the factor of S only for the steady table's entries
                Pu, dxa_u, nis_b, ok2, total, dmin, dmax = symmetric_update_sparse(
                    Pn, hi, hv, cnt, nu, r_diag, n_s, L, Kt, entry)
            else:
                Pu, dxa_u, nis_b, ok2, total, dmin, dmax = joseph_update_sparse(
                    Pn, hi, hv, cnt, nu, r_diag, n_s, L, Kt)
            if not ok2:
                blocks[:, :, :] = blocks_save
                ref[:] = ref_save
                status[0] = STOP_FAILED
                return
            x_new = z + dxa_u[:n_x]
            p_new = p + dxa_u[n_x:]
        if not (np.isfinite(np.dot(x_new, x_new) + np.dot(p_new, p_new)) and np.isfinite(total)) or (
            dmin < -_DIAG_RTOL * dmax
        ):
            blocks[:, :, :] = blocks_save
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
        X[k + 1, blade] = x
        Pp[k + 1, blade] = p
        if fast:
            _record_turned(Ptab[phase], psi_new, Pdiag, Pin, Vc, k + 1, blade, nh, N, n_x,
                           vidx)
            sst[SST_FAST] += 1.0
            sst[SST_SINCE_CHECK] += 1.0
        else:
            P[:, :] = Pu
            _record_posterior(Pu, psi_new, Pdiag, Pin, Vc, k + 1, blade, n_x, vidx)
            if entry:
                # this step's gain and covariance at zero azimuth, against a period before
                rotate_covariance(Pu, -psi_new, nh, N, n_x, Pt)
                _rotate_state_rows(Kt, -psi_new, nh, N, n_x, Kt_r)
                err = np.inf
                if count >= n_tab * stride or riccati:
                    err = _steady_error(Kt_r, L, Pt, Ktab[phase], Ptab[phase], floor)
                    gain_err[k + 1] = err
                Ktab[phase] = Kt_r
                Ltab[phase] = L
                Ptab[phase] = Pt
                if check:
                    sst[SST_CHECKS] += 1.0
                    sst[SST_SINCE_CHECK] = 0.0
                    if not err <= steady_tol:
                        # the operating point moved: full steps until a period agrees
                        sst[SST_FAILED] += 1.0
                        sst[SST_FROZEN] = 0.0
                        sst[SST_CONV] = 0.0
                elif err <= steady_tol:
                    sst[SST_CONV] += 1.0
                    if sst[SST_CONV] >= n_agree:
                        sst[SST_FROZEN] = 1.0
                        sst[SST_SINCE_CHECK] = 0.0
                else:
                    sst[SST_CONV] = 0.0
        if n_tab > 0:
            sst[SST_COUNT] += 1.0
            sst[SST_PHASE] = phase
            sst[SST_PSI] = psi_new
        ypred[k + 1] = y_pred[:n_s]
        innov[k + 1] = nu[:n_s]
        nis[k + 1] = nis_b
    status[0] = STOP_NONE
    status[1] = k1
