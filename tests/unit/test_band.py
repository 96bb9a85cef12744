"""Bands with model error (rotorid/band.py, issue 15).

Oracles: chi-square samples for the NIS factor; the closed-form section speed of a rigid
lagged blade for the rotor-plane term; rigid rotation for the kinematic term; the nominal
Gaussian levels for the calibrated band on many independent draws; the exact integral of
a polynomial lift for the body integration.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import norm

from rotorid.band import (
    body_edges,
    body_integrated_lift,
    input_model_error,
    moving_mean,
    nis_variance_factor,
    reconstruct_with_band,
    rotating_positions,
    velocity_model_error,
)
from rotorid.config import load_problem
from tests.conftest import ROOT


@pytest.fixture(scope="module")
def problem():
    return load_problem(ROOT / "configs" / "paper.yaml")


def test_nis_factor_recovers_the_underestimation_and_leaves_a_consistent_filter():
    rng = np.random.default_rng(15)
    dof = 10
    consistent = rng.chisquare(dof, 20000)
    assert nis_variance_factor(consistent, dof) == 1.0 or \
        nis_variance_factor(consistent, dof) == pytest.approx(1.0, abs=0.01)
    for c in (1.7, 3.0):
        # an innovation covariance c times larger than the filter thinks: NIS ~ c chi2(dof);
        # 10000 samples in the tail: the mean's relative std is sqrt(2/(dof n)) = 0.45 %
        assert nis_variance_factor(c * consistent, dof) == pytest.approx(c, rel=0.02)
    # only the tail counts: a start-up transient of huge NIS is left out
    nis = np.concatenate([np.full(20000, 1e3), consistent])
    assert nis_variance_factor(nis, dof) == pytest.approx(1.0, abs=0.01)
    assert nis_variance_factor(np.full(10, np.nan), dof) == 1.0


def test_moving_mean_is_the_windowed_mean():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(50, 3))
    out = moving_mean(x, 7)
    for i in (3, 20, 46):
        np.testing.assert_allclose(out[i], x[i - 3:i + 4].mean(axis=0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[0], x[:7].mean(axis=0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[-1], x[-7:].mean(axis=0), rtol=1e-12, atol=1e-12)


def _lagged_blade(omega, e, rho, zeta, n_t=4, n_bl=2, speed=1.0):
    """Rigid blade lagged by ``zeta`` about a hinge at ``e``: rotating-frame body positions
    and velocities (the velocity states scaled by ``speed``), shapes (n_t, n_bl, n_b, 3)."""
    p = np.zeros((n_t, n_bl, rho.size, 3))
    p[..., 0] = e + rho * np.cos(zeta)
    p[..., 1] = rho * np.sin(zeta)
    v = np.zeros_like(p)
    v[..., 0] = -omega * p[..., 1] * speed
    v[..., 1] = omega * p[..., 0] * speed
    return p, v


def test_section_frame_term_is_the_closed_form_of_a_lagged_blade():
    """Section speed of a rigid blade lagged by zeta (normal to its own span):
    Omega (rho + e cos zeta); the seed's i2 component: Omega (e + rho cos zeta)."""
    om, e, zeta = 6.0, 0.27, np.radians(6.0)
    rho = np.array([1.0, 2.5, 4.0, 5.5])
    p, v = _lagged_blade(om, e, rho, zeta)
    d = velocity_model_error(p, v, om, window=3)
    n_b = rho.size
    expected = om * (rho + e * np.cos(zeta)) - om * (e + rho * np.cos(zeta))
    np.testing.assert_allclose(d["section_frame"][..., :n_b],
                               np.broadcast_to(expected, (4, 2, n_b)), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(d["section_frame"][..., n_b:], 0.0, atol=1e-12)
    # rigid rotation at exactly Omega: the kinematics are consistent
    np.testing.assert_allclose(d["kinematics"], 0.0, atol=1e-12)


def test_kinematic_term_is_the_velocity_deficit():
    om, e = 6.0, 0.27
    rho = np.array([1.0, 2.5, 4.0, 5.5])
    p, v = _lagged_blade(om, e, rho, 0.0, speed=0.997)  # velocity states 0.3 % slow
    d = velocity_model_error(p, v, om, window=3)
    np.testing.assert_allclose(d["kinematics"][..., :4],
                               np.broadcast_to(0.003 * om * (e + rho), (4, 2, 4)), rtol=1e-9)
    np.testing.assert_allclose(d["section_frame"], 0.0, atol=1e-12)


def test_rotating_positions_undo_the_azimuth():
    psi = np.array([0.0, 0.7, 2.0])
    r = np.array([1.0, 3.0])
    n_bl = 3
    pf = np.zeros((3, n_bl, 2, 3))
    for b in range(n_bl):
        a = psi + 2 * np.pi * b / n_bl
        pf[:, b, :, 0] = np.cos(a)[:, None] * r
        pf[:, b, :, 1] = np.sin(a)[:, None] * r
        pf[:, b, :, 2] = 0.1
    pr = rotating_positions(pf, psi)
    np.testing.assert_allclose(pr[..., 0], np.broadcast_to(r, (3, n_bl, 2)), atol=1e-12)
    np.testing.assert_allclose(pr[..., 1:], np.broadcast_to([0.0, 0.1], (3, n_bl, 2, 2)),
                               atol=1e-12)


def test_body_integration_is_exact_for_a_piecewise_linear_lift():
    r = np.linspace(0.4, 7.4, 71)
    lift = 3.0 * r + 1.0
    edges = body_edges(np.array([1.275, 2.975, 4.675, 6.375]), 0.425, 7.4)
    np.testing.assert_allclose(edges, [0.425, 2.125, 3.825, 5.525, 7.4], rtol=1e-12)
    got = body_integrated_lift(r, lift[None], edges)[0]
    a, b = np.clip(edges[:-1], r[0], None), edges[1:]
    # the lift is extrapolated flat below r[0] (0.425 < 0.4 is false here: inside)
    exact = 1.5 * (b**2 - a**2) + (b - a)
    exact[0] += (a[0] - edges[0]) * lift[0]
    np.testing.assert_allclose(got, exact, rtol=1e-12)


def test_input_error_is_the_moving_rms_of_the_discrepancy():
    t = np.arange(400)
    p = (100.0 + 10.0 * np.sin(2 * np.pi * t / 100))[:, None, None]
    body = np.full_like(p, 100.0)
    s = input_model_error(p, body, 100)
    np.testing.assert_allclose(s[150:250], 10.0 / np.sqrt(2), rtol=1e-9)


def test_calibrated_band_holds_its_nominal_levels_on_many_draws(problem):
    """The filter thinks its velocity error has covariance C, the actual one is 2.5 C and
    its NIS says so. On 20 seeds x 100 steps of independent draws, the NIS-calibrated lift
    band holds the true lift at 50/90/95 % of (step, blade, station) within 3 points; the
    uncalibrated one does not."""
    rotor, aero = problem.rotor, problem.aero
    lift_spec = replace(problem.lift, n_stations=12, band_model_error=False)
    n_t, n_bl, n_b = 100, rotor.n_blades, 4
    r_b = rotor.root_radius + (np.arange(n_b) + 0.5) * rotor.blade.length / n_b
    t = np.arange(n_t) * 1e-3
    v_true = np.zeros((n_t, n_bl, n_b, 3))
    v_true[..., 1] = rotor.omega * r_b
    sd = np.concatenate([np.full(n_b, 0.05), np.full(n_b, 0.02)])  # m/s, i2 then i3
    C = np.broadcast_to(np.diag(sd**2), (n_t, n_bl, 2 * n_b, 2 * n_b))
    truth = reconstruct_with_band(
        rotor, aero, lift_spec, t, r_b, np.zeros_like(v_true), t * rotor.omega, v_true, C,
        np.zeros((n_t, n_bl, 1)), np.ones((n_t, n_bl, 1, 1)), [2], np.full(n_t, 8.0), 8,
    ).lift.lift
    c = 2.5
    inside = {True: {q: [] for q in (50, 90, 95)}, False: {q: [] for q in (50, 90, 95)}}
    for seed in range(20):
        rng = np.random.default_rng(seed)
        noise = np.sqrt(c) * sd * rng.standard_normal((n_t, n_bl, 2 * n_b))
        v = v_true.copy()
        v[..., 1] += noise[..., :n_b]
        v[..., 2] += noise[..., n_b:]
        nis = c * rng.chisquare(8, n_t)
        for calibrate in (True, False):
            res = reconstruct_with_band(
                rotor, aero, replace(lift_spec, band_nis_calibration=calibrate), t, r_b,
                np.zeros_like(v), t * rotor.omega, v, C, np.zeros((n_t, n_bl, 1)),
                np.ones((n_t, n_bl, 1, 1)), [2], nis, 8,
            )
            err = np.abs(res.lift.lift - truth)
            for q in (50, 90, 95):
                z = norm.ppf(0.5 + q / 200)
                inside[calibrate][q].append(np.mean(err <= z * res.lift.lift_std))
    for q in (50, 90, 95):
        assert np.mean(inside[True][q]) == pytest.approx(q / 100, abs=0.03), q
        assert np.mean(inside[False][q]) < q / 100 - 0.1, q


def test_lag_balance_of_a_uniform_drag_is_the_closed_form(problem):
    """Uniform in-plane force f0 on a uniform blade (stations root to tip): the aerodynamic
    and centrifugal moments about the lag hinge share int (r - e) dr, so
    sin(zeta) = f0 / (Omega^2 e m')."""
    rotor = problem.rotor
    r = np.linspace(rotor.root_radius, rotor.radius, 200)
    e = next(h.offset for h in rotor.hinges if h.kind == "lag")
    m = rotor.blade.at("mass_per_length", 0.0)
    f0 = -8.0  # N/m, drag-like (opposing the rotation): the blade lags
    zeta = rotor_band_lag(rotor, r, np.full((3, 2, r.size), f0))
    np.testing.assert_allclose(zeta, np.arcsin(f0 / (rotor.omega**2 * e * m)), rtol=1e-6)
    assert np.all(zeta < 0)


def rotor_band_lag(rotor, r, f):
    from rotorid.band import lag_balance_angle

    return lag_balance_angle(rotor, r, f)


def test_flap_balance_sees_a_rigid_rotation_and_the_droop(problem):
    """No lift, no deflection: the blade should droop by g int m (r-e) / (Omega^2 int m r
    (r-e)) (closed-form integrals of a uniform blade), so the estimate sits that much too
    high; a rigid rotation delta of the estimated deflection adds delta (40 bodies:
    the sum over the bodies equals the integral to 1e-3)."""
    from rotorid.band import flap_balance_error

    rotor = problem.rotor
    e = next(h.offset for h in rotor.hinges if h.kind == "flap")
    a, b = rotor.root_radius, rotor.radius
    n_b = 40
    r_b = a + (np.arange(n_b) + 0.5) * (b - a) / n_b
    r = np.linspace(a, b, 50)
    G = ((b - e) ** 2 - (a - e) ** 2) / 2
    J = (b**3 - a**3) / 3 - e * (b**2 - a**2) / 2
    droop = rotor.gravity * G / (rotor.omega**2 * J)
    zero = flap_balance_error(rotor, r, np.zeros((1, r.size)), r_b, np.zeros((1, n_b)))
    np.testing.assert_allclose(zero, droop, rtol=1e-3)
    delta = np.radians(0.5)
    tilted = flap_balance_error(rotor, r, np.zeros((1, r.size)), r_b,
                                delta * (r_b - e)[None, :])
    np.testing.assert_allclose(tilted - zero, delta, rtol=1e-3)


def test_autocorrelation_time_of_an_ar1_process():
    """AR(1) x_k = a x_{k-1} + w_k: tau = (1 + a) / (1 - a) (white noise: 1)."""
    from rotorid.band import integrated_autocorrelation_time

    rng = np.random.default_rng(7)
    n, a = 40000, 0.8
    w = rng.standard_normal((n, 3))
    x = np.empty_like(w)
    x[0] = w[0]
    for k in range(1, n):
        x[k] = a * x[k - 1] + w[k]
    np.testing.assert_allclose(integrated_autocorrelation_time(x), (1 + a) / (1 - a), rtol=0.1)
    np.testing.assert_allclose(integrated_autocorrelation_time(w), 1.0, atol=0.1)


def test_nis_factor_below_one_only_as_far_as_the_record_supports():
    """A pessimistic filter (NIS ~ 0.3 chi2(n_y)): with 10000 independent tail samples the
    factor is 0.3 to within its 95 % upper bound (0.3 z sqrt(2 / (n_y n)) = 0.002); a
    short record, or the same samples strongly correlated in time, keeps it nearer 1."""
    rng = np.random.default_rng(8)
    dof = 10
    long = 0.3 * rng.chisquare(dof, 20000)
    k = nis_variance_factor(long, dof)
    assert 0.3 <= k <= 0.3 * (1 + 1.645 * np.sqrt(2 / (dof * 10000))) + 0.003
    short = nis_variance_factor(long[:6], dof)  # 3 tail samples: not enough
    assert short == 1.0
    # each value repeated 200 times: the same mean, 200 x fewer independent samples
    correlated = np.repeat(long[:400], 200)
    kc = nis_variance_factor(correlated, dof)
    assert k < kc <= 1.0
    assert kc > 0.3 + 1.645 * 0.3 * np.sqrt(2 / (dof * 200)) * 0.7


def test_model_error_covariance_keeps_each_bodys_block_only():
    """Uncorrelated bodies: the covariance is sum_j d_j d_j^T with every cross-body entry
    zeroed (an explicit oracle, element by element), the i2-i3 pair of a body kept."""
    from rotorid.band import model_error_covariance

    rng = np.random.default_rng(3)
    n_b = 3
    d = {"a": rng.normal(size=(5, 2, 2 * n_b)), "b": rng.normal(size=(5, 2, 2 * n_b))}
    full = model_error_covariance(d)
    np.testing.assert_allclose(full, sum(x[..., :, None] * x[..., None, :] for x in d.values()),
                               rtol=1e-14, atol=0)
    blk = model_error_covariance(d, n_bodies=n_b)
    for i in range(2 * n_b):
        for j in range(2 * n_b):
            same = i % n_b == j % n_b
            np.testing.assert_array_equal(blk[..., i, j], full[..., i, j] if same else 0.0)
    with pytest.raises(ValueError, match="4 bodies"):
        model_error_covariance(d, n_bodies=4)


# ----------------------------------------------------------------------------- forward flight


def test_turning_about_the_lag_hinge_keeps_a_rigid_rotation(problem):
    """A straight blade at lag angle z0 turning with the hub (absolute velocity
    Omega e_z x x on the rotating axes) turned by dz about the hinge is the straight blade
    at z0 + dz, still turning with the hub (closed form)."""
    from rotorid.band import rotate_about_lag_hinge

    om, e = 6.0, 0.3
    r = np.linspace(1.0, 7.0, 4)
    z0 = np.array([[-0.1, 0.05]])  # (n_t = 1, n_bl = 2)
    dz = np.array([[0.12, -0.03]])

    def blade(z):
        x = np.stack([e + (r - e)[None, None] * np.cos(z)[..., None],
                      (r - e)[None, None] * np.sin(z)[..., None],
                      np.full((1, 2, r.size), 0.02)], axis=-1)
        v = np.stack([-om * x[..., 1], om * x[..., 0], np.zeros_like(x[..., 0])], axis=-1)
        return x, v

    x, v = blade(z0)
    x2, v2 = rotate_about_lag_hinge(x, v, dz, e, om)
    xe, ve = blade(z0 + dz)
    np.testing.assert_allclose(x2, xe, atol=1e-12)
    np.testing.assert_allclose(v2, ve, atol=1e-12)


def test_lag_dynamics_are_the_closed_forms_of_a_rigid_lagging_blade(problem):
    """Uniform blade, uniform in-plane force f0 plus a 1/rev part f1 cos(Omega t): the
    lag angle tends to M0 / (Omega^2 e S) (the small-angle lag_balance_angle) plus the
    1/rev response of I z'' + c z' + K z = M1 cos(Omega t), amplitude
    M1 / |K - I Omega^2 + i c Omega|, with I = m int (r - e)^2, S = m int (r - e)."""
    from rotorid.band import lag_balance_angle, lag_dynamics

    rotor = problem.rotor
    om = rotor.omega
    hinge = next(h for h in rotor.hinges if h.kind == "lag")
    e, c = hinge.offset, hinge.damping
    m = float(rotor.blade.at("mass_per_length", 0.0))
    r0, R = rotor.root_radius, rotor.radius
    inertia = m * ((R - e) ** 3 - (r0 - e) ** 3) / 3.0
    first = m * ((R - e) ** 2 - (r0 - e) ** 2) / 2.0
    K = om**2 * e * first
    r = np.linspace(r0, R, 200)
    t = np.arange(0.0, 40.0, 2e-3)  # 40 revolutions: the slow lag mode (about 2 s) settles
    f0, f1 = -0.5, 0.4  # N/m
    f = (f0 + f1 * np.cos(om * t))[:, None, None] * np.ones((1, 1, r.size))
    lever = ((R - e) ** 2 - (r0 - e) ** 2) / 2.0  # int (r - e) dr
    zeta, rate = lag_dynamics(rotor, t, r, f, np.array([3.0]), np.zeros((t.size, 1, 1)),
                              np.zeros((t.size, 1, 1)))
    late = t > t[-1] - 2.0 * np.pi / om
    closed = (f0 * lever / K
              + np.real(f1 * lever / (K - inertia * om**2 + 1j * c * om)
                        * np.exp(1j * om * t[late])))
    np.testing.assert_allclose(zeta[late, 0], closed, rtol=0, atol=2e-3 * np.max(np.abs(closed)))
    np.testing.assert_allclose(rate[late, 0], np.gradient(closed, t[late]), rtol=0,
                               atol=5e-3 * np.max(np.abs(np.gradient(closed, t[late]))))
    steady = lag_balance_angle(rotor, r, np.full((1, r.size), f0))
    assert float(steady[0]) == pytest.approx(f0 * lever / K, rel=1e-4)


@pytest.fixture(scope="module")
def forward_problem():
    return load_problem(ROOT / "configs" / "forward.yaml")


def _rigid_blade(rotor, r_b, n_t, zeta, beta):
    """A straight rigid blade on its hinges at (zeta, beta) turning with the hub:
    positions and absolute velocities (n_t, n_bl, n_b, 3) on the hub-rotating axes."""
    from rotorid.band import turn_about_hinges

    off = {h.kind: h.offset for h in rotor.hinges}
    n_bl = rotor.n_blades
    x = np.zeros((n_t, n_bl, r_b.size, 3))
    x[..., 0] = r_b
    v = np.zeros_like(x)
    v[..., 1] = rotor.omega * r_b
    shape = (n_t, n_bl)
    return turn_about_hinges(x, v, np.broadcast_to(zeta, shape), np.broadcast_to(beta, shape),
                             off["lag"], off["flap"], rotor.omega)


def test_forward_band_holds_hinge_angles_the_sensors_do_not_see(forward_problem):
    """Forward flight (mu = 0.2, Drees): the truth is a rigid blade in its own lag and flap
    balance; the estimate has its lag angle 6 deg and its flap angle 1.5 deg off (what a
    layout without in-plane sensors gives, docs/results.md) plus velocity noise that the
    filter's covariance knows. Over the last revolution, every blade and station, on 8
    seeds, the 95 % band holds the truth's lift at >= 0.90 and is sharp (<= 3); without the
    hinges (no balance alternative) it holds it at < 0.5; hinge angles near the truth's
    (a right user model) give a band a fraction as wide."""
    from rotorid.band import flap_balance_error, lag_balance_angle
    from rotorid.lift import FlightInputs, reconstruct_lift

    pb = forward_problem
    rotor, aero = pb.rotor, pb.aero
    lift_spec = replace(pb.lift, n_stations=16)
    n_b, dt = 4, 0.02
    t = np.arange(0.0, 12.0, dt)  # the lag's slow mode (2.3 s) settles from rest
    n_t, n_bl = t.size, rotor.n_blades
    r_b = rotor.root_radius + (np.arange(n_b) + 0.5) * rotor.blade.length / n_b
    psi = rotor.omega * t
    controls = np.tile([rotor.collective, rotor.cyclic_cos, rotor.cyclic_sin], (n_t, 1))
    C = np.broadcast_to(np.diag(np.full(2 * n_b, 0.02**2)), (n_t, n_bl, 2 * n_b, 2 * n_b))

    def lift_of(x, v, cov=None):
        return reconstruct_lift(rotor, aero, r_b, v, cov, lift_spec.n_stations, None,
                                flight=FlightInputs(t, psi, controls, x))

    zeta, beta = 0.0, 0.0
    for _ in range(3):  # the truth in its own balance (a fixed point)
        x, v = _rigid_blade(rotor, r_b, n_t, zeta, beta)
        rec = lift_of(x, v)
        zeta = float(np.mean(lag_balance_angle(rotor, rec.r, rec.inplane_force)))
        beta -= float(np.mean(flap_balance_error(rotor, rec.r, rec.lift, r_b, x[..., 2])))
    x, v = _rigid_blade(rotor, r_b, n_t, zeta, beta)
    truth = lift_of(x, v).lift
    last = t > t[-1] - 2.0 * np.pi / rotor.omega
    psi_b = psi[:, None] + 2.0 * np.pi * np.arange(n_bl) / n_bl
    c, s = np.cos(psi_b)[..., None], np.sin(psi_b)[..., None]

    def to_fixed(xr):
        return np.stack([c * xr[..., 0] - s * xr[..., 1], s * xr[..., 0] + c * xr[..., 1],
                         xr[..., 2]], axis=-1)

    def band(dzeta, seed, hinges=True, dbeta=0.0261799387799):  # 1.5 deg
        rng = np.random.default_rng(seed)
        xe, ve = _rigid_blade(rotor, r_b, n_t, zeta + dzeta, beta + dbeta)
        noise = 0.02 * rng.standard_normal((n_t, n_bl, 2 * n_b))
        ve = ve.copy()
        ve[..., 1] += noise[..., :n_b]
        ve[..., 2] += noise[..., n_b:]
        ang = np.stack([np.full((n_t, n_bl), zeta + dzeta),
                        np.full((n_t, n_bl), beta + dbeta)], axis=-1)
        res = reconstruct_with_band(
            rotor, aero, lift_spec, t, r_b, to_fixed(xe), psi, ve, C, np.zeros((n_t, n_bl, 1)),
            np.ones((n_t, n_bl, 1, 1)), [2], rng.chisquare(8 * n_bl, n_t), 8 * n_bl,
            hinge_angles_std=np.full((n_t, n_bl, 2), 1e-3),
            hinge_angles=ang if hinges else None, hinge_names=("lag", "flap"),
            controls=controls)
        err = (res.lift.lift - truth)[last]
        sd = res.lift.lift_std[last]
        return (float(np.mean(np.abs(err) <= 1.96 * sd)),
                1.96 * float(np.mean(sd)) / float(np.sqrt(np.mean(err**2))), float(np.mean(sd)))

    runs = [band(np.radians(-6.0), seed) for seed in range(8)]
    cover, sharp, width = np.mean(runs, axis=0)
    assert cover >= 0.90
    assert sharp <= 3.0
    assert band(np.radians(-6.0), 0, hinges=False)[0] < 0.5
    # the estimate's hinge angles near the truth's: a band a fraction as wide
    assert band(np.radians(-0.5), 0, dbeta=np.radians(0.1))[2] < 0.3 * width
