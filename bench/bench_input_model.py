"""Input models in forward flight: the random walk against the harmonic model (issue 14).

Plain script: prints a table, asserts nothing. Run
``.venv/bin/python bench/bench_input_model.py [--workdir /tmp/bench_input_model]
[--config configs/forward.yaml] [--layout table3 gauges_accel]
[--variant rw h2 h2:1,0.01,0.01] [--lift]``.

It runs ``rotorid simulate-reference`` on the config in the work directory (cached), then
per input-model variant (``rw``: ``filter.input_model: random_walk``; ``hH[:q0,q1,..]``:
the harmonic model with ``H`` harmonics and those coefficient process noises, N^2 per step,
default ``q_input`` for all) ``rotorid estimate`` (and with ``--lift`` ``rotorid
reconstruct-lift``) in a sub-directory ``<variant>/`` holding a link to the reference and
the config with that ``filter`` section. It compares the estimated inputs with the
reference's lift on the same bodies (``reference.h5`` ``aero/body_lift``; a measurement
script may read the truth, the filter never does): per harmonic 0, 1, 2 over the last
revolution the amplitude error (%) and the phase lag (deg) of the estimate behind the
reference (:mod:`rotorid.harmonics`), mean over blades and the two input bodies, and the
RMS error of the input over the last revolution against the RMS of the reference; the
filter's wall time (``extra.wall_seconds_filter``; the machine may be shared, so it is
inflated: ``bench/bench_estimate.py --input-model`` gives CPU per step).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import yaml
from rich.console import Console
from rich.table import Table

from rotorid.config import load_problem, read_yaml
from rotorid.harmonics import compare_harmonics, harmonic_analysis, last_revolution

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"


def measurement_config(config: Path, workdir: Path) -> Path:
    """``<workdir>/config.yaml``: ``config`` with ``table3`` and ``gauges_accel`` layouts."""
    data = read_yaml(config)
    paper = read_yaml(PAPER)["sensors"]["layouts"]
    layouts = data.setdefault("sensors", {}).setdefault("layouts", {})
    for name in ("table3", "gauges_accel"):
        layouts.setdefault(name, paper[name])
    workdir.mkdir(parents=True, exist_ok=True)
    out = workdir / "config.yaml"
    text = yaml.safe_dump(data, sort_keys=False)
    if not out.exists() or out.read_text() != text:
        out.write_text(text)
    return out


def parse_variant(spec: str, q_input: float) -> tuple[str, int, tuple[float, ...]]:
    """``rw`` or ``hH[:q0,q1,...]`` -> (input_model, H, q per harmonic)."""
    if spec == "rw":
        return "random_walk", 0, ()
    head, _, qs = spec.partition(":")
    if not head.startswith("h") or not head[1:].isdigit():
        raise SystemExit(f"--variant {spec!r}: rw or hH[:q0,q1,...] (e.g. h2:1,0.01,0.01)")
    H = int(head[1:])
    q = tuple(float(v) for v in qs.split(",")) if qs else (q_input,) * (H + 1)
    if len(q) != H + 1:
        raise SystemExit(f"--variant {spec!r}: needs {H + 1} process noises")
    return "harmonic", H, q


def _estimate(cfg_data: dict, workdir: Path, sub: str, layouts: list[str], lift: bool,
              rotorid: Path) -> Path:
    """``rotorid estimate`` (and ``reconstruct-lift``) of every layout in ``workdir/sub``."""
    wd = workdir / sub
    wd.mkdir(exist_ok=True)
    link = wd / "reference.h5"
    if not link.exists():
        link.symlink_to((workdir / "reference.h5").resolve())
    cfg = wd / "config.yaml"
    text = yaml.safe_dump(cfg_data, sort_keys=False)
    if not cfg.exists() or cfg.read_text() != text:
        cfg.write_text(text)
    for name in layouts:
        subprocess.run([str(rotorid), "estimate", "--layout", name, "--config", str(cfg),
                        "--workdir", str(wd), "--quiet"], check=True)
        if lift:
            subprocess.run([str(rotorid), "reconstruct-lift", "--layout", name, "--config",
                            str(cfg), "--workdir", str(wd), "--quiet"], check=True)
    return wd


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--config", type=Path, default=Path("configs/forward.yaml"))
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/bench_input_model"))
    ap.add_argument("--layout", nargs="+", default=["table3", "gauges_accel"])
    ap.add_argument("--variant", nargs="+", default=["rw", "h2", "h2:1,0.01,0.01"])
    ap.add_argument("--lift", action="store_true", help="also reconstruct the lift")
    args = ap.parse_args()
    cfg = measurement_config(args.config, args.workdir)
    rotorid = Path(sys.executable).with_name("rotorid")
    subprocess.run([str(rotorid), "simulate-reference", "--config", str(cfg), "--workdir",
                    str(args.workdir), "--quiet"], check=True)
    pb = load_problem(cfg)
    base = read_yaml(cfg)
    with h5py.File(args.workdir / "reference.h5", "r") as f:
        body_lift = f["aero/body_lift"][...]  # (time, blade, body), N
    n_bl = pb.rotor.n_blades
    inputs = [int(b.removeprefix("elem")) - 1 for b in pb.filter.unknown_inputs]
    t = np.arange(pb.simulation.n_steps + 1) * pb.simulation.dt
    table = Table(title=f"estimated inputs against the reference lift on their bodies, "
                        f"{args.config}, last revolution, mean over blades and inputs")
    cols = ["layout", "input model", "A0 err %", "A1 err %", "A2 err %", "lag1 deg",
            "lag2 deg", "RMS err %", "filter wall s"]
    if args.lift:
        cols += ["lift disk RMS %", "lift 1/rev err %"]
    for col in cols:
        table.add_column(col, justify="right")
    for spec in args.variant:
        kind, H, q = parse_variant(spec, pb.filter.q_input)
        data = json.loads(json.dumps(base))
        data["filter"]["input_model"] = kind
        if kind == "harmonic":
            data["filter"]["input_harmonics"] = H
            data["filter"]["q_input_harmonics"] = list(q)
        sub = spec.replace(":", "_").replace(",", "_")
        wd = _estimate(data, args.workdir, sub, args.layout, args.lift, rotorid)
        label = "random walk" if kind == "random_walk" else f"harmonic H={H} q={q}"
        for name in args.layout:
            with h5py.File(wd / f"estimate_{name}.h5", "r") as f:
                p = f["p"][...]
                psi_b = f["azimuth"][...]
                extra = json.loads(f.attrs["extra"])
            err = np.zeros((3, n_bl, len(inputs)))
            lag = np.zeros((3, n_bl, len(inputs)))
            rms = np.zeros((n_bl, len(inputs)))
            for b in range(n_bl):
                mask = last_revolution(t, psi_b[:, b])
                ref = body_lift[:, b, inputs]
                he = harmonic_analysis(t, psi_b[:, b], p[:, b], 2, mask=mask)
                hr = harmonic_analysis(t, psi_b[:, b], ref, 2, mask=mask)
                cmp_ = compare_harmonics(he, hr)
                err[:, b] = cmp_.amplitude_error_pct
                lag[:, b] = cmp_.phase_lag_deg
                d = p[mask, b] - ref[mask]
                rms[b] = 100 * np.sqrt((d**2).mean(0)) / np.sqrt((ref[mask] ** 2).mean(0))
            e = np.nanmean(err, axis=(1, 2))
            g = np.concatenate(([np.nan], np.nanmean(lag[1:], axis=(1, 2))))  # no phase at 0
            row = [name, label, *(f"{v:+.2f}" for v in e), f"{g[1]:+.2f}", f"{g[2]:+.2f}",
                   f"{rms.mean():.2f}", f"{extra.get('wall_seconds_filter', float('nan')):.1f}"]
            if args.lift:
                row += _lift_metrics(wd, name, pb.rotor.omega)
            table.add_row(*row)
            print(f"{name} {label}: per blade/input A1 err % {err[1].round(2).tolist()}, "
                  f"lag1 deg {lag[1].round(2).tolist()}", flush=True)
    Console(width=220).print(table)


def _lift_metrics(wd: Path, layout: str, omega: float) -> list[str]:
    """``lift_disk_rms_error_pct`` and the 1/rev ``lift_harmonics_error_pct`` of
    ``lift_<layout>.h5`` against the reference (the report's own functions,
    :mod:`rotorid.report.forward`; no ``user_model.h5`` needed)."""
    from types import SimpleNamespace

    from rotorid import artefacts
    from rotorid.report import forward as fw
    from rotorid.report.inputs import SCHEMA_VERSIONS, _load_lift, _load_reference

    ref = _load_reference(wd / "reference.h5", SCHEMA_VERSIONS["simulate-reference"])
    lp = wd / f"lift_{layout}.h5"
    prov = artefacts.read_provenance(lp, "reconstruct-lift", SCHEMA_VERSIONS["reconstruct-lift"],
                                     layout=layout)
    lift = _load_lift(lp, layout, SCHEMA_VERSIONS["reconstruct-lift"], prov.extra)
    _, _, ref_disk, rec_disk = fw.disk_lift(SimpleNamespace(reference=ref), lift, omega)
    rr = fw.HARMONIC_STATION * float(lift.station_radius[-1])
    harm = fw.lift_harmonics_error_pct(lift.time, omega,
                                       fw._at_station(ref.station_radius, ref.lift, rr),
                                       fw._at_station(lift.station_radius, lift.lift, rr))
    return [f"{fw.lift_disk_rms_error_pct(ref_disk, rec_disk):.2f}", f"{harm['1']:+.2f}"]


if __name__ == "__main__":
    main()
