"""The vectorised inflow Newton equals the scalar one problem by problem."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.aero.inflow import InflowNotConverged, solve_uniform_inflow, solve_uniform_inflow_batch

RHO, RADIUS, OMEGA = 1.225, 7.42, 2 * np.pi
AREA = np.pi * RADIUS**2


def _thrust(t0, t1):
    """A thrust linear in lambda, T = t0 - t1 lambda (the closed-form hover structure)."""
    return lambda lam: (t0 - t1 * lam, -t1 * np.ones_like(lam))


def test_batch_equals_scalar():
    t0 = np.array([0.0, 500.0, 1200.0, -300.0])
    t1 = np.array([5e4, 6e4, 7e4, 6e4])
    lam, thrust = solve_uniform_inflow_batch(
        _thrust(t0, t1), RHO, AREA, OMEGA, RADIUS, 0.0, 1e-13, 50, np.full(4, 0.02)
    )
    for i in range(4):
        sol = solve_uniform_inflow(
            lambda x, i=i: (t0[i] - t1[i] * x, -t1[i]), RHO, AREA, OMEGA, RADIUS, 0.0,
            1e-13, 50, 0.02,
        )
        np.testing.assert_allclose(lam[i], sol.lambda_i, rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(thrust[i], sol.thrust, rtol=1e-10, atol=1e-9)


def test_batch_non_convergence_names_problem():
    with pytest.raises(InflowNotConverged, match="first: #"):
        solve_uniform_inflow_batch(
            _thrust(np.array([500.0, 800.0]), np.array([6e4, 6e4])), RHO, AREA, OMEGA, RADIUS,
            0.0, 1e-14, 1, np.zeros(2),
        )
