"""Steady-state and periodic Kalman gains, solved once (issue 20).

The filter's covariance obeys the Riccati recursion of its linearised model (seed eq. 3
and the Kalman update of Section 3.1). Where that model does not change -- hover after
the ramps, on the blade's hub-rotating axes -- the recursion has a fixed point, the
solution of the discrete algebraic Riccati equation (DARE); where it repeats over a
revolution (a fixed-frame x/y sensor in hover, forward flight) it has a periodic
solution. This module solves both *once*, instead of waiting for the filtered
covariance to converge (which on the paper case takes longer than the record: the
weakly observable rigid lag mode converges over many seconds), and turns the result
into the gain tables the compiled loop uses (``_rotor_kernels.filter_steps``,
``docs/filter.md``, "Steady-state gain").

Method
------
One prediction and update of the *prior* covariance ``P`` is the map

.. math::
    \\Phi(P) = F (P^{-1} + H^T R^{-1} H)^{-1} F^T + Q
             = F P (I + G P)^{-1} F^T + Q, \\qquad G = H^T R^{-1} H,

a triple ``(A, G, W) = (F, H^T R^{-1} H, Q)``. The composition of two such maps is again
one (``compose``: ``A = A_2 (I + W_1 G_2)^{-1} A_1``,
``G = G_1 + A_1^T G_2 (I + W_1 G_2)^{-1} A_1``, ``W = W_2 + A_2 W_1 (I + G_2 W_1)^{-1}
A_2^T``), without inverting ``F`` (singular here: the DAE's multipliers carry no memory)
and with only ``I + (PSD)(PSD)`` to factorise. ``Phi^n(0) = W_n``, so doubling
(``W_{2n}`` from ``(A_n, G_n, W_n)`` composed with itself) reaches the fixed point
quadratically: the structured doubling algorithm (Chu, Fan, Lin 2005; Anderson and
Moore, *Optimal Filtering*, Sec. 4.4 for the recursion). A periodic problem is the same
with the maps of one period composed first (a balanced tree of ``compose``), which gives
the periodic solution at phase 0, then one pass of the recursion for the other phases.
:func:`scipy.linalg.solve_discrete_are` is the independent check in the tests.

States of very different sizes (positions to 1e-6 m, inputs to 1e2 N) are scaled by a
diagonal ``D`` (``x = D x~``) before solving.

Blade linearisation
-------------------
:func:`blade_linearisation` takes the filter's own step Jacobians ``F_a``, ``H_a``
(:class:`rotorid.estimation.rotor_filter.BladeFilterModel`, dummies included) at a
settled posterior and turns them onto the hub-rotating axes, where hover is
time-invariant: with ``G_a(psi)`` the shaft rotation of the blade state
(:func:`rotorid.multibody.stepper.rotate_blade_vector`),
``F~ = G_a(-psi_{k+1}) F_a G_a(psi_k)`` and ``H~(psi) = H_a(G(psi) z~) G_a(psi)``; ``Q``
is invariant under ``G`` (equal noise on each turned pair). It never reads the
reference's truth: only the filter's state, its model and the layout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg

#: Doubling steps at most (each doubles the horizon: 2^60 steps).
MAX_DOUBLING = 60


@dataclass(frozen=True)
class RiccatiMap:
    """``P -> A P (I + G P)^{-1} A^T + W`` (one or many prediction-update steps).

    Attributes
    ----------
    A : ndarray, shape (n, n)
    G : ndarray, shape (n, n)
        Symmetric PSD (the information a measurement adds, ``H^T R^{-1} H``).
    W : ndarray, shape (n, n)
        Symmetric PSD (the process noise gathered over the steps); ``Phi(0) = W``.
    """

    A: np.ndarray
    G: np.ndarray
    W: np.ndarray

    @classmethod
    def step(cls, F: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray) -> RiccatiMap:
        """The map of one step: update with ``(H, R)``, then predict with ``(F, Q)``.

        ``F`` (n, n), ``H`` (m, n), ``Q`` (n, n) or (n,) its diagonal, ``R`` (m, m) or
        (m,) its diagonal.
        """
        H = np.asarray(H, dtype=float)
        R = np.asarray(R, dtype=float)
        RiH = H / R[:, None] if R.ndim == 1 else linalg.solve(R, H, assume_a="pos")
        Q = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q, dtype=float)
        return cls(np.asarray(F, dtype=float), _sym(H.T @ RiH), _sym(Q))

    def __call__(self, P: np.ndarray) -> np.ndarray:
        n = P.shape[0]
        return _sym(self.A @ P @ linalg.solve(np.eye(n) + self.G @ P, self.A.T) + self.W)


def compose(first: RiccatiMap, second: RiccatiMap) -> RiccatiMap:
    """The map ``second(first(P))`` as one triple (module docstring)."""
    n = first.A.shape[0]
    M = np.eye(n) + first.W @ second.G  # nonsingular: I + (PSD)(PSD)
    lu = linalg.lu_factor(M, check_finite=False)
    MiA1 = linalg.lu_solve(lu, first.A, check_finite=False)
    A = second.A @ MiA1
    G = first.G + first.A.T @ (second.G @ MiA1)
    W = second.W + second.A @ (first.W @ linalg.lu_solve(lu, second.A.T, trans=1,
                                                         check_finite=False))
    return RiccatiMap(A, _sym(G), _sym(W))


def doubling(mp: RiccatiMap, max_doublings: int = MAX_DOUBLING, rtol: float = 1e-12
             ) -> tuple[np.ndarray, bool, int]:
    """``Phi^(2^j)(0)`` of ``mp`` by doubling until it stops changing (module docstring).

    The one doubling solver of the package (also :mod:`rotorid.estimation.sensor_design`).

    Returns
    -------
    W : ndarray, shape (n, n)
        The prior covariance after ``2^j`` steps from ``P = 0`` (the last finite one).
    converged : bool
        ``max |W_j - W_{j-1}| <= rtol max diag W_j`` was reached.
    j : int
        Doublings made.
    """
    W_prev = mp.W
    for j in range(1, int(max_doublings) + 1):
        with np.errstate(over="ignore", invalid="ignore"):  # a growing mode: caught below
            mp = compose(mp, mp)
        if not np.all(np.isfinite(mp.W)):
            return W_prev, False, j
        scale = max(float(np.abs(np.diagonal(mp.W)).max()), np.finfo(float).tiny)
        if np.abs(mp.W - W_prev).max() <= rtol * scale:
            return mp.W, True, j
        W_prev = mp.W
    return W_prev, False, int(max_doublings)


def fixed_point(mp: RiccatiMap, rtol: float = 1e-12) -> np.ndarray:
    """The stabilising fixed point of ``mp`` (prior covariance) by doubling from 0.

    Raises
    ------
    ValueError
        If the doubling has not converged after ``MAX_DOUBLING`` steps (an undetectable
        mode on the unit circle: no steady state).
    """
    W, converged, _ = doubling(mp, MAX_DOUBLING, rtol)
    if not converged:
        raise ValueError("the Riccati doubling did not converge: a mode is neither "
                         "observable nor stable (no steady-state covariance)")
    return W


def _sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + M.T)


@dataclass(frozen=True)
class SteadyGain:
    """The steady (or one phase of a periodic) Kalman filter.

    Attributes
    ----------
    P_prior, P_post : ndarray, shape (n, n)
        Predicted and corrected covariance.
    K : ndarray, shape (n, m)
        Gain, ``P_prior H^T S^{-1}``.
    S : ndarray, shape (m, m)
        Innovation covariance ``H P_prior H^T + R``.
    L : ndarray, shape (m, m)
        Lower Cholesky factor of ``S``.
    """

    P_prior: np.ndarray
    P_post: np.ndarray
    K: np.ndarray
    S: np.ndarray
    L: np.ndarray


def update_gain(P_prior: np.ndarray, H: np.ndarray, R: np.ndarray) -> SteadyGain:
    """The Kalman update of a prior ``P_prior`` (n, n) with ``H`` (m, n) and ``R`` (m,)
    or (m, m): ``S``, ``K``, and ``P+ = P - K S K^T`` (the optimal gain's form)."""
    R = np.diag(R) if np.ndim(R) == 1 else np.asarray(R, dtype=float)
    S = _sym(H @ P_prior @ H.T + R)
    L = linalg.cholesky(S, lower=True)
    PHt = P_prior @ H.T
    K = linalg.cho_solve((L, True), PHt.T).T
    U = linalg.solve_triangular(L, PHt.T, lower=True)  # L^{-1} H P
    return SteadyGain(P_prior, _sym(P_prior - U.T @ U), K, S, L)


def steady_gain(F: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray,
                scale: np.ndarray | None = None) -> SteadyGain:
    """Steady-state Kalman filter of the time-invariant ``x+ = F x + w``, ``y = H x + v``.

    Parameters
    ----------
    F : ndarray, shape (n, n)
    H : ndarray, shape (m, n)
    Q : ndarray, shape (n,) or (n, n)
        Process-noise covariance per step.
    R : ndarray, shape (m,) or (m, m)
    scale : ndarray, shape (n,), optional
        State scale ``D`` (the unit of each state; default ``sqrt(diag Q)`` where
        positive).

    Returns
    -------
    SteadyGain
        The DARE's prior ``X = F (X - X H^T S^{-1} H X) F^T + Q`` and its update.
    """
    return periodic_gains(F, H[None], Q, np.asarray(R)[None], scale)[0]


def periodic_gains(F: np.ndarray, Hs: np.ndarray, Q: np.ndarray, Rs: np.ndarray,
                   scale: np.ndarray | None = None) -> list[SteadyGain]:
    """Periodic Kalman filter of ``x+ = F x + w`` and ``y_j = H_j x + v_j`` (period ``T``).

    Phase ``j`` is measured with ``Hs[j]``, ``Rs[j]``, then predicted with ``F``, ``Q``
    (the same at every phase: the blade on its hub-rotating axes).

    Parameters
    ----------
    F : ndarray, shape (n, n)
    Hs : ndarray, shape (T, m, n)
    Q : ndarray, shape (n,) or (n, n)
    Rs : ndarray, shape (T, m) or (T, m, m)
    scale : ndarray, shape (n,), optional
        As :func:`steady_gain`.

    Returns
    -------
    list of SteadyGain, length T
        The periodic solution's prior at phase ``j`` and its update with ``Hs[j]``.
    """
    Q = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q, dtype=float)
    if scale is None:
        d = np.sqrt(np.clip(np.diagonal(Q), 0.0, None))
        scale = np.where(d > 0.0, d, 1.0)
    D = np.asarray(scale, dtype=float)
    Fs = F * D[None, :] / D[:, None]  # D^-1 F D
    Qs = Q / np.outer(D, D)
    maps = [RiccatiMap.step(Fs, Hs[j] * D[None, :], Qs, Rs[j]) for j in range(Hs.shape[0])]
    # one period: a balanced tree of compositions (phase 0 measured first)
    while len(maps) > 1:
        pairs = [compose(maps[i], maps[i + 1]) for i in range(0, len(maps) - 1, 2)]
        maps = pairs + ([maps[-1]] if len(maps) % 2 else [])
    X = fixed_point(maps[0])  # scaled prior at phase 0
    out = []
    for j in range(Hs.shape[0]):
        g = update_gain(X, Hs[j] * D[None, :], Rs[j])
        out.append(SteadyGain(
            g.P_prior * np.outer(D, D), g.P_post * np.outer(D, D), g.K * D[:, None], g.S,
            g.L))
        # the next phase's prior: predict the posterior
        X = _sym(Fs @ g.P_post @ Fs.T + Qs)
    return out


def kalman_covariances(F: np.ndarray, Hs: np.ndarray, Q: np.ndarray, Rs: np.ndarray,
                       P0: np.ndarray, n_steps: int) -> np.ndarray:
    """Prior covariances of the plain (Joseph-form) Kalman recursion from ``P0``.

    The textbook recursion, step by step (the oracle the doubling is tested against):
    step ``k`` updates with ``Hs[k % T]``, ``Rs[k % T]`` and predicts with ``F``, ``Q``.
    Returns ``P`` (n_steps + 1, n, n), ``P[k]`` the prior before update ``k``.
    """
    Q = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q, dtype=float)
    n = F.shape[0]
    out = np.empty((n_steps + 1, n, n))
    P = np.asarray(P0, dtype=float)
    out[0] = P
    T = Hs.shape[0]
    for k in range(n_steps):
        H = Hs[k % T]
        R = Rs[k % T]
        R = np.diag(R) if np.ndim(R) == 1 else R
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        IKH = np.eye(n) - K @ H
        P = IKH @ P @ IKH.T + K @ R @ K.T  # Joseph form: PSD under round-off
        P = F @ P @ F.T + Q
        out[k + 1] = P
    return out


# -- the blade filter's linearisation on the hub-rotating axes --------------------------

def blade_rotation(model, delta: float) -> np.ndarray:
    """``G_a(delta)`` (n_a, n_a): the shaft rotation of the blade state, the identity on
    the inputs (``model``: a ``BladeFilterModel``)."""
    um = model.um
    nh, N = um.n_hinges, um.n_bodies
    n_a = model.n_x + model.n_p
    nq = nh + 7 * N
    o = nh + 7 * np.arange(N)
    v = nq + nh + 6 * np.arange(N)
    c, s = np.cos(delta), np.sin(delta)
    qc, qs = np.cos(0.5 * delta), np.sin(0.5 * delta)
    Gm = np.eye(n_a)
    # the pairs turned by rotate_blade_vector: positions and velocities by delta, the
    # Euler parameters by (qc, 0, 0, qs) (x) p
    for a, b in ((o, o + 1), (v, v + 1)):
        Gm[a, a], Gm[a, b], Gm[b, a], Gm[b, b] = c, -s, s, c
    for a, b in ((o + 3, o + 6), (o + 4, o + 5)):
        Gm[a, a], Gm[a, b], Gm[b, a], Gm[b, b] = qc, -qs, qs, qc
    return Gm


@dataclass(frozen=True)
class BladeLinearisation:
    """One blade's filter model linearised at a settled state, on hub-rotating axes.

    Attributes
    ----------
    F : ndarray, shape (n_a, n_a)
        ``G_a(-psi_{k+1}) [[F, G], [0, I]] G_a(psi_k)``.
    Hs : ndarray, shape (T, m, n_a)
        ``H_a`` at phase ``j`` (blade azimuth ``psi0 + j Omega h``) times ``G_a(psi_j)``,
        channels then dummy rows (the compiled loop's order).
    R : ndarray, shape (m,)
        Channel variances, then ``dummy_std^2``.
    z_rot : ndarray, shape (n_x,)
        The stepped state turned to zero azimuth.
    psi0 : float, rad
        Blade azimuth of phase 0.
    """

    F: np.ndarray
    Hs: np.ndarray
    R: np.ndarray
    z_rot: np.ndarray
    psi0: float


def blade_linearisation(model, x: np.ndarray, p: np.ndarray, k: int, r_diag: np.ndarray,
                        dummy_std: float, phases: np.ndarray) -> BladeLinearisation:
    """Linearise blade filter ``model`` at posterior ``(x, p)`` of step ``k``.

    Parameters
    ----------
    model : rotorid.estimation.rotor_filter.BladeFilterModel
        Its Newton state (``_blocks``, ``_ref``) is left as it was.
    x : ndarray, shape (n_x,)
    p : ndarray, shape (n_p,), N
    k : int
        Step index of ``(x, p)``; the step ``k -> k + 1`` is linearised.
    r_diag : ndarray, shape (n_s,)
        The blade's channel variances (their units squared).
    dummy_std : float, m
    phases : ndarray, shape (T,), rad
        Blade azimuths at which ``H`` is wanted (the first is phase 0).
    """
    from rotorid.multibody.sensors import blade_measure

    blocks, ref = model._blocks.copy(), model._ref.copy()
    try:
        st = model.step(np.asarray(x, dtype=float), np.asarray(p, dtype=float), k)
    finally:
        model._blocks[...], model._ref[...] = blocks, ref
    n_x, n_p = model.n_x, model.n_p
    n_a = n_x + n_p
    F_a = np.eye(n_a)
    F_a[:n_x, :n_x] = st.F
    F_a[:n_x, n_x:] = st.G
    _, psi_k, _ = model._time(k)
    _, psi_1, om_1 = model._time(k + 1)
    F_r = blade_rotation(model, -psi_1) @ F_a @ blade_rotation(model, psi_k)
    z_rot = (blade_rotation(model, -psi_1)[:n_x, :n_x] @ np.asarray(st.x_next))
    P_body = np.zeros(model.um.n_bodies)
    P_body[model._input_bodies] = p
    n_s, n_d = model.table.kinds.shape[0], model.dummy.kinds.shape[0]
    Hs = np.zeros((len(phases), n_s + n_d, n_a))
    for j, psi in enumerate(phases):
        Gp = blade_rotation(model, float(psi))
        zj = np.ascontiguousarray(Gp[:n_x, :n_x] @ z_rot)
        for consts, rows in ((model._meas_consts, slice(0, n_s)),
                             (model._dummy_consts, slice(n_s, n_s + n_d))):
            m_ = rows.stop - rows.start
            if m_ == 0:
                continue
            y = np.empty(m_)
            H = np.zeros((m_, n_a))
            blade_measure(zj, P_body, float(psi), om_1, *consts, y, H, True)
            Hs[j, rows] = H @ Gp
    R = np.concatenate((np.asarray(r_diag, dtype=float), np.full(n_d, dummy_std**2)))
    return BladeLinearisation(F_r, Hs, R, z_rot, float(phases[0]))


def blade_gains(lin: BladeLinearisation, q_diag: np.ndarray,
                scale: np.ndarray | None = None) -> list[SteadyGain]:
    """The steady (``T = 1``) or periodic gains of a :class:`BladeLinearisation`, on
    hub-rotating axes (``q_diag`` (n_a,): the filter's ``Q`` diagonal)."""
    Rs = np.broadcast_to(lin.R, (lin.Hs.shape[0], lin.R.shape[0]))
    return periodic_gains(lin.F, lin.Hs, q_diag, Rs, scale)
