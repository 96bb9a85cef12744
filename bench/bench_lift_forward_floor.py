"""Floor of the forward-flight lift reconstruction: from the reference's TRUE kinematics.

Not the pipeline (which never reads the reference): a diagnostic of the reconstruction's own
model error in forward flight. The reference's (Exudyn beam) node positions and velocities
are interpolated to the user model's body-centre radii (as the body-centre sensors are), its
applied controls are taken as the known controls, and ``rotorid.lift.reconstruct_lift``
reconstructs the lift, which is graded against the reference's own ``aero/lift`` with the
report's forward metrics (``lift_disk_rms_error_pct``, ``lift_harmonics_error_pct``). What
remains is what no estimate can remove: the straight-line fit through four bodies of an
elastic blade, the strip model against the beam's Gauss stations, the inflow solved on the
reconstructed distribution.

Usage::

    rotorid simulate --config configs/forward.yaml --workdir WD
    python bench/bench_lift_forward_floor.py WD [configs/forward.yaml]

Prints one JSON line.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from rotorid import artefacts
from rotorid.band import rotating_positions
from rotorid.config import load_problem
from rotorid.lift import FlightInputs, reconstruct_lift
from rotorid.report.forward import (
    HARMONIC_STATION,
    _at_station,
    _interp,
    last_revolution_mask,
    lift_disk_rms_error_pct,
    lift_harmonics_error_pct,
)
from rotorid.report.inputs import SCHEMA_VERSIONS
from rotorid.spec import c1_ramp


def main(workdir: str, config: str = "configs/forward.yaml") -> dict:
    wd = Path(workdir)
    pb = load_problem(config)
    ref = artefacts.read_datasets(
        wd / "reference.h5", "simulate-reference", SCHEMA_VERSIONS["simulate-reference"],
        ["time", "azimuth", "aero/nodes/radius", "aero/nodes/position_fixed",
         "aero/nodes/velocity_fixed", "aero/controls", "aero/stations/radius", "aero/lift"])
    um = artefacts.read_datasets(wd / "user_model.h5", "simulate-user-model",
                                 SCHEMA_VERSIONS["simulate-user-model"], ["aero/bodies/radius"])
    t = ref["time"]
    rb = um["aero/bodies/radius"]
    rn = ref["aero/nodes/radius"]
    # node kinematics at the body radii (linear between the nodes, per component)
    pos = np.moveaxis(_interp(rb, rn, np.moveaxis(ref["aero/nodes/position_fixed"], 2, -1)), -1, 2)
    vel = np.moveaxis(_interp(rb, rn, np.moveaxis(ref["aero/nodes/velocity_fixed"], 2, -1)), -1, 2)
    hub = np.asarray(ref["azimuth"], dtype=float)[:, 0]
    pos_rot = rotating_positions(pos, hub)
    vel_rot = rotating_positions(vel, hub)  # the same rotation for any vector
    t0 = time.process_time()
    rec = reconstruct_lift(pb.rotor, pb.aero, rb, vel_rot, None, pb.lift.n_stations,
                           load_scale=c1_ramp(t, pb.simulation.aero_ramp),
                           flight=FlightInputs(t, hub, ref["aero/controls"], pos_rot))
    cpu = time.process_time() - t0
    om = pb.rotor.omega
    r_ref = ref["aero/stations/radius"]
    order = np.argsort(r_ref)
    r_ref, lift_ref = r_ref[order], ref["aero/lift"][..., order]
    inside = (rec.r >= r_ref[0]) & (rec.r <= r_ref[-1])
    sel = last_revolution_mask(t, om)
    ref_disk = _interp(rec.r[inside], r_ref, lift_ref[sel])
    rr = HARMONIC_STATION * pb.rotor.radius
    out = {
        "config": config,
        "advance_ratio": pb.rotor.advance_ratio,
        "inflow": pb.aero.inflow_model,
        "lift_disk_rms_error_pct": lift_disk_rms_error_pct(ref_disk, rec.lift[sel][..., inside]),
        "lift_harmonics_error_pct": lift_harmonics_error_pct(
            t, om, _at_station(r_ref, lift_ref, rr), _at_station(rec.r, rec.lift, rr)),
        "reconstruction_cpu_s": cpu,
    }
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main(*sys.argv[1:])
