"""Observability report: rank, PBH at the random-walk eigenvalue, Naets' sensor rule."""

from __future__ import annotations

import numpy as np

from rotorid.estimation import (
    augmented_jacobians,
    bdf1_spring_mass_damper,
    model_observability_report,
    observability_matrix,
    observability_report,
    position_sensor_rule,
)

DT = 1e-3
SCALE = np.r_[1e-3, 1e-3, 1e-1, 1e-1, 10.0, 10.0]  # m, m, m/s, m/s, N, N


def _report(position_sensors, velocity_sensors):
    model = bdf1_spring_mass_damper(
        1.0,
        10.0,
        1e4,
        DT,
        n_masses=2,
        input_masses=(0, 1),
        position_sensors=position_sensors,
        velocity_sensors=velocity_sensors,
    )
    F_a, H_a = augmented_jacobians(model, np.zeros(2 * 2), np.zeros(2))
    R = np.r_[np.full(len(position_sensors), 1e-12), np.full(len(velocity_sensors), 1e-8)]
    return observability_report(
        F_a,
        H_a,
        n_p=2,
        names=model.state_names + model.input_names,
        state_scale=SCALE,
        R=R,
        n_position_sensors=len(position_sensors),
    )


def test_observable_layout_has_no_warnings():
    rep = _report((0, 1), (0, 1))
    assert rep.observable
    assert rep.rank == 6
    assert rep.pbh_rank == 6
    assert rep.poorly_observable == ()
    assert rep.warnings == ()


def test_fewer_position_sensors_than_inputs_is_flagged():
    """1 position + 2 velocity sensors, 2 inputs: a force pair with no static response
    at mass 0 is invisible; the SVD, the PBH test and the counting rule all flag it."""
    rep = _report((0,), (0, 1))
    assert not rep.observable
    assert rep.rank == 5
    assert rep.pbh_rank == 5
    # the null direction is (f0, f1) with the static displacement q1 it produces
    assert set(rep.poorly_observable) == {"q1", "f0", "f1"}
    assert len(rep.warnings) == 3
    assert any("position-level" in w for w in rep.warnings)
    assert any("not observable" in w and "f0" in w for w in rep.warnings)


def test_velocity_only_layout_flagged_even_with_enough_channels():
    """4 velocity channels >= 2 inputs, yet no position sensor: still unobservable."""
    rep = _report((), (0, 1))
    assert rep.pbh_rank < 6
    assert "f0" in rep.poorly_observable and "f1" in rep.poorly_observable
    assert position_sensor_rule(0, 2)


def test_observability_matrix_blocks():
    F = np.array([[1.0, 1.0], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    O = observability_matrix(F, H, horizon=3, stride=2)
    np.testing.assert_array_equal(O, [[1.0, 0.0], [1.0, 2.0], [1.0, 4.0]])
    assert position_sensor_rule(2, 2) == []


def test_model_report_equals_matrix_report():
    model = bdf1_spring_mass_damper(
        1.0,
        10.0,
        1e4,
        DT,
        n_masses=2,
        input_masses=(0, 1),
        position_sensors=(0,),
        velocity_sensors=(0, 1),
    )
    a = model_observability_report(model, np.zeros(4), np.zeros(2), state_scale=SCALE)
    F_a, H_a = augmented_jacobians(model, np.zeros(4), np.zeros(2))
    b = observability_report(F_a, H_a, n_p=2, state_scale=SCALE)
    np.testing.assert_array_equal(a.singular_values, b.singular_values)
    assert a.poorly_observable == b.poorly_observable == ("x1", "p0", "p1")


def test_modal_check_ignores_fast_unobserved_modes_and_flags_slow_ones():
    """Two decoupled modes, only the first measured: the second is flagged when it lives
    long (|lambda| = 0.9999) and not when it dies within a few steps (|lambda| = 0.5),
    which a Kalman filter never needs to see (detectability, not observability)."""
    from rotorid.estimation.observability import modal_observability

    H = np.array([[1.0, 0.0]])
    targets = [("measured", np.array([1.0, 0.0])), ("hidden", np.array([0.0, 1.0])),
               ("mixed", np.array([1.0, 1.0]))]
    slow = modal_observability(np.diag([0.999, 0.9999]), H, targets, R=np.array([1e-2]))
    fast = modal_observability(np.diag([0.999, 0.5]), H, targets, R=np.array([1e-2]))
    e_slow = dict(slow.target_weak_energy)
    e_fast = dict(fast.target_weak_energy)
    assert e_slow["measured"] == 0.0 and e_slow["hidden"] == 1.0
    np.testing.assert_allclose(e_slow["mixed"], 0.5, rtol=1e-12)
    assert e_fast["hidden"] == 0.0 and e_fast["mixed"] == 0.0
    # evidence scales with the noise: a 1e6 x noisier sensor hides the measured mode too
    noisy = modal_observability(np.diag([0.999, 0.9999]), H, targets, R=np.array([1e4]))
    assert dict(noisy.target_weak_energy)["measured"] == 1.0


def _rotor_summary(layout_name, sensors=None):
    import dataclasses

    from rotorid.config import load_problem
    from rotorid.estimation.akf import FilterState
    from rotorid.estimation.rotor_filter import (
        BladeFilterModel,
        _covariances,
        _observability_warnings,
    )
    from rotorid.multibody.integrator import Excitation
    from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state
    from rotorid.spec import LayoutSpec
    from tests.conftest import ROOT

    pb = load_problem(ROOT / "configs" / "paper_corotating.yaml")
    lay = pb.layout(layout_name) if sensors is None else LayoutSpec(layout_name, sensors)
    pb = dataclasses.replace(pb, layouts=(lay,))
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=True)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    m = BladeFilterModel(um, 0, lay.sensors, pb.simulation.dt, exc)
    n_x, n_p = um.n_blade_state, um.n_inputs_per_blade
    Qd, P0, Rd = _covariances(pb, n_x, n_p, um.n_q, um.n_q + um.n_v, len(lay.sensors),
                              lay.sensors)
    st = FilterState(initial_state(um)[blade_state_slices(um)[0]], np.zeros(n_p), P0)
    return _observability_warnings(m, st, Qd, Rd, lay, pb)


def test_recommended_table3_run_does_not_cry_wolf():
    """table3 identifies the lift to 0.4 %: no observability warning (it used to print
    '39 of 54 independent augmented states are poorly observable'); the per-state list
    is still there for the artefact."""
    obs = _rotor_summary("table3")
    assert obs.warnings == []
    assert np.max(obs.target_weak_energy) < 0.1
    assert len(obs.state_names) == obs.weak_energy.size == 54
    assert np.sum(obs.weak_energy > 0.1) > 10  # the stiff/fast states, not printed


def test_velocity_only_layout_names_the_inputs_and_what_to_do():
    """Velocity sensors have no steady response to a constant force: the warning names
    the unknown inputs and tells the user to add position-level sensors."""
    from rotorid.spec import SensorSpec

    sensors = tuple(SensorSpec(f"elem{i}", "velocity", "z", "fixed") for i in (2, 3, 4))
    obs = _rotor_summary("vel", sensors)
    text = " ".join(obs.warnings)
    assert "input p.elem3" in text and "input p.elem4" in text
    assert "add position-level sensors" in text
    assert "position-level sensor(s) for 2 unknown input(s)" in text  # the seed's rule
