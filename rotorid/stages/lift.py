"""Stage ``reconstruct-lift``: distributed lift from the estimated kinematics (seed 5.3).

The loads follow the config's C1 aerodynamic ramp (``simulation.aero_ramp``, the user's
own load schedule, recorded as ``extra.aero_ramp``): see :mod:`rotorid.lift`. A record
whose loads are not ramped needs ``simulation.aero_ramp: 0``.

In forward flight (issue 14) the reconstruction takes the known pitch controls of the
estimate (``controls``, the measurement side's record) and the estimated body positions and
azimuth (:class:`rotorid.lift.FlightInputs`), and also writes the reconstructed inflow, the
hub load coefficients and the blade pitch (``forward/``).
"""

from __future__ import annotations

import h5py
import numpy as np

from rotorid import artefacts
from rotorid.band import reconstruct_with_band
from rotorid.lift import FlightInputs, last_revolution_mean
from rotorid.progress import markup, progress_bar
from rotorid.spec import c1_ramp, forward_flight_features, user_aero
from rotorid.stages.base import (
    StageContext,
    StageOutcome,
    check_sections,
    run_cached,
)
from rotorid.stages.coords import coord, forward_flight_coords, labels, rotor_coords
from rotorid.stages.estimate import SCHEMA_VERSION as ESTIMATE_SCHEMA
from rotorid.stages.estimate import estimate_output

#: 2: sealed (SHA-256 user block), Fletcher-32, config_sections; 3: loads follow the
#: config's aero ramp; 4: netCDF-4 layout (dimension scales, coordinates, azimuth, ...);
#: 5: bands with model error (issue 15): lift_std is the total band, band/ group with its
#: terms, direct/p_std, hinge band.
#: 6: from the smoothed estimate when the estimate has one (``extra.estimate``), with the
#: filtered estimate's lift in ``filtered/``.
#: 7: forward flight (issue 14): ``forward/`` (inflow, hub coefficients, blade pitch).
#: 8: same layout; the bands' model error uncorrelated between bodies and the NIS factor
#: allowed below 1 (rotorid/band.py): every band changes, so old artefacts are stale.
#: 9: same layout; in forward flight the bodies' in-plane velocity from the estimated
#: positions' kinematics (rotorid.lift.kinematic_velocity, ``extra.inplane_velocity``).
#: 10: same layout; forward flight: the band holds the azimuthally varying model error
#: (rotorid/band.py, issue 15): forward-flight bands change, so old artefacts are stale.
SCHEMA_VERSION = 10

#: Datasets a summary store leaves out (``output.store: summary``, docs/artefacts.md).
SUMMARY_DROP = ("fit/*", "filtered/fit/*")


def lift_output(ctx: StageContext, layout: str):
    """Path of ``lift_<layout>.h5``."""
    return ctx.path(f"lift_{layout}.h5")


def reconstruct_lift_stage(ctx: StageContext, layout: str) -> StageOutcome:
    """Read ``estimate_<layout>.h5``, reconstruct dL(r, t) with its band, write."""
    ctx.problem.layout(layout)  # unknown layout: KeyError naming the known ones
    src = estimate_output(ctx, layout)
    prov = artefacts.read_provenance(src, "estimate", ESTIMATE_SCHEMA, layout=layout)
    check_sections(
        ctx, "reconstruct-lift", src, prov, layout=layout,
        remedy=f"rerun `rotorid estimate --layout {layout}` (or `rotorid run`) with this "
               f"config, or reconstruct with the config {src.name} was made with",
    )

    smoothed = bool(prov.extra.get("smoothed", False))
    forward = bool(forward_flight_features(ctx.problem.rotor, ctx.problem.aero))
    with h5py.File(src, "r") as fh:  # the file was verified by read_provenance above
        has_controls = forward and "controls" in fh

    def compute():
        pb = ctx.problem
        sm = ["smoothed/p", "smoothed/P_input", "smoothed/hinge_angles",
              "smoothed/hinge_angles_std", "smoothed/bodies/position_fixed",
              "smoothed/bodies/velocity_rotating",
              "smoothed/bodies/velocity_cov_rotating"] if smoothed else []
        d = artefacts.read_datasets(
            src, "estimate", ESTIMATE_SCHEMA,
            ["time", "p", "P_input", "nis", "input_bodies", "bodies/radius",
             "bodies/velocity_rotating", "bodies/velocity_cov_rotating",
             "bodies/position_fixed", "hub/azimuth", "hinge", "hinge_angles",
             "hinge_angles_std", *sm, *(["controls"] if has_controls else [])],
            layout=layout,
        )
        t = d["time"]
        inputs = [str(b) for b in np.atleast_1d(d["input_bodies"])]
        hinges = [str(h) for h in np.atleast_1d(d["hinge"])]
        n_y = int(prov.extra.get("n_measurements", 0))
        load_scale = np.asarray(c1_ramp(np.asarray(t, dtype=float), pb.simulation.aero_ramp),
                                dtype=float)
        controls = None
        controls_source = None
        if forward:
            if has_controls:
                controls, controls_source = np.asarray(d["controls"], dtype=float), "estimate"
            else:
                # the estimate held the config's controls (no recorded ones): so does the lift
                rot = pb.rotor
                controls = np.tile([rot.collective, rot.cyclic_cos, rot.cyclic_sin],
                                   (np.size(t), 1))
                controls_source = "config (the estimate has no recorded controls)"
                ctx.say(markup("[yellow]![/] reconstruct-lift [{}]: {} has no pitch controls; "
                               "the config's collective and cyclic are held", layout,
                               src.name))

        def with_band(pre: str, adv):
            """The lift and its band from the estimate under ``pre`` ("" filtered,
            "smoothed/"); the NIS factor is the filter's innovations' either way."""
            return reconstruct_with_band(
                pb.rotor, user_aero(pb.aero, pb.user_model.parameter_scale), pb.lift, t,
                d["bodies/radius"],
                d[f"{pre}bodies/position_fixed"], d["hub/azimuth"],
                d[f"{pre}bodies/velocity_rotating"], d[f"{pre}bodies/velocity_cov_rotating"],
                d[f"{pre}p"], d[f"{pre}P_input"],
                [int(b.removeprefix("elem")) - 1 for b in inputs], d["nis"], n_y,
                d[f"{pre}hinge_angles_std"], progress=adv,
                hinge_angles=d[f"{pre}hinge_angles"], hinge_names=tuple(hinges),
                load_scale=load_scale, controls=controls,
            )

        # the smoothed estimate when there is one (offline identification); the filtered
        # one's lift is kept in filtered/ for the comparison
        first = "smoothed/" if smoothed else ""
        with progress_bar(f"lift [{layout}]", t.size, ctx.quiet) as adv:
            res = with_band(first, adv)
        rec = res.lift
        rec_f = None
        if smoothed:
            with progress_bar(f"lift, filtered [{layout}]", t.size, ctx.quiet) as adv:
                rec_f = with_band("", adv).lift
        om = pb.rotor.omega
        tbs, bs = ("time", "blade", "station"), ("blade", "station")
        band = {"comment": "one standard deviation, estimation noise (filter covariance "
                           "times the NIS factor) and the reconstruction's model error "
                           "(docs/metrics.md, 'What the bands hold')"}
        steady = lambda x: last_revolution_mean(t, x, om)  # noqa: E731
        which = {"comment": "from the smoothed estimate (RTS smoother, whole record)"
                 if smoothed else "from the filtered estimate"}
        datasets = {
            **rotor_coords(t, rec.lift.shape[1], om),
            "station": coord("station", rec.r, "m", "radial station, root cut-out to tip"),
            "input": coord("input", inputs, None, "body of each unknown input"),
            "hinge": coord("hinge", hinges, None, "free hinge, hub outwards"),
            "stations": {"radius": (rec.r, "m", ("station",))},
            "lift": (rec.lift, "N/m", tbs, {"long_name": "reconstructed lift per unit span",
                                             **which}),
            "lift_std": (rec.lift_std, "N/m", tbs, band),
            "steady": {
                "lift": (steady(rec.lift), "N/m", bs),
                "lift_std": (res.steady_lift_std, "N/m", bs, {
                    "comment": "one standard deviation of the last-revolution mean: the "
                               "estimation noise averaged over the revolution's independent "
                               "samples (integrated autocorrelation time), the model error "
                               "as it is (docs/metrics.md, 'What the bands hold')"}),
            },
            "band": {
                "lift_std_filter": (res.lift_std_filter, "N/m", tbs, {
                    "long_name": "filter covariance alone, propagated (no NIS factor)"}),
                "lift_std_model": (res.lift_std_model, "N/m", tbs, {
                    "long_name": "model-error term of the reconstruction"}),
                "steady_lift_std_filter": (steady(res.lift_std_filter), "N/m", bs),
                "steady_lift_std_model": (steady(res.lift_std_model)
                                          if res.steady_lift_std_model is None
                                          else res.steady_lift_std_model, "N/m", bs),
                "hinge_angles": (d[f"{first}hinge_angles"], "rad", ("time", "blade", "hinge")),
                "hinge_angles_std": (res.hinge_angles_std, "rad", ("time", "blade", "hinge"),
                                     {"long_name": "hinge-angle band, one sigma (filter "
                                                   "covariance times the NIS factor; lag: "
                                                   "and the steady lag balance's "
                                                   "discrepancy)"}),
                "hinge_angles_std_model": (res.hinge_angles_std_model, "rad",
                                           ("time", "blade", "hinge")),
            },
            "thrust": (rec.thrust, "N", ("time",)),
            "lambda_i": (rec.lambda_i, "1", ("time",)),
            "fit": {"v_inplane": (rec.v_inplane, "m/s", tbs),
                    "v_outplane": (rec.v_outplane, "m/s", tbs)},
            "direct": {
                "input_bodies": labels(inputs, "input", "body of each unknown input"),
                "p": (d[f"{first}p"], "N", ("time", "blade", "input"), which),
                "steady_p": (steady(d[f"{first}p"]), "N", ("blade", "input"), which),
                "p_std": (res.p_std, "N", ("time", "blade", "input"), {
                    "long_name": "input band, one sigma: P_input times the NIS factor and "
                                 "the discrepancy from body_lift"}),
                "p_std_model": (res.p_std_model, "N", ("time", "blade", "input")),
                "body_lift": (res.body_lift, "N", ("time", "blade", "input"), {
                    "long_name": "reconstructed lift integrated over the input body"}),
            },
        }
        if forward:
            datasets["forward"] = {
                "inflow": (rec.inflow, "1", ("time", "inflow_state"), {
                    "long_name": "reconstructed induced inflow lambda_0, lambda_c, lambda_s "
                                 "(Pitt-Peters nu0, nu_c, nu_s)"}),
                "hub_coefficients": (rec.coefficients, "1", ("time", "coefficient"), {
                    "long_name": "C_T, C_L, C_M of the reconstructed distribution"}),
                "pitch": (rec.pitch, "rad", ("time", "blade"), {
                    "long_name": "blade pitch from the known controls"}),
                "controls": (controls, "rad", ("time", "control"), {
                    "long_name": "known pitch controls", "source": controls_source}),
            }
            datasets.update(forward_flight_coords())
        if rec_f is not None:
            filt = {"comment": "from the filtered (causal) estimate, for comparison"}
            datasets["filtered"] = {
                "lift": (rec_f.lift, "N/m", tbs, filt),
                "lift_std": (rec_f.lift_std, "N/m", tbs, filt),
                "steady": {
                    "lift": (last_revolution_mean(t, rec_f.lift, om), "N/m", bs, filt),
                    "lift_std": (last_revolution_mean(t, rec_f.lift_std, om), "N/m", bs, filt),
                },
                "thrust": (rec_f.thrust, "N", ("time",), filt),
                "fit": {"v_inplane": (rec_f.v_inplane, "m/s", tbs, filt),
                        "v_outplane": (rec_f.v_outplane, "m/s", tbs, filt)},
                "p": (d["p"], "N", ("time", "blade", "input"), filt),
            }
        return datasets, {"layout": layout, "aero_ramp": pb.simulation.aero_ramp,
                          "nis_factor": res.nis_factor,
                          "band_nis_calibration": pb.lift.band_nis_calibration,
                          "band_model_error": pb.lift.band_model_error,
                          "estimate": "smoothed" if smoothed else "filtered",
                          **({"inplane_velocity": FlightInputs.inplane_velocity} if forward else {})}

    return run_cached(
        ctx, stage="reconstruct-lift", schema_version=SCHEMA_VERSION,
        output=lift_output(ctx, layout), inputs={"estimate": src}, compute=compute,
        layout=layout, summary_drop=SUMMARY_DROP,
    )
