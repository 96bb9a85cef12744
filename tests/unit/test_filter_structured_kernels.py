"""The covariance prediction's rotation helpers (issue 20: the trigonometry once per call,
rows mixed in place) are exactly ``rotate_blade_vector`` column by column / row by row:
bit for bit, so the filter's numbers do not move."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.estimation import _rotor_kernels as rk
from rotorid.multibody.stepper import rotate_blade_vector


@pytest.mark.parametrize(("nh", "N"), [(2, 4), (1, 3)])
def test_rotation_helpers_equal_rotate_blade_vector_bitwise(nh, N):
    rng = np.random.default_rng(5)
    m = nh + 7 * N
    n = 2 * m
    k = 9
    M = rng.standard_normal((n, k))
    delta, c = 0.37, -2.5
    out = np.empty((m, k))
    rk._scaled_rotated_q(M, c, delta, nh, N, out)
    rot = np.empty(n)
    want = np.empty((m, k))
    for j in range(k):
        rotate_blade_vector(np.ascontiguousarray(M[:, j]), nh, N, delta, rot)
        want[:, j] = c * rot[:m]
    assert np.array_equal(out, want)
    # a transposed (F-ordered) view, as the prediction passes T_q^T
    rk._scaled_rotated_q(np.ascontiguousarray(M.T).T, c, delta, nh, N, out)
    assert np.array_equal(out, want)
    R = rng.standard_normal((5, n))
    got = R.copy()
    rk._rotate_matrix_rows(got, -delta, nh, N)
    for i in range(5):
        rotate_blade_vector(R[i].copy(), nh, N, -delta, rot)
        assert np.array_equal(got[i], rot)
