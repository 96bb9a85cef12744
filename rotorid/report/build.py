"""Build the whole report: metrics, figures and ``index.html``, replaced atomically.

Everything is written into a temporary folder next to ``out_dir``, which is renamed over
``out_dir`` only at the end: a failure anywhere leaves the previous report intact.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from rich.markup import escape
from rich.table import Table

from rotorid.artefacts import temporary_prefix
from rotorid.report.figures import ReportStyle, report_figures
from rotorid.report.html import format_value, render_index
from rotorid.report.inputs import SCHEMA_VERSIONS, discover_layouts, load_inputs
from rotorid.report.measured import (
    is_measurement_run,
    load_measured,
    measured_figures,
    measured_metrics,
)
from rotorid.report.metrics import compute_metrics, flat_items
from rotorid.report.modes import load_modes, modes_figures, modes_metrics
from rotorid.report.planform import Planform
from rotorid.report.style import rendering_in_workers

FIGURES_DIR = "figures"
_MEASURED_INTRO = """Estimates from your own measurements (<code>rotorid estimate
--measurements</code>): there is no reference truth, so the page shows what the filter
itself can say: the signals it fitted, the estimated inputs and lift with their
uncertainty, and its consistency (NIS). Raw values: <a href="metrics.json">metrics.json</a>;
definitions: <code>rotorid/report/measured.py</code>."""
INDEX = "index.html"
METRICS = "metrics.json"


@dataclass(frozen=True)
class ReportResult:
    """What :func:`build_report` wrote (paths inside the final ``out_dir``).

    Attributes
    ----------
    metrics : dict
        The content of ``metrics.json``.
    figures : list of Path
        Every PNG of ``out_dir/figures/``, in page order (docs/metrics.md lists them).
    index : Path
        ``out_dir/index.html``.
    """

    metrics: dict
    figures: list[Path]
    index: Path


def omega_from_config(config_yaml: str) -> float:
    """Rotor speed, rad/s, from the config text (``flight.rotor_speed_rpm``)."""
    try:
        rpm = float(yaml.safe_load(config_yaml)["flight"]["rotor_speed_rpm"])
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(
            f"report: cannot read flight.rotor_speed_rpm from the config text ({exc!r}); "
            "pass omega explicitly"
        ) from None
    return rpm * 2.0 * math.pi / 60.0


def filter_checks(metrics: Mapping[str, Mapping[str, float]],
                  warnings: Mapping[str, Sequence[str] | None]) -> dict[str, dict]:
    """The page's "Filter checks" per layout: a NIS line from ``metrics`` and the warnings."""
    out: dict[str, dict] = {}
    for lay, warns in warnings.items():
        line = ""
        nis = metrics.get("nis_mean", {}).get(lay)
        n_y = metrics.get("n_measurements", {}).get(lay)
        inside = metrics.get("nis_fraction_in_95pct_bounds", {}).get(lay)
        if nis is not None:
            line = f"NIS mean {nis:.4g}" + (f" (expected {n_y:.0f})" if n_y is not None else "")
            if inside is not None:
                line += (f"; {100 * inside:.1f} % of the steps inside the 95 % chi-square "
                         "bounds (95 % when the filter is consistent)")
            line += "."
        out[lay] = {"nis_line": line, "warnings": None if warns is None else list(warns)}
    return out


def _replace_dir(tmp: Path, out_dir: Path) -> None:
    """Rename ``tmp`` over ``out_dir`` (moving the old one aside first, then deleting it)."""
    backup = None
    if out_dir.exists():
        backup = Path(tempfile.mkdtemp(prefix=temporary_prefix(out_dir.name, "old"),
                                       dir=out_dir.parent))
        backup.rmdir()
        os.replace(out_dir, backup)
    try:
        os.replace(tmp, out_dir)
    except BaseException:
        if backup is not None:
            os.replace(backup, out_dir)
        raise
    if backup is not None:
        shutil.rmtree(backup, ignore_errors=True)


def build_report(
    workdir: Path,
    out_dir: Path,
    config_yaml: str,
    style: ReportStyle,
    *,
    omega: float | None = None,
    layouts: Sequence[str] | None = None,
    schema_versions: Mapping[str, int] = SCHEMA_VERSIONS,
    planform: Planform | None = None,
    figures: bool = True,
    workers: int = 1,
) -> ReportResult:
    """Read the artefacts of ``workdir`` and write the report into ``out_dir``.

    Parameters
    ----------
    workdir : Path
        Work directory with ``reference.h5``, ``user_model.h5``, ``estimate_<layout>.h5``
        and ``lift_<layout>.h5``; or, when every estimate was made from a measurement
        CSV, only the estimates (and lifts): then the report is the measurement report
        of :mod:`rotorid.report.measured`.
    out_dir : Path
        Report folder: ``index.html``, ``metrics.json``, ``figures/fig06_*.png`` ...
        Replaced atomically (a failure leaves the previous report intact).
    config_yaml : str
        The YAML text of the config used (shown on the page; ``flight.rotor_speed_rpm``
        gives the rotor speed unless ``omega`` is passed).
    style : ReportStyle
    omega : float, optional, rad/s
        Rotor speed; default from ``config_yaml``.
    layouts : sequence of str, optional
        Default: every ``estimate_<layout>.h5`` present.
    schema_versions : mapping of stage name to int
    planform : Planform, optional
        Blade geometry of the layout drawings (the stage passes the validated config's);
        default: from the artefacts and ``config_yaml``.
    figures : bool
        Draw the figures (``report.figures``); False: ``metrics.json`` and ``index.html``
        only.
    workers : int
        Worker processes that write the figures (:func:`rotorid.report.style.
        rendering_in_workers`; the same PNGs); 1: all in this process.

    Raises
    ------
    rotorid.artefacts.ArtefactError
        A missing or outdated artefact.
    rotorid.report.metrics.MetricError
        A metric that is not finite.
    """
    workdir, out_dir = Path(workdir), Path(out_dir)
    w = omega if omega is not None else omega_from_config(config_yaml)
    lays = tuple(layouts) if layouts else discover_layouts(workdir)
    measured = is_measurement_run(workdir, lays, schema_versions["estimate"])
    if measured:
        runs, provenance = load_measured(workdir, lays, dict(schema_versions))
        metrics = measured_metrics(runs, provenance, w)
    else:
        inputs = load_inputs(workdir, layouts, schema_versions)
        metrics = compute_metrics(inputs, w)
        provenance = inputs.provenance
    modes = load_modes(workdir)
    if modes is not None:
        metrics = {**metrics, **modes_metrics(modes)}  # type: ignore[dict-item]
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=temporary_prefix(out_dir.name, "tmp"), dir=out_dir.parent))
    try:
        tmp.chmod(0o755)  # mkdtemp makes it private; a report is meant to be read
        (tmp / METRICS).write_text(json.dumps(metrics, indent=2) + "\n")
        with rendering_in_workers(workers if figures else 1):
            made = _figures(measured, runs if measured else inputs, w, style,
                            tmp / FIGURES_DIR, planform, config_yaml, figures, modes)
        if measured:
            warnings = {lay: run.warnings for lay, run in runs.items()}
            title, intro = "rotorid report: your measurements", _MEASURED_INTRO
            if any(run.forward for run in runs.values()):
                from rotorid.report.forward import RECORD_MISSING

                intro += (" <p><b>Forward flight.</b> The rotor-disk plot, the lift against "
                          "azimuth with its band and the inputs over a revolution are shown "
                          f"per layout. {RECORD_MISSING}</p>")
        else:
            warnings = {lay: est.warnings for lay, est in inputs.estimates.items()}
            title, intro = "rotorid report", None
        paths = [f.path for f in made]
        rel = [(f"{FIGURES_DIR}/{f.path.name}", f.caption, f.section) for f in made]
        html = render_index(metrics, rel, config_yaml, provenance, title=title, intro=intro,
                            checks=filter_checks(metrics, warnings))
        (tmp / INDEX).write_text(html, encoding="utf-8")
        _replace_dir(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ReportResult(
        metrics=metrics,
        figures=[out_dir / FIGURES_DIR / p.name for p in paths],
        index=out_dir / INDEX,
    )


def _figures(measured: bool, data: Any, omega: float, style: ReportStyle, out_dir: Path,
             planform: Planform | None, config_yaml: str, figures: bool, modes: Any
             ) -> list[Any]:
    """Every figure of the page, in page order (none if not ``figures``)."""
    if not figures:
        return []
    made = (measured_figures(data, omega, style, out_dir, planform, config_yaml) if measured
            else report_figures(data, omega, style, out_dir, planform, config_yaml))
    if modes is not None:
        made = [*made, *modes_figures(modes, style, out_dir)]
    return made


def metrics_table(metrics: Mapping[str, Mapping[str, float]]) -> Table:
    """A rich table of every metric, for the CLI's end-of-run summary."""
    table = Table(title="rotorid report: metrics", title_justify="left")
    table.add_column("metric", style="bold")
    table.add_column("key")
    table.add_column("value", justify="right")
    for key, sub in metrics.items():
        for i, (name, value) in enumerate(flat_items(sub)):
            table.add_row(key if i == 0 else "", escape(name), format_value(value))
    return table
