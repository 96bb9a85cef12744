"""Static clamped cantilever and the Euler-parameter constraints over a run."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.multibody.integrator import Excitation, static_equilibrium
from rotorid.multibody.quaternion import rotation_matrix
from rotorid.multibody.simulate import simulate_user_model
from rotorid.multibody.system import build_user_model, initial_state
from rotorid.spec import HingeSpec, SimulationSpec, UserModelSpec
from tests.unit.multibody_fixtures import EI, MASS, L, paper_rotor


def cantilever_tip_error(n_bodies: int) -> float:
    """Relative error of the static tip deflection against w L^4 / (8 EI)."""
    rotor = paper_rotor(n_blades=1, omega=0.0, collective=0.0,
                        hinges=(HingeSpec("pitch", 0.432),))
    model = build_user_model(rotor, UserModelSpec(bodies_per_blade=n_bodies))
    z = static_equilibrium(model, initial_state(model), 1.0, Excitation(gravity_ramp=0.0))
    o = model.q_index(n_bodies - 1)
    tip = z[o : o + 3] + rotation_matrix(z[o + 3 : o + 7]) @ model.c_outer[-1]
    w = MASS / L * rotor.gravity
    exact = w * L**4 / (8.0 * EI)
    return (-tip[2] - exact) / exact


def test_cantilever_converges_second_order():
    errs = {n: cantilever_tip_error(n) for n in (4, 8, 16, 32)}
    # the bound at N_b = 32
    assert abs(errs[32]) < 0.02
    # second order: halving l divides the error by ~4 (3.5..4.5 allows the O(l^4) term
    # and the 0.02 % shear/geometric-nonlinearity offset)
    for n in (4, 8):
        ratio = errs[n] / errs[2 * n]
        assert 3.3 < ratio < 4.7, (n, errs)


def test_constraints_hold_over_a_run():
    rotor = paper_rotor()
    res = simulate_user_model(
        rotor, UserModelSpec(bodies_per_blade=4), SimulationSpec(dt=2e-3, duration=0.6,
                                                                 gravity_ramp=0.3, aero_ramp=0.3),
        "gravity",
    )
    n_h = len(res.hinge_kinds)
    p = res.q[:, :, n_h:].reshape(res.q.shape[0], rotor.n_blades, -1, 7)[..., 3:]
    g = np.sum(p * p, axis=-1) - 1.0
    assert np.max(np.abs(g)) < 1e-9
    # velocity level: B(q) T(q) v = 2 p^T (L(p) w / 2) on the kinematic velocity T v
    nb, N = rotor.n_blades, p.shape[2]
    w = res.v[:, :, n_h:].reshape(res.v.shape[0], nb, N, 6)[..., 3:]
    p0, p1, p2, p3 = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    Lw = np.stack([
        -p1 * w[..., 0] - p2 * w[..., 1] - p3 * w[..., 2],
        p0 * w[..., 0] - p3 * w[..., 1] + p2 * w[..., 2],
        p3 * w[..., 0] + p0 * w[..., 1] - p1 * w[..., 2],
        -p2 * w[..., 0] + p1 * w[..., 1] + p0 * w[..., 2],
    ], axis=-1)
    assert np.max(np.abs(np.sum(p * Lw, axis=-1))) < 1e-9
    # the GGL multiplier only absorbs the O(h) drift of the BDF rate off the manifold
    assert np.max(np.abs(res.mu)) < 1e-2


@pytest.mark.parametrize("n_bodies", [4])
def test_cantilever_error_reported(n_bodies, capsys):
    err = cantilever_tip_error(n_bodies)
    print(f"N_b={n_bodies}: tip deflection error {100 * err:.2f} %")
    assert abs(err) < 0.2
