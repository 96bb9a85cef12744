"""Modes of the Exudyn beam reference (its own rotating-frame linearisation) against the
classical rotating-cantilever table and the rigid articulated blade (issue 17)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rotorid.config import load_problem, repo_root
from rotorid.spec import HingeSpec

pytestmark = pytest.mark.exudyn
pytest.importorskip("exudyn")

from rotorid.reference.modes import reference_modes  # noqa: E402

#: Wright et al. (1982) / Hodges and Rutkowski (1981): omega sqrt(m L^4 / EI).
WRIGHT = {0.0: (3.5160, 22.0345), 12.0: (13.1702, 37.6031)}


@pytest.fixture(scope="module")
def paper():
    return load_problem(repo_root() / "configs" / "paper.yaml")


def _uniform(blade, **values):
    return dataclasses.replace(blade, **{k: np.full_like(blade.EA, v) for k, v in values.items()})


def _cantilever(paper, **blade_values):
    b = _uniform(paper.rotor.blade, **blade_values) if blade_values else paper.rotor.blade
    rotor = dataclasses.replace(paper.rotor, root_radius=0.0, radius=b.length, hinges=(),
                                collective=0.0, blade=b)
    scale = np.sqrt(float(b.mass_per_length[0]) * b.length**4 / float(b.EIyy[0]))
    return rotor, scale


@pytest.mark.parametrize("lam", [0.0, 12.0])
def test_rotating_cantilever_against_wright_table_at_the_default_nodes(paper, lam):
    from rotorid.config import ReferenceConfig

    # Wright's beam: Euler-Bernoulli, inextensible, no section inertia; flap and lag alike
    # (EIzz = EIyy), so that omega_lag^2 = omega_flap^2 - Omega^2 (no Coriolis coupling
    # with the axial modes at 100 x EA)
    b = paper.rotor.blade
    ix = float(b.inertia_x[0])
    rotor, scale = _cantilever(paper, EA=100 * float(b.EA[0]), EIzz=float(b.EIyy[0]),
                               inertia_x=1e-3 * ix, inertia_y=1e-3 * ix, inertia_z=1e-3 * ix)
    nodes = ReferenceConfig().nodes_per_blade
    omega = lam / scale
    m = reference_modes(rotor, dataclasses.replace(paper.reference, nodes_per_blade=nodes),
                        omega=omega, n_modes=6)
    for k in (1, 2):
        w = WRIGHT[lam][k - 1]
        # 0.5 %: the bound on the reference at its default mesh (measured at 25
        # nodes: flap 1 +0.01 %, +0.03 %; flap 2 +0.35 %, +0.29 %; converging in h^2 from
        # above, linear beam elements; 5 nodes: flap 2 +16.5 %)
        np.testing.assert_allclose(2 * np.pi * m.hz(f"flap{k}") * scale, w, rtol=5e-3, atol=0)
        w_lag = np.sqrt(w**2 - lam**2)
        np.testing.assert_allclose(2 * np.pi * m.hz(f"lag{k}") * scale, w_lag, rtol=5e-3,
                                   atol=0)
    # the steady state's residual: round-off of the 100 x EA axial forces (0.3 N at
    # lambda 12), far below the root tension m Omega^2 L^2 / 2
    tension = float(b.mass_per_length[0]) * omega**2 * b.length**2 / 2
    assert m.residual < 1e-3 * max(tension, 1e3)


def test_seed_mesh_second_flap_is_too_stiff(paper):
    # the seed's 5 nodes (4 linear elements): the second flap mode 16.5 % above the table,
    # the reason for the default of 25 (docs/modes.md); the first within 1 %
    rotor, scale = _cantilever(paper)
    m5 = reference_modes(rotor, paper.reference, omega=0.0, n_modes=6, nodes_per_blade=5)
    np.testing.assert_allclose(2 * np.pi * m5.hz("flap1") * scale, WRIGHT[0.0][0], rtol=1e-2,
                               atol=0)
    assert 1.15 * WRIGHT[0.0][1] < 2 * np.pi * m5.hz("flap2") * scale < 1.18 * WRIGHT[0.0][1]


def test_lag_is_flap_minus_spin_softening(paper):
    # inextensible, inertia-free beam: omega_lag^2 = omega_flap^2 - Omega^2
    ix = float(paper.rotor.blade.inertia_x[0])
    rotor, scale = _cantilever(paper, EA=100 * float(paper.rotor.blade.EA[0]),
                               inertia_x=1e-3 * ix, inertia_y=1e-3 * ix, inertia_z=1e-3 * ix)
    omega = 12.0 / scale
    m = reference_modes(rotor, paper.reference, omega=omega, n_modes=6, nodes_per_blade=9)
    for k in (1, 2):
        w_flap, w_lag = 2 * np.pi * m.hz(f"flap{k}"), 2 * np.pi * m.hz(f"lag{k}")
        # 1e-3: the section inertias left (1e-3 of the strip's) and the shear flexibility
        np.testing.assert_allclose(w_lag**2, w_flap**2 - omega**2, rtol=1e-3, atol=0)


def _articulated(paper, damping):
    blade = _uniform(paper.rotor.blade, EIyy=4e8, EIzz=4e8, GJ=8.4e8, inertia_x=1e-4,
                     inertia_y=1e-4, inertia_z=1e-4)
    hinges = (HingeSpec("lag", 0.269, damping), HingeSpec("flap", 0.289, damping),
              HingeSpec("pitch", paper.rotor.root_radius))
    return dataclasses.replace(paper.rotor, n_blades=1, blade=blade, gravity=0.0,
                               collective=0.0, hinges=hinges)


def _moments(rotor, e):
    m = float(rotor.blade.mass_per_length[0])
    a, b = rotor.root_radius - e, rotor.radius - e
    return m * (b**2 - a**2) / 2.0, m * (b**3 - a**3) / 3.0


def test_articulated_hinge_frequencies_and_dampers(paper):
    rotor = _articulated(paper, 0.0)
    m = reference_modes(rotor, paper.reference, n_modes=4)
    omega = rotor.omega
    S_b, I_b = _moments(rotor, 0.289)
    S_z, I_z = _moments(rotor, 0.269)
    # rigid-blade closed forms; 1e-3: the stiff blade's flexibility is ~1e-4
    np.testing.assert_allclose(2 * np.pi * m.hz("flap1") / omega, np.sqrt(1 + 0.289 * S_b / I_b),
                               rtol=1e-3, atol=0)
    np.testing.assert_allclose(2 * np.pi * m.hz("lag1") / omega, np.sqrt(0.269 * S_z / I_z),
                               rtol=1e-3, atol=0)
    c = 7.5e3
    md = reference_modes(_articulated(paper, c), paper.reference, n_modes=6)
    flap = np.roots([I_b, c, (I_b + 0.289 * S_b) * omega**2])
    lag = np.sort(np.roots([I_z, c, 0.269 * S_z * omega**2]).real)
    np.testing.assert_allclose(md.eigenvalues[md.index("flap1")], flap[np.argmax(flap.imag)],
                               rtol=1e-3)
    od = np.sort([md.eigenvalues[md.index(f"lag_od{k}")].real for k in (1, 2)])
    np.testing.assert_allclose(od, lag, rtol=1e-3)


def test_coriolis_coupling_of_lag_with_the_axial_modes_matches_the_user_model(paper):
    # With the paper's EA the Coriolis forces couple in-plane bending to the axial modes
    # and lower omega_lag^2 below omega_flap^2 - Omega^2 by ~4 Omega^2 / omega_axial^2 of
    # omega_lag^2 (-0.32 % at lambda = 12). A second engine (the user model, 16 bodies)
    # gives the same shift; without the Coriolis term it would be zero.
    from rotorid.multibody.modes import user_model_modes
    from rotorid.spec import UserModelSpec

    ix = float(paper.rotor.blade.inertia_x[0])
    rotor, scale = _cantilever(paper, inertia_x=1e-3 * ix, inertia_y=1e-3 * ix,
                               inertia_z=1e-3 * ix)
    omega = 12.0 / scale

    def shift(m):
        w_flap, w_lag = 2 * np.pi * m.hz("flap1"), 2 * np.pi * m.hz("lag1")
        return w_lag**2 / (w_flap**2 - omega**2) - 1.0

    ref = shift(reference_modes(rotor, paper.reference, omega=omega, n_modes=6,
                                nodes_per_blade=9))
    um = shift(user_model_modes(rotor, UserModelSpec(bodies_per_blade=16,
                                                     structural_damping=0.0),
                                omega=omega, n_modes=6))
    assert -4e-3 < ref < -2.5e-3, ref
    # 5e-5: the two discretisations (measured -3.204e-3 and -3.224e-3)
    np.testing.assert_allclose(ref, um, rtol=0, atol=5e-5)
