"""Stage ``simulate-user-model``: the finite-segment user model, gravity and aero cases."""

from __future__ import annotations

from typing import Any

from rotorid.progress import progress_bar
from rotorid.stages.base import StageContext, StageOutcome, run_cached

SCHEMA_VERSION = 1
OUTPUT = "user_model.h5"


def _case_datasets(res: Any) -> dict[str, Any]:
    out: dict[str, Any] = {
        "q": (res.q, "mixed: m, -"),
        "v": (res.v, "mixed: m/s, rad/s"),
        "lam": (res.lam, "mixed: N, N m"),
        "mu": (res.mu, "mixed"),
        "bodies": {
            "radius": (res.body_radius, "m"),
            "position_fixed": (res.position, "m"),
            "velocity_fixed": (res.velocity, "m/s"),
            "position_rotating": (res.position_rotating, "m"),
            "velocity_rotating": (res.velocity_rotating, "m/s"),
        },
        "hinge_angles": (res.hinge_angles, "rad"),
        "hinge_rates": (res.hinge_rates, "rad/s"),
        "hub_torque": (res.hub_torque, "N m"),
        "steady": {"displacement_z": (res.steady_displacement_z, "m")},
    }
    if res.load_case == "aero":
        out["thrust"] = (res.thrust, "N")
        out["lambda_i"] = (res.lambda_i, "-")
        out["aero_force"] = (res.aero_force, "N")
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
                    pb.rotor, pb.user_model, pb.simulation, case, pb.aero, adv
                )
            datasets[case] = _case_datasets(res)
        return datasets, {}

    return run_cached(
        ctx, stage="simulate-user-model", schema_version=SCHEMA_VERSION,
        output=ctx.path(OUTPUT), inputs={}, compute=compute,
    )
