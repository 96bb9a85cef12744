"""``multibody.sensors.measure_series`` over a record, with and without the pitch controls
of each sample (forward flight, duplicate D5: one kernel for both). Oracle: the
single-sample kernel ``blade_measure`` called per sample after ``set_pitch_controls``."""

from __future__ import annotations

import dataclasses

import numpy as np

from rotorid.config import load_problem
from rotorid.multibody.sensors import blade_measure, measure_series, sensor_table
from rotorid.multibody.stepper import set_pitch_controls
from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state
from tests.conftest import ROOT
from tests.unit.test_rotor_filter import _feasible_layout


def test_measure_series_with_controls_equals_per_sample_kernel_bitwise():
    pb = load_problem(ROOT / "configs" / "smoke.yaml")
    rotor = dataclasses.replace(pb.rotor, cyclic_cos=np.radians(1.5),
                                cyclic_sin=np.radians(-4.0))
    um = build_user_model(rotor, pb.user_model, pb.filter.unknown_inputs, corotating=True)
    tab = sensor_table(um, _feasible_layout(pb).sensors)
    rng = np.random.default_rng(2)
    n_t = 7
    x0 = initial_state(um)[blade_state_slices(um)[0]]
    X = x0 + 1e-3 * rng.standard_normal((n_t, x0.size))
    ib = np.asarray(um.input_bodies, np.int64)
    Pin = rng.uniform(10.0, 80.0, (n_t, ib.size))
    psi = rng.uniform(0.0, 2 * np.pi, n_t)
    om = np.full(n_t, rotor.omega)
    ctrl = np.stack([rotor.collective + 0.05 * rng.standard_normal(n_t),
                     0.05 * rng.standard_normal(n_t), 0.05 * rng.standard_normal(n_t)], 1)
    consts = (um.n_hinges, um.bodies.mass, um.bodies.inertia, um.c_inner, um.c_outer,
              um.stiffness, um.spec.structural_damping)
    rest = (um.chain.damping, um.c_ac, ib, tab.kinds, tab.ints, tab.floats)
    n_s = tab.kinds.size

    def oracle(with_ctrl):
        chain = um.chain.params.copy()
        out = np.empty((n_t, n_s))
        for k in range(n_t):
            if with_ctrl:
                set_pitch_controls(chain, ctrl[k])
            P_body = np.zeros(um.n_bodies)
            P_body[ib] = Pin[k]
            y = np.empty(n_s)
            blade_measure(X[k], P_body, psi[k], om[k], *consts, chain, *rest, y,
                          np.zeros((1, 1)), False)
            out[k] = y
        return out

    got_c, got = np.empty((n_t, n_s)), np.empty((n_t, n_s))
    chain = um.chain.params.copy()
    measure_series(X, Pin, psi, om, *consts, chain, *rest, got_c, ctrl)
    measure_series(X, Pin, psi, om, *consts, um.chain.params.copy(), *rest, got)
    assert np.array_equal(got_c, oracle(True))
    assert np.array_equal(got, oracle(False))
    assert not np.allclose(got_c, got)  # the controls reach the measurements
    np.testing.assert_array_equal(chain[13:16], ctrl[-1])  # the chain copy holds the last
