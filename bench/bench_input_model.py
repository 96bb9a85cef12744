"""Input models in forward flight: the random walk against the harmonic model (issue 14).

Plain script: prints a table, asserts nothing. Run
``.venv/bin/python bench/bench_input_model.py [--workdir /tmp/bench_input_model]
[--config configs/forward.yaml] [--layout table3 gauges_accel]
[--variant rw h2 h2:1,0.01,0.01]``.

It writes ``<workdir>/config.yaml``: the config with the paper's ``table3`` and
``gauges_accel`` layouts added when it lacks them, runs ``rotorid simulate-reference`` on
it (cached in the work directory), then filters each layout's measurements with each
input-model variant (``rw``: ``filter.input_model: random_walk``; ``hH[:q0,q1,..]``: the
harmonic model with ``H`` harmonics and those coefficient process noises, N^2 per step,
default ``q_input`` for all) and compares the estimated inputs with the reference's lift
on the same bodies (``reference.h5`` ``aero/body_lift``; a measurement script may read
the truth, the filter never does): per harmonic 0, 1, 2 over the last revolution, the
amplitude error (%) and the phase lag (deg) of the estimate behind the reference
(:mod:`rotorid.harmonics`), mean over blades, and the RMS error of the input over the
last revolution against the RMS of the reference. Also the filter's CPU time per step
(process time; the machine may be shared, so wall times would be inflated).
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import yaml
from rich.console import Console
from rich.table import Table

from rotorid.config import load_problem, read_yaml
from rotorid.estimation.rotor_filter import run_rotor_filter
from rotorid.harmonics import compare_harmonics, harmonic_analysis, last_revolution
from rotorid.stages.estimate import read_measurements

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--config", type=Path, default=Path("configs/forward.yaml"))
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/bench_input_model"))
    ap.add_argument("--layout", nargs="+", default=["table3", "gauges_accel"])
    ap.add_argument("--variant", nargs="+", default=["rw", "h2", "h2:1,0.01,0.01"])
    args = ap.parse_args()
    cfg = measurement_config(args.config, args.workdir)
    rotorid = Path(sys.executable).with_name("rotorid")
    subprocess.run([str(rotorid), "simulate-reference", "--config", str(cfg), "--workdir",
                    str(args.workdir), "--quiet"], check=True)
    pb = load_problem(cfg)
    ref_path = args.workdir / "reference.h5"
    with h5py.File(ref_path, "r") as f:
        body_lift = f["aero/body_lift"][...]  # (time, blade, body), N
    n_bl = pb.rotor.n_blades
    inputs = [int(b.removeprefix("elem")) - 1 for b in pb.filter.unknown_inputs]
    t = np.arange(pb.simulation.n_steps + 1) * pb.simulation.dt
    table = Table(title=f"estimated inputs against the reference lift on their bodies, "
                        f"{args.config}, last revolution, mean over blades and input bodies")
    for col in ("layout", "input model", "A0 err %", "A1 err %", "A2 err %", "lag1 deg",
                "lag2 deg", "RMS err %", "CPU/step µs"):
        table.add_column(col, justify="right")
    for name in args.layout:
        lay = pb.layout(name)
        names = [s.channel_name(b) for b in range(n_bl) for s in lay.sensors]
        ys = read_measurements(ref_path, names)
        for spec in args.variant:
            kind, H, q = parse_variant(spec, pb.filter.q_input)
            pv = dataclasses.replace(pb, filter=dataclasses.replace(
                pb.filter, input_model=kind, input_harmonics=H, q_input_harmonics=q))
            run_rotor_filter(pv, lay, ys[:3])  # compile / load the kernels
            c0 = time.process_time()
            est = run_rotor_filter(pv, lay, ys)
            cpu = (time.process_time() - c0) / pb.simulation.n_steps
            psi_b = est.timebase.psi[:, None] + 2 * np.pi * np.arange(n_bl)[None, :] / n_bl
            err = np.zeros((3, n_bl, len(inputs)))
            lag = np.zeros((3, n_bl, len(inputs)))
            rms = np.zeros((n_bl, len(inputs)))
            for b in range(n_bl):
                mask = last_revolution(t, psi_b[:, b])
                ref = body_lift[:, b, inputs]
                he = harmonic_analysis(t, psi_b[:, b], est.p[:, b], 2, mask=mask)
                hr = harmonic_analysis(t, psi_b[:, b], ref, 2, mask=mask)
                cmp_ = compare_harmonics(he, hr)
                err[:, b] = cmp_.amplitude_error_pct
                lag[:, b] = cmp_.phase_lag_deg
                d = est.p[mask, b] - ref[mask]
                rms[b] = 100 * np.sqrt((d**2).mean(0)) / np.sqrt((ref[mask] ** 2).mean(0))
            e, g = np.nanmean(err, axis=(1, 2)), np.nanmean(lag, axis=(1, 2))
            label = "random walk" if kind == "random_walk" else f"harmonic H={H} q={q}"
            table.add_row(name, label, *(f"{v:+.2f}" for v in e), f"{g[1]:+.2f}",
                          f"{g[2]:+.2f}", f"{rms.mean():.2f}", f"{1e6 * cpu:,.0f}")
            print(f"{name} {label}: per blade/input A1 err % {err[1].round(2).tolist()}, "
                  f"lag1 deg {lag[1].round(2).tolist()}", flush=True)
    Console().print(table)


if __name__ == "__main__":
    main()
