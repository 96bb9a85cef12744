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
