"""Feasible-sensor measurement equations of the user model (multibody/sensors.py):
exact Jacobians against central differences, the static-cantilever moment, the
centripetal acceleration of a rigidly turning blade and the feed-through of the inputs."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.config import load_problem
from rotorid.multibody.integrator import Excitation
from rotorid.multibody.sensors import (
    SensorTable,
    blade_measure,
    dummy_table,
    sensor_table,
)
from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state
from rotorid.spec import SensorSpec
from tests.conftest import ROOT


def _station_sensors(root: float, length: float) -> tuple[SensorSpec, ...]:
    out = []
    for frac in (0.0, 0.1, 0.3, 0.5, 0.62, 0.85, 0.97):
        r = root + frac * length
        out += [SensorSpec(None, "bending_moment", "flap", "local", r),
                SensorSpec(None, "strain", "lag", "local", r, 0.03)]
    for frac in (0.2, 0.55, 0.9):
        r = root + frac * length
        out += [SensorSpec(None, "acceleration", d, "local", r)
                for d in ("spanwise", "chordwise", "normal")]
    out += [SensorSpec("elem3", "position", "z", "fixed"),
            SensorSpec("elem4", "velocity", "y", "rotating")]
    return tuple(out)


@pytest.fixture(scope="module")
def setup():
    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs)
    sensors = _station_sensors(pb.rotor.root_radius, pb.rotor.blade.length)
    return pb, um, sensors


def _measure(um, table, z, p, psi, want_h=True):
    P_body = np.zeros(um.n_bodies)
    P_body[list(um.input_bodies)] = p
    n_s = table.kinds.shape[0]
    y = np.empty(n_s)
    H = np.zeros((n_s, z.size + p.size))
    blade_measure(z, P_body, psi, um.rotor.omega, um.n_hinges, um.bodies.mass,
                  um.bodies.inertia, um.c_inner, um.c_outer, um.stiffness,
                  um.spec.structural_damping, um.chain.params, um.chain.damping, um.c_ac,
                  np.asarray(um.input_bodies, dtype=np.int64), table.kinds, table.ints,
                  table.floats, y, H, want_h)
    return y, H


def _deformed_state(pb, um, steps=40):
    """A state off the undeformed rotor: 40 steps with inputs on, gravity on."""
    from rotorid.estimation.rotor_filter import BladeFilterModel

    exc = Excitation(gravity_ramp=0.02, gravity=True, aero=None)
    m = BladeFilterModel(um, 0, pb.layout("table3").sensors, 1e-3, exc)
    x = initial_state(um)[blade_state_slices(um)[0]]
    for k in range(steps):
        x = m.step(x, np.array([800.0, 1500.0]), k).x_next
    rng = np.random.default_rng(4)
    x = x + 1e-3 * rng.normal(size=x.size) * np.abs(x).clip(1e-2, 1.0)  # generic state
    return x, steps * 1e-3


def test_jacobians_equal_central_differences(setup):
    """Every row of H = [C, D] (positions, velocities, moments, strains, accelerations,
    including the input feed-through) equals 4th-order central differences."""
    pb, um, sensors = setup
    t1, t2 = sensor_table(um, sensors), dummy_table(um, (1, 3))  # + the dummy offsets
    table = SensorTable(*(np.concatenate((getattr(t1, f), getattr(t2, f)))
                          for f in ("kinds", "ints", "floats")))
    sensors = sensors + ("elastic offset elem2", "elastic offset elem4")
    x, t = _deformed_state(pb, um)
    p = np.array([700.0, 1400.0])
    psi = um.rotor.omega * t
    y0, H = _measure(um, table, x, p, psi)
    n = x.size
    fd = np.zeros_like(H)
    steps = np.empty(n + p.size)
    for c in range(n + p.size):
        scale = 1e-6 * max(1.0, abs(x[c])) if c < n else 1e-2
        steps[c] = scale
        def f(e, c=c, scale=scale):
            xx, pp = x.copy(), p.copy()
            if c < n:
                xx[c] += e * scale
            else:
                pp[c - n] += e * scale
            return _measure(um, table, xx, pp, psi, want_h=False)[0]
        fd[:, c] = (8 * (f(1) - f(-1)) - (f(2) - f(-2))) / (12 * scale)
    # 4th-order differences of smooth kernels: truncation is negligible; the floor is the
    # round-off of the differenced outputs (1e-12 |y| / step, generous: the kernels sum
    # stiff spring forces) plus 1e-9 of the row's largest entry
    for i in range(H.shape[0]):
        atol = 1e-9 * np.max(np.abs(H[i])) + 1e-12 * max(1.0, abs(y0[i])) / steps
        err = np.abs(H[i] - fd[i]) - (1e-6 * np.abs(fd[i]) + atol)
        assert np.all(err <= 0), (i, sensors[i], int(np.argmax(err)), H[i][np.argmax(err)],
                                  fd[i][np.argmax(err)])
    # the feed-through is real for accelerometers and absent for the others
    kinds = table.kinds
    assert np.all(H[kinds != 2][:, n:] == 0.0)
    assert np.max(np.abs(H[kinds == 2][:, n:])) > 1e-4


def test_static_cantilever_moment_is_exact_at_any_station():
    """Clamped, non-rotating blade under a uniform load w (gravity): the moment at any
    station is w (L - s)^2 / 2 (statics); strain is -d M / EI; the model's quasi-static
    interface moments are exact and the parabolic station interpolation keeps them so."""
    from rotorid.multibody.integrator import static_equilibrium
    from rotorid.spec import HingeSpec, UserModelSpec
    from tests.unit.multibody_fixtures import paper_rotor

    rotor = paper_rotor(n_blades=1, omega=0.0, collective=0.0,
                        hinges=(HingeSpec("pitch", 0.432),))
    um = build_user_model(rotor, UserModelSpec(bodies_per_blade=4))
    L = rotor.blade.length
    stations = np.array([0.0, 0.13, 0.37, 0.5, 0.71, 0.88, 0.95]) * L
    sensors = tuple(SensorSpec(None, "bending_moment", "flap", "local",
                               rotor.root_radius + s) for s in stations)
    sensors += (SensorSpec(None, "strain", "flap", "local", rotor.root_radius + 0.3 * L,
                           0.03),)
    table = sensor_table(um, sensors)
    g = rotor.gravity
    z = static_equilibrium(um, initial_state(um), 1.0, Excitation(gravity_ramp=0.0))
    y, _ = _measure(um, table, z, np.zeros(0), 0.0, want_h=False)
    w = rotor.blade.mass_per_length[0] * g
    exact = -w * (L - stations) ** 2 / 2  # gravity bends the tip down: negative flap
    np.testing.assert_allclose(y[:-1], exact, rtol=2e-3, atol=1e-6 * abs(exact[0]))
    m_03 = -w * (0.7 * L) ** 2 / 2
    np.testing.assert_allclose(y[-1], -0.03 * m_03 / rotor.blade.EIyy[0], rtol=2e-3)


def test_steadily_turning_blade_accelerometer_reads_centripetal():
    """Blade turning steadily at omega (gravity off, axial transient settled, co-rotating
    BDF so that nothing drags it): the spanwise specific force is -omega^2 r (towards the
    hub, the centripetal acceleration of the station), chordwise and normal ~0; a flap
    gauge reads the axial strain of the centrifugal tension only."""
    from rotorid.estimation.rotor_filter import BladeFilterModel

    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=True)
    om = um.rotor.omega
    radii = np.array([0.3, 0.6, 0.9]) * pb.rotor.radius
    sensors = tuple(SensorSpec(None, "acceleration", d, "local", r)
                    for r in radii for d in ("spanwise", "chordwise", "normal"))
    sensors += tuple(SensorSpec(None, "strain", "flap", "local", r, 0.03) for r in radii)
    table = sensor_table(um, sensors)
    m = BladeFilterModel(um, 0, pb.layout("table3").sensors, 1e-3,
                         Excitation(gravity_ramp=0.0, gravity=False, aero=None))
    z = initial_state(um)[blade_state_slices(um)[0]]
    n = 300
    for k in range(n):
        z = m.step(z, np.zeros(2), k).x_next
    y, _ = _measure(um, table, z, np.zeros(2), om * n * 1e-3, want_h=False)
    eps = y[9:]
    y = y[:9].reshape(3, 3)
    # the gauges read the centrifugal axial strain m' omega^2 (R^2 - r^2) / (2 EA)
    bl = pb.rotor.blade
    R = pb.rotor.radius
    np.testing.assert_allclose(
        eps, bl.mass_per_length[0] * om**2 * (R**2 - radii**2) / (2 * bl.EA[0]), rtol=1e-3)
    # stretch of the blade under its own centrifugal load ~ 1e-5 of r: tolerance 1e-4
    np.testing.assert_allclose(y[:, 0], -om**2 * radii, rtol=1e-4)
    np.testing.assert_allclose(y[:, 1:], 0.0, atol=1e-4 * om**2 * radii.max())


def test_station_outside_blade_is_refused(setup):
    pb, um, _ = setup
    bad = (SensorSpec(None, "strain", "flap", "local", pb.rotor.radius + 0.5, 0.03),)
    with pytest.raises(ValueError, match=r"r7\.92/strain/flap/local: radius 7\.92 m outside"):
        sensor_table(um, bad)


def test_elastic_offset_vanishes_for_a_rigid_blade_at_any_hinge_angles(setup):
    """The dummy pseudo-sensor is the offset from the hinged chord line: 0 on the
    undeformed blade whatever the lag/flap angles and azimuth, the bending deflection
    otherwise (gravity sags the outer body below the line)."""
    pb, um, _ = setup
    table = dummy_table(um, (0, 1, 2, 3))
    for angles in ((0.0, 0.0), (0.05, -0.08), (-0.1, 0.12)):
        z = initial_state(um, hinge_angles=angles[: um.n_hinges])[blade_state_slices(um)[0]]
        y, _ = _measure(um, table, z, np.zeros(2), 0.0, want_h=False)
        np.testing.assert_allclose(y, 0.0, atol=1e-12)
        y, _ = _measure(um, table, z, np.zeros(2), 1.3, want_h=False)  # wrong azimuth
        assert np.max(np.abs(y)) > 1e-3
