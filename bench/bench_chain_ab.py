"""Side-by-side CPU cost per rotor step against the bodies per blade (issue 20, chain).

Plain script, asserts nothing. Two modes, so that two versions of the code (e.g. a
``git archive`` of main in another directory, run with ``PYTHONPATH`` set to it) time the
filter on the same measurements:

``.venv/bin/python bench/bench_chain_ab.py --save DIR [--sizes 4 8 16 32]`` runs the
short Exudyn reference of ``--config`` (co-rotating paper rotor) at each size (duration
``--duration`` s, ramps over half of it, as ``bench_estimate.py --scaling``) and saves the
sampled ``--layout`` measurements in ``DIR/nb{N}.npy``.

``taskset -c 0 .venv/bin/python bench/bench_chain_ab.py --load DIR [--repeat 3]`` times
``run_rotor_filter`` (``filter.gain: full``) on them: median process CPU time per rotor
step (both blades; pin it to one core), the wall time beside it, and the model step alone
(``BladeFilterModel``'s compiled ``blade_step`` on the run's states, no covariance: what
the steady gain pays a step). With ``--check DIR2`` it also compares the estimates with
another run's saved ones (``--save-est``).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from rotorid.config import load_config, to_problem
from rotorid.estimation.rotor_filter import run_rotor_filter


def _problem(config: str, n_b: int, duration: float):
    base = load_config(config)
    cfg = base.model_copy(update={"user_model": base.user_model.model_copy(
        update={"bodies_per_blade": n_b})})
    pb = to_problem(cfg)
    sim = dataclasses.replace(pb.simulation, duration=duration, gravity_ramp=duration / 2,
                              aero_ramp=duration / 2)
    return dataclasses.replace(pb, simulation=sim)


def _save(args) -> None:
    from rotorid.reference.exudyn_model import simulate_reference
    from rotorid.reference.sensors import sample_sensors

    out = Path(args.save)
    out.mkdir(parents=True, exist_ok=True)
    for n_b in args.sizes:
        pb = _problem(args.config, n_b, args.duration)
        lay = pb.layout(args.layout)
        ref = simulate_reference(pb.rotor, pb.aero, pb.reference, pb.simulation, "aero",
                                 bodies_per_blade=n_b, layouts=[lay])
        ch = sample_sensors(ref, [lay], n_b, pb.noise, np.random.default_rng(pb.noise.seed))
        names = [s.channel_name(b) for b in range(pb.rotor.n_blades) for s in lay.sensors]
        np.save(out / f"nb{n_b}.npy", np.stack([ch[n][1] for n in names], axis=1))
        print(f"N_b = {n_b}: saved", flush=True)


def _model_step_seconds(pb, lay, est) -> float:
    """CPU seconds of the model step alone per rotor step (all blades): the compiled
    ``blade_step`` (Newton, exact Jacobian, factorisation, ``F_b``, ``G_b``) from each
    posterior state of the run, as ``BladeFilterModel.step`` calls it (no predictor, no
    whole-``F`` assembly), the Python call overhead included."""
    from rotorid.estimation import _rotor_kernels as rk
    from rotorid.estimation.rotor_filter import BladeFilterModel
    from rotorid.multibody.integrator import Excitation
    from rotorid.multibody.system import build_user_model

    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    n_t = est.x.shape[0]
    total = 0.0
    for b in range(pb.rotor.n_blades):
        m = BladeFilterModel(um, b, lay.sensors, pb.simulation.dt, exc)
        n, half = m.n_x, m.n_x // 2
        z = np.empty(n)
        Phi = np.empty((half, n))
        Gb = np.empty((half, m.n_p))
        P_body = np.zeros(um.n_bodies)
        c0 = time.process_time()
        for k in range(n_t - 1):
            t_new, psi_new, om_new = m._time(k + 1)
            h = t_new - m._time(k)[0]
            P_body[m._input_bodies] = est.p[k, b]
            rk.blade_step(
                np.ascontiguousarray(est.x[k, b]), P_body, t_new, h, psi_new, 9.81, om_new,
                *m._consts[1:], m._tol, m._max_iter, m._blocks, m._ref, z, Phi, Gb,
                np.zeros(half), False, np.zeros(n), np.zeros(m.n_p), 0.0, np.zeros(n), False,
                np.zeros((1, 1)), np.zeros((1, 1)), np.zeros(1), 0.0, False, 0.0)
        total += time.process_time() - c0
    return total / (n_t - 1)


def _load(args) -> None:
    src = Path(args.load)
    for n_b in args.sizes:
        f = src / f"nb{n_b}.npy"
        if not f.exists():
            continue
        ys = np.load(f)
        pb = _problem(args.config, n_b, args.duration)
        pb = dataclasses.replace(pb, filter=dataclasses.replace(pb.filter, gain="full"))
        lay = pb.layout(args.layout)
        run_rotor_filter(pb, lay, ys[:5])  # compile / warm
        walls, cpus = [], []
        for _ in range(args.repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            est = run_rotor_filter(pb, lay, ys)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        n = pb.simulation.n_steps
        line = (f"N_b = {n_b:2d}: full filter CPU {1e6 * np.median(cpus) / n:9.0f} us "
                f"(runs {', '.join(f'{1e6 * c / n:.0f}' for c in cpus)}; wall "
                f"{1e6 * np.median(walls) / n:.0f}) per rotor step")
        if args.model_step:
            line += f"; model step (Python-driven) {1e6 * _model_step_seconds(pb, lay, est):.0f} us"
        print(line + f"  [load {os.getloadavg()[0]:.1f}]", flush=True)
        if args.save_est:
            Path(args.save_est).mkdir(parents=True, exist_ok=True)
            np.savez(Path(args.save_est) / f"nb{n_b}.npz", x=est.x, p=est.p,
                     Pdiag=est.P_diag)
        if args.check:
            # x without the Euler-parameter multipliers (the state's last N_b entries per
            # blade: Newton-tolerance noise about zero), each component to its own range
            ref = np.load(Path(args.check) / f"nb{n_b}.npz")
            keep = slice(0, est.x.shape[2] - n_b)
            for key, val, old in (("x (no mu)", est.x[..., keep], ref["x"][..., keep]),
                                  ("p", est.p, ref["p"]), ("Pdiag", est.P_diag, ref["Pdiag"])):
                scale = np.abs(old).max(axis=0, keepdims=True) + 1e-300
                print(f"    {key}: max |new - old| / max |old| (per component) = "
                      f"{np.max(np.abs(val - old) / scale):.2e}")
            mu_new, mu_old = est.x[..., -n_b:], ref["x"][..., -n_b:]
            print(f"    mu: max |new - old| = {np.abs(mu_new - mu_old).max():.1e} "
                  f"(max |mu| {np.abs(mu_old).max():.1e})", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/paper_corotating.yaml")
    ap.add_argument("--layout", default="table3")
    ap.add_argument("--sizes", type=int, nargs="+", default=[4, 8, 16, 32])
    ap.add_argument("--duration", type=float, default=0.2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--save")
    ap.add_argument("--load")
    ap.add_argument("--save-est")
    ap.add_argument("--check")
    ap.add_argument("--model-step", action="store_true")
    args = ap.parse_args()
    if args.save:
        _save(args)
    if args.load:
        _load(args)


if __name__ == "__main__":
    main()
