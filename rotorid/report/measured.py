"""The report of a run on your own measurements: no reference truth to compare with.

When every estimate in the work directory was made from a measurement CSV
(``rotorid estimate --measurements``, :mod:`rotorid.measurements`),
:func:`rotorid.report.build.build_report` writes this report instead of the paper's
Figs. 6-16, whether or not a ``reference.h5`` is present (a measurement is never graded
against the synthetic reference). Per layout it shows what the estimate itself can say:

* the measured and the estimated (a posteriori) sensor signals of blade 0 over the last
  two revolutions (the seed's Fig. 11 without the reference);
* the estimated lift inputs ``p`` of every blade over time with their ±2σ band from the
  filter covariance (the seed's Fig. 14);
* the reconstructed steady lift distribution (seed eq. 18, ``rotorid reconstruct``) with
  its ±2σ estimation-noise band, when ``lift_<layout>.h5`` exists (Figs. 15-16);
* the normalised innovation squared (NIS) against its expected value, the number of
  measurements: the filter's own consistency check.

Metrics (``metrics.json``): ``nis_mean`` and ``n_measurements``, ``filter_realtime_factor``,
the last-revolution mean of each input (``steady_input_N``, N, mean over the blades) and,
with the lift, the reconstructed rotor thrust (``reconstructed_thrust_N``, N).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rotorid.artefacts import Provenance, read_datasets, read_provenance  # noqa: E402
from rotorid.report.figures import ReportStyle, _save, sensor_figure  # noqa: E402
from rotorid.report.inputs import estimate_file, lift_file  # noqa: E402
from rotorid.signals import last_revolution_mean  # noqa: E402

__all__ = ["MeasuredRun", "is_measurement_run", "load_measured", "measured_metrics",
           "measured_figures"]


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
    measured, estimated : ndarray, shape (n_t, n_y), m or m/s
    nis : ndarray, shape (n_t,)
    lift_radius : ndarray, shape (n_s,), m, or None
    lift, lift_std : ndarray, shape (n_bl, n_s), N/m, or None
    n_used : int or None
        Channels the filter used (absent ones left out), None: all of ``channel_names``.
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
    n_used: int | None = None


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
        d = read_datasets(path, "estimate", schemas["estimate"],
                          ["time", "p", "P_input", "input_bodies", "channels/names",
                           "channels/measured", "channels/estimated", "nis"], layout=lay)
        prov[path.name] = read_provenance(path, "estimate", schemas["estimate"])
        lift_path = workdir / lift_file(lay)
        lr = lf = ls = None
        if lift_path.exists():
            g = read_datasets(lift_path, "reconstruct-lift", schemas["reconstruct-lift"],
                              ["stations/radius", "steady/lift", "steady/lift_std"], layout=lay)
            prov[lift_path.name] = read_provenance(lift_path, "reconstruct-lift",
                                                   schemas["reconstruct-lift"])
            lr, lf, ls = (np.asarray(g[k], dtype=float)
                          for k in ("stations/radius", "steady/lift", "steady/lift_std"))
        runs[lay] = MeasuredRun(
            layout=lay, time=np.asarray(d["time"], dtype=float),
            p=np.asarray(d["p"], dtype=float), p_cov=np.asarray(d["P_input"], dtype=float),
            input_bodies=tuple(str(s) for s in np.atleast_1d(d["input_bodies"])),
            channel_names=tuple(str(s) for s in np.atleast_1d(d["channels/names"])),
            measured=np.asarray(d["channels/measured"], dtype=float),
            estimated=np.asarray(d["channels/estimated"], dtype=float),
            nis=np.asarray(d["nis"], dtype=float), lift_radius=lr, lift=lf, lift_std=ls,
            n_used=prov[path.name].extra.get("n_measurements"),
        )
    return runs, prov


def measured_metrics(runs: dict[str, MeasuredRun], prov: dict[str, Provenance],
                     omega: float) -> dict[str, dict[str, float]]:
    """The metrics of a measurement run, ``{metric: {key: value}}`` (see module docstring)."""
    m: dict[str, dict[str, float]] = {
        "nis_mean": {}, "n_measurements": {}, "filter_realtime_factor": {},
        "steady_input_N": {}, "reconstructed_thrust_N": {},
    }
    for lay, run in runs.items():
        m["nis_mean"][lay] = float(np.nanmean(run.nis[1:]))
        m["n_measurements"][lay] = float(_n_used(run))
        extra = prov[estimate_file(lay)].extra
        m["filter_realtime_factor"][lay] = float(extra.get("realtime_factor", float("nan")))
        steady = last_revolution_mean(run.time, run.p, omega)  # (n_bl, n_p)
        for j, body in enumerate(run.input_bodies):
            m["steady_input_N"][f"{lay}/{body}"] = float(np.mean(steady[:, j]))
        if run.lift is not None and run.lift_radius is not None:
            m["reconstructed_thrust_N"][lay] = float(
                np.sum(np.trapezoid(run.lift, run.lift_radius, axis=-1)))
    return {k: v for k, v in m.items() if v}


def measured_figures(runs: dict[str, MeasuredRun], omega: float, style: ReportStyle,
                     out_dir: Path) -> list[tuple[Path, str]]:
    """Write the figures of every layout; returns ``(path, caption)`` pairs."""
    out: list[tuple[Path, str]] = []
    for lay, run in runs.items():
        out.append((_sensors(run, omega, style, out_dir),
                    f"Layout {lay}: measured and estimated sensor signals, blade 0, last two "
                    "revolutions (seed Fig. 11)."))
        out.append((_inputs(run, style, out_dir),
                    f"Layout {lay}: estimated lift inputs with ±2σ of the filter covariance "
                    "(seed Fig. 14)."))
        if run.lift is not None:
            out.append((_lift(run, style, out_dir),
                        f"Layout {lay}: reconstructed steady lift distribution with ±2σ of "
                        "the estimation noise (seed Figs. 15-16; model error not included)."))
        out.append((_nis(run, omega, style, out_dir),
                    f"Layout {lay}: normalised innovation squared, one-revolution moving "
                    "mean, against its expected value (the number of measurements)."))
    return out


def _n_used(run: MeasuredRun) -> int:
    """Channels the filter used: the NIS's expected value."""
    return len(run.channel_names) if run.n_used is None else int(run.n_used)


def _sensors(run: MeasuredRun, omega: float, style: ReportStyle, out_dir: Path) -> Path:
    fig = sensor_figure(run.time, run.measured, run.estimated, run.channel_names, omega, style)
    fig.suptitle(f"sensor signals, layout {run.layout}", fontsize=10)
    return _save(fig, out_dir, f"sensors_{run.layout}.png", style)


def _inputs(run: MeasuredRun, style: ReportStyle, out_dir: Path) -> Path:
    n_bl, n_p = run.p.shape[1:]
    fig, axes = plt.subplots(n_p, 1, figsize=(7, 2.2 * n_p + 0.8), sharex=True, squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, ax in enumerate(axes[:, 0]):
        for b in range(n_bl):
            c = style.estimate_color if b == 0 else colors[(b + 1) % len(colors)]
            sd = np.sqrt(np.maximum(run.p_cov[:, b, j, j], 0.0))
            ax.fill_between(run.time, run.p[:, b, j] - 2 * sd, run.p[:, b, j] + 2 * sd,
                            color=c, alpha=0.15, lw=0)
            ax.plot(run.time, run.p[:, b, j], "-", lw=1.0, color=c, label=f"blade {b}")
        ax.set_ylabel("lift [N]")
        ax.set_title(f"input on {run.input_bodies[j]}", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("time t [s]")
    fig.suptitle(f"estimated lift inputs ± 2σ, layout {run.layout}", fontsize=10)
    return _save(fig, out_dir, f"inputs_{run.layout}.png", style)


def _lift(run: MeasuredRun, style: ReportStyle, out_dir: Path) -> Path:
    assert run.lift is not None and run.lift_std is not None and run.lift_radius is not None
    fig, ax = plt.subplots(figsize=(7, 4.2))
    r = run.lift_radius
    for b in range(run.lift.shape[0]):
        ax.fill_between(r, run.lift[b] - 2 * run.lift_std[b], run.lift[b] + 2 * run.lift_std[b],
                        alpha=0.2, lw=0)
        ax.plot(r, run.lift[b], "-", label=f"blade {b}")
    ax.set_xlabel("radius r [m]")
    ax.set_ylabel("steady lift per unit span dL/dr [N/m]")
    ax.set_title(f"reconstructed steady lift ± 2σ (estimation noise), layout {run.layout}",
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    return _save(fig, out_dir, f"lift_{run.layout}.png", style)


def _nis(run: MeasuredRun, omega: float, style: ReportStyle, out_dir: Path) -> Path:
    t, nis = run.time[1:], run.nis[1:]
    # a record's steps need not be uniform: the median step sets the window
    n = max(int(round(2 * np.pi / omega / np.median(np.diff(t)))) if t.size > 1 else 1, 1)
    ok = np.isfinite(nis)
    kernel = np.ones(n)
    num = np.convolve(np.where(ok, nis, 0.0), kernel, mode="same")
    den = np.convolve(ok.astype(float), kernel, mode="same")
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(t, nis, ".", ms=1.5, color="0.7", label="NIS per step")
    ax.plot(t, num / np.maximum(den, 1.0), "-", color=style.estimate_color,
            label="moving mean (one revolution)")
    ax.axhline(_n_used(run), color=style.reference_color, ls="--",
               label=f"expected: {_n_used(run)} measurements")
    ax.set_yscale("log")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("NIS [-]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"filter consistency, layout {run.layout}", fontsize=10)
    return _save(fig, out_dir, f"nis_{run.layout}.png", style)
