"""The report's vectorised interpolation along the span equals numpy's np.interp, bit for bit
(the report's metrics must not move when it got faster): random radii, either order, points
outside, on the nodes and at both ends, values across six decades."""

from __future__ import annotations

import numpy as np

from rotorid.report.metrics import interp_along


def _row_by_row(r_new, r, values):
    order = np.argsort(r, kind="stable")
    r, v = r[order], values[..., order]
    out = np.stack([np.interp(r_new, r, row) for row in v.reshape(-1, v.shape[-1])])
    return out.reshape(v.shape[:-1] + np.shape(r_new))


def test_interp_along_is_np_interp_bit_for_bit():
    rng = np.random.default_rng(7)
    for trial in range(200):
        n = int(rng.integers(2, 30))
        r = np.sort(rng.uniform(0.0, 7.0, n))
        if trial % 3 == 0:
            r = r[::-1].copy()
        v = rng.normal(size=(int(rng.integers(1, 40)), 2, n)) * 10.0 ** int(rng.integers(-3, 4))
        x = np.concatenate([rng.uniform(-1.0, 8.0, 7), r[:3], [r.min(), r.max()]])
        if trial % 5 == 0:
            x = x[:1]
        got, want = interp_along(x, r, v), _row_by_row(x, r, v)
        assert got.shape == want.shape and np.array_equal(got, want), trial


def test_interp_along_keeps_numpy_for_repeated_radii_and_nan():
    r = np.array([0.0, 1.0, 1.0, 2.0])
    v = np.array([[0.0, 1.0, 3.0, 4.0], [np.nan, 1.0, 2.0, 3.0]])
    x = np.array([0.5, 1.0, 1.5, 3.0])
    np.testing.assert_array_equal(interp_along(x, r, v), _row_by_row(x, r, v))
