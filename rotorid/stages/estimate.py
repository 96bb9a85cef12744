"""Stage ``estimate``: the augmented Kalman filter on one sensor layout (seed 5.2).

The stage reads only the *measurement* datasets of ``reference.h5`` (``sensors/names``
and ``sensors/measured``, and in forward flight the recorded pitch controls
``sensors/controls``), exactly what a test rig would deliver; the reference's true
kinematics and loads are never read here. With ``measurements`` it reads a measurement
record instead (CSV or HDF5, :mod:`rotorid.measurements`: your own signals on their own
time base, with the hub azimuth/speed they carry) and needs no reference.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from rotorid import artefacts
from rotorid.progress import markup, progress_bar
from rotorid.spec import rotor_out_of_hover
from rotorid.stages.base import (
    StageContext,
    StageOutcome,
    check_sections,
    run_cached,
)
from rotorid.stages.coords import (
    ComponentUnits,
    channel_coords,
    channel_units,
    component_unit,
    coord,
    forward_flight_coords,
    labels,
    rotor_coords,
    squared,
    units_along,
)
from rotorid.stages.reference import OUTPUT as REFERENCE_OUTPUT
from rotorid.stages.reference import SCHEMA_VERSION as REFERENCE_SCHEMA

#: 2: sealed (SHA-256 user block), Fletcher-32, config_sections; 3: netCDF-4 layout
#: (dimension scales, coordinates, per-component units, azimuth, config_yaml).
#: 4: observability/ group, per-channel units of the station sensors (issue 12).
#: 5: hinge_angles_std (issue 15: the hinge band survives a summary store).
#: 6: smoothed/ group (RTS smoother, ``filter.smoother``), ``extra.smoothed``.
#: 7: forward flight (issue 14): ``controls`` (time, control), the known pitch controls the
#: filter's model followed (absent in hover); an ``input_model/`` group (coefficients)
#: only with ``filter.input_model: harmonic`` (a random-walk estimate has none).
SCHEMA_VERSION = 7


#: Datasets a summary store leaves out (``output.store: summary``, docs/artefacts.md).
SUMMARY_DROP = ("x", "P_diag", "channels/predicted", "bodies/position_rotating",
                "smoothed/x", "smoothed/P_diag", "smoothed/bodies/position_rotating")

_NOT_AT_T0 = ("NaN at t = 0: the filter starts from its initial state and makes its first "
              "update at t = dt (the t = 0 sample is not used)")


def _estimate_datasets(pb: Any, est: Any, names: list[str], ys: np.ndarray) -> dict[str, Any]:
    """The dataset tree of ``estimate_<layout>.h5`` (docs/artefacts.md)."""
    n_bl, n_x = est.x.shape[1], est.x.shape[2]
    aug_names = list(est.state_names)
    aug_units = [component_unit(n) for n in aug_names]
    hinges = [n.removesuffix("_angle") for n in aug_names[:n_x] if n.endswith("_angle")]
    i_angle = [aug_names.index(f"{h}_angle") for h in hinges]
    i_rate = [aug_names.index(f"{h}_rate") for h in hinges]
    inputs = list(pb.filter.unknown_inputs)
    n_b = est.body_radius.size
    bodies = [f"elem{i + 1}" for i in range(n_b)]
    vcomp = [f"{b}/i2" for b in bodies] + [f"{b}/i3" for b in bodies]
    tb, per_channel = ("time", "blade"), ComponentUnits("channel_units")
    body3 = (*tb, "body", "xyz")
    base = est.timebase  # the record's own time base and hub azimuth, or the config's
    psi = base.psi[:, None] + 2.0 * np.pi * np.arange(n_bl)[None, :] / n_bl
    units = channel_units(pb.layouts, n_bl, names)
    r_scale = pb.filter.r_scale
    noise_std = np.sqrt(est.r_diag / r_scale) if r_scale > 0 else np.full(len(names), np.nan)
    out = {
        **rotor_coords(base.time, n_bl, pb.rotor.omega, azimuth=psi),
        "hub": {
            "azimuth": (base.psi, "rad", ("time",), {"long_name": "hub azimuth (blade 0)"}),
            "rotor_speed": (base.omega, "rad/s", ("time",)),
        },
        "body": coord("body", bodies, None, "user-model body"),
        "hinge": coord("hinge", hinges, None, "free hinge, hub outwards"),
        "input": coord("input", inputs, None, "body of each unknown input"),
        "input2": coord("input2", inputs, None, "body of each unknown input (second axis)"),
        "state": coord("state", aug_names[:n_x], None, "filter state component [q, v, mu]"),
        "x_units": units_along("state", aug_units[:n_x]),
        "augmented_state": coord("augmented_state", aug_names, None,
                                 "augmented state component [q, v, mu, p]"),
        "P_diag_units": units_along("augmented_state", [squared(u) for u in aug_units]),
        "velocity_component": coord("velocity_component", vcomp, None,
                                    "body-centre velocity along i2 or i3"),
        "velocity_component2": coord("velocity_component2", vcomp, None,
                                     "body-centre velocity along i2 or i3 (second axis)"),
        **channel_coords(names, units),
        "channel_units_squared": units_along("channel", [squared(u) for u in units]),
        "x": (est.x, ComponentUnits("x_units"), (*tb, "state"),
              {"long_name": "corrected (a-posteriori) state"}),
        "p": (est.p, "N", (*tb, "input"), {"long_name": "estimated unknown input"}),
        "hinge_angles": (est.x[..., i_angle], "rad", (*tb, "hinge")),
        "hinge_rates": (est.x[..., i_rate], "rad/s", (*tb, "hinge")),
        "hinge_angles_std": (np.sqrt(np.maximum(est.P_diag[..., i_angle], 0.0)), "rad",
                             (*tb, "hinge"),
                             {"long_name": "filter standard deviation of the hinge angles"}),
        "input_bodies": labels(inputs, "input", "body of each unknown input"),
        "state_names": labels(aug_names, "augmented_state", "augmented state component"),
        "state_units": units_along("augmented_state", aug_units),
        "P_diag": (est.P_diag, ComponentUnits("P_diag_units"), (*tb, "augmented_state"),
                   {"long_name": "diagonal of the augmented covariance"}),
        "P_input": (est.P_input, "N^2", (*tb, "input", "input2"),
                    {"long_name": "input block of the covariance"}),
        "channels": {
            "names": labels(names, "channel", "channel name (as the channel coordinate)"),
            "units": labels([str(u) for u in channel_units(pb.layouts, n_bl, names)],
                            "channel", "UDUNITS unit of each channel"),
            "measured": (ys, per_channel, ("time", "channel"),
                         {"long_name": "measurements the filter used"}),
            "present": (est.present.astype(np.int8), "1", ("channel",),
                        {"long_name": "1 if the channel is in the record, 0 if absent"}),
            "noise_std": (noise_std, per_channel, ("channel",),
                          {"long_name": "measurement noise standard deviation"}),
            "r_diag": (est.r_diag, ComponentUnits("channel_units_squared"), ("channel",),
                       {"long_name": "diagonal of the measurement noise covariance R"}),
            "predicted": (est.y_pred, per_channel, ("time", "channel"),
                          {"long_name": "predicted (a-priori) measurement",
                           "comment": _NOT_AT_T0}),
            "estimated": (est.y_post, per_channel, ("time", "channel"),
                          {"long_name": "a-posteriori estimate of the measured quantity",
                           "comment": _NOT_AT_T0}),
        },
        "innovations": (est.innovations, per_channel, ("time", "channel"),
                        {"long_name": "measured minus predicted", "comment": _NOT_AT_T0}),
        "nis": (est.nis, "1", ("time",),
                {"long_name": "normalised innovation squared", "comment": _NOT_AT_T0}),
        "bodies": {
            "radius": (est.body_radius, "m", ("body",), {"long_name": "body-centre radius"}),
            "position_fixed": (est.position_fixed, "m", body3),
            "velocity_fixed": (est.velocity_fixed, "m/s", body3),
            "position_rotating": (est.position_rotating, "m", body3),
            "velocity_rotating": (est.velocity_rotating, "m/s", body3),
            "velocity_cov_rotating": (
                est.velocity_cov_rotating, "m^2/s^2",
                (*tb, "velocity_component", "velocity_component2"),
                {"long_name": "covariance of [v_i2 (bodies), v_i3 (bodies)]"}),
        },
    }
    if est.smoothed is not None:
        out["smoothed"] = _smoothed_datasets(est.smoothed, i_angle, i_rate, n_x)
    if est.input_coefficients is not None:
        out["input_model"] = _input_model_datasets(pb, est)
    if est.controls is not None:
        out.update(forward_flight_coords())
        out["controls"] = (est.controls, "rad", ("time", "control"),
                           {"long_name": "known pitch controls theta0, theta1c, theta1s the "
                                         "filter's model followed"})
    return out


def _input_model_datasets(pb: Any, est: Any) -> dict[str, Any]:
    """The ``input_model/`` group of ``filter.input_model: harmonic``: the coefficients
    the filter estimated (``p`` and ``P_input`` above are ``T(psi_b) c`` and
    ``T P_c T^T``, :mod:`rotorid.estimation.input_model`)."""
    names = pb.filter.inputs().coefficient_names(list(pb.filter.unknown_inputs))
    std = np.sqrt(np.maximum(np.diagonal(est.input_coefficients_cov, axis1=-2, axis2=-1),
                             0.0))
    dims = ("time", "blade", "input_coefficient")
    return {
        "input_coefficient": coord(
            "input_coefficient", names, None,
            "p.<body>.0: mean, .<h>c/.<h>s: cos/sin h psi_b coefficient of the input"),
        "coefficients": (est.input_coefficients, "N", dims,
                         {"long_name": "harmonic coefficients c of the unknown inputs "
                                       "(p = T(psi_b) c)",
                          "harmonics": int(est.input_harmonics)}),
        "coefficients_std": (std, "N", dims,
                             {"long_name": "filter standard deviation of the coefficients"}),
    }


_SMOOTHED = {"comment": "fixed-interval Rauch-Tung-Striebel smoother: conditioned on the "
                        "whole record (docs/filter.md, 'Smoother')"}


def _smoothed_datasets(sm: Any, i_angle: list[int], i_rate: list[int], n_x: int
                       ) -> dict[str, Any]:
    """The ``smoothed/`` group: the smoothed counterparts of the filtered datasets, with
    the standard deviations of the inputs and hinge angles."""
    tb = ("time", "blade")
    body3 = (*tb, "body", "xyz")

    def lab(name: str) -> dict[str, str]:
        return {"long_name": f"smoothed {name}", **_SMOOTHED}

    p_std = np.sqrt(np.maximum(np.einsum("tbii->tbi", sm.P_input), 0.0))
    h_std = np.sqrt(np.maximum(sm.P_diag[..., i_angle], 0.0))
    return {
        "x": (sm.x, ComponentUnits("x_units"), (*tb, "state"), lab("state")),
        "p": (sm.p, "N", (*tb, "input"), lab("unknown input")),
        "p_std": (p_std, "N", (*tb, "input"), lab("input standard deviation")),
        "hinge_angles": (sm.x[..., i_angle], "rad", (*tb, "hinge"), lab("hinge angle")),
        "hinge_angles_std": (h_std, "rad", (*tb, "hinge"),
                             lab("hinge angle standard deviation")),
        "hinge_rates": (sm.x[..., i_rate], "rad/s", (*tb, "hinge"), lab("hinge rate")),
        "P_diag": (sm.P_diag, ComponentUnits("P_diag_units"), (*tb, "augmented_state"),
                   lab("diagonal of the augmented covariance")),
        "P_input": (sm.P_input, "N^2", (*tb, "input", "input2"),
                    lab("input block of the covariance")),
        "bodies": {
            "position_fixed": (sm.position_fixed, "m", body3, lab("body-centre position")),
            "velocity_fixed": (sm.velocity_fixed, "m/s", body3, lab("body-centre velocity")),
            "position_rotating": (sm.position_rotating, "m", body3,
                                  lab("body-centre position, hub-rotating axes")),
            "velocity_rotating": (sm.velocity_rotating, "m/s", body3,
                                  lab("body-centre velocity, hub-rotating axes")),
            "velocity_cov_rotating": (
                sm.velocity_cov_rotating, "m^2/s^2",
                (*tb, "velocity_component", "velocity_component2"),
                lab("covariance of [v_i2 (bodies), v_i3 (bodies)]")),
        },
    }


def estimate_output(ctx: StageContext, layout: str) -> Path:
    """Path of ``estimate_<layout>.h5``."""
    return ctx.path(f"estimate_{layout}.h5")


def read_measurements(path: Path, names: list[str]) -> np.ndarray:
    """The measured channels ``names`` from ``reference.h5``, shape (n_t, len(names)).

    Raises
    ------
    ArtefactError
        If the file is missing/foreign or lacks a channel.
    """
    d = artefacts.read_datasets(
        path, "simulate-reference", REFERENCE_SCHEMA, ["sensors/names", "sensors/measured"]
    )
    have = {str(n): i for i, n in enumerate(d["sensors/names"])}
    missing = [n for n in names if n not in have]
    if missing:
        raise artefacts.ArtefactError(
            f"{path}: no measured channel {missing[0]!r} (and {len(missing) - 1} more); "
            "rerun `rotorid simulate-reference --force` with this config's layouts"
        )
    return d["sensors/measured"][:, [have[n] for n in names]]


def read_controls(path: Path) -> np.ndarray:
    """The recorded pitch controls ``sensors/controls`` of ``reference.h5``, (n_t, 3) rad.

    Known inputs on the measurement side (a rig's swashplate commands), not the
    reference's truth.

    Raises
    ------
    ArtefactError
        If the file is missing/foreign or lacks them.
    """
    d = artefacts.read_datasets(path, "simulate-reference", REFERENCE_SCHEMA,
                                ["sensors/controls"])
    return np.asarray(d["sensors/controls"], dtype=float)


def estimate_stage(ctx: StageContext, layout: str, measurements: Path | None = None
                   ) -> StageOutcome:
    """Run the augmented Kalman filter for ``layout`` and write ``estimate_<layout>.h5``.

    ``measurements``: a measurement record (:func:`rotorid.measurements.read_record`)
    to filter instead of the reference's channels, at its own sample times and with the
    hub rotation it carries (:func:`rotorid.measurements.hub_motion`); it is validated
    before anything runs (:class:`rotorid.measurements.MeasurementError` names every bad
    column and row).
    """
    lay = ctx.problem.layout(layout)
    if ctx.problem.user_model.bdf_order != 1:
        from rotorid.config import ConfigError

        raise ConfigError(
            ctx.config_path,
            [("user_model.bdf_order", str(ctx.problem.user_model.bdf_order),
              "the estimator linearises the BDF1 step (seed eq. 8, 11); BDF2 would need the "
              "previous state in the filter state: use bdf_order 1 to estimate")],
        )
    pb = ctx.problem
    names = [s.channel_name(b) for b in range(pb.rotor.n_blades) for s in lay.sensors]
    rec = hub = None
    if measurements is None:
        src = ctx.path(REFERENCE_OUTPUT)
        prov = artefacts.read_provenance(src, "simulate-reference", REFERENCE_SCHEMA)
        check_sections(
            ctx, "estimate", src, prov, layout=layout,
            remedy="rerun `rotorid simulate-reference` (or `rotorid run`) with this config, "
                   f"or estimate with the config {src.name} was made with",
        )
        role = "reference"
    else:
        from rotorid.measurements import hub_motion, read_record

        src = Path(measurements)
        role = "measurements"
        rec = read_record(src, names)  # fails before writing
        hub = hub_motion(src, rec, rec.time, pb.rotor.omega)

    forward = rotor_out_of_hover(pb.rotor)

    def compute():
        from rotorid.estimation.rotor_filter import TimeBase, run_rotor_filter

        controls = None
        if rec is None:
            ys = read_measurements(src, names)
            if forward:  # the known pitch controls (hover: the config's collective, held)
                controls = read_controls(src)
            n_steps = pb.simulation.n_steps
            if ys.shape[0] != n_steps + 1:
                raise artefacts.ArtefactError(
                    f"{src}: {ys.shape[0]} samples but the config's time grid has "
                    f"{n_steps + 1}; rerun `rotorid simulate-reference --force`"
                )
            tb = None
            extra_warnings: list[str] = []
        else:
            assert hub is not None
            ys = rec.values
            n_steps = ys.shape[0] - 1
            tb = TimeBase(rec.time, hub.psi, hub.omega)
            extra_warnings = [*rec.warnings, *hub.warnings]
            controls = rec.controls
            if forward and controls is None:
                extra_warnings.append(
                    "the record has no pitch controls (columns theta0, theta1c, theta1s, "
                    "rad): the filter's blade pitch holds the config's collective and cyclic"
                    + (", which a trimmed flight does not" if pb.rotor.trim is not None
                       else ""))
        present = None if rec is None else rec.present
        noise_std_rec = None if rec is None else rec.std
        # Compile every kernel of the filter (or load it from numba's on-disk cache) on a
        # two-step run first, so that the timed loop measures filtering alone and the
        # real-time factor means the same on a first run and on a later one.
        t0 = time.perf_counter()
        n_w = min(3, ys.shape[0])
        tb_w = None if tb is None else TimeBase(tb.time[:n_w], tb.psi[:n_w], tb.omega[:n_w])
        run_rotor_filter(pb, lay, ys[:n_w], timebase=tb_w, present=present,
                         noise_std=noise_std_rec,
                         controls=None if controls is None else controls[:n_w])
        compile_seconds = time.perf_counter() - t0
        t0 = time.perf_counter()
        with progress_bar(f"filter [{layout}]", n_steps, ctx.quiet) as adv:
            est = run_rotor_filter(
                pb, lay, ys, progress=adv, timebase=tb,
                present=present, noise_std=noise_std_rec, controls=controls,
            )
        # the forward pass alone (the smoother's backward pass is timed apart)
        wall = time.perf_counter() - t0 - (0.0 if est.smoothed is None
                                           else est.smoothed.wall_seconds)
        if est.smoothed is not None:
            ctx.say(markup("smoothed [{}]: RTS backward pass in {:.1f} s ({:.1f}x the filter)",
                           layout, est.smoothed.wall_seconds,
                           est.smoothed.wall_seconds / max(wall, 1e-9)))
        warnings = [*extra_warnings, *est.warnings]
        for w in warnings:
            ctx.say(markup("[yellow]warning[/] [{}]: {}", layout, w))
        assert est.timebase is not None and est.r_diag is not None and est.present is not None
        t_used = est.timebase.time
        sim_seconds = float(t_used[-1] - t_used[0])
        datasets = _estimate_datasets(pb, est, names, ys)
        obs = est.observability
        if obs is not None:
            # the full per-state list behind the printed warnings (docs/filter.md)
            datasets["observability"] = {
                "observability_state": coord("observability_state", list(obs.state_names),
                                             None, "independent augmented state direction"),
                "observability_target": coord("observability_target", list(obs.target_names),
                                              None, "quantity the user asked for"),
                "state_names": labels(list(obs.state_names), "observability_state",
                                      "independent augmented state direction"),
                "weak_energy": (obs.weak_energy, "1", ("observability_state",),
                                {"long_name": "fraction of the state's energy in weakly "
                                              "observable directions"}),
                "target_names": labels(list(obs.target_names), "observability_target",
                                       "quantity the user asked for"),
                "target_weak_energy": (obs.target_weak_energy, "1", ("observability_target",),
                                       {"long_name": "fraction in weakly observable "
                                                     "directions"}),
            }
        attrs = {
            "layout": layout,
            "wall_seconds_filter": wall,
            "wall_seconds_compile": compile_seconds,
            "steps_per_second": n_steps / wall,
            "realtime_factor": sim_seconds / wall,
            "nis_mean": float(np.nanmean(est.nis[1:])),
            "newton_iterations_per_step": est.newton_iterations_per_step,
            "jacobians_per_step": est.jacobians_per_step,
            "filter_gain": est.gain,
            "input_model": est.input_model,
            "input_harmonics": est.input_harmonics,
            "steady_gain_fraction": est.steady_fraction,
            "n_measurements": int(np.count_nonzero(est.present)),
            "measurements_source": src.name,  # the file's SHA-256 is in input_sha256
            "time_base": "config grid" if rec is None else "record",
            "n_samples": int(t_used.size),
            "t_start": float(t_used[0]),
            "t_end": float(t_used[-1]),
            "median_step": float(np.median(np.diff(t_used))) if t_used.size > 1 else 0.0,
            "azimuth_source": "config" if hub is None else hub.source,
            "record_format": "reference.h5" if rec is None else rec.format,
            "noise_std_from_record": [] if rec is None else
                [n for n, v in zip(names, rec.std, strict=True) if np.isfinite(v)],
            "absent_channels": [n for n, p in zip(names, est.present, strict=True) if not p],
            "warnings": warnings,
            "smoothed": est.smoothed is not None,
            "controls_source": ("none (config)" if est.controls is None else
                                "reference.h5 sensors/controls" if rec is None else "record"),
        }
        if est.smoothed is not None:
            attrs.update({
                "wall_seconds_smoother": est.smoothed.wall_seconds,
                # the backward pass (segment replays included) per forward pass
                "smoother_time_ratio": est.smoothed.wall_seconds / wall,
                "smoother_segment": est.smoothed.segment,
            })
        return datasets, attrs

    return run_cached(
        ctx, stage="estimate", schema_version=SCHEMA_VERSION,
        output=estimate_output(ctx, layout), inputs={role: src}, compute=compute,
        layout=layout, summary_drop=SUMMARY_DROP,
    )
