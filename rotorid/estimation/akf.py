"""Augmented Kalman filter (AKF) for unknown-input estimation, seed Section 2.

The augmented state is ``x_a = [x, p]`` (seed eq. 2 and 10): the physical states of the
model and the unknown inputs, the latter following the zeroth-order random walk
``p_{k+1} = p_k + w_p`` (seed eq. 3 and 11). The filter is written as two pure step
functions, :func:`predict` and :func:`update`, driven by one loop
(:func:`run_filter`). When the model splits into dynamically independent blocks with
block-diagonal ``P0``, ``Q`` and ``R`` (one block per rotor blade) the filter splits
exactly into one filter per block: :func:`run_block_filters`.

Symbols (FilterPy convention)
-----------------------------
``F_a = [[F, G], [0, I]]`` augmented step Jacobian, ``H = [H_x, H_p]`` augmented
measurement Jacobian, ``P`` covariance of ``x_a``, ``Q`` process-noise covariance
(per step), ``R`` measurement-noise covariance, ``S`` innovation covariance, ``K``
gain, ``nu`` innovation.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rotorid.estimation import _kernels
from rotorid.estimation.errors import FilterDiverged
from rotorid.estimation.model import DiscreteModel, MeasureResult

# A covariance diagonal more negative than this fraction of the largest diagonal entry
# cannot come from round-off of the Joseph update: treated as divergence.
_DIAG_RTOL = 1e-10
_EMPTY1 = np.zeros(0)
_EMPTY2 = np.zeros((0, 0))


@dataclass(frozen=True)
class FilterState:
    """Estimate and covariance at one time step.

    Attributes
    ----------
    x : ndarray, shape (n_x,)
        Physical states (model units).
    p : ndarray, shape (n_p,)
        Unknown inputs (N).
    P : ndarray, shape (n_x + n_p, n_x + n_p)
        Covariance of the augmented state ``[x, p]``.
    """

    x: np.ndarray
    p: np.ndarray
    P: np.ndarray


@dataclass(frozen=True)
class Diagnostics:
    """Per-update diagnostics.

    Attributes
    ----------
    innovation : ndarray, shape (n_y,)
        ``nu = y - h(x^-, p^-)``; NaN on skipped (NaN) channels.
    y_pred : ndarray, shape (n_y,)
        Predicted measurement ``h(x^-, p^-)`` on every channel.
    S : ndarray, shape (n_y, n_y)
        Innovation covariance ``H P^- H^T + R`` on the used channels; NaN rows and
        columns on skipped channels. Dummy measurements are not included.
    nis : float
        Normalised innovation squared ``nu^T S^{-1} nu`` over the used real channels
        (chi-square with ``n_used`` degrees of freedom on a consistent filter); NaN
        when no channel was used.
    n_used : int
        Number of real channels used.
    used : ndarray of bool, shape (n_y,)
    """

    innovation: np.ndarray
    y_pred: np.ndarray
    S: np.ndarray
    nis: float
    n_used: int
    used: np.ndarray


@dataclass(frozen=True)
class FilterResult:
    """Filtered (posterior) estimates of a whole run.

    Row ``0`` of the state arrays is the initial condition at ``t = 0``; row ``j >= 1``
    is the posterior at ``t_j = j dt`` after the update with ``ys[j - 1]``. The
    per-update arrays (``innovations`` ...) have one row per update, row ``j - 1``
    belonging to ``t_j``.

    Attributes
    ----------
    time : ndarray, shape (n + 1,), s
    x : ndarray, shape (n + 1, n_x)
    p : ndarray, shape (n + 1, n_p), N
    P_diag : ndarray, shape (n + 1, n_x + n_p)
        Diagonal of the posterior covariance (variances of ``[x, p]``).
    P_input : ndarray, shape (n + 1, n_p, n_p), N^2
        Posterior covariance of the inputs.
    P_final : ndarray, shape (n_x + n_p, n_x + n_p)
        Full posterior covariance at the last step.
    innovations : ndarray, shape (n, n_y)
        NaN on skipped channels.
    innovation_var : ndarray, shape (n, n_y)
        Diagonal of ``S`` (NaN on skipped channels).
    nis : ndarray, shape (n,)
    n_used : ndarray of int, shape (n,)
    y_pred : ndarray, shape (n, n_y)
        Predicted (prior) measurement.
    """

    time: np.ndarray
    x: np.ndarray
    p: np.ndarray
    P_diag: np.ndarray
    P_input: np.ndarray
    P_final: np.ndarray
    innovations: np.ndarray
    innovation_var: np.ndarray
    nis: np.ndarray
    n_used: np.ndarray
    y_pred: np.ndarray

    @property
    def n_x(self) -> int:
        """Number of physical states."""
        return self.x.shape[1]

    @property
    def n_p(self) -> int:
        """Number of unknown inputs."""
        return self.p.shape[1]


def _check(
    x: np.ndarray,
    p: np.ndarray,
    P: np.ndarray,
    scan: Sequence[float],
    k: int,
    what: str,
) -> None:
    """Raise FilterDiverged on NaN/inf or a negative variance (``scan`` from the kernel)."""
    total, dmin, dmax = scan
    if not (np.isfinite(x @ x + p @ p) and np.isfinite(total)):
        bad = "state" if not (np.all(np.isfinite(x)) and np.all(np.isfinite(p))) else "covariance"
        raise FilterDiverged(f"non-finite {bad} after {what}", step=k)
    if dmin < -_DIAG_RTOL * dmax:
        d = np.diagonal(P)
        i = int(np.argmin(d))
        raise FilterDiverged(
            f"negative variance P[{i},{i}] = {d[i]:.3e} after {what} "
            "(covariance lost positive semi-definiteness)",
            step=k,
        )


def check_covariance(P: np.ndarray, k: int | None = None, rtol: float = 1e-8) -> None:
    """Raise :class:`FilterDiverged` unless ``P`` is PSD up to round-off.

    Parameters
    ----------
    P : ndarray, shape (n, n)
    k : int, optional
        Step index for the message.
    rtol : float
        Allowed negative eigenvalue of the correlation-scaled matrix
        ``D^{-1/2} P D^{-1/2}`` (``D = diag P``). Scaling makes the test independent of
        the states' units (m vs N).

    Notes
    -----
    A Cholesky attempt on the scaled matrix plus ``rtol I`` (``n^3/3`` flops, cheaper
    than an eigenvalue decomposition): it succeeds iff the smallest scaled eigenvalue
    exceeds ``-rtol``.
    """
    if not np.all(np.isfinite(P)):
        raise FilterDiverged("non-finite covariance", step=k)
    d = np.diagonal(P).copy()
    dmax = np.abs(d).max() if d.size else 0.0
    if d.size and d.min() < -_DIAG_RTOL * dmax:
        raise FilterDiverged(f"negative variance {d.min():.3e} in covariance", step=k)
    s = np.sqrt(np.maximum(d, 1e-24 * dmax + np.finfo(float).tiny))
    corr = P / s[:, None] / s[None, :]
    corr.flat[:: corr.shape[0] + 1] += rtol
    try:
        np.linalg.cholesky(corr)
    except np.linalg.LinAlgError:
        lam = np.linalg.eigvalsh(corr).min() - rtol
        raise FilterDiverged(
            f"covariance is not positive semi-definite (smallest correlation-scaled "
            f"eigenvalue {lam:.3e} < -{rtol:.1e})",
            step=k,
        ) from None


def predict(state: FilterState, model: DiscreteModel, Q: np.ndarray, k: int) -> FilterState:
    """Prediction: one zero-noise model step from ``t_k`` to ``t_{k+1}``.

    Parameters
    ----------
    state : FilterState
        Posterior at step ``k``.
    model : DiscreteModel
    Q : ndarray, shape (n_a, n_a) or (n_a,)
        Process-noise covariance of ``[w_x, w_p]`` per step (a 1-D array is its
        diagonal); ``n_a = n_x + n_p``.
    k : int
        Step index of ``state``.

    Returns
    -------
    FilterState
        Prior at step ``k + 1``.

    Raises
    ------
    FilterDiverged
        If the model step raises or returns non-finite values, or the covariance
        becomes non-finite.

    Notes
    -----
    Seed eq. 3 with the random-walk input: ``p`` is held over the step and

    .. math::
        P^- = F_a P F_a^T + Q, \\qquad F_a = \\begin{bmatrix} F & G \\\\ 0 & I \\end{bmatrix}

    The ``p`` rows of ``F_a`` are ``[0 I]`` and only copy blocks of ``P``, so with
    ``T = [F G] P``:  ``P^-_xx = T [F G]^T``, ``P^-_xp = T_p``, ``P^-_pp = P_pp``.
    Columns of ``F`` that are exactly zero (the algebraic states of a DAE, which do
    not enter the BDF history) are skipped: same result, fewer flops.
    """
    x, p, P = state.x, state.p, state.P
    try:
        res = model.step(x, p, k)
    except FilterDiverged:
        raise
    except Exception as exc:
        raise FilterDiverged(f"model step raised {type(exc).__name__}: {exc}", step=k) from exc
    x_next = np.asarray(res.x_next, dtype=float)
    n_x = x.shape[0]
    n_a = P.shape[0]
    F = np.ascontiguousarray(res.F, dtype=float)
    G = np.ascontiguousarray(res.G, dtype=float).reshape(n_x, n_a - n_x)
    if not np.isfinite(x_next @ x_next):
        raise FilterDiverged("model step returned a non-finite state", step=k)
    Q = np.asarray(Q, dtype=float)
    if Q.ndim == 1:
        Pn, *scan = _kernels.propagate_covariance(F, G, P, Q, _EMPTY2)
    else:
        Pn, *scan = _kernels.propagate_covariance(F, G, P, _EMPTY1, Q)
    p_next = p.copy()
    # a NaN/inf anywhere in F, G, P or Q reaches the covariance
    _check(x_next, p_next, Pn, scan, k, "prediction")
    return FilterState(x_next, p_next, Pn)


def update(
    state: FilterState,
    y: np.ndarray,
    model: DiscreteModel,
    R: np.ndarray,
    k: int,
    *,
    dummy_indices: Sequence[int] | np.ndarray | None = None,
    dummy_std: float = 1e-2,
    dummy_measure: Callable[[np.ndarray, np.ndarray, int], MeasureResult] | None = None,
) -> tuple[FilterState, Diagnostics]:
    """Correction with the measurement ``y`` at step ``k`` (seed eq. 4).

    Parameters
    ----------
    state : FilterState
        Prior at step ``k``.
    y : ndarray, shape (n_y,)
        Measurement (model units); NaN entries are skipped (sensor dropout).
    model : DiscreteModel
    R : ndarray, shape (n_y, n_y) or (n_y,)
        Measurement-noise covariance (a 1-D array is its diagonal).
    k : int
        Step index.
    dummy_indices : sequence of int, optional
        State components that receive a zero pseudo-measurement (Naets et al. 2015
        dummy zero-displacement measurements, against the drift of the estimated
        displacement and input when few position-level sensors are available).
    dummy_std : float
        Standard deviation of the dummy measurements (units of those states).
    dummy_measure : callable, optional
        ``dummy_measure(x, p, k) -> MeasureResult``: dummy measurements that are functions
        of the state (pseudo-sensors measured as 0 with std ``dummy_std``), e.g. the
        rotor's elastic offsets; alternative to ``dummy_indices``. Not in the NIS.

    Returns
    -------
    state : FilterState
        Posterior at step ``k``.
    diagnostics : Diagnostics

    Raises
    ------
    FilterDiverged
        If ``S`` is not positive definite, or the posterior is not finite or has a
        negative variance.

    Notes
    -----
    With ``M = P^- H^T`` (``H P^- = M^T``, ``P^-`` symmetric):

    .. math::
        S = H M + R, \\quad K = M S^{-1}, \\quad x_a^+ = x_a^- + K \\nu,

        P^+ = (I - K H) P^- (I - K H)^T + K R K^T

    The Joseph form is evaluated with low-rank products only (``O(n^2 m)``, identical
    to the dense products): ``W = P^- - K M^T = (I - K H) P^-`` and
    ``P^+ = W (I - K H)^T + K R K^T = W - (W H^T - K R) K^T``, then symmetrised.
    ``S`` is factorised once by Cholesky (which also tests that it is positive
    definite); no explicit inverse is formed.
    """
    x, p, P = state.x, state.p, state.P
    n_x = x.shape[0]
    n_a = P.shape[0]
    y = np.asarray(y, dtype=float)
    R = np.asarray(R, dtype=float)
    try:
        mr = model.measure(x, p, k)
    except Exception as exc:
        raise FilterDiverged(f"model measure raised {type(exc).__name__}: {exc}", step=k) from exc
    y_pred = np.asarray(mr.y, dtype=float)
    H = np.concatenate((mr.H_x, mr.H_p), axis=1) if n_a > n_x else np.asarray(mr.H_x, float)
    nu_all = y - y_pred
    used = np.isfinite(y)
    n_y = y.shape[0]
    if used.all():
        Hu, nu, Ru = H, nu_all, R
    else:
        Hu, nu = H[used], nu_all[used]
        Ru = R[used] if R.ndim == 1 else R[np.ix_(used, used)]
    n_u = nu.shape[0]
    if dummy_indices is not None and len(dummy_indices):
        idx = np.asarray(dummy_indices, dtype=int)
        n_d = idx.shape[0]
        Hd = np.zeros((n_d, n_a))
        Hd[np.arange(n_d), idx] = 1.0
        Hu = np.concatenate((Hu, Hd), axis=0)
        # pseudo-measurement "x[idx] = 0"
        nu = np.concatenate((nu, -x[idx]))
        rd = np.full(n_d, dummy_std**2)
        if Ru.ndim == 1:
            Ru = np.concatenate((Ru, rd))
        else:
            Rn = np.zeros((n_u + n_d, n_u + n_d))
            Rn[:n_u, :n_u] = Ru
            Rn[np.arange(n_u, n_u + n_d), np.arange(n_u, n_u + n_d)] = rd
            Ru = Rn
    if dummy_measure is not None:
        md = dummy_measure(x, p, k)
        Hdm = (np.concatenate((md.H_x, md.H_p), axis=1) if n_a > n_x
               else np.asarray(md.H_x, float))
        n_dm = Hdm.shape[0]
        Hu = np.concatenate((Hu, Hdm), axis=0)
        nu = np.concatenate((nu, -np.asarray(md.y, dtype=float)))  # pseudo-measurement 0
        rdm = np.full(n_dm, dummy_std**2)
        if Ru.ndim == 1:
            Ru = np.concatenate((Ru, rdm))
        else:
            n0 = Ru.shape[0]
            Rn = np.zeros((n0 + n_dm, n0 + n_dm))
            Rn[:n0, :n0] = Ru
            Rn[np.arange(n0, n0 + n_dm), np.arange(n0, n0 + n_dm)] = rdm
            Ru = Rn
    m = Hu.shape[0]
    S_out = np.full((n_y, n_y), np.nan)
    innov = np.where(used, nu_all, np.nan)
    if m == 0:
        return state, Diagnostics(innov, y_pred, S_out, float("nan"), 0, used)

    Ru2 = np.diag(Ru) if Ru.ndim == 1 else np.ascontiguousarray(Ru)
    Pn, dxa, S, nis, ok, *scan = _kernels.joseph_update(
        P, np.ascontiguousarray(Hu), np.ascontiguousarray(nu), Ru2, n_u
    )
    if not ok:
        raise FilterDiverged("innovation covariance S is not positive definite", step=k)
    x_new = x + dxa[:n_x]
    p_new = p + dxa[n_x:]
    _check(x_new, p_new, Pn, scan, k, "update")

    if n_u == n_y == m:
        S_out = S
    elif n_u:
        S_out[np.ix_(used, used)] = S[:n_u, :n_u]
    return FilterState(x_new, p_new, Pn), Diagnostics(innov, y_pred, S_out, float(nis), n_u, used)


def _blas_threads(n: int | None) -> contextlib.AbstractContextManager[Any]:
    """Limit BLAS threads for the run (threadpoolctl, when installed).

    The filter's products are small (n ~ 100): a threaded BLAS spends more time
    synchronising than computing, up to 10x slower on a busy 2-core machine.
    """
    if n is None:
        return contextlib.nullcontext()
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional dependency
        return contextlib.nullcontext()
    return threadpool_limits(limits=n, user_api="blas")


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class FilterProblem:
    """The arguments every augmented-filter driver shares (:func:`run_filter`,
    :func:`run_block_filters` per block, :func:`rotorid.estimation.smoother.run_smoother`).

    Build it with :meth:`of` (converts and checks the arrays); :meth:`initial_state` and
    :meth:`step` are the drivers' one set-up and one step.

    Attributes
    ----------
    model : DiscreteModel
    ys : ndarray, shape (n_steps, n_y)
        Measurements; row ``j`` is taken at ``t_{j+1} = (j + 1) dt``; NaN entries skipped.
    x0 : ndarray, shape (n_x,)
    p0 : ndarray, shape (n_p,), N
    P0 : ndarray, shape (n_a, n_a)
        Initial covariance of ``[x, p]``, ``n_a = n_x + n_p``.
    Q : ndarray, shape (n_a, n_a) or (n_a,)
        Process-noise covariance per step (1-D: diagonal).
    R : ndarray, shape (n_y, n_y) or (n_y,)
        Measurement-noise covariance (1-D: diagonal).
    dummy_indices : sequence of int or None
        State indices receiving dummy zero-displacement measurements (Naets 2015).
    dummy_std : float
        Their standard deviation.
    """

    model: DiscreteModel
    ys: np.ndarray
    x0: np.ndarray
    p0: np.ndarray
    P0: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    dummy_indices: Sequence[int] | None = None
    dummy_std: float = 1e-2

    @classmethod
    def of(cls, model: DiscreteModel, ys: np.ndarray, x0: np.ndarray, p0: np.ndarray,
           P0: np.ndarray, Q: np.ndarray, R: np.ndarray, *,
           dummy_indices: Sequence[int] | None = None, dummy_std: float = 1e-2,
           label: str = "") -> FilterProblem:
        """Float copies of the arrays, ``P0``'s shape checked (``label`` prefixes the
        error, e.g. the block)."""
        x0 = np.asarray(x0, dtype=float).copy()
        p0 = np.asarray(p0, dtype=float).reshape(-1).copy()
        P0 = np.array(P0, dtype=float)
        n_a = x0.shape[0] + p0.shape[0]
        if P0.shape != (n_a, n_a):
            raise ValueError(f"{label}P0 has shape {P0.shape}, expected {(n_a, n_a)}")
        return cls(model, np.asarray(ys, dtype=float), x0, p0, P0,
                   np.asarray(Q, dtype=float), np.asarray(R, dtype=float),
                   dummy_indices, dummy_std)

    def initial_state(self) -> FilterState:
        """The filter's state at ``t = 0``: ``(x0, p0, P0)``."""
        return FilterState(self.x0, self.p0, self.P0)

    def step(self, state: FilterState, j: int, model: DiscreteModel | None = None
             ) -> tuple[FilterState, FilterState, Diagnostics]:
        """Predict from step ``j`` and update with ``ys[j]``: ``(prior, posterior, diag)``.

        ``model`` replaces :attr:`model` for the prediction (e.g. a proxy that records
        the step's Jacobians).
        """
        prior = predict(state, self.model if model is None else model, self.Q, j)
        post, dg = update(prior, self.ys[j], self.model, self.R, j + 1,
                          dummy_indices=self.dummy_indices, dummy_std=self.dummy_std)
        return prior, post, dg


def run_block_filters(
    models: Sequence[DiscreteModel],
    ys_blocks: Sequence[np.ndarray],
    x0s: Sequence[np.ndarray],
    p0s: Sequence[np.ndarray],
    P0s: Sequence[np.ndarray],
    Qs: Sequence[np.ndarray],
    Rs: Sequence[np.ndarray],
    progress: Callable[[int], object] | None = None,
    *,
    dt: float,
    dummy_indices: Sequence[Sequence[int] | None] | None = None,
    dummy_std: float = 1e-2,
    psd_check_every: int = 100,
    blas_threads: int | None = 1,
) -> tuple[FilterResult, ...]:
    """Run independent augmented Kalman filters side by side, one per block.

    When the model is a set of dynamically uncoupled blocks (rotor blades with the hub
    motion prescribed), each block has its own sensors and inputs, and ``P0``, ``Q``,
    ``R`` are block-diagonal, the cross-covariances stay exactly zero and the full AKF
    is exactly the set of block filters: same estimates at a fraction of the cost
    (``sum n_b^3`` instead of ``(sum n_b)^3``). Combine the results with
    :func:`combine_block_results`.

    Parameters
    ----------
    models : sequence of DiscreteModel
        One per block.
    ys_blocks : sequence of ndarray, shape (n_steps, n_y_b)
        Measurements of each block; row ``j`` is taken at ``t_{j+1} = (j + 1) dt``.
    x0s, p0s, P0s, Qs, Rs : sequences of ndarray
        Per block, as in :func:`run_filter`.
    progress : callable(int), optional
        Called with the number of completed steps after each step.
    dt : float, s
        Time step (for ``FilterResult.time`` and error messages).
    dummy_indices : sequence of (sequence of int or None), optional
        Per block, the state indices receiving dummy zero measurements.
    dummy_std : float
    psd_check_every : int
        Every so many steps the full covariance of each block is tested for positive
        semi-definiteness (:func:`check_covariance`); 0 disables.
    blas_threads : int or None
        BLAS threads during the run (needs ``threadpoolctl``; ignored without it);
        None leaves the BLAS setting alone.

    Returns
    -------
    tuple of FilterResult
        One per block.

    Raises
    ------
    FilterDiverged
        Naming the block, the step ``k`` and ``t = k dt``.
    """
    n_b = len(models)
    n_steps = np.asarray(ys_blocks[0]).shape[0]
    if any(np.asarray(ys).shape[0] != n_steps for ys in ys_blocks):
        raise ValueError("every block needs the same number of measurement rows")
    dummies = list(dummy_indices) if dummy_indices is not None else [None] * n_b
    problems = [
        FilterProblem.of(models[b], ys_blocks[b], x0s[b], p0s[b], P0s[b], Qs[b], Rs[b],
                         dummy_indices=dummies[b], dummy_std=dummy_std, label=f"block {b}: ")
        for b in range(n_b)
    ]
    states = [pb.initial_state() for pb in problems]
    bufs = []
    for pb in problems:
        n_x, n_p, n_y = pb.x0.shape[0], pb.p0.shape[0], pb.ys.shape[1]
        n_a = n_x + n_p
        buf = {
            "x": np.empty((n_steps + 1, n_x)),
            "p": np.empty((n_steps + 1, n_p)),
            "P_diag": np.empty((n_steps + 1, n_a)),
            "P_input": np.empty((n_steps + 1, n_p, n_p)),
            "innovations": np.empty((n_steps, n_y)),
            "innovation_var": np.empty((n_steps, n_y)),
            "nis": np.empty(n_steps),
            "n_used": np.empty(n_steps, dtype=int),
            "y_pred": np.empty((n_steps, n_y)),
        }
        buf["x"][0] = pb.x0
        buf["p"][0] = pb.p0
        buf["P_diag"][0] = np.diagonal(pb.P0)
        buf["P_input"][0] = pb.P0[n_x:, n_x:]
        bufs.append(buf)

    with _blas_threads(blas_threads):
        for j in range(n_steps):
            for b in range(n_b):
                try:
                    _, st, dg = problems[b].step(states[b], j)
                    if psd_check_every and (j + 1) % psd_check_every == 0:
                        check_covariance(st.P, j + 1)
                except FilterDiverged as exc:
                    t = None if exc.step is None else exc.step * dt
                    raise exc.located(time=t, block=b if n_b > 1 else None) from exc.__cause__
                states[b] = st
                buf = bufs[b]
                n_x = st.x.shape[0]
                buf["x"][j + 1] = st.x
                buf["p"][j + 1] = st.p
                buf["P_diag"][j + 1] = np.diagonal(st.P)
                buf["P_input"][j + 1] = st.P[n_x:, n_x:]
                buf["innovations"][j] = dg.innovation
                buf["innovation_var"][j] = np.diagonal(dg.S)
                buf["nis"][j] = dg.nis
                buf["n_used"][j] = dg.n_used
                buf["y_pred"][j] = dg.y_pred
            if progress is not None:
                progress(j + 1)

    time = np.arange(n_steps + 1) * dt
    out = []
    for b in range(n_b):
        fields = {name: _frozen(arr) for name, arr in bufs[b].items()}
        out.append(
            FilterResult(
                time=_frozen(time.copy()),
                P_final=_frozen(states[b].P.copy()),
                **fields,
            )
        )
    return tuple(out)


def run_filter(
    model: DiscreteModel,
    ys: np.ndarray,
    x0: np.ndarray,
    p0: np.ndarray,
    P0: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    progress: Callable[[int], object] | None = None,
    *,
    dt: float,
    dummy_indices: Sequence[int] | None = None,
    dummy_std: float = 1e-2,
    psd_check_every: int = 100,
    blas_threads: int | None = 1,
) -> FilterResult:
    """Run the augmented Kalman filter over a measurement record.

    Parameters
    ----------
    model : DiscreteModel
    ys : ndarray, shape (n_steps, n_y)
        Measurements; row ``j`` is taken at ``t_{j+1} = (j + 1) dt`` (the filter starts
        from ``x0`` at ``t = 0`` and first predicts). NaN entries are skipped.
    x0 : ndarray, shape (n_x,)
        Initial state estimate.
    p0 : ndarray, shape (n_p,), N
        Initial input estimate.
    P0 : ndarray, shape (n_a, n_a)
        Initial covariance of ``[x, p]``, ``n_a = n_x + n_p``.
    Q : ndarray, shape (n_a, n_a) or (n_a,)
        Process-noise covariance per step (1-D: diagonal). Its input block is the
        random-walk variance of seed eq. 11.
    R : ndarray, shape (n_y, n_y) or (n_y,)
        Measurement-noise covariance (1-D: diagonal).
    progress : callable(int), optional
        Called with the number of completed steps after each step (for a progress bar
        the caller owns).
    dt : float, s
        Time step, for ``FilterResult.time`` and the location in error messages.
    dummy_indices : sequence of int, optional
        State indices receiving dummy zero-displacement measurements (Naets 2015).
    dummy_std : float
        Their standard deviation.
    psd_check_every : int
        Period (steps) of the full positive-semi-definiteness test; 0 disables.
    blas_threads : int or None
        BLAS threads during the run (with ``threadpoolctl``); None: leave alone.

    Returns
    -------
    FilterResult

    Raises
    ------
    FilterDiverged
        Naming the step ``k`` and ``t = k dt``.
    """
    return run_block_filters(
        [model],
        [ys],
        [x0],
        [p0],
        [P0],
        [Q],
        [R],
        progress,
        dt=dt,
        dummy_indices=[dummy_indices],
        dummy_std=dummy_std,
        psd_check_every=psd_check_every,
        blas_threads=blas_threads,
    )[0]


def combine_block_results(results: Sequence[FilterResult]) -> FilterResult:
    """Assemble block results into the result of the equivalent full filter.

    The full augmented state is ordered ``[x_0, x_1, ..., p_0, p_1, ...]`` (all
    physical states first, then all inputs), measurements ``[y_0, y_1, ...]``.

    Parameters
    ----------
    results : sequence of FilterResult
        From :func:`run_block_filters`, same time grid.

    Returns
    -------
    FilterResult
        ``nis`` and ``n_used`` are summed (``S`` is block-diagonal); ``P_input`` and
        ``P_final`` are block-diagonal.
    """
    n_xs = [r.n_x for r in results]
    n_ps = [r.n_p for r in results]
    n_x, n_p = sum(n_xs), sum(n_ps)
    n_t = results[0].time.shape[0]
    P_input = np.zeros((n_t, n_p, n_p))
    P_final = np.zeros((n_x + n_p, n_x + n_p))
    ox, op = 0, 0
    for r, bx, bp in zip(results, n_xs, n_ps, strict=True):
        P_input[:, op : op + bp, op : op + bp] = r.P_input
        ix = np.r_[ox : ox + bx, n_x + op : n_x + op + bp]
        P_final[np.ix_(ix, ix)] = r.P_final
        ox += bx
        op += bp
    P_diag = np.hstack(
        [r.P_diag[:, : r.n_x] for r in results] + [r.P_diag[:, r.n_x :] for r in results]
    )
    return FilterResult(
        time=results[0].time,
        x=_frozen(np.hstack([r.x for r in results])),
        p=_frozen(np.hstack([r.p for r in results])),
        P_diag=_frozen(P_diag),
        P_input=_frozen(P_input),
        P_final=_frozen(P_final),
        innovations=_frozen(np.hstack([r.innovations for r in results])),
        innovation_var=_frozen(np.hstack([r.innovation_var for r in results])),
        nis=_frozen(np.sum([r.nis for r in results], axis=0)),
        n_used=_frozen(np.sum([r.n_used for r in results], axis=0)),
        y_pred=_frozen(np.hstack([r.y_pred for r in results])),
    )
