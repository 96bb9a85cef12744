"""The harmonic input model (``filter.input_model: harmonic``): the expansion kernels, the
exact Jacobians ``G T`` and ``D T`` against finite differences, the linear oracle (zero
steady lag for a sinusoidal force, the random walk's lag equal to the steady-state
Kalman filter's frequency response), and the compiled rotor loop against the Python path.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from rotorid.config import load_problem
from rotorid.estimation.akf import run_filter
from rotorid.estimation.input_model import (
    HarmonicInputModel,
    InputModel,
    basis_matrix,
    expand_columns,
    expand_inputs,
    harmonic_basis,
    physical_inputs,
)
from rotorid.estimation.model import bdf1_spring_mass_damper
from rotorid.estimation.rotor_filter import BladeFilterModel, run_rotor_filter
from rotorid.multibody.integrator import Excitation
from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state
from tests.conftest import ROOT
from tests.unit import test_rotor_filter as trf


def test_expansion_kernels_equal_the_basis_matrix():
    """``p = T c``, ``G T`` and ``T P T^T`` from the kernels equal the explicit matrix."""
    rng = np.random.default_rng(1)
    H, n_p, psi = 3, 2, 0.83
    T = np.zeros((n_p, n_p * (2 * H + 1)))
    for j in range(n_p):  # written out from the definition, not from the kernels
        T[j, j * 7] = 1.0
        for h in range(1, H + 1):
            T[j, j * 7 + 2 * h - 1] = np.cos(h * psi)
            T[j, j * 7 + 2 * h] = np.sin(h * psi)
    np.testing.assert_allclose(basis_matrix(psi, H, n_p), T, rtol=0, atol=1e-15)
    t = np.empty(7)
    harmonic_basis(psi, H, t)
    c = rng.normal(size=14)
    p = np.empty(2)
    expand_inputs(c, t, p)
    np.testing.assert_allclose(p, T @ c, rtol=1e-14, atol=1e-14)
    G = rng.normal(size=(5, 2))
    Gc = np.empty((5, 14))
    expand_columns(G, t, Gc)
    np.testing.assert_allclose(Gc, G @ T, rtol=1e-14, atol=1e-14)
    A = rng.normal(size=(4, 14, 14))
    P = A @ np.swapaxes(A, 1, 2)
    psis = np.array([0.1, 1.0, 2.0, 3.0])
    pp, Ppp = physical_inputs(rng.normal(size=(4, 14)), P, psis, H)
    for i, ps in enumerate(psis):
        Ti = basis_matrix(ps, H, n_p)
        np.testing.assert_allclose(Ppp[i], Ti @ P[i] @ Ti.T, rtol=1e-12, atol=1e-12)
    assert pp.shape == (4, 2)
    im = InputModel("harmonic", 2, (1.0, 0.5, 0.25))
    np.testing.assert_array_equal(im.q_diag(2), [1, .5, .5, .25, .25] * 2)
    assert im.coefficient_names(["elem3"]) == ["p.elem3.0", "p.elem3.1c", "p.elem3.1s",
                                               "p.elem3.2c", "p.elem3.2s"]


@pytest.fixture(scope="module")
def problem():
    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    um = dataclasses.replace(pb.user_model, newton_tolerance=1e-12, corotating_bdf=False)
    sim = dataclasses.replace(pb.simulation, duration=0.06, gravity_ramp=0.02, aero_ramp=0.02)
    return dataclasses.replace(pb, user_model=um, simulation=sim)


def _harmonic(pb, H=2, q=(1.0, 0.5, 0.2)):
    return dataclasses.replace(pb, filter=dataclasses.replace(
        pb.filter, input_model="harmonic", input_harmonics=H, q_input_harmonics=q))


def test_harmonic_jacobians_equal_central_differences(problem):
    """``G_c = G T(psi_{k+1})`` and ``D_c = D T(psi_k)`` (accelerometers: feed-through)
    equal central differences of the wrapped blade model's step and measurement in c."""
    um = build_user_model(problem.rotor, problem.user_model, problem.filter.unknown_inputs)
    exc = Excitation(gravity_ramp=0.02, gravity=True, aero=None)
    layout = trf._feasible_layout(problem)
    inner = BladeFilterModel(um, 1, layout.sensors, problem.simulation.dt, exc)
    m = HarmonicInputModel(inner, lambda k: inner._time(k)[1] + 0.4, 2)  # psi != 0
    x = initial_state(um)[blade_state_slices(um)[1]]
    c = np.array([40.0, 5.0, -3.0, 2.0, 1.0, 90.0, -4.0, 6.0, 1.5, -2.0])
    for k in range(4):
        x = m.step(x, c, k).x_next
    res = m.step(x, c, 4)
    meas = m.measure(res.x_next, c, 5)
    rng = np.random.default_rng(5)
    d = rng.normal(size=10)
    eps = 10.0  # N: the step is nearly linear in the force; a large step beats round-off

    def step(cc):
        inner._lu = None  # an independent Newton solve
        return m.step(x, cc, 4).x_next

    fd = (step(c + eps * d) - step(c - eps * d)) / (2 * eps)
    np.testing.assert_allclose(res.G @ d, fd, rtol=0, atol=1e-6 * np.abs(fd).max())
    fdy = (m.measure(res.x_next, c + eps * d, 5).y
           - m.measure(res.x_next, c - eps * d, 5).y) / (2 * eps)
    assert np.abs(meas.H_p).max() > 0  # the accelerometers see the force
    np.testing.assert_allclose(meas.H_p @ d, fdy, rtol=0, atol=1e-8 * np.abs(fdy).max())


def test_zero_harmonics_is_the_random_walk(problem):
    """H = 0 (one coefficient per input, T = I) runs the harmonic code path and gives
    the random walk's estimates (the expansion is the identity there)."""
    ys = trf._synthetic_measurements(problem, "table3")
    rw = run_rotor_filter(problem, problem.layout("table3"), ys)
    h0 = run_rotor_filter(_harmonic(problem, 0, (problem.filter.q_input,)),
                          problem.layout("table3"), ys)
    assert h0.input_model == "harmonic" and h0.input_coefficients is not None
    np.testing.assert_allclose(h0.x, rw.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(h0.p, rw.p, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(h0.P_diag, rw.P_diag, rtol=1e-12, atol=1e-18)


def _python_harmonic(pb, layout, ys, H):
    """The harmonic filter through the Python path only (``HarmonicInputModel`` around
    ``BladeFilterModel``, ``akf.predict`` / ``update``): the oracle of the compiled loop's
    expansion (which shares only the expansion kernels and the model kernels with it)."""
    from rotorid.estimation.akf import FilterState, predict, update
    from rotorid.estimation.rotor_filter import _covariances

    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    sensors = layout.sensors
    n_s, n_x, n_p = len(sensors), um.n_blade_state, um.n_inputs_per_blade
    im = pb.filter.inputs()
    n_c = im.n_states(n_p)
    Qd, P0, Rd = _covariances(pb, n_x, n_p, um.n_q, um.n_q + um.n_v, n_s, sensors)
    Qd = np.concatenate((Qd[:n_x], im.q_diag(n_p)))
    P0 = np.diag(np.concatenate((np.diagonal(P0)[:n_x], np.full(n_c, pb.filter.p0_input))))
    out_p = []
    for b in range(pb.rotor.n_blades):
        inner = BladeFilterModel(um, b, sensors, pb.simulation.dt, exc)
        m = HarmonicInputModel(inner, lambda k, inner=inner: inner._time(k)[1], H)
        st = FilterState(initial_state(um)[blade_state_slices(um)[b]].copy(), np.zeros(n_c),
                         P0.copy())
        pb_ = [m._T(0) @ st.p]
        for k in range(ys.shape[0] - 1):
            st = predict(st, m, Qd, k)
            st, _ = update(st, ys[k + 1, b * n_s:(b + 1) * n_s], m, Rd, k + 1)
            st = FilterState(m.project(st.x), st.p, st.P)
            pb_.append(m._T(k + 1) @ st.p)
        out_p.append(pb_)
    return np.swapaxes(np.array(out_p), 0, 1)


def test_compiled_harmonic_loop_equals_python_path(problem):
    """Accelerometers and strains (feed-through ``D T``): the compiled loop's expansion
    gives the Python path's inputs; a dropout's Python steps join in seamlessly."""
    pb = _harmonic(problem)
    layout = trf._feasible_layout(problem)
    ys = trf._synthetic_measurements(problem, layout)
    est = run_rotor_filter(pb, layout, ys)
    p = _python_harmonic(pb, layout, ys, 2)
    np.testing.assert_allclose(est.p, p, rtol=1e-7, atol=1e-7 * np.abs(p).max())
    # the covariance of the physical inputs is T P_c T^T of the coefficients'
    T = basis_matrix(est.timebase.psi[-1] + np.pi, 2, 2)  # blade 1 of 2
    np.testing.assert_allclose(est.P_input[-1, 1], T @ est.input_coefficients_cov[-1, 1] @ T.T,
                               rtol=1e-12, atol=0)
    ys_drop = ys.copy()
    ys_drop[20:25, 0] = np.nan  # the Python path takes these steps
    est_d = run_rotor_filter(pb, layout, ys_drop)
    assert np.all(np.isnan(est_d.innovations[20:25, 0]))
    p_d = _python_harmonic(pb, layout, ys_drop, 2)  # akf.update skips the NaN channel
    np.testing.assert_allclose(est_d.p, p_d, rtol=1e-7, atol=1e-7 * np.abs(p_d).max())


# -- the linear oracle: a mass-spring-damper under a sinusoidal force --------------------

OMEGA = 2 * np.pi  # rad/s, the "rotor speed" of the azimuth psi = OMEGA t (1/rev at 60 rpm)
DT = 1e-3


def _msd():
    # 1 kg, 3 Hz, 10 % damping, position and velocity measured
    k = (2 * np.pi * 3.0) ** 2
    return bdf1_spring_mass_damper(1.0, 2 * 0.1 * np.sqrt(k), k, DT, position_sensors=(0,),
                                   velocity_sensors=(0,))


def _simulate(model, force, n):
    """Noise-free measurements ``y_{k+1} = C x_{k+1}``, ``x_{k+1} = A x_k + B p(t_{k+1})``
    (the force at the step's end, as the filter's BDF1 step), rows k = 1 .. n."""
    x = np.zeros(model.n_x)
    ys = []
    for k in range(n):
        x = model.A @ x + model.B[:, 0] * force((k + 1) * DT)
        ys.append(model.C @ x)
    return np.array(ys)


def _fit(t, p):
    """Mean, cosine and sine amplitudes of ``p`` at OMEGA (least squares)."""
    A = np.column_stack((np.ones_like(t), np.cos(OMEGA * t), np.sin(OMEGA * t)))
    return np.linalg.lstsq(A, p, rcond=None)[0]


R_MSD = np.array([1e-6, 1e-4])  # m^2, m^2/s^2


def test_harmonic_model_tracks_a_sinusoidal_force_without_lag():
    """The force 20 + 8 cos(psi) - 5 sin(2 psi) lies in the model's span: the filter
    (noise-free data, small coefficient noise) follows it with no steady error or lag."""
    lin = _msd()

    def force(t):
        return 20.0 + 8.0 * np.cos(OMEGA * t) - 5.0 * np.sin(2 * OMEGA * t)

    n = 6000
    ys = _simulate(lin, force, n)
    m = HarmonicInputModel(lin, lambda k: OMEGA * k * DT, 2)
    Q = np.concatenate(([1e-12, 1e-12], np.full(5, 1e-4)))
    res = run_filter(m, ys, np.zeros(2), np.zeros(5), np.diag([1e-6, 1e-4] + [1e4] * 5), Q,
                     R_MSD, dt=DT)
    t = res.time  # row k at t_k (row 0: the initial state)
    p_hat = np.array([m._T(k) @ c for k, c in enumerate(res.p)])[:, 0]
    late = t > 4.0
    err = np.abs(p_hat[late] - force(t[late]))
    assert err.max() < 1e-3 * 8.0  # 0.1 % of the 1/rev amplitude: no lag, no bias
    np.testing.assert_allclose(res.p[-1], [20.0, 8.0, 0.0, 0.0, -5.0], rtol=0, atol=1e-2)


@pytest.mark.parametrize("q_input", [1e-2, 1.0])
def test_random_walk_lag_equals_the_steady_state_kalman_filter(q_input):
    """The random walk follows a 1/rev force with the amplitude and phase of the
    steady-state Kalman filter's frequency response (DARE gain ``K``, closed-loop map
    ``x+ = (I - K H) F_a x+ + K y``) at z = exp(i OMEGA dt) - a lag the harmonic model
    does not have."""
    lin = _msd()
    n_x = 2
    Fa = np.block([[lin.A, lin.B], [np.zeros((1, n_x)), np.eye(1)]])
    Ha = np.hstack((lin.C, np.zeros((2, 1))))
    Q = np.array([1e-12, 1e-12, q_input])
    P_prior = scipy.linalg.solve_discrete_are(Fa.T, Ha.T, np.diag(Q), np.diag(R_MSD))
    K = P_prior @ Ha.T @ np.linalg.inv(Ha @ P_prior @ Ha.T + np.diag(R_MSD))
    z = np.exp(1j * OMEGA * DT)
    X = np.linalg.solve(z * np.eye(n_x) - lin.A, lin.B[:, 0] * z)  # truth per unit force
    Xa = np.linalg.solve(z * np.eye(3) - (np.eye(3) - K @ Ha) @ Fa, K @ lin.C @ X * z)
    gain, lag = abs(Xa[-1]), -np.angle(Xa[-1])

    def force(t):
        return 10.0 * np.cos(OMEGA * t)

    n = 8000
    ys = _simulate(lin, force, n)
    res = run_filter(lin, ys, np.zeros(2), np.zeros(1), np.diag([1e-6, 1e-4, 1e4]), Q, R_MSD,
                     dt=DT)
    t = res.time
    late = t > 5.0
    _, a, b = _fit(t[late], res.p[late, 0])
    # p_hat = 10 gain cos(OMEGA t - lag) = 10 gain (cos lag cos + sin lag sin)
    np.testing.assert_allclose(np.hypot(a, b) / 10.0, gain, rtol=1e-3, atol=0)
    np.testing.assert_allclose(np.arctan2(b, a), lag, rtol=0, atol=1e-3)
    assert lag > 0.01  # a real lag (0.6 deg or more) at these tunings


# -- config: the option, its refusals ---------------------------------------------------


def _problems(data):
    from rotorid.config import ConfigError, parse_config

    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    return {loc: reason for loc, _v, reason in exc.value.problems}


@pytest.mark.parametrize(("change", "field", "words"), [
    ({"smoother": True}, "filter.smoother", "smoother does not support input_model harmonic"),
    ({"gain": "steady"}, "filter.gain", "use gain full"),
    ({"q_input_harmonics": [1.0, 0.1]}, "filter.q_input_harmonics", "needs input_harmonics + 1"),
    ({"input_harmonics": 0}, "filter.input_harmonics", ""),
])
def test_harmonic_config_refusals_name_the_field(paper_dict, change, field, words):
    paper_dict["filter"].update({"input_model": "harmonic", **change})
    problems = _problems(paper_dict)
    assert field in problems, problems
    assert words in problems[field]


def test_harmonic_config_reaches_the_filter(paper_dict):
    from rotorid.config import parse_config, to_problem

    paper_dict["filter"].update({"input_model": "harmonic", "input_harmonics": 3,
                                 "q_input_harmonics": [1.0, 0.1, 0.01, 0.001]})
    f = to_problem(parse_config(paper_dict)).filter
    assert (f.input_model, f.input_harmonics) == ("harmonic", 3)
    np.testing.assert_array_equal(f.inputs().q_diag(1), [1.0, .1, .1, .01, .01, .001, .001])
    del paper_dict["filter"]["q_input_harmonics"]
    paper_dict["filter"]["q_input"] = 2.0
    f = to_problem(parse_config(paper_dict)).filter
    assert f.q_input_harmonics == (2.0,) * 4  # default: q_input for every harmonic
    assert to_problem(parse_config(read_default())).filter.inputs().harmonic is False


def read_default():
    from rotorid.config import read_yaml

    return read_yaml(ROOT / "configs" / "smoke.yaml")


def test_estimate_smooth_flag_with_harmonic_exits_2(tmp_path, paper_dict, write_config):
    from typer.testing import CliRunner

    from rotorid.cli import app

    paper_dict["filter"]["input_model"] = "harmonic"
    cfg = write_config(paper_dict)
    res = CliRunner().invoke(app, ["estimate", "--layout", "table3", "--config", str(cfg), "--workdir",
                                   str(tmp_path / "wd"), "--smooth"])
    assert res.exit_code == 2, res.output
    assert "filter.smoother" in res.output
    assert not (tmp_path / "wd" / "estimate_table3.h5").exists()
