"""Aerodynamic flap damping of the rigid articulated blade in both engines' linearisations
(issue 17, "gravity and aerodynamics optional"): the Lock-number closed form."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rotorid.config import load_problem, repo_root
from rotorid.multibody.modes import user_model_modes
from rotorid.spec import AeroSpec, HingeSpec, UserModelSpec

AERO = AeroSpec(lift_model="linear", lift_slope=2.0 * np.pi, drag_model="constant",
                drag_coefficient=0.0)
#: Damping-ratio tolerance per engine (the discretisation of the strip integral).
RTOL = {"reference": 1e-3, "user_model": 5e-3}


@pytest.fixture(scope="module")
def paper():
    return load_problem(repo_root() / "configs" / "paper.yaml")


def _rigid_flapping(paper, e: float, root: float):
    """One stiff uniform blade on a flap hinge at ``e`` (m), pitch bearing at ``root``."""
    b = paper.rotor.blade
    chord = float(np.mean(b.chord))

    def full(v):
        return np.full_like(b.EA, v)

    blade = dataclasses.replace(b, EIyy=full(4e8), EIzz=full(4e8), GJ=full(8.4e8),
                                inertia_x=full(1e-4), inertia_y=full(1e-4),
                                inertia_z=full(1e-4), chord=full(chord),
                                mass_per_length=full(float(np.mean(b.mass_per_length))))
    hinges = (HingeSpec("flap", e, 0.0), HingeSpec("pitch", root))
    return dataclasses.replace(paper.rotor, n_blades=2, blade=blade, gravity=0.0,
                               collective=0.0, hinges=hinges, root_radius=root,
                               radius=root + b.length)


def _closed_form(rotor, e: float):
    """Rigid blade at zero pitch and thrust: ``I_b b'' + c b' + (I_b + e S_b) Omega^2 b = 0``.

    A flap rate ``b'`` gives each strip the normal velocity ``(r - e) b'`` against the
    in-plane ``Omega r``: lift ``-1/2 rho a c Omega r (r - e) b' dr`` (zero angle of attack,
    no inflow), so ``c = 1/2 rho a c Omega int_{r_0}^R r (r - e)^2 dr``. At ``e = r_0 = 0``:
    ``zeta = gamma / 16``, ``gamma = rho a c R^4 / I_b`` (Lock number).
    """
    m = float(rotor.blade.mass_per_length[0])
    chord = float(rotor.blade.chord[0])
    a, b = rotor.root_radius - e, rotor.radius - e  # blade span, measured from the hinge
    I_b = m * (b**3 - a**3) / 3.0
    S_b = m * (b**2 - a**2) / 2.0
    # int r (r - e)^2 dr = int (x + e) x^2 dx, x = r - e
    moment = (b**4 - a**4) / 4.0 + e * (b**3 - a**3) / 3.0
    c_aero = 0.5 * rotor.air_density * AERO.lift_slope * chord * rotor.omega * moment
    k = (I_b + e * S_b) * rotor.omega**2
    zeta = c_aero / (2.0 * np.sqrt(k * I_b))
    return zeta, np.sqrt(k / I_b), I_b


def _reference(rotor, paper, **kw):
    pytest.importorskip("exudyn")
    from rotorid.reference.modes import reference_modes

    return reference_modes(rotor, paper.reference, n_modes=4, **kw)


def _user_model(rotor, **kw):
    return user_model_modes(rotor, UserModelSpec(bodies_per_blade=16, structural_damping=0.0),
                            n_modes=4, **kw)


@pytest.mark.parametrize("engine", ["reference", "user_model"])
def test_flap_damping_is_the_lock_number_over_16_at_a_central_hinge(paper, engine):
    rotor = _rigid_flapping(paper, 0.0, 0.0)
    zeta, omega_n, I_b = _closed_form(rotor, 0.0)
    gamma = (rotor.air_density * AERO.lift_slope * float(rotor.blade.chord[0])
             * rotor.radius**4 / I_b)
    np.testing.assert_allclose(zeta, gamma / 16.0, rtol=1e-12)  # the closed form's limit
    run = (lambda **kw: _reference(rotor, paper, **kw)) if engine == "reference" else (
        lambda **kw: _user_model(rotor, **kw))
    m = run(aero=AERO)
    i = m.index("flap1")
    # measured +0.001 % (reference: its Gauss stations integrate r^3 exactly, stiff beam)
    # and -0.19 % (user model: 16 strips, midpoint rule on r^3)
    np.testing.assert_allclose(m.damping_ratio[i], gamma / 16.0, rtol=RTOL[engine], atol=0)
    # the natural frequency is unchanged (aerodynamic damping only, no spring at zero
    # thrust): 1/rev at a central hinge; the damped one is sqrt(1 - zeta^2) of it
    np.testing.assert_allclose(2 * np.pi * m.natural_hz[i], omega_n, rtol=1e-3, atol=0)
    np.testing.assert_allclose(m.eigenvalues[i].imag, omega_n * np.sqrt(1 - zeta**2),
                               rtol=2e-3, atol=0)
    # and without aerodynamics the same mode is undamped
    m0 = run()
    assert abs(m0.damping_ratio[m0.index("flap1")]) < 1e-6


@pytest.mark.parametrize("engine", ["reference", "user_model"])
def test_flap_damping_with_hinge_offset_and_root_cutout(paper, engine):
    e, root = 0.289, 0.432  # the seed's flap hinge and pitch bearing
    rotor = _rigid_flapping(paper, e, root)
    zeta, omega_n, _ = _closed_form(rotor, e)
    m = _reference(rotor, paper, aero=AERO) if engine == "reference" else _user_model(
        rotor, aero=AERO)
    i = m.index("flap1")
    # measured +0.002 % and -0.18 %
    np.testing.assert_allclose(m.damping_ratio[i], zeta, rtol=RTOL[engine], atol=0)
    np.testing.assert_allclose(2 * np.pi * m.natural_hz[i], omega_n, rtol=1e-3, atol=0)
