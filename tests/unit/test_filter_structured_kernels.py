"""The covariance prediction's rotation helpers (issue 20: the trigonometry once per call,
rows mixed in place) are exactly ``rotate_blade_vector`` column by column / row by row:
bit for bit, so the filter's numbers do not move."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.estimation import _rotor_kernels as rk
from rotorid.multibody.stepper import rotate_blade_vector


@pytest.mark.parametrize(("nh", "N"), [(2, 4), (1, 3)])
def test_rotation_helpers_equal_rotate_blade_vector_bitwise(nh, N):
    rng = np.random.default_rng(5)
    m = nh + 7 * N
    n = 2 * m
    k = 9
    M = rng.standard_normal((n, k))
    delta, c = 0.37, -2.5
    out = np.empty((m, k))
    rk._scaled_rotated_q(M, c, delta, nh, N, out)
    rot = np.empty(n)
    want = np.empty((m, k))
    for j in range(k):
        rotate_blade_vector(np.ascontiguousarray(M[:, j]), nh, N, delta, rot)
        want[:, j] = c * rot[:m]
    assert np.array_equal(out, want)
    # a transposed (F-ordered) view, as the prediction passes T_q^T
    rk._scaled_rotated_q(np.ascontiguousarray(M.T).T, c, delta, nh, N, out)
    assert np.array_equal(out, want)
    R = rng.standard_normal((5, n))
    got = R.copy()
    rk._rotate_matrix_rows(got, -delta, nh, N)
    for i in range(5):
        rotate_blade_vector(R[i].copy(), nh, N, -delta, rot)
        assert np.array_equal(got[i], rot)


def test_block_elimination_above_the_lapack_size():
    """With 8 bodies per blade the Schur complement (58 unknowns) is inverted by LAPACK:
    ``factor_newton`` + ``solve_newton`` still solve with the exact Newton matrix as a
    dense LU does, and a singular complement is reported (False), not raised."""
    import dataclasses

    from rotorid.config import load_problem
    from rotorid.estimation.rotor_filter import BladeFilterModel
    from rotorid.multibody.integrator import Excitation
    from rotorid.multibody.stepper import blade_generator_matrix
    from rotorid.multibody.system import (
        blade_residual,
        blade_state_slices,
        build_user_model,
        initial_state,
    )
    from tests.conftest import ROOT

    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    spec = dataclasses.replace(pb.user_model, bodies_per_blade=8, corotating_bdf=True)
    um = build_user_model(pb.rotor, spec, pb.filter.unknown_inputs, corotating=True)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    m = BladeFilterModel(um, 0, pb.layout("table3").sensors, pb.simulation.dt, exc)
    x = initial_state(um)[blade_state_slices(um)[0]]
    half = x.size // 2
    assert half > rk._GJ_MAX
    omega, w, a0, a1, nh, mass, inertia, c_in, c_out, kst, beta, chain_par, damp, c_ac = (
        m._consts[:14])
    N = um.n_bodies
    rng = np.random.default_rng(5)
    zdot = rng.normal(size=x.size) * 1e-2
    P = np.zeros(N)
    _, J, _, _ = blade_residual(x, zdot, 0.7, omega, 9.81, nh, mass, inertia, c_in, c_out,
                                kst, beta, chain_par, damp, P, c_ac, np.zeros((N, 3)),
                                np.zeros((N, 3, 3)), np.zeros(3), False, True)
    dt = pb.simulation.dt
    J = J + np.diag(a0 / dt * m._E) + w * m._E[:, None] * blade_generator_matrix(nh, N)
    blocks = np.empty((4, half, half))
    assert rk.factor_newton(J, blocks)
    r = rng.normal(size=x.size)
    out = np.empty_like(r)
    rk.solve_newton(blocks, r, out)
    expected = np.linalg.solve(J, r)
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-10 * np.abs(expected).max())
    Js = J.copy()
    Js[half + 3, half:] = 0.0  # a (v, mu) row of J without its b part: S is singular
    Js[half + 3, :half] = 0.0
    assert not rk.factor_newton(Js, blocks)


def _chain_newton_matrix(n_bodies):
    """A co-rotating smoke blade with ``n_bodies`` bodies: its model, the BDF Newton matrix
    ``J`` at a perturbed state, and the dense Schur-complement pieces from ``J`` alone."""
    import dataclasses

    from rotorid.config import load_problem
    from rotorid.estimation.rotor_filter import BladeFilterModel
    from rotorid.multibody.integrator import Excitation
    from rotorid.multibody.stepper import blade_generator_matrix
    from rotorid.multibody.system import (
        blade_residual,
        blade_state_slices,
        build_user_model,
        initial_state,
    )
    from tests.conftest import ROOT

    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    spec = dataclasses.replace(pb.user_model, bodies_per_blade=n_bodies, corotating_bdf=True)
    um = build_user_model(pb.rotor, spec, pb.filter.unknown_inputs, corotating=True)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    m = BladeFilterModel(um, 0, pb.layout("table3").sensors, pb.simulation.dt, exc)
    rng = np.random.default_rng(7)
    x = initial_state(um)[blade_state_slices(um)[0]]
    x = x + 1e-3 * rng.standard_normal(x.size)
    omega, w, a0, a1, nh, mass, inertia, c_in, c_out, kst, beta, chain_par, damp, c_ac = (
        m._consts[:14])
    N = um.n_bodies
    zdot = rng.normal(size=x.size) * 1e-2
    _, J, _, _ = blade_residual(x, zdot, 0.7, omega, 9.81, nh, mass, inertia, c_in, c_out,
                                kst, beta, chain_par, damp, np.zeros(N), c_ac,
                                np.zeros((N, 3)), np.zeros((N, 3, 3)), np.zeros(3), False,
                                True)
    dt = pb.simulation.dt
    J = J + np.diag(a0 / dt * m._E) + w * m._E[:, None] * blade_generator_matrix(nh, N)
    half = x.size // 2
    CAi = J[half:, :half] @ np.linalg.inv(J[:half, :half])
    S = J[half:, half:] - CAi @ J[:half, half:]
    return m, J, S, CAi, nh, N, -a1 / dt, w, dt, rng


@pytest.mark.parametrize("n_bodies", [4, 8, 16])
def test_band_factors_of_the_chain_schur_complement_solve_as_dense(n_bodies):
    """``band_factor`` / ``band_solve`` (the chain order makes ``S`` a band matrix) solve
    with ``S`` as ``numpy.linalg.solve`` does, and ``factor_newton`` + ``solve_newton``
    with them (above ``_GJ_MAX``) solve with the whole Newton matrix; a singular ``S`` is
    reported."""
    _, J, S, _, nh, N, *_, rng = _chain_newton_matrix(n_bodies)
    m = S.shape[0]
    LB = np.empty((max(m, 40), m))  # the paper's 4 bodies: m = 30 rows do not hold it
    assert rk.band_factor(S, nh, N, LB)
    kl, ku = int(LB[0, 0]), int(LB[0, 1])
    assert kl <= 13 and ku <= 13  # block tridiagonal in 7-unknown blocks
    R = rng.standard_normal((m, 5))
    X = np.empty_like(R)
    rk.band_solve(LB, nh, N, R, X)
    # backward error at round-off; S has a condition number ~1e11 (badly scaled rows), so
    # the forward difference to a dense LU in the other order is ~1e-10 of the solution,
    # below the 1e-8 of the step Jacobians' Newton tolerance (blade_step)
    np.testing.assert_allclose(S @ X, R, rtol=0, atol=1e-15 * np.abs(S).max() * np.abs(X).max())
    want = np.linalg.solve(S, R)
    np.testing.assert_allclose(X, want, rtol=0, atol=1e-8 * np.abs(want).max())
    x1 = np.empty(m)
    rk.band_solve_vector(LB, nh, N, R[:, 0].copy(), x1)
    np.testing.assert_array_equal(x1, X[:, 0])
    Ss = S.copy()
    Ss[3, :] = 0.0
    assert not rk.band_factor(Ss, nh, N, LB)
    if m > rk._GJ_MAX:
        blocks = np.empty((4, m, m))
        assert rk.factor_newton(J, blocks)
        r = rng.normal(size=2 * m)
        out = np.empty_like(r)
        rk.solve_newton(blocks, r, out)
        expected = np.linalg.solve(J, r)
        np.testing.assert_allclose(out, expected, rtol=0,
                                   atol=1e-8 * np.abs(expected).max())


@pytest.mark.parametrize("n_bodies", [4, 8, 16])
def test_banded_step_rows_and_prediction_equal_the_dense_ones(n_bodies):
    """The model step's ``F_b``, ``G_b``, ``dz/dg`` from band solves (``_step_rows_banded``)
    equal ``c [-S^{-1} C A^{-1}, S^{-1} E_b]``, ``-S^{-1} J_{p,b}``, ``-S^{-1} dr/dg`` with
    a dense inverse of ``S`` from ``J``, and the banded covariance prediction
    (``propagate_banded``) equals ``propagate_structured`` (dense ``[F_b, G_b]``
    products, itself equal to the whole ``F P F^T + Q``) to round-off, turned frame and
    inputs included."""
    model, J, S, CAi, nh, N, c, w, h, rng = _chain_newton_matrix(n_bodies)
    m = S.shape[0]
    n = 2 * m
    E = model._E
    mass = model._consts[5]
    blocks = np.empty((4, m, m))
    assert rk.factor_newton(J, blocks)
    if m <= rk._GJ_MAX:  # the paper's size keeps the dense inverse: band it by hand
        LB = np.empty((40, m))
        assert rk.band_factor(S, nh, N, LB)
    else:
        LB = blocks[3]
    input_bodies = np.array([1, N - 1], np.int64)
    Jp = rng.standard_normal((n, N))
    Phi = np.empty((m, n))
    Gb = np.empty((m, 2))
    Gg = np.empty(m)
    tilt = 0.3
    rk._step_rows_banded(blocks, LB, c, E, Jp, input_bodies, mass, tilt, nh, N, Phi, Gb, Gg)
    Sinv = np.linalg.inv(S)
    phi_want = c * np.hstack([-Sinv @ CAi, Sinv * E[m:]])
    gb_want = -Sinv @ Jp[m:][:, input_bodies]
    dg = np.zeros(m)
    dg[nh + 6 * np.arange(N) + 2] = mass
    dg[nh + 6 * np.arange(N)] = tilt * mass
    for got, want in ((Phi, phi_want), (Gb, gb_want), (Gg, -Sinv @ dg)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-8 * np.abs(want).max())
    wh = 0.7 * h
    rk._rotate_matrix_rows(Phi, -wh, nh, N)
    if m > rk._GJ_MAX:  # the filter's predictor without the dense F_b (lazy_rows)
        x = rng.standard_normal(n)
        want = Phi @ x
        np.testing.assert_allclose(rk._phi_times_banded(blocks, c, E, wh, nh, N, x), want,
                                   rtol=0, atol=1e-8 * np.abs(want).max())
        Gb2, Gg2 = np.empty_like(Gb), np.empty_like(Gg)
        Phi2 = np.full_like(Phi, 7.0)
        rk._step_rows_banded(blocks, LB, c, E, Jp, input_bodies, mass, tilt, nh, N, Phi2,
                             Gb2, Gg2, False)
        assert np.array_equal(Gb2, Gb) and np.array_equal(Gg2, Gg)
        assert np.all(Phi2 == 7.0)
    n_a = n + 2
    A = rng.normal(size=(n_a, n_a)) * np.r_[np.full(n, 1e-3), np.full(2, 10.0)]
    P = A @ A.T
    q = rng.uniform(1e-9, 1e-6, size=n_a)
    dense, *_ = rk.propagate_structured(P, Phi, Gb, blocks, c, 0.7, h, nh, N, q)
    banded, tot, dmin, dmax = rk.propagate_banded(P, Phi, Gb, blocks, c, 0.7, h, nh, N, q, E, LB)
    np.testing.assert_allclose(banded, dense, rtol=0, atol=1e-8 * np.abs(dense).max())
    assert np.array_equal(banded, banded.T)
    assert dmin == np.diag(banded).min() and dmax == np.diag(banded).max()


def test_rotate_covariance_is_the_column_by_column_rotation_bitwise():
    """``rotate_covariance`` (both passes by ``_rotate_matrix_rows``, duplicate D4) is
    ``G_a P G_a^T`` by ``rotate_blade_vector`` row by row, then column by column: bit for
    bit, the inputs' rows and columns untouched."""
    nh, N = 2, 4
    n_x = 2 * (nh + 7 * N)
    n_a = n_x + 2
    rng = np.random.default_rng(3)
    P = rng.standard_normal((n_a, n_a))
    delta = -1.3
    tmp = P.copy()
    rot = np.empty(n_x)
    for i in range(n_a):
        rotate_blade_vector(P[i, :n_x].copy(), nh, N, delta, rot)
        tmp[i, :n_x] = rot
    want = tmp.copy()
    for j in range(n_a):
        rotate_blade_vector(tmp[:n_x, j].copy(), nh, N, delta, rot)
        want[:n_x, j] = rot
    out = np.empty_like(P)
    rk.rotate_covariance(P, delta, nh, N, n_x, out)
    assert np.array_equal(out, want)
    assert not np.array_equal(out, P)
