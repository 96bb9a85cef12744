"""Chi-square consistency: on a correctly tuned linear system E[NIS] = n_y."""

from __future__ import annotations

import numpy as np
import scipy.stats

from rotorid.estimation import bdf1_spring_mass_damper, run_filter

DT = 1e-3
N_STEPS = 20_000


def _nis(r_filter_factor):
    model = bdf1_spring_mass_damper(
        1.0,
        20.0,
        1e4,
        DT,
        n_masses=2,
        input_masses=(0, 1),
        position_sensors=(0, 1),
        velocity_sensors=(0, 1),
    )
    rng = np.random.default_rng(8)
    q = np.r_[np.full(2, 1e-14), np.full(2, 1e-8), np.full(2, 1e-2)]  # truth = filter
    r = np.r_[1e-12, 1e-12, 1e-8, 1e-8]
    x, p = np.zeros(4), np.array([3.0, -1.0])
    ys = np.empty((N_STEPS, 4))
    w = rng.standard_normal((N_STEPS, 6)) * np.sqrt(q)
    v = rng.standard_normal((N_STEPS, 4)) * np.sqrt(r)
    for j in range(N_STEPS):
        x = model.A @ x + model.B @ p + w[j, :4]
        p = p + w[j, 4:]
        ys[j] = model.C @ x + v[j]
    P0 = np.diag(np.r_[np.full(2, 1e-10), np.full(2, 1e-6), np.full(2, 1e2)])
    res = run_filter(model, ys, np.zeros(4), np.zeros(2), P0, q, r * r_filter_factor, dt=DT)
    return res.nis[500:], model.n_y


def test_nis_is_chi_square_distributed():
    nis, n_y = _nis(1.0)
    # std of the mean of 19 500 chi2(4) samples ~ 0.5 %; 3 % leaves margin
    assert abs(nis.mean() / n_y - 1.0) < 0.03, nis.mean()
    # the shape too, not only the mean: variance 2 n_y (sampling std ~1.6 %) and the
    # 95 % tail (sampling std 0.16 % absolute)
    assert abs(nis.var() / (2 * n_y) - 1.0) < 0.1, nis.var()
    tail = np.mean(nis > scipy.stats.chi2.ppf(0.95, n_y))
    assert 0.04 < tail < 0.06, tail


def test_mistuned_r_is_detected():
    """The test has power: R four times too small inflates the NIS far beyond 3 %."""
    nis, n_y = _nis(0.25)
    assert nis.mean() / n_y > 1.3, nis.mean()
