"""The rotor filter on a record's own time base: non-uniform steps, a varying rotor speed
from the record's hub signals, channels absent on one blade and noise per channel."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rotorid.config import load_problem
from rotorid.estimation.akf import FilterState, predict, update
from rotorid.estimation.rotor_filter import (
    BladeFilterModel,
    TimeBase,
    _covariances,
    run_rotor_filter,
)
from rotorid.multibody.integrator import Excitation
from rotorid.multibody.kinematics import hub_matrix
from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state
from tests.conftest import ROOT

P_TRUE = np.array([30.0, 60.0])


@pytest.fixture(scope="module")
def pb():
    p = load_problem(ROOT / "configs" / "smoke.yaml")
    sim = dataclasses.replace(p.simulation, gravity_ramp=0.02, aero_ramp=0.02)
    return dataclasses.replace(p, simulation=sim)


def _parts(pb):
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    return um, exc


def _varying_timebase(pb, n_t, t0=5.0, psi0=0.4, seed=0):
    """Jittered sample times (0.7 .. 1.3 ms) from t0 and a rotor speed swinging by 4 %
    over half a second; its exact azimuth."""
    rng = np.random.default_rng(seed)
    t = t0 + np.cumsum(np.r_[0.0, rng.uniform(0.7e-3, 1.3e-3, n_t - 1)])
    T = t - t0
    om0, a, nu = pb.rotor.omega, 0.04, 2 * np.pi / 0.5
    return TimeBase(t, psi0 + om0 * (T + a / nu * (1 - np.cos(nu * T))),
                    om0 * (1 + a * np.sin(nu * T)))


def _simulate(pb, layout, tb, seed=7):
    """The filter's user model turned by the hub of ``tb`` (open loop, inputs P_TRUE):
    the states and the noisy measurements."""
    um, exc = _parts(pb)
    sensors = pb.layout(layout).sensors
    xs, cols = [], []
    for b in range(pb.rotor.n_blades):
        m = BladeFilterModel(um, b, sensors, pb.simulation.dt, exc, timebase=tb)
        x = initial_state(um, azimuth=tb.psi[0], omega=tb.omega[0])[blade_state_slices(um)[b]]
        xb, ys = [x], [m.measure(x, np.zeros(2), 0).y]
        for k in range(tb.time.size - 1):
            x = m.step(x, P_TRUE, k).x_next
            xb.append(x)
            ys.append(m.measure(x, np.zeros(2), k + 1).y)
        xs.append(np.array(xb))
        cols.append(np.array(ys))
    std = np.array([pb.noise.std(s.quantity) for s in sensors] * pb.rotor.n_blades)
    ys = np.hstack(cols)
    return np.stack(xs, axis=1), ys + np.random.default_rng(seed).normal(size=ys.shape) * std


def test_the_hub_follows_the_record_and_a_constant_speed_does_not_fit(pb):
    """On a rotor whose speed swings by 4 %, the estimate with the record's azimuth and
    speed tracks the true in-plane velocity (the lift reconstruction's input) to 1e-2 m/s
    and is consistent (NIS near the 10 measurements); the config's constant speed on the
    same record is off by ~0.8 m/s (2 % of Omega r) and its NIS is an order larger."""
    um, _ = _parts(pb)
    tb = _varying_timebase(pb, 1001)
    x_true, ys = _simulate(pb, "table3", tb)
    lay = pb.layout("table3")
    good = run_rotor_filter(pb, lay, ys, timebase=tb)
    T = tb.time - tb.time[0]
    const = run_rotor_filter(pb, lay, ys, timebase=TimeBase(
        tb.time, tb.psi[0] + pb.rotor.omega * T, np.full(T.size, pb.rotor.omega)))
    ov = um.n_q + um.v_index(3)  # elem4 centre velocity
    v_true = np.array([[hub_matrix(tb.psi[k] + np.pi * b).T @ x_true[k, b, ov:ov + 3]
                        for b in range(2)] for k in range(T.size)])
    late = slice(200, None)
    err_good = np.abs(good.velocity_rotating[late, :, 3, 1] - v_true[late, :, 1]).max()
    err_const = np.abs(const.velocity_rotating[late, :, 3, 1] - v_true[late, :, 1]).max()
    assert err_good < 0.02 and err_const > 0.3
    assert 5.0 < np.nanmean(good.nis[1:]) < 20.0 and np.nanmean(const.nis[1:]) > 60.0
    np.testing.assert_array_equal(good.timebase.time, tb.time)
    # the thrust-carrying sum of the inputs is recovered with the record's hub
    assert abs(good.p[-300:].sum(axis=-1).mean() - P_TRUE.sum()) < 6.0


def test_the_same_data_re_timed_and_re_phased_give_the_same_estimate(pb):
    tb = _varying_timebase(pb, 120)
    _, ys = _simulate(pb, "table3", tb)
    lay = pb.layout("table3")
    a = run_rotor_filter(pb, lay, ys, timebase=tb)
    shifted = TimeBase(tb.time - 5.0 + 1234.5, tb.psi + 6 * np.pi, tb.omega)
    b = run_rotor_filter(pb, lay, ys, timebase=shifted)
    np.testing.assert_allclose(b.p, a.p, rtol=0, atol=1e-7 * np.abs(a.p).max())
    np.testing.assert_allclose(b.velocity_rotating, a.velocity_rotating, rtol=0, atol=1e-9)


def test_compiled_loop_equals_python_path_on_a_varying_time_base(pb):
    """The compiled blade loop (``filter_steps`` with per-step h, psi, Omega) against the
    step-by-step Python path (``BladeFilterModel`` + ``akf.predict``/``update``)."""
    um, exc = _parts(pb)
    tb = _varying_timebase(pb, 60, seed=3)
    # table3 and an in-plane velocity in the hub-rotating axes (turned with psi(t))
    t3 = pb.layout("table3")
    lay = dataclasses.replace(t3, name="rot", sensors=t3.sensors + (dataclasses.replace(
        t3.sensors[-1], direction="y", frame="rotating"),))
    pb = dataclasses.replace(pb, layouts=(*pb.layouts, lay))
    _, ys = _simulate(pb, "rot", tb)
    est = run_rotor_filter(pb, lay, ys, timebase=tb)
    n_s = len(lay.sensors)
    n_x, n_p = um.n_blade_state, um.n_inputs_per_blade
    Qd, P0, Rd = _covariances(pb, n_x, n_p, um.n_q, um.n_q + um.n_v, n_s, lay.sensors)
    z0 = initial_state(um, azimuth=tb.psi[0], omega=tb.omega[0])
    for b in range(pb.rotor.n_blades):
        m = BladeFilterModel(um, b, lay.sensors, pb.simulation.dt, exc, timebase=tb)
        st = FilterState(z0[blade_state_slices(um)[b]].copy(),
                         np.full(n_p, pb.filter.initial_input), P0.copy())
        for k in range(tb.time.size - 1):
            st = predict(st, m, Qd, k)
            st, _ = update(st, ys[k + 1, b * n_s:(b + 1) * n_s], m, Rd, k + 1)
            st = FilterState(m.project(st.x), st.p, st.P)
        np.testing.assert_allclose(est.x[-1, b], st.x, rtol=0, atol=1e-8)
        np.testing.assert_allclose(est.p[-1, b], st.p, rtol=1e-7, atol=1e-6)


def test_a_channel_absent_on_one_blade_is_left_out_of_that_blade_only(pb):
    """table3 = table2 + elem4/position/y: with that channel absent on blade 1, blade 1's
    estimate is table2's and blade 0's is table3's (exactly the filter without the
    sensor), and the channel's columns carry no innovation."""
    sim = dataclasses.replace(pb.simulation, duration=0.05)
    p = dataclasses.replace(pb, simulation=sim)
    tb = TimeBase.uniform(p.rotor.omega, sim.dt, 51)
    _, y3 = _simulate(p, "table3", tb)
    present = np.ones(10, dtype=bool)
    present[5 + 2] = False  # blade 1, elem4 y
    y3_broken = y3.copy()
    y3_broken[:, 7] = np.nan
    e = run_rotor_filter(p, p.layout("table3"), y3_broken, present=present)
    full = run_rotor_filter(p, p.layout("table3"), y3)
    two = run_rotor_filter(p, p.layout("table2"), np.delete(y3, [2, 7], axis=1))
    np.testing.assert_allclose(e.x[:, 0], full.x[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(e.x[:, 1], two.x[:, 1], rtol=0, atol=1e-12)
    assert np.isnan(e.innovations[:, 7]).all() and np.isfinite(e.innovations[1:, 2]).all()
    assert np.isnan(e.r_diag[7]) and not e.present[7]
    with pytest.raises(ValueError, match="blade 1 has none"):
        run_rotor_filter(p, p.layout("table3"), y3, present=np.r_[np.ones(5), np.zeros(5)])


def test_noise_std_per_channel_sets_r(pb):
    """A record's std per channel replaces the config's in R: doubling every channel's
    std equals a config with both noise levels doubled."""
    sim = dataclasses.replace(pb.simulation, duration=0.04)
    p = dataclasses.replace(pb, simulation=sim)
    tb = TimeBase.uniform(p.rotor.omega, sim.dt, 41)
    _, ys = _simulate(p, "table2", tb)
    sensors = p.layout("table2").sensors
    std2 = np.array([2 * p.noise.std(s.quantity) for s in sensors] * 2)
    a = run_rotor_filter(p, p.layout("table2"), ys, noise_std=std2)
    noise = dataclasses.replace(p.noise, position_std=2 * p.noise.position_std,
                                velocity_std=2 * p.noise.velocity_std)
    b = run_rotor_filter(dataclasses.replace(p, noise=noise), p.layout("table2"), ys)
    np.testing.assert_allclose(a.p, b.p, rtol=0, atol=1e-9 * np.abs(b.p).max())
    np.testing.assert_allclose(a.r_diag, std2**2 * p.filter.r_scale)
    c = run_rotor_filter(p, p.layout("table2"), ys)  # the config's: a different estimate
    assert np.abs(c.p - a.p).max() > 1e-3


def test_station_sensors_on_a_record_compiled_equals_python_path(pb):
    """Strain, bending moment and accelerometers (feed-through D) with dummy
    pseudo-sensors, on a varying time base, a channel absent on blade 1 and one noise std
    from the record: the compiled loop (per-step psi and Omega into the measurement
    kernel) against the Python path (``BladeFilterModel.measure`` at ``_time(k)``)."""
    from rotorid.spec import LayoutSpec, SensorSpec

    um, exc = _parts(pb)
    r0, L = pb.rotor.root_radius, pb.rotor.radius - pb.rotor.root_radius
    lay = LayoutSpec("station", (
        SensorSpec(None, "strain", "flap", "local", r0 + 0.3 * L, 0.03),
        SensorSpec(None, "bending_moment", "lag", "local", r0 + 0.1 * L),
        SensorSpec(None, "acceleration", "normal", "local", r0 + 0.8 * L),
        SensorSpec(None, "acceleration", "chordwise", "local", r0 + 0.95 * L),
        SensorSpec("elem4", "position", "z", "rotating"),
    ))
    pb = dataclasses.replace(pb, layouts=(*pb.layouts, lay), filter=dataclasses.replace(
        pb.filter, dummy_measurements=("station",), dummy_std=0.05))
    tb = _varying_timebase(pb, 40, seed=5)
    _, ys = _simulate(pb, "station", tb)
    n_s, n_bl = len(lay.sensors), pb.rotor.n_blades
    present = np.ones(n_bl * n_s, bool)
    present[n_s + 1] = False  # blade 1's moment gauge failed
    sd = np.full(n_bl * n_s, np.nan)
    sd[2] = 3.0 * pb.noise.std("acceleration")  # blade 0's normal accelerometer
    est = run_rotor_filter(pb, lay, ys, timebase=tb, present=present, noise_std=sd)
    n_x, n_p = um.n_blade_state, um.n_inputs_per_blade
    Qd, P0, Rd = _covariances(pb, n_x, n_p, um.n_q, um.n_q + um.n_v, n_s, lay.sensors)
    r_all = np.tile(Rd, n_bl)
    r_all[2] = pb.filter.r_scale * sd[2] ** 2
    np.testing.assert_allclose(est.r_diag[present], r_all[present])
    z0 = initial_state(um, azimuth=tb.psi[0], omega=tb.omega[0])
    for b in range(n_bl):
        cols = np.flatnonzero(present[b * n_s:(b + 1) * n_s])
        m = BladeFilterModel(um, b, tuple(lay.sensors[j] for j in cols), pb.simulation.dt,
                             exc, um.input_bodies, timebase=tb)
        st = FilterState(z0[blade_state_slices(um)[b]].copy(),
                         np.full(n_p, pb.filter.initial_input), P0.copy())
        for k in range(tb.time.size - 1):
            st = predict(st, m, Qd, k)
            st, _ = update(st, ys[k + 1, b * n_s + cols], m, r_all[b * n_s + cols], k + 1,
                           dummy_std=pb.filter.dummy_std, dummy_measure=m.measure_dummy)
            st = FilterState(m.project(st.x), st.p, st.P)
        np.testing.assert_allclose(est.x[-1, b], st.x, rtol=0, atol=1e-8)
        np.testing.assert_allclose(est.p[-1, b], st.p, rtol=1e-7, atol=1e-6)
    assert np.isnan(est.y_pred[-1, n_s + 1]) and np.isfinite(est.y_post[-1, n_s + 1])


def test_compiled_loop_equals_python_path_at_12_bodies_banded(pb):
    """Above ``_BANDED_PREDICTION_MIN`` Schur-complement unknowns (12 bodies per blade,
    co-rotating: m = 86) the compiled loop factorises the chain's band (issue 20): no
    dense ``F_b``, the predictor by band solves with the previous step's ``h`` (a
    varying time base), the covariance by ``propagate_banded``; it still gives the
    Python path's estimate (dense ``F``, ``akf.predict``/``update``)."""
    from rotorid.estimation import _rotor_kernels as rk

    um_spec = dataclasses.replace(pb.user_model, bodies_per_blade=12, corotating_bdf=True)
    pb = dataclasses.replace(pb, user_model=um_spec)
    um, exc = _parts(pb)
    assert um.n_blade_state // 2 > rk._BANDED_PREDICTION_MIN
    tb = _varying_timebase(pb, 25, seed=4)
    lay = pb.layout("table3")
    _, ys = _simulate(pb, "table3", tb)
    est = run_rotor_filter(pb, lay, ys, timebase=tb)
    n_s = len(lay.sensors)
    n_x, n_p = um.n_blade_state, um.n_inputs_per_blade
    Qd, P0, Rd = _covariances(pb, n_x, n_p, um.n_q, um.n_q + um.n_v, n_s, lay.sensors)
    z0 = initial_state(um, azimuth=tb.psi[0], omega=tb.omega[0])
    for b in range(pb.rotor.n_blades):
        m = BladeFilterModel(um, b, lay.sensors, pb.simulation.dt, exc, timebase=tb)
        st = FilterState(z0[blade_state_slices(um)[b]].copy(),
                         np.full(n_p, pb.filter.initial_input), P0.copy())
        for k in range(tb.time.size - 1):
            st = predict(st, m, Qd, k)
            st, _ = update(st, ys[k + 1, b * n_s:(b + 1) * n_s], m, Rd, k + 1)
            st = FilterState(m.project(st.x), st.p, st.P)
        np.testing.assert_allclose(est.x[-1, b], st.x, rtol=0, atol=1e-8)
        np.testing.assert_allclose(est.p[-1, b], st.p, rtol=1e-7, atol=1e-6)
        np.testing.assert_allclose(est.P_diag[-1, b], np.diag(st.P), rtol=1e-7,
                                   atol=1e-12 * np.abs(np.diag(st.P)).max())
