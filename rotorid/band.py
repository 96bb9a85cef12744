"""Uncertainty bands that include model error (issue 15), from the estimate alone.

The filter's covariance holds the estimation noise *given* the filter's model. The model's
own error (one rigid body per blade segment, the hub-rotating-frame station model of the
lift reconstruction, the numerical lag of the integrator) is not in it, so a band drawn
from it alone covered the reference at 15-40 % of the stations (docs/results.md). This
module adds two terms, both computed from the estimator's output only (it never reads the
reference's truth):

1. **Innovation-based calibration** (:func:`nis_variance_factor`): the filter's own NIS
   says by how much it underestimates its uncertainty; every filter covariance the band
   uses is multiplied by ``kappa = mean NIS / n_y`` over the second half of the record
   (covariance matching, Mehra 1972; Bar-Shalom et al. 2001, Sec. 5.4); below 1 (a
   pessimistic filter) only down to the upper 95 % confidence bound of that ratio.
2. **Model error of the reconstruction** (:func:`velocity_model_error`): the lift
   reconstruction (seed Sec. 5.3) turns the estimated body-centre velocities into section
   velocities by two modelling choices that the estimate itself can check:

   * *rotor-plane components*: the seed takes the velocity along the hub-rotating ``i2``
     and ``i3``; the section actually moves in its own frame, tilted by the estimated
     lag and flap of the span line (the span direction from the estimated body
     positions). The difference of the two projections is the rotor-plane error;
   * *kinematic consistency*: under the known hub rotation the mean relative velocity of
     a body in the rotating frame over a revolution is zero in steady flight, i.e. the
     velocity states should average to ``Omega e_z x r`` of the position states. The
     filter's velocity states do not (0.2-0.4 % slow on the paper case: the integrator's
     numerical lag and the filter's independent corrections of q and v); the one-
     revolution moving mean of ``v - Omega e_z x r`` is this error.

   Each alternative is a velocity field as plausible as the seed's; their differences
   from it, ``d_j``, enter as a model-error covariance of the body velocities,
   ``sum_j d_j d_j^T`` with the bodies taken as uncorrelated with each other
   (:func:`model_error_covariance`), propagated through the same linearised lift formula
   as the filter's covariance (:func:`rotorid.lift.reconstruct_lift`).

For the direct input estimates ``p`` (which absorb the aerodynamic forces the filter's
model leaves out, seed Fig. 14) the model error is their discrepancy from the reconstructed
lift integrated over the same body (:func:`input_model_error`), as a one-revolution moving
RMS. The lag angle's model error is its discrepancy from the lag angle that balances the
reconstructed in-plane aerodynamic moment in steady rotation (:func:`lag_balance_angle`,
from the user's blade mass and hinge offset); the flap angle's, the rigid flap rotation
that would make the estimated deflection balance the reconstructed lift, gravity and the
centrifugal force about the flap hinge (:func:`flap_balance_error`).

In **forward flight** (the lift reconstructed with the flight's controls) the error varies
around the azimuth and two more terms enter the lift's model error
(:func:`forward_model_error`, one sub-sampled extra reconstruction):

3. *kinematic consistency along the azimuth* (:func:`kinematic_periodic_covariance`): the
   periodic (1-2/rev) part of ``v - Omega e_z x r - dr/dt``, as a one-revolution envelope;
4. *the blade at its hinge balances*: the lift of the estimated blade turned about its
   hinges (:func:`turn_about_hinges`) to the lag angle of the user model's rigid lag
   dynamics under the reconstructed in-plane and Coriolis moments (:func:`lag_dynamics`)
   and to the flap balance's mean angle (:func:`flap_balance_error`): in forward flight
   the free stream's components along the section depend on these angles (1/rev).

The steady (revolution-mean) band keeps only what does not average out over a revolution
(the hover terms and the revolution mean of term 4).

What the bands do **not** hold: errors common to the estimate and every alternative (the
aerodynamic model itself, the lift slope, the inflow model; a bias of the measured signals),
and errors the kinematics do not reveal (e.g. a wrong collective).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from rotorid.lift import FlightInputs, LiftReconstruction, last_revolution_mean, reconstruct_lift
from rotorid.spec import AeroSpec, LiftSpec, RotorSpec

__all__ = [
    "nis_variance_factor",
    "moving_mean",
    "rotating_positions",
    "velocity_model_error",
    "kinematic_periodic_covariance",
    "model_error_covariance",
    "body_edges",
    "body_integrated_lift",
    "input_model_error",
    "revolution_samples",
    "lag_balance_angle",
    "flap_balance_error",
    "lag_dynamics",
    "turn_about_hinges",
    "rotate_about_lag_hinge",
    "forward_model_error",
    "integrated_autocorrelation_time",
    "steady_band",
    "BandedLift",
    "reconstruct_with_band",
]


def nis_variance_factor(nis: np.ndarray, dof: int, tail_fraction: float = 0.5,
                        confidence: float = 0.95) -> float:
    """Variance factor ``kappa`` from the mean NIS over the record's tail.

    Parameters
    ----------
    nis : ndarray, shape (n_t,), -
        Normalised innovation squared per step, summed over the blades (NaN rows skipped).
    dof : int
        Its expected value (measured channels, all blades).
    tail_fraction : float
        Fraction of the record, at its end, that is averaged (the start-up transient of
        the filter and of the load ramps is left out).
    confidence : float
        One-sided confidence of the upper bound that a factor below 1 is taken at.

    Returns
    -------
    float
        ``kappa = mean(NIS) / n_y`` when it is at least 1 (the filter underestimates its
        uncertainty); when it is below 1 (a pessimistic filter), the upper
        ``confidence`` bound of that ratio, at most 1: the band shrinks only as far as the
        record's NIS supports.

    Notes
    -----
    For a consistent filter ``E[NIS] = n_y``; a model error that the filter does not know
    shows as ``E[NIS] > n_y`` and, to first order, scales the innovation covariance
    ``S = H P H^T + R`` and with it the state covariance by the same factor (covariance
    matching, Mehra 1972). The same first-order argument scales a pessimistic filter's
    covariance down. The NIS values are correlated in time: the standard error of their
    mean is ``std(NIS) sqrt(tau / n)`` with ``tau`` their integrated autocorrelation time
    (:func:`integrated_autocorrelation_time`), so a short or strongly correlated record
    keeps ``kappa`` near 1:

    .. math:: \\kappa = \\min\\Big(1, \\frac{\\overline{\\mathrm{NIS}}
              + z_c\\,\\mathrm{std}(\\mathrm{NIS})\\sqrt{\\tau/n}}{n_y}\\Big)
              \\quad\\text{if}\\ \\overline{\\mathrm{NIS}} < n_y .
    """
    a = np.asarray(nis, dtype=float)
    tail = a[int(np.floor((1.0 - tail_fraction) * a.size)):]
    tail = tail[np.isfinite(tail)]
    if tail.size == 0 or dof <= 0:
        return 1.0
    ratio = float(np.mean(tail) / dof)
    if ratio >= 1.0:
        return ratio
    if tail.size < 4:
        return 1.0
    from scipy.stats import norm

    tau = float(integrated_autocorrelation_time(tail))
    se = float(np.std(tail)) * np.sqrt(tau / tail.size) / dof
    return float(min(1.0, ratio + norm.ppf(confidence) * se))


def moving_mean(x: np.ndarray, window: int) -> np.ndarray:
    """Centred moving mean along axis 0 over ``window`` samples (shorter at the ends)."""
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    w = int(max(1, min(window, n)))
    c = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
    i = np.arange(n)
    lo = np.clip(i - w // 2, 0, n)
    hi = np.clip(lo + w, 0, n)
    lo = np.clip(hi - w, 0, n)
    shape = (n,) + (1,) * (x.ndim - 1)
    return (c[hi] - c[lo]) / (hi - lo).reshape(shape)


def rotating_positions(position_fixed: np.ndarray, hub_azimuth: np.ndarray) -> np.ndarray:
    """Body positions in each blade's hub-rotating frame.

    Parameters
    ----------
    position_fixed : ndarray, shape (n_t, n_bl, n_b, 3), m
    hub_azimuth : ndarray, shape (n_t,), rad
        Azimuth of blade 0; blade ``b`` is ``2 pi b / n_bl`` ahead.

    Returns
    -------
    ndarray, shape (n_t, n_bl, n_b, 3), m
        ``R_z(psi_b)^T x``.
    """
    n_bl = position_fixed.shape[1]
    psi = hub_azimuth[:, None] + 2.0 * np.pi * np.arange(n_bl)[None, :] / n_bl
    c, s = np.cos(psi)[..., None], np.sin(psi)[..., None]
    x, y = position_fixed[..., 0], position_fixed[..., 1]
    return np.stack([c * x + s * y, -s * x + c * y, position_fixed[..., 2]], axis=-1)


def velocity_model_error(position_rot: np.ndarray, velocity_rot: np.ndarray, omega: float,
                         window: int) -> dict[str, np.ndarray]:
    """Differences of the alternative section-velocity models from the seed's.

    Parameters
    ----------
    position_rot, velocity_rot : ndarray, shape (n_t, n_bl, n_b, 3), m and m/s
        Estimated body-centre positions and velocities in each blade's hub-rotating frame
        (``i1`` radial, ``i2`` in the direction of rotation, ``i3`` up).
    omega : float, rad/s
        Rotor speed.
    window : int
        Samples in one revolution (the moving mean of the kinematic-consistency term).

    Returns
    -------
    dict of str to ndarray, shape (n_t, n_bl, 2 n_b), m/s
        ``{"section_frame": d_1, "kinematics": d_2}``: alternative minus seed velocity in
        the reconstruction's layout ``[v_i2 of the bodies, v_i3 of the bodies]``.
    """
    v = np.asarray(velocity_rot, dtype=float)
    p = np.asarray(position_rot, dtype=float)
    # span direction at each body: the centred difference along the estimated body line
    span = np.gradient(p, axis=2) if p.shape[2] > 1 else np.broadcast_to([1.0, 0, 0], p.shape)
    span = span / np.linalg.norm(span, axis=-1, keepdims=True)
    chord = np.cross(np.array([0.0, 0.0, 1.0]), span)  # in-plane, normal to the span
    chord /= np.linalg.norm(chord, axis=-1, keepdims=True)
    normal = np.cross(span, chord)
    d_frame = np.concatenate([(v * chord).sum(-1) - v[..., 1],
                              (v * normal).sum(-1) - v[..., 2]], axis=-1)
    # v - Omega e_z x r averaged over a revolution: should vanish in steady flight
    rel = np.stack([v[..., 0] + omega * p[..., 1], v[..., 1] - omega * p[..., 0], v[..., 2]],
                   axis=-1)
    bias = moving_mean(rel, window)
    d_kin = -np.concatenate([bias[..., 1], bias[..., 2]], axis=-1)
    return {"section_frame": d_frame, "kinematics": d_kin}


def kinematic_periodic_covariance(time: np.ndarray, position_rot: np.ndarray,
                                  velocity_rot: np.ndarray, omega: float, window: int
                                  ) -> np.ndarray:
    """Forward flight: the kinematic-consistency term along the azimuth (m^2/s^2).

    At every instant the velocity states should be the hub's rotation of the position
    states plus their rate of change on the rotating axes,
    ``v = Omega e_z x r + dr/dt``; the filter corrects both independently, and in forward
    flight their disagreement ``e = v - Omega e_z x r - dr/dt`` (``dr/dt`` by central
    differences) has 1-2/rev parts. Its one-revolution mean is the hover term of
    :func:`velocity_model_error`; its periodic part ``e - mean(e)`` enters here, as the
    one-revolution moving mean of its square (an envelope: the truth's error need not
    share its phase), each body's ``i2`` and ``i3`` components, bodies uncorrelated
    (:func:`model_error_covariance`).

    Parameters
    ----------
    time : ndarray, shape (n_t,), s
    position_rot, velocity_rot : ndarray, shape (n_t, n_bl, n_b, 3), m and m/s
    omega : float, rad/s
    window : int
        Samples in one revolution.

    Returns
    -------
    ndarray, shape (n_t, n_bl, 2 n_b, 2 n_b)
    """
    t = np.asarray(time, dtype=float)
    p = np.asarray(position_rot, dtype=float)
    v = np.asarray(velocity_rot, dtype=float)
    n_b = p.shape[2]
    if t.size < 3:
        return np.zeros(p.shape[:2] + (2 * n_b, 2 * n_b))
    dp = np.gradient(p, t, axis=0)
    e = np.concatenate([v[..., 1] - omega * p[..., 0] - dp[..., 1],
                        v[..., 2] - dp[..., 2]], axis=-1)
    per = e - moving_mean(e, window)
    outer = per[..., :, None] * per[..., None, :]
    body = np.arange(2 * n_b) % n_b
    return moving_mean(outer * (body[:, None] == body[None, :]), window)


def model_error_covariance(differences: dict[str, np.ndarray],
                           n_bodies: int | None = None) -> np.ndarray:
    """Model-error covariance of the body velocities, shape (n_t, n_bl, m, m).

    Parameters
    ----------
    differences : dict of str to ndarray, shape (n_t, n_bl, m), m/s
        Alternative minus seed velocities, ``m = 2 n_b`` in the layout
        ``[v_i2 of the bodies, v_i3 of the bodies]`` (:func:`velocity_model_error`).
    n_bodies : int, optional
        When given, the bodies' errors are taken as uncorrelated with each other: only the
        ``2 x 2`` block of each body (its ``i2`` and ``i3`` components) is kept.
        Without it, the full ``sum_j d_j d_j^T``.

    Notes
    -----
    Each alternative gives the size of each body's velocity error, not the shape of the
    truth's error along the span: the full rank-``j`` covariance propagates the
    alternatives' own shape into the lift, where the local effect of a body's velocity and
    the inflow's response to the thrust (every body) can cancel, e.g. near the root
    (``own_rotor2`` ``gauges_accel``: a band of 0.19 N/m around an error of 0.24 N/m at
    r = 0.33 m, docs/results.md). Uncorrelated bodies add those effects in quadrature:

    .. math:: \\Sigma_m = \\sum_j \\operatorname{blockdiag}_b
              \\big(d_{j,b} d_{j,b}^T\\big).
    """
    out = None
    for d in differences.values():
        term = d[..., :, None] * d[..., None, :]
        out = term if out is None else out + term
    if out is None:
        raise ValueError("no model difference given")
    if n_bodies is not None:
        m = out.shape[-1]
        if m != 2 * n_bodies:
            raise ValueError(f"{m} velocity components for {n_bodies} bodies, expected "
                             f"{2 * n_bodies}")
        body = np.arange(m) % n_bodies
        out = out * (body[:, None] == body[None, :])
    return out


def body_edges(r_bodies: np.ndarray, root: float, tip: float) -> np.ndarray:
    """Span edges of the bodies: ``root``, the midpoints between centres, ``tip`` (m)."""
    r = np.asarray(r_bodies, dtype=float)
    return np.concatenate([[root], 0.5 * (r[1:] + r[:-1]), [tip]])


def body_integrated_lift(r: np.ndarray, lift: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Lift per unit span integrated over each body's span (trapezoid on a refined grid).

    Parameters
    ----------
    r : ndarray, shape (n_s,), m
    lift : ndarray, shape (..., n_s), N/m
    edges : ndarray, shape (n_b + 1,), m

    Returns
    -------
    ndarray, shape (..., n_b), N
    """
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        inner = r[(r > a) & (r < b)]
        grid = np.concatenate([[a], inner, [b]])
        w = np.zeros(grid.size)
        d = np.diff(grid)
        w[:-1] += 0.5 * d
        w[1:] += 0.5 * d
        # linear interpolation matrix from the stations onto the grid
        idx = np.clip(np.searchsorted(r, grid) - 1, 0, r.size - 2)
        f = np.clip((grid - r[idx]) / (r[idx + 1] - r[idx]), 0.0, 1.0)
        wi = np.zeros(r.size)
        np.add.at(wi, idx, w * (1.0 - f))
        np.add.at(wi, idx + 1, w * f)
        out.append(lift @ wi)
    return np.stack(out, axis=-1)


def input_model_error(p: np.ndarray, body_lift: np.ndarray, window: int) -> np.ndarray:
    """One-revolution moving RMS of ``p - body_lift`` (N), same shape as ``p``.

    Parameters
    ----------
    p : ndarray, shape (n_t, n_bl, n_p), N
        Direct input estimates.
    body_lift : ndarray, shape (n_t, n_bl, n_p), N
        The reconstructed lift integrated over the same bodies.
    window : int
        Samples in one revolution.
    """
    d = np.asarray(p, dtype=float) - np.asarray(body_lift, dtype=float)
    return np.sqrt(moving_mean(d * d, window))


def lag_balance_angle(rotor: RotorSpec, r: np.ndarray, inplane_force: np.ndarray
                      ) -> np.ndarray | None:
    """Lag angle that balances the aerodynamic in-plane moment in steady rotation.

    Parameters
    ----------
    rotor : RotorSpec
    r : ndarray, shape (n_s,), m
        Stations of ``inplane_force``.
    inplane_force : ndarray, shape (..., n_s), N/m
        Aerodynamic force per unit span along ``i2`` (the direction of rotation).

    Returns
    -------
    ndarray, shape (...,), rad, or None
        ``zeta`` (positive = lead); None without a lag hinge (or with one at the shaft).

    Notes
    -----
    About a lag hinge at ``e`` the centrifugal force of a rigid blade lagged by ``zeta``
    gives the moment ``-Omega^2 e sin(zeta) int m (r - e) dr``; with no lag spring and the
    damper at rest in steady rotation it balances the aerodynamic moment
    ``int f (r - e) dr``:

    .. math:: \\sin\\zeta = \\frac{\\int f (r - e)\\,dr}{\\Omega^2 e \\int m (r - e)\\,dr}.
    """
    lag = [h.offset for h in rotor.hinges if h.kind == "lag"]
    if not lag or lag[0] <= 0.0 or rotor.omega <= 0.0:
        return None
    e = lag[0]
    s = np.linspace(0.0, rotor.blade.length, 400)
    m = np.asarray(rotor.blade.at("mass_per_length", s), dtype=float)
    first_moment = np.trapezoid(m * (rotor.root_radius + s - e), s)
    w = np.zeros_like(r)
    d = np.diff(r)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    moment = np.asarray(inplane_force, dtype=float) @ (w * (r - e))
    return np.arcsin(np.clip(moment / (rotor.omega**2 * e * first_moment), -1.0, 1.0))


def flap_balance_error(rotor: RotorSpec, r: np.ndarray, lift: np.ndarray,
                       r_bodies: np.ndarray, z_bodies: np.ndarray) -> np.ndarray | None:
    """Flap-angle error implied by the flap hinge's steady moment balance.

    Parameters
    ----------
    rotor : RotorSpec
    r : ndarray, shape (n_s,), m
    lift : ndarray, shape (..., n_s), N/m
        Reconstructed lift per unit span.
    r_bodies : ndarray, shape (n_b,), m
    z_bodies : ndarray, shape (..., n_b), m
        Estimated vertical positions of the body centres (the hinges lie in ``z = 0``).

    Returns
    -------
    ndarray, shape (...,), rad, or None
        ``delta beta``: the rigid flap rotation that would make the estimated deflection
        balance the loads (positive: the estimate sits too high); None without a flap
        hinge.

    Notes
    -----
    About a flap hinge at ``e`` the moment vanishes in steady rotation: lift, gravity and
    the centrifugal force ``m Omega^2 r`` acting with the lever ``z`` give
    ``int L (r - e) dr - g int m (r - e) dr - Omega^2 int m r z dr = 0`` for the blade's
    whole deflection (rigid flap and bending). The estimate's ``Z = sum m_b r_b z_b``
    (body masses from the blade's mass per length) misses the required ``Z`` by ``dZ``;
    a rigid rotation ``delta beta`` changes ``Z`` by ``delta beta int m r (r - e) dr``.
    """
    flap = [h.offset for h in rotor.hinges if h.kind == "flap"]
    if not flap or rotor.omega <= 0.0:
        return None
    e = flap[0]
    s = np.linspace(0.0, rotor.blade.length, 400)
    rr = rotor.root_radius + s
    m = np.asarray(rotor.blade.at("mass_per_length", s), dtype=float)
    gravity_moment = rotor.gravity * np.trapezoid(m * (rr - e), rr)
    inertia = np.trapezoid(m * rr * (rr - e), rr)
    edges = body_edges(r_bodies, rotor.root_radius, rotor.radius)
    m_bodies = body_integrated_lift(rr, m, edges)  # the same quadrature, of the mass
    w = np.zeros_like(r)
    d = np.diff(r)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    lift_moment = np.asarray(lift, dtype=float) @ (w * (r - e))
    required = (lift_moment - gravity_moment) / rotor.omega**2
    have = np.asarray(z_bodies, dtype=float) @ (m_bodies * np.asarray(r_bodies, dtype=float))
    return (have - required) / inertia


def lag_dynamics(rotor: RotorSpec, time: np.ndarray, r: np.ndarray,
                      inplane_force: np.ndarray, r_bodies: np.ndarray,
                 z_bodies: np.ndarray, vz_bodies: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray] | None:
    """Lag motion that the reconstructed in-plane loads drive through the lag hinge.

    The forward-flight generalisation of :func:`lag_balance_angle`: a rigid blade on the
    lag hinge at ``e`` (the user's blade mass, hinge offset and damper), forced by the
    reconstructed in-plane aerodynamic moment and by the Coriolis moment of the estimated
    flapping, integrated from rest at ``t = 0`` (the loads ramp in from zero):

    .. math:: I \\ddot\\zeta + c \\dot\\zeta + \\Omega^2 e S \\zeta
              = \\int f (r - e)\\,dr + 2 \\Omega \\sum_b m_b z_b \\dot z_b
              \\frac{r_b - e}{r_b},

    ``I = int m (r - e)^2 dr``, ``S = int m (r - e) dr`` (``m`` the blade's mass per length,
    ``m_b`` the bodies' masses from it), ``f`` the in-plane force along ``i2``, ``z_b``
    and ``dz_b/dt`` the estimated body heights and vertical velocities in the rotating
    frame (a body flapping up moves towards the shaft and leads: the Coriolis force
    ``2 Omega m z zdot / r`` along ``i2``).

    Parameters
    ----------
    rotor : RotorSpec
    time : ndarray, shape (n_t,), s
    r : ndarray, shape (n_s,), m
        Stations of ``inplane_force``.
    inplane_force : ndarray, shape (n_t, n_bl, n_s), N/m
    r_bodies : ndarray, shape (n_b,), m
    z_bodies, vz_bodies : ndarray, shape (n_t, n_bl, n_b), m and m/s

    Returns
    -------
    (zeta, zeta_dot) : ndarray, shape (n_t, n_bl), rad and rad/s, or None
        The lag angle and rate (positive = lead); None without a lag hinge outboard of
        the shaft. In steady rotation without forcing variation ``zeta`` tends to
        :func:`lag_balance_angle` (small angles).
    """
    from scipy.signal import lsim

    lag = [h for h in rotor.hinges if h.kind == "lag"]
    if not lag or lag[0].offset <= 0.0 or rotor.omega <= 0.0:
        return None
    e, c, om = lag[0].offset, lag[0].damping, rotor.omega
    s = np.linspace(0.0, rotor.blade.length, 400)
    rr = rotor.root_radius + s
    m = np.asarray(rotor.blade.at("mass_per_length", s), dtype=float)
    inertia = np.trapezoid(m * (rr - e) ** 2, rr)
    stiff = om**2 * e * np.trapezoid(m * (rr - e), rr)
    w = np.zeros_like(r)
    d = np.diff(r)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    moment = np.asarray(inplane_force, dtype=float) @ (w * (r - e))
    rb = np.asarray(r_bodies, dtype=float)
    m_b = body_integrated_lift(rr, m, body_edges(rb, rotor.root_radius, rotor.radius))
    moment = moment + 2.0 * om * (np.asarray(z_bodies) * np.asarray(vz_bodies)) @ (
        m_b * (rb - e) / rb)
    t = np.asarray(time, dtype=float)
    a = np.array([[0.0, 1.0], [-stiff / inertia, -c / inertia]])
    b = np.array([[0.0], [1.0 / inertia]])
    zeta, rate = np.empty(moment.shape), np.empty(moment.shape)
    for j in range(moment.shape[1]):
        _, _, x = lsim((a, b, np.eye(2), np.zeros((2, 1))), moment[:, j], t - t[0])
        zeta[:, j], rate[:, j] = x[:, 0], x[:, 1]
    return zeta, rate


def integrated_autocorrelation_time(x: np.ndarray) -> np.ndarray:
    """Integrated autocorrelation time along axis 0, in samples (Sokal's window).

    ``tau = 1 + 2 sum_{k=1}^{M} rho(k)`` with the smallest window ``M >= 5 tau(M)``
    (Sokal 1997, "Monte Carlo methods in statistical mechanics"); the variance of the mean
    of ``n`` correlated samples is ``var(x) tau / n``. Shape ``x.shape[1:]``, at least 1.
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    if n < 4:
        return np.ones(x.shape[1:])
    d = x - x.mean(axis=0)
    f = np.fft.rfft(d, n=2 * n, axis=0)
    acf = np.fft.irfft(f * np.conj(f), axis=0)[:n]
    var = acf[0]
    rho = acf / np.where(var > 0, var, 1.0)
    tau_m = 1.0 + 2.0 * np.cumsum(rho[1:], axis=0)  # tau(M), M = 1 .. n-1
    m = np.arange(1, n).reshape((-1,) + (1,) * (x.ndim - 1))
    ok = m >= 5.0 * tau_m
    first = np.where(ok.any(axis=0), ok.argmax(axis=0), n - 2)
    tau = np.take_along_axis(tau_m, first[None], axis=0)[0]
    return np.where(var > 0, np.clip(tau, 1.0, n), 1.0)


def steady_band(time: np.ndarray, omega: float, lift: np.ndarray, std_filter: np.ndarray,
                std_model: np.ndarray, kappa: float) -> np.ndarray:
    """One-sigma band of the steady (last-revolution mean) lift, N/m, shape (n_bl, n_s).

    The steady value is a mean over the ``n`` samples of the last revolution: its
    estimation noise is the per-step filter sigma times ``sqrt(tau / n)``, ``tau`` the
    integrated autocorrelation time of the reconstructed lift's own fluctuations over that
    revolution (:func:`integrated_autocorrelation_time`; a real periodic variation of the
    lift counts as noise there, which only widens the band). The model error is a bias
    and does not average out: its per-step sigma is averaged as it is.

    Parameters
    ----------
    time : ndarray, shape (n_t,), s
    omega : float, rad/s
    lift, std_filter, std_model : ndarray, shape (n_t, n_bl, n_s), N/m
    kappa : float
        NIS variance factor.
    """
    from rotorid.lift import last_revolution_mean

    t = np.asarray(time, dtype=float)
    sel = t >= t[-1] - 2.0 * np.pi / omega - 1e-12
    n = int(np.count_nonzero(sel))
    tau = integrated_autocorrelation_time(np.asarray(lift)[sel])
    s_f = last_revolution_mean(t, std_filter, omega) * np.sqrt(np.minimum(1.0, tau / max(n, 1)))
    s_m = last_revolution_mean(t, std_model, omega)
    return np.sqrt(kappa * s_f**2 + s_m**2)


#: Samples per revolution on which the lag alternative's lift is reconstructed (its error
#: is a one-revolution envelope of a 1-2/rev difference).
ALTERNATIVE_SAMPLES_PER_REV = 120


def turn_about_hinges(position_rot: np.ndarray, velocity_rot: np.ndarray,
                      dzeta: np.ndarray, dbeta: np.ndarray, lag_offset: float,
                      flap_offset: float, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """The estimated blade turned rigidly about its flap hinge, then its lag hinge.

    Parameters
    ----------
    position_rot, velocity_rot : ndarray, shape (n_t, n_bl, n_b, 3), m and m/s
        Body positions and (absolute) velocities on the hub-rotating axes.
    dzeta, dbeta : ndarray, shape (n_t, n_bl), rad
        Rotation about ``e_z`` through the lag hinge ``(lag_offset, 0, 0)`` (positive:
        lead) and about ``-e_y`` through the flap hinge ``(flap_offset, 0, 0)`` (positive:
        up).
    lag_offset, flap_offset : float, m
    omega : float, rad/s

    Returns
    -------
    position, velocity : ndarray, shape (n_t, n_bl, n_b, 3)
        ``x' = T(x)`` with ``T`` the two rigid turns; ``v' = Omega e_z x x' + R v_rel``,
        ``v_rel = v - Omega e_z x x`` the velocity relative to the hub's rotation turned
        with the blade (``R`` the turns' rotation).
    """
    p = np.asarray(position_rot, dtype=float)
    v = np.asarray(velocity_rot, dtype=float)
    spin = lambda x: np.stack([-omega * x[..., 1], omega * x[..., 0],  # noqa: E731
                               np.zeros_like(x[..., 0])], axis=-1)
    rel = v - spin(p)
    cb, sb = np.cos(dbeta)[..., None], np.sin(dbeta)[..., None]
    cz, sz = np.cos(dzeta)[..., None], np.sin(dzeta)[..., None]

    def flap(x, about):
        return np.stack([about + cb * (x[..., 0] - about) - sb * x[..., 2], x[..., 1],
                         sb * (x[..., 0] - about) + cb * x[..., 2]], axis=-1)

    def lag(x, about):
        return np.stack([about + cz * (x[..., 0] - about) - sz * x[..., 1],
                         sz * (x[..., 0] - about) + cz * x[..., 1], x[..., 2]], axis=-1)

    x2 = lag(flap(p, flap_offset), lag_offset)
    rel2 = lag(flap(rel, 0.0), 0.0)
    return x2, spin(x2) + rel2


def rotate_about_lag_hinge(position_rot: np.ndarray, velocity_rot: np.ndarray,
                           dzeta: np.ndarray, offset: float, omega: float
                           ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`turn_about_hinges` about the lag hinge only."""
    return turn_about_hinges(position_rot, velocity_rot, dzeta, np.zeros_like(dzeta), offset,
                             0.0, omega)


def forward_model_error(rotor: RotorSpec, aero: AeroSpec, lift_spec: LiftSpec,
                        time: np.ndarray, r_bodies: np.ndarray, velocity_rot: np.ndarray,
                        flight: FlightInputs, lift: np.ndarray, dzeta: np.ndarray,
                        dbeta: np.ndarray, cov_periodic: np.ndarray,
                        load_scale: np.ndarray | None, window: int
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forward flight: the model-error terms of the azimuthally varying lift (N/m).

    One more reconstruction of the lift, on :data:`ALTERNATIVE_SAMPLES_PER_REV` steps per
    revolution (the terms are one-revolution envelopes), from the estimated blade turned
    about its hinges to where their balances put it (:func:`turn_about_hinges`): about
    the lag hinge by ``dzeta``, the angle of :func:`lag_dynamics` minus the estimated lag
    angle, and about the flap hinge by ``dbeta``, minus the one-revolution mean of
    :func:`flap_balance_error` (a steady balance: the flap's 1/rev dynamics are near
    resonance, so only its mean is used). It carries the periodic kinematic-consistency
    covariance (:func:`kinematic_periodic_covariance`) through the linearised lift formula
    at the same time (linearised about the turned blade: the sensitivities of a blade
    turned by a few degrees differ from the estimate's by that order). Every term is
    interpolated linearly in time to every step.

    In forward flight the free stream's components at a section depend on the direction
    of the span line: a lag angle off by ``d zeta`` changes the section's tangential
    velocity by about ``mu Omega R d zeta cos psi``, a flap angle off by ``d beta`` its
    normal velocity by about ``mu Omega R d beta cos psi``: 1/rev lift errors (in hover
    they are invisible: the rotation's velocity does not depend on these angles). A layout
    that does not observe the lag motion keeps the filter model's lag angle, e.g. -8.8 deg
    against the balance's -1.7 deg on ``configs/forward.yaml`` ``table2``
    (docs/results.md).

    Parameters
    ----------
    lift : ndarray, shape (n_t, n_bl, n_s), N/m
        The reconstruction (the seed's kinematics).
    dzeta, dbeta : ndarray, shape (n_t, n_bl), rad
        The turns (:func:`turn_about_hinges`); zeros without hinges.
    cov_periodic : ndarray, shape (n_t, n_bl, 2 n_b, 2 n_b), m^2/s^2
    window : int
        Samples in one revolution.

    Returns
    -------
    s_periodic, s_hinge, s_hinge_mean : ndarray, shape (n_t, n_bl, n_s), N/m
        The propagated ``cov_periodic``; the one-revolution moving RMS of the turned
        blade's lift minus ``lift``; the absolute value of its one-revolution moving mean
        (the part that does not average out of the revolution-mean lift).
    """
    from scipy.interpolate import interp1d

    t = np.asarray(time, dtype=float)
    k = max(1, window // ALTERNATIVE_SAMPLES_PER_REV)
    idx = np.arange(0, t.size, k)
    if idx[-1] != t.size - 1:
        idx = np.append(idx, t.size - 1)
    off = {h.kind: h.offset for h in rotor.hinges}
    pos, vel = turn_about_hinges(np.asarray(flight.position_rot)[idx],
                                 np.asarray(velocity_rot)[idx], np.asarray(dzeta)[idx],
                                 np.asarray(dbeta)[idx], off.get("lag", 0.0),
                                 off.get("flap", 0.0), rotor.omega)
    sub = replace(flight, time=t[idx], hub_azimuth=np.asarray(flight.hub_azimuth)[idx],
                  controls=np.asarray(flight.controls)[idx], position_rot=pos)
    alt = reconstruct_lift(rotor, aero, r_bodies, vel, np.asarray(cov_periodic)[idx],
                           lift_spec.n_stations, None,
                           load_scale=None if load_scale is None else np.asarray(load_scale)[idx],
                           flight=sub)
    d = alt.lift - np.asarray(lift)[idx]
    w = max(1, int(round(window / k)))
    out = (alt.lift_std, np.sqrt(moving_mean(d * d, w)), np.abs(moving_mean(d, w)))
    if idx.size == t.size:
        return out
    return tuple(interp1d(t[idx], a, axis=0, assume_sorted=True)(t) for a in out)


def revolution_samples(time: np.ndarray, omega: float) -> int:
    """Samples in one revolution at the record's median step (at least 1)."""
    t = np.asarray(time, dtype=float)
    if t.size < 2 or omega <= 0:
        return 1
    return int(max(1, round(2.0 * np.pi / omega / float(np.median(np.diff(t))))))


@dataclass(frozen=True)
class BandedLift:
    """The lift reconstruction with bands that include model error.

    Attributes
    ----------
    lift : LiftReconstruction
        ``lift.lift_std`` is the **total** one-sigma band of dL/dr (N/m),
        ``sqrt(kappa s_f^2 + s_m^2)``.
    lift_std_filter : ndarray, shape (n_t, n_bl, n_s), N/m
        The filter's covariance alone, propagated (uncalibrated ``s_f``).
    lift_std_model : ndarray, shape (n_t, n_bl, n_s), N/m
        The reconstruction's model-error term ``s_m`` (zeros when switched off).
    steady_lift_std : ndarray, shape (n_bl, n_s), N/m
        The band of the steady (last-revolution mean) lift, :func:`steady_band`.
    nis_factor : float
        ``kappa`` (1 when the calibration is switched off).
    p_std : ndarray, shape (n_t, n_bl, n_p), N
        Total band of the direct inputs: ``sqrt(kappa P_input + s_p^2)``.
    p_std_model : ndarray, shape (n_t, n_bl, n_p), N
        Their model-error term ``s_p`` (zeros when switched off).
    body_lift : ndarray, shape (n_t, n_bl, n_p), N
        The reconstructed lift integrated over each input body.
    hinge_angles_std : ndarray, shape (n_t, n_bl, n_h), rad or None
        ``sqrt(kappa) *`` the filter's hinge-angle standard deviation; for the lag hinge,
        with the model-error term ``hinge_angles_std_model`` added in quadrature.
    steady_lift_std_model : ndarray, shape (n_bl, n_s), N/m, or None
        The model-error term of ``steady_lift_std`` (its last-revolution mean): in forward
        flight without the 1-2/rev envelopes, which average out of the mean.
    hinge_angles_std_model : ndarray, shape (n_t, n_bl, n_h), rad or None
        One-revolution moving RMS of the estimated lag angle minus
        :func:`lag_balance_angle` of the reconstructed in-plane loads, and of
        :func:`flap_balance_error` for the flap hinge (0 for other hinges).
    """

    lift: LiftReconstruction
    lift_std_filter: np.ndarray
    lift_std_model: np.ndarray
    steady_lift_std: np.ndarray
    nis_factor: float
    p_std: np.ndarray
    p_std_model: np.ndarray
    body_lift: np.ndarray
    hinge_angles_std: np.ndarray | None
    hinge_angles_std_model: np.ndarray | None = None
    steady_lift_std_model: np.ndarray | None = None


def reconstruct_with_band(
    rotor: RotorSpec,
    aero: AeroSpec,
    lift_spec: LiftSpec,
    time: np.ndarray,
    r_bodies: np.ndarray,
    position_fixed: np.ndarray,
    hub_azimuth: np.ndarray,
    velocity_rot: np.ndarray,
    velocity_cov: np.ndarray,
    p: np.ndarray,
    p_cov: np.ndarray,
    input_index: list[int],
    nis: np.ndarray,
    n_measurements: int,
    hinge_angles_std: np.ndarray | None = None,
    load_scale: np.ndarray | None = None,
    progress: Callable[[int], None] | None = None,
    hinge_angles: np.ndarray | None = None,
    hinge_names: tuple[str, ...] = (),
    controls: np.ndarray | None = None,
) -> BandedLift:
    """Reconstruct the lift (seed 5.3) and every band with its model error (module doc).

    Parameters
    ----------
    rotor, aero, lift_spec : RotorSpec, AeroSpec, LiftSpec
    time : ndarray, shape (n_t,), s
    r_bodies : ndarray, shape (n_b,), m
    position_fixed : ndarray, shape (n_t, n_bl, n_b, 3), m
    hub_azimuth : ndarray, shape (n_t,), rad
    velocity_rot : ndarray, shape (n_t, n_bl, n_b, 3), m/s
    velocity_cov : ndarray, shape (n_t, n_bl, 2 n_b, 2 n_b), m^2/s^2
        Filter covariance of ``[v_i2, v_i3]`` of the bodies.
    p : ndarray, shape (n_t, n_bl, n_p), N
    p_cov : ndarray, shape (n_t, n_bl, n_p, n_p), N^2
    input_index : list of int
        0-based body index of each input.
    nis : ndarray, shape (n_t,), -
    n_measurements : int
        The NIS's degrees of freedom.
    hinge_angles_std : ndarray, shape (n_t, n_bl, n_h), rad, optional
        The filter's standard deviation of the hinge angles.
    load_scale : ndarray, shape (n_t,), optional
    progress : callable, optional
    hinge_angles : ndarray, shape (n_t, n_bl, n_h), rad, optional
        The estimated hinge angles (the lag angle's model error needs them).
    hinge_names : tuple of str
        Kind of each hinge column (``"lag"``, ``"flap"``).
    controls : ndarray, shape (n_t, 3), rad, optional
        Forward flight: the applied pitch controls ``theta0, theta1c, theta1s`` (known
        inputs), for :class:`rotorid.lift.FlightInputs`.
    """
    om = rotor.omega
    win = revolution_samples(time, om)
    kappa = nis_variance_factor(nis, n_measurements) if lift_spec.band_nis_calibration else 1.0
    cov_model = None
    if lift_spec.band_model_error:
        pos_rot = rotating_positions(position_fixed, hub_azimuth)
        cov_model = model_error_covariance(
            velocity_model_error(pos_rot, velocity_rot, om, win), n_bodies=len(r_bodies))
    flight = None
    if controls is not None:
        flight = FlightInputs(np.asarray(time, dtype=float), np.asarray(hub_azimuth, dtype=float),
                              np.asarray(controls, dtype=float),
                              rotating_positions(position_fixed, hub_azimuth))
    rec = reconstruct_lift(rotor, aero, r_bodies, velocity_rot, velocity_cov,
                           lift_spec.n_stations, progress, load_scale=load_scale,
                           v_cov_model=cov_model, flight=flight)
    s_f = rec.lift_std
    s_m = rec.lift_std_model if rec.lift_std_model is not None else np.zeros_like(s_f)
    s_m_steady = s_m
    lag_motion = None
    if flight is not None and lift_spec.band_model_error:
        dzeta = dbeta = np.zeros(np.shape(hub_azimuth) + (rotor.n_blades,))
        if hinge_angles is not None and "lag" in hinge_names and rec.inplane_force is not None:
            v_rot = np.asarray(velocity_rot, dtype=float)
            lag_motion = lag_dynamics(rotor, time, rec.r, rec.inplane_force, r_bodies,
                                      flight.position_rot[..., 2], v_rot[..., 2])
        if lag_motion is not None:
            dzeta = lag_motion[0] - np.asarray(hinge_angles, dtype=float)[
                ..., hinge_names.index("lag")]
        if hinge_angles is not None and "flap" in hinge_names:
            d_beta = flap_balance_error(rotor, rec.r, rec.lift, r_bodies,
                                        np.asarray(position_fixed, dtype=float)[..., 2])
            if d_beta is not None:
                dbeta = -moving_mean(d_beta, win)
        cov_per = kinematic_periodic_covariance(time, flight.position_rot, velocity_rot, om, win)
        s_per, s_hinge, s_hinge_mean = forward_model_error(
            rotor, aero, lift_spec, time, r_bodies, velocity_rot, flight, rec.lift, dzeta,
            dbeta, cov_per, load_scale, win)
        s_m = np.sqrt(s_m**2 + s_per**2 + s_hinge**2)
        # the revolution mean: the 1-2/rev parts average out, the hinge turn's mean does not
        s_m_steady = np.sqrt(s_m_steady**2 + s_hinge_mean**2)
    total = np.sqrt(kappa * s_f**2 + s_m**2)
    edges = body_edges(r_bodies, rotor.root_radius, rotor.radius)
    body = body_integrated_lift(rec.r, rec.lift, edges)[..., input_index]
    p_var = kappa * np.maximum(np.diagonal(p_cov, axis1=-2, axis2=-1), 0.0)
    sp_m = (input_model_error(p, body, win) if lift_spec.band_model_error
            else np.zeros_like(p_var))
    h_std = h_model = None
    if hinge_angles_std is not None:
        h_f = np.asarray(hinge_angles_std, dtype=float)
        h_model = np.zeros_like(h_f)
        if (lift_spec.band_model_error and hinge_angles is not None and "lag" in hinge_names
                and rec.inplane_force is not None):
            zeta_eq = (lag_balance_angle(rotor, rec.r, rec.inplane_force)
                       if lag_motion is None else lag_motion[0])
            if zeta_eq is not None:
                j = hinge_names.index("lag")
                d = np.asarray(hinge_angles, dtype=float)[..., j] - zeta_eq
                h_model[..., j] = np.sqrt(moving_mean(d * d, win))
        if lift_spec.band_model_error and "flap" in hinge_names:
            d_beta = flap_balance_error(rotor, rec.r, rec.lift, r_bodies,
                                        np.asarray(position_fixed, dtype=float)[..., 2])
            if d_beta is not None:
                h_model[..., hinge_names.index("flap")] = np.sqrt(moving_mean(d_beta**2, win))
        h_std = np.sqrt(kappa * h_f**2 + h_model**2)
    return BandedLift(
        lift=replace(rec, lift_std=total), lift_std_filter=s_f, lift_std_model=s_m,
        steady_lift_std=steady_band(time, om, rec.lift, s_f, s_m_steady, kappa), nis_factor=kappa, p_std=np.sqrt(p_var + sp_m**2), p_std_model=sp_m, body_lift=body,
        hinge_angles_std=h_std, hinge_angles_std_model=h_model,
        steady_lift_std_model=last_revolution_mean(time, s_m_steady, om),
    )
