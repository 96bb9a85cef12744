"""Forward-flight part of the report (issue 14): the lift around the rotor disk.

In forward flight the lift varies around the azimuth, so besides the hover report's
revolution means (which still apply, as the 0/rev part) the report shows and grades the lift
over the disk, ``r`` by ``psi``, over the last revolution:

* metrics (``docs/metrics.md``): ``lift_disk_rms_error_pct.<layout>``, the RMS over the
  last revolution, every blade and every reconstruction station inside the reference's
  station range of the reconstruction minus the reference (interpolated to the
  reconstruction's stations) over the RMS of the reference, %; and
  ``lift_harmonics_error_pct.<layout>.{0,1,2}``, the amplitude error of the 0, 1 and 2/rev
  harmonics of the lift at ``r/R = 0.865`` (:mod:`rotorid.harmonics`, amplitudes averaged
  over the blades, each blade fitted in its own azimuth), %; and the tracking of the
  unknown inputs per harmonic (``input_harmonics_error_pct``, ``input_harmonics_lag_deg``,
  :func:`rotorid.report.metrics.input_harmonics_metrics`);
* figures: the rotor disk (polar, reference, reconstruction and their difference, one
  colour scale for the first two), the lift against azimuth at ``r/R = 0.675, 0.865,
  0.965`` (the stations flight-test airloads are usually shown at) with the 95 % band, and
  the estimated against the reference inputs over one revolution.

A layout is in forward flight when its lift artefact has the ``forward/`` group
(:attr:`rotorid.report.inputs.LiftData.forward`). Pure functions of the loaded artefacts;
this is part of the report, the one place where estimates meet the reference's truth.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from matplotlib.figure import Figure

from rotorid.harmonics import compare_harmonics, harmonic_analysis
from rotorid.report.inputs import EstimateData, LiftData, ReportInputs
from rotorid.report.style import ReportStyle, blade_style, plt

__all__ = [
    "AIRLOAD_STATIONS",
    "FORWARD_BAND_NOTE",
    "HARMONIC_STATION",
    "FORWARD_METRIC_KEYS",
    "disk_lift",
    "disk_band",
    "forward_metrics",
    "lift_disk_rms_error_pct",
    "lift_harmonics_error_pct",
    "disk_figure",
    "azimuth_figure",
    "inputs_azimuth_figure",
    "RECORD_MISSING",
    "record_lift_harmonics",
    "record_disk_figure",
    "record_azimuth_figure",
    "record_inputs_azimuth_figure",
]

#: r/R of the lift-against-azimuth figure (flight-test airloads stations).
AIRLOAD_STATIONS = (0.675, 0.865, 0.965)
#: r/R of the harmonic metric.
HARMONIC_STATION = 0.865
#: Metric keys added to ``metrics.json`` when a layout is in forward flight.
FORWARD_METRIC_KEYS = ("lift_disk_rms_error_pct", "lift_harmonics_error_pct",
                       "input_harmonics_error_pct", "input_harmonics_lag_deg",
                       "lift_band_coverage_mean", "lift_band_sharpness_mean")
#: Half-width of the drawn bands in standard deviations (nominal 95 %).
_Z95 = 1.959963984540054
#: What the forward-flight band holds, in words (the azimuth figure and its caption).
FORWARD_BAND_NOTE = (
    "the band is the nominal 95 % band (±1.96σ) of the lift at every azimuth: the filter "
    "covariance of the body velocities scaled by its NIS excess, plus the model error of "
    "alternatives computed from the estimate alone (section-frame velocity components; "
    "velocity states against the rotation and rate of the position states, mean and "
    "1-2/rev parts; the blade turned to the angles its lag dynamics and flap balance give, "
    "whose free-stream velocity differs at 1/rev), a one-revolution envelope. It does not "
    "hold errors common to every alternative: the aerodynamic and inflow models, a bias "
    "of the sensors (docs/metrics.md, 'What the bands hold'); metrics lift_band_coverage "
    "and lift_band_sharpness grade it over the disk")


def _interp(r_new: np.ndarray, r: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation along the last axis (``r`` ascending)."""
    flat = values.reshape(-1, values.shape[-1])
    out = np.stack([np.interp(r_new, r, row) for row in flat])
    return out.reshape(values.shape[:-1] + np.shape(r_new))


def last_revolution_mask(time: np.ndarray, omega: float) -> np.ndarray:
    """The samples of the last whole revolution, ``t > t_end - 2 pi / Omega``."""
    return time > time[-1] - 2.0 * np.pi / omega + 1e-12


def blade_azimuth(time: np.ndarray, omega: float, n_blades: int) -> np.ndarray:
    """``psi_b = Omega t + 2 pi b / n_blades`` (n_t, n_blades), rad (docs/forward_flight.md)."""
    return omega * time[:, None] + 2.0 * np.pi * np.arange(n_blades)[None, :] / n_blades


def disk_lift(inputs: ReportInputs, lift: LiftData, omega: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Reference and reconstructed lift over the last revolution on the common stations.

    Returns
    -------
    r : ndarray, shape (n_in,), m
        The reconstruction's stations inside the reference's station range.
    sel : ndarray of bool, shape (n_t,)
        The last revolution's samples.
    reference, reconstructed : ndarray, shape (n_sel, n_bl, n_in), N/m
        The reference ``aero/lift`` interpolated to ``r``; the reconstruction at ``r``.
    """
    ref = inputs.reference
    if ref.time.shape != lift.time.shape or not np.allclose(ref.time, lift.time, rtol=0,
                                                            atol=1e-9):
        raise ValueError(f"lift_{lift.layout}.h5 and reference.h5 have different time grids")
    r_ref = ref.station_radius
    inside = (lift.station_radius >= r_ref[0] - 1e-12) & (lift.station_radius <= r_ref[-1] + 1e-12)
    r = lift.station_radius[inside]
    if r.size == 0:
        raise ValueError(f"lift_{lift.layout}.h5 has no station inside the reference's "
                         "station range")
    sel = last_revolution_mask(lift.time, omega)
    return r, sel, _interp(r, r_ref, ref.lift[sel]), lift.lift[sel][..., inside]


def disk_band(inputs: ReportInputs, lift: LiftData, omega: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reference lift, reconstruction and band over the disk at the reference's stations.

    The last revolution, every blade, the reference's own aero stations inside the
    reconstruction's range (as the hover band metrics: the smooth reconstruction and its
    band are interpolated there, not the reference's piecewise-linear profile to the
    reconstruction's stations, which adds a zigzag of its own).

    Returns
    -------
    reference, reconstructed, std : ndarray, shape (n_sel, n_bl, n_in), N/m
        ``aero/lift``, ``lift`` and ``lift_std`` (the total one-sigma band).
    """
    ref = inputs.reference
    if ref.time.shape != lift.time.shape or not np.allclose(ref.time, lift.time, rtol=0,
                                                            atol=1e-9):
        raise ValueError(f"lift_{lift.layout}.h5 and reference.h5 have different time grids")
    r = ref.station_radius
    inside = (r >= lift.station_radius[0] - 1e-12) & (r <= lift.station_radius[-1] + 1e-12)
    if not np.any(inside):
        raise ValueError(f"lift_{lift.layout}.h5 has no reference aero station inside its "
                         "station range")
    sel = last_revolution_mask(lift.time, omega)
    r = r[inside]
    return (ref.lift[sel][..., inside], _interp(r, lift.station_radius, lift.lift[sel]),
            _interp(r, lift.station_radius, lift.lift_std[sel]))


def lift_disk_rms_error_pct(reference: np.ndarray, reconstructed: np.ndarray) -> float:
    """``100 RMS(reconstructed - reference) / RMS(reference)`` over every sample, %."""
    den = float(np.sqrt(np.mean(reference**2)))
    if not den > 0.0:
        raise ValueError("the reference lift is zero over the last revolution")
    return 100.0 * float(np.sqrt(np.mean((reconstructed - reference) ** 2))) / den


def _at_station(r: np.ndarray, values: np.ndarray, radius: float) -> np.ndarray:
    """``values`` (..., n_s) at one radius (linear)."""
    return _interp(np.array([radius]), r, values)[..., 0]


def lift_harmonics_error_pct(time: np.ndarray, omega: float, reference: np.ndarray,
                             reconstructed: np.ndarray, n_harmonics: int = 2
                             ) -> dict[str, float]:
    """Amplitude error of the 0 .. ``n_harmonics``/rev harmonics of the lift at a station, %.

    Parameters
    ----------
    time : ndarray, shape (n_t,), s
        The whole record (the last whole revolution is fitted,
        :func:`rotorid.harmonics.last_revolution`).
    omega : float, rad/s
    reference, reconstructed : ndarray, shape (n_t, n_bl), N/m
        The lift at the station, every blade.

    Returns
    -------
    dict
        ``{"0": e0, "1": e1, ...}``: ``100 (A_rec - A_ref) / |A_ref|`` (signed) with each
        amplitude the mean over the blades of the blade's harmonic in its own azimuth.
    """
    n_bl = reference.shape[1]
    psi = blade_azimuth(time, omega, n_bl)
    h_ref = [harmonic_analysis(time, psi[:, b], reference[:, b], n_harmonics)
             for b in range(n_bl)]
    h_rec = [harmonic_analysis(time, psi[:, b], reconstructed[:, b], n_harmonics)
             for b in range(n_bl)]
    mean = lambda hs: np.mean([h.amplitude for h in hs], axis=0)  # noqa: E731
    cmp = compare_harmonics(replace(h_rec[0], amplitude=mean(h_rec)),
                            replace(h_ref[0], amplitude=mean(h_ref)))
    return {str(int(h)): float(e) for h, e in zip(cmp.order, cmp.amplitude_error_pct,
                                                   strict=True)}


def forward_metrics(inputs: ReportInputs, omega: float) -> dict[str, dict]:
    """The forward-flight metrics of every layout whose lift is in forward flight."""
    out: dict[str, dict] = {k: {} for k in FORWARD_METRIC_KEYS}
    ref = inputs.reference
    for lay, lift in inputs.lifts.items():
        if not lift.forward:
            continue
        _, _, ref_disk, rec_disk = disk_lift(inputs, lift, omega)
        out["lift_disk_rms_error_pct"][lay] = lift_disk_rms_error_pct(ref_disk, rec_disk)
        rr = HARMONIC_STATION * float(lift.station_radius[-1])
        out["lift_harmonics_error_pct"][lay] = lift_harmonics_error_pct(
            lift.time, omega, _at_station(ref.station_radius, ref.lift, rr),
            _at_station(lift.station_radius, lift.lift, rr))
        est = inputs.estimates[lay]
        from rotorid.report.metrics import input_harmonics_metrics

        tracking = input_harmonics_metrics(
            lay, est.time, blade_azimuth(est.time, omega, est.p.shape[1]), est.p,
            est.input_bodies, ref.body_lift)
        for key, sub in tracking.items():
            out[key].update(sub)
    return out


# ----------------------------------------------------------------------------- figures


def _polar(ax, psi: np.ndarray, r: np.ndarray, values: np.ndarray, vmin: float, vmax: float,
           cmap: str):
    """``values`` (n_psi, n_r) on the disk, ``psi`` 0 downstream, 90 deg advancing side.

    Seen from above with the flight direction up the page (``psi = 180 deg`` at the top),
    the advancing side (``psi = 90 deg``) on the right: the usual rotor-disk view.
    """
    order = np.argsort(np.mod(psi, 2.0 * np.pi))
    p = np.mod(psi, 2.0 * np.pi)[order]
    v = values[order]
    mesh = ax.pcolormesh(p, r, v.T, vmin=vmin, vmax=vmax, cmap=cmap, shading="nearest")
    ax.set_theta_zero_location("S")
    ax.set_theta_direction(1)  # counter-clockwise from the tail: advancing side on the right
    ax.set_rticks([])
    ax.set_xticks(np.radians([0, 90, 180, 270]))
    ax.set_xticklabels(["0°", "90°\nadv.", "180°", "270°\nret."], fontsize=7)
    return mesh


def disk_figure(inputs: ReportInputs, lift: LiftData, omega: float, blade: int = 0) -> Figure:
    """Reference, reconstructed lift and their difference on the rotor disk (last
    revolution of ``blade``), one colour scale for the first two."""
    r, sel, ref, rec = disk_lift(inputs, lift, omega)
    psi = blade_azimuth(lift.time[sel], omega, lift.lift.shape[1])[:, blade]
    a, b = ref[:, blade], rec[:, blade]
    lo, hi = float(min(a.min(), b.min())), float(max(a.max(), b.max()))
    d = b - a
    dm = float(np.max(np.abs(d))) or 1.0
    fig = plt.figure(figsize=(13, 4.6))
    gs = fig.add_gridspec(1, 5, width_ratios=[1, 1, 0.05, 1, 0.05])
    axes = [fig.add_subplot(gs[0, i], projection="polar") for i in (0, 1, 3)]
    m1 = _polar(axes[0], psi, r, a, lo, hi, "viridis")
    _polar(axes[1], psi, r, b, lo, hi, "viridis")
    m3 = _polar(axes[2], psi, r, d, -dm, dm, "RdBu_r")
    axes[0].set_title("reference", fontsize=9)
    axes[1].set_title("reconstructed", fontsize=9)
    axes[2].set_title("reconstructed − reference", fontsize=9)
    fig.colorbar(m1, cax=fig.add_subplot(gs[0, 2]), label="dL/dr [N/m] (both left)")
    fig.colorbar(m3, cax=fig.add_subplot(gs[0, 4]), label="difference [N/m]")
    return fig


def azimuth_figure(inputs: ReportInputs, lift: LiftData, omega: float,
                   style: ReportStyle) -> Figure:
    """Lift against azimuth at ``r/R`` of :data:`AIRLOAD_STATIONS`, last revolution, every
    blade: reference against reconstruction with its nominal 95 % band."""
    ref = inputs.reference
    R = float(lift.station_radius[-1])
    sel = last_revolution_mask(lift.time, omega)
    n_bl = lift.lift.shape[1]
    psi = np.degrees(np.mod(blade_azimuth(lift.time[sel], omega, n_bl), 2.0 * np.pi))
    fig, axes = plt.subplots(len(AIRLOAD_STATIONS), 1, figsize=(7, 7.5), sharex=True,
                             squeeze=False)
    for ax, x in zip(axes[:, 0], AIRLOAD_STATIONS, strict=True):
        rr = x * R
        rec = _at_station(lift.station_radius, lift.lift[sel], rr)
        sd = _at_station(lift.station_radius, lift.lift_std[sel], rr)
        inside = ref.station_radius[0] - 1e-12 <= rr <= ref.station_radius[-1] + 1e-12
        for b in range(n_bl):
            o = np.argsort(psi[:, b])
            p = psi[o, b]
            if inside:
                kw = blade_style(style.reference_color, b, p.size)
                kw["ls"] = "-"
                ax.plot(p, _at_station(ref.station_radius, ref.lift[sel][:, b], rr)[o], lw=1.0,
                        label=f"reference, blade {b}", **kw)
            kw = blade_style(style.estimate_color, b, p.size)
            ax.fill_between(p, rec[o, b] - _Z95 * sd[o, b], rec[o, b] + _Z95 * sd[o, b],
                            color=kw["color"], alpha=0.2, lw=0, label=f"95 % band, blade {b}")
            kw["ls"] = "--"
            ax.plot(p, rec[o, b], lw=1.2, label=f"reconstructed, blade {b}", **kw)
        note = "" if inside else " (outside the reference stations: no reference)"
        ax.set_title(f"r/R = {x:.3f} (r = {rr:.3g} m){note}", fontsize=9)
        ax.set_ylabel("dL/dr [N/m]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, loc="lower right", ncol=3)
    axes[-1, 0].set_xlabel("blade azimuth ψ [deg] (90: advancing side)")
    axes[-1, 0].set_xticks(np.arange(0, 361, 45))
    fig.text(0.01, 0.002, "Band: ±1.96σ at every azimuth; σ² = κ σ_filter² + σ_model² "
             "(alternatives from the estimate: section frame, kinematic consistency incl. "
             "1-2/rev, blade at its hinge balances).\nNot in it: the aerodynamic and inflow "
             "models themselves, sensor bias.", fontsize=6, va="bottom")
    return fig


def inputs_azimuth_figure(inputs: ReportInputs, est: EstimateData, omega: float,
                          style: ReportStyle) -> Figure:
    """Estimated inputs against the reference body lift over the last revolution, against
    the blade azimuth, every blade and input body."""
    from rotorid.report.metrics import body_index

    ref = inputs.reference
    sel = last_revolution_mask(est.time, omega)
    n_bl = est.p.shape[1]
    psi = np.degrees(np.mod(blade_azimuth(est.time[sel], omega, n_bl), 2.0 * np.pi))
    n_p = len(est.input_bodies)
    fig, axes = plt.subplots(n_p, 1, figsize=(7, 2.4 * n_p + 0.8), sharex=True, squeeze=False)
    for j, (ax, name) in enumerate(zip(axes[:, 0], est.input_bodies, strict=True)):
        k = body_index(name)
        for b in range(n_bl):
            o = np.argsort(psi[:, b])
            kw = blade_style(style.reference_color, b, o.size)
            kw["ls"] = "-"
            ax.plot(psi[o, b], ref.body_lift[sel][o, b, k], lw=1.0,
                    label=f"reference, blade {b}", **kw)
            kw = blade_style(style.estimate_color, b, o.size)
            kw["ls"] = "--"
            ax.plot(psi[o, b], est.p[sel][o, b, j], lw=1.2, label=f"estimated, blade {b}", **kw)
        ax.set_title(f"input on {name}", fontsize=9)
        ax.set_ylabel("force [N]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, loc="lower right", ncol=2)
    axes[-1, 0].set_xlabel("blade azimuth ψ [deg] (90: advancing side)")
    axes[-1, 0].set_xticks(np.arange(0, 361, 45))
    fig.text(0.01, 0.002, "Band: ±1.96σ at every azimuth; σ² = κ σ_filter² + σ_model² "
             "(alternatives from the estimate: section frame, kinematic consistency incl. "
             "1-2/rev, blade at its hinge balances).\nNot in it: the aerodynamic and inflow "
             "models themselves, sensor bias.", fontsize=6, va="bottom")
    return fig


# ----------------------------------------------------------------------------- records
# A user's own record (``rotorid estimate --measurements``) has no reference truth: the
# record report (:mod:`rotorid.report.measured`) shows the reconstruction alone, on the
# record's own azimuth (its rotor speed may vary), and says what it cannot show.

#: What a record's forward-flight report leaves out, and why (shown on the page).
RECORD_MISSING = (
    "No reference lift: a record carries no truth, so the reference and difference disks, "
    "the reference curves and the forward-flight error metrics (lift_disk_rms_error_pct, "
    "lift_harmonics_error_pct, input_harmonics_error_pct, input_harmonics_lag_deg) are not "
    "shown; the reconstruction's own harmonics at r/R = 0.865 are "
    "(lift_harmonics_amplitude_N_per_m).")


def record_last_revolution(azimuth: np.ndarray) -> np.ndarray:
    """The samples of the last whole revolution of a record's hub azimuth (rad, unwrapped,
    shape (n_t,)): ``psi > psi_end - 2 pi``."""
    return azimuth > azimuth[-1] - 2.0 * np.pi + 1e-12


def record_blade_azimuth(azimuth: np.ndarray, n_blades: int) -> np.ndarray:
    """``psi_b = psi_hub + 2 pi b / n_blades`` (n_t, n_blades), rad."""
    return azimuth[:, None] + 2.0 * np.pi * np.arange(n_blades)[None, :] / n_blades


def record_lift_harmonics(time: np.ndarray, azimuth: np.ndarray, radius: np.ndarray,
                          lift: np.ndarray, n_harmonics: int = 2) -> dict[str, float]:
    """Amplitudes of the 0 .. ``n_harmonics``/rev harmonics of a record's reconstructed lift
    at ``r/R =`` :data:`HARMONIC_STATION` (last revolution, mean over the blades), N/m.

    ``time`` (n_t,) s, ``azimuth`` (n_t,) rad, ``radius`` (n_s,) m, ``lift`` (n_t, n_bl,
    n_s) N/m. Returns ``{"0": A0, "1": A1, ...}``.
    """
    rr = HARMONIC_STATION * float(radius[-1])
    at = _at_station(radius, lift, rr)
    psi = record_blade_azimuth(azimuth, at.shape[1])
    sel = record_last_revolution(azimuth)
    amps = np.mean([harmonic_analysis(time, psi[:, b], at[:, b], n_harmonics,
                                      mask=sel).amplitude
                    for b in range(at.shape[1])], axis=0)
    return {str(h): float(a) for h, a in enumerate(amps)}


def record_disk_figure(azimuth: np.ndarray, radius: np.ndarray, lift: np.ndarray,
                       blade: int = 0) -> Figure:
    """A record's reconstructed lift on the rotor disk, last revolution of ``blade``.

    ``azimuth`` (n_t,) rad, the hub's; ``radius`` (n_s,) m; ``lift`` (n_t, n_bl, n_s) N/m.
    """
    sel = record_last_revolution(azimuth)
    psi = record_blade_azimuth(azimuth[sel], lift.shape[1])[:, blade]
    values = lift[sel][:, blade]
    fig = plt.figure(figsize=(6.2, 4.8))
    ax = fig.add_subplot(1, 1, 1, projection="polar")
    mesh = _polar(ax, psi, radius, values, float(values.min()), float(values.max()),
                  "viridis")
    ax.set_title("reconstructed (no reference for a record)", fontsize=9)
    fig.colorbar(mesh, ax=ax, label="dL/dr [N/m]", pad=0.1)
    return fig


def record_azimuth_figure(azimuth: np.ndarray, radius: np.ndarray, lift: np.ndarray,
                          lift_std: np.ndarray, style: ReportStyle) -> Figure:
    """A record's reconstructed lift against azimuth at :data:`AIRLOAD_STATIONS`, last
    revolution, every blade, with the nominal 95 % band (``lift_std``, N/m)."""
    R = float(radius[-1])
    sel = record_last_revolution(azimuth)
    n_bl = lift.shape[1]
    psi = np.degrees(np.mod(record_blade_azimuth(azimuth[sel], n_bl), 2.0 * np.pi))
    fig, axes = plt.subplots(len(AIRLOAD_STATIONS), 1, figsize=(7, 7.5), sharex=True,
                             squeeze=False)
    for ax, x in zip(axes[:, 0], AIRLOAD_STATIONS, strict=True):
        rr = x * R
        rec = _at_station(radius, lift[sel], rr)
        sd = _at_station(radius, lift_std[sel], rr)
        for b in range(n_bl):
            o = np.argsort(psi[:, b])
            p = psi[o, b]
            kw = blade_style(style.estimate_color, b, p.size)
            ax.fill_between(p, rec[o, b] - _Z95 * sd[o, b], rec[o, b] + _Z95 * sd[o, b],
                            color=kw["color"], alpha=0.2, lw=0, label=f"95 % band, blade {b}")
            kw["ls"] = "--"
            ax.plot(p, rec[o, b], lw=1.2, label=f"reconstructed, blade {b}", **kw)
        ax.set_title(f"r/R = {x:.3f} (r = {rr:.3g} m)", fontsize=9)
        ax.set_ylabel("dL/dr [N/m]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, loc="lower right", ncol=2)
    axes[-1, 0].set_xlabel("blade azimuth ψ [deg] (90: advancing side)")
    axes[-1, 0].set_xticks(np.arange(0, 361, 45))
    return fig


def record_inputs_azimuth_figure(azimuth: np.ndarray, p: np.ndarray, p_cov: np.ndarray,
                                 input_bodies: tuple[str, ...], style: ReportStyle) -> Figure:
    """A record's estimated inputs over its last revolution against the blade azimuth,
    every blade, with ±2σ of the filter's input covariance.

    ``p`` (n_t, n_bl, n_p) N, ``p_cov`` (n_t, n_bl, n_p, n_p) N^2.
    """
    sel = record_last_revolution(azimuth)
    n_bl = p.shape[1]
    psi = np.degrees(np.mod(record_blade_azimuth(azimuth[sel], n_bl), 2.0 * np.pi))
    fig, axes = plt.subplots(len(input_bodies), 1, figsize=(7, 2.4 * len(input_bodies) + 0.8),
                             sharex=True, squeeze=False)
    for j, (ax, name) in enumerate(zip(axes[:, 0], input_bodies, strict=True)):
        for b in range(n_bl):
            o = np.argsort(psi[:, b])
            kw = blade_style(style.estimate_color, b, o.size)
            val = p[sel][o, b, j]
            sd = np.sqrt(np.maximum(p_cov[sel][o, b, j, j], 0.0))
            ax.fill_between(psi[o, b], val - 2 * sd, val + 2 * sd, color=kw["color"],
                            alpha=0.15, lw=0)
            kw["ls"] = "--"
            ax.plot(psi[o, b], val, lw=1.2, label=f"estimated, blade {b}", **kw)
        ax.set_title(f"input on {name}", fontsize=9)
        ax.set_ylabel("force [N]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, loc="lower right", ncol=2)
    axes[-1, 0].set_xlabel("blade azimuth ψ [deg] (90: advancing side)")
    axes[-1, 0].set_xticks(np.arange(0, 361, 45))
    return fig
