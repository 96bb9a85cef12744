"""Every figure of the reference report, with matplotlib (Agg backend, no display).

The report is layout-agnostic: every layout of the work directory gets the same set of
figures, named after it (file names use a file-safe slug of the layout name). The seed's
Figs. 6-16 keep their numbers for the *paper roles*: the first layout (in the order the
report is given, the config's order under ``rotorid run``) plays the seed's Table 2
(Figs. 11, 12, 14, 15), the second the seed's Table 3 (Figs. 13, 16); their files start
``figNN_``. Nothing depends on what the layouts are called.

Per layout: a drawing of the layout on the planform, measured vs estimated signals (every
channel), fixed-frame y-velocities, the direct input estimates with their 95 % band, the
reconstructed steady lift and its error along the span with the 95 % band, the lift at
three stations against time, the flap and lag hinge angles, the NIS with its chi-square
bounds and the innovations. For the whole run: Figs. 6-10 and the rotor thrust and inflow
against time. Blades are told apart by colour and marker (:mod:`rotorid.report.style`).

The spanwise axis is the radius from the hub centre, m. Displacement errors are plotted as
``100 (model - reference) / max |reference|`` at the body centres, so the largest absolute
value on a plot equals the corresponding distribution error of ``metrics.json``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from rotorid.report.channels import parse_channels
from rotorid.report.diagnostics import (
    RotorCurve,
    hinge_angle_figure,
    innovations_figure,
    lift_stations_figure,
    limit_to_data,
    nis_figure,
    rotor_figure,
    sensor_figure,
)
from rotorid.report.inputs import ReportInputs
from rotorid.report.metrics import (
    estimate_steady_displacement_z,
    interp_along,
    last_revolutions,
    parse_body,
    pointwise_error_pct,
    reference_velocity_y_at_bodies,
    velocity_bodies,
)
from rotorid.report.planform import (
    Planform,
    draw_sensor_layout,
    planform_from_artefacts,
)
from rotorid.report.style import (
    ReportStyle,
    blade_style,
    file_slugs,
    layout_color,
    layout_marker,
    plt,
    save,
)

__all__ = ["BAND_NOTE", "ReportFigure", "ReportStyle", "report_figures", "seed_roles"]

#: Half-width of the drawn bands in standard deviations: the nominal 95 % Gaussian band.
Z95 = 1.959963984540054

#: What the bands of the lift hold (said in every caption that shows one).
BAND_NOTE = ("the band is the nominal 95 % band (±1.96σ) of the lift: the filter covariance "
             "of the body velocities, scaled by the filter's own NIS excess, plus the "
             "reconstruction's model error (rotor-plane against section-frame velocity "
             "components; velocity states against the rigid rotation of the position "
             "states), propagated through the lift formula. It does not hold errors common to "
             "every variant: the aerodynamic model itself (lift slope, inflow model) or a "
             "bias of the sensors (docs/metrics.md, 'What the bands hold')")
INPUT_BAND_NOTE = ("the band is the nominal 95 % band (±1.96σ): the filter's input "
                   "covariance P_input scaled by its NIS excess, plus the one-revolution RMS "
                   "discrepancy between the input and the reconstructed lift integrated over "
                   "the same body (the forces the filter's model lumps into the input)")


@dataclass(frozen=True)
class ReportFigure:
    """One figure of the page.

    Attributes
    ----------
    path : Path
        The PNG written.
    caption : str
        Plain text (escaped when rendered).
    section : str
        Heading it sits under: ``"Model and reference"``, ``"Layout <name>"`` or ``"Rotor"``.
    seed : int or None
        The seed's figure number it reproduces, if any.
    """

    path: Path
    caption: str
    section: str
    seed: int | None = None


def seed_roles(layouts: Sequence[str]) -> dict[str, dict[str, int]]:
    """Seed figure number of each per-layout figure kind, by layout (see module docstring)."""
    roles: dict[str, dict[str, int]] = {lay: {} for lay in layouts}
    if layouts:
        roles[layouts[0]] = {"sensors": 11, "velocity_y": 12, "lift_direct": 14,
                             "lift_distribution": 15}
    if len(layouts) > 1:
        roles[layouts[1]] = {"velocity_y": 13, "lift_distribution": 16}
    return roles


def _seed_suffix(n: int | None) -> str:
    return f" (seed Fig. {n})" if n else ""


# ----------------------------------------------------------------------------- 6-10


def _displacement_figure(inputs: ReportInputs, case: str, style: ReportStyle) -> Figure:
    rc, uc = inputs.reference.case(case), inputs.user_model.case(case)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for b in range(rc.steady_displacement_z.shape[0]):
        ax.plot(rc.node_radius, 1e3 * rc.steady_displacement_z[b],
                **blade_style(style.reference_color, b), label=f"reference (nodes), blade {b}")
        ax.plot(uc.body_radius, 1e3 * uc.steady_displacement_z[b],
                **blade_style(style.user_model_color, b),
                label=f"user model (body centres), blade {b}")
    ax.set_xlabel("radius r [m]")
    ax.set_ylabel("steady vertical displacement z [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def _error_axes(ax, title: str) -> None:
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("radius r [m]")
    ax.set_ylabel("(model - reference) / max|reference| [%]")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)


def _user_model_error(inputs: ReportInputs, case: str) -> tuple[np.ndarray, np.ndarray]:
    rc, uc = inputs.reference.case(case), inputs.user_model.case(case)
    ref_at = interp_along(uc.body_radius, rc.node_radius, rc.steady_displacement_z)
    return uc.body_radius, pointwise_error_pct(ref_at, uc.steady_displacement_z)


def _error_figure(inputs: ReportInputs, case: str, style: ReportStyle):
    r, err = _user_model_error(inputs, case)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for b in range(err.shape[0]):
        ax.plot(r, err[b], **blade_style(style.user_model_color, b),
                label=f"user model vs reference, blade {b}")
    return fig, ax


def fig06(inputs: ReportInputs, omega: float, style: ReportStyle) -> Figure:
    fig = _displacement_figure(inputs, "gravity", style)
    fig.axes[0].set_title("Rotating blades under gravity: steady vertical displacement"
                          + _seed_suffix(6), fontsize=10)
    return fig


def fig07(inputs: ReportInputs, omega: float, style: ReportStyle) -> Figure:
    fig, ax = _error_figure(inputs, "gravity", style)
    _error_axes(ax, "Gravity: relative error of the user-model displacement" + _seed_suffix(7))
    return fig


def fig08(inputs: ReportInputs, omega: float, style: ReportStyle) -> Figure:
    fig = _displacement_figure(inputs, "aero", style)
    fig.axes[0].set_title("Rotating blades, gravity + aerodynamics: steady vertical "
                          "displacement" + _seed_suffix(8), fontsize=10)
    return fig


def fig09(inputs: ReportInputs, omega: float, style: ReportStyle) -> Figure:
    fig, ax = _error_figure(inputs, "aero", style)
    _error_axes(ax, "Gravity + aerodynamics: relative error of the user-model displacement"
                + _seed_suffix(9))
    return fig


def fig10(inputs: ReportInputs, omega: float, style: ReportStyle) -> Figure:
    r, err = _user_model_error(inputs, "aero")
    rc = inputs.reference.aero
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.plot(r, err[0], "--", marker="x", color=style.user_model_color,
            label="open-loop user model, blade 0")
    for i, (lay, est) in enumerate(inputs.estimates.items()):
        z = estimate_steady_displacement_z(est, omega)
        ref_at = interp_along(est.body_radius, rc.node_radius, rc.steady_displacement_z)
        e = pointwise_error_pct(ref_at, z)
        ax.plot(est.body_radius, e[0], "-", marker=layout_marker(i),
                color=layout_color(style, i), label=f"estimate, layout {lay}, blade 0")
    _error_axes(ax, "Gravity + aerodynamics: relative error of the estimated displacement"
                + _seed_suffix(10))
    return fig


# ----------------------------------------------------------------------------- per layout


def _kind(est, default: str = "estimated") -> str:
    """Label of an estimate's primary curves: "smoothed" when it is the smoother's."""
    return "smoothed" if est.smoothed else default


def _smoothed_note(est) -> str:
    """Caption sentence for a smoothed layout's comparison curves."""
    return (" Smoothed estimate (RTS smoother over the whole record, dashed) with the "
            "filtered one (dotted) for comparison." if est.smoothed else "")


def _velocity_figure(inputs: ReportInputs, lay: str, omega: float, style: ReportStyle,
                     n_rev: float = 2.0) -> Figure:
    est = inputs.estimates[lay]
    idx = velocity_bodies(est.body_radius.size)
    sel = last_revolutions(est.time, omega, n_rev)
    v_ref = reference_velocity_y_at_bodies(inputs, est.body_radius[idx])
    ref_sel = last_revolutions(inputs.reference.time, omega, n_rev)
    fig, axes = plt.subplots(len(idx), 1, figsize=(7, 2.3 * len(idx) + 0.8), sharex=True,
                             squeeze=False)
    n_bl = est.velocity_fixed.shape[1]
    for k, (ax, b) in enumerate(zip(axes[:, 0], idx, strict=True)):
        for bl in range(n_bl):
            kw = blade_style(style.reference_color, bl, int(ref_sel.sum()))
            kw["ls"] = "-"
            ax.plot(inputs.reference.time[ref_sel], v_ref[ref_sel, bl, k], lw=1.0,
                    label=f"reference, blade {bl}", **kw)
            kw = blade_style(style.estimate_color, bl, int(sel.sum()))
            kw["ls"] = "--"
            ax.plot(est.time[sel], est.velocity_fixed[sel, bl, b, 1], lw=1.2,
                    label=f"{_kind(est)}, blade {bl}", **kw)
            if est.filtered is not None:
                kw.update(ls=":", alpha=0.7, marker=None)
                ax.plot(est.time[sel], est.filtered.velocity_fixed[sel, bl, b, 1], lw=1.0,
                        label=f"filtered, blade {bl}", **kw)
        ax.set_ylabel("v_y (fixed) [m/s]")
        ax.set_title(f"elem{b + 1} (r = {est.body_radius[b]:.2f} m)", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=2)
    axes[-1, 0].set_xlabel("time t [s]")
    return fig


def _direct_lift_figure(inputs: ReportInputs, lay: str, style: ReportStyle) -> Figure:
    est, ref = inputs.estimates[lay], inputs.reference
    n_p = len(est.input_bodies)
    fig, axes = plt.subplots(max(n_p, 1), 1, figsize=(7, 2.5 * max(n_p, 1) + 0.8),
                             sharex=True, squeeze=False)
    n_bl = est.p.shape[1]
    for j, (ax, name) in enumerate(zip(axes[:, 0], est.input_bodies, strict=False)):
        b_idx = parse_body(name)
        lo_hi = []
        for bl in range(n_bl):
            if b_idx is not None and 0 <= b_idx < ref.body_lift.shape[2]:
                kw = blade_style(style.reference_color, bl, ref.time.size)
                kw["ls"] = "-"
                ax.plot(ref.time, ref.body_lift[:, bl, b_idx], lw=1.0,
                        label=f"reference body lift, blade {bl}", **kw)
                lo_hi.append(ref.body_lift[:, bl, b_idx])
            kw = blade_style(style.estimate_color, bl, est.time.size)
            lift = inputs.lifts.get(lay)
            sd = (lift.p_std[:, bl, j] if lift is not None and lift.p_std is not None
                  else np.sqrt(np.maximum(est.p_cov[:, bl, j, j], 0.0)))
            ax.fill_between(est.time, est.p[:, bl, j] - Z95 * sd, est.p[:, bl, j] + Z95 * sd,
                            color=kw["color"], alpha=0.18, lw=0,
                            label=f"95 % band, blade {bl}")
            kw["ls"] = "--"
            ax.plot(est.time, est.p[:, bl, j], lw=1.2,
                    label=f"{_kind(est, 'estimated')} input, blade {bl}", **kw)
            lo_hi.append(est.p[:, bl, j])
            if est.filtered is not None:
                kw.update(ls=":", alpha=0.7, marker=None)
                ax.plot(est.time, est.filtered.p[:, bl, j], lw=1.0,
                        label=f"filtered input, blade {bl}", **kw)
        limit_to_data(ax, lo_hi)
        ax.set_ylabel("lift [N]")
        ax.set_title(f"input on {name}" + ("" if b_idx is not None else
                                           " (not a body name: no reference)"), fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, loc="lower right", ncol=2)
    axes[-1, 0].set_xlabel("time t [s]")
    return fig


def _lift_distribution_figure(inputs: ReportInputs, lay: str, style: ReportStyle) -> Figure:
    lift, ref = inputs.lifts[lay], inputs.reference
    r = lift.station_radius
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for b in range(lift.steady_lift.shape[0]):
        kw = blade_style(style.estimate_color, b, r.size)
        lo = lift.steady_lift[b] - Z95 * lift.steady_lift_std[b]
        hi = lift.steady_lift[b] + Z95 * lift.steady_lift_std[b]
        ax.fill_between(r, lo, hi, color=kw["color"], alpha=0.2, lw=0,
                        label=f"95 % band (noise + model error), blade {b}")
        ax.plot(r, lift.steady_lift[b], lw=1.2,
                label=f"reconstructed{' (smoothed)' if lift.filtered else ''}, blade {b}", **kw)
        if lift.filtered is not None:
            kw.update(ls=":", alpha=0.7, marker=None)
            ax.plot(r, lift.filtered.steady_lift[b], lw=1.0,
                    label=f"reconstructed (filtered), blade {b}", **kw)
    for b in range(ref.steady_lift.shape[0]):
        kw = blade_style(style.reference_color, b)
        kw["ls"] = "none"
        ax.plot(ref.station_radius, ref.steady_lift[b], label=f"reference (aero stations), "
                f"blade {b}", **kw)
    ax.set_xlabel("radius r [m]")
    ax.set_ylabel("steady lift per unit span dL/dr [N/m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    return fig


def _lift_error_figure(inputs: ReportInputs, lay: str, style: ReportStyle) -> Figure:
    """Steady reconstructed minus reference lift at the reference's aero stations (where
    the truth is: the smooth reconstruction is interpolated there, not the reference's
    piecewise-linear profile to the reconstruction stations), with the 95 % band."""
    lift, ref = inputs.lifts[lay], inputs.reference
    r = ref.station_radius
    inside = (r >= lift.station_radius[0] - 1e-12) & (r <= lift.station_radius[-1] + 1e-12)
    r = r[inside]
    ref_lift = ref.steady_lift[:, inside]
    err = interp_along(r, lift.station_radius, lift.steady_lift) - ref_lift
    sd = interp_along(r, lift.station_radius, lift.steady_lift_std)
    scale = float(np.max(np.abs(ref_lift))) if ref_lift.size else 1.0
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for b in range(err.shape[0]):
        kw = blade_style(style.estimate_color, b, r.size)
        ax.fill_between(r, -Z95 * sd[b], Z95 * sd[b], color=kw["color"], alpha=0.22, lw=0,
                        label=f"95 % band (noise + model error), blade {b}")
        ax.plot(r, err[b], lw=1.2, label=f"reconstructed{' (smoothed)' if lift.filtered else ''}"
                f" - reference, blade {b}", **kw)
        if lift.filtered is not None:
            err_f = interp_along(r, lift.station_radius, lift.filtered.steady_lift[b]) \
                - ref_lift[b]
            kw.update(ls=":", alpha=0.7, marker=None)
            ax.plot(r, err_f, lw=1.0, label=f"filtered - reference, blade {b}", **kw)
    ax.axhline(0.0, color=style.reference_color, lw=0.8)
    ax.set_xlabel("radius r [m] (the reference's aero stations)")
    ax.set_ylabel("steady lift error [N/m]")
    if scale > 0:
        def to_pct(x: ArrayLike) -> np.ndarray:
            return 100.0 * np.asarray(x, dtype=float) / scale

        def from_pct(p: ArrayLike) -> np.ndarray:
            return np.asarray(p, dtype=float) * scale / 100.0

        sec = ax.secondary_yaxis("right", functions=(to_pct, from_pct))
        sec.set_ylabel("error / max|reference| [%]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    return fig


def _lift_stations_figure(inputs: ReportInputs, lay: str, style: ReportStyle) -> Figure:
    lift, ref = inputs.lifts[lay], inputs.reference
    return lift_stations_figure(lift.time, lift.station_radius, lift.lift, lift.lift_std, style,
                                (ref.time, ref.station_radius, ref.lift))


def _rotor_figure(inputs: ReportInputs, style: ReportStyle) -> Figure:
    ref, um = inputs.reference, inputs.user_model
    curves = [
        RotorCurve("reference", ref.time, ref.thrust, ref.lambda_i,
                   {"ls": "-", "color": style.reference_color, "lw": 1.4}),
        RotorCurve("open-loop user model", um.time, um.thrust, um.lambda_i,
                   {"ls": ":", "color": style.user_model_color, "lw": 1.4}),
    ]
    for i, (lay, lift) in enumerate(inputs.lifts.items()):
        curves.append(RotorCurve(
            f"reconstructed, layout {lay}", lift.time, lift.thrust, lift.lambda_i,
            {"ls": "--", "color": layout_color(style, i), "lw": 1.1, "marker": layout_marker(i),
             "markevery": max(lift.time.size // 12, 1), "ms": 4}))
    return rotor_figure(curves)


def _ramp_note(inputs: ReportInputs) -> str:
    ramps = {lift.aero_ramp for lift in inputs.lifts.values()}
    if ramps == {None}:
        return ("The reconstruction did not record an aerodynamic ramp: during the config's "
                "load ramp its thrust is that of the full loads, not comparable with the "
                "reference.")
    vals = sorted(r for r in ramps if r is not None)
    if vals and vals[-1] > 0:
        return (f"The reconstruction applies the config's C1 aerodynamic load ramp "
                f"(simulation.aero_ramp = {', '.join(f'{v:g}' for v in vals)} s, the user's own "
                "load schedule), so it starts from zero as the reference does.")
    return "No aerodynamic ramp (simulation.aero_ramp = 0): loads are full from t = 0."


# ----------------------------------------------------------------------------- assembly


def report_figures(inputs: ReportInputs, omega: float, style: ReportStyle, out_dir: Path,
                   planform: Planform | None = None, config_yaml: str = ""
                   ) -> list[ReportFigure]:
    """Write every figure into ``out_dir``; return them in page order with captions.

    Parameters
    ----------
    inputs : ReportInputs
    omega : float, rad/s
    style : ReportStyle
    out_dir : Path
    planform : Planform, optional
        Blade geometry for the layout drawings; default from the artefacts and
        ``config_yaml`` (:func:`rotorid.report.planform.planform_from_artefacts`).
    config_yaml : str
    """
    out: list[ReportFigure] = []
    layouts = list(inputs.layouts)
    roles = seed_roles(layouts)
    slugs = file_slugs(layouts)

    def add(fig: Figure, name: str, caption: str, section: str, seed: int | None = None):
        out.append(ReportFigure(save(fig, out_dir, name, style), caption, section, seed))

    sec = "Model and reference"
    blades = "Blades are told apart by colour and marker."
    add(fig06(inputs, omega, style), "fig06_displacement_gravity.png",
        "Steady vertical displacement along the span under rotation and gravity: reference "
        "(beam nodes) against the open-loop user model (body centres), every blade (seed "
        f"Fig. 6). {blades}", sec, 6)
    add(fig07(inputs, omega, style), "fig07_displacement_error_gravity.png",
        "Relative error of the user-model displacement of Fig. 6 at the body centres, "
        "100 (model - reference) / max|reference| (seed Fig. 7).", sec, 7)
    add(fig08(inputs, omega, style), "fig08_displacement_aero.png",
        "As Fig. 6 with aerodynamics (seed Fig. 8).", sec, 8)
    add(fig09(inputs, omega, style), "fig09_displacement_error_aero.png",
        "As Fig. 7 with aerodynamics (seed Fig. 9).", sec, 9)
    add(fig10(inputs, omega, style), "fig10_displacement_error_estimate.png",
        "Relative error of the estimated displacement, every layout, against the open-loop "
        "user model's (dashed), blade 0 (seed Fig. 10).", sec, 10)

    for lay in layouts:
        est, slug, role = inputs.estimates[lay], slugs[lay], roles[lay]
        sec = f"Layout {lay}"
        channels = parse_channels(est.channel_names, est.channel_units)

        def name(kind: str, slug: str = slug, role: dict = role) -> str:
            n = role.get(kind)
            return f"fig{n:02d}_{kind}_{slug}.png" if n else f"{kind}_{slug}.png"

        lift = inputs.lifts.get(lay)
        pf = (replace(planform, body_radius=est.body_radius) if planform is not None else
              planform_from_artefacts(config_yaml, est.body_radius,
                                      None if lift is None else lift.station_radius))
        fig_path = draw_sensor_layout(pf, list(channels), f"Layout {lay}: sensors on "
                                      "the blade planform (every blade)", style, out_dir,
                                      name("sensor_layout"))
        out.append(ReportFigure(fig_path, (
            f"Layout {lay}: where each sensor sits on the blade (seen from above, leading "
            "edge up, chord exaggerated): body-centre sensors at their body, strain, moment "
            "and acceleration sensors at their radial station; marker = quantity, label = "
            "direction and frame (→ spanwise/x, ↑ chordwise/y/lag, ⊙ out of plane: "
            "z/normal/flap); a sensor on only some blades names them."), sec))
        n = role.get("sensors")
        fig = sensor_figure(est.time, est.measured, est.estimated, channels, omega, style)
        fig.suptitle(f"Layout {lay}: measured vs estimated signals{_seed_suffix(n)}",
                     fontsize=10)
        add(fig, name("sensors"),
            f"Layout {lay}: measured (dots) and a-posteriori estimated (lines) signals of "
            f"every channel ({len(channels)}), one panel per sensor with every blade, grouped "
            f"by quantity, each in its unit, last two revolutions{_seed_suffix(n)}. {blades}",
            sec, n)
        n = role.get("velocity_y")
        fig = _velocity_figure(inputs, lay, omega, style)
        fig.suptitle(f"Layout {lay}: in-plane (y) velocity{_seed_suffix(n)}", fontsize=10)
        add(fig, name("velocity_y"),
            f"Layout {lay}: fixed-frame y-velocity of the bodies of the velocity metric, "
            f"reference against estimate, every blade, last two revolutions{_seed_suffix(n)}."
            + _smoothed_note(est), sec, n)
        n = role.get("lift_direct")
        fig = _direct_lift_figure(inputs, lay, style)
        fig.suptitle(f"Layout {lay}: direct lift estimation{_seed_suffix(n)}", fontsize=10)
        add(fig, name("lift_direct"),
            f"Layout {lay}: estimated inputs on the input bodies against the reference lift "
            f"integrated over each body, every blade{_seed_suffix(n)}; {INPUT_BAND_NOTE}. "
            "The y-axis is kept on the signals." + _smoothed_note(est), sec, n)
        if lift is not None:
            n = role.get("lift_distribution")
            fig = _lift_distribution_figure(inputs, lay, style)
            fig.axes[0].set_title(f"Layout {lay}: steady lift distribution{_seed_suffix(n)}",
                                  fontsize=10)
            add(fig, name("lift_distribution"),
                f"Layout {lay}: reconstructed steady lift per unit span (mean over the last "
                f"revolution) against the reference at its aero stations{_seed_suffix(n)}; "
                f"{BAND_NOTE}. The next figure shows the error against the band."
                + (" The lift of the smoothed estimate, with the filtered estimate's dotted."
                   if lift.filtered else ""), sec, n)
            fig = _lift_error_figure(inputs, lay, style)
            fig.axes[0].set_title(f"Layout {lay}: steady lift error along the span",
                                  fontsize=10)
            add(fig, name("lift_error"),
                f"Layout {lay}: reconstructed minus reference steady lift at the reference's "
                "aero stations (the reconstruction interpolated there), with the 95 % band "
                f"around zero; {BAND_NOTE}. About 95 % of the stations should lie inside "
                "it (metrics lift_band_coverage, coverage). Right axis: percent of the "
                "largest reference lift." + (" Smoothed estimate (band: the smoothed one), "
                                             "with the filtered estimate's error dotted."
                                             if lift.filtered else ""), sec)
            fig = _lift_stations_figure(inputs, lay, style)
            fig.suptitle(f"Layout {lay}: lift at three stations", fontsize=10)
            add(fig, name("lift_stations"),
                f"Layout {lay}: reconstructed lift per unit span at three stations (near "
                "r/R = 0.5, 0.75, 0.95) against time, with the reference interpolated there; "
                f"{BAND_NOTE}. {_ramp_note(inputs)}", sec)
        fig = hinge_angle_figure(est.time, est.hinge_angles, inputs.reference.time,
                                 inputs.reference.hinge_angles, style)
        fig.suptitle(f"Layout {lay}: hinge angles", fontsize=10)
        add(fig, name("hinge_angles"),
            f"Layout {lay}: flap and lag hinge angles against time, estimated (dashed) and "
            f"reference (solid), every blade. {blades}", sec)
        fig, s = nis_figure(est.time, est.nis, est.dof, omega, style,
                            f"Layout {lay}: filter consistency (NIS)")
        add(fig, name("nis"),
            f"Layout {lay}: normalised innovation squared per step and its one-revolution "
            f"moving mean; expected value {s.dof} (the channels the filter used, all blades); the "
            f"grey band holds 95 % of a χ²({s.dof}) variable, the dotted lines 95 % of a "
            f"{s.window}-step mean of independent ones. {100 * s.fraction_inside:.0f} % of the "
            "steps lie inside the per-step bounds.", sec)
        fig = innovations_figure(est.time, est.innovations, channels, omega, style)
        fig.suptitle(f"Layout {lay}: innovations", fontsize=10)
        add(fig, name("innovations"),
            f"Layout {lay}: innovations (measured minus predicted) of every channel, one panel "
            "per sensor with every blade; thin: per step, thick: moving mean over 1/16 "
            "revolution (a bias, steady or periodic, shows as a mean away from zero).", sec)
        if lift is not None and lift.forward:
            _forward_figures(inputs, lay, omega, style, add, name, sec)

    if inputs.lifts:
        add(_rotor_figure(inputs, style), "rotor_thrust_inflow.png",
            "Rotor thrust and uniform inflow ratio against time: reference, open-loop user "
            f"model and the reconstruction of every layout (seed eq. 18). {_ramp_note(inputs)}"
            + (" Forward flight: the inflow shown is the mean induced inflow lambda_0 of the "
               "configured inflow model (uniform, Drees or Pitt-Peters' nu0), each from its "
               "own loads." if any(lf.forward for lf in inputs.lifts.values()) else ""),
            "Rotor")
    return out


def _forward_figures(inputs: ReportInputs, lay: str, omega: float, style: ReportStyle, add,
                     name, sec: str) -> None:
    """The forward-flight figures of one layout (:mod:`rotorid.report.forward`)."""
    from rotorid.report.forward import (
        AIRLOAD_STATIONS,
        FORWARD_BAND_NOTE,
        azimuth_figure,
        disk_figure,
        inputs_azimuth_figure,
    )

    lift, est = inputs.lifts[lay], inputs.estimates[lay]
    fig = disk_figure(inputs, lift, omega)
    fig.suptitle(f"Layout {lay}: lift on the rotor disk, last revolution, blade 0",
                 fontsize=10)
    add(fig, name("lift_disk"),
        f"Layout {lay}: lift per unit span on the rotor disk over the last revolution of "
        "blade 0, seen from above with the flight direction up (ψ = 180°) and the advancing "
        "side (ψ = 90°) on the right, radius from the first to the last reference station: "
        "the reference (its aero stations interpolated to the reconstruction's), the "
        "reconstruction (one colour scale for both) and their difference (own scale). "
        "Metric lift_disk_rms_error_pct.", sec)
    fig = azimuth_figure(inputs, lift, omega, style)
    fig.suptitle(f"Layout {lay}: lift against azimuth", fontsize=10)
    stations = ", ".join(f"{x:g}" for x in AIRLOAD_STATIONS)
    add(fig, name("lift_azimuth"),
        f"Layout {lay}: lift per unit span against the blade azimuth at r/R = {stations} over "
        f"the last revolution, reference (solid) and reconstruction (dashed), every blade; "
        f"{FORWARD_BAND_NOTE}. Metric lift_harmonics_error_pct at r/R = 0.865.", sec)
    fig = inputs_azimuth_figure(inputs, est, omega, style)
    fig.suptitle(f"Layout {lay}: unknown inputs over one revolution", fontsize=10)
    add(fig, name("inputs_azimuth"),
        f"Layout {lay}: estimated inputs p against the reference lift integrated over each "
        "input body, against the blade azimuth over the last revolution, every blade."
        + _smoothed_note(est), sec)


#: Forward-flight figure kinds per layout (after :data:`LAYOUT_FIGURE_KINDS`).
FORWARD_FIGURE_KINDS: tuple[str, ...] = ("lift_disk", "lift_azimuth", "inputs_azimuth")

#: Figure kinds per layout and the seed's numbers (for docs and tests).
LAYOUT_FIGURE_KINDS: tuple[str, ...] = (
    "sensor_layout", "sensors", "velocity_y", "lift_direct", "lift_distribution",
    "lift_error", "lift_stations", "hinge_angles", "nis", "innovations",
)
