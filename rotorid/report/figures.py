"""The seed's Figures 6-16, reproduced with matplotlib (Agg backend, no display).

One function per figure; each takes the loaded inputs, the rotor speed and a
:class:`ReportStyle`, writes one PNG into a folder and returns its path. The spanwise axis
is the radius from the hub centre, m. Displacement errors are plotted as
``100 (model - reference) / max |reference|`` at the body centres, so the largest absolute
value on a plot equals the corresponding distribution error of ``metrics.json``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from rotorid.report.inputs import ReportInputs  # noqa: E402
from rotorid.report.metrics import (  # noqa: E402
    body_index,
    estimate_steady_displacement_z,
    interp_along,
    last_revolutions,
    pointwise_error_pct,
    reference_velocity_y_at_bodies,
    velocity_bodies,
)

_LINESTYLES = ("-", "--", ":", "-.")
_LAYOUT_MARKERS = ("o", "s", "^", "D", "v")


@dataclass(frozen=True)
class ReportStyle:
    """Figure appearance (from the config's ``report`` section).

    Attributes
    ----------
    dpi : int
        Resolution, dots per inch.
    reference_color, estimate_color, user_model_color : str
        Matplotlib colours of the reference, the estimates and the open-loop user model.
    """

    dpi: int = 120
    reference_color: str = "black"
    estimate_color: str = "tab:red"
    user_model_color: str = "tab:blue"


def _save(fig: Figure, out_dir: Path, name: str, style: ReportStyle) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / name
    fig.tight_layout()
    fig.savefig(path, dpi=style.dpi)
    plt.close(fig)
    return path


def _layout_color(style: ReportStyle, i: int) -> str:
    """The estimate colour for the first layout, then the default cycle (skipping it)."""
    if i == 0:
        return style.estimate_color
    cycle = [c for c in ("tab:green", "tab:purple", "tab:orange", "tab:brown")
             if c != style.estimate_color]
    return cycle[(i - 1) % len(cycle)]


def pick_layout(inputs: ReportInputs, wanted: str, avoid: tuple[str, ...] = ()) -> tuple[str, str]:
    """The layout called ``wanted`` if present, else the first available one not in ``avoid``
    (else the first available one).

    Returns
    -------
    (layout, note) : the layout name and a title note, ``""`` or ``" (table2 absent: layout X)"``.
    """
    if wanted in inputs.estimates:
        return wanted, ""
    lays = list(inputs.layouts)
    lay = ([x for x in lays if x not in avoid] or lays)[0]
    return lay, f" ({wanted} absent: layout {lay})"


def first_layout(inputs: ReportInputs) -> tuple[str, str]:
    """The layout of Figs. 11, 12, 14 and 15: ``table2``, else the first other than ``table3``."""
    return pick_layout(inputs, "table2", avoid=("table3",))


def second_layout(inputs: ReportInputs) -> tuple[str, str]:
    """The layout of Figs. 13 and 16: ``table3``, else the first other than the first layout's."""
    return pick_layout(inputs, "table3", avoid=(first_layout(inputs)[0],))


# ----------------------------------------------------------------------------- 6-10


def _displacement_figure(inputs: ReportInputs, case: str, style: ReportStyle) -> Figure:
    rc, uc = inputs.reference.case(case), inputs.user_model.case(case)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for b in range(rc.steady_displacement_z.shape[0]):
        ls = _LINESTYLES[b % len(_LINESTYLES)]
        ax.plot(rc.node_radius, 1e3 * rc.steady_displacement_z[b], ls, marker="o",
                color=style.reference_color, label=f"reference (nodes), blade {b}")
        ax.plot(uc.body_radius, 1e3 * uc.steady_displacement_z[b], ls, marker="s",
                color=style.user_model_color, label=f"user model (body centres), blade {b}")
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
        ax.plot(r, err[b], _LINESTYLES[b % len(_LINESTYLES)], marker="s",
                color=style.user_model_color, label=f"user model vs reference, blade {b}")
    return fig, ax


def fig06(inputs: ReportInputs, omega: float, style: ReportStyle, out_dir: Path) -> Path:
    """Seed Fig. 6: steady vertical displacement along the span, rotation + gravity."""
    fig = _displacement_figure(inputs, "gravity", style)
    fig.axes[0].set_title("Fig. 6 - rotating blades under gravity: steady vertical "
                          "displacement", fontsize=10)
    return _save(fig, out_dir, "fig06_displacement_gravity.png", style)


def fig07(inputs: ReportInputs, omega: float, style: ReportStyle, out_dir: Path) -> Path:
    """Seed Fig. 7: relative error of the user model's displacement (Fig. 6), percent."""
    fig, ax = _error_figure(inputs, "gravity", style)
    _error_axes(ax, "Fig. 7 - gravity: relative error of the user-model displacement")
    return _save(fig, out_dir, "fig07_displacement_error_gravity.png", style)


def fig08(inputs: ReportInputs, omega: float, style: ReportStyle, out_dir: Path) -> Path:
    """Seed Fig. 8: as Fig. 6 with aerodynamics."""
    fig = _displacement_figure(inputs, "aero", style)
    fig.axes[0].set_title("Fig. 8 - rotating blades, gravity + aerodynamics: steady vertical "
                          "displacement", fontsize=10)
    return _save(fig, out_dir, "fig08_displacement_aero.png", style)


def fig09(inputs: ReportInputs, omega: float, style: ReportStyle, out_dir: Path) -> Path:
    """Seed Fig. 9: as Fig. 7 with aerodynamics."""
    fig, ax = _error_figure(inputs, "aero", style)
    _error_axes(ax, "Fig. 9 - gravity + aerodynamics: relative error of the user-model "
                    "displacement")
    return _save(fig, out_dir, "fig09_displacement_error_aero.png", style)


def fig10(inputs: ReportInputs, omega: float, style: ReportStyle, out_dir: Path) -> Path:
    """Seed Fig. 10: relative error of the estimated displacement field, every layout,
    against the open-loop user model's (Fig. 9) for reference."""
    r, err = _user_model_error(inputs, "aero")
    rc = inputs.reference.aero
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.plot(r, err[0], "--", marker="s", color=style.user_model_color,
            label="open-loop user model, blade 0")
    for i, (lay, est) in enumerate(inputs.estimates.items()):
        z = estimate_steady_displacement_z(est, omega)
        ref_at = interp_along(est.body_radius, rc.node_radius, rc.steady_displacement_z)
        e = pointwise_error_pct(ref_at, z)
        ax.plot(est.body_radius, e[0], "-", marker=_LAYOUT_MARKERS[i % len(_LAYOUT_MARKERS)],
                color=_layout_color(style, i), label=f"estimate, layout {lay}, blade 0")
    _error_axes(ax, "Fig. 10 - gravity + aerodynamics: relative error of the estimated "
                    "displacement")
    return _save(fig, out_dir, "fig10_displacement_error_estimate.png", style)


# ----------------------------------------------------------------------------- 11-14


def _channel_label(name: str) -> tuple[str, str]:
    """Readable label and unit of a channel ``blade<b>/<body>/<quantity>/<dir>/<frame>``."""
    parts = name.split("/")
    unit = "m/s" if "velocity" in parts else "m"
    return name.replace("/", " "), unit


def fig11(inputs: ReportInputs, omega: float, style: ReportStyle, out_dir: Path,
          max_channels: int = 4, n_rev: float = 2.0) -> Path:
    """Seed Fig. 11: measured vs estimated sensor signals (layout table2), last revolutions."""
    lay, note = first_layout(inputs)
    est = inputs.estimates[lay]
    fig = sensor_figure(est.time, est.measured, est.estimated, est.channel_names, omega,
                        style, max_channels, n_rev)
    fig.suptitle(f"Fig. 11 - sensor signals, layout {lay}{note}", fontsize=10)
    return _save(fig, out_dir, "fig11_sensors_table2.png", style)


def sensor_figure(time: np.ndarray, measured: np.ndarray, estimated: np.ndarray,
                  names, omega: float, style: ReportStyle, max_channels: int = 4,
                  n_rev: float = 2.0) -> Figure:
    """Measured vs estimated channels of blade 0 (at most ``max_channels``), last revolutions.

    ``measured``, ``estimated`` : (n_t, n_y), m or m/s; ``names`` the channel names.
    """
    names = list(names)
    chosen = [j for j, n in enumerate(names) if n.startswith("blade0/")][:max_channels]
    chosen = chosen or list(range(min(max_channels, len(names))))
    sel = last_revolutions(time, omega, n_rev)
    t = time[sel]
    fig, axes = plt.subplots(len(chosen), 1, figsize=(7, 1.9 * len(chosen) + 0.8),
                             sharex=True, squeeze=False)
    for ax, j in zip(axes[:, 0], chosen, strict=True):
        label, unit = _channel_label(names[j])
        ax.plot(t, measured[sel, j], ".", ms=2.5, color=style.reference_color,
                label="measured")
        ax.plot(t, estimated[sel, j], "-", lw=1.3, color=style.estimate_color,
                label="estimated (a posteriori)")
        ax.set_ylabel(f"[{unit}]")
        ax.set_title(label, fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("time t [s]")
    return fig


def _velocity_figure(inputs: ReportInputs, omega: float, style: ReportStyle, lay: str,
                     title: str, n_rev: float = 2.0) -> Figure:
    est = inputs.estimates[lay]
    idx = velocity_bodies(est.body_radius.size)
    sel = last_revolutions(est.time, omega, n_rev)
    v_ref = reference_velocity_y_at_bodies(inputs, est.body_radius[idx])
    fig, axes = plt.subplots(len(idx), 1, figsize=(7, 2.3 * len(idx) + 0.8), sharex=True,
                             squeeze=False)
    for k, (ax, b) in enumerate(zip(axes[:, 0], idx, strict=True)):
        ax.plot(est.time[sel], v_ref[sel, 0, k], "-", color=style.reference_color,
                label="reference")
        ax.plot(est.time[sel], est.velocity_fixed[sel, 0, b, 1], "--",
                color=style.estimate_color, label=f"estimated, layout {lay}")
        ax.set_ylabel("v_y (fixed) [m/s]")
        ax.set_title(f"elem{b + 1} (r = {est.body_radius[b]:.2f} m), blade 0", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("time t [s]")
    fig.suptitle(title, fontsize=10)
    return fig


def fig12(inputs: ReportInputs, omega: float, style: ReportStyle, out_dir: Path) -> Path:
    """Seed Fig. 12: fixed-frame y-velocities of elem3 and elem4, layout table2."""
    lay, note = first_layout(inputs)
    fig = _velocity_figure(inputs, omega, style, lay,
                           f"Fig. 12 - in-plane (y) velocity, layout {lay}{note}")
    return _save(fig, out_dir, "fig12_velocity_y_table2.png", style)


def fig13(inputs: ReportInputs, omega: float, style: ReportStyle, out_dir: Path) -> Path:
    """Seed Fig. 13: as Fig. 12, layout table3."""
    lay, note = second_layout(inputs)
    fig = _velocity_figure(inputs, omega, style, lay,
                           f"Fig. 13 - in-plane (y) velocity, layout {lay}{note}")
    return _save(fig, out_dir, "fig13_velocity_y_table3.png", style)


def fig14(inputs: ReportInputs, omega: float, style: ReportStyle, out_dir: Path) -> Path:
    """Seed Fig. 14: direct lift estimates on the input bodies vs the reference body lift."""
    lay, note = first_layout(inputs)
    est, ref = inputs.estimates[lay], inputs.reference
    n_p = len(est.input_bodies)
    fig, axes = plt.subplots(max(n_p, 1), 1, figsize=(7, 2.3 * max(n_p, 1) + 0.8),
                             sharex=True, squeeze=False)
    for j, (ax, name) in enumerate(zip(axes[:, 0], est.input_bodies, strict=False)):
        b = body_index(name)
        ax.plot(ref.time, ref.body_lift[:, 0, b], "-", color=style.reference_color,
                label="reference body lift")
        ax.plot(est.time, est.p[:, 0, j], "--", color=style.estimate_color,
                label=f"estimated input, layout {lay}")
        ax.set_ylabel("lift [N]")
        ax.set_title(f"{name}, blade 0", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("time t [s]")
    fig.suptitle(f"Fig. 14 - direct lift estimation, layout {lay}{note}", fontsize=10)
    return _save(fig, out_dir, "fig14_lift_direct.png", style)


# ----------------------------------------------------------------------------- 15-16


def _lift_figure(inputs: ReportInputs, style: ReportStyle, lay: str, title: str) -> Figure:
    lift, ref = inputs.lifts[lay], inputs.reference
    r = lift.station_radius
    fig, ax = plt.subplots(figsize=(7, 4.2))
    lo = lift.steady_lift[0] - 2.0 * lift.steady_lift_std[0]
    hi = lift.steady_lift[0] + 2.0 * lift.steady_lift_std[0]
    ax.fill_between(r, lo, hi, color=style.estimate_color, alpha=0.2, lw=0,
                    label="± 2σ of the estimation noise (model error not included)")
    ax.plot(r, lift.steady_lift[0], "-", color=style.estimate_color,
            label=f"reconstructed, layout {lay}")
    ax.plot(ref.station_radius, ref.steady_lift[0], "o-", ms=4, lw=0.8,
            color=style.reference_color, label="reference (aero stations)")
    ax.set_xlabel("radius r [m]")
    ax.set_ylabel("steady lift per unit span dL/dr [N/m]")
    ax.set_title(title + ", blade 0", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    return fig


def fig15(inputs: ReportInputs, omega: float, style: ReportStyle, out_dir: Path) -> Path:
    """Seed Fig. 15: reconstructed steady lift distribution vs reference, layout table2."""
    lay, note = first_layout(inputs)
    fig = _lift_figure(inputs, style, lay, f"Fig. 15 - lift distribution, layout {lay}{note}")
    return _save(fig, out_dir, "fig15_lift_distribution_table2.png", style)


def fig16(inputs: ReportInputs, omega: float, style: ReportStyle, out_dir: Path) -> Path:
    """Seed Fig. 16: as Fig. 15, layout table3."""
    lay, note = second_layout(inputs)
    fig = _lift_figure(inputs, style, lay, f"Fig. 16 - lift distribution, layout {lay}{note}")
    return _save(fig, out_dir, "fig16_lift_distribution_table3.png", style)


#: Every figure function, in the seed's order.
FIGURES = (fig06, fig07, fig08, fig09, fig10, fig11, fig12, fig13, fig14, fig15, fig16)
