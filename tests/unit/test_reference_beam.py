"""Exudyn beam reference model: oracle checks of the structural setup."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from rotorid.config import load_problem, repo_root
from rotorid.spec import HingeSpec, SimulationSpec

pytestmark = pytest.mark.exudyn
pytest.importorskip("exudyn")

from rotorid.reference.exudyn_model import (  # noqa: E402
    simulate_reference,
    solve_static_reference,
)


@pytest.fixture(scope="module")
def paper():
    return load_problem(repo_root() / "configs" / "paper.yaml")


def _uniform(blade, **values):
    return dataclasses.replace(blade, **{k: np.full_like(blade.EA, v) for k, v in values.items()})


def test_static_cantilever_tip_deflection(paper):
    # Non-rotating clamped blade at zero pitch under gravity; EIzz = 4 EIyy so that a swapped
    # section mapping would give a 4x smaller flap deflection.
    blade = paper.rotor.blade
    eiyy = float(blade.EIyy[0])
    blade = _uniform(blade, EIzz=4.0 * eiyy)
    rotor = dataclasses.replace(paper.rotor, n_blades=1, hinges=(), omega=0.0, collective=0.0,
                                blade=blade)
    pos = solve_static_reference(rotor, paper.reference)
    w = float(blade.mass_per_length[0]) * rotor.gravity
    expected = w * blade.length**4 / (8.0 * eiyy)
    tip = rotor.root_radius + blade.length
    # 1e-3: linear Euler-Bernoulli oracle; shear (w L^2 / 2 GA ~ 3e-5 relative) and the
    # geometric nonlinearity of a deflection of L/80 (~1e-4) stay well below.
    np.testing.assert_allclose(-pos[0, -1, 2], expected, rtol=1e-3, atol=0.0)
    np.testing.assert_allclose(pos[0, -1, :2], [tip, 0.0], rtol=0.0, atol=2e-3)


def test_rigid_articulated_flap_frequency(paper):
    # Stiff beam, flap hinge only, no damping, no gravity: a small flap perturbation
    # oscillates at nu^2 = 1 + e S / I per rev (S, I: first and second mass moments of the
    # blade about the flap hinge).
    e = 0.289
    blade = _uniform(paper.rotor.blade, EIyy=4e8, EIzz=4e8, inertia_x=1e-4, inertia_y=1e-4,
                     inertia_z=1e-4)
    rotor = dataclasses.replace(paper.rotor, n_blades=1, blade=blade, gravity=0.0,
                                hinges=(HingeSpec("flap", e, 0.0),
                                        HingeSpec("pitch", paper.rotor.root_radius)))
    sim = SimulationSpec(dt=1e-3, duration=4.0, gravity_ramp=0.0, aero_ramp=0.0)
    res = simulate_reference(rotor, paper.aero, paper.reference, sim, "gravity",
                             hinge_rates={"flap": 0.01})
    beta = res.hinge_angles[:, 0, 0]
    x = beta - beta.mean()
    k = np.nonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    crossings = res.time[k] - x[k] * sim.dt / (x[k + 1] - x[k])
    measured = 2.0 * np.pi / np.diff(crossings).mean() / rotor.omega
    m = float(blade.mass_per_length[0])
    a, b = rotor.root_radius - e, rotor.radius - e
    s1, i2 = m * (b**2 - a**2) / 2.0, m * (b**3 - a**3) / 3.0
    # 2e-3: period from 4 up-crossings on a 1 ms grid (the beam's residual flexibility at
    # EI = 4e8 N m^2 shifts nu by < 1e-5).
    np.testing.assert_allclose(measured, np.sqrt(1.0 + e * s1 / i2), rtol=2e-3, atol=0.0)


def test_short_run_grid_symmetry_and_no_files(paper, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sim = SimulationSpec(dt=1e-3, duration=0.2, gravity_ramp=0.1, aero_ramp=0.1)
    seen = []
    res = simulate_reference(paper.rotor, paper.aero, paper.reference, sim, "gravity",
                             progress=seen.append)
    assert list(tmp_path.iterdir()) == []  # no Exudyn solution or sensor files
    np.testing.assert_array_equal(res.time, sim.time)
    assert seen[-1] == sim.n_steps
    n_nodes = paper.reference.nodes_per_blade
    assert res.position.shape == (sim.n_steps + 1, 2, n_nodes, 3)
    assert res.hinge_angles.shape == (sim.n_steps + 1, 2, 3)
    # Initial state: straight blades along i1 moving at omega r along i2.
    np.testing.assert_allclose(res.position_rotating[0, :, :, 0],
                               np.broadcast_to(res.node_radius, (2, n_nodes)), atol=1e-12)
    np.testing.assert_allclose(res.velocity_rotating[0, :, :, 1],
                               paper.rotor.omega * np.broadcast_to(res.node_radius, (2, n_nodes)),
                               rtol=1e-12)
    # The two blades see identical loads half a turn apart: identical rotating-frame motion.
    np.testing.assert_allclose(res.position_rotating[:, 0], res.position_rotating[:, 1],
                               rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(res.hinge_angles[:, :, 2], paper.rotor.collective)
    # Rotation matrices stay orthonormal.
    r = res.rotation[-1]
    np.testing.assert_allclose(np.swapaxes(r, -1, -2) @ r, np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-10)


def test_missing_exudyn_message(monkeypatch):
    from rotorid.reference import chain

    monkeypatch.setitem(sys.modules, "exudyn", None)
    with pytest.raises(ImportError, match="pip install exudyn"):
        chain.import_exudyn()


@pytest.mark.slow
def test_node_convergence_steady_tip(paper):
    # Steady tip deflection under rotation and gravity with 5, 9 and 17 nodes (about 30 s).
    sim = dataclasses.replace(paper.simulation, duration=6.0)
    tips = {}
    for n in (5, 9, 17):
        ref = dataclasses.replace(paper.reference, nodes_per_blade=n)
        res = simulate_reference(paper.rotor, paper.aero, ref, sim, "gravity")
        last = res.time >= res.time[-1] - 2.0 * np.pi / paper.rotor.omega
        tips[n] = res.position_rotating[last, 0, -1, 2].mean()
    print("steady tip z by nodes:", tips)
    # Differences shrink with refinement, and 5 nodes are within 1% of 17.
    assert abs(tips[9] - tips[17]) < abs(tips[5] - tips[17])
    np.testing.assert_allclose(tips[5], tips[17], rtol=1e-2, atol=0.0)
