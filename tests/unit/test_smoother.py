"""Oracle tests of the RTS smoother of the augmented Kalman filter.

On a linear model the smoother must equal (a) the textbook Rauch-Tung-Striebel recursion
on the augmented system, written here independently (plain covariance update, explicit
inverses), and (b) the batch least-squares (MAP) solution of the whole record: the
minimiser of the quadratic cost of the linear-Gaussian state-space model, whose inverse
information matrix holds the smoothed covariances on its diagonal blocks.
"""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.estimation.akf import run_filter
from rotorid.estimation.model import LinearModel, bdf1_spring_mass_damper
from rotorid.estimation.smoother import (
    CHUNK,
    Checkpoints,
    memory_bytes,
    run_smoother,
    segment_steps,
)

DT = 1e-3


def _case(n_steps=60, seed=3):
    """Two masses, one unknown force with feed-through (D != 0), noisy record."""
    base = bdf1_spring_mass_damper([2.0, 1.0], [3.0, 1.0], [800.0, 400.0], DT, n_masses=2,
                                   input_masses=(1,), position_sensors=(0,),
                                   velocity_sensors=(1,))
    D = np.array([[0.0], [2e-3]])  # an acceleration-like input term in the second channel
    model = LinearModel(base.A, base.B, base.C, D)
    rng = np.random.default_rng(seed)
    n_x, n_p = model.n_x, model.n_p
    n_a = n_x + n_p
    x = np.array([0.01, 0.02, -0.1, 0.05])
    ys = np.empty((n_steps, model.n_y))
    for j in range(n_steps):
        p = np.array([20.0 * np.sin(40.0 * (j + 1) * DT)])
        x = model.A @ x + model.B @ p
        ys[j] = model.C @ x + model.D @ p + np.array([1e-4, 1e-3]) * rng.standard_normal(2)
    Q = np.full(n_a, 1e-8)
    Q[n_x:] = 4.0
    # a full (non-diagonal) Q block: the oracle must not rely on a diagonal Q
    Qf = np.diag(Q)
    Qf[0, 2] = Qf[2, 0] = 2e-9
    R = np.array([1e-8, 1e-6])
    x0 = np.zeros(n_x)
    p0 = np.zeros(n_p)
    P0 = np.diag(np.r_[np.full(n_x, 1e-3), 1e2])
    return model, ys, x0, p0, P0, Qf, R


def _augmented(model):
    n_x, n_p = model.n_x, model.n_p
    Fa = np.block([[model.A, model.B], [np.zeros((n_p, n_x)), np.eye(n_p)]])
    Ha = np.hstack([model.C, model.D])
    return Fa, Ha


def _textbook_rts(model, ys, x0, p0, P0, Q, R):
    """Kalman filter + RTS on the augmented system, the textbook way (no shared code)."""
    Fa, Ha = _augmented(model)
    Rm = np.diag(R)
    n = ys.shape[0]
    x = np.r_[x0, p0]
    P = P0.copy()
    xf, Pf, xp, Pp = [x], [P], [], []
    for j in range(n):
        x = Fa @ x
        P = Fa @ P @ Fa.T + Q
        xp.append(x)
        Pp.append(P)
        K = P @ Ha.T @ np.linalg.inv(Ha @ P @ Ha.T + Rm)
        x = x + K @ (ys[j] - Ha @ x)
        P = (np.eye(len(x)) - K @ Ha) @ P
        xf.append(x)
        Pf.append(P)
    xs, Ps = [xf[-1]], [Pf[-1]]
    for k in range(n - 1, -1, -1):
        C = Pf[k] @ Fa.T @ np.linalg.inv(Pp[k])
        xs.insert(0, xf[k] + C @ (xs[0] - xp[k]))
        Ps.insert(0, Pf[k] + C @ (Ps[0] - Pp[k]) @ C.T)
    return np.array(xs), np.array(Ps)


def _batch_least_squares(model, ys, x0, p0, P0, Q, R):
    """MAP trajectory of the whole record and the diagonal blocks of its covariance.

    Minimises ``|z_0 - m_0|^2_{P0^-1} + sum |z_{k+1} - F_a z_k|^2_{Q^-1}
    + sum |y_{k+1} - H_a z_{k+1}|^2_{R^-1}`` over ``z_0 .. z_n`` (normal equations).
    """
    Fa, Ha = _augmented(model)
    n_a = Fa.shape[0]
    n = ys.shape[0]
    N = (n + 1) * n_a
    J = np.zeros((N, N))
    g = np.zeros(N)
    Wq, Wr, W0 = np.linalg.inv(Q), np.diag(1.0 / R), np.linalg.inv(P0)

    def sl(k):
        return slice(k * n_a, (k + 1) * n_a)

    J[sl(0), sl(0)] += W0
    g[sl(0)] += W0 @ np.r_[x0, p0]
    for k in range(n):
        # residual z_{k+1} - F_a z_k: blocks [-F_a, I]
        a, b = sl(k), sl(k + 1)
        J[a, a] += Fa.T @ Wq @ Fa
        J[a, b] -= Fa.T @ Wq
        J[b, a] -= Wq @ Fa
        J[b, b] += Wq + Ha.T @ Wr @ Ha
        g[b] += Ha.T @ Wr @ ys[k]
    z = np.linalg.solve(J, g).reshape(n + 1, n_a)
    Jinv = np.linalg.inv(J)
    P = np.array([Jinv[sl(k), sl(k)] for k in range(n + 1)])
    return z, P


def test_smoother_equals_textbook_rts_on_linear_model():
    model, ys, x0, p0, P0, Q, R = _case()
    res = run_smoother(model, ys, x0, p0, P0, Q, R)
    xs_ref, Ps_ref = _textbook_rts(model, ys, x0, p0, P0, Q, R)
    n_x = model.n_x
    zs = np.hstack([res.x_smoothed, res.p_smoothed])
    # round-off of two algebraically equal recursions over 60 steps: 1e-9 of each
    # component's range (m, m/s and N differ by 1e4)
    scale = np.abs(xs_ref).max(axis=0)
    np.testing.assert_allclose(zs / scale, xs_ref / scale, rtol=0, atol=1e-9)
    d = np.sqrt(np.einsum("kii->ki", Ps_ref))
    np.testing.assert_allclose(res.P_smoothed / d[:, :, None] / d[:, None, :],
                               Ps_ref / d[:, :, None] / d[:, None, :], rtol=0, atol=1e-8)
    # the inputs are smoothed too (not held at their filtered values)
    assert np.max(np.abs(res.p_smoothed - res.p_filtered)) > 1.0
    assert res.x_smoothed.shape == (ys.shape[0] + 1, n_x)


def test_smoother_equals_batch_least_squares():
    model, ys, x0, p0, P0, Q, R = _case(n_steps=40, seed=11)
    res = run_smoother(model, ys, x0, p0, P0, Q, R)
    z, P = _batch_least_squares(model, ys, x0, p0, P0, Q, R)
    zs = np.hstack([res.x_smoothed, res.p_smoothed])
    scale = np.abs(z).max(axis=0)
    # normal equations of a 205-unknown system with condition ~1e12: 1e-7 of the range
    np.testing.assert_allclose(zs / scale, z / scale, rtol=0, atol=1e-7)
    d = np.sqrt(np.einsum("kii->ki", P))
    np.testing.assert_allclose(res.P_smoothed / d[:, :, None] / d[:, None, :],
                               P / d[:, :, None] / d[:, None, :], rtol=0, atol=1e-6)
    # smoothing never increases a variance
    assert np.all(np.einsum("kii->ki", res.P_smoothed)
                  <= np.einsum("kii->ki", res.P_filtered) * (1 + 1e-9))


def test_smoother_forward_pass_is_the_filter_bit_for_bit():
    """run_smoother and run_filter share one set-up and step (akf.FilterProblem): the
    smoother's filtered estimate is the filter's, exactly (dummy measurements included)."""
    model, ys, x0, p0, P0, Q, R = _case(n_steps=30, seed=5)
    res = run_smoother(model, ys, x0, p0, P0, Q, R, dummy_indices=[0], dummy_std=0.5)
    flt = run_filter(model, ys, x0, p0, P0, Q, R, dt=DT, dummy_indices=[0], dummy_std=0.5)
    assert np.array_equal(res.x_filtered, flt.x)
    assert np.array_equal(res.p_filtered, flt.p)
    assert np.array_equal(np.einsum("kii->ki", res.P_filtered), flt.P_diag)
    assert np.array_equal(res.P_filtered[-1], flt.P_final)


def test_segment_and_memory_budget():
    """The paper rotor (60 + 2 states) over 10 min at 1 kHz: the budget the docs state."""
    n_steps = 600_000
    L = segment_steps(n_steps, 60, 2)
    assert L % CHUNK == 0
    mem = memory_bytes(n_steps, 60, 2, n_blades=2, n_workers=1)
    full = n_steps * 2 * 62 * 62 * 8 * 2  # P^+ and P^- of every step and blade
    assert mem < 0.01 * full
    assert mem < 400 * 2**20
    with pytest.raises(ValueError, match="multiple"):
        Checkpoints.empty(150)


# -- the rotor filter ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def rotor_case():
    """Smoke rotor, 0.6 s, measurements of the filter's own model driven by known,
    time-varying inputs (the truth), with the configured noise and a dropout."""
    import dataclasses

    from rotorid.config import load_problem
    from rotorid.estimation.rotor_filter import BladeFilterModel
    from rotorid.multibody.integrator import Excitation
    from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state
    from tests.conftest import ROOT

    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    sim = dataclasses.replace(pb.simulation, duration=0.6, gravity_ramp=0.05, aero_ramp=0.05)
    pb = dataclasses.replace(pb, simulation=sim)
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    exc = Excitation(gravity_ramp=sim.gravity_ramp, gravity=True, aero=None)
    sensors = pb.layout("table3").sensors
    n_t = sim.n_steps + 1
    t = np.arange(n_t) * sim.dt
    p_true = np.stack([40.0 + 25.0 * np.sin(2 * np.pi * 4.0 * t),
                       70.0 + 30.0 * np.cos(2 * np.pi * 3.0 * t)], axis=1)
    cols, xs = [], []
    for b in range(pb.rotor.n_blades):
        m = BladeFilterModel(um, b, sensors, sim.dt, exc)
        x = initial_state(um)[blade_state_slices(um)[b]]
        ys, xb = [m.measure(x, p_true[0], 0).y], [x]
        for k in range(n_t - 1):
            x = m.step(x, p_true[k + 1], k).x_next
            ys.append(m.measure(x, p_true[k + 1], k + 1).y)
            xb.append(x)
        cols.append(np.array(ys))
        xs.append(np.array(xb))
    ys = np.hstack(cols)
    std = np.array([pb.noise.std(s.quantity) for s in sensors] * pb.rotor.n_blades)
    ys = ys + np.random.default_rng(5).normal(size=ys.shape) * std
    ys[300:305, 1] = np.nan  # a dropout: those steps take the Python path
    return pb, ys, np.stack(xs, axis=1), p_true


def test_rotor_smoother_beats_the_filter(rotor_case):
    """Against the known truth: the smoothed inputs and body velocities are closer than the
    filtered ones, its variances are no larger, and the checkpoint segmentation is exact."""
    from rotorid.estimation.rotor_filter import run_rotor_filter

    pb, ys, x_true, p_true = rotor_case
    est = run_rotor_filter(pb, pb.layout("table3"), ys, smooth=True, segment=200)
    sm = est.smoothed
    assert sm is not None and sm.segment == 200
    k = slice(50, None)  # after the filter's start-up transient

    def rms(a):
        return float(np.sqrt(np.mean(a[k] ** 2)))

    e_pf, e_ps = rms(est.p - p_true[:, None, :]), rms(sm.p - p_true[:, None, :])
    assert e_ps < 0.85 * e_pf, (e_ps, e_pf)  # 9.6 against 13.4 N when written
    vz = [i for i, n in enumerate(est.state_names) if n.endswith(".vz")]
    e_vf = rms(est.x[..., vz] - x_true[..., vz])
    e_vs = rms(sm.x[..., vz] - x_true[..., vz])
    assert e_vs < e_vf, (e_vs, e_vf)
    assert np.all(sm.P_diag <= est.P_diag * (1 + 1e-6) + 1e-300)
    np.testing.assert_array_equal(sm.x[-1], est.x[-1])  # the last step is the filter's
    # the replay from a checkpoint is the forward pass bit for bit: one segment of 600
    # steps gives the same numbers as three of 200, and the filtered estimate is the one
    # of a run without the smoother
    one = run_rotor_filter(pb, pb.layout("table3"), ys, smooth=True, segment=600).smoothed
    assert one is not None
    np.testing.assert_array_equal(one.x, sm.x)
    np.testing.assert_array_equal(one.p, sm.p)
    np.testing.assert_array_equal(one.P_diag, sm.P_diag)
    plain = run_rotor_filter(pb, pb.layout("table3"), ys, smooth=False)
    assert plain.smoothed is None
    np.testing.assert_array_equal(plain.x, est.x)
    np.testing.assert_array_equal(plain.P_diag, est.P_diag)
