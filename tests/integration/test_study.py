"""``rotorid study`` end to end on a tiny case: serial, on a real Dask LocalCluster, rerun.

The tiny case is the smoke config cut to 0.2 s at dt = 2 ms with a 3-node reference
(about 2 s per variant once the kernels are loaded), layout table2 only.
"""

from __future__ import annotations

import csv
import json
import math

import h5py
from typer.testing import CliRunner

from rotorid import artefacts
from rotorid.cli import app
from rotorid.report.metrics import flat_items
from rotorid.stages.study import SCHEMA_VERSION
from rotorid.study import load_study, run_study
from rotorid.study.engine import variant_dir
from tests.integration.study_helpers import assert_same_results, tiny_study

runner = CliRunner()

def test_serial_study_writes_table_h5_and_figures(study_serial):
    study, out = study_serial
    with (out / "study.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["noise.seed"] for r in rows] == ["1", "2"]
    assert all(r["status"] == "ok" for r in rows)
    # compile once: a process's later variants compile nothing (the first one may, when an
    # edited kernel left numba's on-disk cache stale)
    assert rows[1]["numba_compilations"] == "0"
    rec = [json.loads((out / r["workdir"] / "variant.json").read_text()) for r in rows]
    for row, r in zip(rows, rec, strict=True):
        # every metric of the variant's metrics.json is a column, exactly
        metrics = json.loads((out / row["workdir"] / "report" / "metrics.json").read_text())
        assert metrics == r["metrics"]
        for m, group in metrics.items():
            for k, val in flat_items(group):  # nested keys as outer.inner
                assert float(row[f"{m}/{k}"]) == val
        assert not (out / row["workdir"] / "report" / "figures").exists()  # variants: none
    # the two seeds give two noise realisations: different estimates, same reference
    m0, m1 = rec[0]["metrics"], rec[1]["metrics"]
    assert m0["thrust_N"] == m1["thrust_N"]
    assert m0["lift_direct_rel_error_pct"] != m1["lift_direct_rel_error_pct"]
    d = artefacts.read_datasets(out / "study.h5", "study", SCHEMA_VERSION)
    assert list(d["varied/noise.seed"]) == [1.0, 2.0]
    lift = d["metrics/lift_reconstructed_rel_error_pct/table2"]
    assert list(lift) == [r["metrics"]["lift_reconstructed_rel_error_pct"]["table2"] for r in rec]
    with h5py.File(out / "study.h5") as fh:
        assert fh["varied/noise.seed"].attrs["units"] == "1"
        assert fh["metrics/lift_reconstructed_rel_error_pct/table2"].attrs["units"] == "percent"
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figs == ["layouts_ranked.png", "metric_vs_noise.seed.png"]


def test_rerun_skips_finished_variants_and_an_added_variant_runs_alone(study_serial, tmp_path):
    study, out = study_serial
    before = {p: p.stat().st_mtime_ns for p in (out / "variants").glob("*/reference.h5")}
    rep, _ = run_study(load_study(study), out, workers=0)
    assert (rep.ran, rep.skipped) == (0, 2)
    grown = tiny_study(study.parent, {"noise.seed": [1, 2, 3]}, name="grown.yaml")
    rep, _ = run_study(load_study(grown), out, workers=0)
    assert (rep.ran, rep.skipped) == (1, 2)
    for p, t in before.items():
        assert p.stat().st_mtime_ns == t  # the finished variants were not touched
    assert [r["values"]["noise.seed"] for r in rep.records] == [1, 2, 3]


def test_failed_variant_is_recorded_and_the_study_goes_on(tmp_path):
    # BDF2 validates as a config but the estimate stage refuses it: a runtime failure
    study = tiny_study(tmp_path, {"user_model.bdf_order": [1, 2]})
    out = tmp_path / "out"
    res = runner.invoke(app, ["study", "--study", str(study), "--workdir", str(out),
                              "--workers", "0", "--quiet"])
    assert res.exit_code == 1, res.output
    with (out / "study.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["status"] for r in rows] == ["ok", "failed"]
    assert "ConfigError" in rows[1]["error"] and "bdf_order" in rows[1]["error"]
    assert rows[1]["lift_reconstructed_rel_error_pct/table2"] == ""
    d = artefacts.read_datasets(out / "study.h5", "study", SCHEMA_VERSION)
    v = d["metrics/lift_reconstructed_rel_error_pct/table2"]
    assert math.isfinite(v[0]) and math.isnan(v[1])
    assert (out / rows[1]["workdir"] / "error.txt").is_file()


def test_local_cluster_equals_serial_bit_for_bit(study_serial, tmp_path):
    study, out = study_serial
    rep, _ = run_study(load_study(study), tmp_path / "dask", workers=2)
    assert rep.engine == "local:2" and rep.ran == 2
    workers = {r["worker"] for r in rep.records}
    assert all(r["numba_compilations"] == 0 for r in rep.records)
    assert len(workers) >= 1
    assert_same_results(out, tmp_path / "dask", 2)


def test_variants_with_the_same_reference_share_one_simulation(tmp_path):
    # the filter's tuning is not read by the reference: both variants have one reference
    study = tiny_study(tmp_path, {"filter.q_input": [1.0, 4.0]})
    rep, _ = run_study(load_study(study), tmp_path / "out", workers=0)
    assert [r["status"] for r in rep.records] == ["ok", "ok"]
    assert all(r["reference_shared"] for r in rep.records)
    shared = list((tmp_path / "out" / "references").glob("*/reference.h5"))
    assert len(shared) == 1
    variants = load_study(study).variants
    inodes = {(variant_dir(tmp_path / "out", v) / "reference.h5").stat().st_ino
              for v in variants}
    assert inodes == {shared[0].stat().st_ino}  # linked, not simulated again
    # the same results as a variant that simulates its own reference
    alone = tmp_path / "alone"
    from rotorid import api

    api.run(variants[1].config, alone, layouts=["table2"], quiet=True)
    own = json.loads((alone / "report" / "metrics.json").read_text())
    got = rep.records[1]["metrics"]
    for key in ("thrust_N", "lift_reconstructed_rel_error_pct", "lift_direct_rel_error_pct"):
        assert got[key] == own[key], key
