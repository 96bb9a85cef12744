"""Rotor filter throughput on the paper case (seed Tables 1 and 3), at the config's dt.

Plain script: prints a table per layout, asserts nothing. Run
``.venv/bin/python bench/bench_estimate.py [--duration 2.0] [--layout table3 gauges_accel]
[--gain full steady] [--scaling] [--input-model harmonic:2]`` (``--input-model``: the
filter's ``filter.input_model``, the harmonic one with ``--gain full`` only; strain gauges and accelerometers: dense measurement
rows, input feed-through; ``filter.gain`` full and steady side by side; ``--scaling``: the
cost per step against the bodies per blade N_b in {4, 8, 16, 32} with the exponent of its
growth and FilterPy's predict + update at each size, one core). The measurements come from a short Exudyn reference
run of the same config (its time is not counted). Also prints FilterPy's linear
``predict`` + ``update`` per step at the same state and measurement sizes, the cost of the
filter algebra alone. The rotor filter runs one thread per blade when there are several
cores (``rotorid.estimation.rotor_filter``): the script times the filter pinned to one
core (the issue's target: >= 5x real time) and on all the cores it may use.

Forward flight (``--config configs/forward.yaml``, issue 14): the filter follows the
reference run's applied pitch controls (known inputs, as the estimate stage reads them from
``sensors/controls``) and the tilted shaft's gravity; ``filter.gain: steady`` falls back
to full there (``docs/filter.md``).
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
from rotorid.spec import rotor_out_of_hover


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
    ap.add_argument("--gain", nargs="+", default=["full", "steady"], choices=["full", "steady"])
    ap.add_argument("--steady-tolerance", type=float, default=None,
                    help="filter.steady_tolerance of the steady runs (default: the config's)")
    ap.add_argument("--scaling", action="store_true",
                    help="per-step cost against N_b (one core, --scaling-duration s)")
    ap.add_argument("--scaling-duration", type=float, default=0.3)
    ap.add_argument("--input-model", default="random_walk",
                    help="filter.input_model: random_walk, or harmonic[:H] (default H = 2, "
                         "q_input for every coefficient)")
    args = ap.parse_args()
    if args.scaling:
        _bench_scaling(args)
        return
    pb = load_problem(args.config)
    sim = dataclasses.replace(
        pb.simulation, duration=args.duration,
        gravity_ramp=min(pb.simulation.gravity_ramp, args.duration / 2),
        aero_ramp=min(pb.simulation.aero_ramp, args.duration / 2),
    )
    pb = dataclasses.replace(pb, simulation=sim)
    pb = _with_input_model(pb, args.input_model)
    lays = [pb.layout(name) for name in args.layout]
    ref = simulate_reference(pb.rotor, pb.aero, pb.reference, sim, "aero",
                             bodies_per_blade=pb.user_model.bodies_per_blade, layouts=lays)
    assert pb.noise is not None
    for lay in lays:
        _bench_layout(pb, sim, lay, ref, args)


def _measurements(pb, lay, ref):
    ch = sample_sensors(ref, [lay], pb.user_model.bodies_per_blade, pb.noise,
                        np.random.default_rng(pb.noise.seed))
    names = [s.channel_name(b) for b in range(pb.rotor.n_blades) for s in lay.sensors]
    return np.stack([ch[n][1] for n in names], axis=1)


def _with_input_model(pb, spec: str):
    """``pb`` with ``filter.input_model`` ``random_walk`` or ``harmonic[:H]``."""
    kind, _, h = spec.partition(":")
    if kind == "random_walk":
        return pb
    H = int(h) if h else 2
    return dataclasses.replace(pb, filter=dataclasses.replace(
        pb.filter, input_model="harmonic", input_harmonics=H,
        q_input_harmonics=(pb.filter.q_input,) * (H + 1)))


def _with_gain(pb, gain, steady_tolerance=None):
    f = dataclasses.replace(pb.filter, gain=gain)
    if steady_tolerance is not None:
        f = dataclasses.replace(f, steady_tolerance=steady_tolerance)
    return dataclasses.replace(pb, filter=f)


def _controls(pb, ref):
    """The reference run's applied pitch controls in forward flight (None in hover)."""
    return np.asarray(ref.controls, dtype=float) if rotor_out_of_hover(pb.rotor) else None


def _timed(pb, lay, ys, repeat, controls=None):
    """Median wall and CPU seconds of ``repeat`` runs, and the last estimate."""
    walls, cpus = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        est = run_rotor_filter(pb, lay, ys, controls=controls)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return float(np.median(walls)), float(np.median(cpus)), est


def _bench_layout(pb, sim, lay, ref, args) -> None:
    ys = _measurements(pb, lay, ref)
    ctrl = _controls(pb, ref)
    n_steps = sim.n_steps
    all_cpus = _affinity()
    runs = {}
    for gain in args.gain:
        pg = _with_gain(pb, gain, args.steady_tolerance)
        run_rotor_filter(pg, lay, ys[:20], controls=None if ctrl is None else ctrl[:20])
        for label, cpus in (("one core", set(sorted(all_cpus)[:1])), ("all cores", all_cpus)):
            _set_affinity(cpus)
            wall, cpu, est = _timed(pg, lay, ys, args.repeat, ctrl)
            runs[(gain, label)] = (wall, cpu, min(pb.rotor.n_blades, _usable_cores()), est)
        _set_affinity(all_cpus)
    n_x = est.x.shape[2]
    # the input states: the forces, or their harmonic coefficients (filter.input_model)
    n_p = (est.p if est.input_coefficients is None else est.input_coefficients).shape[2]
    fp = filterpy_step_seconds(n_x + n_p, len(lay.sensors))
    table = Table(title=f"rotor filter, {args.config}, layout {lay.name}, input model "
                        f"{args.input_model}, dt = {sim.dt} s, "
                        f"{args.duration} s (median of {args.repeat}; load average "
                        f"{os.getloadavg()[0]:.1f})")
    table.add_column("quantity")
    for gain in args.gain:
        table.add_column(f"gain: {gain}", justify="right")
    table.add_row("blades x (states + inputs) per blade",
                  *[f"{pb.rotor.n_blades} x ({n_x} + {n_p})"] * len(args.gain))
    table.add_row("measurements per blade", *[str(len(lay.sensors))] * len(args.gain))
    for label in ("one core", "all cores"):
        cols = [runs[(g, label)] for g in args.gain]
        table.add_row(f"[bold]{label}[/] ({cols[0][2]} thread(s), one per blade at most)",
                      *[""] * len(cols))
        table.add_row("  real-time factor (simulated s per wall s)",
                      *[f"{n_steps * sim.dt / c[0]:.2f}" for c in cols])
        table.add_row("  wall per step (both blades)", *[f"{1e6 * c[0] / n_steps:,.0f} µs"
                                                        for c in cols])
        table.add_row("  CPU per step (process time)", *[f"{1e6 * c[1] / n_steps:,.0f} µs"
                                                        for c in cols])
    ests = [runs[(g, "one core")][3] for g in args.gain]
    table.add_row("steps on the steady gain", *[f"{100 * e.steady_fraction:.1f} %" for e in ests])
    table.add_row("Newton iterations / Jacobians per blade step",
                  *[f"{e.newton_iterations_per_step:.2f} / {e.jacobians_per_step:.2f}"
                    for e in ests])
    table.add_row("FilterPy predict+update per blade-size step", *[f"{1e6 * fp:,.0f} µs"]
                  * len(ests))
    Console().print(table)


def _bench_scaling(args) -> None:
    """Per-step cost of the rotor filter against the bodies per blade (one core)."""
    from rotorid.config import load_config, to_problem

    _set_affinity(set(sorted(_affinity())[:1]))
    base = load_config(args.config)
    sizes = (4, 8, 16, 32)
    rows = []
    for n_b in sizes:
        cfg = base.model_copy(update={"user_model": base.user_model.model_copy(
            update={"bodies_per_blade": n_b})})
        pb = to_problem(cfg)
        sim = dataclasses.replace(pb.simulation, duration=args.scaling_duration,
                                  gravity_ramp=args.scaling_duration / 2,
                                  aero_ramp=args.scaling_duration / 2)
        pb = dataclasses.replace(pb, simulation=sim)
        lay = pb.layout(args.layout[0])
        ref = simulate_reference(pb.rotor, pb.aero, pb.reference, sim, "aero",
                                 bodies_per_blade=n_b, layouts=[lay])
        ys = _measurements(pb, lay, ref)
        cost = {}
        for gain in args.gain:
            pg = _with_gain(pb, gain, args.steady_tolerance)
            run_rotor_filter(pg, lay, ys[:5])
            wall, cpu, est = _timed(pg, lay, ys, args.repeat)
            cost[gain] = (wall / sim.n_steps, cpu / sim.n_steps)
        n_a = est.x.shape[2] + est.p.shape[2]
        fp = filterpy_step_seconds(n_a, len(lay.sensors), n_steps=max(50, 20000 // n_a))
        rows.append((n_b, n_a, cost, fp, sim.dt, pb.rotor.n_blades))
        print(f"N_b = {n_b}: done", flush=True)
    table = Table(title=f"cost per rotor step against bodies per blade, {args.config}, layout "
                        f"{args.layout[0]}, {args.scaling_duration} s, one core, median of "
                        f"{args.repeat} (load average {os.getloadavg()[0]:.1f})")
    table.add_column("N_b")
    table.add_column("states + inputs per blade", justify="right")
    for gain in args.gain:
        table.add_column(f"{gain}: wall (CPU) per step", justify="right")
        table.add_column(f"{gain}: real-time factor", justify="right")
    table.add_column("FilterPy predict+update x blades", justify="right")
    for n_b, n_a, cost, fp, dt, n_bl in rows:
        cells = []
        for gain in args.gain:
            w, c = cost[gain]
            cells += [f"{1e6 * w:,.0f} ({1e6 * c:,.0f}) µs", f"{dt / w:.2f}"]
        table.add_row(str(n_b), str(n_a), *cells, f"{1e6 * fp * n_bl:,.0f} µs")
    logn = np.log([r[0] for r in rows])
    for gain in args.gain:
        for j, what in ((0, "wall"), (1, "CPU")):
            slope = np.polyfit(logn, np.log([r[2][gain][j] for r in rows]), 1)[0]
            table.add_row(f"exponent ({gain}, {what})", "", *[""] * (2 * len(args.gain)),
                          f"N_b^{slope:.2f}")
    slope_fp = np.polyfit(logn, np.log([r[3] for r in rows]), 1)[0]
    table.add_row("exponent (FilterPy)", "", *[""] * (2 * len(args.gain)), f"N_b^{slope_fp:.2f}")
    Console(width=180).print(table)


if __name__ == "__main__":
    main()
