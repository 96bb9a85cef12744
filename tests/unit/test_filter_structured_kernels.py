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
