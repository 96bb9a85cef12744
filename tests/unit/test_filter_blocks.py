"""Block decomposition: uncoupled blocks with block-diagonal P0, Q, R are exact."""

from __future__ import annotations

import numpy as np
import scipy.linalg

from rotorid.estimation import (
    LinearModel,
    bdf1_spring_mass_damper,
    combine_block_results,
    run_block_filters,
    run_filter,
)

DT = 1e-3


def test_block_filters_equal_full_filter():
    rng = np.random.default_rng(3)
    m1 = bdf1_spring_mass_damper(
        1.0,
        5.0,
        1e4,
        DT,
        n_masses=2,
        input_masses=(0, 1),
        position_sensors=(0, 1),
        velocity_sensors=(1,),
    )
    m2 = bdf1_spring_mass_damper(
        [2.0, 1.0, 0.5],
        3.0,
        5e3,
        DT,
        n_masses=3,
        input_masses=(2,),
        position_sensors=(2,),
        velocity_sensors=(0, 2),
    )
    blocks = [m1, m2]
    # full system: x = [x1, x2], p = [p1, p2], y = [y1, y2]
    full = LinearModel(
        scipy.linalg.block_diag(m1.A, m2.A),
        scipy.linalg.block_diag(m1.B, m2.B),
        scipy.linalg.block_diag(m1.C, m2.C),
    )
    P0s, Qs, Rs, x0s, p0s, ys = [], [], [], [], [], []
    n_steps = 300
    for m in blocks:
        n_a = m.n_x + m.n_p
        L = rng.standard_normal((n_a, n_a)) * 1e-3
        P0s.append(L @ L.T + np.diag(np.r_[np.full(m.n_x, 1e-6), np.full(m.n_p, 1.0)]))
        Qs.append(np.r_[np.full(m.n_x, 1e-12), np.full(m.n_p, 1e-1)])
        Rs.append(np.full(m.n_y, 1e-8))  # matches the 1e-4 data scale
        x0s.append(rng.standard_normal(m.n_x) * 1e-4)
        p0s.append(rng.standard_normal(m.n_p))
        y = rng.standard_normal((n_steps, m.n_y)) * 1e-4
        y[rng.random(y.shape) < 0.05] = np.nan  # dropouts exercise the masked path
        ys.append(y)

    # full-system arrays in the ordering [x1, x2, p1, p2]
    order = np.r_[0:4, 6:12, 4:6, 12:13]  # block-stacked index -> full index ordering
    P0_stacked = scipy.linalg.block_diag(*P0s)
    Q_stacked = np.concatenate(Qs)
    P0_full = P0_stacked[np.ix_(order, order)]
    Q_full = Q_stacked[order]
    res_full = run_filter(
        full,
        np.hstack(ys),
        np.concatenate(x0s),
        np.concatenate(p0s),
        P0_full,
        Q_full,
        np.concatenate(Rs),
        dt=DT,
    )
    res_blocks = run_block_filters(blocks, ys, x0s, p0s, P0s, Qs, Rs, dt=DT)
    comb = combine_block_results(res_blocks)

    def close(a, b):
        # same recursion, different BLAS summation order: round-off only
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.nanmax(np.abs(b)))

    close(comb.x, res_full.x)
    close(comb.p, res_full.p)
    close(comb.P_diag, res_full.P_diag)
    close(comb.P_input, res_full.P_input)
    close(comb.P_final, res_full.P_final)
    close(comb.innovations, res_full.innovations)
    close(comb.y_pred, res_full.y_pred)
    close(comb.nis, res_full.nis)
    np.testing.assert_array_equal(comb.n_used, res_full.n_used)
