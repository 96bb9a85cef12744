"""Rotor filter throughput on the paper case (seed Tables 1 and 3), at the config's dt.

Plain script: prints a table per layout, asserts nothing. Run
``.venv/bin/python bench/bench_estimate.py [--duration 2.0] [--layout table3 gauges_accel]``
(strain gauges and accelerometers: dense measurement rows, input feed-through). The measurements come from a short Exudyn reference
run of the same config (its time is not counted). Also prints FilterPy's linear
``predict`` + ``update`` per step at the same state and measurement sizes, the cost of the
filter algebra alone. The rotor filter runs one thread per blade when there are several
cores (``rotorid.estimation.rotor_filter``): the script times the filter pinned to one
core (the issue's target: >= 5x real time) and on all the cores it may use.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np
from filterpy.kalman import KalmanFilter
from rich.console import Console
from rich.table import Table

from rotorid.config import load_problem
from rotorid.estimation.rotor_filter import _usable_cores, run_rotor_filter
from rotorid.reference.exudyn_model import simulate_reference
from rotorid.reference.sensors import sample_sensors


def filterpy_step_seconds(n_a: int, n_y: int, n_steps: int = 2000) -> float:
    """Per-step cost of FilterPy's predict + update at the given sizes."""
    rng = np.random.default_rng(0)
    kf = KalmanFilter(dim_x=n_a, dim_z=n_y)
    A = rng.standard_normal((n_a, n_a))
    kf.F = A * (0.98 / np.abs(np.linalg.eigvals(A)).max())
    kf.H = rng.standard_normal((n_y, n_a))
    kf.Q *= 1e-4
    kf.R *= 1e-2
    zs = rng.standard_normal((n_steps, n_y))
    t0 = time.perf_counter()
    for z in zs:
        kf.predict()
        kf.update(z)
    return (time.perf_counter() - t0) / n_steps


def _affinity() -> set[int]:
    try:
        return set(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return set(range(os.cpu_count() or 1))


def _set_affinity(cpus: set[int]) -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, cpus)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--config", default="configs/paper_corotating.yaml")
    ap.add_argument("--layout", nargs="+", default=["table3", "gauges_accel"])
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per setting (median)")
    args = ap.parse_args()
    pb = load_problem(args.config)
    sim = dataclasses.replace(
        pb.simulation, duration=args.duration,
        gravity_ramp=min(pb.simulation.gravity_ramp, args.duration / 2),
        aero_ramp=min(pb.simulation.aero_ramp, args.duration / 2),
    )
    pb = dataclasses.replace(pb, simulation=sim)
    lays = [pb.layout(name) for name in args.layout]
    ref = simulate_reference(pb.rotor, pb.aero, pb.reference, sim, "aero",
                             bodies_per_blade=pb.user_model.bodies_per_blade, layouts=lays)
    assert pb.noise is not None
    for lay in lays:
        _bench_layout(pb, sim, lay, ref, args)


def _bench_layout(pb, sim, lay, ref, args) -> None:
    ch = sample_sensors(ref, [lay], pb.user_model.bodies_per_blade, pb.noise,
                        np.random.default_rng(pb.noise.seed))
    names = [s.channel_name(b) for b in range(pb.rotor.n_blades) for s in lay.sensors]
    ys = np.stack([ch[n][1] for n in names], axis=1)
    run_rotor_filter(pb, lay, ys[:20])  # JIT warm-up
    n_steps = sim.n_steps
    all_cpus = _affinity()
    runs = {}
    for label, cpus in (("one core", set(sorted(all_cpus)[:1])), ("all cores", all_cpus)):
        _set_affinity(cpus)
        walls = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            est = run_rotor_filter(pb, lay, ys)
            walls.append(time.perf_counter() - t0)
        runs[label] = (float(np.median(walls)), min(pb.rotor.n_blades, _usable_cores()))
    _set_affinity(all_cpus)
    n_x = est.x.shape[2]
    n_p = est.p.shape[2]
    fp = filterpy_step_seconds(n_x + n_p, len(lay.sensors))
    table = Table(title=f"rotor filter, {args.config}, layout {lay.name}, dt = {sim.dt} s, "
                        f"{args.duration} s (median of {args.repeat})")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_row("blades x (states + inputs) per blade", f"{pb.rotor.n_blades} x ({n_x} + {n_p})")
    table.add_row("measurements per blade", str(len(lay.sensors)))
    for label, (wall, threads) in runs.items():
        table.add_row(f"[bold]{label}[/] ({threads} thread(s), one per blade at most)", "")
        table.add_row("  filter steps / s (all blades, incl. model step)", f"{n_steps / wall:,.0f}")
        table.add_row("  real-time factor (simulated s per wall s)",
                      f"{n_steps * sim.dt / wall:.2f}")
        table.add_row("  wall per step", f"{1e6 * wall / n_steps:,.0f} µs")
    table.add_row("Newton iterations / Jacobians per blade step",
                  f"{est.newton_iterations_per_step:.2f} / {est.jacobians_per_step:.2f}")
    table.add_row("FilterPy predict+update per blade-size step", f"{1e6 * fp:,.0f} µs")
    table.add_row("FilterPy x blades (algebra-only reference)", f"{1e6 * fp * pb.rotor.n_blades:,.0f} µs")
    Console().print(table)


if __name__ == "__main__":
    main()
