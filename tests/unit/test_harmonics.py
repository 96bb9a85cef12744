"""rotorid.harmonics against signals with known harmonics (closed form)."""

import numpy as np
import pytest

from rotorid.harmonics import compare_harmonics, harmonic_analysis, last_revolution

OMEGA = 2.0 * np.pi * 4.0  # rad/s (4 rev/s)


def _signal(t, psi, a0=3.0, amps=(2.0, 0.5), phases=(0.7, -2.1)):
    v = np.full_like(t, a0)
    for h, (a, p) in enumerate(zip(amps, phases, strict=True), start=1):
        v = v + a * np.cos(h * psi - p)
    return v


def test_last_revolution_selects_one_turn():
    t = np.arange(0.0, 1.1, 1e-3)
    psi = OMEGA * t
    m = last_revolution(t, np.mod(psi, 2 * np.pi))  # wrapped input is unwrapped
    span = psi[m][-1] - psi[m][0]
    # one revolution minus one sample step (half-open window)
    assert span == pytest.approx(2 * np.pi - OMEGA * 1e-3, rel=0, abs=1e-9)
    assert m[-1]
    assert not m[0]


def test_last_revolution_refuses_short_record():
    t = np.arange(0.0, 0.2, 1e-3)
    with pytest.raises(ValueError, match="less than one whole revolution"):
        last_revolution(t, OMEGA * t)


def test_amplitudes_and_phases_of_known_signal():
    # varying rotor speed and non-uniform sampling: the fit is on psi, so exact anyway
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0.0, 1.0, 900))
    psi = OMEGA * t + 0.3 * np.sin(2.0 * t)
    v = np.stack([_signal(t, psi), -_signal(t, psi, a0=-1.0)], axis=1)
    h = harmonic_analysis(t, psi, v, n_harmonics=3)
    assert h.amplitude.shape == (4, 2)
    # exact signals: a least-squares fit recovers them to round-off
    np.testing.assert_allclose(h.amplitude[:, 0], [3.0, 2.0, 0.5, 0.0], rtol=0, atol=1e-10)
    np.testing.assert_allclose(h.phase[1:3, 0], [0.7, -2.1], rtol=0, atol=1e-10)
    np.testing.assert_allclose(h.amplitude[:3, 1], [1.0, 2.0, 0.5], rtol=0, atol=1e-10)
    # the sign flip shifts each harmonic's phase by pi
    np.testing.assert_allclose(
        np.cos(h.phase[1:3, 1] - (np.array([0.7, -2.1]) + np.pi)), 1.0, rtol=0, atol=1e-10
    )
    np.testing.assert_allclose(h.rms_residual, 0.0, rtol=0, atol=1e-10)


def test_comparison_of_delayed_scaled_estimate():
    # estimate = 0.9 x reference delayed by tau: every harmonic -10 %, lag h*Omega*tau
    tau = 4e-3  # s
    t = np.arange(0.0, 1.0, 2e-4)
    psi = OMEGA * t
    ref = harmonic_analysis(t, psi, _signal(t, psi))
    est = harmonic_analysis(t, psi, 0.9 * _signal(t, psi - OMEGA * tau))
    c = compare_harmonics(est, ref)
    np.testing.assert_allclose(c.amplitude_error_pct, -10.0, rtol=0, atol=1e-8)
    assert np.isnan(c.phase_lag_deg[0])
    np.testing.assert_allclose(
        c.phase_lag_deg[1:], np.degrees([OMEGA * tau, 2 * OMEGA * tau]), rtol=0, atol=1e-8
    )
    np.testing.assert_allclose(c.lag_ms[1:], 1e3 * tau, rtol=0, atol=1e-8)


def test_comparison_floors_vanishing_harmonics():
    t = np.arange(0.0, 1.0, 1e-3)
    psi = OMEGA * t
    ref = harmonic_analysis(t, psi, _signal(t, psi, amps=(2.0, 0.0)))
    est = harmonic_analysis(t, psi, _signal(t, psi, amps=(2.0, 1e-3)))
    c = compare_harmonics(est, ref, amplitude_floor=1e-6)
    assert np.isnan(c.amplitude_error_pct[2])
    assert np.isnan(c.lag_ms[2])
    assert c.amplitude_error_pct[1] == pytest.approx(0.0, abs=1e-8)
