"""Stage ``reconstruct-lift``: distributed lift from the estimated kinematics (seed 5.3)."""

from __future__ import annotations

import numpy as np

from rotorid import artefacts
from rotorid.lift import last_revolution_mean, reconstruct_lift
from rotorid.progress import progress_bar
from rotorid.stages.base import StageContext, StageOutcome, check_sections, run_cached
from rotorid.stages.estimate import SCHEMA_VERSION as ESTIMATE_SCHEMA
from rotorid.stages.estimate import estimate_output

SCHEMA_VERSION = 2  # 2: sealed (SHA-256 user block), Fletcher-32, config_sections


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

    def compute():
        pb = ctx.problem
        d = artefacts.read_datasets(
            src, "estimate", ESTIMATE_SCHEMA,
            ["time", "p", "input_bodies", "bodies/radius", "bodies/velocity_rotating",
             "bodies/velocity_cov_rotating"],
            layout=layout,
        )
        t = d["time"]
        with progress_bar(f"lift [{layout}]", t.size, ctx.quiet) as adv:
            rec = reconstruct_lift(
                pb.rotor, pb.aero, d["bodies/radius"], d["bodies/velocity_rotating"],
                d["bodies/velocity_cov_rotating"], pb.lift.n_stations, adv,
            )
        om = pb.rotor.omega
        datasets = {
            "time": (t, "s"),
            "stations": {"radius": (rec.r, "m")},
            "lift": (rec.lift, "N/m"),
            "lift_std": (rec.lift_std, "N/m"),
            "steady": {
                "lift": (last_revolution_mean(t, rec.lift, om), "N/m"),
                "lift_std": (last_revolution_mean(t, rec.lift_std, om), "N/m"),
            },
            "thrust": (rec.thrust, "N"),
            "lambda_i": (rec.lambda_i, "-"),
            "fit": {"v_inplane": (rec.v_inplane, "m/s"), "v_outplane": (rec.v_outplane, "m/s")},
            "direct": {
                "input_bodies": (np.asarray(d["input_bodies"], dtype=str), "-"),
                "p": (d["p"], "N"),
                "steady_p": (last_revolution_mean(t, d["p"], om), "N"),
            },
        }
        return datasets, {"layout": layout}

    return run_cached(
        ctx, stage="reconstruct-lift", schema_version=SCHEMA_VERSION,
        output=lift_output(ctx, layout), inputs={"estimate": src}, compute=compute,
        layout=layout,
    )
