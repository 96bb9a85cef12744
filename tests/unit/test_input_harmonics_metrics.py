"""input_harmonics_metrics: per-harmonic tracking of the estimated inputs (closed form)."""

import numpy as np
import pytest

from rotorid.report.metrics import MetricError, input_harmonics_metrics

OMEGA = 2 * np.pi  # rad/s


def _lift(psi):
    return 1000.0 + 300.0 * np.cos(psi - 0.4) + 80.0 * np.cos(2 * psi + 1.0)


def test_delayed_attenuated_estimate_gives_its_error_and_lag():
    t = np.arange(0.0, 2.5, 1e-3)
    psi = OMEGA * t[:, None] + np.pi * np.arange(2)[None, :]
    body_lift = np.zeros((t.size, 2, 4))
    body_lift[:, :, 2] = _lift(psi)
    body_lift[:, :, 3] = 2 * _lift(psi)
    tau = 0.01  # s
    p = np.stack([0.95 * _lift(psi - OMEGA * tau), 2 * _lift(psi)], axis=-1)
    m = input_harmonics_metrics("table3", t, psi, p, ("elem3", "elem4"), body_lift)
    e, lag = m["input_harmonics_error_pct"], m["input_harmonics_lag_deg"]
    assert set(e) == {f"table3.elem{b}.{h}" for b in (3, 4) for h in (0, 1, 2)}
    for h in (0, 1, 2):
        assert e[f"table3.elem3.{h}"] == pytest.approx(-5.0, abs=1e-8)
        assert e[f"table3.elem4.{h}"] == pytest.approx(0.0, abs=1e-8)
    assert "table3.elem3.0" not in lag
    assert lag["table3.elem3.1"] == pytest.approx(np.degrees(OMEGA * tau), abs=1e-8)
    assert lag["table3.elem3.2"] == pytest.approx(np.degrees(2 * OMEGA * tau), abs=1e-8)
    assert lag["table3.elem4.1"] == pytest.approx(0.0, abs=1e-8)


def test_unknown_body_and_short_record_are_named():
    t = np.arange(0.0, 2.0, 1e-2)
    psi = OMEGA * t[:, None]
    with pytest.raises(MetricError, match="'elem9' not in reference"):
        input_harmonics_metrics("x", t, psi, np.zeros((t.size, 1, 1)), ("elem9",),
                                np.zeros((t.size, 1, 4)))
    with pytest.raises(MetricError, match="less than one whole revolution"):
        input_harmonics_metrics("x", t[:50], psi[:50], np.zeros((50, 1, 1)), ("elem3",),
                                np.zeros((50, 1, 4)))
