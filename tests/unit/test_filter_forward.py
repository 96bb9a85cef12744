"""The augmented filter's model in forward flight (issue 14): the blade pitch follows known,
time-varying collective and cyclic controls at the blade azimuth, gravity is along the
tilted shaft's hub axes. Oracles: the user model's own gravity-only integrator (a second
implementation of the same BDF1 step), central differences of whole converged steps, and
the Python path (akf predict/update) for the compiled loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rotorid.config import load_problem
from rotorid.estimation.rotor_filter import (
    STEADY_FORWARD_FLIGHT,
    BladeFilterModel,
    filter_gravity,
    run_rotor_filter,
    tangent_basis,
)
from rotorid.multibody.integrator import Excitation
from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state
from tests.conftest import ROOT

TILT = np.radians(6.0)


@pytest.fixture(scope="module", params=[True, False], ids=["corotating", "plain"])
def problem(request):
    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    um = dataclasses.replace(pb.user_model, newton_tolerance=1e-12,
                             corotating_bdf=request.param)
    sim = dataclasses.replace(pb.simulation, duration=0.05, gravity_ramp=0.02, aero_ramp=0.02)
    rotor = dataclasses.replace(pb.rotor, shaft_tilt=TILT, cyclic_cos=np.radians(1.5),
                                cyclic_sin=np.radians(-4.0))
    return dataclasses.replace(pb, rotor=rotor, user_model=um, simulation=sim)


def _controls(pb, n_t):
    """Time-varying known controls (the trim acting during the run), rad."""
    t = np.arange(n_t) * pb.simulation.dt
    return np.stack([pb.rotor.collective + 0.02 * np.sin(2 * np.pi * 7.0 * t),
                     pb.rotor.cyclic_cos + 0.5 * t,
                     pb.rotor.cyclic_sin - 0.02 * np.cos(2 * np.pi * 5.0 * t)], axis=1)


def _model(pb, blade=1, sensors="table3", controls=None, gravity=None):
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    sens = pb.layout(sensors).sensors if isinstance(sensors, str) else sensors
    n_t = pb.simulation.n_steps + 1
    ctrl = _controls(pb, n_t) if controls is None else controls
    g = filter_gravity(pb) if gravity is None else gravity
    m = BladeFilterModel(um, blade, sens, pb.simulation.dt, exc, controls=ctrl,
                         gravity_hub=g)
    return m, initial_state(um)[blade_state_slices(um)[blade]]


def test_filter_gravity_is_the_tilted_shafts():
    # gravity_hub: -g (sin a, 0, cos a); hover exactly (0, g)
    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    assert filter_gravity(pb) == (0.0, pb.rotor.gravity)
    tilted = dataclasses.replace(pb, rotor=dataclasses.replace(pb.rotor, shaft_tilt=TILT))
    gx, gz = filter_gravity(tilted)
    assert gx == pytest.approx(9.81 * np.sin(TILT), rel=1e-15)
    assert gz == pytest.approx(9.81 * np.cos(TILT), rel=1e-15)


def test_open_loop_steps_equal_the_user_models_integrator(problem):
    """The filter's model stepped open loop with the inputs held equals the user model's
    gravity-only integrator (multibody.stepper.integrate_compiled, its own Newton) with
    the same controls and tilted gravity, to the Newton tolerance; and differs from the
    hover model (collective only, gravity along the shaft) by far more."""
    from rotorid.multibody.stepper import integrate_compiled
    from rotorid.multibody.system import mass_diagonal

    pb = problem
    m, x0 = _model(pb, blade=0)
    um = m.um
    n_t = pb.simulation.n_steps + 1
    ctrl = _controls(pb, n_t)
    p = np.array([300.0, 700.0])
    xs = [x0]
    for k in range(n_t - 1):
        xs.append(m.step(xs[-1], p, k).x_next)
    X = np.array(xs)

    nb, n = um.n_blades, um.n_blade_state
    Z = np.zeros((n_t, nb * n))
    Z[0] = initial_state(um)
    Pb = np.zeros((nb, um.n_bodies))
    Pb[:, list(um.input_bodies)] = p
    gx, gz = filter_gravity(pb)
    ok = integrate_compiled(
        Z, 0, n_t - 1, np.arange(n_t) * pb.simulation.dt, 1, nb, um.n_hinges,
        um.bodies.mass, um.bodies.inertia, um.c_inner, um.c_outer, um.stiffness,
        um.spec.structural_damping, um.chain.params.copy(), um.chain.damping, um.rotor.omega,
        gz, pb.simulation.gravity_ramp, Pb, um.c_ac, mass_diagonal(um), 1e-12, 20,
        np.zeros((n_t, nb)), np.zeros(n_t), np.zeros((nb, n, n)), np.zeros(nb),
        np.zeros(nb), np.zeros(nb, dtype=np.bool_), um.frame_rate, gx, ctrl,
    )
    assert ok
    oracle = Z[:, :n]
    q = slice(0, um.n_q)  # positions, angles and Euler parameters
    # both converge each step to 1e-12 (relative): their states agree to ~1e-10
    np.testing.assert_allclose(X[:, q], oracle[:, q], rtol=0, atol=1e-9)
    # the same run in the hover model is far off: the test sees controls and tilt
    h, _ = _model(pb, blade=0, controls=np.tile([pb.rotor.collective, 0.0, 0.0], (n_t, 1)),
                  gravity=(0.0, pb.rotor.gravity))
    xh = x0
    for k in range(n_t - 1):
        xh = h.step(xh, p, k).x_next
    assert np.max(np.abs(xh[q] - oracle[-1, q])) > 1e3 * 1e-9


def test_step_jacobians_equal_central_differences_forward(problem):
    """F and G of a step with cyclic pitch, controls changing between steps and tilted
    gravity equal central differences of whole converged steps."""
    m, x0 = _model(problem)
    rng = np.random.default_rng(5)
    p0 = np.array([40.0, 90.0])
    x = x0.copy()
    for k in range(20):
        x = m.step(x, p0, k).x_next
    res = m.step(x, p0, 20)
    T, _ = tangent_basis(m, x)
    d = T @ rng.normal(size=T.shape[1])
    d /= np.linalg.norm(d)
    eps = 1e-5

    def fresh_step(xx, pp):
        m._lu = None  # an independent Newton solve from scratch
        return m.step(xx, pp, 20).x_next

    fd = (fresh_step(x + eps * d, p0) - fresh_step(x - eps * d, p0)) / (2 * eps)
    # central differences of steps converged to 1e-12: ~1e-7 relative
    np.testing.assert_allclose(res.F @ d, fd, rtol=0, atol=1e-6 * np.max(np.abs(fd)))
    dp = np.array([1.0, -0.5])
    eps_p = 10.0
    fdp = (fresh_step(x, p0 + eps_p * dp) - fresh_step(x, p0 - eps_p * dp)) / (2 * eps_p)
    np.testing.assert_allclose(res.G @ dp, fdp, rtol=0, atol=1e-6 * np.max(np.abs(fdp)))
    # the measurement Jacobian at the step's controls (strain in the pitched section)
    from tests.unit.test_rotor_filter import _feasible_layout

    mf, _ = _model(problem, sensors=_feasible_layout(problem).sensors)
    mr = mf.measure(x, p0, 21)
    e = 1e-6
    fdm = (mf.measure(x + e * d, p0, 21).y - mf.measure(x - e * d, p0, 21).y) / (2 * e)
    np.testing.assert_allclose(mr.H_x @ d, fdm, rtol=1e-6, atol=1e-9 * np.abs(fdm).max())


def _synthetic(pb, sensors, ctrl):
    rng = np.random.default_rng(11)
    n_t = pb.simulation.n_steps + 1
    cols = []
    for b in range(pb.rotor.n_blades):
        m, x = _model(pb, blade=b, sensors=sensors, controls=ctrl)
        p_true = np.array([30.0, 60.0])
        ys = [m.measure(x, p_true, 0).y]
        for k in range(n_t - 1):
            x = m.step(x, p_true, k).x_next
            ys.append(m.measure(x, p_true, k + 1).y)
        cols.append(np.array(ys))
    ys = np.hstack(cols)
    std = np.array([pb.noise.std(s.quantity) for s in sensors] * pb.rotor.n_blades)
    return ys + rng.normal(size=ys.shape) * std


def _python_filter(pb, sensors, ys, ctrl):
    from rotorid.estimation.akf import FilterState, predict, update
    from rotorid.estimation.rotor_filter import _covariances

    n_s = len(sensors)
    xs, ps = [], []
    for b in range(pb.rotor.n_blades):
        m, x0 = _model(pb, blade=b, sensors=sensors, controls=ctrl)
        um = m.um
        Qd, P0, Rd = _covariances(pb, m.n_x, m.n_p, um.n_q, um.n_q + um.n_v, n_s, sensors)
        st = FilterState(x0.copy(), np.full(m.n_p, pb.filter.initial_input), P0.copy())
        xb, pbb = [st.x], [st.p]
        for k in range(ys.shape[0] - 1):
            st = predict(st, m, Qd, k)
            st, _ = update(st, ys[k + 1, b * n_s:(b + 1) * n_s], m, Rd, k + 1)
            st = FilterState(m.project(st.x), st.p, st.P)
            xb.append(st.x)
            pbb.append(st.p)
        xs.append(xb)
        ps.append(pbb)
    return np.swapaxes(np.array(xs), 0, 1), np.swapaxes(np.array(ps), 0, 1)


@pytest.mark.parametrize("layout", ["table3", "feasible"])
def test_compiled_loop_equals_python_path_forward(problem, layout):
    """The compiled loop (controls written per step into each blade's chain, tilted
    gravity in the step and in the accelerometers' specific force) gives the Python
    path's estimates; the posterior sensor values are the measurement function at the
    sample's controls."""
    from tests.unit.test_rotor_filter import _feasible_layout

    pb = problem
    lay = pb.layout("table3") if layout == "table3" else _feasible_layout(pb)
    n_t = pb.simulation.n_steps + 1
    ctrl = _controls(pb, n_t)
    ys = _synthetic(pb, lay.sensors, ctrl)
    est = run_rotor_filter(pb, lay, ys, controls=ctrl)
    x, p = _python_filter(pb, lay.sensors, ys, ctrl)
    scale = np.abs(x).max()
    np.testing.assert_allclose(est.x, x, rtol=0, atol=1e-8 * max(scale, 1.0))
    np.testing.assert_allclose(est.p, p, rtol=1e-7, atol=1e-7 * np.abs(p).max())
    np.testing.assert_array_equal(est.controls, ctrl)
    m, _ = _model(pb, blade=0, sensors=lay.sensors, controls=ctrl)
    k = 37
    np.testing.assert_allclose(est.y_post[k, :len(lay.sensors)],
                               m.measure(est.x[k, 0], est.p[k, 0], k).y, rtol=1e-10,
                               atol=1e-12)


def test_steady_gain_falls_back_to_full_in_forward_flight(problem):
    pb = dataclasses.replace(problem, filter=dataclasses.replace(problem.filter, gain="steady"))
    n_t = 6
    ctrl = _controls(pb, n_t)
    ys = _synthetic(dataclasses.replace(
        pb, simulation=dataclasses.replace(pb.simulation, duration=0.005)),
        pb.layout("table3").sensors, ctrl)
    est = run_rotor_filter(pb, pb.layout("table3"), ys, controls=ctrl)
    assert est.gain == "full"
    assert est.steady_fraction == 0.0
    assert STEADY_FORWARD_FLIGHT in est.warnings


def test_controls_of_wrong_shape_are_refused(problem):
    ys = np.zeros((4, 2 * len(problem.layout("table3").sensors)))
    with pytest.raises(ValueError, match=r"controls of shape \(4, 2\)"):
        run_rotor_filter(problem, problem.layout("table3"), ys, controls=np.zeros((4, 2)))


def test_predictor_carrying_its_error_saves_newton_iterations(problem):
    """Forward flight: the Newton predictor with the last steps' errors carried over (the
    cyclic pitch and the tilted gravity break the equivariance its linearisation relies
    on) converges to the same steps within the Newton tolerance, in fewer iterations."""
    from rotorid.estimation import _rotor_kernels as rk

    pb = problem
    lay = pb.layout("table3")
    ctrl = _controls(pb, pb.simulation.n_steps + 1)
    ys = _synthetic(pb, lay.sensors, ctrl)
    orig = rk.filter_steps
    runs = {}
    for carry in (0, 1):
        rk.filter_steps = lambda *a, c=carry: orig(*a, c)
        try:
            runs[carry] = run_rotor_filter(pb, lay, ys, controls=ctrl)
        finally:
            rk.filter_steps = orig
    off, on = runs[0], runs[1]
    scale = max(np.abs(off.x).max(), 1.0)
    np.testing.assert_allclose(on.x, off.x, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(on.p, off.p, rtol=1e-8, atol=1e-8 * np.abs(off.p).max())
    assert not np.array_equal(on.x, off.x)  # the start did change
    # measured 2.47 against 3.49 iterations a step (tolerance 1e-12, ramps in 0.02 s)
    assert on.newton_iterations_per_step < 0.85 * off.newton_iterations_per_step
