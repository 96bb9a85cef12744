"""The whole pipeline on the smoke config, end to end through the CLI.

One module-scoped run of ``rotorid run`` on ``configs/smoke.yaml`` serves every test here:
metrics, report, caching behaviour, clear errors on bad artefacts, and the consistency of
the lift reconstruction with the reference's aerodynamics.
"""

from __future__ import annotations

import json
import re
import shutil
from html.parser import HTMLParser
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from rotorid.cli import app
from rotorid.config import load_problem, read_yaml
from rotorid.lift import last_revolution_mean, reconstruct_lift
from rotorid.reference.sensors import body_centre_span, interpolate_along_span
from rotorid.report.metrics import METRIC_KEYS, flat_items
from tests.conftest import ROOT

runner = CliRunner()
SMOKE = ROOT / "configs" / "smoke.yaml"


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    wd = tmp_path_factory.mktemp("smoke")
    res = runner.invoke(app, ["run", "--config", str(SMOKE), "--workdir", str(wd), "--quiet"])
    assert res.exit_code == 0, res.output
    return wd


def _run(*args: str):
    return runner.invoke(app, list(args))


def test_every_metric_present_and_finite(workdir):
    metrics = json.loads((workdir / "report" / "metrics.json").read_text())
    # `rotorid run` makes modes.h5, so the report adds the modal frequencies (issue 17)
    assert tuple(metrics) == (*METRIC_KEYS, "modes_hz")
    assert set(metrics["modes_hz"]) == {"reference", "user_model"}
    assert {"flap1", "lag1", "flap2", "torsion1"} <= set(metrics["modes_hz"]["reference"])
    modes_hz = metrics.pop("modes_hz")
    assert all(np.isfinite(v) for sub in modes_hz.values() for v in sub.values())
    layouts = {"table2", "table3"}
    assert set(metrics["velocity_y_rel_error_pct"]) == layouts
    assert {f"estimate_{lay}" for lay in layouts} <= set(metrics["tip_displacement_z_m"])
    assert metrics["smoother"] == {}  # no layout smoothed
    for key, group in metrics.items():
        assert group or key == "smoother", key
        for name, value in flat_items(group):
            assert np.isfinite(value), f"{key}.{name}"


def test_simulate_prints_the_flight_summary_of_the_report(workdir):
    """`rotorid simulate --json` (cached here) gives the report's thrust and flapping."""
    res = _run("simulate", "--config", str(SMOKE), "--workdir", str(workdir), "--quiet",
               "--json")
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    metrics = json.loads((workdir / "report" / "metrics.json").read_text())
    for model in ("reference", "user_model"):
        assert summary["thrust_N"][model] == pytest.approx(metrics["thrust_N"][model],
                                                           rel=1e-12)
        assert summary["flapping_deg"][model] == pytest.approx(
            metrics["flapping_deg"][model], rel=1e-12, abs=1e-12)
    assert summary["controls_deg"]["reference"]["theta1s"] == 0.0  # hover: no cyclic


class _Refs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        for k, v in attrs:
            if k in ("src", "href") and v and not v.startswith("#"):
                self.refs.append(v)

    def handle_data(self, data):
        self.text.append(data)


def test_index_html_references_existing_figures_and_every_metric(workdir):
    rep = workdir / "report"
    parser = _Refs()
    parser.feed((rep / "index.html").read_text())
    figs = [r for r in parser.refs if r.endswith(".png")]
    # Figs. 6-10, ten per layout (docs/metrics.md), the rotor thrust and inflow
    # and the fan diagram and mode shapes (modes.h5, issue 17)
    assert len(set(figs)) == 5 + 2 * 10 + 1 + 2  # each figure is linked and shown
    for r in parser.refs:
        assert (rep / r).exists(), r
    text = " ".join(parser.text)
    metrics = json.loads((rep / "metrics.json").read_text())
    for key, group in metrics.items():
        assert key in text or not group  # a group without values has no row
        for name in group:
            assert name in text, f"{key}.{name}"
    for n in range(6, 17):
        assert any(re.search(rf"fig{n:02d}_", f) for f in figs), n


def test_seed_qualitative_findings_hold_on_smoke(workdir):
    """The seed's findings (Figs. 9-10, 12-13, 14-16), on the short smoke run with the seed's
    plain BDF1: the estimate beats the open-loop user model on displacement; table 3 fixes
    the in-plane velocity and reconstructs the lift better than table 2; the reconstructed
    lift beats the direct input estimates."""
    m = json.loads((workdir / "report" / "metrics.json").read_text())
    disp = m["displacement_rel_error_pct"]
    assert disp["estimate_table2"] < disp["user_model_aero"]
    assert disp["estimate_table3"] < disp["user_model_aero"]
    vy = m["velocity_y_rel_error_pct"]
    assert vy["table3"] < vy["table2"]
    rec = m["lift_reconstructed_rel_error_pct"]
    assert rec["table3"] < rec["table2"]
    for lay in ("table2", "table3"):
        assert rec[lay] < m["lift_direct_rel_error_pct"][lay]


def test_reconstructed_thrust_follows_the_aero_ramp(workdir):
    """Issue 18: the reconstruction applies the config's C1 aero ramp, so its thrust starts
    from 0 N as the reference's does and follows it through the ramp (smoke: within
    2 % of the steady thrust at every step; measured 1.65 % worst, table2)."""
    with h5py.File(workdir / "reference.h5") as g:
        t_ref = g["aero/thrust"][()]
    steady = float(t_ref[-1])
    for lay in ("table2", "table3"):
        with h5py.File(workdir / f"lift_{lay}.h5") as g:
            thrust = g["thrust"][()]
            assert json.loads(g.attrs["extra"])["aero_ramp"] == 1.0
        assert thrust[0] == 0.0 and t_ref[0] == 0.0
        assert np.max(np.abs(thrust - t_ref)) < 0.02 * steady, lay


def test_exact_reference_kinematics_give_reference_lift(workdir):
    """Issue 7 consistency: the reference's own body-centre velocities fed to the
    reconstruction reproduce the reference's steady lift distribution within 0.5 %."""
    pb = load_problem(SMOKE)
    with h5py.File(workdir / "reference.h5") as g:
        t = g["time"][()]
        v_nodes = g["aero/nodes/velocity_rotating"][()]
        span = g["aero/nodes/span"][()]
        ref = g["aero/steady/lift"][()]
        r_ref = g["aero/stations/radius"][()]
    s_b = body_centre_span(pb.user_model.bodies_per_blade, pb.rotor.blade.length)
    v_b = interpolate_along_span(v_nodes, span, s_b)
    last = slice(-int(round(2 * np.pi / pb.rotor.omega / pb.simulation.dt)) - 1, None)
    rec = reconstruct_lift(pb.rotor, pb.aero, pb.rotor.root_radius + s_b, v_b[last])
    steady = last_revolution_mean(t[last], rec.lift, pb.rotor.omega)
    for b in range(pb.rotor.n_blades):
        at_ref = np.interp(r_ref, rec.r, steady[b])
        err = np.max(np.abs(at_ref - ref[b])) / np.max(np.abs(ref[b]))
        assert err < 5e-3, err


def test_rerun_is_up_to_date_and_report_section_does_not_rerun_solvers(workdir, tmp_path):
    res = _run("run", "--config", str(SMOKE), "--workdir", str(workdir))
    assert res.exit_code == 0, res.output
    # 2 simulations + 2 x (estimate, lift) + modes
    assert res.output.count("up to date") == 7
    data = read_yaml(SMOKE)
    data["report"]["dpi"] = 60
    cfg = tmp_path / "smoke.yaml"
    cfg.write_text(yaml.safe_dump(data))
    res = _run("run", "--config", str(cfg), "--workdir", str(workdir))
    assert res.exit_code == 0, res.output
    assert res.output.count("up to date") == 7


def test_changed_section_reruns_only_its_readers(workdir, tmp_path):
    wd = tmp_path / "wd"
    shutil.copytree(workdir, wd)
    data = read_yaml(SMOKE)
    data["lift"]["n_stations"] = 20  # read by reconstruct-lift only
    cfg = tmp_path / "smoke.yaml"
    cfg.write_text(yaml.safe_dump(data))
    before = (wd / "estimate_table2.h5").read_bytes()
    res = _run("reconstruct-lift", "--layout", "table2", "--config", str(cfg), "--workdir", str(wd))
    assert res.exit_code == 0, res.output
    assert "wrote" in res.output
    res = _run("estimate", "--layout", "table2", "--config", str(cfg), "--workdir", str(wd))
    assert "up to date" in res.output
    assert (wd / "estimate_table2.h5").read_bytes() == before
    with h5py.File(wd / "lift_table2.h5") as fh:
        assert fh["stations/radius"].shape == (20,)


def test_smooth_estimate_feeds_lift_and_report(workdir, tmp_path):
    """``estimate --smooth``: the smoothed group beside an unchanged filtered estimate, the
    lift from the smoothed one with the filtered one's lift kept, the report comparing."""
    wd = tmp_path / "wd"
    shutil.copytree(workdir, wd)
    with h5py.File(wd / "lift_table3.h5") as fh:
        lift_filtered = fh["lift"][()]
    with h5py.File(wd / "estimate_table3.h5") as fh:
        p_filtered = fh["p"][()]
    res = _run("estimate", "--smooth", "--layout", "table3", "--config", str(SMOKE),
               "--workdir", str(wd), "--quiet")
    assert res.exit_code == 0, res.output
    with h5py.File(wd / "estimate_table3.h5") as fh:
        np.testing.assert_array_equal(fh["p"][()], p_filtered)  # the filter is untouched
        p_s, p_std = fh["smoothed/p"][()], fh["smoothed/p_std"][()]
        assert p_s.shape == p_filtered.shape == p_std.shape
        assert not np.allclose(p_s, p_filtered)
        assert fh["smoothed/bodies/velocity_cov_rotating"].shape == \
            fh["bodies/velocity_cov_rotating"].shape
    for stage in ("reconstruct-lift", "report"):
        args = [stage, "--config", str(SMOKE), "--workdir", str(wd), "--quiet"]
        res = _run(*args, *(["--layout", "table3"] if stage != "report" else []))
        assert res.exit_code == 0, res.output
    with h5py.File(wd / "lift_table3.h5") as fh:
        np.testing.assert_array_equal(fh["filtered/lift"][()], lift_filtered)
        assert "smoothed" in fh["lift"].attrs["comment"]
    metrics = json.loads((wd / "report" / "metrics.json").read_text())
    sm = metrics["smoother"]
    assert set(sm) == {f"{k}.table3.{w}" for k in (
        "displacement_rel_error_pct", "velocity_y_rel_error_pct", "lift_direct_rel_error_pct",
        "lift_reconstructed_rel_error_pct", "lift_band_coverage") for w in ("filtered",
                                                                            "smoothed")}
    assert metrics["velocity_y_rel_error_pct"]["table3"] == sm[
        "velocity_y_rel_error_pct.table3.smoothed"]


def test_force_reruns(workdir, tmp_path):
    wd = tmp_path / "wd"
    shutil.copytree(workdir, wd)
    res = _run("reconstruct-lift", "--layout", "table3", "--config", str(SMOKE), "--workdir",
               str(wd), "--force")
    assert res.exit_code == 0
    assert "wrote" in res.output


def test_failing_stage_leaves_previous_artefact_byte_identical(workdir, tmp_path, monkeypatch):
    wd = tmp_path / "wd"
    shutil.copytree(workdir, wd)
    before = (wd / "lift_table2.h5").read_bytes()
    calls = {"n": 0}

    import rotorid.stages.lift as lift_stage

    real = lift_stage.reconstruct_with_band

    def halfway(*args, **kwargs):
        progress = kwargs.get("progress")

        def failing(k):
            calls["n"] += 1
            if calls["n"] == 2:  # after the first chunk of steps: halfway through
                raise KeyboardInterrupt
            if progress is not None:
                progress(k)

        return real(*args, **{**kwargs, "progress": failing})

    monkeypatch.setattr(lift_stage, "reconstruct_with_band", halfway)
    res = _run("reconstruct-lift", "--layout", "table2", "--config", str(SMOKE), "--workdir",
               str(wd), "--force")
    assert res.exit_code == 130
    assert calls["n"] == 2
    assert (wd / "lift_table2.h5").read_bytes() == before
    assert not list(wd.glob(".*tmp*"))


def test_truncated_input_gives_one_clear_line(workdir, tmp_path):
    wd = tmp_path / "wd"
    wd.mkdir()
    src = (workdir / "reference.h5").read_bytes()
    (wd / "reference.h5").write_bytes(src[: len(src) // 4])
    res = _run("estimate", "--layout", "table2", "--config", str(SMOKE), "--workdir", str(wd))
    assert res.exit_code == 1
    assert "reference.h5" in res.output
    assert "rotorid simulate-reference" in res.output
    assert "Traceback" not in res.output
    assert not (wd / "estimate_table2.h5").exists()


def test_missing_input_names_producer(tmp_path):
    res = _run("reconstruct-lift", "--layout", "table3", "--config", str(SMOKE), "--workdir",
               str(tmp_path))
    assert res.exit_code == 1
    assert "estimate_table3.h5" in res.output
    assert "rotorid estimate --layout table3" in res.output


def test_unknown_layout_exits_2(workdir):
    res = _run("estimate", "--layout", "table9", "--config", str(SMOKE), "--workdir", str(workdir))
    assert res.exit_code == 2
    assert "table9" in res.output
    assert "table2" in res.output


def test_invalid_config_on_a_stage_writes_nothing(tmp_path, paper_dict, write_config):
    paper_dict["blade"]["EA"] = -5.0
    cfg = write_config(paper_dict)
    wd = tmp_path / "never"
    res = _run("simulate-user-model", "--config", str(cfg), "--workdir", str(wd))
    assert res.exit_code == 2
    assert "blade.EA" in res.output
    assert not wd.exists()


def test_four_blades_run_every_stage(tmp_path):
    """Issue 3: a 4-blade rotor must work, through every stage (a very short run)."""
    data = read_yaml(SMOKE)
    data["rotor"]["n_blades"] = 4
    data["simulation"].update({"duration": 0.3, "gravity_ramp": 0.1, "aero_ramp": 0.1})
    cfg = tmp_path / "four.yaml"
    cfg.write_text(yaml.safe_dump(data))
    wd = tmp_path / "wd"
    res = _run("run", "--config", str(cfg), "--workdir", str(wd), "--quiet")
    assert res.exit_code == 0, res.output
    with h5py.File(wd / "estimate_table3.h5") as fh:
        assert fh["p"].shape[1] == 4
        assert np.all(np.isfinite(fh["p"][()]))
    with h5py.File(wd / "user_model.h5") as fh:
        z = fh["aero/bodies/position_fixed"][-1, :, -1, :]
    # four blades at 90 degrees: the tips are a quarter turn apart
    ang = np.arctan2(z[:, 1], z[:, 0])
    np.testing.assert_allclose(np.diff(np.unwrap(ang)), np.pi / 2, atol=2e-2)


def test_bdf2_estimate_is_refused_clearly(tmp_path, workdir):
    data = read_yaml(SMOKE)
    data["user_model"]["bdf_order"] = 2
    cfg = tmp_path / "bdf2.yaml"
    cfg.write_text(yaml.safe_dump(data))
    wd = tmp_path / "wd"
    shutil.copytree(workdir, wd)
    res = _run("estimate", "--layout", "table2", "--config", str(cfg), "--workdir", str(wd))
    assert res.exit_code == 2
    assert "user_model.bdf_order" in res.output


def test_own_measurements_csv_round_trip_equals_reference_estimate(workdir, tmp_path):
    """`rotorid measurements export` then `rotorid estimate --measurements`: the same
    estimate as from reference.h5 (the CSV holds the channels exactly), with no reference
    in the work directory; `reconstruct-lift` then runs on it."""
    csv_path = tmp_path / "rig.csv"
    res = _run("measurements", "export", str(csv_path), "--config", str(SMOKE), "--workdir",
               str(workdir), "--layout", "table3")
    assert res.exit_code == 0, res.output
    wd = tmp_path / "own"
    res = _run("estimate", "--layout", "table3", "--config", str(SMOKE), "--workdir", str(wd),
               "--measurements", str(csv_path), "--quiet")
    assert res.exit_code == 0, res.output
    assert not (wd / "reference.h5").exists()
    with h5py.File(wd / "estimate_table3.h5") as a, h5py.File(workdir / "estimate_table3.h5") as b:
        np.testing.assert_array_equal(a["x"][()], b["x"][()])
        np.testing.assert_array_equal(a["p"][()], b["p"][()])
        assert json.loads(a.attrs["extra"])["measurements_source"] == csv_path.name  # no abs path
    res = _run("reconstruct-lift", "--layout", "table3", "--config", str(SMOKE), "--workdir",
               str(wd), "--quiet")
    assert res.exit_code == 0, res.output
    # the report of a measurement run: no reference, the estimate's own figures and metrics
    res = _run("report", "--config", str(SMOKE), "--workdir", str(wd), "--quiet")
    assert res.exit_code == 0, res.output
    metrics = json.loads((wd / "report" / "metrics.json").read_text())
    assert set(metrics) == {"nis_mean", "nis_fraction_in_95pct_bounds", "n_measurements",
                            "filter_realtime_factor", "steady_input_N", "reconstructed_thrust_N"}
    assert set(metrics["steady_input_N"]) == {"table3/elem3", "table3/elem4"}
    ref = json.loads((workdir / "report" / "metrics.json").read_text())
    with h5py.File(workdir / "estimate_table3.h5") as fh:
        nis_ref = json.loads(fh.attrs["extra"])["nis_mean"]
    assert metrics["nis_mean"]["table3"] == pytest.approx(nis_ref, rel=1e-12)
    # the reconstructed thrust is the reference's within the reconstruction error
    assert metrics["reconstructed_thrust_N"]["table3"] == pytest.approx(
        ref["thrust_N"]["reference"], rel=0.02)
    parser = _Refs()
    parser.feed((wd / "report" / "index.html").read_text())
    images = {r for r in parser.refs if r.endswith(".png")}
    # layout drawing, sensors, inputs, lift, lift at three stations, thrust and inflow,
    # hinge angles, NIS, innovations
    assert len(images) == 9
    for src in images:
        assert (wd / "report" / src).is_file()
    # an unchanged CSV is up to date; an edited one reruns the filter
    res = _run("estimate", "--layout", "table3", "--config", str(SMOKE), "--workdir", str(wd),
               "--measurements", str(csv_path))
    assert "up to date" in res.output
    lines = csv_path.read_text().splitlines()
    cells = lines[10].split(",")
    cells[1] = ""  # a dropped sample
    lines[10] = ",".join(cells)
    csv_path.write_text("\n".join(lines) + "\n")
    res = _run("estimate", "--layout", "table3", "--config", str(SMOKE), "--workdir", str(wd),
               "--measurements", str(csv_path))
    assert res.exit_code == 0 and "wrote" in res.output, res.output


def test_report_without_reference_of_a_reference_run_names_the_file(workdir, tmp_path):
    """Estimates made from reference.h5 still need it: a missing reference is an error
    naming the file and its producer, not a measurement report."""
    wd = tmp_path / "wd"
    shutil.copytree(workdir, wd)
    (wd / "reference.h5").unlink()
    res = _run("report", "--config", str(SMOKE), "--workdir", str(wd))
    assert res.exit_code == 1, res.output
    assert "reference.h5" in res.output and "rotorid simulate-reference" in res.output


def test_bad_measurements_csv_exits_2_and_writes_nothing(tmp_path):
    csv_path = tmp_path / "rig.csv"
    csv_path.write_text("time,blade0/elem3/position/z/fixed\n0,0\n0.001,0,7\n0.002,0\n")
    wd = tmp_path / "never"
    res = _run("estimate", "--layout", "table2", "--config", str(SMOKE), "--workdir", str(wd),
               "--measurements", str(csv_path))
    assert res.exit_code == 2, res.output
    assert "invalid measurements" in res.output
    assert "stray comma" in res.output  # line 3 has a cell more than the header
    assert "Traceback" not in res.output
    assert not wd.exists() or not any(wd.iterdir())
    csv_path.write_text("time,blade0/elem3/position/z/fixed\n0,0\n0.001,0\n0.002,0\n")
    res = _run("estimate", "--layout", "table2", "--config", str(SMOKE), "--workdir", str(wd),
               "--measurements", str(csv_path))
    assert res.exit_code == 2 and "blade1" in res.output, res.output  # no channel of blade 1
    assert not wd.exists() or not any(wd.iterdir())


def test_a_record_on_its_own_time_base_with_azimuth_equals_the_reference_estimate(
        workdir, tmp_path):
    """The exported channels re-timed (start at t = 100 s) with an `azimuth` column (the
    reference's hub, re-phased by whole turns), as HDF5 and as CSV with a `std` row equal
    to the config's noise: the estimate is the one from reference.h5, and the artefact
    records the sample times, the azimuth source and the noise per channel used."""
    from rotorid.measurements import read_record, write_measurement_h5

    pb = load_problem(SMOKE)
    exported = tmp_path / "rig.h5"
    res = _run("measurements", "export", str(exported), "--config", str(SMOKE), "--workdir",
               str(workdir), "--layout", "table3")
    assert res.exit_code == 0, res.output
    names = [s.channel_name(b) for b in range(pb.rotor.n_blades)
             for s in pb.layout("table3").sensors]
    rec = read_record(exported, names)  # the export round trip is exact
    with h5py.File(workdir / "reference.h5") as f:
        np.testing.assert_array_equal(rec.values, f["sensors/measured"][()][
            :, [list(f["sensors/names"].asstr()[()]).index(n) for n in names]])
    t = pb.simulation.time + 100.0
    azimuth = np.mod(pb.rotor.omega * pb.simulation.time + 4 * np.pi, 2 * np.pi)
    rig = tmp_path / "retimed.h5"
    write_measurement_h5(rig, t, names, rec.values, hub={"azimuth": azimuth})
    std = [pb.noise.std(n.split("/")[2]) for n in names]
    csv_rig = tmp_path / "retimed.csv"
    lines = ["time,azimuth," + ",".join(names), "std,," + ",".join(repr(v) for v in std)]
    lines += [",".join(repr(float(v)) for v in (t[k], azimuth[k], *rec.values[k]))
              for k in range(t.size)]
    csv_rig.write_text("\n".join(lines) + "\n")
    with h5py.File(workdir / "estimate_table3.h5") as b:
        p_ref, x_ref = b["p"][()], b["x"][()]
    for i, path in enumerate((rig, csv_rig)):
        wd = tmp_path / f"own{i}"
        res = _run("estimate", "--layout", "table3", "--config", str(SMOKE), "--workdir",
                   str(wd), "--measurements", str(path), "--quiet")
        assert res.exit_code == 0, res.output
        with h5py.File(wd / "estimate_table3.h5") as a:
            np.testing.assert_allclose(a["p"][()], p_ref, rtol=0,
                                       atol=1e-6 * np.abs(p_ref).max())
            np.testing.assert_allclose(a["x"][()], x_ref, rtol=0, atol=1e-9)
            np.testing.assert_array_equal(a["time"][()], t)
            np.testing.assert_allclose(a["hub/azimuth"][()],
                                       pb.rotor.omega * pb.simulation.time, atol=1e-9)
            np.testing.assert_allclose(a["channels/noise_std"][()], std, rtol=1e-12)
            extra = json.loads(a.attrs["extra"])
            assert extra["azimuth_source"] == "azimuth" and extra["time_base"] == "record"
            assert extra["t_start"] == 100.0 and extra["n_samples"] == t.size
            assert extra["record_format"] == ("hdf5" if i == 0 else "csv")
            assert extra["noise_std_from_record"] == ([] if i == 0 else names)
    # the measured-only report works on it
    res = _run("reconstruct-lift", "--layout", "table3", "--config", str(SMOKE), "--workdir",
               str(tmp_path / "own0"), "--quiet")
    assert res.exit_code == 0, res.output
    res = _run("report", "--config", str(SMOKE), "--workdir", str(tmp_path / "own0"),
               "--quiet")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "own0" / "report" / "index.html").is_file()


def test_report_never_grades_own_measurements_against_the_reference(workdir, tmp_path):
    """An estimate from a CSV next to reference-based ones: the report refuses to mix them
    (it would score unrelated data against the synthetic truth)."""
    wd = tmp_path / "wd"
    shutil.copytree(workdir, wd)
    csv_path = tmp_path / "rig.csv"
    assert _run("measurements", "export", str(csv_path), "--config", str(SMOKE), "--workdir",
                str(wd)).exit_code == 0
    res = _run("estimate", "--layout", "table3", "--config", str(SMOKE), "--workdir", str(wd),
               "--measurements", str(csv_path), "--quiet")
    assert res.exit_code == 0, res.output
    res = _run("report", "--config", str(SMOKE), "--workdir", str(wd))
    assert res.exit_code == 1, res.output
    assert "estimate_table3.h5" in res.output and "cannot grade" in res.output


def test_a_gauge_empty_on_one_blade_is_warned_and_left_out(workdir, tmp_path):
    """A record whose blade-1 elem4 velocity column is empty from start to end (a failed
    gauge): the estimate runs, the warning names the channel, and the artefact lists it
    as absent with blade 0's channel still used."""
    csv_path = tmp_path / "rig.csv"
    assert _run("measurements", "export", str(csv_path), "--config", str(SMOKE), "--workdir",
                str(workdir), "--layout", "table2").exit_code == 0
    lines = csv_path.read_text().splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("time,"))
    dead = "blade1/elem4/velocity/z/fixed"
    j = lines[head].split(",").index(dead)
    for i in range(head + 1, len(lines)):
        cells = lines[i].split(",")
        cells[j] = ""
        lines[i] = ",".join(cells)
    csv_path.write_text("\n".join(lines) + "\n")
    wd = tmp_path / "own"
    res = _run("estimate", "--layout", "table2", "--config", str(SMOKE), "--workdir", str(wd),
               "--measurements", str(csv_path))
    assert res.exit_code == 0, res.output
    assert "empty from start to end" in res.output and dead in res.output
    with h5py.File(wd / "estimate_table2.h5") as f:
        extra = json.loads(f.attrs["extra"])
        names = list(f["channels/names"].asstr()[()])
        present = f["channels/present"][()]
        innov = f["innovations"][()]
    assert extra["absent_channels"] == [dead] and extra["n_measurements"] == 7
    assert present[names.index(dead)] == 0 and present[names.index("blade0/elem4/velocity/z/fixed")]
    assert np.isnan(innov[:, names.index(dead)]).all()


def test_bad_hdf5_record_exits_2_names_every_problem_and_writes_nothing(tmp_path):
    rig = tmp_path / "rig.h5"
    with h5py.File(rig, "w") as f:
        f["time"] = np.array([0.0, 0.001, 0.001, 0.003])  # a repeated time
        f["channels"] = np.zeros((4, 1))
        f["channel_names"] = np.array(["blade0/elem3/position/z/fixed"],
                                      dtype=h5py.string_dtype())
        f["azimuth"] = np.array([0.0, np.nan, 0.01, 0.02])  # a gap in a hub signal
    wd = tmp_path / "never"
    res = _run("estimate", "--layout", "table2", "--config", str(SMOKE), "--workdir", str(wd),
               "--measurements", str(rig))
    assert res.exit_code == 2, res.output
    assert "increase strictly" in res.output and "must be complete" in res.output
    assert "Traceback" not in res.output
    assert not wd.exists() or not any(wd.iterdir())


def test_wrong_stiffness_widens_the_band_of_what_it_spoils(workdir, tmp_path):
    """A user model whose blade is 20 % too stiff (EI x 1.2), on the same measurements
    (`--measurements`, as from a rig): the direct input estimates, which absorb the
    stiffness error, are further off and their band widens with them (it still holds the
    reference body lift); the reconstructed lift, which rests on the rotation-dominated
    velocities, stays as accurate and its band stays as it is (issue 15)."""
    csv_path = tmp_path / "rig.csv"
    res = _run("measurements", "export", str(csv_path), "--config", str(SMOKE), "--workdir",
               str(workdir), "--layout", "table3")
    assert res.exit_code == 0, res.output
    data = read_yaml(SMOKE)
    data["blade"]["EIyy"] *= 1.2
    data["blade"]["EIzz"] *= 1.2
    stiff = tmp_path / "stiff.yaml"
    stiff.write_text(yaml.safe_dump(data))
    wd = tmp_path / "stiff"
    for stage in (["estimate", "--measurements", str(csv_path)], ["reconstruct-lift"]):
        res = _run(stage[0], "--layout", "table3", "--config", str(stiff), "--workdir", str(wd),
                   "--quiet", *stage[1:])
        assert res.exit_code == 0, res.output
    with h5py.File(workdir / "reference.h5") as f:
        body_ref = f["aero/body_lift"][()][..., 2:]  # elem3, elem4
    out = {}
    for name, d in (("right", workdir), ("stiff", wd)):
        with h5py.File(d / "lift_table3.h5") as f:
            p, p_std = f["direct/p"][()], f["direct/p_std"][()]
            out[name] = dict(
                p_err=np.sqrt(np.mean((p - body_ref)[-1000:] ** 2)),
                p_std=float(np.mean(p_std[-1000:])),
                p_cov=float(np.mean(np.abs(p - body_ref)[-1000:] <= 1.96 * p_std[-1000:])),
                lift_std=float(np.mean(f["steady/lift_std"][()])),
            )
    right, wrong = out["right"], out["stiff"]
    assert wrong["p_err"] > 2.0 * right["p_err"]  # the inputs pay for the stiffness error
    assert wrong["p_std"] > 1.5 * right["p_std"]  # ... and their band says so
    assert wrong["p_cov"] >= 0.9
    assert wrong["lift_std"] == pytest.approx(right["lift_std"], rel=0.1)


def test_harmonic_input_model_in_hover_is_the_random_walk(workdir, tmp_path):
    """In hover (smoke reference, table3) the harmonic input model's mean over the last
    revolution equals the random walk's within the filter's own input standard deviation,
    and its 1/rev coefficients vanish within their standard deviation (the lift is steady).
    The estimate artefact keeps the physical inputs and adds the coefficients."""
    data = read_yaml(SMOKE)
    data["filter"].update({"input_model": "harmonic", "input_harmonics": 2})
    cfg = tmp_path / "harmonic.yaml"
    cfg.write_text(yaml.safe_dump(data, sort_keys=False))
    wd = tmp_path / "wd"
    wd.mkdir()
    shutil.copy(workdir / "reference.h5", wd / "reference.h5")
    res = _run("estimate", "--layout", "table3", "--config", str(cfg), "--workdir", str(wd),
               "--quiet")
    assert res.exit_code == 0, res.output
    pb = load_problem(SMOKE)
    n_rev = int(round(2 * np.pi / pb.rotor.omega / pb.simulation.dt))
    with h5py.File(workdir / "estimate_table3.h5", "r") as f:
        p_rw, P_rw = f["p"][...], f["P_input"][-1]
    with h5py.File(wd / "estimate_table3.h5", "r") as f:
        p_h = f["p"][...]
        c, c_std = f["input_model/coefficients"][-1], f["input_model/coefficients_std"][-1]
        names = [n.decode() if isinstance(n, bytes) else str(n)
                 for n in f["input_model/input_coefficient"][...]]
        psi = f["azimuth"][-1]  # (blade,) rad
    assert names[:5] == ["p.elem3.0", "p.elem3.1c", "p.elem3.1s", "p.elem3.2c", "p.elem3.2s"]
    t = np.array([1.0, np.cos(psi[0]), np.sin(psi[0]), np.cos(2 * psi[0]), np.sin(2 * psi[0])])
    np.testing.assert_allclose(p_h[-1, 0, 0], t @ c[0, :5], rtol=1e-10)  # p = T(psi_b) c
    sd_rw = np.sqrt(np.diagonal(P_rw, axis1=-2, axis2=-1))  # (blade, input) N
    mean_rw, mean_h = p_rw[-n_rev:].mean(0), p_h[-n_rev:].mean(0)
    assert np.all(np.abs(mean_h - mean_rw) < sd_rw), (mean_h, mean_rw, sd_rw)
    assert np.all(mean_rw > 3 * sd_rw)  # a lift well above the noise: the test can fail
    # 1/rev amplitude against its standard deviation (chi with 2 dof: 3 sd is p < 1.2 %)
    amp1 = np.hypot(c[:, 1::5], c[:, 2::5])
    sd1 = np.sqrt(0.5 * (c_std[:, 1::5] ** 2 + c_std[:, 2::5] ** 2))
    assert np.all(amp1 < 3 * sd1), (amp1, sd1)
