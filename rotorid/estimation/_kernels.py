"""Compiled covariance kernels of the augmented Kalman filter.

Each kernel is one numba call doing what would otherwise be a dozen numpy calls, to
remove the per-call interpreter overhead that dominates at rotor sizes (n ~ 60-120,
m ~ 5). The large products still go to BLAS (``np.dot`` inside numba). The maths is
documented in :mod:`rotorid.estimation.akf`; these functions are private.
"""

from __future__ import annotations

import numba
import numpy as np

# predict skips the exactly-zero columns of F when at most this fraction is nonzero
SPARSE_COLUMNS = 0.9


@numba.njit(cache=True)
def symmetrise_and_scan(P: np.ndarray) -> tuple[float, float, float]:  # pragma: no cover
    """In place ``P <- (P + P^T) / 2``; returns (sum of entries, min and max diagonal).

    The sum is non-finite iff some entry is NaN/inf (or the matrix overflowed).
    """
    n = P.shape[0]
    total = 0.0
    dmin = np.inf
    dmax = -np.inf
    for i in range(n):
        d = P[i, i]
        total += d
        dmin = min(dmin, d)
        dmax = max(dmax, d)
        for j in range(i + 1, n):
            a = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = a
            P[j, i] = a
            total += a
    return total, dmin, dmax


@numba.njit(cache=True)
def nonzero_columns(F: np.ndarray) -> np.ndarray:  # pragma: no cover
    """Indices of the columns of ``F`` holding at least one nonzero entry."""
    n_rows, n_cols = F.shape
    out = np.empty(n_cols, np.int64)
    n_nz = 0
    for j in range(n_cols):
        for i in range(n_rows):
            if F[i, j] != 0.0:
                out[n_nz] = j
                n_nz += 1
                break
    return out[:n_nz]


@numba.njit(cache=True)
def propagate_covariance(
    F: np.ndarray, G: np.ndarray, P: np.ndarray, q_diag: np.ndarray, q_full: np.ndarray
) -> tuple[np.ndarray, float, float, float]:  # pragma: no cover
    """``F_a P F_a^T + Q`` with ``F_a = [[F, G], [0, I]]``, blockwise, symmetrised.

    ``q_diag`` (n_a,) or empty, ``q_full`` (n_a, n_a) or empty. Returns the new
    covariance and the scan of :func:`symmetrise_and_scan`.
    """
    n_x = F.shape[0]
    n_a = P.shape[0]
    nz = nonzero_columns(F)
    n_sel = nz.shape[0] + n_a - n_x
    if nz.shape[0] <= SPARSE_COLUMNS * n_x:
        # the p rows of F_a are [0 I]: only [F G] multiplies, and only its nonzero columns
        sel = np.empty(n_sel, np.int64)
        sel[: nz.shape[0]] = nz
        for i in range(n_a - n_x):
            sel[nz.shape[0] + i] = n_x + i
        FG = np.empty((n_x, n_sel))
        for i in range(n_x):
            for c in range(nz.shape[0]):
                FG[i, c] = F[i, nz[c]]
            for c in range(n_a - n_x):
                FG[i, nz.shape[0] + c] = G[i, c]
        Psel = np.empty((n_sel, n_a))
        for r in range(n_sel):
            Psel[r, :] = P[sel[r], :]
        T = np.dot(FG, Psel)  # = [F G] P, shape (n_x, n_a)
        Tsel = np.empty((n_x, n_sel))
        for i in range(n_x):
            for c in range(n_sel):
                Tsel[i, c] = T[i, sel[c]]
        Pxx = np.dot(Tsel, FG.T)
    else:
        FG = np.empty((n_x, n_a))
        FG[:, :n_x] = F
        FG[:, n_x:] = G
        T = np.dot(FG, P)
        Pxx = np.dot(T, FG.T)
    Pn = np.empty((n_a, n_a))
    Pn[:n_x, :n_x] = Pxx
    Pn[:n_x, n_x:] = T[:, n_x:]
    Pn[n_x:, :n_x] = T[:, n_x:].T
    Pn[n_x:, n_x:] = P[n_x:, n_x:]
    if q_diag.shape[0]:
        for i in range(n_a):
            Pn[i, i] += q_diag[i]
    if q_full.shape[0]:
        Pn += q_full
    total, dmin, dmax = symmetrise_and_scan(Pn)
    return Pn, total, dmin, dmax


@numba.njit(cache=True)
def joseph_update(
    P: np.ndarray, H: np.ndarray, nu: np.ndarray, R: np.ndarray, n_real: int
) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, float, bool, float, float, float
]:  # pragma: no cover
    """Kalman correction with the Joseph-form covariance, low-rank products only.

    Parameters: prior ``P`` (n_a, n_a), used rows ``H`` (m, n_a), innovation ``nu``
    (m,), noise ``R`` (m, m); the first ``n_real`` rows are real sensors (the rest
    dummy measurements). Returns ``(P+, dx_a, S, nis, ok, total, dmin, dmax)``;
    ``ok`` is False (and nothing else meaningful) when ``S`` is not positive definite.
    NIS over the real rows uses the leading block of the Cholesky factor of ``S``,
    which is the factor of the real-channel block ``S_rr``.
    """
    m, n_a = H.shape
    Mt = np.dot(H, P)  # M^T = H P
    S = np.dot(Mt, H.T) + R
    for i in range(m):
        for j in range(i + 1, m):
            a = 0.5 * (S[i, j] + S[j, i])
            S[i, j] = a
            S[j, i] = a
    # Cholesky S = L L^T (m is small)
    L = np.zeros((m, m))
    for j in range(m):
        s = S[j, j]
        for c in range(j):
            s -= L[j, c] * L[j, c]
        if not s > 0.0:
            return P, nu, S, np.nan, False, 0.0, 0.0, 0.0
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, m):
            s = S[i, j]
            for c in range(j):
                s -= L[i, c] * L[j, c]
            L[i, j] = s / L[j, j]
    # X = S^{-1} [M^T | nu] by forward and back substitution; z = L^{-1} nu
    X = np.empty((m, n_a + 1))
    X[:, :n_a] = Mt
    X[:, n_a] = nu
    for col in range(n_a + 1):
        for i in range(m):
            s = X[i, col]
            for c in range(i):
                s -= L[i, c] * X[c, col]
            X[i, col] = s / L[i, i]
    nis = 0.0
    for i in range(n_real):
        nis += X[i, n_a] * X[i, n_a]
    if n_real == 0:
        nis = np.nan
    for col in range(n_a + 1):
        for i in range(m - 1, -1, -1):
            s = X[i, col]
            for c in range(i + 1, m):
                s -= L[c, i] * X[c, col]
            X[i, col] = s / L[i, i]
    K = np.ascontiguousarray(X[:, :n_a].T)  # K = M S^{-1}, shape (n_a, m)
    dxa = np.dot(Mt.T, np.ascontiguousarray(X[:, n_a]))  # K nu = M S^{-1} nu
    # P = (I-KH) P (I-KH)^T + K R K^T  (Joseph form), as W = (I-KH) P = P - K M^T,
    # P+ = W (I-KH)^T + K R K^T = W - (W H^T - K R) K^T
    W = P - np.dot(K, Mt)
    V = np.dot(W, H.T) - np.dot(K, R)
    W -= np.dot(V, K.T)
    total, dmin, dmax = symmetrise_and_scan(W)
    return W, dxa, S, nis, True, total, dmin, dmax
