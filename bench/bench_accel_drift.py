"""Acceleration-only layouts drift in an augmented Kalman filter; dummy measurements stop it.

Plain script (prints, asserts nothing). Needs a work directory made by ``rotorid run``
on a config with an acceleration-only layout (default ``accel`` of
``configs/paper_corotating.yaml``)::

    .venv/bin/rotorid run --config configs/paper_corotating.yaml
    .venv/bin/python bench/bench_accel_drift.py [--workdir data/runs/paper_corotating]

Runs the filter on that layout's measurements twice, without and with the dummy
zero-displacement measurements (``filter.dummy_measurements``, Naets et al. 2015), and
prints per second the mean estimated inputs and the error of the mean out-of-plane
displacement of the outer body (fixed-frame z, against the reference's body displacement:
this script, like the report, may read the truth; the filter does not).
Lourens et al. (2012): a constant input combination gives no steady acceleration, so the
input and the static displacement random-walk with the filter's input process noise.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import h5py
import numpy as np

from rotorid.config import load_problem
from rotorid.estimation.rotor_filter import run_rotor_filter
from rotorid.stages.estimate import read_measurements


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--config", default="configs/paper_corotating.yaml")
    ap.add_argument("--workdir", default=None)
    ap.add_argument("--layout", default="accel")
    ap.add_argument("--dummy-std", type=float, nargs="+", default=None,
                    help="dummy std values to compare, m (default: the config's)")
    args = ap.parse_args()
    pb = load_problem(args.config)
    work = Path(args.workdir or f"data/runs/{Path(args.config).stem}")
    lay = pb.layout(args.layout)
    names = [s.channel_name(b) for b in range(pb.rotor.n_blades) for s in lay.sensors]
    ys = read_measurements(work / "reference.h5", names)
    with h5py.File(work / "reference.h5") as f:
        z_ref = f["aero/bodies/displacement_z"][:, :, -1]  # (n_t, n_blades), m
    time = pb.simulation.time
    stds = args.dummy_std or [pb.filter.dummy_std]
    variants = [None, *stds]
    out = {}
    for std in variants:
        filt = dataclasses.replace(
            pb.filter, dummy_measurements=(lay.name,) if std is not None else False,
            dummy_std=std if std is not None else pb.filter.dummy_std)
        est = run_rotor_filter(dataclasses.replace(pb, filter=filt), lay, ys)
        out[std] = (est.p, est.position_fixed[:, :, -1, 2])
    print(f"layout {lay.name} ({len(lay.sensors)} accelerometers per blade), {args.config}")
    print("mean over each second of both blades: inputs p (N) | error of the outer body's "
          "fixed-frame z (m)")
    print("window (s) | " + " | ".join(
        "no dummies" if s is None else f"dummies, std {s:g} m" for s in variants))
    for t0 in range(0, int(time[-1])):
        w = (time >= t0) & (time < t0 + 1)
        cells = []
        for std in variants:
            p, z = out[std]
            pm = p[w].mean(axis=(0, 1))
            cells.append(" ".join(f"{v:7.1f}" for v in pm)
                         + f" {float(np.mean(z[w] - z_ref[w])):+.4f}")
        print(f"{t0:4d}-{t0 + 1:<5d} | " + " | ".join(cells))


if __name__ == "__main__":
    main()
