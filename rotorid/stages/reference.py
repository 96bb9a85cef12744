"""Stage ``simulate-reference``: the Exudyn reference model and its virtual sensors."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
from rich.text import Text

from rotorid.progress import console, progress_bar
from rotorid.stages.base import StageContext, StageOutcome, run_cached
from rotorid.stages.coords import (
    ComponentUnits,
    channel_coords,
    channel_units,
    coord,
    forward_flight_coords,
    labels,
    rotor_coords,
)

#: 2: sealed (SHA-256 user block), Fletcher-32, config_sections; 3: netCDF-4 layout
#: (dimension scales, coordinates, per-component units, azimuth, config_yaml).
#: 4: station sensors (issue 12): node accelerations, element resultants, gravity.
#: 5: forward flight (issue 13): applied controls and blade pitch, inflow states, hub load
#: coefficients per case; trim result in the root attributes.
#: 6: ``sensors/controls`` (issue 14): the recorded pitch controls on the measurement side.
SCHEMA_VERSION = 6
OUTPUT = "reference.h5"


#: Datasets a summary store leaves out (``output.store: summary``, docs/artefacts.md).
SUMMARY_DROP = ("*/nodes/position_fixed", "*/nodes/position_rotating",
                "*/nodes/velocity_rotating")

_TB = ("time", "blade")


def _case_datasets(res: Any, s_bodies: np.ndarray, omega: float) -> dict[str, Any]:
    from rotorid.lift import last_revolution_mean
    from rotorid.reference.sensors import interpolate_along_span

    r_bodies = res.node_radius[0] - res.node_s[0] + s_bodies
    z_bodies = interpolate_along_span(res.position, res.node_s, s_bodies)[..., 2]
    node3 = (*_TB, "node", "xyz")
    out: dict[str, Any] = {
        "nodes": {
            "span": (res.node_s, "m", ("node",), {"long_name": "distance from the blade root"}),
            "radius": (res.node_radius, "m", ("node",), {"long_name": "undeformed radius"}),
            "position_fixed": (res.position, "m", node3),
            "velocity_fixed": (res.velocity, "m/s", node3),
            "position_rotating": (res.position_rotating, "m", node3),
            "velocity_rotating": (res.velocity_rotating, "m/s", node3),
            "acceleration_fixed": (res.acceleration, "m/s2", node3,
                                   {"long_name": "node acceleration (integrator), fixed frame"}),
        },
        "gravity": (res.gravity, "m/s2", ("time", "xyz"), {"long_name": "applied gravity"}),
        "element": coord("element", res.element_s, "m", "beam element midpoint span"),
        "elements": {
            "span": (res.element_s, "m", ("element",)),
            "radius": (res.node_radius[0] - res.node_s[0] + res.element_s, "m", ("element",)),
            "axial_strain": (res.axial_strain, "1", (*_TB, "element")),
            "curvature": (res.curvature, "1/m", (*_TB, "element", "xyz"),
                          {"long_name": "CurvatureLocal [twist, kappa_y, kappa_z]"}),
            "section_moment": (res.section_moment, "N m", (*_TB, "element", "xyz"),
                               {"long_name": "TorqueLocal [GJ k_x, EI_y k_y, EI_z k_z]"}),
        },
        "hinge_angles": (res.hinge_angles, "rad", (*_TB, "hinge")),
        "controls": (res.controls, "rad", ("time", "control"),
                     {"long_name": "applied theta0, theta1c, theta1s (cyclic ramped with the "
                                   "loads)"}),
        "pitch": (res.pitch, "rad", _TB, {"long_name": "applied blade pitch"}),
        "hinge_names": labels(res.hinge_kinds, "hinge", "hinge kind"),
        "steady": {
            "displacement_z": (last_revolution_mean(res.time, res.position[..., 2], omega), "m",
                               ("blade", "node"))
        },
        "bodies": {"radius": (r_bodies, "m", ("body",)),
                   "displacement_z": (z_bodies, "m", (*_TB, "body"))},
    }
    if res.load_case == "aero":
        station = ("station",)
        out["station"] = coord("station", res.station_radius, "m",
                               "aerodynamic (Gauss) station radius")
        out["stations"] = {"radius": (res.station_radius, "m", station),
                           "span": (res.station_s, "m", station)}
        out["lift"] = (res.lift_per_length, "N/m", (*_TB, "station"))
        out["drag"] = (res.drag_per_length, "N/m", (*_TB, "station"))
        out["steady"]["lift"] = (res.lift_per_length_mean, "N/m", ("blade", "station"))
        out["steady"]["drag"] = (res.drag_per_length_mean, "N/m", ("blade", "station"))
        out["body_lift"] = (res.body_lift, "N", (*_TB, "body"))
        out["thrust"] = (res.thrust, "N", ("time",))
        out["lambda_i"] = (res.lambda_i, "1", ("time",))
        out["inflow_states"] = (res.inflow_states, "1", ("time", "inflow_state"),
                                {"long_name": "induced inflow lambda_0, lambda_c, lambda_s "
                                              "(Pitt-Peters nu0, nu_c, nu_s)"})
        out["hub_coefficients"] = (res.hub_coefficients, "1", ("time", "coefficient"),
                                   {"long_name": "C_T, C_L = -M_x/(rho A (Omega R)^2 R), "
                                                 "C_M = M_y/(...)"})
    return out


def _coords(res: Any, time: np.ndarray, omega: float, n_bodies: int) -> dict[str, Any]:
    """Root coordinates of ``reference.h5`` (the same for both load cases)."""
    return {
        **rotor_coords(time, res.azimuth.shape[1], omega, azimuth=res.azimuth),
        "node": coord("node", res.node_radius, "m", "beam node, undeformed radius"),
        "body": coord("body", [f"elem{i + 1}" for i in range(n_bodies)], None,
                      "user-model body (for the body-centre datasets)"),
        "hinge": coord("hinge", res.hinge_kinds, None, "hinge, hub outwards"),
        **forward_flight_coords(),
    }


def trim_summary(trim: Any) -> dict[str, Any]:
    """The trim controller's result (a :class:`rotorid.aero.trim.TrimState`) as JSON values.

    Controls in degrees, the residual flapping of the last measured revolution in degrees,
    its mean thrust in N.
    """
    c = trim.target
    return {
        "converged": bool(trim.converged),
        "theta0_deg": math.degrees(c.theta0),
        "theta1c_deg": math.degrees(c.theta1c),
        "theta1s_deg": math.degrees(c.theta1s),
        "residual_beta1c_deg": math.degrees(trim.beta1c),
        "residual_beta1s_deg": math.degrees(trim.beta1s),
        "thrust_N": float(trim.thrust),
        "evaluations": int(trim.evaluations),
        "updates": int(trim.updates),
    }


#: The reference's load cases, in the artefact's order.
CASES = ("gravity", "aero")


def _simulate_case(pb: Any, case: str, progress: Any = None) -> Any:
    """One load case of the reference (module level: a worker process runs it)."""
    from rotorid.reference.exudyn_model import simulate_reference

    # the trim acts on the aerodynamic case; gravity alone holds the start controls
    rotor = pb.rotor if case == "aero" else replace(pb.rotor, trim=None)
    return simulate_reference(rotor, pb.aero, pb.reference, pb.simulation, case, progress,
                              bodies_per_blade=pb.user_model.bodies_per_blade,
                              layouts=pb.layouts)


def simulate_cases(pb: Any, quiet: bool, jobs: int | None) -> dict[str, Any]:
    """Both load cases, ``{"gravity": ReferenceResult, "aero": ReferenceResult}``.

    With two or more ``jobs`` (:func:`rotorid.parallel.worth_processes`: and at least
    :data:`rotorid.parallel.MIN_STEPS` steps), the gravity case runs in a worker process while this process runs
    the aerodynamic case (with its progress bar): the cases are independent and Exudyn is
    deterministic, so the results are those of the serial run, bit for bit.
    """
    from rotorid.parallel import process_pool, worth_processes

    n = pb.simulation.n_steps
    if worth_processes(jobs, n, len(CASES)) < 2:
        results = {}
        for case in CASES:
            with progress_bar(f"reference [{case}]", n, quiet) as adv:
                results[case] = _simulate_case(pb, case, adv)
        return results
    with process_pool(1) as pool:
        gravity = pool.submit(_simulate_case, pb, "gravity")
        if not quiet:
            console.print(Text("reference [gravity] runs in a worker process, beside "
                               "[aero]"))
        with progress_bar("reference [aero]", n, quiet) as adv:
            aero = _simulate_case(pb, "aero", adv)
        return {"gravity": gravity.result(), "aero": aero}


def simulate_reference_stage(ctx: StageContext) -> StageOutcome:
    """Run the reference for both load cases, sample every configured sensor, write."""
    out = ctx.path(OUTPUT)

    def compute():
        from rotorid.reference.sensors import body_centre_span, sample_sensors

        pb = ctx.problem
        rotor, nb = pb.rotor, pb.user_model.bodies_per_blade
        s_bodies = body_centre_span(nb, rotor.blade.length)
        datasets: dict[str, Any] = {}
        results = simulate_cases(pb, ctx.quiet, ctx.jobs)
        for case in CASES:
            datasets[case] = _case_datasets(results[case], s_bodies, rotor.omega)
        assert pb.noise is not None
        rng = np.random.default_rng(pb.noise.seed)
        channels = sample_sensors(results["aero"], pb.layouts, nb, pb.noise, rng)
        names = list(channels)
        units = channel_units(pb.layouts, rotor.n_blades, names)
        per_channel = ComponentUnits("channel_units")
        datasets = {**_coords(results["aero"], pb.simulation.time, rotor.omega, nb),
                    **channel_coords(names, units), **datasets}
        datasets["sensors"] = {
            "names": labels(names, "channel", "channel name (as the channel coordinate)"),
            "true": (np.stack([channels[n][0] for n in names], axis=1), per_channel,
                     ("time", "channel"), {"long_name": "noise-free reference signal"}),
            "measured": (np.stack([channels[n][1] for n in names], axis=1), per_channel,
                         ("time", "channel"), {"long_name": "true + Gaussian noise"}),
            "units": labels(units, "channel", "UDUNITS unit of each channel"),
            # known inputs, not truth: a rig or a flight test records its swashplate /
            # pitch commands (the estimate stage reads them, docs/filter.md)
            "controls": (results["aero"].controls, "rad", ("time", "control"),
                         {"long_name": "recorded pitch controls theta0, theta1c, theta1s",
                          "comment": "the commands applied to the blades (known inputs of "
                                     "the estimator)"}),
        }
        attrs = {
            "noise_seed": pb.noise.seed,
            "engine": pb.reference.engine,
            "engine_wall_seconds": {c: r.wall_time for c, r in results.items()},
        }
        if results["aero"].trim is not None:
            attrs["trim"] = trim_summary(results["aero"].trim)
        return datasets, attrs

    return run_cached(
        ctx, stage="simulate-reference", schema_version=SCHEMA_VERSION, output=out,
        inputs={}, compute=compute, summary_drop=SUMMARY_DROP,
    )
