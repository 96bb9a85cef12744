"""The augmented filter recovers unknown forces on an observable linear system."""

from __future__ import annotations

import numpy as np

from rotorid.estimation import bdf1_spring_mass_damper, run_filter

DT = 1e-3
N_STEPS = 2000
# Tuning, stated once: sensor noise std (truth and filter R identical), near-exact model
# (tiny state process noise), random-walk variance of each input per step.
POS_STD = 1e-7  # m, 0.01 % of the ~1 mm static response
VEL_STD = 1e-5  # m/s
Q_STATE = 1e-16  # m^2 and m^2/s^2 per step
Q_INPUT = 1e-1  # N^2 per step: std 0.3 N/step >> sine slope 0.06 N/step, so no lag
P0_STATE, P0_INPUT = 1e-8, 1e2


def test_step_and_sine_forces_recovered():
    """Step on mass 0 (10 N at 0.1 s) and 2 Hz sine on mass 1 (5 N): < 2 % after 0.5 s."""
    model = bdf1_spring_mass_damper(
        1.0,
        10.0,
        1e4,
        DT,
        n_masses=2,
        input_masses=(0, 1),
        position_sensors=(0, 1),
        velocity_sensors=(0, 1),
    )
    t = np.arange(N_STEPS + 1) * DT
    f = np.zeros((N_STEPS + 1, 2))
    f[t >= 0.1, 0] = 10.0
    f[:, 1] = 5.0 * np.sin(2 * np.pi * 2.0 * t)
    rng = np.random.default_rng(0)
    r_std = np.array([POS_STD, POS_STD, VEL_STD, VEL_STD])
    x = np.zeros(4)
    ys = np.empty((N_STEPS, 4))
    for j in range(N_STEPS):
        # backward Euler evaluates the force at the new time t_{j+1}
        x = model.A @ x + model.B @ f[j + 1]
        ys[j] = model.C @ x + r_std * rng.standard_normal(4)

    Q = np.r_[np.full(4, Q_STATE), np.full(2, Q_INPUT)]
    P0 = np.diag(np.r_[np.full(4, P0_STATE), np.full(2, P0_INPUT)])
    res = run_filter(model, ys, np.zeros(4), np.zeros(2), P0, Q, r_std**2, dt=DT)

    after = t >= 0.6
    err_step = np.abs(res.p[after, 0] - f[after, 0]).max() / 10.0
    err_sine = np.abs(res.p[after, 1] - f[after, 1]).max() / 5.0
    assert err_step < 0.02, err_step
    assert err_sine < 0.02, err_sine
    # and the transient is real: the initial guess (0) is far from the truth at 0.1 s
    assert np.abs(res.p[t < 0.1, 0]).max() < 1.0
