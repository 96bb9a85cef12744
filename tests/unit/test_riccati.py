"""Steady and periodic Kalman gains by Riccati doubling (``estimation/riccati.py``):
against scipy's DARE solver and the textbook Kalman recursion run to its limit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import linalg

from rotorid.config import load_problem
from rotorid.estimation import riccati as rc
from rotorid.estimation.rotor_filter import BladeFilterModel, TimeBase, _covariances
from rotorid.multibody.integrator import Excitation
from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state
from tests.conftest import ROOT


def _system(rng, n=7, m=2, rho=1.02):
    F = rng.standard_normal((n, n))
    F *= rho / np.abs(np.linalg.eigvals(F)).max()  # one unstable mode: the DARE matters
    F[:, -1] = 0.0  # a memoryless state (the DAE's multipliers): F singular
    H = rng.standard_normal((m, n))
    Q = np.abs(rng.standard_normal(n)) * np.logspace(-4, 0, n)
    R = np.array([0.1, 0.3])[:m]
    return F, H, Q, R


def test_composition_is_the_two_steps_in_turn():
    rng = np.random.default_rng(1)
    F, H, Q, R = _system(rng)
    m1 = rc.RiccatiMap.step(F, H, Q, R)
    m2 = rc.RiccatiMap.step(0.7 * F, 2.0 * H, 3.0 * Q, R[::-1])
    P = np.cov(rng.standard_normal((7, 20)))
    ref = m2(m1(P))
    # round-off of a few 7x7 solves on O(1) entries
    np.testing.assert_allclose(rc.compose(m1, m2)(P), ref, rtol=1e-10, atol=1e-12)


def test_steady_gain_equals_scipy_dare_and_the_kalman_limit():
    """The doubling's prior is scipy's DARE solution and the limit of a long run of the
    Joseph-form recursion; K, S and P+ are its update."""
    rng = np.random.default_rng(2)
    F, H, Q, R = _system(rng)
    g = rc.steady_gain(F, H, Q, R)
    X = linalg.solve_discrete_are(F.T, H.T, np.diag(Q), np.diag(R))
    scale = np.abs(X).max()
    np.testing.assert_allclose(g.P_prior, X, rtol=1e-9, atol=1e-11 * scale)
    limit = rc.kalman_covariances(F, H[None], Q, R[None], np.eye(7), 4000)[-1]
    np.testing.assert_allclose(g.P_prior, limit, rtol=1e-8, atol=1e-10 * scale)
    S = H @ X @ H.T + np.diag(R)
    np.testing.assert_allclose(g.S, S, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(g.K, X @ H.T @ np.linalg.inv(S), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(g.L @ g.L.T, S, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(g.P_post, X - g.K @ S @ g.K.T, rtol=1e-9, atol=1e-12 * scale)
    # the fixed point: one more step of the recursion returns it
    np.testing.assert_allclose(F @ g.P_post @ F.T + np.diag(Q), X, rtol=1e-9,
                               atol=1e-11 * scale)


def test_periodic_gains_equal_the_limit_of_the_periodic_recursion():
    rng = np.random.default_rng(3)
    F, H, Q, R = _system(rng, m=1)
    T = 5
    Hs = np.stack([np.cos(2 * np.pi * j / T) * H + np.sin(2 * np.pi * j / T) * H[:, ::-1]
                   for j in range(T)])
    Rs = np.tile(R, (T, 1))
    gs = rc.periodic_gains(F, Hs, Q, Rs)
    Ps = rc.kalman_covariances(F, Hs, Q, Rs, np.eye(7), 400 * T)
    for j in range(T):
        lim = Ps[Ps.shape[0] - 1 - T + j]  # prior before update 399 T + j (phase j)
        scale = np.abs(lim).max()
        np.testing.assert_allclose(gs[j].P_prior, lim, rtol=1e-8, atol=1e-10 * scale)
    # phases differ (the problem is truly periodic)
    assert np.abs(gs[1].P_prior - gs[0].P_prior).max() > 1e-3 * np.abs(gs[0].P_prior).max()


def test_no_steady_state_for_an_undetectable_unstable_mode():
    F = np.diag([1.05, 0.5])
    H = np.array([[0.0, 1.0]])  # the growing mode is not seen
    with pytest.raises(ValueError, match="neither observable nor stable"):
        rc.steady_gain(F, H, np.array([1e-2, 1e-2]), np.array([0.1]))


def test_blade_linearisation_is_the_same_at_any_azimuth():
    """Hover on hub-rotating axes is time-invariant: the blade step linearised half a
    turn apart (the model's shaft-rotation equivariance, independent of the turning
    done here) gives the same ``F~`` and ``H~``, hence the same steady gain."""
    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    sim = dataclasses.replace(pb.simulation, duration=0.2, gravity_ramp=0.0, aero_ramp=0.0)
    pb = dataclasses.replace(pb, simulation=sim)
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    lay = pb.layout("table2")
    n_t = 200
    tb = TimeBase.uniform(um.rotor.omega, sim.dt, n_t)
    exc = Excitation(gravity_ramp=0.0, gravity=True, aero=None)
    m = BladeFilterModel(um, 0, tuple(lay.sensors), sim.dt, exc, (), timebase=tb)
    n_x, n_p = um.n_blade_state, um.n_inputs_per_blade
    Qd, P0, Rd = _covariances(pb, n_x, n_p, um.n_q, um.n_q + um.n_v, len(lay.sensors),
                              lay.sensors)
    z0 = initial_state(um, hinge_angles=(0.0,) * len(um.chain.kinds), azimuth=0.0,
                       omega=um.rotor.omega)[blade_state_slices(um)[0]]
    p = np.full(n_p, 50.0)
    out = []
    for k in (10, 10 + n_t // 4):
        _, psi_k, _ = m._time(k)
        x = rc.blade_rotation(m, psi_k)[:n_x, :n_x] @ z0
        _, psi1, _ = m._time(k + 1)
        out.append(rc.blade_linearisation(m, x, p, k, Rd, 0.02, np.array([psi1])))
    a, b = out
    sF = np.abs(a.F).max()
    np.testing.assert_allclose(a.F, b.F, rtol=1e-7, atol=1e-9 * sF)
    np.testing.assert_allclose(a.Hs, b.Hs, rtol=1e-7, atol=1e-9 * np.abs(a.Hs).max())
    ga = rc.blade_gains(a, Qd, scale=np.sqrt(np.diagonal(P0)))[0]
    gb = rc.blade_gains(b, Qd, scale=np.sqrt(np.diagonal(P0)))[0]
    # in correlation units: F, H agree to ~1e-8 (the Newton tolerance of each step);
    # the slowest modes (time constants of ~1e3 steps) amplify that by ~1e3-1e4
    d = np.sqrt(np.diagonal(ga.P_post))
    np.testing.assert_allclose(gb.P_post / np.outer(d, d), ga.P_post / np.outer(d, d),
                               rtol=0.0, atol=1e-3)


def test_blade_rotation_is_rotate_blade_vector():
    """The matrix of :func:`riccati.blade_rotation` against the kernel applied to unit
    vectors (the oracle of the compiled loop's turning)."""
    from rotorid.multibody.stepper import rotate_blade_vector

    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs)
    m = BladeFilterModel(um, 0, (), pb.simulation.dt, Excitation(gravity_ramp=0.0))
    n_x = m.n_x
    G = rc.blade_rotation(m, 2.3)
    col = np.empty(n_x)
    for j in range(n_x):
        e = np.zeros(n_x)
        e[j] = 1.0
        rotate_blade_vector(e, um.n_hinges, um.n_bodies, 2.3, col)
        np.testing.assert_allclose(G[:n_x, j], col, rtol=0.0, atol=1e-15)
    np.testing.assert_array_equal(G[n_x:, n_x:], np.eye(m.n_p))
    np.testing.assert_array_equal(G[:n_x, n_x:], 0.0)
