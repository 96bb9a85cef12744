"""Long-run health of the filter: P stays symmetric positive definite and the constraint
residual stays below 1e-9 over very many steps of the smoke rotor.

Plain script, prints figures; no assertions. Run with::

    .venv/bin/python bench/bench_long_run.py --steps 1000000

The measurements are the smoke reference's true sensor signals of its last revolution
(steady hover, 60 rpm: periodic with one revolution = 1000 steps), repeated in phase for
as many steps as asked, plus fresh Gaussian noise of the config's standard deviations
(seed 19). The smoke reference is not quite periodic at t = 3 s (its lag angle still
drifts: 44 mm of in-plane position per revolution at elem4), so the repeated signal jumps
once per revolution: a harsher test than a steady rotor, and the NIS is higher than a
filter matched to its data would show.
Blade 0 of layout ``table3`` is filtered with constant memory (no history is kept):

- ``--engine compiled`` (default): the pipeline's compiled loop
  (``_rotor_kernels.filter_steps``) in stretches of one revolution (1000 steps, so the
  azimuth restarts in phase), redone in Python for a step it stops at, as
  ``run_rotor_filter`` does. ``P`` is checked at the end of every stretch (Cholesky,
  symmetry, smallest eigenvalue of the correlation-scaled ``D^-1/2 P D^-1/2``); its
  diagonal and the constraint residual at every step.
- ``--engine python``: the step functions of :mod:`rotorid.estimation.akf` (``predict``,
  ``update``, the model's ``project``); ``P`` checked by Cholesky at every step.

The constraint residual is ``max_i | |p_i|^2 - 1 |`` over the Euler parameters of every
body (the position-level constraints the filter projects onto). Prints one line per
tenth of the run and a summary; ``--plot`` writes the figure
(``docs/figures/long_run_health.png``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rotorid import artefacts
from rotorid.config import load_problem
from rotorid.estimation.akf import FilterState, predict, update
from rotorid.estimation.rotor_filter import BladeFilterModel, _covariances
from rotorid.multibody.integrator import Excitation
from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state
from rotorid.stages.reference import SCHEMA_VERSION

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.yaml"


def reference_signals(workdir: Path) -> tuple[list[str], np.ndarray]:
    """True sensor channels of the smoke reference, made in ``workdir`` if absent."""
    ref = workdir / "reference.h5"
    if not ref.exists():
        subprocess.run([sys.executable, "-m", "rotorid.cli", "simulate-reference", "--config",
                        str(SMOKE), "--workdir", str(workdir), "--quiet"], check=True, cwd=ROOT)
    d = artefacts.read_datasets(ref, "simulate-reference", SCHEMA_VERSION,
                                ["sensors/names", "sensors/true"])
    return [str(n) for n in d["sensors/names"]], d["sensors/true"]


def _run_python(args, model, st, Qd, Rd, signal, n_y):
    """The akf step functions; P checked by Cholesky at every step."""
    trace: list[tuple[int, float, float, float, float]] = []
    nis_sum, nis_n, asym_w, cons_w = 0.0, 0, 0.0, 0.0
    t0 = time.perf_counter()
    for k in range(args.steps):
        st = predict(st, model, Qd, k)
        st, dg = update(st, signal(k + 1), model, Rd, k + 1)
        st = FilterState(model.project(st.x), st.p, st.P)
        P = st.P
        np.linalg.cholesky(P)  # raises LinAlgError unless P is positive definite
        asym_w = max(asym_w, float(np.max(np.abs(P - P.T)) / np.max(np.abs(P))))
        qp = st.x[model.quat_index]
        cons_w = max(cons_w, float(np.max(np.abs((qp * qp).sum(-1) - 1.0))))
        if np.isfinite(dg.nis):
            nis_sum, nis_n = nis_sum + dg.nis, nis_n + 1
        if (k + 1) % args.eig_every == 0:
            trace.append((k + 1, _min_corr_eig(P), asym_w, cons_w, nis_sum / max(nis_n, 1)))
            nis_sum, nis_n, asym_w, cons_w = 0.0, 0, 0.0, 0.0
            _progress(args, trace, t0, n_y)
    return trace, st, 0


def _min_corr_eig(P: np.ndarray) -> float:
    d = 1.0 / np.sqrt(np.diag(P))
    return float(np.linalg.eigvalsh(P * d[:, None] * d[None, :])[0])


def _progress(args, trace, t0, n_y) -> None:
    k = trace[-1][0]
    if k % max(args.eig_every, args.steps // 10 // args.eig_every * args.eig_every) == 0:
        a = np.array(trace)
        print(f"  step {k:>8d}  {time.perf_counter() - t0:7.1f} s  min eig(corr P) "
              f"{a[:, 1].min():.3e}  max asym {a[:, 2].max():.1e}  max constraint "
              f"{a[:, 3].max():.1e}  NIS {a[-1, 4]:.2f} (n_y = {n_y})", flush=True)


def _run_compiled(args, pb, lay, um, model, st, Qd, P0, Rd, signal, n_y, per_rev):
    """The compiled loop in stretches of ``eig_every`` steps (a whole number of turns)."""
    from rotorid.estimation import _rotor_kernels as rk
    from rotorid.estimation.rotor_filter import TimeBase, _steady_tables
    from rotorid.estimation.smoother import Replay
    from rotorid.spec import c1_ramp

    if args.eig_every % per_rev:
        raise SystemExit(f"--eig-every must be a multiple of {per_rev} (one revolution)")
    W, dt = args.eig_every, pb.simulation.dt
    n_x, n_p, n_s, n_b = model.n_x, model.n_p, n_y, um.n_bodies
    ov = um.n_q + um.n_hinges + 6 * np.arange(n_b)
    vidx = (ov[:, None] + np.arange(3)).ravel()
    X = np.empty((W + 1, 1, n_x))
    Pp = np.empty((W + 1, 1, n_p))
    Pdiag = np.empty((W + 1, 1, n_x + n_p))
    Pin = np.empty((W + 1, 1, n_p, n_p))
    Vc = np.empty((W + 1, 1, 2 * n_b, 2 * n_b))  # rotating-frame velocity covariance
    ypred, innov, nis = np.empty((W + 1, n_s)), np.empty((W + 1, n_s)), np.empty(W + 1)
    P = np.ascontiguousarray(st.P)
    X[0, 0], Pp[0, 0] = st.x, st.p
    status = np.zeros(2, dtype=np.int64)
    blocks_save, ref_save = np.empty_like(model._blocks), np.empty_like(model._ref)
    c = model._consts
    tab = _steady_tables(pb, lay.sensors, np.arange(n_s), model.table_all.kinds.shape[0],
                         n_x + n_p, TimeBase.uniform(pb.rotor.omega, dt, W + 1), P0)
    gain_err = np.full(W + 1, np.nan)
    rec = Replay.disabled()
    om = np.full(W + 1, float(pb.rotor.omega))
    g_x, ctrl = np.zeros(W + 1), np.zeros((W + 1, 3))  # hover: no shaft tilt, no cyclic
    trace: list[tuple[int, float, float, float, float]] = []
    fallbacks = 0
    t0 = time.perf_counter()
    for w0 in range(0, args.steps, W):
        ys = np.vstack([np.full(n_s, np.nan)] + [signal(w0 + i) for i in range(1, W + 1)])
        g_eff = um.rotor.gravity * c1_ramp(w0 * dt + np.arange(W + 1) * dt,
                                           pb.simulation.gravity_ramp)
        tt = (w0 + np.arange(W + 1)) * dt
        psi = pb.rotor.omega * tt
        k = 0
        while k < W:
            # the call of rotor_filter.run_rotor_filter's run_blade (blade 0 of 2)
            rk.filter_steps(k, W, ys, X, Pp, Pdiag, Pin, Vc, ypred, innov, nis, P, status,
                            blocks_save, ref_save, 0, 2, tt, psi, om, *c[1:4], g_eff,
                            *c[4:], model._tol, model._max_iter, model._blocks, model._ref,
                            Qd, Rd, model.table_all.kinds, model.table_all.ints,
                            model.table_all.floats, pb.filter.dummy_std, model.quat_index,
                            vidx, *tab, gain_err, rec.k0, rec.z, rec.Pf, rec.Pm, rec.F,
                            rec.G, g_x, ctrl, False)
            if status[0] == rk.STOP_NONE:
                break
            k = int(status[1])  # redo step k in Python (as run_rotor_filter does)
            model._blocks[...], model._ref[...] = blocks_save, ref_save
            s_ = FilterState(X[k, 0].copy(), Pp[k, 0].copy(), P.copy())
            s_ = predict(s_, model, Qd, w0 + k)
            s_, dg = update(s_, ys[k + 1], model, Rd, w0 + k + 1)
            s_ = FilterState(model.project(s_.x), s_.p, s_.P)
            X[k + 1, 0], Pp[k + 1, 0], P[...] = s_.x, s_.p, s_.P
            nis[k + 1] = dg.nis
            fallbacks += 1
            k += 1
        np.linalg.cholesky(P)  # raises LinAlgError unless P is positive definite
        if np.any(Pdiag[1:, 0] <= 0.0):
            raise SystemExit(f"a covariance diagonal <= 0 in steps {w0}..{w0 + W}")
        qp = X[1:, 0][:, model.quat_index]
        cons = float(np.max(np.abs((qp * qp).sum(-1) - 1.0)))
        asym = float(np.max(np.abs(P - P.T)) / np.max(np.abs(P)))
        trace.append((w0 + W, _min_corr_eig(P), asym, cons, float(np.nanmean(nis[1:]))))
        X[0], Pp[0] = X[W], Pp[W]
        _progress(args, trace, t0, n_y)
    return trace, FilterState(X[0, 0].copy(), Pp[0, 0].copy(), P.copy()), fallbacks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--layout", default="table3")
    ap.add_argument("--eig-every", type=int, default=1000,
                    help="steps per stretch of the compiled engine / per eigenvalue check")
    ap.add_argument("--engine", choices=("compiled", "python"), default="compiled")
    ap.add_argument("--workdir", type=Path, default=None,
                    help="work directory holding the smoke reference.h5 (default: a temporary one)")
    ap.add_argument("--plot", type=Path, default=None, help="write the figure here (PNG)")
    args = ap.parse_args()

    pb = load_problem(SMOKE)
    lay = pb.layout(args.layout)
    wd = args.workdir or Path(tempfile.mkdtemp(prefix="rotorid-longrun-"))
    names, true = reference_signals(wd)
    cols = [names.index(s.channel_name(0)) for s in lay.sensors]
    per_rev = int(round(2.0 * np.pi / pb.rotor.omega / pb.simulation.dt))
    n_ref = true.shape[0]
    # the last whole revolution, repeated in phase: sample j = start + (k mod per_rev)
    start = (n_ref - 1 - per_rev) // per_rev * per_rev
    true = true[:, cols]
    std = np.array([pb.noise.std(s.quantity) for s in lay.sensors])
    rng = np.random.default_rng(19)

    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    model = BladeFilterModel(um, 0, lay.sensors, pb.simulation.dt, exc)
    n_x, n_p = um.n_blade_state, um.n_inputs_per_blade
    Qd, P0, Rd = _covariances(pb, n_x, n_p, um.n_q, um.n_q + um.n_v, len(lay.sensors),
                              lay.sensors)
    z0 = initial_state(um)[blade_state_slices(um)[0]]
    st = FilterState(z0.copy(), np.full(n_p, pb.filter.initial_input), P0.copy())

    def signal(k: int) -> np.ndarray:
        """Noisy measurement at step k."""
        j = k if k < n_ref else start + k % per_rev
        return true[j] + std * rng.standard_normal(std.size)

    print(f"long run: {args.steps} steps of blade 0, layout {args.layout}, smoke rotor, "
          f"dt {pb.simulation.dt} s, engine {args.engine}")
    t0 = time.perf_counter()
    if args.engine == "python":
        trace, st, fallbacks = _run_python(args, model, st, Qd, Rd, signal, len(lay.sensors))
    else:
        trace, st, fallbacks = _run_compiled(args, pb, lay, um, model, st, Qd, P0, Rd, signal,
                                             len(lay.sensors), per_rev)
    wall = time.perf_counter() - t0
    a = np.array(trace)
    min_eig, worst_asym, worst_constraint = a[:, 1].min(), a[:, 2].max(), a[:, 3].max()
    where = ("every step" if args.engine == "python" else
             f"the end of every {args.eig_every} steps (its diagonal > 0 at every step)")
    print(f"done: {args.steps} steps in {wall:.0f} s ({1e6 * wall / args.steps:.0f} us/step); "
          f"P positive definite (Cholesky) at {where}; smallest eigenvalue of the "
          f"correlation-scaled P {min_eig:.3e}; max |P - P^T| / max |P| {worst_asym:.1e}; "
          f"max constraint residual {worst_constraint:.1e} (bound 1e-9); "
          f"mean NIS {a[:, 4].mean():.2f} (n_y = {len(lay.sensors)}); "
          f"steps redone in Python {fallbacks}; "
          f"final inputs {np.array2string(st.p, precision=1)} N")
    if args.plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
        ax[0].semilogy(a[:, 0], a[:, 1])
        ax[0].set_ylabel("min eig of\ncorr-scaled P")
        ax[1].semilogy(a[:, 0], np.maximum(a[:, 3], 1e-17), label="constraint residual")
        ax[1].semilogy(a[:, 0], np.maximum(a[:, 2], 1e-17), label="|P - P^T| / max|P|")
        ax[1].axhline(1e-9, color="k", lw=0.8, ls="--", label="1e-9")
        ax[1].legend(fontsize=7)
        ax[2].plot(a[:, 0], a[:, 4])
        ax[2].axhline(len(lay.sensors), color="k", lw=0.8, ls="--")
        ax[2].set_ylabel(f"mean NIS per\n{args.eig_every} steps")
        ax[2].set_xlabel("filter step (dt = 1 ms)")
        fig.suptitle(f"Filter health over {args.steps} steps (smoke rotor, {args.layout}, "
                     "blade 0)", fontsize=9)
        fig.tight_layout()
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.plot, dpi=90)
        print(f"figure: {args.plot}")


if __name__ == "__main__":
    main()
