"""Stage ``simulate-user-model``: the finite-segment user model, gravity and aero cases."""

from __future__ import annotations

from typing import Any

import numpy as np

from rotorid.progress import progress_bar
from rotorid.stages.base import StageContext, StageOutcome, run_cached

SCHEMA_VERSION = 2  # 2: sealed (SHA-256 user block), Fletcher-32, config_sections
OUTPUT = "user_model.h5"


def to_rotating_axes(vec: np.ndarray, time: np.ndarray, omega: float) -> np.ndarray:
    """Components of fixed-frame vectors along each blade's hub-rotating axes i1, i2, i3.

    Parameters
    ----------
    vec : ndarray, shape (n_t, n_blades, n, 3)
    time : ndarray, shape (n_t,), s
    omega : float, rad/s

    Returns
    -------
    ndarray, same shape: ``R_z(psi_b)^T vec`` with ``psi_b = omega t + 2 pi b / n_blades``
    (for a velocity: the absolute velocity on the rotating axes, i2 component ~ omega r,
    the convention of the reference and of the sensors).
    """
    n_bl = vec.shape[1]
    psi = omega * time[:, None] + 2.0 * np.pi * np.arange(n_bl)[None, :] / n_bl
    c, s = np.cos(psi)[..., None], np.sin(psi)[..., None]
    out = vec.copy()
    out[..., 0] = c * vec[..., 0] + s * vec[..., 1]
    out[..., 1] = -s * vec[..., 0] + c * vec[..., 1]
    return out


def _case_datasets(res: Any, case: str, omega: float) -> dict[str, Any]:
    out: dict[str, Any] = {
        "q": (res.q, "mixed: m, -"),
        "v": (res.v, "mixed: m/s, rad/s"),
        "lam": (res.lam, "mixed: N, N m"),
        "mu": (res.mu, "mixed"),
        "bodies": {
            "radius": (res.body_radius, "m"),
            "position_fixed": (res.position_fixed, "m"),
            "velocity_fixed": (res.velocity_fixed, "m/s"),
            "position_rotating": (to_rotating_axes(res.position_fixed, res.time, omega), "m"),
            "velocity_rotating": (to_rotating_axes(res.velocity_fixed, res.time, omega), "m/s"),
        },
        "hinge_angles": (res.hinge_angles, "rad"),
        "hinge_rates": (res.hinge_rates, "rad/s"),
        "hinge_names": (np.array(res.hinge_kinds, dtype=str), "-"),
        "hub_torque": (res.hub_torque, "N m"),
        "applied_force": (res.applied_force, "N"),
        "energy": {
            "kinetic": (res.kinetic_energy, "J"),
            "potential": (res.potential_energy, "J"),
            "elastic": (res.elastic_energy, "J"),
            "dissipation": (res.dissipation, "W"),
        },
        "newton_iterations": (res.newton_iterations, "-"),
        "steady": {"displacement_z": (res.steady_vertical_displacement, "m")},
    }
    if case == "aero":
        out["thrust"] = (res.thrust, "N")
        out["lambda_i"] = (res.lambda_i, "-")
    return out


def simulate_user_model_stage(ctx: StageContext) -> StageOutcome:
    """Simulate the user model under gravity and with embedded aerodynamics, write."""

    def compute():
        from rotorid.multibody.simulate import simulate_user_model

        pb = ctx.problem
        datasets: dict[str, Any] = {"time": (pb.simulation.time, "s")}
        for case in ("gravity", "aero"):
            with progress_bar(f"user model [{case}]", pb.simulation.n_steps, ctx.quiet) as adv:
                res = simulate_user_model(
                    pb.rotor, pb.user_model, pb.simulation, case, pb.aero, adv,
                    corotating=pb.user_model.corotating_bdf,
                )
            datasets[case] = _case_datasets(res, case, pb.rotor.omega)
        return datasets, {}

    return run_cached(
        ctx, stage="simulate-user-model", schema_version=SCHEMA_VERSION,
        output=ctx.path(OUTPUT), inputs={}, compute=compute,
    )
