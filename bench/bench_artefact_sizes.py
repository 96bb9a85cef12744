"""Artefact sizes for each ``output`` setting (full / summary, float64 / float32).

Plain script: prints a table, asserts nothing. Run ``.venv/bin/python
bench/bench_artefact_sizes.py [--config configs/paper.yaml] [--duration 12]``: the whole
pipeline once per setting through :func:`rotorid.api.run` in temporary work directories,
then the size of every artefact in MB (10^6 bytes) and the largest relative change of any
report metric against the full float64 store (timings excluded). The table in
``docs/artefacts.md`` ("Store") comes from this script on the paper case.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import yaml
from rich.console import Console
from rich.table import Table

from rotorid import api

SETTINGS = (("full", False), ("full", True), ("summary", False), ("summary", True))
TIMINGS = ("stage_seconds", "filter_steps_per_second", "filter_realtime_factor")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/paper.yaml")
    ap.add_argument("--duration", type=float, default=None, help="s (default: the config's)")
    args = ap.parse_args()
    base = yaml.safe_load(Path(args.config).read_text())
    if args.duration is not None:  # a short look: ramps shortened to fit
        sim = base["simulation"]
        sim["duration"] = args.duration
        for ramp in ("gravity_ramp", "aero_ramp"):
            sim[ramp] = min(sim.get(ramp, 0.0), args.duration / 3)
    sizes: dict[tuple[str, bool], dict[str, int]] = {}
    metrics: dict[tuple[str, bool], dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for store, f32 in SETTINGS:
            cfg = {**base, "output": {"store": store, "float32": f32}}
            wd = Path(tmp) / f"{store}_{f32}"
            out = api.run(cfg, wd)
            sizes[(store, f32)] = {p.name: p.stat().st_size for p in sorted(wd.glob("*.h5"))}
            metrics[(store, f32)] = json.loads(json.dumps(out["report"].metrics))
    table = Table(title=f"artefact sizes, MB ({args.config}, "
                        f"{base['simulation']['duration']} s)")
    table.add_column("file")
    for store, f32 in SETTINGS:
        table.add_column(f"{store}{', float32' if f32 else ''}", justify="right")
    files = list(sizes[SETTINGS[0]])
    for name in files:
        table.add_row(name, *(f"{sizes[s][name] / 1e6:.1f}" for s in SETTINGS))
    table.add_row("total", *(f"{sum(sizes[s].values()) / 1e6:.0f}" for s in SETTINGS))
    ref = metrics[SETTINGS[0]]
    worst = []
    for s in SETTINGS:
        rel = [abs(v - ref[k][n]) / max(abs(ref[k][n]), 1e-30)
               for k, group in metrics[s].items() if k not in TIMINGS for n, v in group.items()]
        worst.append(f"{max(rel):.1e}")
    table.add_row("max rel. metric change", *worst)
    Console().print(table)


if __name__ == "__main__":
    main()
