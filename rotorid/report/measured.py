"""The report of a run on your own measurements: no reference truth to compare with.

When every estimate in the work directory was made from a measurement CSV
(``rotorid estimate --measurements``, :mod:`rotorid.measurements`),
:func:`rotorid.report.build.build_report` writes this report instead of the paper's
Figs. 6-16, whether or not a ``reference.h5`` is present (a measurement is never graded
against the synthetic reference). Per layout it shows what the estimate itself can say:

* the measured and the estimated (a posteriori) sensor signals of every channel over the
  last two revolutions (the seed's Fig. 11 without the reference);
* the estimated lift inputs ``p`` of every blade over time with their ±2σ band from the
  filter covariance (the seed's Fig. 14);
* the reconstructed steady lift distribution (seed eq. 18, ``rotorid reconstruct``) with
  its ±2σ estimation-noise band, when ``lift_<layout>.h5`` exists (Figs. 15-16);
* the normalised innovation squared (NIS) against its expected value (the number of
  measurements) and its chi-square bounds, and the innovations of every channel: the
  filter's own consistency check;
* a drawing of the layout on the blade planform, the estimated hinge angles, and, with the
  lift, the lift at three stations and the rotor thrust and inflow against time.
* in forward flight (the lift artefact has ``forward/``), what needs no reference: the
  reconstructed lift on the rotor disk, the lift against azimuth at r/R = 0.675, 0.865,
  0.965 with its band and the inputs over the last revolution, on the record's own hub
  azimuth (:mod:`rotorid.report.forward`, "records"); the page says what is missing (the
  reference and difference disks, the error metrics: there is no reference lift).

The sensor, NIS, innovation, hinge-angle and layout figures are the reference report's own
(:mod:`rotorid.report.diagnostics`, :mod:`rotorid.report.planform`).

Metrics (``metrics.json``): ``nis_mean``, ``nis_fraction_in_95pct_bounds`` and
``n_measurements``, ``filter_realtime_factor``,
the last-revolution mean of each input (``steady_input_N``, N, mean over the blades) and,
with the lift, the reconstructed rotor thrust (``reconstructed_thrust_N``, N); in forward
flight the amplitudes of the reconstruction's 0, 1 and 2/rev harmonics at r/R = 0.865
(``lift_harmonics_amplitude_N_per_m.<layout>.{0,1,2}``, N/m, mean over the blades).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rotorid.artefacts import Provenance, read_datasets, read_provenance  # noqa: E402
from rotorid.report.channels import parse_channels  # noqa: E402
from rotorid.report.diagnostics import (  # noqa: E402
    RotorCurve,
    hinge_angle_figure,
    innovations_figure,
    lift_stations_figure,
    nis_figure,
    rotor_figure,
    sensor_figure,
)
from rotorid.report.figures import BAND_NOTE, Z95, ReportFigure  # noqa: E402
from rotorid.report.inputs import (  # noqa: E402
    _n_used,
    _present,
    _strings,
    _warnings,
    estimate_angles,
    estimate_file,
    lift_file,
)
from rotorid.report.metrics import nis_summary  # noqa: E402
from rotorid.report.planform import (  # noqa: E402
    Planform,
    draw_sensor_layout,
    planform_from_artefacts,
)
from rotorid.report.style import ReportStyle, blade_style, file_slugs  # noqa: E402
from rotorid.report.style import save as _save  # noqa: E402
from rotorid.signals import last_revolution_mean  # noqa: E402

__all__ = ["MeasuredRun", "is_measurement_run", "load_measured", "measured_metrics",
           "measured_figures"]


@dataclass(frozen=True)
class LiftHistory:
    """The lift reconstruction over time (``lift_<layout>.h5``).

    Attributes
    ----------
    time : ndarray, shape (n_t,), s
    lift, lift_std : ndarray, shape (n_t, n_bl, n_s), N/m
    thrust : ndarray, shape (n_t,), N
    lambda_i : ndarray, shape (n_t,), -
    """

    time: np.ndarray
    lift: np.ndarray
    lift_std: np.ndarray
    thrust: np.ndarray
    lambda_i: np.ndarray


@dataclass(frozen=True)
class MeasuredRun:
    """One layout's estimate (and lift, if reconstructed) from a measurement CSV.

    Attributes
    ----------
    layout : str
    time : ndarray, shape (n_t,), s
    p : ndarray, shape (n_t, n_bl, n_p), N
    p_cov : ndarray, shape (n_t, n_bl, n_p, n_p), N^2
    input_bodies : tuple of str
    channel_names : tuple of str
    measured, estimated : ndarray, shape (n_t, n_y), unit of each channel
    nis : ndarray, shape (n_t,)
    lift_radius : ndarray, shape (n_s,), m, or None
    lift, lift_std : ndarray, shape (n_bl, n_s), N/m, or None
    innovations : ndarray, shape (n_t, n_y), unit of each channel
    channel_units : tuple of str or None
    body_radius : ndarray, shape (n_b,), m
    hinge_angles : dict of str to ndarray, shape (n_t, n_bl), rad
    warnings : tuple of str or None
        The filter's observability warnings (``extra.warnings``).
    n_used : int or None
        Channels the filter used (``extra.n_measurements``), None: all of ``channel_names``.
    smoothed : bool
        ``p``, ``p_cov``, ``hinge_angles`` and the lift are the RTS smoother's.
    lift_history : LiftHistory or None
        The reconstruction over time, when ``lift_<layout>.h5`` exists.
    azimuth : ndarray, shape (n_t,), rad, or None
        The record's hub azimuth (``hub/azimuth``, unwrapped; the record's own when it
        has one); None: ``omega t``.
    forward : bool
        The lift was reconstructed in forward flight (``forward/`` in the lift artefact).
    """

    layout: str
    time: np.ndarray
    p: np.ndarray
    p_cov: np.ndarray
    input_bodies: tuple[str, ...]
    channel_names: tuple[str, ...]
    measured: np.ndarray
    estimated: np.ndarray
    nis: np.ndarray
    lift_radius: np.ndarray | None
    lift: np.ndarray | None
    lift_std: np.ndarray | None
    innovations: np.ndarray
    channel_units: tuple[str, ...] | None
    body_radius: np.ndarray
    hinge_angles: dict[str, np.ndarray]
    warnings: tuple[str, ...] | None
    n_used: int | None = None
    lift_history: LiftHistory | None = None
    smoothed: bool = False
    azimuth: np.ndarray | None = None
    forward: bool = False

    def hub_azimuth(self, omega: float) -> np.ndarray:
        """The hub azimuth at every sample (n_t,), rad: the record's, else ``omega t``."""
        return self.azimuth if self.azimuth is not None else omega * self.time

    @property
    def dof(self) -> int:
        """Degrees of freedom of the NIS."""
        return len(self.channel_names) if self.n_used is None else self.n_used


def is_measurement_run(workdir: Path, layouts: Sequence[str], schema: int) -> bool:
    """True if every estimate came from a measurement CSV (``reference.h5`` or not).

    A mix of measurement and reference estimates is refused by the reference report
    (:func:`rotorid.report.inputs.load_inputs`), which never grades measurements against
    the synthetic truth.
    """
    if not layouts:
        return False
    for lay in layouts:
        try:
            prov = read_provenance(Path(workdir) / estimate_file(lay), "estimate", schema)
        except Exception:  # a missing/foreign estimate: the usual report raises the error
            return False
        if "measurements" not in prov.input_hashes:
            return False
    return True


def load_measured(workdir: Path, layouts: Sequence[str], schemas: dict[str, int]
                  ) -> tuple[dict[str, MeasuredRun], dict[str, Provenance]]:
    """Read each layout's estimate (and lift when present) and every provenance."""
    workdir = Path(workdir)
    runs: dict[str, MeasuredRun] = {}
    prov: dict[str, Provenance] = {}
    for lay in layouts:
        path = workdir / estimate_file(lay)
        prov[path.name] = read_provenance(path, "estimate", schemas["estimate"])
        smoothed = bool(prov[path.name].extra.get("smoothed", False))
        sm = ["smoothed/p", "smoothed/P_input", "smoothed/hinge_angles"] if smoothed else []
        d = read_datasets(path, "estimate", schemas["estimate"],
                          ["time", "p", "P_input", "input_bodies", "channels/names",
                           "channels/measured", "channels/estimated", "nis", "innovations",
                           "bodies/radius", *sm]
                          + _present(path, ["channels/units", "state_names", "x",
                                            "hinge_angles", "hinge", "hub/azimuth"]),
                          layout=lay)
        for key in ("p", "P_input", "hinge_angles") if smoothed else ():
            d[key] = d[f"smoothed/{key}"]  # the smoother's estimate (offline identification)
        lift_path = workdir / lift_file(lay)
        lr = lf = ls = None
        hist: LiftHistory | None = None
        forward = False
        if lift_path.exists():
            forward = bool(_present(lift_path, ["forward/inflow"]))
            g = read_datasets(lift_path, "reconstruct-lift", schemas["reconstruct-lift"],
                              ["stations/radius", "steady/lift", "steady/lift_std", "time",
                               "lift", "lift_std", "thrust", "lambda_i"], layout=lay)
            prov[lift_path.name] = read_provenance(lift_path, "reconstruct-lift",
                                                   schemas["reconstruct-lift"])
            lr, lf, ls = (np.asarray(g[k], dtype=float)
                          for k in ("stations/radius", "steady/lift", "steady/lift_std"))
            hist = LiftHistory(*(np.asarray(g[k], dtype=float)
                                 for k in ("time", "lift", "lift_std", "thrust", "lambda_i")))
        runs[lay] = MeasuredRun(
            layout=lay, time=np.asarray(d["time"], dtype=float),
            p=np.asarray(d["p"], dtype=float), p_cov=np.asarray(d["P_input"], dtype=float),
            input_bodies=tuple(str(s) for s in np.atleast_1d(d["input_bodies"])),
            channel_names=tuple(str(s) for s in np.atleast_1d(d["channels/names"])),
            measured=np.asarray(d["channels/measured"], dtype=float),
            estimated=np.asarray(d["channels/estimated"], dtype=float),
            nis=np.asarray(d["nis"], dtype=float), lift_radius=lr, lift=lf, lift_std=ls,
            innovations=np.asarray(d["innovations"], dtype=float),
            channel_units=_strings(d["channels/units"]) if "channels/units" in d else None,
            body_radius=np.asarray(d["bodies/radius"], dtype=float),
            hinge_angles=estimate_angles(d),
            warnings=_warnings(prov[path.name].extra),
            n_used=_n_used(prov[path.name].extra), lift_history=hist, smoothed=smoothed,
            azimuth=(np.asarray(d["hub/azimuth"], dtype=float) if "hub/azimuth" in d
                     else None),
            forward=forward,
        )
    return runs, prov


def measured_metrics(runs: dict[str, MeasuredRun], prov: dict[str, Provenance],
                     omega: float) -> dict[str, dict[str, float]]:
    """The metrics of a measurement run, ``{metric: {key: value}}`` (see module docstring)."""
    m: dict[str, dict[str, float]] = {
        "nis_mean": {}, "nis_fraction_in_95pct_bounds": {}, "n_measurements": {},
        "filter_realtime_factor": {},
        "steady_input_N": {}, "reconstructed_thrust_N": {},
        "lift_harmonics_amplitude_N_per_m": {},
    }
    for lay, run in runs.items():
        nis = nis_summary(run.nis, run.dof, 1)
        m["nis_mean"][lay] = nis.mean
        m["nis_fraction_in_95pct_bounds"][lay] = nis.fraction_inside
        m["n_measurements"][lay] = float(run.dof)
        extra = prov[estimate_file(lay)].extra
        m["filter_realtime_factor"][lay] = float(extra.get("realtime_factor", float("nan")))
        steady = last_revolution_mean(run.time, run.p, omega)  # (n_bl, n_p)
        for j, body in enumerate(run.input_bodies):
            m["steady_input_N"][f"{lay}/{body}"] = float(np.mean(steady[:, j]))
        if run.lift is not None and run.lift_radius is not None:
            m["reconstructed_thrust_N"][lay] = float(
                np.sum(np.trapezoid(run.lift, run.lift_radius, axis=-1)))
        h = run.lift_history
        if run.forward and h is not None and run.lift_radius is not None:
            from rotorid.report.forward import record_lift_harmonics

            m["lift_harmonics_amplitude_N_per_m"][lay] = record_lift_harmonics(  # type: ignore[assignment]
                h.time, run.hub_azimuth(omega), run.lift_radius, h.lift)
    return {k: v for k, v in m.items() if v}


def measured_figures(runs: dict[str, MeasuredRun], omega: float, style: ReportStyle,
                     out_dir: Path, planform: Planform | None = None, config_yaml: str = ""
                     ) -> list[ReportFigure]:
    """Write the figures of every layout; returns them in page order with captions."""
    out: list[ReportFigure] = []
    slugs = file_slugs(runs)
    for lay, run in runs.items():
        slug, sec = slugs[lay], f"Layout {lay}"
        channels = parse_channels(run.channel_names, run.channel_units)
        pf = (replace(planform, body_radius=run.body_radius) if planform is not None else
              planform_from_artefacts(config_yaml, run.body_radius, run.lift_radius))
        out.append(ReportFigure(draw_sensor_layout(
            pf, list(channels), f"Layout {lay}: sensors on the blade planform (every "
            "blade)", style, out_dir, f"sensor_layout_{slug}.png"),
            f"Layout {lay}: where each sensor sits on the blade (seen from above, leading edge "
            "up, chord exaggerated); marker = quantity, label = direction and frame; a sensor on "
            "only some blades names them.", sec))
        fig = sensor_figure(run.time, run.measured, run.estimated, channels, omega, style)
        fig.suptitle(f"Layout {lay}: measured vs estimated signals", fontsize=10)
        out.append(ReportFigure(_save(fig, out_dir, f"sensors_{slug}.png", style),
                   f"Layout {lay}: measured (dots) and a-posteriori estimated (lines) signals of "
                   f"every channel ({len(channels)}), one panel per sensor with every blade, "
                   "grouped by quantity, last two revolutions (seed Fig. 11).", sec))
        out.append(ReportFigure(_inputs(run, style, out_dir, slug),
                   f"Layout {lay}: estimated lift inputs, every blade; the band is ±2σ of the "
                   "filter's input covariance (estimation noise only; seed Fig. 14).", sec))
        if run.lift is not None:
            out.append(ReportFigure(_lift(run, style, out_dir, slug),
                       f"Layout {lay}: reconstructed steady lift distribution (seed Figs. "
                       f"15-16); {BAND_NOTE}.", sec))
        h = run.lift_history
        if h is not None and run.lift_radius is not None:
            fig = lift_stations_figure(h.time, run.lift_radius, h.lift, h.lift_std, style)
            fig.suptitle(f"Layout {lay}: lift at three stations", fontsize=10)
            out.append(ReportFigure(_save(fig, out_dir, f"lift_stations_{slug}.png", style),
                       f"Layout {lay}: reconstructed lift per unit span at three stations "
                       "(near r/R = 0.5, 0.75, 0.95) against time, every blade; "
                       f"{BAND_NOTE}.", sec))
            fig = rotor_figure([RotorCurve(f"reconstructed, layout {lay}", h.time, h.thrust,
                                           h.lambda_i, {"color": style.estimate_color})])
            out.append(ReportFigure(_save(fig, out_dir, f"rotor_thrust_inflow_{slug}.png",
                                          style),
                       f"Layout {lay}: rotor thrust and uniform inflow ratio of the "
                       "reconstruction against time (seed eq. 18); it follows the config's "
                       "aerodynamic ramp (simulation.aero_ramp).", sec))
        if run.forward and h is not None and run.lift_radius is not None:
            out.extend(_forward_figures(run, omega, style, out_dir, slug, sec))
        if run.hinge_angles:
            fig = hinge_angle_figure(run.time, run.hinge_angles, None, None, style)
            fig.suptitle(f"Layout {lay}: estimated hinge angles", fontsize=10)
            out.append(ReportFigure(_save(fig, out_dir, f"hinge_angles_{slug}.png", style),
                       f"Layout {lay}: estimated flap and lag hinge angles, every blade.", sec))
        fig, s = nis_figure(run.time, run.nis, run.dof, omega, style,
                            f"Layout {lay}: filter consistency (NIS)")
        out.append(ReportFigure(_save(fig, out_dir, f"nis_{slug}.png", style),
                   f"Layout {lay}: normalised innovation squared per step and its "
                   f"one-revolution moving mean; expected value {s.dof}; the grey band holds "
                   f"95 % of a χ²({s.dof}) variable, the dotted lines 95 % of a {s.window}-step "
                   f"mean. {100 * s.fraction_inside:.0f} % of the steps lie inside the per-step "
                   "bounds.", sec))
        fig = innovations_figure(run.time, run.innovations, channels, omega, style)
        fig.suptitle(f"Layout {lay}: innovations", fontsize=10)
        out.append(ReportFigure(_save(fig, out_dir, f"innovations_{slug}.png", style),
                   f"Layout {lay}: innovations of every channel (thin: per step, thick: "
                   "moving mean over 1/16 revolution).", sec))
    return out


def _inputs(run: MeasuredRun, style: ReportStyle, out_dir: Path, slug: str) -> Path:
    n_bl, n_p = run.p.shape[1:]
    fig, axes = plt.subplots(n_p, 1, figsize=(7, 2.2 * n_p + 0.8), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        for b in range(n_bl):
            kw = blade_style(style.estimate_color, b, run.time.size)
            sd = np.sqrt(np.maximum(run.p_cov[:, b, j, j], 0.0))
            ax.fill_between(run.time, run.p[:, b, j] - 2 * sd, run.p[:, b, j] + 2 * sd,
                            color=kw["color"], alpha=0.15, lw=0)
            ax.plot(run.time, run.p[:, b, j], lw=1.0, label=f"blade {b}", **kw)
        ax.set_ylabel("lift [N]")
        ax.set_title(f"input on {run.input_bodies[j]}", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("time t [s]")
    fig.suptitle(f"{'smoothed' if run.smoothed else 'estimated'} lift inputs ± 2σ, layout "
                 f"{run.layout}", fontsize=10)
    return _save(fig, out_dir, f"inputs_{slug}.png", style)


def _lift(run: MeasuredRun, style: ReportStyle, out_dir: Path, slug: str) -> Path:
    assert run.lift is not None and run.lift_std is not None and run.lift_radius is not None
    fig, ax = plt.subplots(figsize=(7, 4.2))
    r = run.lift_radius
    for b in range(run.lift.shape[0]):
        kw = blade_style(style.estimate_color, b, r.size)
        ax.fill_between(r, run.lift[b] - Z95 * run.lift_std[b],
                        run.lift[b] + Z95 * run.lift_std[b],
                        color=kw["color"], alpha=0.2, lw=0)
        ax.plot(r, run.lift[b], label=f"blade {b}", **kw)
    ax.set_xlabel("radius r [m]")
    ax.set_ylabel("steady lift per unit span dL/dr [N/m]")
    ax.set_title(f"reconstructed steady lift, 95 % band (noise + model error), layout "
                 f"{run.layout}" + (" (smoothed estimate)" if run.smoothed else ""),
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    return _save(fig, out_dir, f"lift_{slug}.png", style)


def _forward_figures(run: MeasuredRun, omega: float, style: ReportStyle, out_dir: Path,
                     slug: str, sec: str) -> list[ReportFigure]:
    """The forward-flight figures a record can have: the reconstruction on the disk, the
    lift against azimuth with its band and the inputs over a revolution (no reference)."""
    from rotorid.report.forward import (
        AIRLOAD_STATIONS,
        RECORD_MISSING,
        record_azimuth_figure,
        record_disk_figure,
        record_inputs_azimuth_figure,
    )

    h, r, lay = run.lift_history, run.lift_radius, run.layout
    assert h is not None and r is not None
    psi = run.hub_azimuth(omega)
    out = []
    fig = record_disk_figure(psi, r, h.lift)
    fig.suptitle(f"Layout {lay}: reconstructed lift on the rotor disk, last revolution, "
                 "blade 0", fontsize=10)
    out.append(ReportFigure(_save(fig, out_dir, f"lift_disk_{slug}.png", style),
               f"Layout {lay}: reconstructed lift per unit span on the rotor disk over the "
               "record's last revolution of blade 0, seen from above with the flight "
               "direction up (ψ = 180°) and the advancing side (ψ = 90°) on the right. "
               f"{RECORD_MISSING}", sec))
    fig = record_azimuth_figure(psi, r, h.lift, h.lift_std, style)
    fig.suptitle(f"Layout {lay}: reconstructed lift against azimuth", fontsize=10)
    stations = ", ".join(f"{x:g}" for x in AIRLOAD_STATIONS)
    out.append(ReportFigure(_save(fig, out_dir, f"lift_azimuth_{slug}.png", style),
               f"Layout {lay}: reconstructed lift per unit span against the blade azimuth at "
               f"r/R = {stations} over the last revolution, every blade; {BAND_NOTE}. No "
               "reference curve: a record has no truth.", sec))
    fig = record_inputs_azimuth_figure(psi, run.p, run.p_cov, run.input_bodies, style)
    fig.suptitle(f"Layout {lay}: estimated inputs over one revolution", fontsize=10)
    out.append(ReportFigure(_save(fig, out_dir, f"inputs_azimuth_{slug}.png", style),
               f"Layout {lay}: {'smoothed' if run.smoothed else 'estimated'} inputs p "
               "against the blade azimuth over the last revolution, every blade, ±2σ of the "
               "filter's input covariance (no reference body lift for a record).", sec))
    return out
