"""Uniform inflow Newton solver and inflow lag (rotorid.aero.inflow, seed eq. 14-18)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rotorid.aero.inflow import (
    InflowNotConverged,
    lag_inflow,
    solve_uniform_inflow,
    thrust_coefficient,
)

RHO, OMEGA, RADIUS = 1.225, 2 * np.pi, 7.42
AREA = np.pi * RADIUS**2
SCALE = RHO * AREA * (OMEGA * RADIUS) ** 2  # T = SCALE * C_T


def linear_thrust(t0: float, t1: float):
    """T(lambda) = t0 - t1 lambda, the shape of the closed-form hover thrust."""
    return lambda lam: (t0 - t1 * lam, -t1)


def test_constant_thrust_gives_momentum_theory():
    """Thrust independent of inflow: lambda_i = sqrt(C_T / 2) (seed eq. 14-15) exactly."""
    thrust = 5000.0
    sol = solve_uniform_inflow(lambda lam: (thrust, 0.0), RHO, AREA, OMEGA, RADIUS, 0.0, 1e-13, 20)
    ct = thrust / SCALE
    # The hover first guess is already the answer: one step of zero length.
    assert sol.iterations == 1
    np.testing.assert_allclose(sol.lambda_i, math.sqrt(ct / 2), rtol=1e-14, atol=0)
    # Same as u_i = sqrt(T / (2 rho A)) of seed eq. 14.
    np.testing.assert_allclose(
        sol.lambda_i * OMEGA * RADIUS, math.sqrt(thrust / (2 * RHO * AREA)), rtol=1e-14, atol=0
    )
    np.testing.assert_allclose(sol.ct, ct, rtol=1e-15, atol=0)


@pytest.mark.parametrize("mu", [0.0, 0.05, 0.3])
def test_solution_satisfies_glauert_equation(mu):
    t0, t1 = 8000.0, 60000.0
    sol = solve_uniform_inflow(linear_thrust(t0, t1), RHO, AREA, OMEGA, RADIUS, mu, 1e-14, 30)
    lam = sol.lambda_i
    ct = (t0 - t1 * lam) / SCALE
    # f(lambda) of seed eq. 18 at the root: round-off level.
    f = lam - ct / (2 * math.sqrt(mu**2 + lam**2))
    assert abs(f) < 1e-13
    np.testing.assert_allclose(sol.thrust, t0 - t1 * lam, rtol=1e-13, atol=0)
    assert sol.history[-1] == sol.lambda_i
    assert len(sol.history) == sol.iterations + 1
    assert sol.iterations < 10
    # Forward speed lowers the induced velocity (Glauert): lambda_i < hover value.
    if mu > 0:
        hover = solve_uniform_inflow(
            linear_thrust(t0, t1), RHO, AREA, OMEGA, RADIUS, 0.0, 1e-14, 30
        )
        assert sol.lambda_i < hover.lambda_i


def test_negative_thrust_gives_upwash():
    sol = solve_uniform_inflow(
        linear_thrust(-3000.0, 60000.0), RHO, AREA, OMEGA, RADIUS, 0.0, 1e-14, 30
    )
    assert sol.lambda_i < 0 and sol.thrust < 0
    # lambda |lambda| = C_T / 2, the odd extension of momentum theory.
    np.testing.assert_allclose(sol.lambda_i * abs(sol.lambda_i), sol.ct / 2, rtol=1e-12, atol=0)


def test_zero_thrust_gives_zero_inflow():
    sol = solve_uniform_inflow(
        linear_thrust(0.0, 60000.0), RHO, AREA, OMEGA, RADIUS, 0.0, 1e-14, 30
    )
    assert sol.lambda_i == 0.0 and sol.thrust == 0.0


def test_non_convergence_raises_with_histories():
    with pytest.raises(InflowNotConverged) as err:
        solve_uniform_inflow(
            linear_thrust(8000.0, 60000.0), RHO, AREA, OMEGA, RADIUS, 0.0, 1e-14, 1
        )
    exc = err.value
    assert isinstance(exc, RuntimeError)
    assert len(exc.thrust_history) == 1
    assert len(exc.lambda_history) == 2  # first guess and the one step taken
    np.testing.assert_allclose(exc.thrust_history[0], 8000.0 - 60000.0 * exc.lambda_history[0])
    assert "did not converge in 1" in str(exc)


def test_warm_start_converges_faster():
    fn = linear_thrust(8000.0, 60000.0)
    cold = solve_uniform_inflow(fn, RHO, AREA, OMEGA, RADIUS, 0.0, 1e-14, 30)
    warm = solve_uniform_inflow(
        fn, RHO, AREA, OMEGA, RADIUS, 0.0, 1e-14, 30, lambda_guess=cold.lambda_i * 1.001
    )
    np.testing.assert_allclose(warm.lambda_i, cold.lambda_i, rtol=1e-13, atol=0)
    assert warm.history[0] == cold.lambda_i * 1.001
    assert warm.iterations <= cold.iterations


def test_thrust_coefficient():
    np.testing.assert_allclose(thrust_coefficient(SCALE, RHO, AREA, OMEGA, RADIUS), 1.0, rtol=1e-15)


def test_lag_inflow():
    assert lag_inflow(0.01, 0.03, 0.01, 0.0) == 0.03
    # One step of exact exponential decay.
    np.testing.assert_allclose(
        lag_inflow(0.01, 0.03, 0.1, 0.5), 0.03 - 0.02 * math.exp(-0.2), rtol=1e-15, atol=0
    )
    # Exact discretisation: two half steps equal one full step (no step-size error).
    half = lag_inflow(lag_inflow(0.01, 0.03, 0.05, 0.5), 0.03, 0.05, 0.5)
    np.testing.assert_allclose(half, lag_inflow(0.01, 0.03, 0.1, 0.5), rtol=1e-15, atol=1e-17)
    # Tends to the target, never overshoots.
    lam = 0.0
    for _ in range(200):
        lam = lag_inflow(lam, 0.02, 0.1, 0.3)
        assert lam <= 0.02
    np.testing.assert_allclose(lam, 0.02, rtol=1e-12, atol=0)
