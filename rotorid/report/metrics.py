"""The report's numbers (``metrics.json``): pure functions of the loaded artefacts.

Definitions are in ``docs/metrics.md``. In short: "steady" is the mean over the last full
revolution (:func:`rotorid.lift.last_revolution_mean`); a *distribution error* is the
largest absolute difference over the stations divided by the largest absolute reference
value over the same stations, in percent (:func:`distribution_error_pct`). This is the
only place where the estimates meet the reference's truth (house rule).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import chi2, norm

from rotorid.aero.trim import flapping_harmonics
from rotorid.lift import last_revolution_mean
from rotorid.report.inputs import EstimateData, LiftData, ReportInputs

#: The top-level keys of ``metrics.json``, in order.
METRIC_KEYS: tuple[str, ...] = (
    "thrust_N",
    "flapping_deg",
    "inflow_lambda_i",
    "tip_displacement_z_m",
    "displacement_rel_error_pct",
    "velocity_y_rel_error_pct",
    "lift_direct_rel_error_pct",
    "lift_reconstructed_rel_error_pct",
    "lift_band_coverage",
    "lift_band_sharpness",
    "coverage",
    "stage_seconds",
    "filter_steps_per_second",
    "filter_realtime_factor",
    "n_measurements",
    "nis_mean",
    "nis_fraction_in_95pct_bounds",
    "smoother",
)

#: The metrics of a smoothed layout that ``smoother`` compares, filtered against smoothed
#: (the other keys report the smoothed estimate of such a layout).
SMOOTHER_COMPARED: tuple[str, ...] = (
    "displacement_rel_error_pct",
    "velocity_y_rel_error_pct",
    "lift_direct_rel_error_pct",
    "lift_reconstructed_rel_error_pct",
    "lift_band_coverage",
)


class MetricError(ValueError):
    """A metric that cannot be computed or is not finite (names the key)."""


# ----------------------------------------------------------------------------- kernels


def distribution_error_pct(reference: np.ndarray, other: np.ndarray) -> float:
    """Distribution error of ``other`` against ``reference``, percent.

    Parameters
    ----------
    reference, other : ndarray, shape (..., n_s)
        Distributions over the same stations (last axis); leading axes (e.g. blades) are
        evaluated separately and the largest error is returned.

    Returns
    -------
    float
        ``max over leading axes of 100 max_s |other - reference| / max_s |reference|``.
    """
    ref = np.atleast_2d(np.asarray(reference, dtype=float))
    oth = np.atleast_2d(np.asarray(other, dtype=float))
    ref = ref.reshape(-1, ref.shape[-1])
    oth = np.broadcast_to(oth.reshape(-1, oth.shape[-1]), ref.shape)
    num = np.max(np.abs(oth - ref), axis=-1)
    den = np.max(np.abs(ref), axis=-1)
    return float(np.max(100.0 * num / den))


def pointwise_error_pct(reference: np.ndarray, other: np.ndarray) -> np.ndarray:
    """Signed ``100 (other - reference) / max_s |reference|`` per station (the figures' error).

    Its largest absolute value is :func:`distribution_error_pct`.
    """
    ref = np.asarray(reference, dtype=float)
    return 100.0 * (np.asarray(other, dtype=float) - ref) / np.max(
        np.abs(ref), axis=-1, keepdims=True
    )


def rms_error_pct(reference: np.ndarray, other: np.ndarray) -> float:
    """``100 RMS(other - reference) / RMS(reference)`` over every element."""
    ref = np.asarray(reference, dtype=float)
    err = np.asarray(other, dtype=float) - ref
    return float(100.0 * np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(ref**2)))


#: Nominal probability contents of the calibration table (``coverage``), in percent.
COVERAGE_LEVELS: tuple[int, ...] = (50, 90, 95)


def gaussian_half_width(level: float) -> float:
    """Half-width in standard deviations of the central ``level`` (0-1) Gaussian band."""
    return float(norm.ppf(0.5 + 0.5 * level))


def band_coverage(reference: np.ndarray, estimate: np.ndarray, std: np.ndarray,
                  level: float = 0.95) -> float:
    """Fraction of entries with ``|reference - estimate| <= z std``, ``z`` of ``level``.

    ``z = 1.96`` for the nominal 95 % band. NaN standard deviations count as outside.
    """
    ref, est, sd = (np.asarray(a, dtype=float) for a in (reference, estimate, std))
    inside = np.abs(ref - est) <= gaussian_half_width(level) * sd
    return float(np.mean(inside))


def band_sharpness(reference: np.ndarray, estimate: np.ndarray, std: np.ndarray,
                   level: float = 0.95) -> float:
    """Mean half-width of the ``level`` band over the RMS error (same entries), -.

    A calibrated Gaussian band gives about ``z`` (1.96 at 95 %); a band far wider than the
    error it has to hold gives more.
    """
    ref, est, sd = (np.asarray(a, dtype=float) for a in (reference, estimate, std))
    rms = float(np.sqrt(np.mean((est - ref) ** 2)))
    return float(gaussian_half_width(level) * np.mean(sd) / rms) if rms > 0 else float("inf")


def lift_at_reference_stations(inputs: ReportInputs, lift: LiftData
                               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Steady reference lift and the steady reconstruction and band at the reference's
    own aero stations inside the reconstruction's range (where the truth is computed: the
    smooth reconstruction is interpolated there, not the reference's piecewise-linear
    profile to the reconstruction stations).

    Returns
    -------
    r : ndarray, shape (n_in,), m
    reference, estimate, std : ndarray, shape (n_bl, n_in), N/m
    """
    ref = inputs.reference
    r = ref.station_radius
    inside = (r >= lift.station_radius[0] - 1e-12) & (r <= lift.station_radius[-1] + 1e-12)
    r = r[inside]
    return (r, ref.steady_lift[:, inside],
            interp_along(r, lift.station_radius, lift.steady_lift),
            interp_along(r, lift.station_radius, lift.steady_lift_std))


def interp_along(r_new: np.ndarray, r: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values[..., n]`` given at radii ``r`` (n,) onto ``r_new``.

    Returns shape ``values.shape[:-1] + r_new.shape``.
    """
    r = np.asarray(r, dtype=float)
    order = np.argsort(r, kind="stable")
    r, v = r[order], np.asarray(values, dtype=float)[..., order]
    x = np.asarray(r_new, dtype=float).ravel()
    if r.size < 2 or np.any(np.diff(r) <= 0.0) or not np.all(np.isfinite(v)):
        flat = v.reshape(-1, v.shape[-1])  # the general case: numpy's own, row by row
        out = np.stack([np.interp(x, r, row) for row in flat])
        return out.reshape(v.shape[:-1] + np.shape(r_new))
    # np.interp's arithmetic on every row at once (bit for bit: the same slope and the same
    # end and node cases), instead of one call per row of a (time x blade x ...) history
    n = r.size
    j = np.clip(np.searchsorted(r, x, side="right") - 1, 0, n - 2)
    slope = (v[..., j + 1] - v[..., j]) / (r[j + 1] - r[j])
    out = slope * (x - r[j]) + v[..., j]
    on_node = x == r[j]
    out = np.where(on_node, v[..., j], out)
    out = np.where(x >= r[-1], v[..., -1:], out)
    out = np.where(x < r[0], v[..., :1], out)
    return out.reshape(v.shape[:-1] + np.shape(r_new))


def last_revolutions(time: np.ndarray, omega: float, n_rev: float) -> np.ndarray:
    """Boolean mask of the time points in the last ``n_rev`` revolutions."""
    return time >= time[-1] - n_rev * 2.0 * np.pi / omega - 1e-12


def velocity_bodies(n_bodies: int) -> list[int]:
    """0-based indices of the bodies of the y-velocity comparison.

    ``elem3`` and ``elem4`` (indices 2, 3) when the blade has at least four bodies (the
    seed's Figs. 12-13), otherwise the two outermost bodies (or the only one).
    """
    if n_bodies >= 4:
        return [2, 3]
    return list(range(max(0, n_bodies - 2), n_bodies))


def parse_body(name: str) -> int | None:
    """0-based index of a body name ``elemK`` (K >= 1), None for any other name."""
    m = re.fullmatch(r"elem([1-9][0-9]*)", name)
    return None if m is None else int(m.group(1)) - 1


def body_index(name: str) -> int:
    """0-based index of body ``elemK``.

    Raises
    ------
    MetricError
        If ``name`` is not a body name ``elemK``.
    """
    k = parse_body(name)
    if k is None:
        raise MetricError(f"{name!r} is not a user-model body name (elem1 ... elemN)")
    return k


#: Probability content of the NIS bounds (two-sided).
NIS_CONFIDENCE = 0.95


@dataclass(frozen=True)
class NisSummary:
    """NIS of a run against its chi-square distribution.

    Attributes
    ----------
    dof : int
        Degrees of freedom: the number of measured channels (all blades).
    mean : float
        Mean NIS over the finite steps (its expectation is ``dof``).
    lower, upper : float
        Per-step two-sided :data:`NIS_CONFIDENCE` bounds, chi-square with ``dof``.
    fraction_inside : float
        Fraction of finite steps with ``lower <= NIS <= upper`` (0.95 when consistent).
    window : int
        Steps of the moving mean (one revolution).
    mean_lower, mean_upper : float
        Bounds of a ``window``-step mean of independent NIS values:
        ``chi2.ppf(q, window dof) / window``.
    """

    dof: int
    mean: float
    lower: float
    upper: float
    fraction_inside: float
    window: int
    mean_lower: float
    mean_upper: float


def nis_summary(nis: np.ndarray, dof: int, window: int) -> NisSummary:
    """:class:`NisSummary` of ``nis`` (shape (n_t,), NaN rows ignored)."""
    a = (1.0 - NIS_CONFIDENCE) / 2.0
    ok = np.isfinite(nis)
    vals = nis[ok]
    lo, hi = float(chi2.ppf(a, dof)), float(chi2.ppf(1.0 - a, dof))
    inside = float(np.mean((vals >= lo) & (vals <= hi))) if vals.size else float("nan")
    return NisSummary(
        dof=dof, mean=float(np.mean(vals)) if vals.size else float("nan"), lower=lo, upper=hi,
        fraction_inside=inside, window=window,
        mean_lower=float(chi2.ppf(a, window * dof) / window),
        mean_upper=float(chi2.ppf(1.0 - a, window * dof) / window),
    )


# ----------------------------------------------------------------------------- derived fields


def estimate_steady_displacement_z(est: EstimateData, omega: float) -> np.ndarray:
    """Steady vertical displacement of the estimated body centres, shape (n_bl, n_b), m."""
    return last_revolution_mean(est.time, est.position_fixed[..., 2], omega)


def reference_velocity_y_at_bodies(inputs: ReportInputs, r_bodies: np.ndarray) -> np.ndarray:
    """Reference fixed-frame y-velocity at body radii, shape (n_t, n_bl, n_b), m/s."""
    case = inputs.reference.aero
    return interp_along(r_bodies, case.node_radius, case.velocity_fixed[..., 1])


def reference_lift_at(inputs: ReportInputs, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Steady reference lift at radii ``r`` inside the reference station range.

    Returns
    -------
    mask : ndarray of bool, shape (n_s,)
        Stations inside ``[min, max]`` of the reference stations.
    lift : ndarray, shape (n_bl, n_in), N/m
        Reference steady lift interpolated at ``r[mask]``.
    """
    ref = inputs.reference
    lo, hi = ref.station_radius[0], ref.station_radius[-1]
    mask = (r >= lo - 1e-12) & (r <= hi + 1e-12)
    return mask, interp_along(r[mask], ref.station_radius, ref.steady_lift)


def stage_label(file_name: str, stage: str) -> str:
    """``estimate [table2]`` for per-layout artefacts, else the stage name."""
    if stage in ("estimate", "reconstruct-lift"):
        layout = Path(file_name).stem.split("_", 1)[1]
        return f"{stage} [{layout}]"
    return stage


# ----------------------------------------------------------------------------- metrics


def flapping_deg(time: np.ndarray, flap: np.ndarray, omega: float) -> dict[str, float]:
    """First flapping harmonics of the last revolution, mean over the blades, deg.

    Parameters
    ----------
    time : ndarray, shape (n_t,), s
    flap : ndarray, shape (n_t, n_bl), rad
        Flap hinge angle (positive up, relative to the shaft) of each blade.
    omega : float, rad/s

    Returns
    -------
    dict
        ``{"beta0", "beta1c", "beta1s"}``: :func:`rotorid.aero.trim.flapping_harmonics` over the
        samples of the last revolution in each blade's azimuth ``psi_b = Omega t + 2 pi b /
        n_bl`` (``docs/forward_flight.md``), averaged over the blades, degrees.
    """
    t = np.asarray(time, dtype=float)
    sel = t > t[-1] - 2.0 * np.pi / omega + 1e-9 * (t[-1] - t[0])
    n_bl = flap.shape[1]
    out = np.zeros(3)
    for b in range(n_bl):
        psi = omega * t[sel] + 2.0 * np.pi * b / n_bl
        out += np.array(flapping_harmonics(psi, flap[sel, b])) / n_bl
    b0, b1c, b1s = np.degrees(out)
    return {"beta0": float(b0), "beta1c": float(b1c), "beta1s": float(b1s)}


def flight_summary(reference: Mapping[str, Any] | None, user_model: Mapping[str, Any] | None,
                   omega: float) -> dict[str, Any]:
    """The models' steady flight condition, for ``rotorid simulate`` (forward flight too).

    Parameters
    ----------
    reference, user_model : mapping or None
        Datasets of ``reference.h5`` / ``user_model.h5`` (``time``, ``aero/thrust``,
        ``aero/hinge_angles``, ``aero/hinge_names``; the reference's ``aero/controls`` and
        ``aero/hub_coefficients`` when present); None for a model not simulated.
    omega : float, rad/s

    Returns
    -------
    dict
        ``{"thrust_N": {model: float}, "flapping_deg": {model: {beta0, beta1c, beta1s}},
        "controls_deg": {model: {theta0, theta1c, theta1s}}, "hub_coefficients": {model:
        {C_T, C_L, C_M}}}``: last-revolution means (the controls: the last applied), the
        flapping as :func:`flapping_deg`.
    """
    out: dict[str, dict[str, Any]] = {"thrust_N": {}, "flapping_deg": {}, "controls_deg": {},
                                      "hub_coefficients": {}}
    for name, d in (("reference", reference), ("user_model", user_model)):
        if d is None:
            continue
        t = np.asarray(d["time"], dtype=float)
        out["thrust_N"][name] = float(last_revolution_mean(t, np.asarray(d["aero/thrust"]),
                                                           omega))
        if "aero/hinge_angles" in d:
            angles = np.asarray(d["aero/hinge_angles"], dtype=float)
            kinds = [str(k.decode() if isinstance(k, bytes) else k)
                     for k in np.asarray(d.get("aero/hinge_names", []))]
            if "flap" in kinds:
                out["flapping_deg"][name] = flapping_deg(t, angles[..., kinds.index("flap")],
                                                         omega)
        if "aero/controls" in d:
            c = np.degrees(np.asarray(d["aero/controls"], dtype=float)[-1])
            out["controls_deg"][name] = {"theta0": float(c[0]), "theta1c": float(c[1]),
                                         "theta1s": float(c[2])}
        if "aero/hub_coefficients" in d:
            cf = last_revolution_mean(t, np.asarray(d["aero/hub_coefficients"], dtype=float),
                                      omega)
            out["hub_coefficients"][name] = {"C_T": float(cf[0]), "C_L": float(cf[1]),
                                             "C_M": float(cf[2])}
    return {k: v for k, v in out.items() if v}


def compute_metrics(inputs: ReportInputs, omega: float) -> dict[str, dict[str, float]]:
    """All the report's metrics (the content of ``metrics.json``).

    Parameters
    ----------
    inputs : ReportInputs
    omega : float, rad/s
        Rotor speed (the revolution over which "steady" values are averaged).

    Returns
    -------
    dict
        ``{key: {sub-key: float}}`` with exactly the keys of :data:`METRIC_KEYS` (then
        :data:`rotorid.report.forward.FORWARD_METRIC_KEYS` when a lift is in forward
        flight); every value a finite float.

    Raises
    ------
    MetricError
        A value that is not finite, or an input needed by a metric that is missing.
    """
    ref, um = inputs.reference, inputs.user_model
    steady = lambda t, x: last_revolution_mean(t, x, omega)  # noqa: E731
    m: dict[str, dict[str, Any]] = {k: {} for k in METRIC_KEYS}

    m["thrust_N"] = {"reference": steady(ref.time, ref.thrust),
                     "user_model": steady(um.time, um.thrust)}
    if "flap" in ref.hinge_angles:
        m["flapping_deg"]["reference"] = flapping_deg(ref.time, ref.hinge_angles["flap"], omega)
    if "flap" in um.hinge_angles:
        m["flapping_deg"]["user_model"] = flapping_deg(um.time, um.hinge_angles["flap"], omega)
    m["inflow_lambda_i"] = {"reference": steady(ref.time, ref.lambda_i),
                            "user_model": steady(um.time, um.lambda_i)}

    # Displacements at the user-model body centres; blades averaged for the tip value.
    r_tip = float(um.aero.body_radius[-1])
    tip = m["tip_displacement_z_m"]
    disp = m["displacement_rel_error_pct"]
    for case in ("gravity", "aero"):
        rc, uc = ref.case(case), um.case(case)
        tip[f"reference_{case}"] = np.mean(
            interp_along(np.array([r_tip]), rc.node_radius, rc.steady_displacement_z)
        )
        tip[f"user_model_{case}"] = np.mean(uc.steady_displacement_z[:, -1])
        ref_at = interp_along(uc.body_radius, rc.node_radius, rc.steady_displacement_z)
        disp[f"user_model_{case}"] = distribution_error_pct(ref_at, uc.steady_displacement_z)
    rc = ref.aero
    for lay, est in inputs.estimates.items():
        z_est = estimate_steady_displacement_z(est, omega)
        tip[f"estimate_{lay}"] = np.mean(z_est[:, -1])
        ref_at = interp_along(est.body_radius, rc.node_radius, rc.steady_displacement_z)
        disp[f"estimate_{lay}"] = distribution_error_pct(ref_at, z_est)

    for lay, est in inputs.estimates.items():
        if est.time.shape != ref.time.shape or not np.allclose(est.time, ref.time, rtol=0, atol=1e-9):
            raise MetricError(
                f"velocity_y_rel_error_pct: estimate_{lay}.h5 and reference.h5 have "
                "different time grids"
            )
        idx = velocity_bodies(est.body_radius.size)
        sel = last_revolutions(est.time, omega, 2.0)
        v_ref = reference_velocity_y_at_bodies(inputs, est.body_radius[idx])[sel]
        v_est = est.velocity_fixed[sel][..., idx, 1]
        m["velocity_y_rel_error_pct"][lay] = rms_error_pct(v_ref, v_est)

        p_steady = steady(est.time, est.p)  # (n_bl, n_p)
        body_steady = steady(ref.time, ref.body_lift)  # (n_bl, n_b)
        errs = []
        for j, name in enumerate(est.input_bodies):
            b = body_index(name)
            if not 0 <= b < body_steady.shape[1]:
                raise MetricError(f"lift_direct_rel_error_pct: input body {name!r} not in reference")
            ref_b = body_steady[:, b]
            errs.append(np.max(100.0 * np.abs(p_steady[:, j] - ref_b) / np.abs(ref_b)))
        if not errs:
            raise MetricError(f"lift_direct_rel_error_pct: estimate_{lay}.h5 has no input")
        m["lift_direct_rel_error_pct"][lay] = max(errs)

    band_mean: dict[str, tuple[float, float]] = {}
    for lay, lift in inputs.lifts.items():
        mask, ref_lift = reference_lift_at(inputs, lift.station_radius)
        if not np.any(mask):
            raise MetricError(
                f"lift_reconstructed_rel_error_pct: lift_{lay}.h5 has no station inside "
                "the reference station range"
            )
        m["lift_reconstructed_rel_error_pct"][lay] = distribution_error_pct(
            ref_lift, lift.steady_lift[:, mask]
        )
        _, ref_at, est_at, sd_at = lift_at_reference_stations(inputs, lift)
        if ref_at.size == 0:
            raise MetricError(f"lift_band_coverage: lift_{lay}.h5 has no reference aero "
                              "station inside its station range")
        if lift.forward:
            # forward flight: the band over the disk (r x psi, last revolution); the
            # revolution-mean figures are kept as lift_band_{coverage,sharpness}_mean
            from rotorid.report.forward import disk_band

            band_mean[lay] = (band_coverage(ref_at, est_at, sd_at),
                              band_sharpness(ref_at, est_at, sd_at))
            try:
                ref_at, est_at, sd_at = disk_band(inputs, lift, omega)
            except ValueError as exc:
                raise MetricError(f"lift_band_coverage: {exc}") from None
        m["lift_band_coverage"][lay] = band_coverage(ref_at, est_at, sd_at)
        m["lift_band_sharpness"][lay] = band_sharpness(ref_at, est_at, sd_at)
        cov = m["coverage"]
        for q in COVERAGE_LEVELS:
            cov[f"{lay}.lift.{q}"] = band_coverage(ref_at, est_at, sd_at, q / 100)
        est = inputs.estimates[lay]
        sel = last_revolutions(lift.time, omega, 1.0)
        if lift.p_std is not None:
            idx = [body_index(n) for n in est.input_bodies]
            p_ref = ref.body_lift[sel][..., idx]
            for q in COVERAGE_LEVELS:
                cov[f"{lay}.inputs.{q}"] = band_coverage(p_ref, est.p[sel], lift.p_std[sel],
                                                         q / 100)
        if lift.hinge_angles is not None and lift.hinge_angles_std is not None:
            known = [j for j, h in enumerate(lift.hinge_names) if h in ref.hinge_angles]
            if known:
                h_ref = np.stack([ref.hinge_angles[lift.hinge_names[j]][sel] for j in known],
                                 axis=-1)
                h_est = lift.hinge_angles[sel][..., known]
                h_sd = lift.hinge_angles_std[sel][..., known]
                for q in COVERAGE_LEVELS:
                    cov[f"{lay}.hinges.{q}"] = band_coverage(h_ref, h_est, h_sd, q / 100)

    for file_name, prov in inputs.provenance.items():
        m["stage_seconds"][stage_label(file_name, prov.stage)] = prov.wall_seconds
    for lay in inputs.layouts:
        extra = inputs.provenance[f"estimate_{lay}.h5"].extra
        for key, attr in (("filter_steps_per_second", "steps_per_second"),
                          ("filter_realtime_factor", "realtime_factor")):
            if attr not in extra:
                raise MetricError(f"{key}: estimate_{lay}.h5 has no extra attribute {attr!r}")
            m[key][lay] = extra[attr]
    for lay, est in inputs.estimates.items():
        s = nis_summary(est.nis, est.dof, 1)
        m["n_measurements"][lay] = est.dof
        m["nis_mean"][lay] = s.mean
        m["nis_fraction_in_95pct_bounds"][lay] = s.fraction_inside
    m["smoother"] = smoother_comparison(inputs, omega, m)
    if any(lift.forward for lift in inputs.lifts.values()):
        from rotorid.report.forward import forward_metrics  # forward.py imports this module

        try:
            m.update(forward_metrics(inputs, omega))
        except ValueError as exc:
            raise MetricError(f"lift_disk_rms_error_pct: {exc}") from None
        for lay, (c, sh) in band_mean.items():
            m["lift_band_coverage_mean"][lay] = c
            m["lift_band_sharpness_mean"][lay] = sh
    return check_finite(m)


def smoother_comparison(inputs: ReportInputs, omega: float,
                        smoothed: Mapping[str, Mapping[str, Any]]) -> dict[str, float]:
    """The :data:`SMOOTHER_COMPARED` metrics of every smoothed layout, filtered and smoothed.

    Parameters
    ----------
    inputs : ReportInputs
    omega : float, rad/s
    smoothed : mapping
        The metrics computed from ``inputs`` (the smoothed estimates of those layouts).

    Returns
    -------
    dict
        ``{"<metric>.<layout>.filtered": v, "<metric>.<layout>.smoothed": v, ...}``;
        empty when no layout was smoothed.
    """
    lays = [lay for lay, e in inputs.estimates.items() if e.smoothed]
    if not lays:
        return {}
    filt = replace(inputs,
                   estimates={k: e.as_filtered() for k, e in inputs.estimates.items()},
                   lifts={k: x.as_filtered() for k, x in inputs.lifts.items()})
    mf = compute_metrics(filt, omega)
    out: dict[str, float] = {}
    for key in SMOOTHER_COMPARED:
        for lay in lays:
            sub = f"estimate_{lay}" if key == "displacement_rel_error_pct" else lay
            if sub in mf[key] and sub in smoothed[key]:
                out[f"{key}.{lay}.filtered"] = mf[key][sub]
                out[f"{key}.{lay}.smoothed"] = smoothed[key][sub]
    return out


def check_finite(metrics: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, float]]:
    """Convert every value to a float and check it is finite.

    Raises
    ------
    MetricError
        Naming the ``key.sub-key`` of the first non-finite or non-numeric value.
    """
    def convert(where: str, value: Any) -> Any:
        if isinstance(value, Mapping):  # one more level: flapping_deg.reference.beta0
            return {k: convert(f"{where}.{k}", v) for k, v in value.items()}
        try:
            v = float(np.asarray(value).item())
        except (TypeError, ValueError):
            raise MetricError(f"{where}: not a number ({value!r})") from None
        if not math.isfinite(v):
            raise MetricError(f"{where}: not finite ({v})")
        return v

    return {key: {name: convert(f"{key}.{name}", value) for name, value in sub.items()}
            for key, sub in metrics.items()}


def flat_items(sub: Mapping[str, Any]) -> list[tuple[str, float]]:
    """``(name, value)`` of one metric's sub-keys, nested ones as ``outer.inner``."""
    out: list[tuple[str, float]] = []
    for name, value in sub.items():
        if isinstance(value, Mapping):
            out += [(f"{name}.{k}", v) for k, v in flat_items(value)]
        else:
            out.append((name, value))
    return out


def input_harmonics_metrics(layout: str, time: np.ndarray, psi: np.ndarray, p: np.ndarray,
                            input_bodies: tuple[str, ...] | list[str],
                            body_lift: np.ndarray, n_harmonics: int = 2
                            ) -> dict[str, dict[str, float]]:
    """Tracking of the azimuthally varying inputs, per harmonic (forward flight, issue 14).

    The estimated inputs ``p`` against the reference's lift integrated over the same body
    (``aero/body_lift``), each decomposed into its azimuthal harmonics ``0 ..
    n_harmonics`` over the last whole revolution (:func:`rotorid.harmonics.
    harmonic_analysis`, on each blade's own azimuth); per harmonic the signed amplitude
    error and the phase lag of the estimate (:func:`rotorid.harmonics.compare_harmonics`),
    of the blade with the largest absolute value.

    Parameters
    ----------
    layout : str
    time : ndarray, shape (n_t,), s
        The common time grid of the estimate and the reference.
    psi : ndarray, shape (n_t, n_bl), rad
        Each blade's azimuth.
    p : ndarray, shape (n_t, n_bl, n_p), N
        Estimated inputs.
    input_bodies : sequence of str, length n_p
        Body of each input (``elem3``).
    body_lift : ndarray, shape (n_t, n_bl, n_b), N
        Reference lift per user-model body.
    n_harmonics : int

    Returns
    -------
    dict
        ``{"input_harmonics_error_pct": {"<layout>.<input>.<h>": %},
        "input_harmonics_lag_deg": {...: deg}}``; the lag of harmonic 0 is left out
        (a mean has no phase).

    Raises
    ------
    MetricError
        An input body the reference does not have, or a record shorter than a revolution.
    """
    from rotorid.harmonics import compare_harmonics, harmonic_analysis, last_revolution

    err: dict[str, float] = {}
    lag: dict[str, float] = {}
    n_bl = p.shape[1]
    for j, name in enumerate(input_bodies):
        b = body_index(name)
        if not 0 <= b < body_lift.shape[2]:
            raise MetricError(f"input_harmonics_error_pct: input body {name!r} not in reference")
        e_bl, l_bl = [], []
        for bl in range(n_bl):
            try:
                mask = last_revolution(time, psi[:, bl])
            except ValueError as exc:
                raise MetricError(f"input_harmonics_error_pct: {exc}") from None
            est = harmonic_analysis(time, psi[:, bl], p[:, bl, j], n_harmonics, mask)
            ref = harmonic_analysis(time, psi[:, bl], body_lift[:, bl, b], n_harmonics, mask)
            c = compare_harmonics(est, ref)
            e_bl.append(c.amplitude_error_pct)
            l_bl.append(c.phase_lag_deg)
        e, lg = np.array(e_bl), np.array(l_bl)  # (n_bl, H + 1)
        for h in range(n_harmonics + 1):
            worst = int(np.nanargmax(np.abs(e[:, h]))) if np.isfinite(e[:, h]).any() else 0
            err[f"{layout}.{name}.{h}"] = float(e[worst, h])
            if h > 0:
                worst = int(np.nanargmax(np.abs(lg[:, h]))) if np.isfinite(lg[:, h]).any() else 0
                lag[f"{layout}.{name}.{h}"] = float(lg[worst, h])
    return {"input_harmonics_error_pct": err, "input_harmonics_lag_deg": lag}
