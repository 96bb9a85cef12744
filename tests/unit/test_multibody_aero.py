"""Embedded aerodynamics: the coupled steady thrust and inflow against the strip model."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.aero.bemt import station_loads
from rotorid.aero.inflow import solve_uniform_inflow
from rotorid.multibody.integrator import Excitation
from rotorid.multibody.simulate import simulate_model, simulate_user_model
from rotorid.multibody.system import build_user_model
from rotorid.spec import HingeSpec, SimulationSpec, UserModelSpec
from tests.unit.multibody_fixtures import paper_aero, paper_rotor


def test_stiff_clamped_rotor_thrust_matches_rigid_strip_theory():
    rotor = paper_rotor(hinges=(HingeSpec("pitch", 0.432),), stiffness_scale=1e3, gravity=0.0)
    model = build_user_model(rotor, UserModelSpec(bodies_per_blade=8, bdf_order=2))
    aero = paper_aero()
    t = np.arange(301) * 2e-3
    res = simulate_model(model, t, Excitation(gravity=False, aero=aero, aero_ramp=0.3))
    # independent oracle: rigid blade, hub-frame station velocities (bemt.station_loads),
    # the same strips (body centres, width l), self-consistent momentum inflow
    r = rotor.root_radius + model.bodies.s_cm
    dr = model.bodies.length

    def thrust_fn(lam):
        sl = station_loads(r, rotor.omega * r, np.zeros_like(r), rotor.collective, lam,
                           rotor.omega, rotor.radius, model.bodies.chord, rotor.air_density,
                           aero)
        return (rotor.n_blades * np.sum(sl.thrust_per_length * dr),
                rotor.n_blades * np.sum(sl.dthrust_dlambda_per_length * dr))

    sol = solve_uniform_inflow(thrust_fn, rotor.air_density, rotor.disk_area, rotor.omega,
                               rotor.radius, 0.0, 1e-12, 50)
    # 0.1 %: the residual elastic twist/bending of the 1000x stiffened blade (measured 0.01 %)
    np.testing.assert_allclose(res.thrust[-1], sol.thrust, rtol=1e-3, atol=0)
    np.testing.assert_allclose(res.lambda_i[-1], sol.lambda_i, rtol=1e-3, atol=0)


def test_simulate_user_model_aero_result_shapes():
    rotor = paper_rotor()
    sim = SimulationSpec(dt=2e-3, duration=0.1, gravity_ramp=0.05, aero_ramp=0.05)
    res = simulate_user_model(rotor, UserModelSpec(bodies_per_blade=4), sim, "aero", paper_aero())
    n = sim.n_steps + 1
    assert res.time.shape == (n,)
    assert res.position_fixed.shape == (n, 2, 4, 3)
    assert res.velocity_rotating.shape == (n, 2, 4, 3)
    assert res.hinge_angles.shape == (n, 2, 2)
    assert res.steady_vertical_displacement.shape == (2, 4)
    assert res.body_radius.shape == (4,)
    assert res.thrust[-1] > 0.0 and res.lambda_i[-1] > 0.0
    # the applied force includes lift (up) and gravity (down)
    assert np.all(np.isfinite(res.applied_force))


def test_steady_coning_balances_aerodynamic_flap_moment():
    """Stiff blade on a damped flap hinge: centrifugal restoring moment = aero moment."""
    e = 0.289
    rotor = paper_rotor(hinges=(HingeSpec("flap", e, 7.5e3), HingeSpec("pitch", 0.432)),
                        stiffness_scale=1e3, gravity=0.0, collective=np.deg2rad(6.0))
    model = build_user_model(rotor, UserModelSpec(bodies_per_blade=4, bdf_order=2))
    aero = paper_aero()
    t = np.arange(751) * 2e-3
    res = simulate_model(model, t, Excitation(gravity=False, aero=aero, aero_ramp=0.3))
    beta = res.hinge_angles[-1, 0, 0]
    # oracle: flat rigid blade strips, momentum inflow, small-coning flap balance
    # beta0 = sum T'_i rho_i l / (Omega^2 (I_b + e S_b))
    B = model.bodies
    r = rotor.root_radius + B.s_cm
    rho = r - e

    def loads(lam):
        return station_loads(r, rotor.omega * r, np.zeros_like(r), rotor.collective, lam,
                             rotor.omega, rotor.radius, B.chord, rotor.air_density, aero)

    def thrust_fn(lam):
        sl = loads(lam)
        return (rotor.n_blades * np.sum(sl.thrust_per_length * B.length),
                rotor.n_blades * np.sum(sl.dthrust_dlambda_per_length * B.length))

    lam = solve_uniform_inflow(thrust_fn, rotor.air_density, rotor.disk_area, rotor.omega,
                               rotor.radius, 0.0, 1e-12, 50).lambda_i
    moment = np.sum(loads(lam).thrust_per_length * B.length * rho)
    S = np.sum(B.mass * rho)
    I = np.sum(B.mass * rho**2 + B.inertia[:, 1])
    beta0 = moment / (rotor.omega**2 * (I + e * S))
    # 2 %: O(beta^2) geometry and the coning's effect on the inflow are ~0.1 %
    np.testing.assert_allclose(beta, beta0, rtol=0.02, atol=0)


def test_result_kinematics_and_energy_match_the_per_sample_functions():
    """The vectorised packaging of UserModelResult equals ``kinematics.body_kinematics``
    (fixed and hub-rotating axes) and ``mechanical_energy`` sample by sample."""
    from rotorid.multibody.kinematics import body_kinematics, mechanical_energy
    from rotorid.spec import c1_ramp

    rotor = paper_rotor()
    sim = SimulationSpec(dt=2e-3, duration=0.1, gravity_ramp=0.05, aero_ramp=0.05)
    res = simulate_user_model(rotor, UserModelSpec(bodies_per_blade=4), sim, "aero", paper_aero())
    model = build_user_model(rotor, UserModelSpec(bodies_per_blade=4))
    n = model.n_blade_state
    for k in (0, 17, sim.n_steps):
        t = float(res.time[k])
        g = rotor.gravity * c1_ramp(t, sim.gravity_ramp)
        kin = pot = 0.0
        for b in range(rotor.n_blades):
            zb = np.concatenate([res.q[k, b], res.v[k, b], res.mu[k, b]])
            assert zb.size == n
            for frame, (pos, vel) in (("fixed", (res.position_fixed, res.velocity_fixed)),
                                      ("rotating", (res.position_rotating,
                                                    res.velocity_rotating))):
                x, xd, _, _ = body_kinematics(model, zb, b, t, frame)
                np.testing.assert_allclose(pos[k, b], x, rtol=0, atol=1e-13)
                np.testing.assert_allclose(vel[k, b], xd, rtol=0, atol=1e-12)
            ke, pe = mechanical_energy(model, zb, g)
            kin, pot = kin + ke, pot + pe
        np.testing.assert_allclose(res.kinetic_energy[k], kin, rtol=1e-13)
        np.testing.assert_allclose(res.potential_energy[k], pot, rtol=1e-12, atol=1e-9)


def _synthetic_polar():
    from rotorid.spec import PolarSpec

    a = np.radians(np.linspace(-180.0, 180.0, 73))
    return PolarSpec(alpha=a, cl=1.1 * np.sin(2 * a), cd=0.01 + np.sin(a) ** 2)


@pytest.mark.parametrize("case", ["linear", "corotating-bdf2-lag", "polar"])
def test_compiled_aero_stepping_equals_python_loop(case):
    """``aero_stepper.integrate_aero`` (inflow Newton, strip loads, modified Newton and the
    diagnostics in one compiled loop) reproduces the Python loop of ``simulate_model``."""
    import dataclasses

    aero, spec, corot = paper_aero(), UserModelSpec(bodies_per_blade=4), False
    if case == "corotating-bdf2-lag":
        aero = dataclasses.replace(aero, inflow_time_constant=0.05)
        spec, corot = UserModelSpec(bodies_per_blade=4, bdf_order=2), True
    elif case == "polar":
        aero = dataclasses.replace(aero, lift_model="polar", drag_model="polar",
                                   polar=_synthetic_polar())
    model = build_user_model(paper_rotor(), spec, corotating=corot)
    exc = Excitation(gravity_ramp=0.05, gravity=True, aero=aero, aero_ramp=0.05)
    t = np.arange(151) * 1e-3
    fast = simulate_model(model, t, exc)
    slow = simulate_model(model, t, exc, compiled=False)
    # the Newton tolerance is relative to 1 + |z| (1e-10 here)
    for name in ("q", "v", "mu", "thrust", "lambda_i", "applied_force", "kinetic_energy"):
        a, b = getattr(fast, name), getattr(slow, name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * max(np.abs(b).max(), 1.0),
                                   err_msg=name)
    for name in ("hub_torque", "elastic_energy", "dissipation"):
        a, b = getattr(fast, name), getattr(slow, name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-8 * np.abs(b).max(), err_msg=name)
    np.testing.assert_array_equal(fast.newton_iterations, slow.newton_iterations)


def test_compiled_aero_failure_falls_back_to_the_canonical_error():
    """A step the compiled loop cannot finish is redone by the Python loop, which raises
    the usual error with its diagnostics (here: the inflow Newton given one iteration)."""
    import dataclasses

    from rotorid.aero.inflow import InflowNotConverged

    aero = dataclasses.replace(paper_aero(), inflow_max_iterations=1, inflow_tolerance=1e-14)
    model = build_user_model(paper_rotor(), UserModelSpec(bodies_per_blade=4))
    exc = Excitation(gravity_ramp=0.01, gravity=True, aero=aero, aero_ramp=0.01)
    with pytest.raises(InflowNotConverged) as err:
        simulate_model(model, np.arange(40) * 1e-3, exc)
    assert len(err.value.lambda_history) >= 1


def test_compiled_aero_resumes_after_a_python_step(monkeypatch):
    """A step the compiled loop gives up on is done by the Python loop, and the compiled
    loop takes over again after it: the run equals the all-Python one."""
    import rotorid.multibody.aero_stepper as aero_stepper

    real = aero_stepper.integrate_aero
    calls = []

    def give_up_at_step_7(Z, k0, k1, *args):
        calls.append(k0)
        if k0 <= 7 < k1 and len(calls) == 1:
            return real(Z, k0, 7, *args)  # stops after step 6: "fails" at step 7
        return real(Z, k0, k1, *args)

    monkeypatch.setattr(aero_stepper, "integrate_aero", give_up_at_step_7)
    model = build_user_model(paper_rotor(), UserModelSpec(bodies_per_blade=4))
    exc = Excitation(gravity_ramp=0.02, gravity=True, aero=paper_aero(), aero_ramp=0.02)
    t = np.arange(41) * 1e-3
    resumed = simulate_model(model, t, exc)
    assert calls == [0, 8]  # compiled 0..6, Python step 7, compiled again from 8
    slow = simulate_model(model, t, exc, compiled=False)
    np.testing.assert_allclose(resumed.q, slow.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(resumed.thrust, slow.thrust, rtol=0,
                               atol=1e-10 * np.abs(slow.thrust).max())
    np.testing.assert_allclose(resumed.lambda_i, slow.lambda_i, rtol=0, atol=1e-12)
