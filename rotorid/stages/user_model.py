"""Stage ``simulate-user-model``: the finite-segment user model, gravity and aero cases."""

from __future__ import annotations

from typing import Any

import numpy as np

from rotorid.progress import progress_bar
from rotorid.signals import blade_azimuth
from rotorid.spec import user_aero
from rotorid.stages.base import StageContext, StageOutcome, run_cached
from rotorid.stages.coords import (
    ComponentUnits,
    component_unit,
    coord,
    coordinate_names,
    forward_flight_coords,
    labels,
    rotor_coords,
    units_along,
)
from rotorid.stages.reference import trim_summary

#: 2: sealed (SHA-256 user block), Fletcher-32, config_sections; 3: netCDF-4 layout
#: (dimension scales, coordinates, per-component units, azimuth, config_yaml).
#: 4: forward flight (issue 13): applied controls per case; inflow states and hub load
#: coefficients of the aero case; trim result in the root attributes.
SCHEMA_VERSION = 4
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
    psi = blade_azimuth(time, omega, vec.shape[1])
    c, s = np.cos(psi)[..., None], np.sin(psi)[..., None]
    out = vec.copy()
    out[..., 0] = c * vec[..., 0] + s * vec[..., 1]
    out[..., 1] = -s * vec[..., 0] + c * vec[..., 1]
    return out


#: Datasets a summary store leaves out (``output.store: summary``, docs/artefacts.md).
SUMMARY_DROP = ("*/q", "*/v", "*/lam", "*/mu", "*/applied_force", "*/bodies/position_rotating",
                "*/bodies/velocity_rotating")

_T, _TB = ("time",), ("time", "blade")


def _case_datasets(res: Any, case: str, omega: float) -> dict[str, Any]:
    body3 = ("time", "blade", "body", "xyz")
    out: dict[str, Any] = {
        "q": (res.q, ComponentUnits("q_units"), (*_TB, "q_component")),
        "v": (res.v, ComponentUnits("v_units"), (*_TB, "v_component")),
        "lam": (res.lam, ComponentUnits("velocity_constraint_units"),
                (*_TB, "velocity_constraint"),
                {"comment": "velocity-level multipliers: none exist in this formulation"}),
        "mu": (res.mu, "1/s", (*_TB, "body"),
               {"long_name": "GGL multiplier of each body's Euler-parameter norm"}),
        "bodies": {
            "radius": (res.body_radius, "m", ("body",), {"long_name": "body-centre radius"}),
            "position_fixed": (res.position_fixed, "m", body3),
            "velocity_fixed": (res.velocity_fixed, "m/s", body3),
            "position_rotating": (to_rotating_axes(res.position_fixed, res.time, omega), "m",
                                  body3),
            "velocity_rotating": (to_rotating_axes(res.velocity_fixed, res.time, omega), "m/s",
                                  body3),
        },
        "hinge_angles": (res.hinge_angles, "rad", (*_TB, "hinge")),
        "hinge_rates": (res.hinge_rates, "rad/s", (*_TB, "hinge")),
        "hinge_names": labels(res.hinge_kinds, "hinge", "hinge kind"),
        "hub_torque": (res.hub_torque, "N m", _T),
        "applied_force": (res.applied_force, "N", body3),
        "energy": {
            "kinetic": (res.kinetic_energy, "J", _T),
            "potential": (res.potential_energy, "J", _T),
            "elastic": (res.elastic_energy, "J", _T),
            "dissipation": (res.dissipation, "W", _T),
        },
        "newton_iterations": (res.newton_iterations, "1", _T),
        "controls": (res.controls, "rad", ("time", "control"),
                     {"long_name": "applied theta0, theta1c, theta1s (cyclic ramped with the "
                                   "loads)"}),
        "steady": {"displacement_z": (res.steady_vertical_displacement, "m", ("blade", "body"))},
    }
    if case == "aero":
        out["thrust"] = (res.thrust, "N", _T)
        out["lambda_i"] = (res.lambda_i, "1", _T)
        states = np.column_stack([res.lambda_i, res.inflow_harmonics])
        out["inflow_states"] = (states, "1", ("time", "inflow_state"),
                                {"long_name": "induced inflow lambda_0, lambda_c, lambda_s "
                                              "(Pitt-Peters nu0, nu_c, nu_s)"})
        out["hub_coefficients"] = (res.hub_coefficients, "1", ("time", "coefficient"),
                                   {"long_name": "C_T, C_L = -M_x/(rho A (Omega R)^2 R), "
                                                 "C_M = M_y/(...)"})
    return out


def _coords(res: Any, time: np.ndarray, omega: float) -> dict[str, Any]:
    """Root coordinates of ``user_model.h5`` (the same for both load cases)."""
    n_b = res.body_radius.size
    q_names, v_names = coordinate_names(res.hinge_kinds, n_b)
    if len(q_names) != res.q.shape[-1] or len(v_names) != res.v.shape[-1]:
        raise RuntimeError(f"user model: q/v have {res.q.shape[-1]}/{res.v.shape[-1]} "
                           f"components, names {len(q_names)}/{len(v_names)}")
    return {
        **rotor_coords(time, res.q.shape[1], omega),
        "body": coord("body", [f"elem{i + 1}" for i in range(n_b)], None, "user-model body"),
        "hinge": coord("hinge", res.hinge_kinds, None, "free hinge, hub outwards"),
        "q_component": coord("q_component", q_names, None, "coordinate of q"),
        "q_units": units_along("q_component", [component_unit(n) for n in q_names]),
        "v_component": coord("v_component", v_names, None, "component of v"),
        "v_units": units_along("v_component", [component_unit(n) for n in v_names]),
        "velocity_constraint": coord("velocity_constraint", np.array([], dtype=str), None,
                                     "velocity-level constraint (none)"),
        "velocity_constraint_units": units_along("velocity_constraint", []),
        **forward_flight_coords(),
    }


#: Whether the user model takes forward flight (free stream, cyclic pitch, inflow models,
#: trim): it does (issue 13, user-model part), so ``rotorid simulate`` runs both engines.
FORWARD_FLIGHT = True


def simulate_user_model_stage(ctx: StageContext) -> StageOutcome:
    """Simulate the user model under gravity and with embedded aerodynamics, write."""

    def compute():
        from rotorid.multibody.simulate import simulate_user_model

        pb = ctx.problem
        datasets: dict[str, Any] = {}
        attrs: dict[str, Any] = {}
        for case in ("gravity", "aero"):
            with progress_bar(f"user model [{case}]", pb.simulation.n_steps, ctx.quiet) as adv:
                res = simulate_user_model(
                    pb.rotor, pb.user_model, pb.simulation, case,
                    user_aero(pb.aero, pb.user_model.parameter_scale), adv,
                    corotating=pb.user_model.corotating_bdf,
                )
            datasets[case] = _case_datasets(res, case, pb.rotor.omega)
            if case == "aero" and res.trim is not None:
                attrs["trim"] = trim_summary(res.trim)
        datasets = {**_coords(res, pb.simulation.time, pb.rotor.omega), **datasets}
        return datasets, attrs

    return run_cached(
        ctx, stage="simulate-user-model", schema_version=SCHEMA_VERSION,
        output=ctx.path(OUTPUT), inputs={}, compute=compute, summary_drop=SUMMARY_DROP,
    )
