"""Distributed lift reconstructed in post-processing (seed Section 5.3).

From the estimated kinematics of the user-model bodies, two steps:

1. Extrapolate the section velocity along the span of each blade: a least-squares straight
   line in ``r`` through the estimated in-plane (``i2``) and out-of-plane (``i3``) body
   velocities, per blade and per time step (the seed's ``q_dot . i2 = Omega r``,
   ``q_dot . i3 = beta_dot r``, with an intercept so that hinge offsets are represented).
   Errors of the estimated in-plane velocity propagate to the lift exactly as in the seed.
2. With the known collective, solve the uniform inflow by Newton on seed eq. 18 with the
   thrust integrated from the reconstructed distribution itself, and evaluate dL(r) at the
   requested stations with the station model of :mod:`rotorid.aero.bemt`.

Beyond the seed, the filter covariance of the body velocities is propagated through the
fit and the lift formula (first-order linearisation, including the inflow's dependence on
the velocities through eq. 18) into a standard deviation of dL(r).

Nothing here reads the reference model: the inputs are the estimator's output only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rotorid.aero.bemt import station_loads
from rotorid.aero.inflow import solve_uniform_inflow
from rotorid.spec import AeroSpec, RotorSpec


@dataclass(frozen=True)
class LiftReconstruction:
    """Reconstructed lift distribution.

    Attributes
    ----------
    r : ndarray, shape (n_s,), m
        Station radii from the root cut-out to the tip.
    lift : ndarray, shape (n_t, n_blades, n_s), N/m
        dL/dr at every step, blade and station.
    lift_std : ndarray, shape (n_t, n_blades, n_s), N/m
        One standard deviation of dL/dr from the propagated velocity covariance
        (NaN when no covariance was given).
    v_inplane, v_outplane : ndarray, shape (n_t, n_blades, n_s), m/s
        Fitted section velocities along i2 and i3.
    lambda_i : ndarray, shape (n_t,)
        Reconstructed uniform inflow ratio.
    thrust : ndarray, shape (n_t,), N
        Rotor thrust of the reconstructed distribution.
    """

    r: np.ndarray
    lift: np.ndarray
    lift_std: np.ndarray
    v_inplane: np.ndarray
    v_outplane: np.ndarray
    lambda_i: np.ndarray
    thrust: np.ndarray


def fit_matrix(r_bodies: np.ndarray, r_stations: np.ndarray) -> np.ndarray:
    """Linear map from body velocities to the least-squares straight line at the stations.

    Parameters
    ----------
    r_bodies : ndarray, shape (n_b,), m
        Radii of the body centres (at least two distinct values).
    r_stations : ndarray, shape (n_s,), m

    Returns
    -------
    A : ndarray, shape (n_s, n_b)
        ``v(r_s) = A @ v_bodies`` with ``v(r) = c0 + c1 r`` minimising
        ``sum_i (v_i - c0 - c1 r_i)^2``: ``A = X_s (X^T X)^{-1} X^T``, ``X = [1, r_bodies]``.
    """
    X = np.column_stack([np.ones_like(r_bodies), r_bodies])
    Xs = np.column_stack([np.ones_like(r_stations), r_stations])
    return Xs @ np.linalg.solve(X.T @ X, X.T)


def _trapezoid_weights(r: np.ndarray) -> np.ndarray:
    """Weights ``w`` with ``trapezoid(f, r) == w @ f``."""
    w = np.zeros_like(r)
    d = np.diff(r)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    return w


def reconstruct_lift(
    rotor: RotorSpec,
    aero: AeroSpec,
    r_bodies: np.ndarray,
    v_rot: np.ndarray,
    v_cov: np.ndarray | None = None,
    n_stations: int = 50,
    progress: Callable[[int], None] | None = None,
) -> LiftReconstruction:
    """Reconstruct dL(r, t) from estimated body velocities (seed Section 5.3).

    Parameters
    ----------
    rotor : RotorSpec
    aero : AeroSpec
    r_bodies : ndarray, shape (n_b,), m
        Spanwise radii of the user-model body centres.
    v_rot : ndarray, shape (n_t, n_blades, n_b, 3), m/s
        Estimated body-centre velocities in each blade's hub-rotating frame (i1, i2, i3).
    v_cov : ndarray, shape (n_t, n_blades, 2 n_b, 2 n_b), optional, m^2/s^2
        Covariance of ``[v_i2 of bodies..., v_i3 of bodies...]`` per blade and step.
    n_stations : int
        Stations evenly spaced from the root cut-out (blade root) to the tip.
    progress : callable, optional
        Called with the step index.

    Returns
    -------
    LiftReconstruction
    """
    n_t, n_bl, n_b, _ = v_rot.shape
    r = np.linspace(rotor.root_radius, rotor.radius, n_stations)
    chord = rotor.blade.at("chord", r - rotor.root_radius)
    A = fit_matrix(np.asarray(r_bodies, dtype=float), r)
    v_in = np.einsum("sb,tlb->tls", A, v_rot[..., 1])
    v_out = np.einsum("sb,tlb->tls", A, v_rot[..., 2])

    theta, om, R, rho = rotor.collective, rotor.omega, rotor.radius, rotor.air_density
    r_all = np.tile(r, n_bl)
    chord_all = np.tile(chord, n_bl)
    wts = np.tile(_trapezoid_weights(r), n_bl)

    def loads(vin: np.ndarray, vout: np.ndarray, lam: float):
        return station_loads(r_all, vin, vout, theta, lam, om, R, chord_all, rho, aero)

    lift = np.empty((n_t, n_bl, n_stations))
    lift_std = np.full((n_t, n_bl, n_stations), np.nan)
    lam_t = np.empty(n_t)
    thrust_t = np.empty(n_t)
    lam_prev: float | None = None
    for k in range(n_t):
        vin_k, vout_k = v_in[k].ravel(), v_out[k].ravel()

        def thrust_fn(lam: float, vin_k=vin_k, vout_k=vout_k) -> tuple[float, float]:
            s = loads(vin_k, vout_k, lam)
            return float(wts @ s.thrust_per_length), float(wts @ s.dthrust_dlambda_per_length)

        sol = solve_uniform_inflow(
            thrust_fn, rho, rotor.disk_area, om, R, rotor.advance_ratio,
            aero.inflow_tolerance, aero.inflow_max_iterations, lam_prev,
        )
        lam_prev = sol.lambda_i
        lam_t[k], thrust_t[k] = sol.lambda_i, sol.thrust
        base = loads(vin_k, vout_k, sol.lambda_i)
        lift[k] = base.lift_per_length.reshape(n_bl, n_stations)
        if v_cov is not None:
            lift_std[k] = _lift_std(
                loads, vin_k, vout_k, sol.lambda_i, base, wts, A, v_cov[k], rotor, n_bl
            )
        if progress is not None:
            progress(k)
    return LiftReconstruction(r, lift, lift_std, v_in, v_out, lam_t, thrust_t)


def _lift_std(loads, vin, vout, lam, base, wts, A, cov, rotor, n_bl) -> np.ndarray:
    """First-order standard deviation of dL/dr at one step.

    ``dL_s = f(v_in_s, v_out_s, lambda)`` with ``v = A v_bodies`` and ``lambda`` implicit
    in seed eq. 18 (``g = 2 lambda |lambda| - C_T(lambda, v) = 0`` in hover), so
    ``dlambda/dv = (dC_T/dv) / (dg/dlambda)``. Station partials by central differences
    (the station model is smooth; steps of 1e-6 relative).
    """
    n_s = A.shape[0]
    h = 1e-6 * max(1.0, float(np.max(np.abs(vin))))
    p_in, m_in = loads(vin + h, vout, lam), loads(vin - h, vout, lam)
    p_out, m_out = loads(vin, vout + h, lam), loads(vin, vout - h, lam)
    hl = 1e-7
    p_l, m_l = loads(vin, vout, lam + hl), loads(vin, vout, lam - hl)
    dL_din = (p_in.lift_per_length - m_in.lift_per_length) / (2 * h)
    dL_dout = (p_out.lift_per_length - m_out.lift_per_length) / (2 * h)
    dL_dlam = (p_l.lift_per_length - m_l.lift_per_length) / (2 * hl)
    dT_din = wts * (p_in.thrust_per_length - m_in.thrust_per_length) / (2 * h)
    dT_dout = wts * (p_out.thrust_per_length - m_out.thrust_per_length) / (2 * h)
    scale = rotor.air_density * rotor.disk_area * (rotor.omega * rotor.radius) ** 2
    dT_dlam = float(wts @ base.dthrust_dlambda_per_length)
    mu = rotor.advance_ratio
    s = np.hypot(mu, lam)
    dg_dlam = 2.0 * s + (2.0 * lam * lam / s if s > 0 else 0.0) - dT_dlam / scale
    var = np.zeros((n_bl, n_s))
    # Per blade b: sensitivity of lambda to blade b's body velocities (1, 2 n_b).
    dlam = []
    for b in range(n_bl):
        sl = slice(b * n_s, (b + 1) * n_s)
        dct = np.concatenate([dT_din[sl] @ A, dT_dout[sl] @ A]) / scale
        dlam.append(dct / dg_dlam)
    for b in range(n_bl):
        sl = slice(b * n_s, (b + 1) * n_s)
        for bb in range(n_bl):
            J = dL_dlam[sl, None] * dlam[bb][None, :]
            if bb == b:
                J = J + np.hstack([dL_din[sl, None] * A, dL_dout[sl, None] * A])
            var[b] += np.einsum("si,ij,sj->s", J, cov[bb], J)
    return np.sqrt(np.maximum(var, 0.0))


def last_revolution_mean(time: np.ndarray, x: np.ndarray, omega: float) -> np.ndarray:
    """Mean of ``x`` over the last full revolution (the "steady" value of the seed).

    Parameters
    ----------
    time : ndarray, shape (n_t,), s
    x : ndarray, shape (n_t, ...)
    omega : float, rad/s

    Returns
    -------
    ndarray, shape x.shape[1:]
        Trapezoidal time average over ``[t_end - 2 pi / omega, t_end]``.
    """
    period = 2.0 * np.pi / omega
    sel = time >= time[-1] - period - 1e-12
    t = time[sel]
    if t.size < 2:
        return np.asarray(x[-1])
    return np.trapezoid(x[sel], t, axis=0) / (t[-1] - t[0])
