"""Sectional loads (seed eq. 12-13) and their exact Jacobian (rotorid.aero.sections)."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.aero.sections import SPEED_THRESHOLD, induced_air_velocity, section_loads
from rotorid.spec import AeroSpec, PolarSpec

RHO = 1.225
A_SLOPE = 5.73


def test_hand_worked_lift():
    """One section worked out by hand.

    rho = 1.225 kg/m^3, c = 0.537 m, dr = 0.5 m, a = 5.73 /rad, no drag,
    w = (0.3, -40, 2) m/s (the spanwise 0.3 m/s is discarded):

    * alpha = atan2(2, 40) = 0.0499583957 rad
    * V^2 = 40^2 + 2^2 = 1604 m^2/s^2, q = 0.5 * 1.225 * 1604 = 982.45 Pa
    * C_L = 5.73 * 0.0499583957 = 0.2862616075
    * L = q C_L c dr = 982.45 * 0.2862616075 * 0.537 * 0.5 = 75.5123268 N
    * lift direction (0, w_z, -w_y) / V = (0, 2, 40) / 40.0499688, so
      F_y = 75.5123268 * 2 / 40.0499688 = 3.7709057 N,
      F_z = 75.5123268 * 40 / 40.0499688 = 75.4181130 N.
    """
    loads = section_loads(
        np.array([[0.3, -40.0, 2.0]]),
        np.array([0.537]),
        np.array([0.5]),
        RHO,
        AeroSpec(lift_slope=A_SLOPE),
    )
    # Hand values are given to 9-10 significant digits.
    np.testing.assert_allclose(loads.alpha, [0.0499583957], rtol=1e-9, atol=0)
    np.testing.assert_allclose(loads.lift, [75.5123268], rtol=1e-8, atol=0)
    np.testing.assert_allclose(loads.drag, [0.0], rtol=0, atol=0)
    np.testing.assert_allclose(loads.force[0], [0.0, 3.7709057, 75.4181130], rtol=1e-7, atol=0)


def test_sign_conventions():
    """Forward motion in still air: lift up (+z), drag backwards (-y, along the air)."""
    aero = AeroSpec(lift_slope=A_SLOPE, drag_coefficient=0.01)
    v = 30.0
    # Air from slightly below the chord (w_z > 0): positive alpha, lift up.
    loads = section_loads(np.array([[0.0, -v, 0.5]]), [0.5], [1.0], RHO, aero)
    assert loads.alpha[0] > 0
    assert loads.force[0, 2] > 0
    # Zero incidence: only drag, along the relative air velocity (-y).
    loads0 = section_loads(np.array([[0.0, -v, 0.0]]), [0.5], [1.0], RHO, aero)
    q = 0.5 * RHO * v**2
    np.testing.assert_allclose(loads0.force[0], [0.0, -q * 0.01 * 0.5, 0.0], rtol=1e-14, atol=0)


def test_lift_perpendicular_and_drag_parallel_to_relative_wind():
    rng = np.random.default_rng(1)
    w = rng.normal(scale=20.0, size=(50, 3))
    aero_l = AeroSpec(lift_slope=A_SLOPE, drag_coefficient=0.0)
    aero_d = AeroSpec(lift_slope=0.0, drag_coefficient=0.02)
    fl = section_loads(w, np.full(50, 0.5), np.full(50, 0.2), RHO, aero_l).force
    fd = section_loads(w, np.full(50, 0.5), np.full(50, 0.2), RHO, aero_d)
    w_perp = w.copy()
    w_perp[:, 0] = 0.0
    # Lift force is orthogonal to the in-plane relative wind (round-off scale).
    np.testing.assert_allclose(np.einsum("ij,ij->i", fl, w_perp), 0.0, rtol=0, atol=1e-9)
    # Drag force is along it, with magnitude |drag|.
    unit = w_perp / np.linalg.norm(w_perp, axis=1, keepdims=True)
    np.testing.assert_allclose(fd.force, unit * fd.drag[:, None], rtol=1e-12, atol=1e-12)
    assert np.all(fl[:, 0] == 0.0)


def _fd_jacobian(w, chord, dr, aero, h):
    n = w.shape[0]
    jac = np.zeros((n, 3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        fp = section_loads(w + e, chord, dr, RHO, aero).force
        fm = section_loads(w - e, chord, dr, RHO, aero).force
        jac[:, :, j] = (fp - fm) / (2 * h)
    return jac


SYN_POLAR = PolarSpec(
    alpha=np.deg2rad(np.array([-180, -90, -20, -12, -6, 0, 6, 12, 20, 90, 180.0])),
    cl=np.array([0.0, -0.05, -0.7, -1.0, -0.62, 0.0, 0.62, 1.0, 0.7, 0.05, 0.0]),
    cd=np.array([0.02, 1.8, 0.3, 0.02, 0.009, 0.006, 0.009, 0.02, 0.3, 1.8, 0.02]),
    source="synthetic",
)


@pytest.mark.parametrize(
    "aero",
    [
        AeroSpec(lift_slope=A_SLOPE),
        AeroSpec(lift_slope=A_SLOPE, drag_coefficient=0.012),
        AeroSpec(lift_model="polar", drag_model="polar", polar=SYN_POLAR),
    ],
    ids=["linear", "linear+drag", "polar"],
)
def test_dforce_dw_matches_central_differences(aero):
    rng = np.random.default_rng(7)
    n = 40
    w = np.column_stack([rng.normal(0, 3, n), -rng.uniform(5, 60, n), rng.normal(0, 6, n)])
    chord, dr = rng.uniform(0.3, 0.6, n), rng.uniform(0.1, 1.0, n)
    jac = section_loads(w, chord, dr, RHO, aero).dforce_dw
    fd = _fd_jacobian(w, chord, dr, aero, h=1e-5)
    scale = np.abs(jac).max(axis=(1, 2), keepdims=True)
    # Relative to each section's Jacobian scale: central FD truncation ~ h^2, round-off
    # ~ eps |F| / h ~ 1e-11 relative.
    err = np.abs(jac - fd) / scale
    assert err.max() < 1e-6, err.max()
    assert np.all(jac[:, 0, :] == 0.0) and np.all(jac[:, :, 0] == 0.0)


def test_zero_relative_speed_gives_zero_without_nan():
    aero = AeroSpec(lift_slope=A_SLOPE, drag_coefficient=0.01)
    w = np.array([[5.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.1 * SPEED_THRESHOLD, 0.0]])
    loads = section_loads(w, np.ones(3), np.ones(3), RHO, aero)
    for arr in (loads.force, loads.lift, loads.drag, loads.alpha, loads.dforce_dw):
        assert np.all(np.isfinite(arr))
        assert np.all(arr == 0.0)


def test_induced_air_velocity_points_down():
    u = induced_air_velocity(0.02, 2 * np.pi, 7.42)
    np.testing.assert_allclose(u, [0.0, 0.0, -0.02 * 2 * np.pi * 7.42], rtol=1e-15, atol=0)
