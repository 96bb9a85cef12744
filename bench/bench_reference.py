"""Wall time and convergence figures of the Exudyn reference models.

Usage::

    python bench/bench_reference.py                 # timings, paper case, 4 s per case
    python bench/bench_reference.py --duration 12   # the paper's full 12 s
    python bench/bench_reference.py --nodes         # steady tip vs beam nodes (5, 9, 17)
    python bench/bench_reference.py --nodes-per-blade 25   # timings at another mesh
    python bench/bench_reference.py --dt            # steady state at dt and dt / 2
    python bench/bench_reference.py --segment       # also time the finite-segment model
    python bench/bench_reference.py --sensors       # mesh adapted to gauges and accelerometers
    python bench/bench_reference.py --transient     # start-up transient seen by accelerometers
    python bench/bench_reference.py --gauge-length  # gauge signals vs the gauge element length
    python bench/bench_reference.py --prestressed   # any of the above, centrifugally prestressed
    python bench/bench_reference.py --config configs/forward.yaml   # forward flight, trim

Prints figures only; nothing is asserted and nothing is written.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from rotorid.config import load_problem, repo_root
from rotorid.reference.exudyn_model import simulate_reference
from rotorid.reference.segment_model import simulate_segment_reference
from rotorid.spec import LayoutSpec, SensorSpec

#: Radial stations (r/R) of the issue-12 example layout: flap gauges, lag gauges, normal and
#: chordwise accelerometers.
FLAP_GAUGES, LAG_GAUGES, ACCELEROMETERS = (0.2, 0.4, 0.6, 0.8), (0.3, 0.6), (0.7, 0.9)


def gauges_accel_layout(radius: float) -> LayoutSpec:
    """Flap strain at 4 stations, lag strain at 2, normal and chordwise accelerometers at 2."""
    sensors = [SensorSpec(None, "strain", "flap", "local", radius=f * radius, gauge_offset=0.03)
               for f in FLAP_GAUGES]
    sensors += [SensorSpec(None, "strain", "lag", "local", radius=f * radius, gauge_offset=0.03)
                for f in LAG_GAUGES]
    sensors += [SensorSpec(None, "acceleration", d, "local", radius=f * radius)
                for f in ACCELEROMETERS for d in ("normal", "chordwise")]
    return LayoutSpec("gauges_accel", tuple(sensors))


def _last_rev(res, omega):
    return res.time >= res.time[-1] - 2.0 * np.pi / omega


def _steady(res, omega):
    last = _last_rev(res, omega)
    tip = res.position_rotating[last, 0, -1].mean(axis=0)
    hinges = res.hinge_angles[last, 0].mean(axis=0)
    return tip, hinges, res.thrust[last].mean(), res.lambda_i[last].mean()


def _transient(p) -> None:
    """Spread of the tip's specific force and of axial strains after the sudden spin-up."""
    from rotorid.reference.sensors import station_signal

    rotor = dataclasses.replace(p.rotor, n_blades=1)
    sim = dataclasses.replace(p.simulation, duration=3.0)
    windows = (0.1, 0.5, 1.0, 2.0, 2.9)
    for pre in (False, True):
        ref = dataclasses.replace(p.reference, prestressed_start=pre)
        res = simulate_reference(rotor, p.aero, ref, sim, "gravity")
        print(f"one blade, gravity case, {sim.duration:g} s, prestressed_start = {pre}: "
              f"std in 0.1 s windows from t0 = {', '.join(map(str, windows))} s")

        def spread(x):
            return ", ".join(f"{x[(res.time >= t0) & (res.time < t0 + 0.1)].std():.3g}"
                             for t0 in windows)

        for d in ("spanwise", "chordwise", "normal"):
            f = station_signal(res, SensorSpec(None, "acceleration", d, "local",
                                               radius=rotor.radius))[:, 0]
            print(f"  tip accelerometer {d:9s} (m/s2): {spread(f)}")
        for e in (0, res.element_s.size // 2):
            eps = res.axial_strain[:, 0, e]
            print(f"  axial strain at s = {res.element_s[e]:.3g} m (mean {eps[-100:].mean():.3g}):"
                  f" {spread(eps)}")


def _gauge_length(p, sim) -> None:
    """Last-revolution means of the gauges_accel channels for three gauge element lengths."""
    import rotorid.reference.mesh as mesh
    from rotorid.reference.sensors import station_signal

    layout = gauges_accel_layout(p.rotor.radius)
    default = mesh.GAUGE_HALF_LENGTH
    print(f"aero case, {sim.duration:g} s, blade 0, last-revolution means")
    try:
        for frac in (1.0 / 8.0, 1.0 / 16.0, 1.0 / 32.0):
            mesh.GAUGE_HALF_LENGTH = frac
            res = simulate_reference(p.rotor, p.aero, p.reference, sim, "aero", layouts=[layout])
            last = _last_rev(res, p.rotor.omega)
            values = []
            for s in layout.sensors:
                sig = station_signal(res, s)[last, 0].mean()
                values.append(f"{s.quantity[:5]} {s.direction[:4]} r{s.radius:.3g} {sig:.5g}")
            print(f"gauge element h * {2 * frac:.4g} ({res.node_s.size} nodes, wall "
                  f"{res.wall_time:.0f} s): " + "; ".join(values))
    finally:
        mesh.GAUGE_HALF_LENGTH = default


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(repo_root() / "configs" / "paper.yaml"))
    ap.add_argument("--duration", type=float, default=4.0, help="simulated seconds per run")
    ap.add_argument("--nodes", action="store_true", help="node convergence 5, 9, 17")
    ap.add_argument("--dt", action="store_true", help="time-step convergence dt, dt/2")
    ap.add_argument("--segment", action="store_true", help="time the finite-segment model")
    ap.add_argument("--sensors", action="store_true",
                    help="steady state on the mesh adapted to the gauges_accel example layout")
    ap.add_argument("--transient", action="store_true",
                    help="tip accelerometers of one blade, gravity case, 3 s: spread per window")
    ap.add_argument("--gauge-length", action="store_true",
                    help="steady gauge_accel signals with gauge elements of h/8, h/16, h/32")
    ap.add_argument("--prestressed", action="store_true",
                    help="reference_model.prestressed_start = true for every run")
    ap.add_argument("--nodes-per-blade", type=int, default=None,
                    help="override reference_model.nodes_per_blade (e.g. 25, the default)")
    args = ap.parse_args()

    p = load_problem(args.config)
    if args.nodes_per_blade is not None:
        p = dataclasses.replace(p, reference=dataclasses.replace(
            p.reference, nodes_per_blade=args.nodes_per_blade))
    if args.prestressed:
        p = dataclasses.replace(p, reference=dataclasses.replace(p.reference,
                                                                 prestressed_start=True))
    if args.transient:
        _transient(p)
        return
    if args.gauge_length:
        _gauge_length(p, dataclasses.replace(p.simulation, duration=args.duration))
        return
    sim = dataclasses.replace(p.simulation, duration=args.duration)
    omega = p.rotor.omega
    print(f"case {args.config}: {p.rotor.n_blades} blades, {p.reference.nodes_per_blade} nodes, "
          f"dt = {sim.dt:g} s, {sim.duration:g} s simulated per run")
    for case in ("gravity", "aero"):
        cpu0 = time.process_time()
        res = simulate_reference(p.rotor, p.aero, p.reference, sim, case)
        cpu = time.process_time() - cpu0  # the run's CPU time: a figure a loaded machine keeps
        tip, hinges, thrust, lam = _steady(res, omega)
        print(f"beam    {case:8s} wall {res.wall_time:7.2f} s = "
              f"{res.wall_time / sim.duration:5.2f} s per simulated s (CPU "
              f"{cpu / sim.duration:5.2f} s per simulated s); steady tip (i1,i2,i3) "
              f"{np.array2string(tip, precision=5)} m, lag/flap "
              f"{np.array2string(hinges[:2], precision=5)} rad, T {thrust:.2f} N, "
              f"lambda_i {lam:.5f}")
        if args.segment:
            seg = simulate_segment_reference(p.rotor, p.aero, sim, p.user_model.bodies_per_blade,
                                             case,
                                             structural_damping=p.user_model.structural_damping)
            last = _last_rev(seg, omega)
            print(f"segment {case:8s} wall {seg.wall_time:7.2f} s = "
                  f"{seg.wall_time / sim.duration:5.2f} s per simulated s; steady tip "
                  f"{np.array2string(seg.tip_position_rotating[last, 0].mean(axis=0), precision=5)}"
                  f" m, lag/flap "
                  f"{np.array2string(seg.hinge_angles[last, 0, :2].mean(axis=0), precision=5)}"
                  f" rad, T {seg.thrust[last].mean():.2f} N")
    if args.sensors:
        layout = gauges_accel_layout(p.rotor.radius)
        for case in ("gravity", "aero"):
            res = simulate_reference(p.rotor, p.aero, p.reference, sim, case, layouts=[layout])
            tip, hinges, thrust, lam = _steady(res, omega)
            print(f"sensor mesh ({res.node_s.size} nodes) {case:8s} wall {res.wall_time:7.2f} s; "
                  f"steady tip {np.array2string(tip, precision=6)} m, lag/flap "
                  f"{np.array2string(hinges[:2], precision=6)} rad, T {thrust:.3f} N, "
                  f"lambda_i {lam:.6f}")
    if args.nodes:
        for case in ("gravity", "aero"):
            for n in (5, 9, 17):
                ref = dataclasses.replace(p.reference, nodes_per_blade=n)
                res = simulate_reference(p.rotor, p.aero, ref, sim, case)
                tip, hinges, thrust, _ = _steady(res, omega)
                print(f"nodes {n:2d} {case:8s} steady tip {np.array2string(tip, precision=6)} m, "
                      f"lag/flap {np.array2string(hinges[:2], precision=6)} rad, "
                      f"T {thrust:.3f} N, wall {res.wall_time:.1f} s")
    if args.dt:
        for case in ("gravity", "aero"):
            for dt in (sim.dt, 0.5 * sim.dt):
                res = simulate_reference(p.rotor, p.aero, p.reference,
                                         dataclasses.replace(sim, dt=dt), case)
                tip, hinges, thrust, _ = _steady(res, omega)
                print(f"dt {dt:.1e} {case:8s} steady tip {np.array2string(tip, precision=7)} m, "
                      f"lag/flap {np.array2string(hinges[:2], precision=7)} rad, "
                      f"T {thrust:.4f} N, wall {res.wall_time:.1f} s")


if __name__ == "__main__":
    main()
