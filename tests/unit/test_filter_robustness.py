"""Covariance invariants, sensor dropout, dummy measurements and divergence detection."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.estimation import (
    FilterDiverged,
    FilterState,
    LinearModel,
    StepResult,
    bdf1_spring_mass_damper,
    check_covariance,
    predict,
    run_filter,
    update,
)

DT = 1e-3


def _model():
    return bdf1_spring_mass_damper(
        [1.0, 0.3, 2.0],
        [2.0, 1.0, 0.5],
        [2e4, 5e3, 1e4],
        DT,
        n_masses=3,
        input_masses=(1, 2),
        position_sensors=(0, 1, 2),
        velocity_sensors=(2,),
    )


def _prior(model, rng):
    n_a = model.n_x + model.n_p
    L = rng.standard_normal((n_a, n_a))
    scale = np.r_[
        np.full(model.n_x // 2, 1e-3), np.full(model.n_x // 2, 1e-1), np.full(model.n_p, 10.0)
    ]
    P = (L @ L.T + np.eye(n_a)) * np.outer(scale, scale)
    x = rng.standard_normal(model.n_x) * scale[: model.n_x]
    p = rng.standard_normal(model.n_p) * 10.0
    return FilterState(x, p, P)


def test_covariance_stays_symmetric_psd_over_long_run():
    """20k steps, wide dynamic range (1e-16 m^2 .. 1e4 N^2), 10 % random dropouts."""
    model = _model()
    rng = np.random.default_rng(4)
    n_a = model.n_x + model.n_p
    st = FilterState(
        np.zeros(model.n_x), np.zeros(model.n_p), np.diag(np.r_[np.full(6, 1e-4), np.full(2, 1e4)])
    )
    Q = np.r_[np.full(3, 1e-16), np.full(3, 1e-12), np.full(2, 1.0)]
    R = np.r_[np.full(3, 1e-16), 1e-10]  # 1e-8 m position noise: near-singular updates
    worst, worst_scaled = 0.0, 0.0
    for k in range(20_000):
        st = predict(st, model, Q, k)
        y = rng.standard_normal(model.n_y) * np.sqrt(R)
        y[rng.random(model.n_y) < 0.1] = np.nan
        st, _ = update(st, y, model, R, k + 1)
        if k % 50 == 0:
            assert np.array_equal(st.P, st.P.T)
            scale = np.abs(np.diagonal(st.P)).max()
            worst = min(worst, np.linalg.eigvalsh(st.P).min() / scale)
            d = np.sqrt(np.diagonal(st.P))
            worst_scaled = min(worst_scaled, np.linalg.eigvalsh(st.P / np.outer(d, d)).min())
    assert worst >= -1e-12
    # unit-free test as well: correlation-scaled eigenvalues
    assert worst_scaled >= -1e-9
    check_covariance(st.P)
    assert st.P.shape == (n_a, n_a)


def test_nan_channel_is_skipped():
    """Update with y[1] = NaN equals the update with channel 1 removed from the model."""
    model = _model()
    rng = np.random.default_rng(5)
    st = _prior(model, rng)
    R_full = np.diag([1e-8, 2e-8, 3e-8, 1e-4])
    y = model.C @ st.x + rng.standard_normal(model.n_y) * 1e-4
    y_nan = y.copy()
    y_nan[1] = np.nan
    keep = [0, 2, 3]
    reduced = LinearModel(model.A, model.B, model.C[keep], model.D[keep])
    a, da = update(st, y_nan, model, R_full, 1)
    b, db = update(st, y[keep], reduced, R_full[np.ix_(keep, keep)], 1)
    np.testing.assert_allclose(a.x, b.x, rtol=1e-13, atol=0)
    np.testing.assert_allclose(a.p, b.p, rtol=1e-13, atol=0)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-12, atol=1e-14 * np.abs(b.P).max())
    assert da.n_used == 3
    assert np.isnan(da.innovation[1]) and np.isnan(da.S[1]).all()
    np.testing.assert_allclose(da.nis, db.nis, rtol=1e-12)
    np.testing.assert_allclose(da.innovation[keep], db.innovation, rtol=1e-13)
    # it really is different from using the channel
    c, _ = update(st, y, model, R_full, 1)
    assert not np.allclose(c.p, a.p, rtol=1e-6)


def test_all_nan_row_leaves_prior():
    model = _model()
    st = _prior(model, np.random.default_rng(6))
    out, diag = update(st, np.full(model.n_y, np.nan), model, np.full(model.n_y, 1e-8), 3)
    assert out is st
    assert diag.n_used == 0 and np.isnan(diag.nis)


@pytest.mark.parametrize("r_form", ["diagonal", "matrix"])
def test_dummy_measurements_equal_explicit_zero_rows(r_form):
    """Naets dummy measurements == extra rows of C on those states, y = 0, R = std^2;
    the reported NIS covers the real channels only."""
    model = _model()
    rng = np.random.default_rng(7)
    st = _prior(model, rng)
    R = np.full(model.n_y, 1e-8)
    y = model.C @ st.x + rng.standard_normal(model.n_y) * 1e-4
    idx = [0, 1, 2]
    std = 1e-3
    R_in = R if r_form == "diagonal" else np.diag(R)
    a, da = update(st, y, model, R_in, 1, dummy_indices=idx, dummy_std=std)
    C_aug = np.vstack([model.C, np.eye(model.n_x)[idx]])
    aug = LinearModel(model.A, model.B, C_aug, np.zeros((C_aug.shape[0], model.n_p)))
    b, _ = update(st, np.r_[y, np.zeros(3)], aug, np.r_[R, np.full(3, std**2)], 1)
    np.testing.assert_allclose(a.x, b.x, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-10, atol=1e-12 * np.abs(b.P).max())
    _, d_plain = update(st, y, model, R, 1)
    np.testing.assert_allclose(da.nis, d_plain.nis, rtol=1e-12)


class _NaNAt:
    """Wraps a model; its step returns NaN (or raises) at one step index."""

    def __init__(self, model, k_bad, mode):
        self.inner, self.k_bad, self.mode = model, k_bad, mode
        self.n_x, self.n_p = model.n_x, model.n_p

    def step(self, x, p, k):
        res = self.inner.step(x, p, k)
        if k == self.k_bad:
            if self.mode == "raise":
                raise RuntimeError("Newton iteration did not converge")
            if self.mode == "nan_jacobian":
                return StepResult(res.x_next, np.full_like(res.F, np.nan), res.G)
            return StepResult(np.full_like(res.x_next, np.nan), res.F, res.G)
        return res

    def measure(self, x, p, k):
        return self.inner.measure(x, p, k)


@pytest.mark.parametrize("mode", ["nan", "nan_jacobian", "raise"])
def test_divergence_names_step_and_time(mode):
    model = _NaNAt(_model(), 17, mode)
    ys = np.zeros((40, 4))
    P0 = np.eye(8) * 1e-6
    with pytest.raises(FilterDiverged, match=r"step 17, t = 0\.017 s") as info:
        run_filter(
            model, ys, np.zeros(6), np.zeros(2), P0, np.full(8, 1e-9), np.full(4, 1e-8), dt=DT
        )
    assert info.value.step == 17
    assert info.value.time == pytest.approx(0.017)
    if mode == "raise":
        assert "Newton" in str(info.value)
        assert isinstance(info.value.__cause__, RuntimeError)


def test_non_positive_innovation_covariance_diverges():
    model = _model()
    with pytest.raises(FilterDiverged, match="step 1, t = 0.001 s.*not positive definite"):
        run_filter(
            model,
            np.zeros((5, 4)),
            np.zeros(6),
            np.zeros(2),
            np.eye(8) * 1e-12,
            np.zeros(8),
            np.full(4, -1.0),
            dt=DT,
        )


def test_check_covariance_accepts_singular_psd_rejects_indefinite():
    v = np.array([1e-3, 2e-3, 5.0])
    check_covariance(np.outer(v, v))  # rank 1, PSD: fine despite mixed units
    P = np.diag([1e-6, 1e-6, 1e2])
    P[0, 1] = P[1, 0] = 2e-6  # correlation 2: indefinite
    with pytest.raises(FilterDiverged, match="not positive semi-definite"):
        check_covariance(P, 5)
