"""``index.html``: one self-contained page (plain HTML and a little CSS; no JS, no network).

The figures sit beside the page and are linked relatively (``figures/fig06_...png``).
The page holds the results table (every metric), the config used (its YAML text) and
the provenance of every artefact.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from html import escape

from rotorid.artefacts import Provenance
from rotorid.report.metrics import flat_items

_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px;
       color: #222; line-height: 1.4; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em;
       border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left;
         vertical-align: top; }
th { background: #f3f3f3; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #555; }
figcaption b { color: #222; }
h3 { font-size: 1.05em; margin-top: 1.6em; }
ul.warnings li { color: #8a4b00; }
nav ul { columns: 2; font-size: 0.9em; }
code { font-size: 0.9em; }
"""

#: One-line meaning of each metric (see docs/metrics.md).
METRIC_DESCRIPTIONS: dict[str, str] = {
    "thrust_N": "steady rotor thrust, N",
    "flapping_deg": "flap hinge angle beta0 + beta1c cos psi + beta1s sin psi over the last "
                    "revolution, mean over the blades, deg",
    "inflow_lambda_i": "steady uniform inflow ratio, -",
    "tip_displacement_z_m": "steady vertical displacement at the outermost body centre, m",
    "displacement_rel_error_pct": "distribution error of the steady vertical displacement "
                                  "at the body centres, %",
    "velocity_y_rel_error_pct": "RMS error of the fixed-frame y-velocity of elem3/elem4 over "
                                "the last two revolutions / reference RMS, %",
    "lift_direct_rel_error_pct": "largest relative error of the steady direct lift estimate "
                                 "on an input body, %",
    "lift_reconstructed_rel_error_pct": "distribution error of the steady reconstructed lift, %",
    "lift_band_coverage": "fraction of (blade, reference station) pairs whose steady reference "
                          "lift lies inside the nominal 95 % band; in forward flight of "
                          "(step of the last revolution, blade, station) triples over the "
                          "disk, -",
    "lift_band_sharpness": "mean half-width of the 95 % lift band over the RMS error of the "
                           "reconstruction (about 2 when calibrated; in forward flight over "
                           "the disk), -",
    "lift_band_coverage_mean": "forward flight: lift_band_coverage of the revolution-mean "
                               "lift distribution, -",
    "lift_band_sharpness_mean": "forward flight: lift_band_sharpness of the revolution-mean "
                                "lift distribution, -",
    "coverage": "empirical coverage of the nominal 50/90/95 % bands: lift (steady, per "
                "station; in forward flight over the disk), inputs and hinge angles (every step of the last revolution), -",
    "stage_seconds": "wall time of each stage's last run, s",
    "filter_steps_per_second": "filter steps per wall-clock second, 1/s",
    "filter_realtime_factor": "simulated seconds filtered per wall-clock second, -",
    "nis_mean": "mean normalised innovation squared over the steps (expected: the number of "
                "measured channels), -",
    "nis_fraction_in_95pct_bounds": "fraction of steps whose NIS lies inside the 95 % "
                                    "chi-square bounds (0.95 when consistent), -",
    "n_measurements": "measured channels (all blades), -",
    "steady_input_N": "last-revolution mean of the estimated input, mean over the blades, N",
    "reconstructed_thrust_N": "rotor thrust of the steady reconstructed lift, N",
    "modes_hz": "natural frequency of the first flap, lag, second flap and first torsion "
                "modes at the config's rotor speed (modes.h5), Hz",
    "smoother": "layouts estimated with the RTS smoother (filter.smoother): each metric of "
                "the filtered and of the smoothed estimate (the other rows report the "
                "smoothed one)",
}


def format_value(value: float) -> str:
    """Compact number formatting for the tables."""
    a = abs(value)
    if a != 0.0 and (a < 1e-3 or a >= 1e5):
        return f"{value:.4e}"
    return f"{value:.5g}"


def _metrics_rows(metrics: Mapping[str, Mapping[str, float]]) -> str:
    rows = []
    for key, sub in metrics.items():
        desc = escape(METRIC_DESCRIPTIONS.get(key, ""))
        items = flat_items(sub)
        for i, (name, value) in enumerate(items):
            head = (f'<td rowspan="{len(items)}"><code>{escape(key)}</code><br>'
                    f'<small>{desc}</small></td>') if i == 0 else ""
            rows.append(
                f'<tr data-metric="{escape(key)}" data-key="{escape(name)}">{head}'
                f'<td><code>{escape(name)}</code></td>'
                f'<td class="num">{escape(format_value(value))}</td></tr>'
            )
    return "\n".join(rows)


def _provenance_rows(provenance: Mapping[str, Provenance]) -> str:
    rows = []
    for file_name, p in provenance.items():
        inputs = "<br>".join(f"{escape(role)}: <code>{escape(h[:16])}…</code>"
                             for role, h in sorted(p.input_hashes.items())) or "—"
        extra = escape(json.dumps(p.extra, sort_keys=True))
        rows.append(
            "<tr>"
            f"<td><code>{escape(file_name)}</code></td><td>{escape(p.stage)}</td>"
            f"<td>{escape(p.version)}</td><td class=\"num\">{p.schema_version}</td>"
            f"<td><code title=\"{escape(p.config_hash)}\">{escape(p.config_hash[:16])}…</code></td>"
            f"<td>{inputs}</td><td>{escape(p.created)}</td>"
            f"<td class=\"num\">{escape(format_value(p.wall_seconds))}</td>"
            f"<td><small>{extra}</small></td></tr>"
        )
    return "\n".join(rows)


_PAPER_INTRO = """Reproduction of Cumbo et al., Kalman-based identification of distributed aerodynamic
loads on a rotating blade, Section 5 (Figs. 6-16). Definitions of every metric:
<code>docs/metrics.md</code>; raw values: <a href="metrics.json">metrics.json</a>."""


def _anchor(text: str) -> str:
    return "sec-" + "".join(c if c.isalnum() else "-" for c in text).strip("-").lower()


def _figures_html(figures: Sequence[Sequence[str]]) -> tuple[str, str]:
    """The figures grouped under their section headings, numbered in page order, and a
    table of contents. Each entry is ``(src, caption)`` or ``(src, caption, section)``."""
    blocks: list[str] = []
    toc: list[str] = []
    current = None
    for k, entry in enumerate(figures, start=1):
        src, cap = entry[0], entry[1]
        section = entry[2] if len(entry) > 2 else None
        if section is not None and section != current:
            current = section
            aid = _anchor(section)
            blocks.append(f'<h3 id="{escape(aid)}">{escape(section)}</h3>')
            toc.append(f'<li><a href="#{escape(aid)}">{escape(section)}</a></li>')
        blocks.append(
            f'<figure id="figure-{k}"><a href="{escape(src)}"><img src="{escape(src)}" '
            f'alt="Figure {k}. {escape(cap)}"></a>'
            f"<figcaption><b>Figure {k}.</b> {escape(cap)}</figcaption></figure>"
        )
    nav = f"<nav><ul>{''.join(toc)}</ul></nav>" if toc else ""
    return "\n".join(blocks), nav


def _checks_html(checks: Mapping[str, Mapping[str, object]]) -> str:
    """Per layout: the NIS summary line and the filter's observability warnings."""
    if not checks:
        return ""
    out = ["<h2>Filter checks</h2>",
           "<p>The filter's own consistency (NIS against its chi-square distribution) and "
           "the observability check it ran at the start (the estimate artefact's "
           "<code>extra.warnings</code>).</p>"]
    for lay, c in checks.items():
        out.append(f"<h3>Layout {escape(lay)}</h3>")
        line = c.get("nis_line")
        if line:
            out.append(f"<p>{escape(str(line))}</p>")
        warns = c.get("warnings")
        if warns is None:
            out.append("<p>Observability: not recorded by this estimate.</p>")
        elif not warns:
            out.append("<p>Observability: no warning (the augmented system is observable "
                       "and the unknown inputs identifiable at the initial state).</p>")
        else:
            seq = warns if isinstance(warns, list | tuple) else [warns]
            items = "".join(f"<li>{escape(str(w))}</li>" for w in seq)
            out.append(f'<p>Observability warnings:</p><ul class="warnings">{items}</ul>')
    return "\n".join(out)


def render_index(
    metrics: Mapping[str, Mapping[str, float]],
    figures: Sequence[Sequence[str]],
    config_yaml: str,
    provenance: Mapping[str, Provenance],
    title: str = "rotorid report",
    intro: str | None = None,
    checks: Mapping[str, Mapping[str, object]] | None = None,
) -> str:
    """The HTML text of ``index.html``.

    Parameters
    ----------
    metrics : ``{key: {sub-key: float}}`` (the content of ``metrics.json``).
    figures : ``(relative path, caption[, section])`` per figure, in page order, e.g.
        ``("figures/fig06_x.png", "...", "Model and reference")``; numbered "Figure 1" ...
        in this order, grouped under their section headings.
    config_yaml : the YAML text of the config used.
    provenance : ``{artefact file name: Provenance}``.
    title : page title.
    intro : the paragraph under the title (HTML); default: the paper reproduction's.
    checks : ``{layout: {"nis_line": str, "warnings": list of str or None}}``, optional
        The "Filter checks" section (every value is escaped).
    """
    if intro is None:
        intro = _PAPER_INTRO
    figs, nav = _figures_html(figures)
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{escape(title)}</title>
<style>{_CSS}</style>
</head>
<body>
<h1>{escape(title)}</h1>
<p>{intro}</p>

<h2>Results</h2>
<table id="results">
<thead><tr><th>metric</th><th>key</th><th>value</th></tr></thead>
<tbody>
{_metrics_rows(metrics)}
</tbody>
</table>

{_checks_html(checks or {})}

<h2>Figures</h2>
{nav}
{figs}

<h2>Provenance</h2>
<table id="provenance">
<thead><tr><th>artefact</th><th>stage</th><th>version</th><th>schema</th><th>config SHA-256</th>
<th>input SHA-256</th><th>created</th><th>wall [s]</th><th>extra</th></tr></thead>
<tbody>
{_provenance_rows(provenance)}
</tbody>
</table>

<h2>Config</h2>
<pre id="config">{escape(config_yaml)}</pre>
</body>
</html>
"""
