"""Pure-numpy helpers of the reference models: frames, stations, nodal loads, hinges."""

from __future__ import annotations

import numpy as np

from rotorid.reference.aero_loads import consistent_nodal_forces, gauss_stations
from rotorid.reference.chain import free_hinge_frames, hinge_angle
from rotorid.reference.frames import (
    euler_parameters_to_matrix,
    interpolate_rotation,
    matrix_to_euler_parameters,
    rot_x,
    rot_y,
    rot_z,
    rotation_exp,
    rotation_log,
    to_rotating,
)
from rotorid.spec import BladeSpec, HingeSpec, RotorSpec

RNG = np.random.default_rng(3)


def _rotor(hinges):
    two = np.ones(2)
    blade = BladeSpec(7.0, np.array([0.0, 7.0]), two, 0.5 * two, two, two, two, two, two, two,
                      two, two, two)
    return RotorSpec(2, 0.4, 7.4, hinges, blade, 6.0, 0.05, 9.81, 1.2)


def test_rotation_exp_log_and_euler_parameters_round_trip():
    v = RNG.normal(size=(20, 3))
    v *= (RNG.uniform(1e-10, 3.0, size=20) / np.linalg.norm(v, axis=1))[:, None]
    r = rotation_exp(v)
    np.testing.assert_allclose(r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-14)
    np.testing.assert_allclose(rotation_log(r), v, rtol=1e-9, atol=1e-12)
    for ri in r:
        np.testing.assert_allclose(euler_parameters_to_matrix(matrix_to_euler_parameters(ri)),
                                   ri, atol=1e-14)
    np.testing.assert_allclose(rotation_exp(np.array([0.3, 0.0, 0.0])), rot_x(0.3), atol=1e-15)
    np.testing.assert_allclose(rotation_exp(np.array([0.0, 0.3, 0.0])), rot_y(0.3), atol=1e-15)


def test_interpolate_rotation_end_points_and_midpoint():
    r0, r1 = rot_z(0.2) @ rot_x(0.1), rot_z(0.6) @ rot_x(0.1)
    out = interpolate_rotation(r0, r1, np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(out[0], r0, atol=1e-15)
    np.testing.assert_allclose(out[2], r1, atol=1e-14)
    np.testing.assert_allclose(out[1], rot_z(0.4) @ rot_x(0.1), atol=1e-14)


def test_gauss_stations_integrate_cubics_exactly():
    node_s = np.array([0.0, 1.0, 2.5, 4.0])
    st = gauss_stations(node_s, 2, node_s, lambda s: np.ones_like(s))
    np.testing.assert_allclose(np.sum(st.dr * st.s**3), 4.0**4 / 4, rtol=1e-13)
    np.testing.assert_allclose(node_s[st.element] + st.xi * np.diff(node_s)[st.element], st.s)


def test_consistent_nodal_forces_keep_resultant_and_moment():
    node_s = np.linspace(0.0, 6.0, 5)
    st = gauss_stations(node_s, 4, node_s, lambda s: np.ones_like(s))
    f = RNG.normal(size=(2, st.s.size, 3))
    nodal = consistent_nodal_forces(st, f, node_s.size)
    np.testing.assert_allclose(nodal.sum(axis=1), f.sum(axis=1), rtol=1e-12, atol=1e-12)
    # Linear shape functions reproduce x: the first moment about the root is kept too.
    np.testing.assert_allclose(np.einsum("n,bnk->bk", node_s, nodal),
                               np.einsum("s,bsk->bk", st.s, f), rtol=1e-12, atol=1e-12)


def test_hinge_conventions():
    # Lag about +z positive towards i2; flap about -y positive tip up (rotorid.spec).
    np.testing.assert_allclose(hinge_angle("lag", rot_z(0.1)), 0.1)
    np.testing.assert_allclose(hinge_angle("flap", rot_y(-0.1)), 0.1)
    tip = rot_y(-0.1) @ np.array([1.0, 0.0, 0.0])
    assert tip[2] > 0.0
    rotor = _rotor((HingeSpec("lag", 0.2), HingeSpec("flap", 0.3), HingeSpec("pitch", 0.4)))
    frames = free_hinge_frames(rotor, np.pi / 2)
    assert [f.kind for f in frames] == ["lag", "flap"]
    np.testing.assert_allclose(frames[0].position, [0.0, 0.2, 0.0], atol=1e-15)
    np.testing.assert_allclose(frames[0].axis, [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(frames[1].axis, [1.0, 0.0, 0.0], atol=1e-15)  # -i2 at 90 deg
    # Pitch inboard of the flap hinge tilts the flap axis by the collective.
    rotor = _rotor((HingeSpec("pitch", 0.2), HingeSpec("flap", 0.4)))
    (flap,) = free_hinge_frames(rotor, 0.0)
    np.testing.assert_allclose(flap.axis, [0.0, -np.cos(0.05), -np.sin(0.05)], atol=1e-15)


def test_to_rotating_components():
    psi = np.array([[0.0, np.pi / 2]])
    vec = np.array([[[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]])
    out = to_rotating(vec, psi)
    np.testing.assert_allclose(out[0, 0], [1.0, 2.0, 3.0], atol=1e-15)
    np.testing.assert_allclose(out[0, 1], [2.0, -1.0, 3.0], atol=1e-15)
