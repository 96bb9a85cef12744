"""Where the forward-flight 1/rev lift error comes from: a term-by-term decomposition.

Not the pipeline (it reads the reference's truth): a diagnostic of issue 14's 1/rev target.
Starting from the floor (``bench/bench_lift_forward_floor.py``: the reference's TRUE body
kinematics, interpolated to the user model's body radii, through ``reconstruct_lift``), one
ingredient at a time is replaced by the estimate's (``estimate_<layout>.h5``):

* ``v_i1``, ``v_i2``, ``v_i3``: the estimated body velocity components (radial, in-plane,
  out-of-plane) on the hub-rotating axes;
* ``pos_z`` / ``pos_xy``: the estimated body positions' out-of-plane / in-plane components
  (the section axes' flap / lag slope and the stations' hub positions);
* ``controls``: the estimate's record of the controls against the reference's applied ones.

Every swap uses the velocity states as given (``FlightInputs.inplane_velocity="states"``);
"all estimated" is the pipeline's reconstruction (in-plane velocity from the estimated
positions, the default), "all estimated, states" the same from the velocity states (before
that default), "est, true mean lag" the pipeline's with the estimated blade state turned
about the lag hinge to the truth's mean lag angle of the window (per blade), "user model
(own run)" the user model's own simulation (its own trim).

For each, the complex 1/rev coefficient of the lift at r/R = 0.865 (``c_1 = (2/N) sum
L e^{-i psi}`` over a whole revolution, blade ``b`` in its own azimuth) is compared with
the reference's: the changes of ``c_1`` are additive to first order, so they say which term
carries the error, per blade and per revolution (bias or noise?). The 1/rev of the body
kinematics themselves (estimate against truth) is printed too, and the user model's own
simulation (``user_model.h5``, its own trim) as a third opinion.

Usage::

    python bench/bench_lift_forward_terms.py WD LAYOUT [CONFIG] [N_REV]

``WD`` holds ``reference.h5``, ``user_model.h5`` and ``estimate_<LAYOUT>.h5`` of one config
(``rotorid run``). Prints a table and one JSON line.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from rotorid import artefacts
from rotorid.band import rotating_positions
from rotorid.config import load_problem
from rotorid.lift import FlightInputs, reconstruct_lift
from rotorid.report.forward import HARMONIC_STATION, _at_station, _interp
from rotorid.report.inputs import SCHEMA_VERSIONS
from rotorid.spec import c1_ramp


def c1_per_rev(t: np.ndarray, psi: np.ndarray, x: np.ndarray, n_rev: int) -> np.ndarray:
    """Complex 1/rev coefficient ``(2/N) sum x e^{-i psi}`` of each of the last ``n_rev``
    whole revolutions; ``psi`` (n_t, n_bl), ``x`` (n_t, n_bl, ...). Returns
    (n_rev, n_bl, ...), oldest first."""
    om = (psi[-1, 0] - psi[0, 0]) / (t[-1] - t[0])
    period = 2.0 * np.pi / om
    out = []
    for k in range(n_rev, 0, -1):
        sel = (t > t[-1] - k * period + 1e-9) & (t <= t[-1] - (k - 1) * period + 1e-9)
        e = np.exp(-1j * psi[sel])
        e = e.reshape(e.shape + (1,) * (x.ndim - 2))
        out.append(2.0 * np.mean(x[sel] * e, axis=0))
    return np.array(out)


def main(workdir: str, layout: str, config: str = "configs/forward.yaml",
         n_rev: str = "4") -> dict:
    wd = Path(workdir)
    nr = int(n_rev)
    pb = load_problem(config)
    ref = artefacts.read_datasets(
        wd / "reference.h5", "simulate-reference", SCHEMA_VERSIONS["simulate-reference"],
        ["time", "azimuth", "aero/nodes/radius", "aero/nodes/position_fixed",
         "aero/nodes/velocity_fixed", "aero/controls", "aero/stations/radius", "aero/lift",
         "aero/pitch", "aero/lambda_i"])
    um = artefacts.read_datasets(
        wd / "user_model.h5", "simulate-user-model", SCHEMA_VERSIONS["simulate-user-model"],
        ["aero/bodies/radius", "aero/bodies/position_rotating",
         "aero/bodies/velocity_rotating", "aero/controls"])
    est = artefacts.read_datasets(
        wd / f"estimate_{layout}.h5", "estimate", SCHEMA_VERSIONS["estimate"],
        ["time", "bodies/position_fixed", "bodies/velocity_rotating", "hub/azimuth",
         "controls"], layout=layout)
    t = np.asarray(ref["time"], dtype=float)
    om = pb.rotor.omega
    period = 2.0 * np.pi / om
    # the last n_rev + 2 revolutions (Drees' inflow is algebraic per step: a slice is exact)
    keep = t > t[-1] - (nr + 2) * period
    tk = t[keep]
    rb = um["aero/bodies/radius"]
    rn = ref["aero/nodes/radius"]
    hub = np.asarray(ref["azimuth"], dtype=float)[keep, 0]

    def at_bodies(a):
        return np.moveaxis(_interp(rb, rn, np.moveaxis(a[keep], 2, -1)), -1, 2)

    pos_t = rotating_positions(at_bodies(ref["aero/nodes/position_fixed"]), hub)
    vel_t = rotating_positions(at_bodies(ref["aero/nodes/velocity_fixed"]), hub)
    pos_e = rotating_positions(est["bodies/position_fixed"][keep], est["hub/azimuth"][keep])
    vel_e = est["bodies/velocity_rotating"][keep]
    ctl_t = np.asarray(ref["aero/controls"], dtype=float)[keep]
    ctl_e = np.asarray(est["controls"], dtype=float)[keep]
    s_t = c1_ramp(tk, pb.simulation.aero_ramp)

    def rec(pos, vel, ctl, source="positions"):
        return reconstruct_lift(pb.rotor, pb.aero, rb, vel, None, pb.lift.n_stations,
                                load_scale=s_t, flight=FlightInputs(tk, hub, ctl, pos, source))

    rr = HARMONIC_STATION * pb.rotor.radius
    r_ref = ref["aero/stations/radius"]
    order = np.argsort(r_ref)
    L_ref = _at_station(r_ref[order], ref["aero/lift"][keep][..., order], rr)
    n_bl = L_ref.shape[1]
    psi = om * tk[:, None] + 2.0 * np.pi * np.arange(n_bl)[None, :] / n_bl
    c_ref = c1_per_rev(tk, psi, L_ref, nr)

    cases = {"floor (all true)": (pos_t, vel_t, ctl_t)}
    for i, name in enumerate(("v_i1", "v_i2", "v_i3")):
        v = vel_t.copy()
        v[..., i] = vel_e[..., i]
        cases[f"true + est {name}"] = (pos_t, v, ctl_t)
    p = pos_t.copy()
    p[..., 2] = pos_e[..., 2]
    cases["true + est pos_z"] = (p, vel_t, ctl_t)
    p = pos_t.copy()
    p[..., :2] = pos_e[..., :2]
    cases["true + est pos_xy"] = (p, vel_t, ctl_t)
    cases["true + est controls"] = (pos_t, vel_t, ctl_e)
    # the estimate with the truth's mean lag angle: the whole blade state turned about the
    # lag hinge (a rotation about i3 commutes with Omega i3 x, so velocities turn alike)
    e_lag = next((h.offset for h in pb.rotor.hinges if h.kind == "lag"), 0.0)

    def lag(p):
        d = p[:, :, -1] - p[:, :, 0]
        return np.arctan2(d[..., 1], d[..., 0]).mean(axis=0)  # (n_bl,)

    dz = lag(pos_t) - lag(pos_e)
    c, s_ = np.cos(dz)[None, :, None], np.sin(dz)[None, :, None]

    def turn(a, centre):
        out = a.copy()
        x = a[..., 0] - centre
        out[..., 0] = centre + c * x - s_ * a[..., 1]
        out[..., 1] = s_ * x + c * a[..., 1]
        return out

    cases["est, true mean lag"] = (turn(pos_e, e_lag), turn(vel_e, 0.0), ctl_e)
    cases["all estimated"] = (pos_e, vel_e, ctl_e)
    cases["all estimated, states"] = (pos_e, vel_e, ctl_e)
    # the user model's own simulation (its own trim): the model error the filter inherits
    cases["user model (own run)"] = (np.asarray(um["aero/bodies/position_rotating"])[keep],
                                     np.asarray(um["aero/bodies/velocity_rotating"])[keep],
                                     np.asarray(um["aero/controls"], dtype=float)[keep])

    res = {}
    c_floor = None
    lines = [f"layout {layout}, mu {pb.rotor.advance_ratio}, r = {rr:.3f} m; reference 1/rev "
             f"|c1| per rev (blade 0, 1): "
             + "; ".join(f"{abs(c[0]):.2f} {abs(c[1]):.2f}" for c in c_ref)]
    lines.append(f"{'case':24s} {'amp err % (last rev, blade mean)':>32s}  dc1 vs floor "
                 "(N/m, mean of revs and blades: re, im)  per-rev amp err % blade0/blade1")
    for name, (pp, vv, cc) in cases.items():
        # the swaps are of the velocity states themselves ("states"); the pipeline's
        # default takes the in-plane velocity from the positions ("all estimated")
        r = rec(pp, vv, cc, "positions" if name in ("all estimated", "est, true mean lag")
                else "states")
        L = _at_station(r.r, r.lift, rr)
        c = c1_per_rev(tk, psi, L, nr)
        if c_floor is None:
            c_floor = c
        amp = 100.0 * (np.abs(c) - np.abs(c_ref)) / np.abs(c_ref)  # (nr, n_bl)
        last = 100.0 * (np.abs(c[-1]).mean() - np.abs(c_ref[-1]).mean()) / np.abs(
            c_ref[-1]).mean()
        dc = (c - c_floor).mean()
        res[name] = {"last_rev_amp_err_pct": float(last),
                     "per_rev_amp_err_pct": amp.tolist(),
                     "dc1_vs_floor": [float(dc.real), float(dc.imag)],
                     "c1_minus_ref_mean": [float((c - c_ref).mean().real),
                                           float((c - c_ref).mean().imag)]}
        lines.append(f"{name:24s} {last:+32.2f}  {dc.real:+7.3f} {dc.imag:+7.3f}    "
                     + " ".join(f"{a:+.1f}/{b:+.1f}" for a, b in amp))
    lines.append(f"reference 1/rev c1 mean (re, im): {c_ref.mean().real:+.3f} "
                 f"{c_ref.mean().imag:+.3f}")
    # body kinematics' 1/rev, estimate and user model against the truth
    lines.append("body kinematics 1/rev (mean over revs and blades): |c1| true, est-true "
                 "(re, im), user model - true (re, im)")
    kin = {}
    um_keep = {k: np.asarray(um[k])[keep] for k in ("aero/bodies/position_rotating",
                                                    "aero/bodies/velocity_rotating")}
    for qname, tr, es, us in (("v_i2", vel_t[..., 1], vel_e[..., 1],
                               um_keep["aero/bodies/velocity_rotating"][..., 1]),
                              ("v_i3", vel_t[..., 2], vel_e[..., 2],
                               um_keep["aero/bodies/velocity_rotating"][..., 2]),
                              ("z", pos_t[..., 2], pos_e[..., 2],
                               um_keep["aero/bodies/position_rotating"][..., 2])):
        ct, ce, cu = (c1_per_rev(tk, psi, a, nr) for a in (tr, es, us))
        for j in range(rb.size):
            m_t = ct[..., j].mean()
            d_e = (ce[..., j] - ct[..., j])
            d_u = (cu[..., j] - ct[..., j]).mean()
            kin[f"{qname}@{rb[j]:.2f}"] = {"true": [float(m_t.real), float(m_t.imag)],
                                          "est_minus_true": [float(d_e.mean().real),
                                                             float(d_e.mean().imag)],
                                          "est_minus_true_std": float(np.std(d_e)),
                                          "um_minus_true": [float(d_u.real), float(d_u.imag)]}
            lines.append(f"  {qname:5s} r {rb[j]:.2f}: |c1| {abs(m_t):.4f} ({m_t.real:+.4f} "
                         f"{m_t.imag:+.4f}); est-true {d_e.mean().real:+.4f} "
                         f"{d_e.mean().imag:+.4f} (spread {np.std(d_e):.4f}); um-true "
                         f"{d_u.real:+.4f} {d_u.imag:+.4f}")
    # pitch: the known controls' cyclic formula against the reference's own blade pitch
    pt = np.asarray(ref["aero/pitch"], dtype=float)[keep]
    cp = c1_per_rev(tk, psi, pt, nr).mean(axis=0)
    lines.append("reference blade pitch 1/rev (deg, re im) per blade: "
                 + "; ".join(f"{np.degrees(c.real):+.4f} {np.degrees(c.imag):+.4f}"
                             for c in cp)
                 + f"; controls theta1c, theta1s (deg): {np.degrees(ctl_t[-1, 1]):+.4f} "
                 f"{np.degrees(ctl_t[-1, 2]):+.4f}; user model's trim "
                 f"{np.degrees(np.asarray(um['aero/controls'])[-1, 1]):+.4f} "
                 f"{np.degrees(np.asarray(um['aero/controls'])[-1, 2]):+.4f}")
    print("\n".join(lines))
    out = {"workdir": str(wd), "layout": layout, "advance_ratio": pb.rotor.advance_ratio,
           "cases": res, "kinematics": kin}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main(*sys.argv[1:])
