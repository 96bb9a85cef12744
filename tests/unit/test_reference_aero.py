"""Exudyn beam reference model with aerodynamics: hover thrust and load bookkeeping."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rotorid.aero.bemt import solve_hover_closed_form
from rotorid.config import load_problem, repo_root
from rotorid.spec import SimulationSpec

pytestmark = pytest.mark.exudyn
pytest.importorskip("exudyn")

from rotorid.reference.exudyn_model import simulate_reference  # noqa: E402


@pytest.fixture(scope="module")
def paper():
    return load_problem(repo_root() / "configs" / "paper.yaml")


@pytest.fixture(scope="module")
def hover(paper):
    # 3 s with 1 s ramps: flap and thrust settle (the lag keeps creeping, which barely
    # changes the thrust). N_b = 3 bodies do not line up with the 4 beam elements.
    sim = SimulationSpec(dt=1e-3, duration=3.0, gravity_ramp=1.0, aero_ramp=1.0)
    return simulate_reference(paper.rotor, paper.aero, paper.reference, sim, "aero",
                              bodies_per_blade=3)


def _last_rev(res, omega):
    return res.time >= res.time[-1] - 2.0 * np.pi / omega


def test_steady_thrust_matches_hover_closed_form(paper, hover):
    r = paper.rotor
    thrust, lam = solve_hover_closed_form(r.n_blades, r.air_density, r.omega,
                                          float(r.blade.chord[0]), paper.aero.lift_slope,
                                          r.collective, r.root_radius, r.radius)
    last = _last_rev(hover, r.omega)
    # 2%: the closed form neglects the inflow angle in V and alpha (O(phi^2)), the profile
    # drag's vertical component, coning (cos beta ~ 0.9996) and blade bending.
    np.testing.assert_allclose(hover.thrust[last].mean(), thrust, rtol=0.02, atol=0.0)
    np.testing.assert_allclose(hover.lambda_i[last].mean(), lam, rtol=0.02, atol=0.0)


def test_thrust_is_the_vertical_sum_and_lambda_momentum_balance(paper, hover):
    r = paper.rotor
    k = -1
    u = hover.lambda_i[k] * r.omega * r.radius
    # momentum theory (seed eq. 14): u_i = sqrt(T / (2 rho A)), to the inflow tolerance.
    np.testing.assert_allclose(u, np.sqrt(hover.thrust[k] / (2 * r.air_density * r.disk_area)),
                               rtol=1e-9, atol=0.0)
    # Vertical force ~ lift (drag and coning tilt it by ~ phi, beta): within 3%.
    total_lift = (hover.lift_per_length[k] * hover.station_dr).sum()
    np.testing.assert_allclose(hover.thrust[k], total_lift, rtol=0.03, atol=0.0)


def test_body_lift_sums_to_the_blade_lift(hover):
    # Body spans cut across beam elements; the per-body Gauss integration must still add up
    # to the station integral of the blade (quadrature of a field smooth per element: 1e-3).
    blade_lift = (hover.lift_per_length * hover.station_dr).sum(axis=-1)
    np.testing.assert_allclose(hover.body_lift.sum(axis=-1)[-1], blade_lift[-1], rtol=1e-3,
                               atol=0.0)
    assert hover.body_lift.shape == hover.thrust.shape + (2, 3)
    # Lift grows towards the tip (dL ~ r^2 away from the root).
    assert np.all(np.diff(hover.body_lift[-1], axis=-1) > 0.0)
    assert hover.lift_per_length_mean.shape == (2, hover.station_s.size)
    np.testing.assert_allclose(hover.lift_per_length_mean[0], hover.lift_per_length_mean[1],
                               rtol=1e-6, atol=1e-9)


def test_aero_ramp_starts_from_zero(hover):
    assert hover.thrust[0] == 0.0
    assert np.all(hover.lift_per_length[0] == 0.0)


@pytest.mark.slow
def test_converged_in_time_step(paper):
    # Halving dt changes the steady state by less than 1e-4 relative (about 20 s).
    out = {}
    for dt in (1e-3, 5e-4):
        sim = SimulationSpec(dt=dt, duration=3.0, gravity_ramp=1.0, aero_ramp=1.0)
        res = simulate_reference(paper.rotor, paper.aero, paper.reference, sim, "aero")
        last = _last_rev(res, paper.rotor.omega)
        out[dt] = (res.position_rotating[last, 0, -1].mean(axis=0),
                   res.hinge_angles[last, 0, :2].mean(axis=0), res.thrust[last].mean())
    print("dt convergence:", out)
    (p1, h1, t1), (p2, h2, t2) = out[1e-3], out[5e-4]
    np.testing.assert_allclose(p1, p2, rtol=0.0, atol=1e-4 * np.abs(p2).max())
    np.testing.assert_allclose(h1, h2, rtol=1e-3, atol=1e-6)
    np.testing.assert_allclose(t1, t2, rtol=1e-4, atol=0.0)


def test_load_case_is_checked(paper):
    sim = dataclasses.replace(paper.simulation, duration=0.01)
    with pytest.raises(ValueError, match="load_case"):
        simulate_reference(paper.rotor, paper.aero, paper.reference, sim, "wind")
