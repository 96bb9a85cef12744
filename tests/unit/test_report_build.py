"""The report folder: index.html links only existing figures and tabulates every metric;
a failing build leaves the previous report intact."""

from __future__ import annotations

import json
import math
from html.parser import HTMLParser
from pathlib import Path

import pytest
from rich.console import Console

from rotorid.artefacts import ArtefactError
from rotorid.report import build as build_mod
from rotorid.report.build import build_report, metrics_table, omega_from_config
from rotorid.report.figures import ReportStyle
from rotorid.report.metrics import METRIC_KEYS
from tests.unit import report_fixtures as fx

STYLE = ReportStyle(dpi=40, reference_color="black", estimate_color="tab:red",
                    user_model_color="tab:blue")


class _Page(HTMLParser):
    """Collect linked files, results-table rows, provenance rows and the config text."""

    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.rows: dict[tuple[str, str], list[str]] = {}
        self.provenance: list[list[str]] = []
        self.config = ""
        self._table: str | None = None
        self._row: tuple[str, str] | None = None
        self._cells: list[str] | None = None
        self._in_cell = False
        self._in_pre = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag in ("img", "a") and (a.get("src") or a.get("href")):
            self.links.append(a.get("src") or a.get("href"))
        elif tag == "table":
            self._table = a.get("id")
        elif tag == "tr":
            self._cells = []
            self._row = (a["data-metric"], a["data-key"]) if "data-metric" in a else None
        elif tag == "td" and self._cells is not None:
            self._cells.append("")
            self._in_cell = True
        elif tag == "pre" and a.get("id") == "config":
            self._in_pre = True

    def handle_endtag(self, tag):
        if tag == "td":
            self._in_cell = False
        elif tag == "tr" and self._cells:
            if self._table == "results" and self._row:
                self.rows[self._row] = self._cells
            elif self._table == "provenance":
                self.provenance.append(self._cells)
            self._cells = None
        elif tag == "table":
            self._table = None
        elif tag == "pre":
            self._in_pre = False

    def handle_data(self, data):
        if self._in_cell and self._cells:
            self._cells[-1] += data
        if self._in_pre:
            self.config += data


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("rep")
    fx.write_workdir(root / "work")
    out = root / "report"
    res = build_report(root / "work", out, fx.CONFIG_YAML, STYLE)
    return root, out, res


def _parse(index: Path) -> _Page:
    page = _Page()
    page.feed(index.read_text(encoding="utf-8"))
    return page


def test_index_links_existing_figures_and_tabulates_every_metric(report):
    _, out, res = report
    page = _parse(res.index)
    figs = sorted({link for link in page.links if link.endswith(".png")})
    assert len(set(figs)) == 11
    for link in page.links:
        assert not link.startswith(("http:", "https:", "/")), link  # relative only
        assert (out / link).is_file(), link
    names = sorted(Path(f).name[:5] for f in figs)
    assert names == [f"fig{n:02d}" for n in range(6, 17)]
    assert sorted(res.figures) == sorted(out / f for f in figs)
    on_disk = json.loads((out / "metrics.json").read_text())
    assert on_disk == res.metrics
    assert tuple(res.metrics) == METRIC_KEYS
    n = 0
    for key, sub in res.metrics.items():
        for name, value in sub.items():
            cells = page.rows[(key, name)]
            assert float(cells[-1]) == pytest.approx(value, rel=1e-4, abs=1e-12), (key, name)
            n += 1
    assert len(page.rows) == n


def test_index_holds_config_and_provenance_of_every_artefact(report):
    root, _, res = report
    page = _parse(res.index)
    assert page.config == fx.CONFIG_YAML
    files = {row[0]: row for row in page.provenance}
    expected = {p.name for p in (root / "work").glob("*.h5")}
    assert set(files) == expected
    assert files["estimate_table2.h5"][1] == "estimate"
    assert files["lift_table3.h5"][1] == "reconstruct-lift"
    assert "reference:" in files["estimate_table2.h5"][5]


def test_pngs_are_real_images_at_the_requested_dpi(report):
    from PIL import Image

    _, _, res = report
    for p in res.figures:
        with Image.open(p) as im:
            assert im.format == "PNG"
            assert im.info["dpi"][0] == pytest.approx(STYLE.dpi, abs=0.5)


def test_failed_build_leaves_the_previous_report_intact(report, monkeypatch):
    root, out, res = report
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def broken(*args, **kwargs):
        raise RuntimeError("figure failed")

    monkeypatch.setattr(build_mod, "FIGURES", (build_mod.FIGURES[0], broken))
    with pytest.raises(RuntimeError, match="figure failed"):
        build_report(root / "work", out, "changed: yes\n" + fx.CONFIG_YAML, STYLE)
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in root.iterdir()) == ["report", "work"]


def test_missing_artefact_leaves_the_previous_report_intact(tmp_path):
    fx.write_workdir(tmp_path / "work")
    out = tmp_path / "report"
    build_report(tmp_path / "work", out, fx.CONFIG_YAML, STYLE)
    (out / "stale.txt").write_text("from an older build")
    index = (out / "index.html").read_bytes()
    (tmp_path / "work" / "lift_table2.h5").unlink()
    with pytest.raises(ArtefactError, match="lift_table2"):
        build_report(tmp_path / "work", out, fx.CONFIG_YAML, STYLE)
    assert (out / "index.html").read_bytes() == index
    assert (out / "stale.txt").exists()
    # A successful rebuild replaces the whole folder (nothing stale survives).
    build_report(tmp_path / "work", out, fx.CONFIG_YAML, STYLE, layouts=["table3"])
    assert not (out / "stale.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report", "work"]


def test_single_layout_falls_back_and_says_so(tmp_path):
    fx.write_workdir(tmp_path / "work", layouts=("only",))
    res = build_report(tmp_path / "work", tmp_path / "report", fx.CONFIG_YAML, STYLE)
    assert len(res.figures) == 11 and all(p.is_file() for p in res.figures)
    assert set(res.metrics["lift_band_coverage"]) == {"only"}


def _inputs_with(*layouts):
    class _Inputs:
        estimates = dict.fromkeys(layouts)

    _Inputs.layouts = tuple(layouts)
    return _Inputs


def test_fallback_layouts_differ_and_the_title_says_so():
    from rotorid.report.figures import first_layout, second_layout

    both = _inputs_with("table2", "table3")
    assert first_layout(both) == ("table2", "") and second_layout(both) == ("table3", "")
    other = _inputs_with("other", "table2")
    assert first_layout(other) == ("table2", "")
    assert second_layout(other) == ("other", " (table3 absent: layout other)")
    t3 = _inputs_with("table3", "zeta")
    assert first_layout(t3) == ("zeta", " (table2 absent: layout zeta)")
    assert second_layout(t3) == ("table3", "")
    one = _inputs_with("only")
    assert first_layout(one) == ("only", " (table2 absent: layout only)")
    assert second_layout(one) == ("only", " (table3 absent: layout only)")


def test_metrics_table_has_a_row_per_value(report):
    _, _, res = report
    table = metrics_table(res.metrics)
    assert table.row_count == sum(len(s) for s in res.metrics.values())
    console = Console(record=True, width=200)
    console.print(table)
    text = console.export_text()
    for key in METRIC_KEYS:
        assert key in text


def test_omega_from_config():
    assert omega_from_config(fx.CONFIG_YAML) == pytest.approx(2 * math.pi, rel=1e-15)
    with pytest.raises(ValueError, match="rotor_speed_rpm"):
        omega_from_config("report: {}\n")
