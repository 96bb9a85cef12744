"""Sensor-layout design: the Riccati criterion and the greedy search against oracles."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from rotorid.estimation import FilterState, LinearModel, predict, update
from rotorid.estimation.sensor_design import (
    LinearAugmented,
    greedy_design,
    score_subset,
    steady_covariance,
)


def _small_system(seed: int = 0):
    """A damped 2-mass chain (BDF1-like transition) with one random-walk input."""
    rng = np.random.default_rng(seed)
    dt, m, c, k = 1e-2, 1.0, 0.4, 40.0
    Ac = np.array([[0.0, 1.0], [-k / m, -c / m]])
    A = np.linalg.inv(np.eye(2) - dt * Ac)
    B = A @ np.array([[0.0], [dt / m]])
    F = np.eye(3)
    F[:2, :2], F[:2, 2:] = A, B
    Q = np.diag([1e-8, 1e-6, 1e-2])
    H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]) + 0.01 * rng.standard_normal((2, 3))
    R = np.array([1e-4, 1e-3])
    return F, Q, H, R


def test_doubling_dare_equals_scipy_and_satisfies_the_riccati_equation():
    F, Q, H, R = _small_system()
    P, P_post = steady_covariance(F, H, Q, R)
    P_ref = scipy.linalg.solve_discrete_are(F.T, H.T, Q, np.diag(R))
    # two independent solvers of a well-conditioned 3x3 DARE: agree to round-off
    np.testing.assert_allclose(P, P_ref, rtol=1e-8, atol=1e-14)
    S = H @ P @ H.T + np.diag(R)
    resid = F @ P @ F.T - F @ P @ H.T @ np.linalg.solve(S, H @ P @ F.T) + Q - P
    np.testing.assert_allclose(resid, 0.0, atol=1e-12 * np.max(np.abs(P)))
    np.testing.assert_allclose(P_post, P - P @ H.T @ np.linalg.solve(S, H @ P),
                               rtol=1e-10, atol=1e-16)


def test_dare_covariance_is_where_the_linear_kalman_filter_converges():
    """The project's own augmented Kalman filter (akf.predict/update) on the linear model,
    run 3000 steps from a large P0, ends at the DARE's filtered covariance."""
    F, Q, H, R = _small_system(1)
    model = LinearModel(F[:2, :2], F[:2, 2:], H[:, :2], H[:, 2:])
    _, P_post = steady_covariance(F, H, Q, R)
    st = FilterState(np.zeros(2), np.zeros(1), np.diag([1.0, 1.0, 100.0]))
    y = np.zeros(2)
    for k in range(3000):
        st = predict(st, model, Q, k)
        st, _ = update(st, y, model, np.diag(R), k + 1)
    # the covariance recursion converges geometrically (closed-loop radius < 0.99)
    np.testing.assert_allclose(st.P, P_post, rtol=1e-6, atol=1e-15)


def _scalar_input_system(c: np.ndarray, r: np.ndarray, q: float) -> LinearAugmented:
    """One random-walk input p observed by candidates ``y_i = c_i p + v_i``."""
    n = c.size
    return LinearAugmented(F=np.eye(1), Q=np.array([[q]]), P0=np.eye(1), H=c.reshape(n, 1),
                           R=r, n_p=1, names=tuple(f"s{i}" for i in range(n)))


def _closed_form_posterior(q: float, r_eff: float) -> float:
    """Scalar random walk seen with noise r_eff: prior P solves P^2 = q (P + r_eff)."""
    P = 0.5 * (q + math.sqrt(q * q + 4.0 * q * r_eff))
    return P * r_eff / (P + r_eff)


def test_greedy_picks_the_best_signal_to_noise_in_closed_form():
    """Sensors of one scalar input combine like one sensor of information sum c_i^2 / r_i:
    the best K are the K largest c_i^2 / r_i, and the criterion is closed form."""
    c = np.array([1.0, 2.0, 0.5, 3.0, 1.0])
    r = np.array([1.0, 1.0, 0.01, 4.0, 0.5])     # c^2/r = 1, 4, 25, 2.25, 2
    q = 0.3
    sys = _scalar_input_system(c, r, q)
    snr = c**2 / r
    for k in (1, 2, 3):
        d = greedy_design(sys, k, criterion="trace", swap=False)
        assert set(d.subset) == set(np.argsort(-snr)[:k].tolist())
        r_eff = 1.0 / snr[list(d.subset)].sum()
        assert d.score.value == pytest.approx(_closed_form_posterior(q, r_eff), rel=1e-10)
        assert d.score.detectable


def test_criterion_improves_monotonically_as_sensors_are_added():
    rng = np.random.default_rng(4)
    F, Q, _, _ = _small_system(2)
    H = rng.standard_normal((6, 3))
    R = rng.uniform(1e-4, 1e-2, 6)
    sys = LinearAugmented(F=F, Q=Q, P0=np.diag([1.0, 1.0, 100.0]), H=H, R=R, n_p=1,
                          names=tuple("abcdef"))
    d = greedy_design(sys, 6, swap=False)
    values = [h.score.value for h in d.history]
    assert all(b <= a + 1e-12 for a, b in zip(values, values[1:], strict=False))
    # and along any nested chain, not just greedy's
    order = rng.permutation(6)
    vals = [score_subset(sys, order[: j + 1]).value for j in range(6)]
    assert all(b <= a + 1e-12 for a, b in zip(vals, vals[1:], strict=False))


def test_undetectable_subsets_rank_after_detectable_ones():
    """Two inputs; a and b see the first, c the second. {a, b} leaves the second input's
    random walk unbounded (no DARE solution), although its slow walk (q = 1e-8) is still
    small after the finite horizon, smaller than what the noisy c holds it to: the
    detectable {b, c} must rank first all the same."""
    F = np.eye(2)
    Q = np.diag([1.0, 1e-8])
    H = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    R = np.array([1.0, 0.5, 2.0])
    sys = LinearAugmented(F=F, Q=Q, P0=np.eye(2), H=H, R=R, n_p=2, names=("a", "b", "c"))
    ab, bc = score_subset(sys, [0, 1]), score_subset(sys, [1, 2])
    assert not ab.detectable
    assert bc.detectable
    assert ab.value < bc.value  # the finite horizon alone would prefer {a, b}
    d = greedy_design(sys, 2, swap=True)
    assert set(d.subset) == {1, 2}
    assert d.score.detectable


def test_rotor_hover_linearisation_is_steady_in_the_rotating_frame(paper_dict):
    """The smoke-size paper rotor: the steady state is a relative equilibrium, and the
    turned linearisation is the same at another azimuth (the model is equivariant under
    shaft rotations: a missing or wrong turn G(-Omega h) would make F depend on psi)."""
    from rotorid.config import parse_config, to_problem
    from rotorid.estimation.sensor_design import steady_hover_linearisation
    from rotorid.spec import SensorSpec

    sensors = (SensorSpec(None, "strain", "flap", "local", radius=2.0, gauge_offset=0.03),
               SensorSpec(None, "acceleration", "normal", "local", radius=6.0),
               SensorSpec("elem4", "position", "z", "fixed"),
               SensorSpec("elem3", "velocity", "y", "rotating"))
    lins = []
    for ramp in (1.0, 1.123):  # the linearisation step sits just past the gravity ramp
        paper_dict["simulation"]["gravity_ramp"] = ramp
        lins.append(steady_hover_linearisation(to_problem(parse_config(paper_dict)), sensors))
    a, b = lins
    assert a.residual < 1e-9 and b.residual < 1e-9
    assert abs(a.psi - b.psi) > 0.5  # rad: really another azimuth
    # F, G exact to ~100 x the Newton tolerance (1e-10) relative: compare at 1e-6
    scale = np.max(np.abs(a.system.F), axis=0)
    scale[scale == 0.0] = 1.0
    np.testing.assert_allclose(a.system.F / scale, b.system.F / scale, rtol=0, atol=1e-6)
    np.testing.assert_allclose(a.system.H, b.system.H, rtol=1e-6,
                               atol=1e-9 * np.max(np.abs(a.system.H)))
    np.testing.assert_allclose(a.p, b.p, rtol=1e-12)
    # nested subsets: the criterion never gets worse
    vals = [score_subset(a.system, range(j)).value for j in (2, 3, 4)]
    assert vals[0] >= vals[1] >= vals[2]


def test_rotor_linearisation_equals_finite_differences_of_the_turned_step(paper_dict):
    """Oracle: the nonlinear filter model stepped from the steady state plus a small
    perturbation along the independent states, turned back by the hub's rotation over
    the step, moves by F dxi (central differences of the BDF step itself)."""
    from rotorid.config import parse_config, to_problem
    from rotorid.estimation.sensor_design import steady_hover_linearisation
    from rotorid.multibody.stepper import blade_rotation_matrix
    from rotorid.spec import SensorSpec

    pb = to_problem(parse_config(paper_dict))
    lin = steady_hover_linearisation(pb, (SensorSpec("elem4", "position", "z", "fixed"),))
    m, sysm, Ta = lin.model, lin.system, lin.basis
    um = m.um
    n_x = m.n_x
    G = blade_rotation_matrix(um.n_hinges, um.n_bodies, -um.rotor.omega * pb.simulation.dt)
    pinv = np.linalg.pinv(Ta)
    rng = np.random.default_rng(5)
    d = np.sqrt(np.diagonal(sysm.P0)) * 1e-3 * rng.standard_normal(sysm.F.shape[0])
    steps = []
    for sign in (1.0, -1.0):
        xa = np.concatenate((lin.x, lin.p)) + sign * (Ta @ d)
        x = m.project(xa[:n_x])
        m._lu = None
        st = m.step(x, xa[n_x:], lin.k)
        steps.append(np.concatenate((G @ np.asarray(st.x_next), xa[n_x:])))
    fd = pinv @ (steps[0] - steps[1]) / 2.0
    lin_pred = sysm.F @ d
    np.testing.assert_allclose(fd, lin_pred, rtol=0, atol=1e-5 * np.max(np.abs(lin_pred)))
