"""The steady-state gain (``filter.gain: steady``, issue 20) and the pieces it rests on:
shaft-rotation equivariance of the blade step, the turned covariance, the symmetric
update form; against explicit matrices and the full filter."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rotorid.config import load_problem
from rotorid.estimation import _rotor_kernels as rk
from rotorid.estimation.rotor_filter import BladeFilterModel
from rotorid.multibody.integrator import Excitation
from rotorid.multibody.stepper import rotate_blade_vector
from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state
from tests.conftest import ROOT


@pytest.fixture(scope="module")
def smoke():
    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    sim = dataclasses.replace(pb.simulation, duration=0.06, gravity_ramp=0.02, aero_ramp=0.02)
    return dataclasses.replace(pb, simulation=sim)


def _rotation_matrix(nh, N, n_x, n_a, delta):
    """``G_a(delta)`` as a matrix: the oracle is rotate_blade_vector on unit vectors."""
    G = np.eye(n_a)
    e = np.zeros(n_x)
    col = np.empty(n_x)
    for j in range(n_x):
        e[:] = 0.0
        e[j] = 1.0
        rotate_blade_vector(e, nh, N, delta, col)
        G[:n_x, j] = col
    return G


def _random_spd(n, rng):
    A = rng.standard_normal((n, n)) * np.logspace(-6, 2, n)
    return A @ A.T + 1e-9 * np.eye(n)


def test_turned_covariance_and_records_equal_explicit_rotation(smoke):
    """``rotate_covariance`` is ``G P G^T``; the records of a turned table entry
    (``_record_turned``: pairs of components, body velocity blocks) equal the records of
    the explicitly turned matrix."""
    um = build_user_model(smoke.rotor, smoke.user_model, smoke.filter.unknown_inputs)
    nh, N, n_x = um.n_hinges, um.n_bodies, um.n_blade_state
    n_a = n_x + um.n_inputs_per_blade
    rng = np.random.default_rng(4)
    P = _random_spd(n_a, rng)
    delta = 2.3
    G = _rotation_matrix(nh, N, n_x, n_a, delta)
    out = np.empty_like(P)
    rk.rotate_covariance(P, delta, nh, N, n_x, out)
    np.testing.assert_allclose(out, G @ P @ G.T, rtol=1e-13, atol=1e-13 * np.abs(P).max())
    ov = um.n_q + nh + 6 * np.arange(N)
    vidx = (ov[:, None] + np.arange(3)).ravel()
    rec = [np.zeros((2, 1, n_a)), np.zeros((2, 1, 2, 2)), np.zeros((2, 1, 2 * N, 2 * N))]
    ref = [np.zeros_like(r) for r in rec]
    rk._record_turned(P, delta, *rec, 1, 0, nh, N, n_x, vidx)
    rk._record_posterior(G @ P @ G.T, delta, *ref, 1, 0, n_x, vidx)
    for a, b in zip(rec, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-13 * np.abs(b).max())
    # the rotating-frame velocity covariance: M P_v M^T, M the i2 / i3 rows of R_z^T
    Rt = np.array([[np.cos(delta), np.sin(delta), 0.0], [-np.sin(delta), np.cos(delta), 0.0],
                   [0.0, 0.0, 1.0]])
    M = np.zeros((2 * N, 3 * N))
    for i in range(N):
        M[i, 3 * i:3 * i + 3] = Rt[1]
        M[N + i, 3 * i:3 * i + 3] = Rt[2]
    Vc = np.empty((2 * N, 2 * N))
    rk.rotating_velocity_cov(P, delta, vidx, Vc)
    Pv = P[np.ix_(vidx, vidx)]
    np.testing.assert_allclose(Vc, M @ Pv @ M.T, rtol=1e-12, atol=1e-13 * np.abs(Pv).max())


def _sparse_rows(n_a, m, k, rng):
    hi = np.zeros((m, n_a), np.int64)
    hv = np.zeros((m, n_a))
    cnt = np.full(m, k)
    H = np.zeros((m, n_a))
    for r in range(m):
        hi[r, :k] = np.sort(rng.choice(n_a, k, replace=False))
        hv[r, :k] = rng.standard_normal(k)
        H[r, hi[r, :k]] = hv[r, :k]
    return hi, hv, cnt, H


def test_symmetric_update_equals_joseph_and_textbook_update():
    """``P - U^T U`` (the steady filter's update form) equals the Joseph form and the
    textbook ``K = P H^T S^-1``, ``P+ = P - K S K^T``, ``dx = K nu`` (dense oracle)."""
    rng = np.random.default_rng(7)
    n_a, m = 40, 6
    P = _random_spd(n_a, rng)
    hi, hv, cnt, H = _sparse_rows(n_a, m, 5, rng)
    r = np.full(m, 0.3)
    nu = rng.standard_normal(m)
    S = H @ P @ H.T + np.diag(r)
    K = P @ H.T @ np.linalg.inv(S)
    L1, K1 = np.zeros((m, m)), np.zeros((m, n_a))
    L2, K2 = np.zeros((m, m)), np.zeros((m, n_a))
    Pj, dxj, nisj, okj, *_ = rk.joseph_update_sparse(P, hi, hv, cnt, nu, r, m, L1, K1)
    Ps, dxs, niss, oks, *_ = rk.symmetric_update_sparse(P, hi, hv, cnt, nu, r, m, L2, K2)
    assert okj and oks
    scale = np.abs(P).max()
    np.testing.assert_allclose(Ps, P - K @ S @ K.T, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(Ps, Pj, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(dxs, K @ nu, rtol=1e-10, atol=1e-12 * np.abs(K @ nu).max())
    np.testing.assert_allclose(K2, K.T, rtol=1e-10, atol=1e-12 * np.abs(K).max())
    np.testing.assert_allclose(L2 @ L2.T, S, rtol=1e-12)
    assert niss == pytest.approx(nu @ np.linalg.solve(S, nu), rel=1e-12)


def test_blade_step_is_equivariant_under_shaft_rotation(smoke):
    """The premise of the steady gain: blade 1 sits half a turn from blade 0, so its
    step from ``G x`` is ``G`` (blade 0's step from ``x``) and ``F_1 = G F_0 G^T``,
    ``G_1 = G G_0`` (two independent Newton solves)."""
    um = build_user_model(smoke.rotor, smoke.user_model, smoke.filter.unknown_inputs,
                          corotating=True)
    exc = Excitation(gravity_ramp=smoke.simulation.gravity_ramp, gravity=True, aero=None)
    sens = smoke.layout("table2").sensors
    m0 = BladeFilterModel(um, 0, sens, smoke.simulation.dt, exc)
    m1 = BladeFilterModel(um, 1, sens, smoke.simulation.dt, exc)
    x = initial_state(um)[blade_state_slices(um)[0]]
    p = np.array([40.0, 90.0])
    for k in range(4):  # away from the symmetric start
        x = m0.step(x, p, k).x_next
    nh, N, n_x = um.n_hinges, um.n_bodies, um.n_blade_state
    delta = 2.0 * np.pi / um.n_blades
    G = _rotation_matrix(nh, N, n_x, n_x, delta)
    s0 = m0.step(x, p, 4)
    s1 = m1.step(G @ x, p, 4)
    np.testing.assert_allclose(s1.x_next, G @ s0.x_next, rtol=0, atol=1e-9)
    np.testing.assert_allclose(s1.F, G @ s0.F @ G.T, rtol=0, atol=1e-7 * np.abs(s0.F).max())
    np.testing.assert_allclose(s1.G, G @ s0.G, rtol=0, atol=1e-7 * np.abs(s0.G).max())


@pytest.mark.parametrize(("corotating", "form"),
                         [(False, "symmetric"), (True, "symmetric"), (True, "joseph")],
                         ids=["plain", "corot", "corot-joseph"])
def test_steady_option_equals_full_filter_while_the_operating_point_moves(smoke, corotating,
                                                                           form):
    """During the gravity ramp the operating point moves at every step: ``gain: steady``
    never uses a stored gain, and its symmetric update form gives the full filter's
    estimates and covariances, in the default (symmetric) and in the Joseph update form,
    to round-off (1e-8 of each quantity's scale)."""
    from tests.unit.test_rotor_filter import _synthetic_measurements

    um = dataclasses.replace(smoke.user_model, corotating_bdf=corotating)
    pb = dataclasses.replace(smoke, user_model=um)
    ys = _synthetic_measurements(pb, "table3")
    full = run(dataclasses.replace(pb, filter=dataclasses.replace(pb.filter, update_form=form)),
               "full", ys)
    steady = run(pb, "steady", ys)
    assert steady.steady_fraction == 0.0 and full.steady_fraction == 0.0
    assert np.all(np.isnan(steady.steady_error))  # a new table at every ramp step
    for key in ("x", "p", "P_diag", "P_input", "velocity_cov_rotating"):
        a, b = getattr(full, key), getattr(steady, key)
        np.testing.assert_allclose(b, a, rtol=1e-8, atol=1e-8 * np.abs(a).max(), err_msg=key)


def run(pb, gain, ys, layout="table3"):
    from rotorid.estimation.rotor_filter import run_rotor_filter

    p2 = dataclasses.replace(pb, filter=dataclasses.replace(pb.filter, gain=gain))
    return run_rotor_filter(p2, p2.layout(layout), ys)
