"""Oracle tests: on linear models the AKF is the textbook Kalman filter.

References: FilterPy ``KalmanFilter`` (independent implementation, dense Joseph form),
``scipy.linalg.solve_discrete_are`` (steady prior covariance), and the BDF1 residual.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg
from filterpy.kalman import KalmanFilter

from rotorid.estimation import (
    FilterState,
    LinearModel,
    bdf1_spring_mass_damper,
    implicit_step_jacobians,
    predict,
    run_filter,
    update,
)

DT = 1e-3


def _simulate(model, x0, p_true, Q_x, r_std, n_steps, rng):
    """Truth x_{k+1} = A x_k + B p_k + w, y_{k+1} = C x_{k+1} + D p_{k+1} + v."""
    x = np.array(x0, dtype=float)
    ys = np.empty((n_steps, model.n_y))
    for j in range(n_steps):
        x = model.A @ x + model.B @ p_true(j) + rng.multivariate_normal(np.zeros(model.n_x), Q_x)
        ys[j] = model.C @ x + model.D @ p_true(j + 1) + r_std * rng.standard_normal(model.n_y)
    return ys


def test_bdf1_model_satisfies_backward_euler():
    """One mass: (x_{k+1} - x_k)/dt = A_c x_{k+1} + B_c p with A_c written by hand."""
    m, c, k = 2.0, 3.0, 500.0
    model = bdf1_spring_mass_damper(m, c, k, DT, n_masses=1, input_masses=(0,))
    Ac = np.array([[0.0, 1.0], [-k / m, -c / m]])
    Bc = np.array([[0.0], [1.0 / m]])
    x = np.array([0.01, -0.3])
    p = np.array([7.0])
    x_new = model.step(x, p, 0).x_next
    resid = (x_new - x) / DT - Ac @ x_new - Bc @ p
    # residual of an O(1e2)-sized equation evaluated in float64
    np.testing.assert_allclose(resid, 0.0, rtol=0, atol=1e-10)


def test_bdf1_chain_stiffness_matches_hand_assembly():
    """Three masses: K has the tridiagonal chain pattern (ground spring on mass 0)."""
    k = np.array([1.0, 2.0, 3.0])
    model = bdf1_spring_mass_damper(1.0, 0.0, k, DT, n_masses=3, input_masses=())
    Ac = (np.eye(6) - np.linalg.inv(model.A)) / DT  # A = (I - dt A_c)^{-1}
    K_expected = np.array([[3.0, -2.0, 0.0], [-2.0, 5.0, -3.0], [0.0, -3.0, 3.0]])
    np.testing.assert_allclose(-Ac[3:, :3], K_expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("form", ["dense", "lu", "superlu"])
def test_implicit_step_jacobians_reproduce_bdf1(form):
    """IFT on r = (x_new - x_old)/dt - A_c x_new - B_c p gives F = A, G = B of the model."""
    model = bdf1_spring_mass_damper(
        [1.0, 2.0], [0.5, 0.1], [1e3, 4e3], DT, n_masses=2, input_masses=(0, 1)
    )
    n = 2
    Kc = np.array([[5e3, -4e3], [-4e3, 4e3]])
    Cc = np.array([[0.6, -0.1], [-0.1, 0.1]])
    Minv = np.diag([1.0, 0.5])
    Ac = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Kc, -Minv @ Cc]])
    Bc = np.vstack([np.zeros((n, n)), Minv])
    J_new = np.eye(2 * n) / DT - Ac
    J_prev = -np.eye(2 * n) / DT
    J_p = -Bc
    if form == "lu":
        J_new = scipy.linalg.lu_factor(J_new)
    elif form == "superlu":
        J_new = scipy.sparse.linalg.splu(scipy.sparse.csc_matrix(J_new))
    F, G = implicit_step_jacobians(J_new, J_prev, J_p)
    np.testing.assert_allclose(F, model.A, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(G, model.B, rtol=1e-10, atol=1e-14)


def _filterpy_run(F, H, Q, R, x0, P0, ys):
    kf = KalmanFilter(dim_x=F.shape[0], dim_z=H.shape[0])
    kf.F, kf.H, kf.Q, kf.R = F.copy(), H.copy(), Q.copy(), R.copy()
    kf.x = x0.reshape(-1, 1).copy()
    kf.P = P0.copy()
    xs, Ps = [], []
    for y in ys:
        kf.predict()
        kf.update(y.reshape(-1, 1))
        xs.append(kf.x.ravel().copy())
        Ps.append(kf.P.copy())
    return np.array(xs), np.array(Ps)


def test_plain_kf_equals_filterpy():
    """n_p = 0: estimates and covariances equal FilterPy's KalmanFilter."""
    rng = np.random.default_rng(1)
    model = bdf1_spring_mass_damper(
        1.0,
        4.0,
        2e3,
        DT,
        n_masses=3,
        input_masses=(),
        position_sensors=(0, 2),
        velocity_sensors=(1,),
    )
    n_x = model.n_x
    Q = np.diag(np.r_[np.full(3, 1e-10), np.full(3, 1e-6)])
    r_std = np.array([1e-4, 1e-4, 1e-2])
    R = np.diag(r_std**2)
    x0 = np.array([1e-2, 0.0, -5e-3, 0.0, 0.1, 0.0])
    P0 = np.diag(np.r_[np.full(3, 1e-4), np.full(3, 1e-2)])
    ys = _simulate(model, x0, lambda j: np.zeros(0), Q, r_std, 400, rng)

    res = run_filter(model, ys, np.zeros(n_x), np.zeros(0), P0, Q, R, dt=DT)
    xs_ref, Ps_ref = _filterpy_run(model.A, model.C, Q, R, np.zeros(n_x), P0, ys)
    # both are the same float64 recursion; differences are round-off of the Joseph form
    np.testing.assert_allclose(res.x[1:], xs_ref, rtol=1e-10, atol=1e-10 * np.abs(xs_ref).max())
    np.testing.assert_allclose(res.P_final, Ps_ref[-1], rtol=1e-10, atol=1e-10 * Ps_ref[-1].max())
    np.testing.assert_allclose(
        res.P_diag[1:], np.diagonal(Ps_ref, axis1=1, axis2=2), rtol=1e-10, atol=1e-22
    )


def test_augmented_kf_equals_filterpy_on_augmented_matrices():
    """n_p = 2 with D != 0: the blockwise AKF equals FilterPy on F_a = [[A, B], [0, I]]."""
    rng = np.random.default_rng(2)
    base = bdf1_spring_mass_damper(
        1.0,
        2.0,
        1e3,
        DT,
        n_masses=2,
        input_masses=(0, 1),
        position_sensors=(0, 1),
        velocity_sensors=(0,),
    )
    D = rng.standard_normal((3, 2)) * 1e-5
    model = LinearModel(base.A, base.B, base.C, D)
    n_x, n_p = 4, 2
    F_a = np.block([[model.A, model.B], [np.zeros((n_p, n_x)), np.eye(n_p)]])
    H_a = np.hstack([model.C, D])
    Q = np.diag(np.r_[np.full(4, 1e-12), np.full(2, 1e-1)])
    r_std = np.array([1e-5, 1e-5, 1e-3])
    R = np.diag(r_std**2)
    P0 = np.diag(np.r_[np.full(4, 1e-6), np.full(2, 1e2)])
    xa0 = np.r_[np.zeros(4), 1.0, -2.0]
    ys = _simulate(model, np.zeros(4), lambda j: np.array([5.0, -3.0]), Q[:4, :4], r_std, 500, rng)

    res = run_filter(model, ys, xa0[:4], xa0[4:], P0, Q, R, dt=DT)
    xs_ref, Ps_ref = _filterpy_run(F_a, H_a, Q, R, xa0, P0, ys)
    np.testing.assert_allclose(
        res.x[1:], xs_ref[:, :4], rtol=1e-10, atol=1e-10 * np.abs(xs_ref[:, :4]).max()
    )
    np.testing.assert_allclose(res.p[1:], xs_ref[:, 4:], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(res.P_final, Ps_ref[-1], rtol=1e-10, atol=1e-10 * Ps_ref[-1].max())
    np.testing.assert_allclose(res.P_input, np.r_[P0[None, 4:, 4:], Ps_ref[:, 4:, 4:]], rtol=1e-10)


def test_steady_covariance_equals_dare():
    """Steady prior covariance P^- solves the filter DARE (solve_discrete_are(A^T, C^T, Q, R))."""
    dt = 1e-2  # coarse step so that the Riccati recursion converges in a few hundred steps
    model = bdf1_spring_mass_damper(
        1.0,
        5.0,
        400.0,
        dt,
        n_masses=2,
        input_masses=(),
        position_sensors=(0,),
        velocity_sensors=(1,),
    )
    Q = np.diag([1e-8, 1e-8, 1e-6, 1e-6])
    R = np.diag([1e-6, 1e-4])
    P_dare = scipy.linalg.solve_discrete_are(model.A.T, model.C.T, Q, R)
    st = FilterState(np.zeros(4), np.zeros(0), np.eye(4) * 1e-2)
    y = np.zeros(2)
    for k in range(3000):
        prior = predict(st, model, Q, k)
        st, _ = update(prior, y, model, R, k + 1)
    # Riccati recursion converged (geometric); compare with the algebraic solution
    np.testing.assert_allclose(prior.P, P_dare, rtol=1e-8, atol=1e-8 * np.abs(P_dare).max())
    # and the posterior is the measurement update of that fixed point
    M = P_dare @ model.C.T
    P_post = P_dare - M @ np.linalg.solve(model.C @ M + R, M.T)
    np.testing.assert_allclose(st.P, P_post, rtol=1e-8, atol=1e-8 * np.abs(P_post).max())


def test_zero_columns_of_F_are_skipped_exactly():
    """A DAE-like F whose algebraic-state columns are exactly zero (BDF history has no
    multipliers): the reduced-flop prediction equals FilterPy's dense one."""
    rng = np.random.default_rng(9)
    n_x, n_p, n_y = 8, 2, 3
    A = rng.standard_normal((n_x, n_x)) * 0.3
    A[:, [2, 5, 6]] = 0.0  # 3 of 8 columns zero: the reduced path is taken
    B = rng.standard_normal((n_x, n_p))
    C = rng.standard_normal((n_y, n_x))
    model = LinearModel(A, B, C)
    F_a = np.block([[A, B], [np.zeros((n_p, n_x)), np.eye(n_p)]])
    H_a = np.hstack([C, np.zeros((n_y, n_p))])
    L = rng.standard_normal((n_x + n_p,) * 2)
    P0 = L @ L.T
    Q = np.diag(rng.random(n_x + n_p) * 1e-2)
    R = np.diag(rng.random(n_y) + 0.1)
    ys = rng.standard_normal((50, n_y))
    res = run_filter(model, ys, np.zeros(n_x), np.zeros(n_p), P0, Q, R, dt=DT)
    xs_ref, Ps_ref = _filterpy_run(F_a, H_a, Q, R, np.zeros(n_x + n_p), P0, ys)
    np.testing.assert_allclose(res.x[1:], xs_ref[:, :n_x], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res.P_final, Ps_ref[-1], rtol=1e-10, atol=1e-12)
