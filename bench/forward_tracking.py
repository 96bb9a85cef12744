"""Tracking of the azimuthally varying inputs in forward flight, per harmonic (issue 14).

Reads the artefacts of a work directory (``reference.h5`` and ``estimate_<layout>.h5``) and
prints, per layout, per estimated input and per harmonic 0, 1, 2/rev over the last
revolution, the amplitude error (%) and the phase lag (deg of the harmonic, and ms) of the
estimated input ``p`` against the reference's lift integrated over the same body
(``aero/body_lift``): :func:`rotorid.report.metrics.input_harmonics_metrics`, the function
the report's metrics use. Plain script, asserts nothing; the comparison with the truth
happens here, never in the estimator. Run, after the stages::

    rotorid simulate-reference --config configs/forward.yaml --workdir W
    rotorid estimate --config configs/forward.yaml --workdir W --layout table3
    rotorid estimate --config configs/forward.yaml --workdir W --layout gauges_accel
    .venv/bin/python bench/forward_tracking.py --workdir W --layout table3 gauges_accel
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from rotorid import artefacts
from rotorid.harmonics import compare_harmonics, harmonic_analysis, last_revolution
from rotorid.report.inputs import SCHEMA_VERSIONS
from rotorid.report.metrics import body_index, input_harmonics_metrics


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--workdir", required=True, type=Path)
    ap.add_argument("--layout", nargs="+", default=["table3", "gauges_accel"])
    ap.add_argument("--json", action="store_true", help="print the metrics as JSON")
    args = ap.parse_args()
    ref = artefacts.read_datasets(args.workdir / "reference.h5", "simulate-reference",
                                  SCHEMA_VERSIONS["simulate-reference"],
                                  ["time", "azimuth", "aero/body_lift"])
    t, psi, lift = ref["time"], ref["azimuth"], ref["aero/body_lift"]
    metrics: dict[str, dict[str, float]] = {}
    table = Table(title=f"estimated inputs against the reference's body lift, last "
                        f"revolution ({args.workdir})")
    for col in ("layout", "input", "h/rev", "|ref| N", "|est| N", "amplitude error %",
                "lag deg", "lag ms"):
        table.add_column(col, justify="right")
    for lay in args.layout:
        est = artefacts.read_datasets(args.workdir / f"estimate_{lay}.h5", "estimate",
                                      SCHEMA_VERSIONS["estimate"], ["time", "p",
                                                                    "input_bodies"],
                                      layout=lay)
        if est["time"].shape != t.shape or not np.allclose(est["time"], t, atol=1e-9):
            raise SystemExit(f"estimate_{lay}.h5 and reference.h5 have different time grids")
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in est["input_bodies"]]
        m = input_harmonics_metrics(lay, t, psi, est["p"], names, lift)
        for k, v in m.items():
            metrics.setdefault(k, {}).update(v)
        mask = last_revolution(t, psi[:, 0])
        for j, name in enumerate(names):
            b = body_index(name)
            he = harmonic_analysis(t, psi[:, 0], est["p"][:, 0, j], 2, mask)
            hr = harmonic_analysis(t, psi[:, 0], lift[:, 0, b], 2, mask)
            c = compare_harmonics(he, hr)
            for h in range(3):
                table.add_row(lay, name, str(h), f"{hr.amplitude[h]:.1f}",
                              f"{he.amplitude[h]:.1f}", f"{c.amplitude_error_pct[h]:+.1f}",
                              "" if h == 0 else f"{c.phase_lag_deg[h]:+.1f}",
                              "" if h == 0 else f"{c.lag_ms[h]:+.1f}")
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        Console().print(table)
        print("blade 0 shown; metrics (the blade with the largest |value|):",
              json.dumps(metrics))


if __name__ == "__main__":
    main()
