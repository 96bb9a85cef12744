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
from rotorid.lift import FlightInputs, kinematic_velocity, reconstruct_lift, section_axes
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


def _rigid_forward(rotor, n_t, r_b, beta=0.0, e=0.289, t0=0.0):
    """A rigid blade turning at Omega with coning ``beta`` about a hinge at ``e``: positions
    and velocities on the rotating axes, and its azimuth."""
    t = t0 + np.arange(n_t) * 1e-3
    pos = np.zeros((n_t, rotor.n_blades, r_b.size, 3))
    rho = r_b - e
    pos[..., 0] = e + rho * np.cos(beta)
    pos[..., 2] = rho * np.sin(beta)
    vel = np.zeros_like(pos)
    vel[..., 1] = rotor.omega * pos[..., 0]
    return t, pos, vel


def test_hover_through_the_forward_path_is_the_seed_reconstruction():
    """mu = 0, no tilt, no cyclic, uniform inflow, an unconed rigid blade: the forward path
    (air_velocity_hub, strip_force, Glauert Newton) equals the seed's hover path
    (station_loads, eq. 18) at every station."""
    pb = load_problem(Path(__file__).resolve().parents[2] / "configs" / "paper.yaml")
    rot, aero = pb.rotor, pb.aero
    r_b = rot.root_radius + (np.arange(4) + 0.5) * rot.blade.length / 4
    t, pos, vel = _rigid_forward(rot, 3, r_b)
    ctrl = np.tile([rot.collective, 0.0, 0.0], (t.size, 1))
    hover = reconstruct_lift(rot, aero, r_b, vel, n_stations=20)
    fwd = reconstruct_lift(rot, aero, r_b, vel, n_stations=20,
                           flight=FlightInputs(t, rot.omega * t, ctrl, pos))
    np.testing.assert_allclose(fwd.lift, hover.lift, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fwd.lambda_i, hover.lambda_i, rtol=1e-9)
    np.testing.assert_allclose(fwd.thrust, hover.thrust, rtol=1e-9)


def test_forward_band_matches_monte_carlo():
    """The linearised band in forward flight (Drees inflow, coned blade, cyclic) equals the
    spread of reconstructions of velocity samples from the same covariance (each step is
    its own Glauert fixed point, so the samples can be time steps; 4000 samples: ~2 %
    sampling error on a standard deviation; 2 % agreement measured)."""
    pb = load_problem(CONFIG)
    rot = dataclasses.replace(pb.rotor, trim=None, cyclic_sin=np.deg2rad(-1.5))
    aero = pb.aero
    rng = np.random.default_rng(3)
    n_b = 4
    r_b = rot.root_radius + (np.arange(n_b) + 0.5) * rot.blade.length / n_b
    L = rng.normal(size=(2 * n_b, 2 * n_b)) * 0.05
    cov_blade = L @ L.T + 0.01 * np.eye(2 * n_b)
    n_mc = 4000
    t, pos, vel = _rigid_forward(rot, n_mc, r_b, beta=0.02)
    # one azimuth for every sample, so that they are draws of the same state
    # the velocities as given (the samples are draws of them, not of the positions)
    flight = FlightInputs(t, np.full(t.size, 0.7),
                          np.tile([rot.collective, 0.0, rot.cyclic_sin], (t.size, 1)), pos,
                          inplane_velocity="states")
    cov = np.broadcast_to(cov_blade, (n_mc, rot.n_blades, 2 * n_b, 2 * n_b))
    rec = reconstruct_lift(rot, aero, r_b, vel, cov, n_stations=12, flight=flight)
    chol = np.linalg.cholesky(cov_blade)
    samples = vel.copy()
    for b in range(rot.n_blades):
        d = rng.normal(size=(n_mc, 2 * n_b)) @ chol.T
        samples[:, b, :, 1] += d[:, :n_b]
        samples[:, b, :, 2] += d[:, n_b:]
    mc = reconstruct_lift(rot, aero, r_b, samples, n_stations=12, flight=flight)
    # atol 1 % of the largest band: where the first-order sensitivity nearly cancels (the
    # retreating blade near the root, sigma 0.2 N/m) the second order shows (+13 %)
    np.testing.assert_allclose(mc.lift.std(axis=0), rec.lift_std[0], rtol=0.05,
                               atol=0.01 * rec.lift_std[0].max())


def _lagging_blade(n_t, r_b, e=0.269, zeta0=-0.01, zeta1=0.004, beta=0.03, jitter=0.0,
                   speed_ripple=0.0, seed=0):
    """A rigid blade lagging ``zeta = zeta0 + zeta1 sin psi`` about a hinge at ``e`` with a
    coning ``beta``, on a hub whose speed may ripple (``Omega (1 + a sin psi)``) and with
    jittered sample times: positions and their exact velocities on the rotating axes."""
    rng = np.random.default_rng(seed)
    om0 = 2.0 * np.pi
    t = np.arange(n_t) * 1e-3 + jitter * 1e-3 * rng.uniform(-0.3, 0.3, n_t)
    psi = om0 * t - speed_ripple * np.cos(om0 * t)
    om = om0 * (1.0 + speed_ripple * np.sin(om0 * t))
    zeta = zeta0 + zeta1 * np.sin(psi)
    zdot = zeta1 * np.cos(psi) * om
    rho = (r_b - e) * np.cos(beta)
    shape = (n_t, 2, r_b.size)
    z, zd, o = (np.broadcast_to(a[:, None, None], shape) for a in (zeta, zdot, om))
    pos = np.zeros(shape + (3,))
    pos[..., 0] = e + rho * np.cos(z)
    pos[..., 1] = rho * np.sin(z)
    pos[..., 2] = (r_b - e) * np.sin(beta)
    vel = np.zeros_like(pos)
    # v = p_dot + Omega i3 x p
    vel[..., 0] = -rho * np.sin(z) * zd - o * pos[..., 1]
    vel[..., 1] = rho * np.cos(z) * zd + o * pos[..., 0]
    return t, psi, pos, vel


def test_kinematic_velocity_of_a_lagging_blade():
    """Closed form of a rigid blade lagging at 1/rev on a hub with a 5 % speed ripple,
    jittered samples: central differences to O(h^2) (measured 2.2e-5 m/s at the ends; a
    backward difference is 7.5e-3 m/s off, a missing Omega x p 44 m/s)."""
    r_b = np.array([1.3, 3.1, 4.8, 6.6])
    t, psi, pos, vel = _lagging_blade(2000, r_b, jitter=1.0, speed_ripple=0.05)
    np.testing.assert_allclose(kinematic_velocity(t, psi, pos), vel, rtol=0, atol=1e-4)
    with pytest.raises(ValueError, match="kinematic_velocity"):
        kinematic_velocity(t[:1], psi[:1], pos[:1])


def test_forward_inplane_velocity_from_the_positions():
    """Forward flight (Drees, cyclic): a 1/rev bias on the given in-plane velocities (the
    filter's lagging velocity states) leaves the default reconstruction unchanged, it
    takes them from the positions; with ``inplane_velocity="states"`` it shows."""
    pb = load_problem(CONFIG)
    rot = dataclasses.replace(pb.rotor, trim=None, cyclic_cos=np.deg2rad(0.2),
                              cyclic_sin=np.deg2rad(-1.5))
    r_b = rot.root_radius + (np.arange(4) + 0.5) * rot.blade.length / 4
    t, psi, pos, vel = _lagging_blade(1001, r_b)
    ctrl = np.tile([rot.collective, rot.cyclic_cos, rot.cyclic_sin], (t.size, 1))
    biased = vel.copy()
    biased[..., 1] += 0.004 * r_b * np.sin(psi)[:, None, None]

    def rec(v, source):
        return reconstruct_lift(rot, pb.aero, r_b, v, n_stations=12,
                                flight=FlightInputs(t, psi, ctrl, pos, source)).lift

    exact = rec(vel, "states")
    scale = np.abs(exact).max()
    # the differences' O(h^2): 1e-7 of the largest lift measured; the bias moves it 1.3e-3
    np.testing.assert_allclose(rec(biased, "positions"), exact, rtol=0, atol=1e-5 * scale)
    assert np.abs(rec(biased, "states") - exact).max() > 5e-4 * scale
    with pytest.raises(ValueError, match="inplane_velocity"):
        rec(vel, "fit")
