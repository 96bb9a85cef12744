"""Virtual sensors on the reference kinematics (no Exudyn needed)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from rotorid.reference.sensors import body_centre_span, sample_sensors
from rotorid.spec import LayoutSpec, NoiseSpec, SensorSpec

N_T, N_B, L = 20001, 2, 7.0
NODE_S = np.linspace(0.0, L, 5)


def _fake_result():
    """Fields linear along the span, so linear interpolation is exact."""
    t = np.linspace(0.0, 1.0, N_T)[:, None, None, None]
    s = NODE_S[None, None, :, None]
    b = np.arange(N_B)[None, :, None, None]
    comp = np.arange(3)[None, None, None, :]

    def lin(k):
        return k * (1.0 + t) * s + 0.1 * b + 0.01 * comp

    return SimpleNamespace(node_s=NODE_S, position=lin(1.0), velocity=lin(2.0),
                           position_rotating=lin(3.0), velocity_rotating=lin(4.0))


LAYOUT = LayoutSpec("t", (
    SensorSpec("elem3", "position", "z"),
    SensorSpec("elem4", "velocity", "z"),
    SensorSpec("elem4", "position", "y", "rotating"),
))
NOISE = NoiseSpec(position_std=1e-3, velocity_std=1e-2, seed=7)


def test_true_signal_at_body_centre_in_the_right_frame():
    res = _fake_result()
    out = sample_sensors(res, [LAYOUT], 4, NOISE, np.random.default_rng(0))
    assert set(out) == {s.channel_name(b) for s in LAYOUT.sensors for b in range(N_B)}
    t = np.linspace(0.0, 1.0, N_T)
    sc = body_centre_span(4, L)
    np.testing.assert_allclose(sc, [0.875, 2.625, 4.375, 6.125])
    true, _ = out["blade1/elem3/position/z/fixed"]
    np.testing.assert_allclose(true, 1.0 * (1 + t) * sc[2] + 0.1 + 0.02, rtol=1e-13)
    true, _ = out["blade0/elem4/velocity/z/fixed"]
    np.testing.assert_allclose(true, 2.0 * (1 + t) * sc[3] + 0.02, rtol=1e-13)
    true, _ = out["blade0/elem4/position/y/rotating"]
    np.testing.assert_allclose(true, 3.0 * (1 + t) * sc[3] + 0.01, rtol=1e-13)


def test_noise_statistics():
    out = sample_sensors(_fake_result(), [LAYOUT], 4, NOISE, np.random.default_rng(1))
    for name, (true, meas) in out.items():
        std = NOISE.velocity_std if "/velocity/" in name else NOISE.position_std
        e = meas - true
        # 20001 samples: the sample std has a relative standard error 1/sqrt(2n) = 0.5%,
        # the mean a standard error std/sqrt(n) = 0.007 std; 5 sigma bounds.
        np.testing.assert_allclose(e.std(), std, rtol=0.025, atol=0.0)
        assert abs(e.mean()) < 5.0 * std / np.sqrt(N_T)


def test_noise_is_seeded_and_channels_independent():
    res = _fake_result()
    a = sample_sensors(res, [LAYOUT], 4, NOISE, np.random.default_rng(NOISE.seed))
    b = sample_sensors(res, [LAYOUT], 4, NOISE, np.random.default_rng(NOISE.seed))
    c = sample_sensors(res, [LAYOUT], 4, NOISE, np.random.default_rng(NOISE.seed + 1))
    for name in a:
        np.testing.assert_array_equal(a[name][1], b[name][1])
        assert not np.array_equal(a[name][1], c[name][1])
    e0 = a["blade0/elem3/position/z/fixed"][1] - a["blade0/elem3/position/z/fixed"][0]
    e1 = a["blade1/elem3/position/z/fixed"][1] - a["blade1/elem3/position/z/fixed"][0]
    assert abs(np.corrcoef(e0, e1)[0, 1]) < 5.0 / np.sqrt(N_T)


def test_channel_shared_by_two_layouts_is_sampled_once():
    res = _fake_result()
    other = LayoutSpec("u", LAYOUT.sensors[:1])
    out = sample_sensors(res, [LAYOUT, other], 4, NOISE, np.random.default_rng(0))
    ref = sample_sensors(res, [LAYOUT], 4, NOISE, np.random.default_rng(0))
    assert out.keys() == ref.keys()
    for name in out:
        np.testing.assert_array_equal(out[name][1], ref[name][1])


def test_sensor_on_missing_body_is_rejected():
    bad = LayoutSpec("bad", (SensorSpec("elem5", "position", "z"),))
    with pytest.raises(ValueError, match="elem5"):
        sample_sensors(_fake_result(), [bad], 4, NOISE, np.random.default_rng(0))
