"""Station BEMT against the closed-form hover solution (rotorid.aero.bemt, seed eq. 12-18)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rotorid.aero.bemt import (
    hover_thrust_closed_form,
    rigid_hover,
    solve_hover_closed_form,
    solve_station_inflow,
    station_loads,
    station_thrust,
    station_velocities_to_w,
)
from rotorid.spec import AeroSpec, BladeSpec, RotorSpec

# The paper rotor (seed Table 1): R = 7.42 m, root cut-out 0.432 m, chord 0.537 m,
# 2 blades, 60 rpm; theta = 3 deg; a = 5.73 /rad.
R, R0, CHORD, NB = 7.42, 0.432, 0.537, 2
OMEGA, RHO, A_SLOPE = 2 * np.pi, 1.225, 5.73
THETA = np.deg2rad(3.0)
AERO = AeroSpec(lift_slope=A_SLOPE)


def stations(n: int) -> np.ndarray:
    return np.linspace(R0, R, n)


def solve(theta, n=200, small_angle=False, aero=AERO):
    r = stations(n)
    return solve_station_inflow(
        r,
        OMEGA * r,
        np.zeros(n),
        theta,
        OMEGA,
        R,
        CHORD,
        RHO,
        aero,
        NB,
        small_angle=small_angle,
    )


def test_small_angle_station_model_converges_to_closed_form():
    t_cf, lam_cf = solve_hover_closed_form(NB, RHO, OMEGA, CHORD, A_SLOPE, THETA, R0, R)
    # The closed form solves seed eq. 14-15 with its own thrust: check it is self-consistent.
    np.testing.assert_allclose(
        lam_cf, np.sqrt(t_cf / (2 * RHO * np.pi * R**2)) / (OMEGA * R), rtol=1e-14, atol=0
    )
    np.testing.assert_allclose(
        t_cf,
        hover_thrust_closed_form(NB, RHO, OMEGA, CHORD, A_SLOPE, THETA, R0, R, lam_cf),
        rtol=1e-14,
        atol=0,
    )
    thrusts = []
    for n in (41, 81, 161):  # 40, 80, 160 intervals
        sol = solve(THETA, n=n, small_angle=True)
        assert sol.iterations < 10
        thrusts.append(sol.thrust)
        # The acceptance criterion: 0.1 % already with 40 intervals.
        np.testing.assert_allclose(sol.thrust, t_cf, rtol=1e-3, atol=0)
        np.testing.assert_allclose(sol.lambda_i, lam_cf, rtol=1e-3, atol=0)
    err = np.array(thrusts) / t_cf - 1
    # The only remaining error is the trapezoid rule's O(h^2): halving h divides it by 4 ...
    np.testing.assert_allclose(err[:-1] / err[1:], 4.0, rtol=0.01)
    # ... so Richardson extrapolation removes it: the models agree to round-off level.
    richardson = (4 * thrusts[2] - thrusts[1]) / 3
    np.testing.assert_allclose(richardson, t_cf, rtol=1e-7, atol=0)


def test_exact_angle_model_differs_by_order_phi_squared():
    """Exact angles raise the thrust by phi^2/2 + phi^3/(3 (theta - phi)) (bemt docstring).

    At fixed inflow the integrated difference matches that prediction, and scaling theta
    and lambda_i together by 1/2 (phi ~ lambda_i / x halves) divides the relative
    difference by 4: it is second order.
    """
    r = stations(400)
    v_in = OMEGA * r

    def rel_diff(scale):
        theta, lam = scale * THETA, scale * 0.0213
        t_exact, _ = station_thrust(r, v_in, 0 * r, theta, lam, OMEGA, R, CHORD, RHO, AERO, NB)
        t_small, _ = station_thrust(
            r, v_in, 0 * r, theta, lam, OMEGA, R, CHORD, RHO, AERO, NB, small_angle=True
        )
        phi = lam * R / r
        pred = NB * np.trapezoid(
            0.5 * RHO * CHORD * A_SLOPE * v_in**2 * (phi**2 / 2 * (theta - phi) + phi**3 / 3), r
        )
        return t_exact / t_small - 1, (t_exact - t_small) / pred

    d1, p1 = rel_diff(1.0)
    d2, p2 = rel_diff(0.5)
    # Measured: 0.097 % at the paper's operating point; the prediction holds to 1 %
    # (the remainder is the O(phi^4) term, largest at the root).
    np.testing.assert_allclose(d1, 9.7e-4, rtol=0.02)
    np.testing.assert_allclose(p1, 1.0, rtol=0.01)
    np.testing.assert_allclose(p2, 1.0, rtol=0.003)
    np.testing.assert_allclose(d1 / d2, 4.0, rtol=0.01)

    # Self-consistent: exact thrust 0.055 % above the small-angle one, well inside 0.2 %.
    exact, small = solve(THETA, n=400), solve(THETA, n=400, small_angle=True)
    rel = exact.thrust / small.thrust - 1
    assert 0 < rel < 2e-3
    np.testing.assert_allclose(rel, 5.5e-4, rtol=0.05)


@pytest.mark.parametrize("small_angle", [False, True])
def test_zero_collective_gives_zero_thrust_and_inflow(small_angle):
    sol = solve(0.0, n=60, small_angle=small_angle)
    assert sol.lambda_i == 0.0
    assert sol.thrust == 0.0
    assert sol.iterations <= 2


@settings(max_examples=25, deadline=None)
@given(
    st.floats(min_value=0.0, max_value=np.deg2rad(10.0)),
    st.floats(min_value=np.deg2rad(0.05), max_value=np.deg2rad(3.0)),
)
def test_thrust_rises_with_collective(theta, dtheta):
    aero = AeroSpec(lift_slope=A_SLOPE, drag_coefficient=0.01)
    lo, hi = solve(theta, n=40, aero=aero), solve(theta + dtheta, n=40, aero=aero)
    assert hi.thrust > lo.thrust
    assert hi.lambda_i > lo.lambda_i


def test_station_velocities_to_w_angles():
    rng = np.random.default_rng(3)
    n = 30
    v_in, v_out = rng.uniform(2, 50, n), rng.normal(0, 2, n)
    theta, u_i = rng.uniform(-0.2, 0.3, n), rng.uniform(0, 3, n)
    w = station_velocities_to_w(v_in, v_out, theta, u_i)
    u = u_i + v_out
    assert w.shape == (n, 3) and np.all(w[:, 0] == 0)
    # A rotation: the relative speed is unchanged.
    np.testing.assert_allclose(np.hypot(w[:, 1], w[:, 2]), np.hypot(v_in, u), rtol=1e-14)
    # alpha = theta - phi with phi = atan(u / v_in) (seed Section 4).
    np.testing.assert_allclose(
        np.arctan2(w[:, 2], -w[:, 1]), theta - np.arctan2(u, v_in), rtol=0, atol=1e-14
    )


def test_exact_station_loads_resolve_lift_and_drag_into_hub_axes():
    """T' = L' cos(phi) - D' sin(phi), in-plane = -(L' sin(phi) + D' cos(phi))."""
    aero = AeroSpec(lift_slope=A_SLOPE, drag_coefficient=0.012)
    r = stations(25)
    v_out = 0.3 * np.sin(r)
    lam = 0.025
    ld = station_loads(r, OMEGA * r, v_out, THETA, lam, OMEGA, R, CHORD, RHO, aero)
    u = lam * OMEGA * R + v_out
    phi = np.arctan2(u, OMEGA * r)
    q_c = 0.5 * RHO * CHORD * ((OMEGA * r) ** 2 + u**2)
    np.testing.assert_allclose(ld.phi, phi, rtol=1e-14)
    np.testing.assert_allclose(ld.alpha, THETA - phi, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ld.lift_per_length, q_c * A_SLOPE * (THETA - phi), rtol=1e-12)
    np.testing.assert_allclose(ld.drag_per_length, q_c * 0.012, rtol=1e-12)
    np.testing.assert_allclose(
        ld.thrust_per_length,
        ld.lift_per_length * np.cos(phi) - ld.drag_per_length * np.sin(phi),
        rtol=1e-12,
        atol=1e-10,
    )
    np.testing.assert_allclose(
        ld.inplane_force_per_length,
        -(ld.lift_per_length * np.sin(phi) + ld.drag_per_length * np.cos(phi)),
        rtol=1e-12,
        atol=1e-10,
    )


@pytest.mark.parametrize("small_angle", [False, True])
def test_thrust_derivative_matches_central_differences(small_angle):
    aero = AeroSpec(lift_slope=A_SLOPE, drag_coefficient=0.01)
    r = stations(50)
    args = (r, OMEGA * r, np.zeros(50), THETA)
    rest = (OMEGA, R, CHORD, RHO, aero, NB, small_angle)
    lam, h = 0.02, 1e-6
    _, dt = station_thrust(*args, lam, *rest)
    tp, _ = station_thrust(*args, lam + h, *rest)
    tm, _ = station_thrust(*args, lam - h, *rest)
    np.testing.assert_allclose(dt, (tp - tm) / (2 * h), rtol=1e-6, atol=0)


def test_station_thrust_is_blades_times_trapezoid():
    r = np.array([R0, 2.0, 3.5, 6.0, R])  # uneven stations are fine
    ld = station_loads(r, OMEGA * r, 0 * r, THETA, 0.02, OMEGA, R, CHORD, RHO, AERO)
    t, _ = station_thrust(r, OMEGA * r, 0 * r, THETA, 0.02, OMEGA, R, CHORD, RHO, AERO, NB)
    np.testing.assert_allclose(t, NB * np.trapezoid(ld.thrust_per_length, r), rtol=1e-15)


def _paper_rotor() -> RotorSpec:
    length = R - R0
    two = np.ones(2)
    blade = BladeSpec(
        length=length,
        span=np.array([0.0, length]),
        mass_per_length=two * 82.76 / length,
        chord=two * CHORD,
        EA=two * 5.69e8,
        GAy=two * 1e8,
        GAz=two * 1e8,
        GJ=two * 8.4e5,
        EIyy=two * 4e5,
        EIzz=two * 4e5,
        inertia_x=two,
        inertia_y=two,
        inertia_z=two,
    )
    return RotorSpec(
        n_blades=NB,
        root_radius=R0,
        radius=R,
        hinges=(),
        blade=blade,
        omega=OMEGA,
        collective=THETA,
        gravity=9.81,
        air_density=RHO,
    )


def test_rigid_hover_of_the_paper_rotor():
    sol, loads = rigid_hover(_paper_rotor(), AERO, n_stations=200)
    ref = solve(THETA, n=200)
    assert sol.lambda_i == ref.lambda_i and sol.thrust == ref.thrust
    np.testing.assert_allclose(
        NB * np.trapezoid(loads.thrust_per_length, loads.r), sol.thrust, rtol=1e-12
    )
    # Against the closed form (small-angle) within the O(phi^2) gap of the test above.
    t_cf, lam_cf = solve_hover_closed_form(NB, RHO, OMEGA, CHORD, A_SLOPE, THETA, R0, R)
    np.testing.assert_allclose(sol.thrust, t_cf, rtol=1e-3)
    np.testing.assert_allclose(sol.lambda_i, lam_cf, rtol=1e-3)
