"""The compiled measurement-update kernels' sparse products (issue 12 performance).

The update's ``H P`` runs over whole rows of ``P`` (vectorised) instead of one gathered
dot product per entry; it must give the same numbers bit for bit (the sums keep their
order). ``symmetric_update_sparse(..., want_gain=False)`` skips the gain the full filter
does not keep and must change nothing else.
"""

from __future__ import annotations

import numpy as np

from rotorid.estimation import _rotor_kernels as rk


def _problem(rng, n_a=62, counts=(3, 23, 28, 21, 40, 27, 1)):
    """A random SPD covariance and sparse rows with the paper's gauges_accel row sizes."""
    A = rng.standard_normal((n_a, n_a))
    P = A @ A.T / n_a + np.eye(n_a)
    m = len(counts)
    hi = np.zeros((m, n_a), np.int64)
    hv = np.zeros((m, n_a))
    cnt = np.asarray(counts, np.int64)
    for r, k in enumerate(counts):
        hi[r, :k] = np.sort(rng.choice(n_a, k, replace=False))
        hv[r, :k] = rng.standard_normal(k) * 10.0 ** rng.uniform(-3, 3)
    return P, hi, hv, cnt, rng.standard_normal(m), rng.uniform(0.1, 1.0, m)


def test_sparse_h_times_p_equals_entrywise_dot_products_bitwise():
    """``M^T = H P`` equals, bit for bit, each entry's dot product summed from zero in the
    order of the row's entries (plain Python floats: IEEE double, the same operations)."""
    P, hi, hv, cnt, nu, r = _problem(np.random.default_rng(3))
    Mt = rk._whitened_rows(P, hi, hv, cnt, nu, r)[0]
    want = np.empty_like(Mt)
    for i in range(hi.shape[0]):
        for j in range(P.shape[0]):
            acc = 0.0
            for c in range(cnt[i]):
                acc += float(hv[i, c]) * float(P[hi[i, c], j])
            want[i, j] = acc
    assert np.array_equal(Mt, want)


def test_symmetric_update_without_gain_changes_nothing_else():
    """``want_gain=False``: the same ``P+``, ``dx``, NIS and scan bit for bit, and the
    gain and factor buffers untouched; with it, ``K^T`` equals the dense ``(P H^T S^-1)^T``."""
    P, hi, hv, cnt, nu, r = _problem(np.random.default_rng(5))
    m, n_a = hi.shape[0], P.shape[0]
    L1, K1 = np.zeros((m, m)), np.zeros((m, n_a))
    L2, K2 = np.full((m, m), 7.0), np.full((m, n_a), 7.0)
    a = rk.symmetric_update_sparse(P, hi, hv, cnt, nu, r, m, L1, K1)
    b = rk.symmetric_update_sparse(P, hi, hv, cnt, nu, r, m, L2, K2, False)
    assert a[3] and b[3]
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert a[2] == b[2] and a[4:] == b[4:]
    assert np.all(L2 == 7.0) and np.all(K2 == 7.0)
    H = np.zeros((m, n_a))
    for i in range(m):
        H[i, hi[i, :cnt[i]]] = hv[i, :cnt[i]]
    S = H @ P @ H.T + np.diag(r)
    K = P @ H.T @ np.linalg.inv(S)
    # relative to the gain's largest entry (rows scaled over six decades)
    np.testing.assert_allclose(K1, K.T, rtol=0, atol=1e-9 * np.abs(K).max())
    np.testing.assert_allclose(a[0], P - K @ S @ K.T, rtol=0, atol=1e-10 * np.abs(P).max())
