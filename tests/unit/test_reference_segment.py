"""Exudyn finite-segment model (the user model's topology on an independent engine)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rotorid.config import load_problem, repo_root
from rotorid.spec import HingeSpec, SimulationSpec

pytestmark = pytest.mark.exudyn
pytest.importorskip("exudyn")

from rotorid.reference.segment_model import (  # noqa: E402
    segment_properties,
    simulate_segment_reference,
)


@pytest.fixture(scope="module")
def paper():
    return load_problem(repo_root() / "configs" / "paper.yaml")


def test_segment_properties_uniform_blade(paper):
    p = segment_properties(paper.rotor, 4)
    b = paper.rotor.blade
    seg = b.length / 4
    np.testing.assert_allclose(p["mass"].sum(), b.mass, rtol=1e-12)
    np.testing.assert_allclose(p["com"], 0.0, atol=1e-12)
    m = float(b.mass_per_length[0])
    np.testing.assert_allclose(p["inertia"][:, 1], b.inertia_y[0] * seg + m * seg**3 / 12,
                               rtol=1e-12)
    k = np.array([b.EA[0], b.GAy[0], b.GAz[0], b.GJ[0], b.EIyy[0], b.EIzz[0]])
    np.testing.assert_allclose(p["stiffness"][0], k / (seg / 2), rtol=1e-12)
    np.testing.assert_allclose(p["stiffness"][1:], np.broadcast_to(k / seg, (3, 6)), rtol=1e-12)


def test_discrete_cantilever_under_gravity(paper):
    # Non-rotating clamped chain, heavily damped to settle: its tip deflection must equal
    # the discrete chain's small-deflection statics (moments and shear forces at the springs).
    n = 4
    rotor = dataclasses.replace(paper.rotor, n_blades=1, hinges=(), omega=0.0, collective=0.0)
    sim = SimulationSpec(dt=2e-3, duration=4.0, gravity_ramp=1.0, aero_ramp=1.0)
    res = simulate_segment_reference(rotor, paper.aero, sim, n, "gravity",
                                     structural_damping=0.05)
    p = segment_properties(rotor, n)
    seg, centre, w = p["length"], p["centre"], p["mass"] * rotor.gravity
    s_spring = np.arange(n) * seg
    moment = np.array([np.sum(w[j:] * (centre[j:] - s_spring[j])) for j in range(n)])
    shear = np.array([np.sum(w[j:]) for j in range(n)])
    length = rotor.blade.length
    expected = np.sum(moment / p["stiffness"][:, 4] * (length - s_spring)) + np.sum(
        shear / p["stiffness"][:, 2])
    # 2e-3: linear statics of the chain vs the geometrically nonlinear, still slightly
    # ringing dynamic solution (deflection ~ L/80, residual motion ~ 1e-4 relative).
    np.testing.assert_allclose(-res.tip_position[-1, 0, 2], expected, rtol=2e-3, atol=0.0)


def test_segment_rotor_short_run(paper):
    # Both blades, all hinges, aero: runs, stays symmetric, starts at rest in the hub frame.
    sim = SimulationSpec(dt=1e-3, duration=0.3, gravity_ramp=0.2, aero_ramp=0.2)
    res = simulate_segment_reference(paper.rotor, paper.aero, sim, 4, "aero")
    assert res.position.shape == (sim.n_steps + 1, 2, 4, 3)
    np.testing.assert_allclose(res.position_rotating[0, 0, :, 0], res.body_radius, atol=1e-12)
    np.testing.assert_allclose(res.position_rotating[:, 0], res.position_rotating[:, 1],
                               atol=1e-9)
    assert res.thrust[-1] > 0.0 and res.lambda_i[-1] > 0.0


def test_segment_flap_frequency(paper):
    # Stiff springs, flap hinge only, no damping, no gravity: nu^2 = 1 + e S / I of the
    # rigid blade (the segment inertias m l^2 / 12 about their centres make S and I exact).
    e = 0.289
    blade = dataclasses.replace(paper.rotor.blade, EIyy=paper.rotor.blade.EIyy * 1e3,
                                EIzz=paper.rotor.blade.EIzz * 1e3,
                                inertia_y=paper.rotor.blade.inertia_y * 0.0)
    rotor = dataclasses.replace(paper.rotor, n_blades=1, blade=blade, gravity=0.0,
                                hinges=(HingeSpec("flap", e, 0.0),
                                        HingeSpec("pitch", paper.rotor.root_radius)))
    sim = SimulationSpec(dt=1e-3, duration=4.0, gravity_ramp=0.0, aero_ramp=0.0)
    res = simulate_segment_reference(rotor, paper.aero, sim, 4, "gravity",
                                     hinge_rates={"flap": 0.01})
    x = res.hinge_angles[:, 0, 0] - res.hinge_angles[:, 0, 0].mean()
    k = np.nonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    crossings = res.time[k] - x[k] * sim.dt / (x[k + 1] - x[k])
    measured = 2.0 * np.pi / np.diff(crossings).mean() / rotor.omega
    m = float(blade.mass_per_length[0])
    a, b = rotor.root_radius - e, rotor.radius - e
    s1, i2 = m * (b**2 - a**2) / 2.0, m * (b**3 - a**3) / 3.0
    # 2e-3: period from 4 up-crossings on a 1 ms grid.
    np.testing.assert_allclose(measured, np.sqrt(1.0 + e * s1 / i2), rtol=2e-3, atol=0.0)
