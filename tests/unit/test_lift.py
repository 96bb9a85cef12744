"""Lift reconstruction: oracle = the station model on exact rigid kinematics; the band
against Monte Carlo sampling of the velocity covariance."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.aero.bemt import rigid_hover
from rotorid.config import load_problem
from rotorid.lift import fit_matrix, last_revolution_mean, reconstruct_lift
from tests.conftest import ROOT


@pytest.fixture(scope="module")
def problem():
    return load_problem(ROOT / "configs" / "paper.yaml")


def _rigid_velocities(rotor, r_bodies, n_t, beta_dot=0.0, e=0.289):
    v = np.zeros((n_t, rotor.n_blades, r_bodies.size, 3))
    v[..., 1] = rotor.omega * r_bodies
    v[..., 2] = beta_dot * (r_bodies - e)
    return v


def test_fit_is_exact_on_straight_lines():
    rb = np.array([1.0, 2.5, 4.0, 6.0])
    rs = np.linspace(0.5, 7.0, 9)
    A = fit_matrix(rb, rs)
    np.testing.assert_allclose(A @ (3.0 - 0.7 * rb), 3.0 - 0.7 * rs, rtol=1e-12, atol=1e-12)


def test_rigid_kinematics_give_the_station_model(problem):
    """Velocities exactly Omega r (a rigid, unflapped rotor): the reconstruction must equal
    the station model's self-consistent hover distribution at the same stations."""
    rotor, aero = problem.rotor, problem.aero
    n_s = 40
    r_b = rotor.root_radius + (np.arange(4) + 0.5) * rotor.blade.length / 4
    rec = reconstruct_lift(rotor, aero, r_b, _rigid_velocities(rotor, r_b, 3), n_stations=n_s)
    sol, loads = rigid_hover(rotor, aero, n_stations=n_s)
    np.testing.assert_allclose(rec.r, loads.r, rtol=1e-14)
    np.testing.assert_allclose(rec.lambda_i, sol.lambda_i, rtol=1e-9)
    np.testing.assert_allclose(rec.thrust, sol.thrust, rtol=1e-9)
    for b in range(rotor.n_blades):
        np.testing.assert_allclose(rec.lift[1, b], loads.lift_per_length, rtol=1e-9, atol=1e-9)


def test_upward_flapping_lowers_lift(problem):
    """A blade flapping up sees the air coming more from above: lower angle of attack on the
    outer span (near the root the self-consistent inflow, lower with less thrust, wins)."""
    rotor, aero = problem.rotor, problem.aero
    r_b = rotor.root_radius + (np.arange(4) + 0.5) * rotor.blade.length / 4
    still = reconstruct_lift(rotor, aero, r_b, _rigid_velocities(rotor, r_b, 1))
    up = reconstruct_lift(rotor, aero, r_b, _rigid_velocities(rotor, r_b, 1, beta_dot=0.05))
    outer = up.r > 0.5 * rotor.radius
    assert np.all(up.lift[0][:, outer] < still.lift[0][:, outer])
    assert up.thrust[0] < still.thrust[0]


def test_band_matches_monte_carlo(problem):
    """The linearised 1-sigma band equals the spread of reconstructions from velocity samples
    drawn from the same covariance (small covariance: linearisation is accurate; 5000
    samples give ~2% sampling error on a standard deviation, tolerance 6%)."""
    rotor, aero = problem.rotor, problem.aero
    rng = np.random.default_rng(1)
    n_b = 4
    r_b = rotor.root_radius + (np.arange(n_b) + 0.5) * rotor.blade.length / n_b
    L = rng.normal(size=(2 * n_b, 2 * n_b)) * 0.05
    cov_blade = L @ L.T + 0.01 * np.eye(2 * n_b)
    cov = np.broadcast_to(cov_blade, (1, rotor.n_blades, 2 * n_b, 2 * n_b))
    v0 = _rigid_velocities(rotor, r_b, 1)
    rec = reconstruct_lift(rotor, aero, r_b, v0, cov, n_stations=12)
    n_mc = 5000
    chol = np.linalg.cholesky(cov_blade)
    samples = np.repeat(v0, n_mc, axis=0)
    for b in range(rotor.n_blades):
        d = rng.normal(size=(n_mc, 2 * n_b)) @ chol.T
        samples[:, b, :, 1] += d[:, :n_b]
        samples[:, b, :, 2] += d[:, n_b:]
    mc = reconstruct_lift(rotor, aero, r_b, samples, n_stations=12)
    np.testing.assert_allclose(mc.lift.std(axis=0), rec.lift_std[0], rtol=0.06)


def test_last_revolution_mean():
    om = 2 * np.pi
    t = np.linspace(0.0, 3.0, 3001)
    x = 2.0 + np.sin(om * t)[:, None] * np.array([1.0, 3.0])
    np.testing.assert_allclose(last_revolution_mean(t, x, om), [2.0, 2.0], atol=1e-6)


def test_load_schedule_scales_loads_and_the_inflow_balances_the_ramped_thrust(problem):
    """With a known load schedule s(t) (the config's C1 aero ramp), every step must be the
    hover state of the ramped rotor: lambda solves 2 lambda^2 = s T(lambda) / (rho A (Omega
    R)^2) (seed eq. 18 in hover) and dL = s f(lambda). Oracle: brentq on that scalar
    equation with the rigid-blade station loads; s = 0 gives exactly no load and no inflow."""
    from scipy.optimize import brentq

    from rotorid.aero.bemt import station_loads
    from rotorid.spec import c1_ramp

    rotor, aero = problem.rotor, problem.aero
    n_s, n_b = 30, 4
    r_b = rotor.root_radius + (np.arange(n_b) + 0.5) * rotor.blade.length / n_b
    t = np.array([0.0, 0.05, 0.3, 0.7, 1.0, 1.5])
    s = c1_ramp(t, 1.0)
    v = _rigid_velocities(rotor, r_b, t.size)
    cov = np.broadcast_to(1e-4 * np.eye(2 * n_b), (t.size, rotor.n_blades, 2 * n_b, 2 * n_b))
    rec = reconstruct_lift(rotor, aero, r_b, v, cov, n_stations=n_s, load_scale=s)
    full = reconstruct_lift(rotor, aero, r_b, v, cov, n_stations=n_s)

    r = rec.r
    chord = rotor.blade.at("chord", r - rotor.root_radius)
    w = np.zeros_like(r)
    w[:-1] += 0.5 * np.diff(r)
    w[1:] += 0.5 * np.diff(r)
    area_scale = rotor.air_density * rotor.disk_area * (rotor.omega * rotor.radius) ** 2

    def loads(lam):
        return station_loads(r, rotor.omega * r, np.zeros_like(r), rotor.collective, lam,
                             rotor.omega, rotor.radius, chord, rotor.air_density, aero)

    for k, sk in enumerate(s):
        if sk == 0.0:
            assert rec.lambda_i[k] == 0.0 and rec.thrust[k] == 0.0
            np.testing.assert_array_equal(rec.lift[k], 0.0)
            np.testing.assert_array_equal(rec.lift_std[k], 0.0)
            continue
        lam = brentq(lambda x, sk=sk: 2 * x * abs(x)
                     - sk * rotor.n_blades * (w @ loads(x).thrust_per_length) / area_scale,
                     1e-9, 0.2, xtol=1e-15)
        # Newton to 1e-12 in lambda vs brentq to 1e-15: 1e-8 relative is far above both.
        np.testing.assert_allclose(rec.lambda_i[k], lam, rtol=1e-8, atol=1e-12)
        for b in range(rotor.n_blades):
            np.testing.assert_allclose(rec.lift[k, b], sk * loads(lam).lift_per_length,
                                       rtol=1e-8, atol=1e-9)
        assert np.all(np.isfinite(rec.lift_std[k]))
    # Fully loaded steps are the unscheduled reconstruction, bit for bit.
    np.testing.assert_array_equal(rec.lift[s == 1.0], full.lift[s == 1.0])
    np.testing.assert_array_equal(rec.thrust[s == 1.0], full.thrust[s == 1.0])
    with pytest.raises(ValueError, match="load_scale"):
        reconstruct_lift(rotor, aero, r_b, v, n_stations=n_s, load_scale=s[:-1])
