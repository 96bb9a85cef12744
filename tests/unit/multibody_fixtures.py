"""Spec objects of the seed's rotor (Table 1) for the multibody tests."""

from __future__ import annotations

import numpy as np

from rotorid.spec import AeroSpec, BladeSpec, HingeSpec, RotorSpec

L = 6.988
MASS = 82.76
CHORD = 0.537
EA = 5.69e8
EI = 4.0e5
GJ = 8.4e5


def paper_blade(stiffness_scale: float = 1.0) -> BladeSpec:
    mpl = MASS / L
    ix = mpl * CHORD**2 / 12.0
    ga = EA / 2.6 * 5.0 / 6.0

    def one(x: float) -> np.ndarray:
        return np.array([x, x], dtype=float)

    k = stiffness_scale
    return BladeSpec(
        length=L, span=np.array([0.0, L]), mass_per_length=one(mpl), chord=one(CHORD),
        EA=one(k * EA), GAy=one(k * ga), GAz=one(k * ga), GJ=one(k * GJ), EIyy=one(k * EI),
        EIzz=one(k * EI), inertia_x=one(ix), inertia_y=one(1e-3 * ix), inertia_z=one(ix),
    )


PAPER_HINGES = (
    HingeSpec("lag", 0.269, 7.5e3),
    HingeSpec("flap", 0.289, 7.5e3),
    HingeSpec("pitch", 0.432),
)


def paper_rotor(
    n_blades: int = 2,
    omega: float = 2.0 * np.pi,
    collective: float = np.deg2rad(3.0),
    hinges: tuple[HingeSpec, ...] = PAPER_HINGES,
    root_radius: float = 0.432,
    gravity: float = 9.81,
    stiffness_scale: float = 1.0,
) -> RotorSpec:
    return RotorSpec(
        n_blades=n_blades, root_radius=root_radius, radius=root_radius + L, hinges=hinges,
        blade=paper_blade(stiffness_scale), omega=omega, collective=collective,
        gravity=gravity, air_density=1.225,
    )


def paper_aero() -> AeroSpec:
    return AeroSpec(lift_model="linear", lift_slope=2.0 * np.pi, drag_model="constant",
                    drag_coefficient=0.01)
