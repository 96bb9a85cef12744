"""The provenance chain: no stage mixes artefacts of different configs or generations.

Issue 19 item 2: an estimate at 66 rpm ran on a reference simulated at 60 rpm (lift error
336 %, exit 0); a re-estimate was reported beside the old lift; ``report --config other``
recomputed metrics at another rotor speed; two runs on one work directory interleaved.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from rotorid import artefacts
from rotorid import cli as cli_module
from rotorid.config import ABSENT, parse_config, section_differences, section_values
from rotorid.report.inputs import SCHEMA_VERSIONS
from tests.robustness.conftest import ROOT, cli, tiny_dict, write_yaml


def _one_error_line(output: str) -> str:
    lines = [ln for ln in output.splitlines() if ln.strip()]
    assert len(lines) == 1, output
    assert lines[0].startswith("error:"), output
    assert "Traceback" not in output
    return lines[0]


@pytest.fixture
def rpm66(tmp_path):
    data = tiny_dict()
    data["flight"]["rotor_speed_rpm"] = 66.0
    return write_yaml(tmp_path / "rpm66.yaml", data)


def test_estimate_refuses_a_reference_of_another_rotor_speed(workdir, rpm66):
    before = (workdir / "estimate_table3.h5").read_bytes()
    res = cli("estimate", "--layout", "table3", "--config", rpm66, "--workdir", workdir)
    assert res.exit_code == 1
    line = _one_error_line(res.output)
    assert "reference.h5" in line
    assert "flight.rotor_speed_rpm: 60.0 in reference.h5, 66.0 in" in line
    assert "rotorid simulate-reference" in line  # the suggestion
    assert (workdir / "estimate_table3.h5").read_bytes() == before  # nothing written


def test_lift_refuses_an_estimate_of_another_blade(workdir, tmp_path):
    data = tiny_dict()
    data["blade"]["chord"] = 0.6
    cfg = write_yaml(tmp_path / "chord.yaml", data)
    res = cli("reconstruct-lift", "--layout", "table2", "--config", cfg, "--workdir", workdir)
    assert res.exit_code == 1
    line = _one_error_line(res.output)
    assert "estimate_table2.h5" in line and "blade.chord: 0.537" in line
    assert "rotorid estimate --layout table2" in line


def test_sections_a_stage_does_not_share_are_not_compared(workdir, tmp_path):
    """``lift`` and ``report`` are not read by the estimate: a config changing only them
    reconstructs from the existing estimate without complaint."""
    data = tiny_dict()
    data["lift"]["n_stations"] = 20
    data["report"]["dpi"] = 50
    cfg = write_yaml(tmp_path / "other_lift.yaml", data)
    res = cli("reconstruct-lift", "--layout", "table2", "--config", cfg, "--workdir", workdir)
    assert res.exit_code == 0, res.output


def test_report_with_another_config_is_refused_naming_the_fields(workdir, rpm66):
    before = (workdir / "report" / "metrics.json").read_bytes()
    res = cli("report", "--config", rpm66, "--workdir", workdir)
    assert res.exit_code == 1
    line = _one_error_line(res.output)
    assert "reference.h5" in line and "flight.rotor_speed_rpm" in line
    assert (workdir / "report" / "metrics.json").read_bytes() == before


def test_report_after_re_estimating_never_shows_new_estimates_beside_old_lift(
        workdir, tiny_config):
    res = cli("estimate", "--layout", "table3", "--config", tiny_config, "--workdir", workdir,
              "--force", "--quiet")
    assert res.exit_code == 0, res.output
    res = cli("report", "--config", tiny_config, "--workdir", workdir)
    assert res.exit_code == 1
    line = _one_error_line(res.output)
    assert "lift_table3.h5 was reconstructed from another estimate_table3.h5" in line
    assert "rotorid reconstruct-lift --layout table3" in line
    res = cli("run", "--config", tiny_config, "--workdir", workdir)  # run rebuilds the lift
    assert res.exit_code == 0, res.output
    assert "reconstruct-lift [table3]: wrote" in res.output
    assert "estimate [table3]: up to date" in res.output


def test_re_estimating_with_a_new_filter_config_refuses_the_other_layouts(workdir, tmp_path):
    data = tiny_dict()
    data["filter"]["q_input"] = 4.0  # read by estimate, not by the lift
    cfg = write_yaml(tmp_path / "q4.yaml", data)
    res = cli("estimate", "--layout", "table3", "--config", cfg, "--workdir", workdir, "--quiet")
    assert res.exit_code == 0, res.output
    res = cli("report", "--config", cfg, "--workdir", workdir)
    assert res.exit_code == 1
    line = _one_error_line(res.output)
    assert "estimate_table2.h5" in line and "filter.q_input: 1.0 in estimate_table2.h5, 4.0" in line


def test_report_refuses_an_estimate_older_than_the_reference(workdir, tiny_config):
    res = cli("simulate-reference", "--config", tiny_config, "--workdir", workdir, "--force",
              "--quiet")
    assert res.exit_code == 0, res.output
    res = cli("report", "--config", tiny_config, "--workdir", workdir)
    assert res.exit_code == 1
    assert "estimated from another reference.h5" in _one_error_line(res.output)


def test_section_differences_at_the_granularity_each_stage_reads():
    base = tiny_dict()
    cfg = parse_config(base, "base.yaml")
    ref = section_values(cfg, "simulate-reference")
    assert section_differences(ref, cfg, "estimate", layout="table2") == []
    other = tiny_dict()
    other["sensors"]["layouts"]["table9"] = other["sensors"]["layouts"]["table2"]
    other["user_model"]["newton_tolerance"] = 1e-9  # not read by the reference
    assert section_differences(ref, parse_config(other, "o.yaml"), "estimate",
                               layout="table2") == []
    other["user_model"]["bodies_per_blade"] = 5  # read by both
    other["sensors"]["layouts"]["table2"][0]["body"] = "elem2"
    diffs = section_differences(ref, parse_config(other, "o.yaml"), "estimate", layout="table2")
    assert ("user_model.bodies_per_blade", 4, 5) in diffs
    assert ("sensors.layouts.table2[0].body", "elem3", "elem2") in diffs
    # a layout the reference never simulated
    diffs = section_differences(ref, parse_config(other, "o.yaml"), "estimate", layout="table9")
    assert [(k, a) for k, a, _ in diffs] == [("sensors.layouts.table9", ABSENT),
                                             ("user_model.bodies_per_blade", 4)]


# ----------------------------------------------------------------------------- lock

_HOLDER = """
import sys, time
from rotorid.artefacts import workdir_lock
with workdir_lock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(60)
"""


def test_second_command_on_a_locked_workdir_names_the_holder(workdir, tiny_config, monkeypatch):
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(workdir)], cwd=ROOT,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        monkeypatch.setattr(cli_module, "LOCK_WAIT_SECONDS", 0.5)
        t0 = time.monotonic()
        res = cli("run", "--config", tiny_config, "--workdir", workdir)
        assert time.monotonic() - t0 < 30
        assert res.exit_code == 1
        assert f"PID {holder.pid}" in res.output
        assert "waiting" in res.output  # it waited briefly first
        assert "in use by another rotorid" in res.output
    finally:
        holder.kill()
        holder.wait()
    res = cli("report", "--config", tiny_config, "--workdir", workdir, "--quiet")
    assert res.exit_code == 0, res.output  # the holder's death released the lock


def test_stale_lock_of_a_dead_pid_is_taken_over(workdir, tiny_config):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (workdir / artefacts.LOCK_NAME).write_text(json.dumps({"pid": dead.pid}))
    res = cli("report", "--config", tiny_config, "--workdir", workdir, "--quiet")
    assert res.exit_code == 0, res.output
    assert not (workdir / artefacts.LOCK_NAME).exists()  # released and removed


def test_lock_waits_for_a_short_holder(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLDER.replace("time.sleep(60)", "time.sleep(1.0)"),
         str(tmp_path)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        seen = []
        with artefacts.workdir_lock(tmp_path, wait_seconds=20, on_wait=seen.append):
            assert json.loads((tmp_path / artefacts.LOCK_NAME).read_text())["pid"] == os.getpid()
        assert seen and f"PID {holder.pid}" in seen[0]
    finally:
        holder.kill()
        holder.wait()


def test_two_runs_with_different_configs_never_interleave(workdir, tiny_config, rpm66):
    """Two real `rotorid run` at once on one work directory: the second waits for the
    first (or gives up naming it); every artefact left is of one config."""
    a = subprocess.Popen([sys.executable, "-m", "rotorid.cli", "run", "--config", str(rpm66),
                          "--workdir", str(workdir), "--quiet"], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 60
    while not (workdir / artefacts.LOCK_NAME).exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    b = subprocess.Popen([sys.executable, "-m", "rotorid.cli", "run", "--config",
                          str(tiny_config), "--workdir", str(workdir), "--quiet"], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out_a, _ = a.communicate(timeout=300)
    out_b, _ = b.communicate(timeout=300)
    assert a.returncode == 0, out_a
    if b.returncode != 0:
        assert f"PID {a.pid}" in out_b, out_b
    rpm = {artefacts.read_provenance(p, stage, SCHEMA_VERSIONS[stage])
           .sections["flight"]["rotor_speed_rpm"]
           for p, stage in [(workdir / "reference.h5", "simulate-reference"),
                            (workdir / "user_model.h5", "simulate-user-model"),
                            (workdir / "estimate_table2.h5", "estimate"),
                            (workdir / "estimate_table3.h5", "estimate"),
                            (workdir / "lift_table2.h5", "reconstruct-lift"),
                            (workdir / "lift_table3.h5", "reconstruct-lift")]}
    assert len(rpm) == 1, rpm
    res = cli("report", "--config", tiny_config if b.returncode == 0 else rpm66,
              "--workdir", workdir, "--quiet")
    assert res.exit_code == 0, res.output


def test_an_artefact_without_recorded_sections_is_refused(tmp_path, tiny_config):
    from rotorid.config import load_config
    from rotorid.stages.base import StageContext, check_sections

    p = artefacts.write_artefact(tmp_path / "reference.h5", stage="simulate-reference",
                                 schema_version=2, config_hash="k", inputs={}, datasets={})
    ctx = StageContext(config=load_config(tiny_config), config_path=tiny_config,
                       workdir=tmp_path)
    with pytest.raises(artefacts.ProvenanceError, match="records no config sections"):
        check_sections(ctx, "estimate", p, artefacts.read_provenance(p, "simulate-reference"),
                       remedy="rerun", layout="table2")


def test_report_names_an_estimate_of_a_layout_the_config_lacks(workdir, tmp_path):
    data = tiny_dict()
    del data["sensors"]["layouts"]["table3"]
    cfg = write_yaml(tmp_path / "only2.yaml", data)
    res = cli("report", "--config", cfg, "--workdir", workdir)
    assert res.exit_code == 1
    line = _one_error_line(res.output)
    assert "estimate_table3.h5: layout 'table3' is not in" in line and "remove" in line


def test_a_file_system_without_flock_runs_unlocked_with_a_warning(tmp_path, monkeypatch):
    import errno
    import fcntl

    def no_locks(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", no_locks)
    said = []
    with artefacts.workdir_lock(tmp_path, on_no_lock=said.append):
        (tmp_path / "x").write_text("ran")
    assert said and "cannot be locked" in said[0]
    assert (tmp_path / "x").read_text() == "ran"
    assert not (tmp_path / artefacts.LOCK_NAME).exists()
