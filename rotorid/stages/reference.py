"""Stage ``simulate-reference``: the Exudyn reference model and its virtual sensors."""

from __future__ import annotations

from typing import Any

import numpy as np

from rotorid.progress import progress_bar
from rotorid.stages.base import StageContext, StageOutcome, run_cached

# 2: sealed (SHA-256 user block), Fletcher-32, config_sections; 3: node accelerations,
# element section resultants, gravity, per-channel sensor units (issue 12)
SCHEMA_VERSION = 3
OUTPUT = "reference.h5"


def _case_datasets(res: Any, s_bodies: np.ndarray, omega: float) -> dict[str, Any]:
    from rotorid.lift import last_revolution_mean
    from rotorid.reference.sensors import interpolate_along_span

    r_bodies = res.node_radius[0] - res.node_s[0] + s_bodies
    z_bodies = interpolate_along_span(res.position, res.node_s, s_bodies)[..., 2]
    out: dict[str, Any] = {
        "nodes": {
            "span": (res.node_s, "m"),
            "radius": (res.node_radius, "m"),
            "position_fixed": (res.position, "m"),
            "velocity_fixed": (res.velocity, "m/s"),
            "position_rotating": (res.position_rotating, "m"),
            "velocity_rotating": (res.velocity_rotating, "m/s"),
            "acceleration_fixed": (res.acceleration, "m/s2"),
        },
        "gravity": (res.gravity, "m/s2"),
        "elements": {
            "span": (res.element_s, "m"),
            "radius": (res.node_radius[0] - res.node_s[0] + res.element_s, "m"),
            "axial_strain": (res.axial_strain, "1"),
            "curvature": (res.curvature, "1/m"),
            "section_moment": (res.section_moment, "N m"),
        },
        "hinge_angles": (res.hinge_angles, "rad"),
        "hinge_names": (np.array(res.hinge_kinds, dtype=str), "-"),
        "steady": {
            "displacement_z": (last_revolution_mean(res.time, res.position[..., 2], omega), "m")
        },
        "bodies": {"radius": (r_bodies, "m"), "displacement_z": (z_bodies, "m")},
    }
    if res.load_case == "aero":
        out["stations"] = {"radius": (res.station_radius, "m"), "span": (res.station_s, "m")}
        out["lift"] = (res.lift_per_length, "N/m")
        out["drag"] = (res.drag_per_length, "N/m")
        out["steady"]["lift"] = (res.lift_per_length_mean, "N/m")
        out["steady"]["drag"] = (res.drag_per_length_mean, "N/m")
        out["body_lift"] = (res.body_lift, "N")
        out["thrust"] = (res.thrust, "N")
        out["lambda_i"] = (res.lambda_i, "-")
    return out


def simulate_reference_stage(ctx: StageContext) -> StageOutcome:
    """Run the reference for both load cases, sample every configured sensor, write."""
    out = ctx.path(OUTPUT)

    def compute():
        from rotorid.reference.exudyn_model import simulate_reference
        from rotorid.reference.sensors import body_centre_span, sample_sensors

        pb = ctx.problem
        rotor, nb = pb.rotor, pb.user_model.bodies_per_blade
        s_bodies = body_centre_span(nb, rotor.blade.length)
        datasets: dict[str, Any] = {"time": (pb.simulation.time, "s")}
        results = {}
        for case in ("gravity", "aero"):
            with progress_bar(f"reference [{case}]", pb.simulation.n_steps, ctx.quiet) as adv:
                results[case] = simulate_reference(
                    rotor, pb.aero, pb.reference, pb.simulation, case, adv, bodies_per_blade=nb,
                    layouts=pb.layouts,
                )
            datasets[case] = _case_datasets(results[case], s_bodies, rotor.omega)
        assert pb.noise is not None
        rng = np.random.default_rng(pb.noise.seed)
        channels = sample_sensors(results["aero"], pb.layouts, nb, pb.noise, rng)
        names = list(channels)
        units = {s.channel_name(b): s.units for lay in pb.layouts for s in lay.sensors
                 for b in range(rotor.n_blades)}
        datasets["sensors"] = {
            "names": (np.array(names, dtype=str), "-"),
            "true": (np.stack([channels[n][0] for n in names], axis=1), "see sensors/units"),
            "measured": (np.stack([channels[n][1] for n in names], axis=1),
                         "see sensors/units"),
            "units": (np.array([units[n] for n in names], dtype=str), "-"),
        }
        attrs = {
            "noise_seed": pb.noise.seed,
            "engine": pb.reference.engine,
            "engine_wall_seconds": {c: r.wall_time for c, r in results.items()},
        }
        return datasets, attrs

    return run_cached(
        ctx, stage="simulate-reference", schema_version=SCHEMA_VERSION, output=out,
        inputs={}, compute=compute,
    )
