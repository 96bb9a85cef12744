"""Where a full filter step's time goes, kernel by kernel (issue 20, ``filter.gain: full``).

Plain script: prints a table per case, asserts nothing (but checks that its instrumented
loop reproduces the library's results bit for bit). Run
``.venv/bin/python bench/bench_filter_profile.py [--duration 1.0] [--cases table3
gauges_accel nb16]`` (pin it: ``taskset -c 1``).

How it measures: ``run_rotor_filter`` runs as usual, but its compiled stretch of steps
(``_rotor_kernels.filter_steps``) is swapped for :func:`profiled_steps` below, the same
sequence of kernel calls of the full-gain path (no steady table, no smoother records)
with the CPU's time-stamp counter read between them. The table gives each part's share
of the counted cycles, times the run's process CPU time per step (the machine is shared:
the counter runs on while the process is preempted, so the shares, not the cycles, are
what is kept). The split of the model step (residuals, exact Jacobian, block
factorisation, ``F_b``/``G_b``) comes from those kernels timed alone in a compiled loop on
the run's last state, times their counts per step. A second, ordinary run checks that
the instrumented loop gave the same estimates (bit for bit).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from rich.console import Console
from rich.table import Table

from rotorid.config import load_config, load_problem, to_problem
from rotorid.estimation import _rotor_kernels as rk
from rotorid.estimation import rotor_filter as rf
from rotorid.multibody.jacobian import blade_jacobian
from rotorid.multibody.sensors import measure_with_dynamics
from rotorid.multibody.stepper import rotate_blade_vector, set_pitch_controls
from rotorid.multibody.system import blade_residual_only
from rotorid.reference.exudyn_model import simulate_reference
from rotorid.reference.sensors import sample_sensors

PARTS = ("outside the compiled loop (Python)", "per-call setup", "step bookkeeping", "model step (blade_step)",
         "covariance prediction (propagate_structured)", "measurement (measure_with_dynamics)",
         "H packing", "update (symmetric or Joseph form)", "projection + records")


@intrinsic
def _rdtsc(typingctx):
    sig = types.uint64()

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(64), [])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.readcyclecounter")
        return builder.call(fn, [])

    return sig, codegen


@njit(cache=True)
def _now():  # pragma: no cover
    return _rdtsc()


def _tsc_hz() -> float:
    """Counter ticks per second (against ``perf_counter`` over 0.2 s)."""
    _now()
    t0, c0 = time.perf_counter(), _now()
    time.sleep(0.2)
    return (_now() - c0) / (time.perf_counter() - t0)


@njit(cache=True, nogil=True)
def profiled_steps(k0, k1, ys, X, Pp, Pdiag, Pin, Vc, ypred, innov, nis, P, status,
                   blocks_save, ref_save, blade, n_blades, tt, psi_hub, om, w, a0, a1, g_eff,
                   nh, mass, inertia, c_in, c_out, kst, beta, chain_par, hinge_damp, c_ac,
                   input_bodies, E, tol, max_iter, blocks, ref, Qd, Rd, kinds, sints,
                   sfloats, dummy_std, quat, vidx, symmetric, g_x, ctrl, use_ctrl,
                   acc):  # pragma: no cover
    """``filter_steps`` of the full gain with cycle counters; ``acc`` (len(PARTS),) += cycles."""
    t0 = _rdtsc()
    n_x = X.shape[2]
    n_a = P.shape[0]
    n_p = n_a - n_x
    N = mass.shape[0]
    n_s = ys.shape[1]
    n_d = kinds.shape[0] - n_s
    m = n_s + n_d
    x = X[k0, blade].copy()
    p = Pp[k0, blade].copy()
    m_half = n_x // 2
    z = np.empty(n_x)
    Phi = np.empty((m_half, n_x))
    Gb = np.empty((m_half, n_p))
    Gg = np.empty(m_half)
    P_body = np.zeros(N)
    have_pred = False
    lazy = m_half > rk._BANDED_PREDICTION_MIN  # no dense F_b (as filter_steps)
    x_prev = np.empty(n_x)
    p_prev = np.empty(n_p)
    z_prev = np.empty(n_x)
    dx = np.empty(n_x)
    dpv = np.empty(n_p)
    carry = use_ctrl  # the predictor's carried error in forward flight (filter_steps)
    for k in range(k0, k1 + 1):
        if g_x[k] != 0.0:
            carry = True
    pred_err = np.zeros(n_x)
    e_last = np.zeros(n_x)
    e_old = np.zeros(n_x)
    e_rot = np.empty(n_x)
    hi = np.zeros((m, n_a), np.int64)
    hv = np.zeros((m, n_a))
    cnt = np.zeros(m, np.int64)
    nu = np.empty(m)
    r_diag = np.empty(m)
    for i in range(n_s):
        r_diag[i] = Rd[i]
    for i in range(n_d):
        r_diag[n_s + i] = dummy_std**2
    Hd = np.zeros((m, n_a))
    y_pred = np.empty(m)
    keep = False
    for i in range(n_s):
        if kinds[i] == 2:
            keep = True
    nk = n_x if keep else 1
    J_keep = np.zeros((nk, nk))
    Jp_keep = np.zeros((nk, N))
    zdot_keep = np.zeros(nk)
    r_acc = np.zeros(nk)
    offset = 2.0 * np.pi * blade / n_blades
    L = np.zeros((m, m))
    Kt = np.zeros((m, n_a))
    t1 = _rdtsc()
    acc[1] += t1 - t0
    for k in range(k0, k1):
        t0 = _rdtsc()
        status[1] = k
        blocks_save[:, :, :] = blocks
        ref_save[:] = ref
        for i in range(n_s):
            if not np.isfinite(ys[k + 1, i]):
                status[0] = rk.STOP_FALLBACK
                return
        t_new = tt[k + 1]
        h = t_new - tt[k]
        c_hist = -a1 / h
        c_prev = c_hist  # as filter_steps: c of the step that factorised blocks
        if k > 0:
            c_prev = -a1 / (tt[k] - tt[k - 1])
        omega = om[k + 1]
        psi_new = psi_hub[k + 1] + offset
        psi_prev = psi_hub[k] + offset
        for j in range(n_p):
            P_body[input_bodies[j]] = p[j]
        if have_pred:
            rotate_blade_vector(x, nh, N, -omega * h, dx)
            for i in range(n_x):
                dx[i] -= x_prev[i]
            for j in range(n_p):
                dpv[j] = p[j] - p_prev[j]
        if use_ctrl:
            set_pitch_controls(chain_par, ctrl[k + 1])
        if carry:
            e_last[:] = pred_err
            if have_pred:
                rotate_blade_vector(e_old, nh, N, omega * h, e_rot)
                for i in range(n_x):
                    pred_err[i] = 2.0 * pred_err[i] - e_rot[i]
        t1 = _rdtsc()
        acc[2] += t1 - t0
        if carry:
            ok = rk.blade_step(x, P_body, t_new, h, psi_new, g_eff[k + 1], omega, w,
                               a0, a1, nh, mass, inertia, c_in, c_out, kst, beta, chain_par,
                               hinge_damp, c_ac, input_bodies, E, tol, max_iter, blocks, ref,
                               z, Phi, Gb, Gg, have_pred, dx, dpv, g_eff[k + 1] - g_eff[k],
                               z_prev, keep, J_keep, Jp_keep, zdot_keep, psi_prev, False,
                               g_x[k + 1], pred_err, lazy_rows=lazy, c_prev=c_prev)
            e_old[:] = e_last
        else:
            ok = rk.blade_step(x, P_body, t_new, h, psi_new, g_eff[k + 1], omega, w,
                               a0, a1, nh, mass, inertia, c_in, c_out, kst, beta, chain_par,
                               hinge_damp, c_ac, input_bodies, E, tol, max_iter, blocks, ref,
                               z, Phi, Gb, Gg, have_pred, dx, dpv, g_eff[k + 1] - g_eff[k],
                               z_prev, keep, J_keep, Jp_keep, zdot_keep, psi_prev, False,
                               g_x[k + 1], lazy_rows=lazy, c_prev=c_prev)
        if not ok or not np.isfinite(np.dot(z, z)):
            blocks[:, :, :] = blocks_save
            ref[:] = ref_save
            status[0] = rk.STOP_FAILED
            return
        x_prev[:] = x
        p_prev[:] = p
        z_prev[:] = z
        have_pred = True
        t2 = _rdtsc()
        acc[3] += t2 - t1
        if m_half > rk._BANDED_PREDICTION_MIN:  # band solves (as filter_steps)
            Pn, total, dmin, dmax = rk.propagate_banded(P, Phi, Gb, blocks, c_hist, w, h,
                                                        nh, N, Qd, E, blocks[3])
        else:
            Pn, total, dmin, dmax = rk.propagate_structured(P, Phi, Gb, blocks, c_hist, w,
                                                            h, nh, N, Qd)
        if not (np.isfinite(np.dot(z, z) + np.dot(p, p)) and np.isfinite(total)) or (
            dmin < -rk._DIAG_RTOL * dmax
        ):
            blocks[:, :, :] = blocks_save
            ref[:] = ref_save
            status[0] = rk.STOP_FAILED
            return
        t3 = _rdtsc()
        acc[4] += t3 - t2
        if keep:
            nq = nh + 7 * N
            for b in range(N):
                ov = nq + nh + 6 * b
                for a in range(3):
                    r_acc[ov + a] = -mass[b] * zdot_keep[ov + a]
                    r_acc[ov + 3 + a] = -inertia[b, a] * zdot_keep[ov + 3 + a]
                r_acc[ov + 2] -= mass[b] * g_eff[k + 1]
                if g_x[k + 1] != 0.0:
                    r_acc[ov] -= mass[b] * g_x[k + 1]
        measure_with_dynamics(z, psi_new, nh, mass, inertia, c_in, c_out, kst, chain_par,
                              input_bodies, kinds, sints, sfloats, r_acc, J_keep, Jp_keep,
                              y_pred, Hd, True)
        for i in range(m):
            nu[i] = (ys[k + 1, i] if i < n_s else 0.0) - y_pred[i]
        t4 = _rdtsc()
        acc[5] += t4 - t3
        for i in range(m):
            cc = 0
            if kinds[i] == 0:
                for a in range(3):
                    hi[i, a] = sints[i, 0] + a
                    hv[i, a] = Hd[i, sints[i, 0] + a]
                cc = 3
            else:
                for c in range(n_a):
                    v_ = Hd[i, c]
                    if v_ != 0.0:
                        hi[i, cc] = c
                        hv[i, cc] = v_
                        cc += 1
            cnt[i] = cc
        t5 = _rdtsc()
        acc[6] += t5 - t4
        if symmetric:
            Pu, dxa_u, nis_b, ok2, total, dmin, dmax = rk.symmetric_update_sparse(
                Pn, hi, hv, cnt, nu, r_diag, n_s, L, Kt, False)
        else:
            Pu, dxa_u, nis_b, ok2, total, dmin, dmax = rk.joseph_update_sparse(
                Pn, hi, hv, cnt, nu, r_diag, n_s, L, Kt)
        if not ok2:
            blocks[:, :, :] = blocks_save
            ref[:] = ref_save
            status[0] = rk.STOP_FAILED
            return
        t6 = _rdtsc()
        acc[7] += t6 - t5
        x_new = z + dxa_u[:n_x]
        p_new = p + dxa_u[n_x:]
        if not (np.isfinite(np.dot(x_new, x_new) + np.dot(p_new, p_new)) and np.isfinite(total)) or (
            dmin < -rk._DIAG_RTOL * dmax
        ):
            blocks[:, :, :] = blocks_save
            ref[:] = ref_save
            status[0] = rk.STOP_FAILED
            return
        for i in range(quat.shape[0]):
            nrm = 0.0
            for cc in range(4):
                nrm += x_new[quat[i, cc]] ** 2
            nrm = np.sqrt(nrm)
            for cc in range(4):
                x_new[quat[i, cc]] /= nrm
        x[:] = x_new
        p[:] = p_new
        X[k + 1, blade] = x
        Pp[k + 1, blade] = p
        P[:, :] = Pu
        rk._record_posterior(Pu, psi_new, Pdiag, Pin, Vc, k + 1, blade, n_x, vidx)
        ypred[k + 1] = y_pred[:n_s]
        innov[k + 1] = nu[:n_s]
        nis[k + 1] = nis_b
        acc[8] += _rdtsc() - t6
    status[0] = rk.STOP_NONE
    status[1] = k1


@njit(cache=True, nogil=True)
def _time_part(which, z, zdot, psi, omega, g, nh, mass, inertia, c_in, c_out, kst, beta,
               chain_par, hinge_damp, P_body, c_ac, blocks, Jn, n_rep):  # pragma: no cover
    """``n_rep`` calls of one of the model step's kernels: 0 the residual, 1 the exact
    Jacobian, 2 the block factorisation, 3 the products (below ``_GJ_MAX``) or band solves
    (above) of ``F_b``, ``G_b``."""
    n = z.shape[0]
    N = mass.shape[0]
    m = n // 2
    r = np.empty(n)
    J = np.empty((n, n))
    Jp = np.zeros((n, N))
    b2 = blocks.copy()
    s = 0.0
    for _ in range(n_rep):
        if which == 0:
            blade_residual_only(z, zdot, psi, omega, g, nh, mass, inertia, c_in, c_out, kst,
                                beta, chain_par, hinge_damp, P_body, c_ac, np.zeros((N, 3)),
                                np.zeros(3), False, r)
            s += r[0]
        elif which == 1:
            blade_jacobian(z, zdot, psi, omega, nh, mass, inertia, c_in, c_out, kst, beta,
                           chain_par, hinge_damp, P_body, c_ac, J, Jp)
            s += J[0, 0]
        elif which == 2:
            rk.factor_newton(Jn, b2)
            s += b2[3, 0, 0]
        elif m > rk._GJ_MAX:  # band solves with the factors of S (blade_step)
            Phi = np.empty((m, n))
            Gb = np.empty((m, 2))
            Gg = np.empty(m)
            rk._step_rows_banded(b2, b2[3], 1.0, np.ones(n), Jp, np.array([0, N - 1]),
                                 mass, 0.0, nh, N, Phi, Gb, Gg)
            s += Phi[0, 0] + Gb[0, 0]
        else:
            Y = np.dot(b2[3], b2[2])
            G = np.dot(b2[3], np.ascontiguousarray(Jp[m:, :]))
            s += Y[0, 0] + G[0, 0]
    return s


def _part_seconds(args, blocks, Jn) -> np.ndarray:
    """CPU seconds per call of each :func:`_time_part` kernel (best of 3 x 300 calls)."""
    out = np.zeros(4)
    for which in range(4):
        _time_part(which, *args, blocks, Jn, 2)
        best = np.inf
        for _ in range(3):
            c0 = time.process_time()
            _time_part(which, *args, blocks, Jn, 300)
            best = min(best, (time.process_time() - c0) / 300)
        out[which] = best
    return out


class _Capture:
    """Replaces ``rk.filter_steps`` for the duration of one run (full gain only)."""

    def __init__(self) -> None:
        self.acc = np.zeros(len(PARTS))
        self.last = None
        self._orig = rk.filter_steps

    def __call__(self, *a):
        if (len(a) > 70 and a[70] >= 0) or a[48] > 0 or a[61] >= 0:
            # the harmonic input model, a steady table or the smoother's records: not
            # instrumented, the library's loop
            self._orig(*a)
            return
        self.last = a
        # the full-gain call: filter_steps' arguments up to vidx, the update form
        # (symmetric), tilted gravity and the pitch controls
        profiled_steps(*a[:48], a[52], a[67], a[68], a[69], self.acc)

    def __enter__(self):
        rk.filter_steps = self
        return self

    def __exit__(self, *exc):
        rk.filter_steps = self._orig


def _case(config: str, layout: str, n_b: int | None, duration: float):
    if n_b is None:
        pb = load_problem(config)
    else:
        base = load_config(config)
        pb = to_problem(base.model_copy(update={"user_model": base.user_model.model_copy(
            update={"bodies_per_blade": n_b})}))
    sim = dataclasses.replace(pb.simulation, duration=duration,
                              gravity_ramp=min(pb.simulation.gravity_ramp, duration / 2),
                              aero_ramp=min(pb.simulation.aero_ramp, duration / 2))
    pb = dataclasses.replace(pb, simulation=sim)
    pb = dataclasses.replace(pb, filter=dataclasses.replace(pb.filter, gain="full"))
    lay = pb.layout(layout)
    ref = simulate_reference(pb.rotor, pb.aero, pb.reference, sim, "aero",
                             bodies_per_blade=pb.user_model.bodies_per_blade, layouts=[lay])
    assert pb.noise is not None
    ch = sample_sensors(ref, [lay], pb.user_model.bodies_per_blade, pb.noise,
                        np.random.default_rng(pb.noise.seed))
    names = [s.channel_name(b) for b in range(pb.rotor.n_blades) for s in lay.sensors]
    return pb, lay, np.stack([ch[n][1] for n in names], axis=1)


def profile(pb, lay, ys, repeat: int):
    """Per rotor step: CPU seconds, shares of PARTS, model-step split, bit-identity."""
    rf.run_rotor_filter(pb, lay, ys[:10])  # compile
    with _Capture() as cap:
        rf.run_rotor_filter(pb, lay, ys[:10])
    cpu = []
    acc = np.zeros(len(PARTS))
    hz = _tsc_hz()
    for _ in range(repeat):
        with _Capture() as cap:
            c0, t0 = time.process_time(), time.perf_counter()
            est_p = rf.run_rotor_filter(pb, lay, ys)
            cpu.append(time.process_time() - c0)
            wall = time.perf_counter() - t0
        acc += cap.acc
        acc[0] += wall * hz - cap.acc.sum()
    n_steps = ys.shape[0] - 1
    est = rf.run_rotor_filter(pb, lay, ys)
    same = all(np.array_equal(getattr(est, f), getattr(est_p, f)) for f in ("x", "p", "P_diag"))
    share = acc / acc.sum()
    cpu_step = float(np.median(cpu)) / n_steps
    # the model step's kernels alone, on the last call's state (blade 1)
    a = cap.last
    x = a[3][-1, a[15]]
    mass = a[25]
    n = x.shape[0]
    h = a[17][1] - a[17][0]
    zdot = np.zeros(n)
    P_body = np.zeros(mass.shape[0])
    Jn = np.eye(n)
    J = np.empty((n, n))
    Jp = np.empty((n, mass.shape[0]))
    args = (x, zdot, float(a[18][-1]), float(a[19][-1]), float(a[23][-1]), *a[24:33], P_body,
            a[33])
    blade_jacobian(*args[:4], *args[5:], J, Jp)
    Jn[:, :] = J + np.diag(a[21] / h * a[35])
    out = _part_seconds(args, a[38], Jn)
    iters = est.newton_iterations_per_step
    jacs = est.jacobians_per_step
    model_cpu = share[3] * cpu_step / pb.rotor.n_blades  # CPU of one blade_step call
    return cpu_step, share, out / model_cpu, iters, jacs, same, est


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--config", default="configs/paper_corotating.yaml")
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cases", nargs="+", default=["table3", "gauges_accel", "nb16"])
    ap.add_argument("--update-form", default="symmetric", choices=["symmetric", "joseph"])
    args = ap.parse_args()
    # one core: the blades run one after the other (the wall accounting needs it)
    os.sched_setaffinity(0, set(sorted(os.sched_getaffinity(0))[:1]))
    for case in args.cases:
        lay, n_b = ("table3", 16) if case == "nb16" else (case, None)
        dur = min(args.duration, 0.3) if n_b else args.duration
        pb, layout, ys = _case(args.config, lay, n_b, dur)
        pb = dataclasses.replace(pb, filter=dataclasses.replace(
            pb.filter, update_form=args.update_form))
        cpu, share, split, iters, jacs, same, est = profile(pb, layout, ys, args.repeat)
        n_bl = pb.rotor.n_blades
        n_a = est.x.shape[2] + est.p.shape[2]
        model = share[3] * cpu
        table = Table(title=f"full filter step, {args.config}, {case} ({n_bl} blades x {n_a} "
                            f"states + inputs, {layout.name}), {dur} s, median of "
                            f"{args.repeat}, update {args.update_form}: CPU {1e6 * cpu:.0f} µs per rotor step "
                            f"(instrumented loop bit-identical: {same})")
        table.add_column("part")
        table.add_column("share", justify="right")
        table.add_column("CPU per rotor step", justify="right")
        for name, s in zip(PARTS, share, strict=True):
            table.add_row(name, f"{100 * s:.1f} %", f"{1e6 * s * cpu:.1f} µs")
        for name, cyc, cnt in (("  of which residuals", split[0], iters + jacs),
                               ("  of which exact Jacobians", split[1], jacs),
                               ("  of which block factorisation", split[2], jacs),
                               ("  of which F_b, G_b products", split[3], jacs)):
            frac = cyc * cnt
            table.add_row(name, f"({100 * frac:.0f} % of step)",
                          f"~{1e6 * frac * model:.1f} µs")
        table.add_row("Newton iterations / Jacobians per blade step", "",
                      f"{iters:.2f} / {jacs:.2f}")
        Console(width=140).print(table)


if __name__ == "__main__":
    main()
