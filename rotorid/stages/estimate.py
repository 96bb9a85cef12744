"""Stage ``estimate``: the augmented Kalman filter on one sensor layout (seed 5.2).

The stage reads only the *measurement* datasets of ``reference.h5`` (``sensors/names``
and ``sensors/measured``), exactly what a test rig would deliver; the reference's true
kinematics and loads are never read here. With ``measurements`` it reads a measurement
CSV instead (:mod:`rotorid.measurements`: your own signals) and needs no reference.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from rotorid import artefacts
from rotorid.progress import markup, progress_bar
from rotorid.stages.base import StageContext, StageOutcome, check_sections, run_cached
from rotorid.stages.reference import OUTPUT as REFERENCE_OUTPUT
from rotorid.stages.reference import SCHEMA_VERSION as REFERENCE_SCHEMA

SCHEMA_VERSION = 2  # 2: sealed (SHA-256 user block), Fletcher-32, config_sections


def state_unit(name: str) -> str:
    """SI unit of an augmented-state component from its name (see ``state_names``)."""
    if name.startswith("p."):
        return "N"
    if name.endswith("_angle"):
        return "rad"
    if name.endswith("_rate"):
        return "rad/s"
    comp = name.rsplit(".", 1)[-1]
    return {"x": "m", "y": "m", "z": "m", "vx": "m/s", "vy": "m/s", "vz": "m/s",
            "wx": "rad/s", "wy": "rad/s", "wz": "rad/s", "mu": "1/s"}.get(comp, "-")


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


def estimate_stage(ctx: StageContext, layout: str, measurements: Path | None = None
                   ) -> StageOutcome:
    """Run the augmented Kalman filter for ``layout`` and write ``estimate_<layout>.h5``.

    ``measurements``: a measurement CSV (:func:`rotorid.measurements.read_measurement_csv`)
    to filter instead of the reference's channels; it is validated before anything runs
    (:class:`rotorid.measurements.MeasurementError` names every bad column and row).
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
    own: np.ndarray | None = None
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
        from rotorid.measurements import read_measurement_csv

        src = Path(measurements)
        role = "measurements"
        own = read_measurement_csv(src, names, pb.simulation.time)  # fails before writing

    def compute():
        from rotorid.estimation.rotor_filter import run_rotor_filter

        ys = read_measurements(src, names) if own is None else own
        n_steps = pb.simulation.n_steps
        if ys.shape[0] != n_steps + 1:
            raise artefacts.ArtefactError(
                f"{src}: {ys.shape[0]} samples but the config's time grid has {n_steps + 1}; "
                "rerun `rotorid simulate-reference --force`"
            )
        # Compile every kernel of the filter (or load it from numba's on-disk cache) on a
        # two-step run first, so that the timed loop measures filtering alone and the
        # real-time factor means the same on a first run and on a later one.
        t0 = time.perf_counter()
        run_rotor_filter(pb, lay, ys[: min(3, ys.shape[0])])
        compile_seconds = time.perf_counter() - t0
        t0 = time.perf_counter()
        with progress_bar(f"filter [{layout}]", n_steps, ctx.quiet) as adv:
            est = run_rotor_filter(pb, lay, ys, progress=adv)
        wall = time.perf_counter() - t0
        for w in est.warnings:
            ctx.say(markup("[yellow]warning[/] [{}]: {}", layout, w))
        sim_seconds = n_steps * pb.simulation.dt
        datasets: dict[str, Any] = {
            "time": (pb.simulation.time, "s"),
            "x": (est.x, "per component: state_units"),
            "p": (est.p, "N"),
            "input_bodies": (np.array(pb.filter.unknown_inputs, dtype=str), "-"),
            "state_names": (np.array(est.state_names, dtype=str), "-"),
            "state_units": (np.array([state_unit(n) for n in est.state_names], dtype=str), "-"),
            "P_diag": (est.P_diag, "per component: state_units squared"),
            "P_input": (est.P_input, "N^2"),
            "channels": {
                "names": (np.array(names, dtype=str), "-"),
                "units": (np.array(["m" if "/position/" in n else "m/s" for n in names],
                                   dtype=str), "-"),
                "measured": (ys, "m or m/s"),
                "predicted": (est.y_pred, "m or m/s"),
                "estimated": (est.y_post, "m or m/s"),
            },
            "innovations": (est.innovations, "m or m/s"),
            "nis": (est.nis, "-"),
            "bodies": {
                "radius": (est.body_radius, "m"),
                "position_fixed": (est.position_fixed, "m"),
                "velocity_fixed": (est.velocity_fixed, "m/s"),
                "position_rotating": (est.position_rotating, "m"),
                "velocity_rotating": (est.velocity_rotating, "m/s"),
                "velocity_cov_rotating": (est.velocity_cov_rotating, "m^2/s^2"),
            },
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
            "n_measurements": len(names),
            "measurements_source": str(src),
            "warnings": list(est.warnings),
        }
        return datasets, attrs

    return run_cached(
        ctx, stage="estimate", schema_version=SCHEMA_VERSION,
        output=estimate_output(ctx, layout), inputs={role: src}, compute=compute,
        layout=layout,
    )
