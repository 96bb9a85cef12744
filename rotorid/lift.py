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

The loads may follow a known schedule ``s(t)`` in [0, 1] (``load_scale``): the config's C1
aerodynamic ramp :func:`rotorid.spec.c1_ramp` with ``simulation.aero_ramp``, the user's own
load schedule that the simulators apply (and the reference's inflow balances the ramped
thrust). Then ``dL = s(t) f(v, lambda)`` with lambda solving eq. 18 for the ramped thrust,
as the reference does; without it the reconstruction would show the full-load thrust
(416 N on the smoke case) at t = 0, where the loaded rotor starts from zero.

In forward flight (issue 14; :class:`FlightInputs`, ``docs/forward_flight.md``) the same
fit gives the section velocities AND positions (all three components; the line's direction
is the blade axis, so lag and flap tilt the section axes), the pitch at each blade's
azimuth comes from the known controls (``theta0 + theta1c cos psi + theta1s sin psi``), the
relative air velocity is the free stream plus the configured inflow field
(:func:`rotorid.aero.forward.air_velocity_hub`) minus the section velocity, and the loads
are the user model's strip formula (:func:`rotorid.aero.sections.strip_force`). The inflow
comes from the reconstructed distribution step by step: Glauert's balance with Drees'
gains (uniform, Drees) or the Pitt-Peters states integrated along the record, forced by
the reconstructed ``C_T, C_L, C_M`` (:func:`rotorid.aero.forward.hub_load_coefficients`).

Nothing here reads the reference model: the inputs are the estimator's output only (and, in
forward flight, the known controls).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from rotorid.aero.airfoil import airfoil_tables
from rotorid.aero.bemt import station_loads
from rotorid.aero.forward import (
    PITT_PETERS_M11,
    air_velocity_hub,
    cyclic_pitch,
    drees_gains,
    hub_load_coefficients,
    inflow_ratio,
    pitt_peters_step,
)
from rotorid.aero.inflow import (
    glauert_newton_step,
    solve_uniform_inflow,
    solve_uniform_inflow_batch,
)
from rotorid.aero.sections import strip_force
from rotorid.signals import last_revolution_mean  # noqa: F401  (re-exported)
from rotorid.spec import AeroSpec, RotorSpec, forward_flight_features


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
    lift_std_model : ndarray, shape (n_t, n_blades, n_s), N/m
        The same propagation of the model-error covariance ``v_cov_model``
        (:mod:`rotorid.band`; None when none was given).
    inplane_force : ndarray, shape (n_t, n_blades, n_s), N/m
        Aerodynamic force per unit span along ``i2`` (negative: it opposes the rotation).
    v_inplane, v_outplane : ndarray, shape (n_t, n_blades, n_s), m/s
        Fitted section velocities along i2 and i3.
    lambda_i : ndarray, shape (n_t,)
        Reconstructed uniform inflow ratio.
    thrust : ndarray, shape (n_t,), N
        Rotor thrust of the reconstructed distribution.
    inflow : ndarray, shape (n_t, 3), optional
        Forward flight: the induced inflow ``lambda_0, lambda_c, lambda_s`` of every step
        (Pitt-Peters: its states ``nu0, nu_c, nu_s``); None in hover.
    coefficients : ndarray, shape (n_t, 3), optional
        Forward flight: ``C_T, C_L, C_M`` of the reconstructed distribution
        (:func:`rotorid.aero.forward.hub_load_coefficients`).
    pitch : ndarray, shape (n_t, n_blades), rad, optional
        Forward flight: the blade pitch from the known controls.
    force_hub : ndarray, shape (n_t, n_blades, n_s, 3), N/m, optional
        Forward flight: the aerodynamic force per unit span on the hub axes.
    """

    r: np.ndarray
    lift: np.ndarray
    lift_std: np.ndarray
    v_inplane: np.ndarray
    v_outplane: np.ndarray
    lambda_i: np.ndarray
    thrust: np.ndarray
    lift_std_model: np.ndarray | None = None
    inplane_force: np.ndarray | None = None
    inflow: np.ndarray | None = None
    coefficients: np.ndarray | None = None
    pitch: np.ndarray | None = None
    force_hub: np.ndarray | None = None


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
    load_scale: np.ndarray | None = None,
    v_cov_model: np.ndarray | None = None,
    flight: FlightInputs | None = None,
    stations: np.ndarray | None = None,
    station_weights: np.ndarray | None = None,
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
    load_scale : ndarray, shape (n_t,), optional, -
        Known load schedule ``s(t)`` in [0, 1] multiplying every station load (e.g.
        ``c1_ramp(t, aero_ramp)``); default 1 (loads full from the first step).
    v_cov_model : ndarray, shape (n_t, n_blades, 2 n_b, 2 n_b), optional, m^2/s^2
        Model-error covariance of the same velocities (:mod:`rotorid.band`), propagated
        through the same linearisation into :attr:`LiftReconstruction.lift_std_model`.
    flight : FlightInputs, optional
        The known inputs of forward flight (time, azimuth, controls, body positions): given,
        the forward-flight path reconstructs (module docstring); required when the config
        has a forward-flight feature (:func:`rotorid.spec.forward_flight_features`).
    stations : ndarray, shape (n_s,), m, optional
        Station radii instead of ``n_stations`` evenly spaced ones (forward flight only).
    station_weights : ndarray, shape (n_s,), m, optional
        Quadrature weights of the stations in the rotor loads (default: the trapezoidal
        rule on ``stations``; forward flight only).

    Returns
    -------
    LiftReconstruction
    """
    n_t, n_bl, n_b, _ = v_rot.shape
    fwd = forward_flight_features(rotor, aero)
    if flight is None and fwd:
        raise ValueError("lift reconstruction in forward flight ("
                         + ", ".join(f"{k} {v}" for k, v in fwd) + ") needs the flight "
                         "inputs (time, azimuth, controls, body positions)")
    s_t = np.ones(n_t) if load_scale is None else np.asarray(load_scale, dtype=float)
    if s_t.shape != (n_t,) or not np.all(np.isfinite(s_t)) or np.any(s_t < 0):
        raise ValueError(f"load_scale must be finite, >= 0, shape ({n_t},); got shape "
                         f"{s_t.shape}")
    if flight is not None:
        r = (np.linspace(rotor.root_radius, rotor.radius, n_stations) if stations is None
             else np.asarray(stations, dtype=float))
        w = (_trapezoid_weights(r) if station_weights is None
             else np.asarray(station_weights, dtype=float))
        if r.ndim != 1 or r.size < 1 or w.shape != r.shape:
            raise ValueError(f"stations {r.shape} and station_weights {w.shape} must be one "
                             "non-empty vector each of the same length")
        return _reconstruct_forward(rotor, aero, r_bodies, v_rot, v_cov, v_cov_model, r, w,
                                    np.ascontiguousarray(s_t), flight, progress)
    r = np.linspace(rotor.root_radius, rotor.radius, n_stations)
    chord = rotor.blade.at("chord", r - rotor.root_radius)
    A = fit_matrix(np.asarray(r_bodies, dtype=float), r)
    v_in = np.einsum("sb,tlb->tls", A, v_rot[..., 1])
    v_out = np.einsum("sb,tlb->tls", A, v_rot[..., 2])

    theta, om, R, rho = rotor.collective, rotor.omega, rotor.radius, rotor.air_density
    w_r = _trapezoid_weights(r)
    scale = rho * rotor.disk_area * (om * R) ** 2

    lift = np.empty((n_t, n_bl, n_stations))
    lift_std = np.full((n_t, n_bl, n_stations), np.nan)
    lift_std_m = np.full((n_t, n_bl, n_stations), np.nan)
    f_in = np.empty((n_t, n_bl, n_stations))
    lam_t = np.empty(n_t)
    thrust_t = np.empty(n_t)
    lam_prev: float | None = None
    for k0 in range(0, n_t, _CHUNK):
        ks = slice(k0, min(n_t, k0 + _CHUNK))
        m = ks.stop - ks.start
        shape = (m, n_bl, n_stations)
        r_all = np.broadcast_to(r, shape).ravel()
        c_all = np.broadcast_to(chord, shape).ravel()
        vin, vout = v_in[ks].ravel(), v_out[ks].ravel()
        s_all = np.repeat(s_t[ks], n_bl * n_stations)

        def loads(vin_, vout_, lam_, s_all=s_all, r_all=r_all, c_all=c_all):
            lam_e = np.repeat(lam_, n_bl * n_stations)
            return _scaled(station_loads(r_all, vin_, vout_, theta, lam_e, om, R, c_all, rho,
                                         aero), s_all)

        def thrust_fn(lam_, vin=vin, vout=vout, loads=loads, shape=shape):
            s_ = loads(vin, vout, lam_)
            t = np.einsum("tbs,s->t", s_.thrust_per_length.reshape(shape), w_r)
            d = np.einsum("tbs,s->t", s_.dthrust_dlambda_per_length.reshape(shape), w_r)
            return t, d

        if lam_prev is None and np.any(s_t[ks] > 0.0):
            # Hover first guess (seed, after eq. 18) for the first loaded chunk only
            # (at the most loaded step: Newton on the convex eq. 18 then comes down to
            # every lighter step of the chunk monotonically)
            i0 = int(np.argmax(s_t[ks]))

            def scalar_thrust(x: float, thrust_fn=thrust_fn, i0=i0) -> tuple[float, float]:
                t, d = thrust_fn(np.full(m, x))
                return float(t[i0]), float(d[i0])

            lam_prev = solve_uniform_inflow(
                scalar_thrust,
                rho, rotor.disk_area, om, R, rotor.advance_ratio,
                aero.inflow_tolerance, aero.inflow_max_iterations,
            ).lambda_i
        # No load, no inflow: lambda = 0 solves eq. 18 exactly (g = 0 there).
        guess = np.where(s_t[ks] > 0.0, 0.0 if lam_prev is None else lam_prev, 0.0)
        lam, thr = solve_uniform_inflow_batch(
            thrust_fn, rho, rotor.disk_area, om, R, rotor.advance_ratio,
            aero.inflow_tolerance, aero.inflow_max_iterations, guess,
        )
        lam_prev = float(lam[-1]) if s_t[ks.stop - 1] > 0.0 else lam_prev
        lam_t[ks], thrust_t[ks] = lam, thr
        base = loads(vin, vout, lam)
        lift[ks] = base.lift_per_length.reshape(shape)
        f_in[ks] = base.inplane_force_per_length.reshape(shape)
        covs = [c[ks] for c in (v_cov, v_cov_model) if c is not None]
        if covs:
            stds = _lift_std(
                loads, vin, vout, lam, base, w_r, A, covs, scale, rotor.advance_ratio,
                shape,
            )
            if v_cov is not None:
                lift_std[ks] = stds.pop(0)
            if v_cov_model is not None:
                lift_std_m[ks] = stds.pop(0)
        if progress is not None:
            progress(ks.stop - 1)
    return LiftReconstruction(r, lift, lift_std, v_in, v_out, lam_t, thrust_t,
                              None if v_cov_model is None else lift_std_m, f_in)


#: Time steps reconstructed together (bounds the memory of the vectorised evaluation).
_CHUNK = 1000


def _scaled(loads, s: np.ndarray):
    """The station loads times the schedule ``s`` (same shape): every force per length and
    its lambda derivative scale; angles do not."""
    if np.all(s == 1.0):
        return loads
    return replace(
        loads,
        lift_per_length=s * loads.lift_per_length,
        drag_per_length=s * loads.drag_per_length,
        thrust_per_length=s * loads.thrust_per_length,
        inplane_force_per_length=s * loads.inplane_force_per_length,
        dthrust_dlambda_per_length=s * loads.dthrust_dlambda_per_length,
    )


def _lift_std(loads, vin, vout, lam, base, w_r, A, covs, scale, mu, shape, lambda_inf=0.0,
              static_inflow=False) -> list[np.ndarray]:
    """First-order standard deviation of dL/dr for a chunk of steps, one per covariance.

    ``dL_s = f(v_in_s, v_out_s, lambda)`` with ``v = A v_bodies`` and ``lambda`` implicit
    in seed eq. 18 (``g = 2 lambda sqrt(mu^2 + lambda^2) - C_T(lambda, v) = 0``), so
    ``dlambda/dv = (dC_T/dv) / (dg/dlambda)``. Station partials by central differences
    (the station model is smooth; steps of 1e-6 relative).

    In forward flight ``lambda_inf`` enters the balance (``sqrt(mu^2 + (lambda_inf +
    lambda)^2)``); with ``static_inflow`` (Pitt-Peters, whose states do not answer the
    step's loads) ``dlambda/dv = 0``.

    Shapes: each of ``covs`` (m, n_bl, 2 n_b, 2 n_b); returns a list of (m, n_bl, n_s).
    """
    m, n_bl, n_s = shape
    h = 1e-6 * max(1.0, float(np.max(np.abs(vin))))
    hl = 1e-7
    p_in, m_in = loads(vin + h, vout, lam), loads(vin - h, vout, lam)
    p_out, m_out = loads(vin, vout + h, lam), loads(vin, vout - h, lam)
    p_l, m_l = loads(vin, vout, lam + hl), loads(vin, vout, lam - hl)

    def d(a, b, step, attr):
        return ((getattr(a, attr) - getattr(b, attr)) / (2 * step)).reshape(shape)

    dL_din = d(p_in, m_in, h, "lift_per_length")
    dL_dout = d(p_out, m_out, h, "lift_per_length")
    dL_dlam = d(p_l, m_l, hl, "lift_per_length")
    dT_din = d(p_in, m_in, h, "thrust_per_length") * w_r
    dT_dout = d(p_out, m_out, h, "thrust_per_length") * w_r
    dT_dlam = np.einsum("tbs,s->t", base.dthrust_dlambda_per_length.reshape(shape), w_r)
    s = np.hypot(mu, lambda_inf + lam)
    safe = np.where(s > 0, s, 1.0)
    dg_dlam = (2.0 * s + np.where(s > 0, 2.0 * lam * (lambda_inf + lam) / safe, 0.0)
               - dT_dlam / scale)
    # Sensitivity of lambda to each blade's body velocities: (m, n_bl, 2 n_b).
    # dg/dlambda = 0 only without load (lambda = 0, s(t) = 0): no lift, no sensitivity.
    dg_safe = np.where(dg_dlam != 0.0, dg_dlam, np.inf)
    dlam = np.concatenate([dT_din @ A, dT_dout @ A], axis=2) / (scale * dg_safe[:, None, None])
    if static_inflow:
        dlam = np.zeros_like(dlam)
    # Own-blade Jacobian of dL (m, n_bl, n_s, 2 n_b) and the lambda path to every blade.
    J_own = np.concatenate([dL_din[..., None] * A, dL_dout[..., None] * A], axis=3)
    # var_b = J_bb C_b J_bb^T + sum_b' (c_b dlam_b') C_b' (c_b dlam_b')^T, J_bb = J_own + c dlam_b
    J_bb = J_own + dL_dlam[..., None] * dlam[:, :, None, :]
    out = []
    for cov in covs:
        var = np.einsum("tbsi,tbij,tbsj->tbs", J_bb, cov, J_bb)
        quad = np.einsum("tbi,tbij,tbj->tb", dlam, cov, dlam)  # dlam_b' C_b' dlam_b'^T
        var += dL_dlam**2 * (quad.sum(axis=1)[:, None, None] - quad[:, :, None])
        out.append(np.sqrt(np.maximum(var, 0.0)))
    return out


# --------------------------------------------------------------------------------------
# Forward flight (issue 14)
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FlightInputs:
    """The known inputs the forward-flight reconstruction needs besides the velocities.

    Attributes
    ----------
    time : ndarray, shape (n_t,), s
    hub_azimuth : ndarray, shape (n_t,), rad
        Azimuth of blade 0 (blade ``b`` is ``2 pi b / n_blades`` ahead,
        ``docs/forward_flight.md``).
    controls : ndarray, shape (n_t, 3), rad
        Applied pitch controls ``theta0, theta1c, theta1s`` (known inputs: the
        measurement side's record, never the reference's truth).
    position_rot : ndarray, shape (n_t, n_blades, n_b, 3), m
        Estimated body-centre positions on each blade's hub-rotating axes.
    inplane_velocity : {"positions", "states"}
        Where the bodies' in-plane (``i2``) velocity comes from: ``"positions"`` (default)
        the kinematics of ``position_rot`` (:func:`kinematic_velocity`, central
        differences: no lag), ``"states"`` the velocities given to
        :func:`reconstruct_lift` as they are (the seed's choice). Forward flight only
        (``docs/forward_flight.md``, "In-plane velocity from the positions").
    """

    time: np.ndarray
    hub_azimuth: np.ndarray
    controls: np.ndarray
    position_rot: np.ndarray
    inplane_velocity: str = "positions"


#: Sources of the in-plane body velocity in forward flight (:class:`FlightInputs`).
INPLANE_VELOCITY_SOURCES = ("positions", "states")


def kinematic_velocity(time: np.ndarray, hub_azimuth: np.ndarray,
                       position_rot: np.ndarray) -> np.ndarray:
    """Body velocities on the hub-rotating axes from the time history of the positions.

    Parameters
    ----------
    time : ndarray, shape (n_t,), s
        Increasing (non-uniform steps allowed), at least two samples.
    hub_azimuth : ndarray, shape (n_t,), rad
        Azimuth of the hub-rotating axes (wrapped or unwrapped).
    position_rot : ndarray, shape (n_t, ...) with last axis 3, m
        Positions on the rotating axes ``i1, i2, i3``.

    Returns
    -------
    ndarray, same shape as ``position_rot``, m/s
        The absolute velocity on the rotating axes.

    Notes
    -----
    With ``x = R_z(psi) p`` on the hub axes, ``R^T x_dot = p_dot + Omega i3 x p``:

    .. math:: v_1 = \\dot p_1 - \\Omega p_2, \\quad v_2 = \\dot p_2 + \\Omega p_1, \\quad
              v_3 = \\dot p_3,

    ``p_dot`` and ``Omega = d psi / d t`` by second-order central differences
    (``numpy.gradient``, one-sided at the ends): centred in time, so a harmonic is neither
    delayed nor (to ``O((h Omega)^2)``) attenuated.
    """
    t = np.asarray(time, dtype=float)
    p = np.asarray(position_rot, dtype=float)
    if t.ndim != 1 or t.size < 2 or p.shape[0] != t.size or p.shape[-1] != 3:
        raise ValueError(f"kinematic_velocity: time {t.shape} (>= 2 samples) and positions "
                         f"{p.shape} (n_t, ..., 3) do not match")
    edge = 2 if t.size > 2 else 1
    om = np.gradient(np.unwrap(np.asarray(hub_azimuth, dtype=float)), t, edge_order=edge)
    om = om.reshape((t.size,) + (1,) * (p.ndim - 2))
    v = np.gradient(p, t, axis=0, edge_order=edge)
    v[..., 0] -= om * p[..., 1]
    v[..., 1] += om * p[..., 0]
    return v


@njit(cache=True)
def _blade_pitch(psi, controls, out):  # pragma: no cover
    """``theta_b = theta0 + theta1c cos psi_b + theta1s sin psi_b`` (``cyclic_pitch``) into
    ``out`` (n_t, n_bl); ``psi`` (n_t, n_bl) rad, ``controls`` (n_t, 3) rad."""
    for k in range(psi.shape[0]):
        for b in range(psi.shape[1]):
            out[k, b] = cyclic_pitch(psi[k, b], controls[k, 0], controls[k, 1], controls[k, 2])


@njit(cache=True)
def _step_loads(k, xh, yh, vs, cps, sps, ys, zs, lam0, lamc, lams, kx, ky, s_k, omega, radius,
                mu, lam_inf, half_rho_c, lift_kind, slope, drag_kind, cd0, px, pcl, pcd,
                lift, thrust, dthrust, inplane, fhub):  # pragma: no cover
    """Station loads of step ``k`` (every blade and station) in the inflow ``lam0, lamc,
    lams``: the user model's formula (:func:`rotorid.multibody.loads.strip_loads`).

    Relative air velocity on the section axes ``w = (u_air(x) - v)`` with ``u_air`` of
    :func:`rotorid.aero.forward.air_velocity_hub` at the station's hub ``x, y``, then seed
    eq. 12-13 by :func:`rotorid.aero.sections.strip_force`; every force times the load
    schedule ``s_k``. ``dthrust``: ``dF_z/dlambda_0`` with the inflow gradients moving with
    ``lambda_0`` (``lambda_c = k_x lambda_0``, gains held), as the user model's Newton.
    Shapes: ``xh, yh`` (n_t, n_bl, n_s) m; ``vs`` (n_t, n_bl, n_s, 3) m/s on the rotating
    axes; ``cps, sps`` (n_t, n_bl) ``cos, sin psi_b``; ``ys, zs`` (n_t, n_bl, 3) the chord and
    normal axes of the sections on the rotating axes; ``half_rho_c`` (n_s,) kg/m^2.
    """
    nbl, ns = xh.shape[1], xh.shape[2]
    vt = omega * radius
    for b in range(nbl):
        c, s = cps[k, b], sps[k, b]
        y0, y1, y2 = ys[k, b, 0], ys[k, b, 1], ys[k, b, 2]
        z0, z1, z2 = zs[k, b, 0], zs[k, b, 1], zs[k, b, 2]
        for j in range(ns):
            x, y = xh[k, b, j], yh[k, b, j]
            ux, uy, uz = air_velocity_hub(x, y, omega, radius, mu, lam_inf, lam0, lamc, lams)
            r0 = c * ux + s * uy - vs[k, b, j, 0]
            r1 = -s * ux + c * uy - vs[k, b, j, 1]
            r2 = uz - vs[k, b, j, 2]
            wy = r0 * y0 + r1 * y1 + r2 * y2
            wz = r0 * z0 + r1 * z1 + r2 * z2
            fy, fz, d11, d12, d21, d22, cl, _, _, v = strip_force(
                wy, wz, half_rho_c[j], lift_kind, slope, drag_kind, cd0, px, pcl, pcd)
            f0, f1, f2 = fy * y0 + fz * z0, fy * y1 + fz * z1, fy * y2 + fz * z2
            lift[k, b, j] = s_k * half_rho_c[j] * v * v * cl
            thrust[k, b, j] = s_k * f2
            inplane[k, b, j] = s_k * f1
            fhub[k, b, j, 0] = s_k * (c * f0 - s * f1)
            fhub[k, b, j, 1] = s_k * (s * f0 + c * f1)
            fhub[k, b, j, 2] = s_k * f2
            # d u_air / d lambda_0 = (0, 0, -Omega R (1 + k_x x/R + k_y y/R))
            g = -vt * inflow_ratio(x, y, radius, 0.0, 1.0, kx, ky)
            dwy, dwz = g * y2, g * z2
            dthrust[k, b, j] = s_k * (y2 * (d11 * dwy + d12 * dwz) + z2 * (d21 * dwy + d22 * dwz))


@njit(cache=True)
def _step_coefficients(k, xh, yh, zh, fhub, w_r, rho, omega, radius, pos, frc):  # pragma: no cover
    """``(C_T, C_L, C_M)`` of step ``k``'s station loads (``hub_load_coefficients``) with the
    spanwise quadrature weights ``w_r`` (n_s,) m; ``pos``, ``frc`` (n_bl n_s, 3) buffers."""
    nbl, ns = xh.shape[1], xh.shape[2]
    for b in range(nbl):
        for j in range(ns):
            i = b * ns + j
            pos[i, 0], pos[i, 1], pos[i, 2] = xh[k, b, j], yh[k, b, j], zh[k, b, j]
            for a in range(3):
                frc[i, a] = w_r[j] * fhub[k, b, j, a]
    return hub_load_coefficients(pos, frc, rho, omega, radius)


@njit(cache=True)
def _solve_forward(k0, k1, kind, time, xh, yh, zh, vs, cps, sps, ys, zs, s_t, w_r, omega,
                   radius, mu, lam_inf, rho, scale, tol, max_iter, tau, m11, half_rho_c,
                   lift_kind, slope, drag_kind, cd0, px, pcl, pcd, state, inflow, gains,
                   coef, lift, thrust, dthrust, inplane, fhub):  # pragma: no cover
    """The inflow and the station loads of steps ``k0 .. k1-1``, in time order.

    ``kind`` 0 uniform, 1 Drees: ``lambda_0`` from Glauert's balance with the thrust of the
    reconstructed distribution (Newton on :func:`rotorid.aero.inflow.glauert_newton_step`,
    Drees' gains at the current total inflow, the user model's algorithm), then the optional
    first-order lag ``tau`` (s); 2 Pitt-Peters: the states of the step load the stations, then
    advance by :func:`rotorid.aero.forward.pitt_peters_step` forced by the step's ``C_T, C_L,
    C_M``. ``state`` (3,) carries the inflow between calls (in: the previous step's; NaN
    before the first). Writes ``inflow`` (n_t, 3), ``gains`` (n_t, 2), ``coef`` (n_t, 3) and
    the loads. Returns the first step whose inflow did not converge, or ``k1``.
    """
    nbl, ns = xh.shape[1], xh.shape[2]
    pos = np.empty((nbl * ns, 3))
    frc = np.empty((nbl * ns, 3))
    for k in range(k0, k1):
        h = time[k] - time[k - 1] if k > 0 else 0.0
        if kind == 2:
            if not math.isfinite(state[0]):
                state[0], state[1], state[2] = 0.0, 0.0, 0.0
            l0, lc, ls = state[0], state[1], state[2]
            kx, ky = 0.0, 0.0
            _step_loads(k, xh, yh, vs, cps, sps, ys, zs, l0, lc, ls, kx, ky, s_t[k], omega,
                        radius, mu, lam_inf, half_rho_c, lift_kind, slope, drag_kind, cd0, px,
                        pcl, pcd, lift, thrust, dthrust, inplane, fhub)
            ct, cl, cm = _step_coefficients(k, xh, yh, zh, fhub, w_r, rho, omega, radius, pos,
                                            frc)
            h_next = time[k + 1] - time[k] if k + 1 < time.shape[0] else 0.0
            if h_next > 0.0:
                n0, nc, nsn = pitt_peters_step(l0, lc, ls, ct, cl, cm, mu, lam_inf, m11,
                                               omega * h_next)
                if not (math.isfinite(n0) and math.isfinite(nc) and math.isfinite(nsn)):
                    return k
                state[0], state[1], state[2] = n0, nc, nsn
        else:
            if math.isfinite(state[0]):
                lam = state[0]
            else:
                _step_loads(k, xh, yh, vs, cps, sps, ys, zs, 0.0, 0.0, 0.0, 0.0, 0.0, s_t[k],
                            omega, radius, mu, lam_inf, half_rho_c, lift_kind, slope,
                            drag_kind, cd0, px, pcl, pcd, lift, thrust, dthrust, inplane, fhub)
                t0 = 0.0
                for b in range(nbl):
                    for j in range(ns):
                        t0 += w_r[j] * thrust[k, b, j]
                lam = math.sqrt(max(t0 / scale, 0.0) / 2.0)
            target = math.nan
            for _ in range(max_iter):
                kx, ky = 0.0, 0.0
                if kind == 1:
                    kx, ky = drees_gains(mu, lam_inf + lam)
                _step_loads(k, xh, yh, vs, cps, sps, ys, zs, lam, kx * lam, ky * lam, kx, ky,
                            s_t[k], omega, radius, mu, lam_inf, half_rho_c, lift_kind, slope,
                            drag_kind, cd0, px, pcl, pcd, lift, thrust, dthrust, inplane, fhub)
                tt, dtt = 0.0, 0.0
                for b in range(nbl):
                    for j in range(ns):
                        tt += w_r[j] * thrust[k, b, j]
                        dtt += w_r[j] * dthrust[k, b, j]
                step = glauert_newton_step(lam, tt, dtt, scale, mu, lam_inf)
                if not math.isfinite(step):
                    break
                lam += step
                if abs(step) <= tol:
                    target = lam
                    break
            if not math.isfinite(target):
                return k
            lam = target
            if tau > 0.0 and math.isfinite(state[0]):
                lam = target + (state[0] - target) * math.exp(-h / tau)
            kx, ky = 0.0, 0.0
            if kind == 1:
                kx, ky = drees_gains(mu, lam_inf + lam)
            l0, lc, ls = lam, kx * lam, ky * lam
            _step_loads(k, xh, yh, vs, cps, sps, ys, zs, l0, lc, ls, kx, ky, s_t[k], omega,
                        radius, mu, lam_inf, half_rho_c, lift_kind, slope, drag_kind, cd0, px,
                        pcl, pcd, lift, thrust, dthrust, inplane, fhub)
            ct, cl, cm = _step_coefficients(k, xh, yh, zh, fhub, w_r, rho, omega, radius, pos,
                                            frc)
            state[0], state[1], state[2] = l0, lc, ls
        inflow[k, 0], inflow[k, 1], inflow[k, 2] = l0, lc, ls
        gains[k, 0], gains[k, 1] = kx, ky
        coef[k, 0], coef[k, 1], coef[k, 2] = ct, cl, cm
    return k1


@njit(cache=True)
def _loads_at(xh, yh, vs, cps, sps, ys, zs, inflow, gains, s_t, omega, radius, mu, lam_inf,
              half_rho_c, lift_kind, slope, drag_kind, cd0, px, pcl, pcd, lift, thrust,
              dthrust, inplane, fhub):  # pragma: no cover
    """:func:`_step_loads` at every step of a chunk in a given inflow (n_t, 3) with gains
    (n_t, 2): the linearisation of the band evaluates it at perturbed velocities."""
    for k in range(xh.shape[0]):
        _step_loads(k, xh, yh, vs, cps, sps, ys, zs, inflow[k, 0], inflow[k, 1], inflow[k, 2],
                    gains[k, 0], gains[k, 1], s_t[k], omega, radius, mu, lam_inf, half_rho_c,
                    lift_kind, slope, drag_kind, cd0, px, pcl, pcd, lift, thrust, dthrust,
                    inplane, fhub)


@dataclass(frozen=True)
class _FwdLoads:
    """Flattened station loads of a chunk (the attributes :func:`_lift_std` reads)."""

    lift_per_length: np.ndarray
    thrust_per_length: np.ndarray
    dthrust_dlambda_per_length: np.ndarray


def section_axes(span: np.ndarray, pitch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chord and normal axes of the sections on the hub-rotating axes.

    Parameters
    ----------
    span : ndarray, shape (..., 3)
        Direction of the blade axis (any length > 0) on the rotating axes ``i1, i2, i3``.
    pitch : ndarray, shape (...), rad
        Pitch about the blade axis, nose up positive.

    Returns
    -------
    y_s, z_s : ndarray, shape (..., 3)
        ``R_z(zeta) R_y(-beta) R_x(theta)``'s second and third columns, with the lag
        ``zeta = atan2(e_2, e_1)`` and the flap ``beta = atan2(e_3, |e_12|)`` of the span
        direction: the user model's chain (lag, flap, then the pitch bearing). At zero flap
        and lag it is :func:`rotorid.aero.bemt.station_velocities_to_w`'s frame.
    """
    zeta = np.arctan2(span[..., 1], span[..., 0])
    beta = np.arctan2(span[..., 2], np.hypot(span[..., 0], span[..., 1]))
    cz, sz, cb, sb = np.cos(zeta), np.sin(zeta), np.cos(beta), np.sin(beta)
    a2 = np.stack([-sz, cz, np.zeros_like(cz)], axis=-1)
    a3 = np.stack([-sb * cz, -sb * sz, cb], axis=-1)
    c, s = np.cos(pitch)[..., None], np.sin(pitch)[..., None]
    return c * a2 + s * a3, -s * a2 + c * a3


def _reconstruct_forward(rotor, aero, r_bodies, v_rot, v_cov, v_cov_model, r, w_r, s_t,
                         flight: FlightInputs, progress) -> LiftReconstruction:
    """The forward-flight path of :func:`reconstruct_lift` (module docstring)."""
    n_t, n_bl, n_b, _ = v_rot.shape
    n_s = r.size
    for name, arr, shape in (("time", flight.time, (n_t,)),
                             ("hub_azimuth", flight.hub_azimuth, (n_t,)),
                             ("controls", flight.controls, (n_t, 3)),
                             ("position_rot", flight.position_rot, (n_t, n_bl, n_b, 3))):
        if np.shape(arr) != shape or not np.all(np.isfinite(arr)):
            raise ValueError(f"flight inputs: {name} must be finite with shape {shape}; got "
                             f"{np.shape(arr)}")
    if flight.inplane_velocity not in INPLANE_VELOCITY_SOURCES:
        raise ValueError(f"flight inputs: inplane_velocity {flight.inplane_velocity!r} is "
                         f"not one of {INPLANE_VELOCITY_SOURCES}")
    if flight.inplane_velocity == "positions" and n_t >= 2:
        # The filter's model carries no in-plane aerodynamic force (its unknown inputs are
        # normal forces), so its in-plane velocity states follow the azimuthal (1/rev) lag
        # motion late, behind corrections the position updates carry at once: on
        # configs/forward.yaml table3 their 1/rev at the tip body is 0.029 m/s off, more
        # than the motion itself, the positions' kinematics 0.009 m/s (docs/results.md).
        v_rot = np.array(v_rot, dtype=float)
        v_rot[..., 1] = kinematic_velocity(flight.time, flight.hub_azimuth,
                                           flight.position_rot)[..., 1]
    rb = np.asarray(r_bodies, dtype=float)
    A = fit_matrix(rb, r)
    vs = np.ascontiguousarray(np.einsum("sb,tlbc->tlsc", A, v_rot))
    xs = np.einsum("sb,tlbc->tlsc", A, flight.position_rot)
    ends = fit_matrix(rb, np.array([rotor.root_radius, rotor.radius]))
    span = np.einsum("sb,tlbc->tlsc", ends, flight.position_rot)
    span = span[:, :, 1] - span[:, :, 0]
    psi = flight.hub_azimuth[:, None] + 2.0 * np.pi * np.arange(n_bl)[None, :] / n_bl
    pitch = np.empty((n_t, n_bl))
    _blade_pitch(np.ascontiguousarray(psi), np.ascontiguousarray(flight.controls, dtype=float),
                 pitch)
    ys, zs = (np.ascontiguousarray(a) for a in section_axes(span, pitch))
    cps, sps = np.ascontiguousarray(np.cos(psi)), np.ascontiguousarray(np.sin(psi))
    xh = np.ascontiguousarray(cps[..., None] * xs[..., 0] - sps[..., None] * xs[..., 1])
    yh = np.ascontiguousarray(sps[..., None] * xs[..., 0] + cps[..., None] * xs[..., 1])
    zh = np.ascontiguousarray(xs[..., 2])
    chord = rotor.blade.at("chord", r - rotor.root_radius)
    om, R, rho = rotor.omega, rotor.radius, rotor.air_density
    mu, lam_inf = rotor.advance_ratio, rotor.lambda_inf
    half_rho_c = np.ascontiguousarray(0.5 * rho * np.broadcast_to(chord, (n_s,)), dtype=float)
    tb = airfoil_tables(aero)
    air = (tb.lift_kind, tb.slope, tb.drag_kind, tb.cd0, tb.x, tb.cl, tb.cd)
    kind = {"uniform": 0, "drees": 1, "pitt_peters": 2}[aero.inflow_model]
    scale = rho * rotor.disk_area * (om * R) ** 2
    shape = (n_t, n_bl, n_s)
    lift, thrust, dthrust, inplane = (np.zeros(shape) for _ in range(4))
    fhub = np.zeros((*shape, 3))
    inflow, gains, coef = np.zeros((n_t, 3)), np.zeros((n_t, 2)), np.zeros((n_t, 3))
    state = np.full(3, np.nan)
    time = np.ascontiguousarray(flight.time, dtype=float)
    lift_std = np.full(shape, np.nan)
    lift_std_m = np.full(shape, np.nan)
    for k0 in range(0, n_t, _CHUNK):
        k1 = min(n_t, k0 + _CHUNK)
        done = _solve_forward(k0, k1, kind, time, xh, yh, zh, vs, cps, sps, ys, zs, s_t, w_r,
                              om, R, mu, lam_inf, rho, scale, aero.inflow_tolerance,
                              aero.inflow_max_iterations, aero.inflow_time_constant,
                              PITT_PETERS_M11, half_rho_c, *air, state, inflow, gains, coef,
                              lift, thrust, dthrust, inplane, fhub)
        if done != k1:
            raise ValueError(f"lift reconstruction: the {aero.inflow_model} inflow did not "
                             f"converge at t = {time[done]:.6g} s (step {done}; "
                             f"aero.inflow.tolerance {aero.inflow_tolerance:g}, "
                             f"max_iterations {aero.inflow_max_iterations})")
        covs = [c[k0:k1] for c in (v_cov, v_cov_model) if c is not None]
        if covs:
            ks = slice(k0, k1)
            m = k1 - k0
            sub = (m, n_bl, n_s)
            geo = tuple(np.ascontiguousarray(a[ks]) for a in (xh, yh))
            rot = tuple(np.ascontiguousarray(a[ks]) for a in (cps, sps, ys, zs))
            g_k = np.ascontiguousarray(gains[ks])
            inf_k = np.ascontiguousarray(inflow[ks])
            s_k = np.ascontiguousarray(s_t[ks])

            def loads(vin_, vout_, lam_, geo=geo, rot=rot, g_k=g_k, inf_k=inf_k, s_k=s_k,
                      vs_k=vs[ks], sub=sub):
                v = vs_k.copy()
                v[..., 1] = vin_.reshape(sub)
                v[..., 2] = vout_.reshape(sub)
                inf = inf_k.copy()
                if kind != 2:  # the gradients move with lambda_0 (Drees' gains held)
                    inf[:, 0] = lam_
                    inf[:, 1] = g_k[:, 0] * lam_
                    inf[:, 2] = g_k[:, 1] * lam_
                else:
                    inf[:, 0] = lam_
                out = [np.zeros(sub) for _ in range(4)]
                fh = np.zeros((*sub, 3))
                _loads_at(*geo, v, *rot, inf, g_k, s_k, om, R, mu, lam_inf, half_rho_c,
                          *air, *out, fh)
                return _FwdLoads(out[0].ravel(), out[1].ravel(), out[2].ravel())

            vin, vout = vs[ks, :, :, 1].ravel(), vs[ks, :, :, 2].ravel()
            base = loads(vin, vout, inflow[ks, 0])
            stds = _lift_std(loads, vin, vout, inflow[ks, 0], base, w_r, A, covs, scale, mu,
                             sub, lambda_inf=lam_inf, static_inflow=kind == 2)
            if v_cov is not None:
                lift_std[ks] = stds.pop(0)
            if v_cov_model is not None:
                lift_std_m[ks] = stds.pop(0)
        if progress is not None:
            progress(k1 - 1)
    total_thrust = np.einsum("tbs,s->t", thrust, w_r)
    return LiftReconstruction(
        r, lift, lift_std, vs[..., 1].copy(), vs[..., 2].copy(), inflow[:, 0].copy(),
        total_thrust, None if v_cov_model is None else lift_std_m, inplane,
        inflow=inflow, coefficients=coef, pitch=pitch, force_hub=fhub)
