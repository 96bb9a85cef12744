"""The augmented Kalman filter on the rotor user model: exact IFT step Jacobians,
constraint projection, dropout and divergence reporting."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rotorid.config import load_problem
from rotorid.estimation.errors import FilterDiverged
from rotorid.estimation.rotor_filter import BladeFilterModel, run_rotor_filter, tangent_basis
from rotorid.multibody.integrator import BDF_COEFFICIENTS, Excitation
from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state
from tests.conftest import ROOT


@pytest.fixture(scope="module", params=[True, False], ids=["corotating", "plain"])
def problem(request):
    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    um = dataclasses.replace(
        pb.user_model, newton_tolerance=1e-12, corotating_bdf=request.param
    )
    sim = dataclasses.replace(pb.simulation, duration=0.06, gravity_ramp=0.02, aero_ramp=0.02)
    return dataclasses.replace(pb, user_model=um, simulation=sim)


def _blade_model(pb, blade=1):
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    m = BladeFilterModel(um, blade, pb.layout("table3").sensors, pb.simulation.dt, exc)
    return m, initial_state(um)[blade_state_slices(um)[blade]]


def test_step_jacobians_equal_central_differences(problem):
    """F and G from the implicit function theorem equal central differences of whole
    converged BDF steps (the oracle; the filter never differentiates steps numerically)."""
    m, x0 = _blade_model(problem)
    rng = np.random.default_rng(3)
    p0 = np.array([40.0, 90.0])
    x = x0.copy()
    for k in range(5):  # move away from the symmetric initial state
        x = m.step(x, p0, k).x_next
    res = m.step(x, p0, 5)
    T, _ = tangent_basis(m, x)
    d = T @ rng.normal(size=T.shape[1])
    d /= np.linalg.norm(d)
    eps = 1e-5

    def fresh_step(xx, pp):
        m._lu = None  # an independent Newton solve from scratch
        return m.step(xx, pp, 5).x_next

    fd = (fresh_step(x + eps * d, p0) - fresh_step(x - eps * d, p0)) / (2 * eps)
    np.testing.assert_allclose(res.F @ d, fd, rtol=0, atol=1e-6 * np.max(np.abs(fd)))
    dp = np.array([1.0, -0.5])
    eps_p = 10.0  # N: the step responds to p nearly linearly; a large step beats round-off
    fdp = (fresh_step(x, p0 + eps_p * dp) - fresh_step(x, p0 - eps_p * dp)) / (2 * eps_p)
    np.testing.assert_allclose(res.G @ dp, fdp, rtol=0, atol=1e-6 * np.max(np.abs(fdp)))


def test_measurement_jacobian_is_exact(problem):
    m, x0 = _blade_model(problem)
    x = m.step(x0, np.zeros(2), 0).x_next
    mr = m.measure(x, np.zeros(2), 1)
    d = np.random.default_rng(0).normal(size=x.size)
    y_plus = m.measure(x + 1e-3 * d, np.zeros(2), 1).y
    np.testing.assert_allclose(y_plus - mr.y, 1e-3 * mr.H_x @ d, rtol=1e-10, atol=1e-14)


def _layout(pb, layout):
    return pb.layout(layout) if isinstance(layout, str) else layout


def _synthetic_measurements(pb, layout):
    """Measurements of the filter's own model, open loop, with the configured noise."""
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    sensors = _layout(pb, layout).sensors
    rng = np.random.default_rng(7)
    n_t = pb.simulation.n_steps + 1
    cols = []
    for b in range(pb.rotor.n_blades):
        m = BladeFilterModel(um, b, sensors, pb.simulation.dt, exc)
        x = initial_state(um)[blade_state_slices(um)[b]]
        p_true = np.array([30.0, 60.0])
        ys = [m.measure(x, p_true, 0).y]
        for k in range(n_t - 1):
            x = m.step(x, p_true, k).x_next
            ys.append(m.measure(x, p_true, k + 1).y)
        cols.append(np.array(ys))
    ys = np.hstack(cols)
    std = np.array([pb.noise.std(s.quantity) for s in sensors] * 2)
    return ys + rng.normal(size=ys.shape) * std


def test_constraints_hold_and_dropout_is_skipped(problem):
    ys = _synthetic_measurements(problem, "table3")
    ys[10:20, 2] = np.nan  # elem4 y drops out for ten samples
    est = run_rotor_filter(problem, problem.layout("table3"), ys)
    assert est.constraint_residual < 1e-9
    assert np.all(np.isnan(est.innovations[10:20, 2]))
    assert np.all(np.isfinite(est.innovations[21:, :]))
    assert np.all(np.isfinite(est.p))
    # The covariance stays a covariance: non-negative variances throughout.
    assert np.all(est.P_diag >= -1e-12 * np.abs(est.P_diag).max())


def test_diverging_filter_names_step_and_time(problem):
    ys = _synthetic_measurements(problem, "table2")
    ys[30, 1] = 1e9  # an absurd sample: the corrected state is thrown far off the rotor
    with pytest.raises(FilterDiverged, match=r"step 3\d, t = 0\.03\d* s") as exc:
        run_rotor_filter(problem, problem.layout("table2"), ys)
    assert "block" in str(exc.value)  # names the blade too


def _python_filter(pb, layout, ys):
    """The filter step by step through the Python path only (``BladeFilterModel.step`` +
    :func:`akf.predict` / :func:`akf.update` + projection): an independent oracle of the
    compiled blade loop (``_rotor_kernels.filter_steps``), which shares only the model
    kernels with it."""
    from rotorid.estimation.akf import FilterState, predict, update
    from rotorid.estimation.rotor_filter import _covariances

    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    sensors = _layout(pb, layout).sensors
    n_s = len(sensors)
    n_x, n_p = um.n_blade_state, um.n_inputs_per_blade
    Qd, P0, Rd = _covariances(pb, n_x, n_p, um.n_q, um.n_q + um.n_v, n_s, sensors)
    xs, ps, pdiag = [], [], []
    for b in range(pb.rotor.n_blades):
        m = BladeFilterModel(um, b, sensors, pb.simulation.dt, exc)
        st = FilterState(initial_state(um)[blade_state_slices(um)[b]].copy(),
                         np.full(n_p, pb.filter.initial_input), P0.copy())
        xb, pbb, db = [st.x], [st.p], [np.diagonal(st.P).copy()]
        for k in range(ys.shape[0] - 1):
            st = predict(st, m, Qd, k)
            st, _ = update(st, ys[k + 1, b * n_s:(b + 1) * n_s], m, Rd, k + 1)
            st = FilterState(m.project(st.x), st.p, st.P)
            xb.append(st.x)
            pbb.append(st.p)
            db.append(np.diagonal(st.P).copy())
        xs.append(xb)
        ps.append(pbb)
        pdiag.append(db)
    sw = lambda a: np.swapaxes(np.array(a), 0, 1)  # noqa: E731 - (blade, t) -> (t, blade)
    return sw(xs), sw(ps), sw(pdiag)


def test_compiled_filter_loop_equals_python_path(problem):
    """The compiled per-blade loop (structured Newton, block elimination, covariance
    products) gives the Python path's estimates and covariances, to the Newton tolerance."""
    ys = _synthetic_measurements(problem, "table3")
    est = run_rotor_filter(problem, problem.layout("table3"), ys)
    x, p, pdiag = _python_filter(problem, "table3", ys)
    scale = np.abs(x).max(axis=(0, 1))
    np.testing.assert_allclose(est.x, x, rtol=0, atol=1e-8 * max(scale.max(), 1.0))
    np.testing.assert_allclose(est.p, p, rtol=1e-7, atol=1e-7 * np.abs(p).max())
    np.testing.assert_allclose(est.P_diag, pdiag, rtol=1e-7, atol=1e-12 * np.abs(pdiag).max())


def _feasible_layout(pb):
    """Strain gauges (flap and lag), a moment bridge and accelerometers (feed-through)."""
    from rotorid.spec import LayoutSpec, SensorSpec

    r0, L = pb.rotor.root_radius, pb.rotor.blade.length
    sens = [SensorSpec(None, "strain", "flap", "local", r0 + f * L, 0.03)
            for f in (0.2, 0.45, 0.7)]
    sens += [SensorSpec(None, "strain", "lag", "local", r0 + 0.35 * L, 0.03),
             SensorSpec(None, "bending_moment", "flap", "local", r0 + 0.1 * L),
             SensorSpec(None, "acceleration", "normal", "local", r0 + 0.8 * L),
             SensorSpec(None, "acceleration", "chordwise", "local", r0 + 0.95 * L),
             SensorSpec("elem4", "position", "z", "rotating")]
    return LayoutSpec("feasible", tuple(sens))


def test_compiled_filter_loop_equals_python_path_feasible_sensors(problem):
    """Strains, moments and accelerations (dense rows, feed-through): the compiled loop's
    sparse-row update and the Python path's dense ``akf.update`` give the same estimates."""
    layout = _feasible_layout(problem)
    ys = _synthetic_measurements(problem, layout)
    est = run_rotor_filter(problem, layout, ys)
    x, p, pdiag = _python_filter(problem, layout, ys)
    scale = np.abs(x).max(axis=(0, 1))
    np.testing.assert_allclose(est.x, x, rtol=0, atol=1e-8 * max(scale.max(), 1.0))
    np.testing.assert_allclose(est.p, p, rtol=1e-7, atol=1e-7 * np.abs(p).max())
    np.testing.assert_allclose(est.P_diag, pdiag, rtol=1e-7, atol=1e-12 * np.abs(pdiag).max())
    # the posterior sensor values are the measurement function of the posterior
    m, _ = _blade_model(problem)
    m = BladeFilterModel(m.um, 0, layout.sensors, problem.simulation.dt, m.exc)
    k = 37
    np.testing.assert_allclose(est.y_post[k, :len(layout.sensors)],
                               m.measure(est.x[k, 0], est.p[k, 0], k).y, rtol=1e-12)


def _stepped_model(pb, n_steps=5):
    m, x = _blade_model(pb)
    for k in range(n_steps):
        x = m.step(x, np.array([40.0, 90.0]), k).x_next
    return m, x


def test_block_elimination_solves_the_newton_matrix(problem):
    """``factor_newton`` + ``solve_newton`` (Schur complement on the kinematic rows) solve
    with the exact Newton matrix as a dense LU does."""
    from rotorid.estimation import _rotor_kernels as rk
    from rotorid.multibody.stepper import blade_generator_matrix
    from rotorid.multibody.system import blade_residual

    m, x = _stepped_model(problem)
    um = m.um
    omega, w, a0, a1, nh, mass, inertia, c_in, c_out, kst, beta, chain_par, damp, c_ac = (
        m._consts[:14])
    rng = np.random.default_rng(5)
    zdot = rng.normal(size=x.size)
    P = np.array([0.0, 0.0, 40.0, 90.0])
    _, J, _, _ = blade_residual(x, zdot, 0.7, omega, 9.81, nh, mass, inertia, c_in, c_out,
                                kst, beta, chain_par, damp, P, c_ac, np.zeros((4, 3)),
                                np.zeros((4, 3, 3)), np.zeros(3), False, True)
    dt = problem.simulation.dt
    J = J + np.diag(a0 / dt * m._E) + w * m._E[:, None] * blade_generator_matrix(nh, um.n_bodies)
    blocks = np.empty((4, x.size // 2, x.size // 2))
    assert rk.factor_newton(J, blocks)
    r = rng.normal(size=x.size)
    out = np.empty_like(r)
    rk.solve_newton(blocks, r, out)
    expected = np.linalg.solve(J, r)
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-10 * np.abs(expected).max())


def test_structured_covariance_equals_dense_product(problem):
    """The prediction ``F_a P F_a^T + Q`` from the ``(v, mu)`` rows and the Newton blocks
    equals the dense product with the whole ``F`` (``propagate_covariance``)."""
    from rotorid.estimation import _rotor_kernels as rk
    from rotorid.estimation._kernels import propagate_covariance

    m, x = _stepped_model(problem)
    res = m.step(x, np.array([40.0, 90.0]), 5)
    n, n_p = m.n_x, m.n_p
    half = n // 2
    n_a = n + n_p
    rng = np.random.default_rng(11)
    A = rng.normal(size=(n_a, n_a)) * np.r_[np.full(n, 1e-3), np.full(n_p, 10.0)]
    P = A @ A.T
    q = rng.uniform(1e-9, 1e-6, size=n_a)
    dense, *_ = propagate_covariance(res.F, res.G, P, q, np.zeros((0, 0)))
    h = problem.simulation.dt
    structured, *_ = rk.propagate_structured(
        P, np.ascontiguousarray(res.F[half:]), np.ascontiguousarray(res.G[half:]), m._blocks,
        -BDF_COEFFICIENTS[1][1] / h, m.um.frame_rate, h, m.um.n_hinges, m.um.n_bodies, q)
    np.testing.assert_allclose(structured, dense, rtol=0, atol=1e-11 * np.abs(dense).max())


def test_initial_hinge_angles_start_the_filter_there(problem):
    """``filter.initial_hinge_angles_deg``: the estimate starts at the given angles, and on
    measurements of a rotor that started there its first innovations are far smaller
    than from the default straight start."""
    angles = {"lag": np.radians(-2.0), "flap": np.radians(3.0)}
    um = build_user_model(problem.rotor, problem.user_model, problem.filter.unknown_inputs,
                          corotating=problem.user_model.corotating_bdf)
    exc = Excitation(gravity_ramp=problem.simulation.gravity_ramp, gravity=True, aero=None)
    sensors = problem.layout("table3").sensors
    start = tuple(angles[k] for k in um.chain.kinds)
    cols = []
    for b in range(problem.rotor.n_blades):
        m = BladeFilterModel(um, b, sensors, problem.simulation.dt, exc)
        x = initial_state(um, hinge_angles=start)[blade_state_slices(um)[b]]
        ys = [m.measure(x, np.zeros(2), 0).y]
        for k in range(problem.simulation.n_steps):
            x = m.step(x, np.zeros(2), k).x_next
            ys.append(m.measure(x, np.zeros(2), k + 1).y)
        cols.append(np.array(ys))
    ys = np.hstack(cols)
    straight = run_rotor_filter(problem, problem.layout("table3"), ys)
    filt = dataclasses.replace(problem.filter, initial_hinge_angles=tuple(angles.items()))
    started = run_rotor_filter(dataclasses.replace(problem, filter=filt),
                               problem.layout("table3"), ys)
    for b in range(problem.rotor.n_blades):
        np.testing.assert_allclose(started.x[0, b, :um.n_hinges], start, atol=1e-15)
    early = slice(1, 11)
    assert (np.abs(started.innovations[early]).max()
            < 1e-3 * np.abs(straight.innovations[early]).max())


def test_non_finite_state_is_a_newton_failure_not_a_converged_step(problem):
    m, x = _blade_model(problem)
    x = x.copy()
    x[5] = np.nan
    with pytest.raises(FilterDiverged, match="Newton"):
        m.step(x, np.zeros(2), 0)


def test_a_single_sample_gives_the_initial_state():
    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    n_s = len(pb.layout("table2").sensors) * pb.rotor.n_blades
    est = run_rotor_filter(pb, pb.layout("table2"), np.zeros((1, n_s)))
    assert est.x.shape[0] == 1 and np.isfinite(est.newton_iterations_per_step)


def test_compiled_filter_loop_equals_python_path_with_dummies(problem):
    """Dummy pseudo-measurements (elastic offsets of the input bodies) on an
    accelerometer layout: compiled loop and Python path (``akf.update(dummy_measure=)``)
    agree, and the dummies are not in the NIS or the innovations."""
    from rotorid.spec import LayoutSpec

    full = _feasible_layout(problem)
    layout = LayoutSpec("accel", tuple(s for s in full.sensors if s.quantity == "acceleration"))
    pb = dataclasses.replace(problem, filter=dataclasses.replace(
        problem.filter, dummy_measurements=("accel",), dummy_std=0.05))
    ys = _synthetic_measurements(pb, layout)
    est = run_rotor_filter(pb, layout, ys)
    no_dummy = run_rotor_filter(problem, layout, ys)
    assert est.innovations.shape[1] == 2 * len(layout.sensors)
    assert np.max(np.abs(est.p - no_dummy.p)) > 1e-6  # the dummies act
    x, p, pdiag = _python_filter_dummy(pb, layout, ys)
    scale = np.abs(x).max(axis=(0, 1))
    np.testing.assert_allclose(est.x, x, rtol=0, atol=1e-8 * max(scale.max(), 1.0))
    np.testing.assert_allclose(est.p, p, rtol=1e-7, atol=1e-7 * np.abs(p).max())
    np.testing.assert_allclose(est.P_diag, pdiag, rtol=1e-7, atol=1e-12 * np.abs(pdiag).max())


def _python_filter_dummy(pb, layout, ys):
    from rotorid.estimation.akf import FilterState, predict, update
    from rotorid.estimation.rotor_filter import _covariances

    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    n_s = len(layout.sensors)
    n_x, n_p = um.n_blade_state, um.n_inputs_per_blade
    Qd, P0, Rd = _covariances(pb, n_x, n_p, um.n_q, um.n_q + um.n_v, n_s, layout.sensors)
    xs, ps, pdiag = [], [], []
    for b in range(pb.rotor.n_blades):
        m = BladeFilterModel(um, b, layout.sensors, pb.simulation.dt, exc, um.input_bodies)
        st = FilterState(initial_state(um)[blade_state_slices(um)[b]].copy(),
                         np.full(n_p, pb.filter.initial_input), P0.copy())
        xb, pbb, db = [st.x], [st.p], [np.diagonal(st.P).copy()]
        for k in range(ys.shape[0] - 1):
            st = predict(st, m, Qd, k)
            st, _ = update(st, ys[k + 1, b * n_s:(b + 1) * n_s], m, Rd, k + 1,
                           dummy_std=pb.filter.dummy_std, dummy_measure=m.measure_dummy)
            st = FilterState(m.project(st.x), st.p, st.P)
            xb.append(st.x)
            pbb.append(st.p)
            db.append(np.diagonal(st.P).copy())
        xs.append(xb)
        ps.append(pbb)
        pdiag.append(db)
    sw = lambda a: np.swapaxes(np.array(a), 0, 1)  # noqa: E731
    return sw(xs), sw(ps), sw(pdiag)
