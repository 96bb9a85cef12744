"""Dynamic verification: hinge frequencies, damper decay, energy and momentum balances,
centrifugal stiffening (Southwell) and the BDF orders of convergence."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.multibody.integrator import Excitation
from rotorid.multibody.kinematics import shaft_angular_momentum
from rotorid.multibody.simulate import simulate_model
from rotorid.multibody.system import build_user_model, initial_state
from rotorid.spec import HingeSpec, UserModelSpec
from tests.unit.multibody_fixtures import EI, MASS, L, paper_rotor


def prony_poles(x: np.ndarray, h: float) -> np.ndarray:
    """Continuous-time poles (1/s) of the two-pole linear-prediction fit of samples ``x``."""
    A = np.column_stack([x[1:-1], x[:-2]])
    c = np.linalg.lstsq(A, x[2:], rcond=None)[0]
    return np.log(np.roots([1.0, -c[0], -c[1]]).astype(complex)) / h


def articulated(damping: float, e_lag=0.269, e_flap=0.289, root=0.432, lag=True):
    hinges = ((HingeSpec("lag", e_lag, damping),) if lag else ()) + (
        HingeSpec("flap", e_flap, damping), HingeSpec("pitch", root))
    # very stiff elements: the blade is rigid to (omega_hinge / omega_elastic)^2 ~ 1e-4
    rotor = paper_rotor(n_blades=1, collective=0.0, hinges=hinges, gravity=0.0,
                        root_radius=root, stiffness_scale=1e3)
    return build_user_model(rotor, UserModelSpec(bodies_per_blade=4, bdf_order=2,
                                                 structural_damping=0.0))


def hinge_moments(model, e, axis):
    """First and second mass moments of the model's own bodies about a hinge at ``e``."""
    B = model.bodies
    rho = model.rotor.root_radius + B.s_cm - e
    return np.sum(B.mass * rho), np.sum(B.mass * rho**2 + B.inertia[:, axis])


def run_hinges(model, angles, duration=10.0, dt=2e-3):
    t = np.arange(int(round(duration / dt)) + 1) * dt
    return simulate_model(model, t, Excitation(gravity=False),
                          z0=initial_state(model, 0.0, angles)), dt


def test_undamped_flap_and_lag_frequencies():
    model = articulated(0.0)
    res, dt = run_hinges(model, (0.01, 0.01))
    omega = model.rotor.omega
    sel = slice(100, 2500, 5)
    nu_lag = np.abs(prony_poles(res.hinge_angles[sel, 0, 0], 5 * dt)[0].imag) / omega
    nu_flap = np.abs(prony_poles(res.hinge_angles[sel, 0, 1], 5 * dt)[0].imag) / omega
    S_b, I_b = hinge_moments(model, 0.289, 1)
    S_z, I_z = hinge_moments(model, 0.269, 2)
    # 1 %: the bound (measured: 0.02 % flap, 0.24 % lag)
    np.testing.assert_allclose(nu_flap, np.sqrt(1 + 0.289 * S_b / I_b), rtol=0.01, atol=0)
    np.testing.assert_allclose(nu_lag, np.sqrt(0.269 * S_z / I_z), rtol=0.01, atol=0)


def test_flap_frequency_uniform_blade_from_the_hinge():
    # blade root at the flap hinge: nu^2 = 1 + 3 e / (2 (R - e)) for a uniform blade
    e = 0.5
    model = articulated(0.0, e_flap=e, root=e, lag=False)
    res, dt = run_hinges(model, (0.01,), duration=3.0)
    nu = np.abs(prony_poles(res.hinge_angles[100::5, 0, 0], 5 * dt)[0].imag)
    nu /= model.rotor.omega
    np.testing.assert_allclose(nu, np.sqrt(1 + 3 * e / (2 * L)), rtol=0.01, atol=0)


def test_damped_hinges_decay_as_linearised_system():
    c = 7.5e3
    model = articulated(c)
    res, dt = run_hinges(model, (0.01, 0.01), duration=6.0)
    omega = model.rotor.omega
    S_b, I_b = hinge_moments(model, 0.289, 1)
    S_z, I_z = hinge_moments(model, 0.269, 2)
    # linearised rigid blade: I a'' + c a' + K a = 0
    flap = np.roots([I_b, c, (I_b + 0.289 * S_b) * omega**2])
    lag = np.sort(np.roots([I_z, c, 0.269 * S_z * omega**2]).real)
    s_flap = prony_poles(res.hinge_angles[25:1000:5, 0, 1], 5 * dt)
    s_lag = np.sort(prony_poles(res.hinge_angles[25:2500:5, 0, 0], 5 * dt).real)
    # 2 %: BDF2 at dt = 2 ms and the 1e-4 elastic flexibility are far below this
    np.testing.assert_allclose(np.sort_complex(s_flap), np.sort_complex(flap), rtol=0.02)
    # the lag hinge is overdamped (roots -0.47 and -4.7 1/s): the slow root dominates the
    # response and is the one a two-pole fit resolves; the fast one is 10x smaller in
    # amplitude after 0.5 s and ill-conditioned to extract.
    np.testing.assert_allclose(s_lag[-1], lag[-1], rtol=0.02)


def _balances(order: int, dt: float, corotating: bool = True):
    rotor = paper_rotor(n_blades=2, gravity=0.0)
    model = build_user_model(rotor, UserModelSpec(bodies_per_blade=4, bdf_order=order,
                                                  structural_damping=0.0),
                             corotating=corotating)
    t = np.arange(int(round(1.0 / dt)) + 1) * dt
    res = simulate_model(model, t, Excitation(gravity=False),
                         z0=initial_state(model, 0.0, (0.02, 0.03)))

    def integral(y):
        return np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * dt)])

    energy = res.kinetic_energy + res.elastic_energy
    work = integral(res.hub_torque) * rotor.omega
    energy_error = np.max(np.abs(energy - energy[0] + integral(res.dissipation) - work))
    H = np.array([
        sum(shaft_angular_momentum(model, np.concatenate([res.q[k, b], res.v[k, b],
                                                           res.mu[k, b]]))
            for b in range(2))
        for k in range(t.size)
    ])
    momentum_error = np.max(np.abs(H - H[0] - integral(res.hub_torque)))
    return energy_error / energy[0], momentum_error / H[0]


@pytest.mark.parametrize(("order", "lo", "hi"), [(1, 1.7, 2.3), (2, 3.2, 4.8)])
def test_energy_and_momentum_balances_converge_at_bdf_order(order, lo, hi):
    """Hub work = change of mechanical energy + damper dissipation; hub torque impulse =
    change of angular momentum about the shaft. With the seed's plain fixed-frame BDF the
    errors are dominated by the numerical damping of the rigid rotation and fall as
    dt^order."""
    e1, m1 = _balances(order, 2e-3, corotating=False)
    e2, m2 = _balances(order, 1e-3, corotating=False)
    assert lo < e1 / e2 < hi, (e1, e2)
    assert lo < m1 / m2 < hi, (m1, m2)


@pytest.mark.parametrize("order", [1, 2])
def test_corotating_bdf_closes_the_balances(order):
    """The co-rotating BDF is exact for rigid rotation: the balances close to 1e-4 of the
    energy/momentum at dt = 2 ms (plain BDF1: 15 %), what is left being the numerical
    damping of the unresolved stiff axial modes."""
    e, m = _balances(order, 2e-3)
    assert e < 1e-4 and m < 1e-4, (e, m)


def first_flap_frequency(n_bodies: int, omega: float) -> float:
    rotor = paper_rotor(n_blades=1, omega=omega, collective=0.0,
                        hinges=(HingeSpec("pitch", 0.0),), root_radius=0.0, gravity=0.0)
    model = build_user_model(rotor, UserModelSpec(bodies_per_blade=n_bodies, bdf_order=2,
                                                  structural_damping=2e-3))
    z0 = initial_state(model)
    s = model.bodies.s_cm
    # flap velocity along the static-deflection shape: mostly the first mode
    phi = s**2 * (6 * L**2 - 4 * L * s + s**2) / (3 * L**4)
    dphi = (12 * L**2 * s - 12 * L * s**2 + 4 * s**3) / (3 * L**4)
    for i in range(n_bodies):
        ov = model.n_q + model.v_index(i)
        z0[ov + 2] += 0.05 * phi[i]
        z0[ov + 4] -= 0.05 * dphi[i]
    dt = 2e-3
    t = np.arange(int(3.0 / dt) + 1) * dt
    res = simulate_model(model, t, Excitation(gravity=False), z0=z0)
    tip = res.position_rotating[250::4, 0, -1, 2]
    # |s| of the damped pole is the undamped frequency (stiffness-proportional damping)
    return float(np.abs(prony_poles(tip - tip.mean(), 4 * dt)[0]))


def test_southwell_centrifugal_stiffening():
    omegas = np.array([0.0, 6.0, 12.0])
    w = np.array([first_flap_frequency(16, om) for om in omegas])
    w0_beam = 1.8751040687**2 * np.sqrt(EI / (MASS / L * L**4))
    # finite-segment discretisation at N_b = 16 (measured -0.23 %)
    np.testing.assert_allclose(w[0], w0_beam, rtol=0.01)
    # classic Southwell coefficient of a uniform cantilever with its root on the axis
    southwell = np.sqrt(w[0] ** 2 + 1.193 * omegas**2)
    np.testing.assert_allclose(w, southwell, rtol=0.03)
    # and the stiffening is really there (not a constant frequency)
    assert w[2] > 1.3 * w[0]


@pytest.mark.parametrize(("order", "lo", "hi"), [(1, 1.7, 2.3), (2, 3.3, 4.7)])
def test_bdf_convergence_order(order, lo, hi):
    """Tip position after a smooth C1 gravity ramp against a fine BDF2 reference."""
    rotor = paper_rotor(n_blades=1)

    def tip(dt, o):
        model = build_user_model(rotor, UserModelSpec(bodies_per_blade=4, bdf_order=o))
        t = np.arange(int(round(0.4 / dt)) + 1) * dt
        res = simulate_model(model, t, Excitation(gravity_ramp=0.2))
        return res.position_rotating[-1, 0, -1]

    ref = tip(2.5e-4, 2)
    e1 = np.linalg.norm(tip(4e-3, order) - ref)
    e2 = np.linalg.norm(tip(2e-3, order) - ref)
    assert lo < e1 / e2 < hi, (e1, e2)


def _free_hub_model():
    hinges = (HingeSpec("lag", 0.269, 0.0), HingeSpec("flap", 0.289, 0.0),
              HingeSpec("pitch", 0.432))
    rotor = paper_rotor(hinges=hinges, gravity=0.0)
    return build_user_model(rotor, UserModelSpec(bodies_per_blade=3, structural_damping=0.0))


def test_free_hub_jacobian_matches_fd():
    from rotorid.multibody.free_hub import free_hub_residual

    model = _free_hub_model()
    rng = np.random.default_rng(0)
    z = initial_state(model, 0.0, (0.02, 0.03))
    Z = np.concatenate([z, [0.1, 6.0]]) + 1e-3 * rng.standard_normal(z.size + 2)
    Zd = rng.standard_normal(Z.size)
    _, J, _ = free_hub_residual(model, Z, Zd, 300.0, 0.0)
    fd = np.zeros_like(J)
    for j in range(Z.size):
        e = 1e-5 * max(1.0, abs(Z[j]))

        def f(d, j=j):
            return free_hub_residual(model, Z + d * np.eye(Z.size)[j], Zd, 300.0, 0.0, False)[0]

        fd[:, j] = (8 * (f(e) - f(-e)) - (f(2 * e) - f(-2 * e))) / (12 * e)
    floor = 1e-5 * np.abs(fd).max(axis=1, keepdims=True) + 1e-300
    assert np.max(np.abs(J - fd) / np.maximum(np.abs(fd), floor)) < 1e-6


@pytest.mark.parametrize(("order", "lo", "hi"), [(1, 1.7, 2.3), (2, 3.2, 4.8)])
def test_free_hub_conserves_energy_and_momentum_at_bdf_order(order, lo, hi):
    """Undamped, no gravity, hub free with J_h = 300 kg m^2: energy and shaft angular
    momentum drift only by the BDF error, which falls as dt^order."""
    from rotorid.multibody.free_hub import simulate_free_hub

    model = _free_hub_model()
    drifts = []
    for dt in (2e-3, 1e-3):
        t = np.arange(int(round(0.5 / dt)) + 1) * dt
        res = simulate_free_hub(model, t, initial_state(model, 0.0, (0.02, 0.03)), 300.0,
                                model.rotor.omega, order)
        drifts.append((np.max(np.abs(res.energy - res.energy[0])) / res.energy[0],
                       np.max(np.abs(res.angular_momentum - res.angular_momentum[0]))
                       / res.angular_momentum[0]))
    (e1, m1), (e2, m2) = drifts
    assert lo < e1 / e2 < hi, drifts
    assert lo < m1 / m2 < hi, drifts
    if order == 2:
        assert e2 < 3e-4 and m2 < 3e-4, drifts
