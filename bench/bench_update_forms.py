"""Measurement-update kernels alone: the Joseph form (``filter.gain: full``) against the
optimal gain's symmetric form ``P - U^T U`` (``filter.gain: steady``), per blade step.

Plain script, prints a table, asserts nothing. Run
``.venv/bin/python bench/bench_update_forms.py`` (pin it, e.g. ``taskset -c 1``). Random
SPD covariances and sparse rows of the sizes of the paper case (62 states + inputs:
table3's 5 kinematic rows of 3 entries, gauges_accel's 10 rows of ~25) and of 16 bodies
per blade (242); CPU time (process time) of 2000 calls in a compiled loop, best of 5.
A second table times the Newton matrix's Schur-complement inverse (``factor_newton``) by
Gauss-Jordan (``_rotor_kernels.invert``) and by LAPACK (``np.linalg.inv``) at the sizes of
4, 8, 16 and 32 bodies per blade (m = 30, 58, 114, 226): the reason for ``_GJ_MAX``.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit
from rich.console import Console
from rich.table import Table

from rotorid.estimation import _rotor_kernels as rk


@njit
def _inv_loop(A, n, which):  # pragma: no cover
    out = np.empty_like(A)
    s = 0.0
    for _ in range(n):
        if which == 0:
            rk.invert(A, out)
        else:
            rk._lapack_inverse(A, out)
        s += out[0, 0]
    return s


@njit
def _loop(P, hi, hv, cnt, nu, r, n, which, L, Kt):  # pragma: no cover
    s = 0.0
    for _ in range(n):
        if which == 0:
            out = rk.joseph_update_sparse(P, hi, hv, cnt, nu, r, nu.shape[0], L, Kt)
        else:
            out = rk.symmetric_update_sparse(P, hi, hv, cnt, nu, r, nu.shape[0], L, Kt)
        s += out[0][0, 0]
    return s


def main() -> None:
    rng = np.random.default_rng(0)
    table = Table(title="measurement update per blade step (CPU time, best of 5 x 2000)")
    for col in ("states + inputs", "rows x entries", "Joseph", "symmetric", "ratio"):
        table.add_column(col, justify="right")
    for n_a, m, k in ((62, 5, 3), (62, 10, 25), (242, 5, 3), (242, 10, 40)):
        A = rng.standard_normal((n_a, n_a))
        P = A @ A.T + n_a * np.eye(n_a)
        hi = np.zeros((m, n_a), np.int64)
        hv = np.zeros((m, n_a))
        cnt = np.full(m, k)
        for i in range(m):
            hi[i, :k] = np.sort(rng.choice(n_a, k, replace=False))
            hv[i, :k] = rng.standard_normal(k)
        nu, r = rng.standard_normal(m), np.ones(m)
        L, Kt = np.zeros((m, m)), np.zeros((m, n_a))
        res = []
        for which in (0, 1):
            _loop(P, hi, hv, cnt, nu, r, 2, which, L, Kt)
            best = np.inf
            for _ in range(5):
                c0 = time.process_time()
                _loop(P, hi, hv, cnt, nu, r, 2000, which, L, Kt)
                best = min(best, (time.process_time() - c0) / 2000)
            res.append(best)
        table.add_row(str(n_a), f"{m} x {k}", f"{1e6 * res[0]:.1f} µs", f"{1e6 * res[1]:.1f} µs",
                      f"{res[0] / res[1]:.2f}")
    Console().print(table)
    inv = Table(title="Schur complement inverse, m x m (CPU time per call, best of 3)")
    for col in ("bodies per blade", "m", "Gauss-Jordan", "LAPACK", "ratio"):
        inv.add_column(col, justify="right")
    for n_b in (4, 8, 16, 32):
        m = 2 + 7 * n_b
        A = rng.standard_normal((m, m)) + m * np.eye(m)
        res = []
        for which in (0, 1):
            _inv_loop(A, 2, which)
            reps = max(5, 200_000 // m**2)
            best = np.inf
            for _ in range(3):
                c0 = time.process_time()
                _inv_loop(A, reps, which)
                best = min(best, (time.process_time() - c0) / reps)
            res.append(best)
        inv.add_row(str(n_b), str(m), f"{1e6 * res[0]:.1f} µs", f"{1e6 * res[1]:.1f} µs",
                    f"{res[0] / res[1]:.2f}")
    Console().print(inv)


if __name__ == "__main__":
    main()
