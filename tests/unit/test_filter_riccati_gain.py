"""``filter.gain: steady`` with the Riccati-solved table (issue 20, ``docs/filter.md``):
against the full filter on a settled hover stretch (plain and co-rotating BDF) and where
the operating point moves (a speed change in the record's own time base, a dropout)."""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest

from rotorid.config import load_problem
from rotorid.estimation.rotor_filter import BladeFilterModel, TimeBase, run_rotor_filter
from rotorid.multibody.integrator import Excitation
from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state
from tests.conftest import ROOT

#: filter.steady_tolerance of these tests: the smoke case's full covariance comes within
#: 0.3 of the Riccati solution (correlation units) after ~1.4 s
TOL = 0.3


def _problem(corotating: bool, tol: float = TOL):
    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    sim = dataclasses.replace(pb.simulation, duration=3.0, gravity_ramp=0.3, aero_ramp=0.3)
    um = dataclasses.replace(pb.user_model, corotating_bdf=corotating)
    f = dataclasses.replace(pb.filter, steady_tolerance=tol)
    return dataclasses.replace(pb, simulation=sim, user_model=um, filter=f)


def _measurements(pb, layout: str, tb: TimeBase) -> np.ndarray:
    """The filter's own model open loop on the time base ``tb``, with the config's noise."""
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    sensors = pb.layout(layout).sensors
    # fixed-frame z sensors are invariant under shaft rotations: the blades, which start
    # turned by 2 pi / n_blades, measure the same (the model is equivariant)
    assert all(s.direction == "z" for s in sensors)
    m = BladeFilterModel(um, 0, sensors, pb.simulation.dt, exc, timebase=tb)
    x = initial_state(um, azimuth=float(tb.psi[0]), omega=float(tb.omega[0]))[
        blade_state_slices(um)[0]]
    p_true = np.array([30.0, 60.0])
    ys = [m.measure(x, p_true, 0).y]
    for k in range(tb.time.shape[0] - 1):
        x = m.step(x, p_true, k).x_next
        ys.append(m.measure(x, p_true, k + 1).y)
    ys = np.tile(np.array(ys), (1, pb.rotor.n_blades))
    std = np.array([pb.noise.std(s.quantity) for s in sensors] * pb.rotor.n_blades)
    return ys + np.random.default_rng(7).normal(size=ys.shape) * std


def _uniform(pb) -> TimeBase:
    return TimeBase.uniform(pb.rotor.omega, pb.simulation.dt, pb.simulation.n_steps + 1)


def _speed_change(pb, t_change: float, factor: float) -> TimeBase:
    """The config's grid with the hub speed stepped by ``factor`` at ``t_change``."""
    tb = _uniform(pb)
    om = np.where(tb.time < t_change, pb.rotor.omega, factor * pb.rotor.omega)
    psi = np.concatenate(([0.0], np.cumsum(om[1:] * np.diff(tb.time))))
    return TimeBase(tb.time, psi, om)


def _both(pb, ys, tb, layout="table2"):
    out = {}
    for gain in ("full", "steady"):
        p2 = dataclasses.replace(pb, filter=dataclasses.replace(pb.filter, gain=gain))
        out[gain] = run_rotor_filter(p2, p2.layout(layout), ys, timebase=tb)
    return out["full"], out["steady"]


def _assert_within_tolerance(full, steady):
    """The documented tolerance (docs/filter.md): estimates within 0.1 posterior standard
    deviations of the full filter's (inputs 0.02), reported variances (every state, the
    inputs' block, the lift's rotating velocity covariance) within ``1.5 TOL`` relative
    (engaged at ``TOL`` in correlation units, with a variance floor of 1e-3 P0)."""
    n_x = full.x.shape[2]
    sd = np.sqrt(full.P_diag)
    assert np.max(np.abs(steady.x - full.x) / sd[..., :n_x]) < 0.1
    assert np.max(np.abs(steady.p - full.p) / sd[..., n_x:]) < 0.02
    assert np.max(np.abs(steady.P_diag / full.P_diag - 1.0)) < 1.5 * TOL
    Pin_f, Pin_s = full.P_input, steady.P_input
    assert np.max(np.abs(Pin_s - Pin_f)) < 1.5 * TOL * np.max(np.abs(Pin_f[1:]))
    d_f = np.diagonal(full.velocity_cov_rotating, axis1=-2, axis2=-1)[1:]
    d_s = np.diagonal(steady.velocity_cov_rotating, axis1=-2, axis2=-1)[1:]
    assert np.max(np.abs(d_s / d_f - 1.0)) < 1.5 * TOL


@cache
def _settled_hover(corotating: bool):
    """Full and steady filters on the uniform smoke record (shared by the tests)."""
    pb = _problem(corotating)
    tb = _uniform(pb)
    return _both(pb, _measurements(pb, "table2", tb), tb)


@pytest.mark.parametrize("corotating", [False, True], ids=["plain", "corot"])
def test_riccati_gain_engages_on_settled_hover_and_matches_the_full_filter(corotating):
    full, steady = _settled_hover(corotating)
    assert full.steady_fraction == 0.0
    if corotating:
        assert steady.steady_fraction > 0.1  # engaged for (at least) the last ~0.6 s
        assert steady.steady_checks > 5 and steady.steady_failed_checks == 0
    else:
        # the plain BDF1's numerical lag drift moves the linearisation by more than the
        # tolerance within a check interval: the checks fail and the stretch goes full
        assert steady.steady_failed_checks >= 1
        assert steady.steady_fraction < 0.1
    _assert_within_tolerance(full, steady)


def test_riccati_gain_leaves_on_a_speed_change_and_a_dropout():
    """A hub-speed step in the record's time base at 2.4 s and a dropout at 2.2 s each
    send the filter back to full steps (for at least the settling stretch after them);
    the results stay within the tolerance of the full filter."""
    pb = _problem(True)
    tb = _speed_change(pb, 2.4, 0.97)
    ys = _measurements(pb, "table2", tb)
    ys[2200:2210, 0] = np.nan  # elem3 z of blade 0 drops out for ten samples
    full, steady = _both(pb, ys, tb)
    assert np.all(np.isnan(steady.innovations[2200:2210, 0]))
    # a step on the (steady) table records the table's input covariance: the same as
    # the step before; a full step adds Q and updates it
    on_table = np.all(steady.P_input[1:] == steady.P_input[:-1], axis=(2, 3))  # (n_t-1, 2)
    assert on_table[:2200].any()  # engaged before the dropout
    assert not on_table[2200:2400, 0].any()  # the dropout: a settling stretch of full steps
    assert not on_table[2400:2600].any()  # the speed change, on both blades
    assert not np.all(full.P_input[1:] == full.P_input[:-1], axis=(2, 3)).any()
    _assert_within_tolerance(full, steady)


def test_steady_gain_is_deterministic_across_runs_and_threads(monkeypatch):
    """Three runs of one record in one process, with one thread per blade and with one
    thread, give bit-identical estimates under ``gain: steady`` (a chunk that started
    on the table used to read the predictor's linearisation uninitialised)."""
    from rotorid.estimation import rotor_filter as rf

    pb = _problem(True)
    pb = dataclasses.replace(pb, filter=dataclasses.replace(pb.filter, gain="steady"))
    tb = _uniform(pb)
    ys = _measurements(pb, "table2", tb)
    runs = []
    for threads in (2, 2, 1):
        monkeypatch.setattr(rf, "_usable_cores", lambda n=threads: n)
        runs.append(run_rotor_filter(pb, pb.layout("table2"), ys, timebase=tb))
    assert runs[0].steady_fraction > 0.1  # the table was used (the path under test)
    for r in runs[1:]:
        assert r.steady_fraction == runs[0].steady_fraction
        np.testing.assert_array_equal(r.x, runs[0].x)
        np.testing.assert_array_equal(r.p, runs[0].p)
        np.testing.assert_array_equal(r.P_diag, runs[0].P_diag)


def test_engaging_once_settled_does_not_wait_for_the_covariance(monkeypatch):
    """``STEADY_ENGAGE = "settled"`` (``P := P_inf`` once two solutions agree) engages no
    later than the default, which also waits for the full covariance to reach the
    solution; on the settled smoke record it engages strictly earlier."""
    from rotorid.estimation import rotor_filter as rf

    pb = _problem(True)
    pb = dataclasses.replace(pb, filter=dataclasses.replace(pb.filter, gain="steady"))
    tb = _uniform(pb)
    ys = _measurements(pb, "table2", tb)
    first = {}
    for engage in ("converged", "settled"):
        monkeypatch.setattr(rf, "STEADY_ENGAGE", engage)
        est = run_rotor_filter(pb, pb.layout("table2"), ys, timebase=tb)
        on_table = np.all(est.P_input[1:] == est.P_input[:-1], axis=(2, 3))[:, 0]
        assert on_table.any()
        first[engage] = int(np.argmax(on_table))
    assert first["settled"] < first["converged"]
