"""How far ``filter.gain: steady`` is from the full filter, and what it costs (issue 20).

Plain script: prints one line per layout and tolerance, asserts nothing. Run
``.venv/bin/python bench/bench_steady_fidelity.py [--config configs/paper_corotating.yaml]
[--layout gauges_accel table3] [--tolerance 0.1 0.3] [--duration 12]
[--engage converged settled] [--seeds 1 2 3]`` (``--engage``: ``rotor_filter.STEADY_ENGAGE``, wait for
the full covariance to reach the Riccati solution or engage with ``P := P_inf`` once the
operating point has settled). The measurements
come from an Exudyn reference run of the config (its time is not counted; seed of the
config's noise). Per line: CPU time of the steady and of the full run (process time,
whole ``run_rotor_filter``), the fraction of blade steps on the Riccati table, check
steps and failed checks, and the largest differences from the full filter over the
record: estimates in the full filter's posterior standard deviations (all states, the
lag angle, the inputs), reported variances (relative: all states, the inputs, the
diagonal of the lift's rotating velocity covariance); then the RMS errors of the lag
angle and of the inputs against the reference over the record's second half, steady
and full (the truth is read here, in the bench, never by the filter). See docs/filter.md,
"Steady-state gain".
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from rotorid.config import load_problem
from rotorid.estimation import rotor_filter as rf
from rotorid.estimation.rotor_filter import run_rotor_filter
from rotorid.multibody.system import build_user_model
from rotorid.reference.exudyn_model import simulate_reference
from rotorid.reference.sensors import sample_sensors


def _run(pb, lay, ys, gain, tol=None):
    f = dataclasses.replace(pb.filter, gain=gain)
    if tol is not None:
        f = dataclasses.replace(f, steady_tolerance=tol)
    p2 = dataclasses.replace(pb, filter=f)
    c0 = time.process_time()
    est = run_rotor_filter(p2, lay, ys)
    return est, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--config", default="configs/paper_corotating.yaml")
    ap.add_argument("--layout", nargs="+", default=["gauges_accel", "table3"])
    ap.add_argument("--tolerance", nargs="+", type=float, default=[0.1, 0.3])
    ap.add_argument("--duration", type=float, default=None, help="s (default the config's)")
    ap.add_argument("--engage", nargs="+", choices=["converged", "settled"],
                    default=["converged"],
                    help="rotor_filter.STEADY_ENGAGE: also wait for the full covariance to "
                         "reach the Riccati solution, or engage with P := P_inf once settled")
    ap.add_argument("--seeds", nargs="+", type=int, default=None,
                    help="noise seeds of the measurements (default the config's)")
    args = ap.parse_args()
    pb = load_problem(args.config)
    sim = pb.simulation
    if args.duration is not None:
        sim = dataclasses.replace(sim, duration=args.duration,
                                  gravity_ramp=min(sim.gravity_ramp, args.duration / 2),
                                  aero_ramp=min(sim.aero_ramp, args.duration / 2))
    pb = dataclasses.replace(pb, simulation=sim)
    lays = [pb.layout(n) for n in args.layout]
    ref = simulate_reference(pb.rotor, pb.aero, pb.reference, sim, "aero",
                             bodies_per_blade=pb.user_model.bodies_per_blade, layouts=lays)
    assert pb.noise is not None
    seeds = args.seeds if args.seeds else [pb.noise.seed]
    for lay, seed in [(lay, seed) for lay in lays for seed in seeds]:
        print(f"{lay.name}, noise seed {seed}:", flush=True)
        ch = sample_sensors(ref, [lay], pb.user_model.bodies_per_blade, pb.noise,
                            np.random.default_rng(seed))
        names = [s.channel_name(b) for b in range(pb.rotor.n_blades) for s in lay.sensors]
        ys = np.stack([ch[n][1] for n in names], axis=1)
        run_rotor_filter(pb, lay, ys[:30])  # JIT warm-up
        full, c_full = _run(pb, lay, ys, "full")
        n_x = full.x.shape[2]
        sd = np.sqrt(full.P_diag)

        def vdiag(e):
            return np.diagonal(e.velocity_cov_rotating, axis1=-2, axis2=-1)[1:]

        um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs)
        late = ref.time >= 0.5 * sim.duration  # the settled half of the record

        def truth_error(e):
            """RMS errors against the reference over the settled half: lag angle (rad;
            the estimate's first state, the reference's lead-positive lag) and inputs
            (N, the reference's lift over each input body's span)."""
            lag = e.x[late][..., 0] - ref.hinge_angles[late][..., 0]
            dp = e.p[late] - ref.body_lift[late][..., np.asarray(um.input_bodies)]
            return float(np.sqrt(np.mean(lag**2))), float(np.sqrt(np.mean(dp**2)))

        tl_f, tp_f = truth_error(full)
        print(f"{lay.name}: full filter against the reference (settled half): lag angle "
              f"RMS {np.degrees(tl_f):.3g} deg, inputs RMS {tp_f:.3g} N", flush=True)
        for engage, tol in [(e, t) for e in args.engage for t in args.tolerance]:
            rf.STEADY_ENGAGE = engage
            st, c_st = _run(pb, lay, ys, "steady", tol)
            dx = np.abs(st.x - full.x) / sd[..., :n_x]
            dp = np.abs(st.p - full.p) / sd[..., n_x:]
            rv = np.abs(st.P_diag / full.P_diag - 1.0)
            print(f"{args.config} {lay.name} {sim.duration:g} s {engage} tol {tol:g}: CPU {c_st:.2f} s "
                  f"(full {c_full:.2f} s), on table {100 * st.steady_fraction:.1f} %, "
                  f"checks {st.steady_checks} / failed {st.steady_failed_checks} | "
                  f"dx/sd {dx.max():.3g} (lag angle {dx[..., 0].max():.3g}), inputs "
                  f"{dp.max():.3g} | variances {rv.max():.3g}, inputs {rv[..., n_x:].max():.3g}"
                  f", lift velocity cov. {np.abs(vdiag(st) / vdiag(full) - 1).max():.3g}",
                  flush=True)
            tl, tp = truth_error(st)
            print(f"    against the reference (settled half): lag angle RMS "
                  f"{np.degrees(tl):.3g} deg (full {np.degrees(tl_f):.3g}), inputs RMS "
                  f"{tp:.3g} N (full {tp_f:.3g})", flush=True)


if __name__ == "__main__":
    main()
