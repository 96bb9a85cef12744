"""Forward-flight lift reconstruction against the user model's own section loads.

Oracle (independent of the filter): the user model in forward flight (free stream, cyclic
pitch, each inflow model) is simulated; its true body kinematics (the datasets an estimate
carries: body-centre velocities and positions on the rotating axes), its applied controls
and its load ramp go into :func:`rotorid.lift.reconstruct_lift` at the body radii with the
body lengths as the spanwise weights. The reconstruction must give back the model's own
aerodynamic force on every body (``applied_force`` with gravity off), its thrust and its
inflow, to the model's discretisation: the straight-line fit of the elastic blade's
kinematics and the inflow the model solves one step earlier.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from rotorid.config import load_problem
from rotorid.lift import FlightInputs, reconstruct_lift, section_axes
from rotorid.multibody.simulate import simulate_user_model
from rotorid.multibody.system import build_user_model
from rotorid.spec import c1_ramp
from rotorid.stages.user_model import to_rotating_axes

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "forward.yaml"


def _case(inflow: str):
    pb = load_problem(CONFIG)
    rot = dataclasses.replace(pb.rotor, gravity=0.0, trim=None, shaft_tilt=np.deg2rad(2.0),
                              cyclic_cos=np.deg2rad(0.5), cyclic_sin=np.deg2rad(-1.5))
    aero = dataclasses.replace(pb.aero, inflow_model=inflow)
    sim = dataclasses.replace(pb.simulation, duration=2.0, aero_ramp=0.5, gravity_ramp=0.5)
    res = simulate_user_model(rot, pb.user_model, sim, "aero", aero)
    return pb, rot, aero, sim, res


@pytest.mark.parametrize("inflow", ["uniform", "drees", "pitt_peters"])
def test_reconstruction_from_true_kinematics_is_the_models_section_load(inflow):
    pb, rot, aero, sim, res = _case(inflow)
    t, om = res.time, rot.omega
    lengths = build_user_model(rot, pb.user_model).bodies.length
    flight = FlightInputs(t, om * t, res.controls,
                          to_rotating_axes(res.position_fixed, t, om))
    rec = reconstruct_lift(rot, aero, res.body_radius,
                           to_rotating_axes(res.velocity_fixed, t, om), None,
                           load_scale=c1_ramp(t, sim.aero_ramp), flight=flight,
                           stations=res.body_radius, station_weights=lengths)
    last = t > t[-1] - 2.0 * np.pi / om
    model = res.applied_force[last] / lengths[:, None]  # N/m, gravity off
    ours = rec.force_hub[last]
    rms = np.sqrt(np.mean(model[..., 2] ** 2))
    # normal force: 0.2 % rms in a 50-case probe at 4 s; 1 % leaves room, a missing
    # free-stream or flapping term is 10-40 %
    assert np.sqrt(np.mean((ours[..., 2] - model[..., 2]) ** 2)) < 0.01 * rms
    # in-plane force (drag and induced drag, ~10 % of the normal force): 2 % of its scale
    for c in (0, 1):
        scale = np.abs(model[..., c]).max()
        np.testing.assert_allclose(ours[..., c], model[..., c], rtol=0, atol=0.02 * scale)
    np.testing.assert_allclose(rec.thrust[last], res.thrust[last], rtol=5e-3, atol=1.0)
    np.testing.assert_allclose(rec.inflow[last, 0], res.lambda_i[last], rtol=1e-2, atol=1e-5)
    np.testing.assert_allclose(rec.inflow[last, 1:], res.inflow_harmonics[last], rtol=0,
                               atol=5e-5)
    np.testing.assert_allclose(rec.coefficients[last], res.hub_coefficients[last], rtol=0,
                               atol=2e-5)


def test_section_axes_are_the_chain_lag_flap_pitch():
    """``R_z(zeta) R_y(-beta) R_x(theta)`` built from elementary rotations."""
    zeta, beta, theta = 0.03, 0.07, 0.11

    def rz(a):
        return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    def ry(a):
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    def rx(a):
        return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

    R = rz(zeta) @ ry(-beta) @ rx(theta)
    ys, zs = section_axes(2.5 * R[:, 0], np.array(theta))
    np.testing.assert_allclose(ys, R[:, 1], rtol=0, atol=1e-14)
    np.testing.assert_allclose(zs, R[:, 2], rtol=0, atol=1e-14)


def test_forward_flight_without_flight_inputs_is_refused():
    pb = load_problem(CONFIG)
    v = np.zeros((3, pb.rotor.n_blades, 4, 3))
    with pytest.raises(ValueError, match="advance_ratio"):
        reconstruct_lift(pb.rotor, pb.aero, np.linspace(1, 7, 4), v)
