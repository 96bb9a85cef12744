"""Interruption: Ctrl-C and ``kill -9`` at the worst moments, sent for real.

Issue 19 item 8: Ctrl-C during the Exudyn reference printed an Exudyn stack dump and
exited 1; a Ctrl-C landing inside an HDF5 write was swallowed (h5py's clean-up printed
"Exception ignored" and the run finished with exit 0); ``kill -9`` during a write or the
report left temporaries that no rerun removed.
"""

from __future__ import annotations

import os
import pty
import random
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rotorid import artefacts
from rotorid.report.inputs import SCHEMA_VERSIONS
from tests.robustness.conftest import ROOT, cli, spawn, tiny_dict, write_yaml

_TEMPS = (".*.tmp.h5", ".report.tmp.*", ".report.old.*")


def _temporaries(wd: Path) -> list[Path]:
    return [p for pattern in _TEMPS for p in wd.glob(pattern)]


def _read_until(fd: int, pattern: re.Pattern, timeout: float) -> str:
    """Read a pty until ``pattern`` matches the text so far (or EOF/timeout)."""
    text, deadline = "", time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.2)
        if ready:
            try:
                chunk = os.read(fd, 4096)
            except OSError:  # EIO: the child closed the terminal
                break
            if not chunk:
                break
            text += chunk.decode(errors="replace")
            if pattern.search(text):
                break
    return text


def test_ctrl_c_during_the_exudyn_reference_exits_130_cleanly(tmp_path):
    """SIGINT while Exudyn integrates (seen on its progress bar): the one clean line."""
    cfg = write_yaml(tmp_path / "long.yaml", tiny_dict(duration=10.0))
    wd = tmp_path / "wd"
    master, slave = pty.openpty()
    proc = spawn("simulate-reference", "--config", cfg, "--workdir", wd,
                 stdin=slave, stdout=slave, stderr=slave)
    os.close(slave)
    try:
        # the bar of the gravity case shows a step count k/10000 with k > 0
        seen = _read_until(master, re.compile(r"\b[1-9]\d*/10000"), timeout=120)
        assert re.search(r"\b[1-9]\d*/10000", seen), seen
        proc.send_signal(signal.SIGINT)
        rest = _read_until(master, re.compile(r"$^"), timeout=60)  # to EOF
        rc = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
    out = seen + rest
    assert rc == 130, out
    assert "interrupted" in out
    for dump in ("Traceback", "DYNAMIC SOLVER FAILED", "USER FUNCTION", "SystemError"):
        assert dump not in out, out
    assert not (wd / "reference.h5").exists()
    assert not wd.exists() or not list(wd.iterdir())  # no temporary, no lock, no folder


_WRITER = r"""
import sys, time
import numpy as np
from pathlib import Path
from rotorid import artefacts
wd = Path(sys.argv[1])
tree = {f"g{i}": {"x": (np.arange(40.0) + i, "m"), "s": (np.array(["a", "b"]), "-")}
        for i in range(300)}
t0 = time.perf_counter()
artefacts.write_artefact(wd / "warm.h5", stage="estimate", schema_version=2, config_hash="k",
                         inputs={}, datasets=tree)
print("duration", time.perf_counter() - t0, flush=True)
for i in range(int(sys.argv[2])):
    out = wd / f"a{i}.h5"
    state = "writing"
    try:
        print("write", i, flush=True)
        artefacts.write_artefact(out, stage="estimate", schema_version=2, config_hash="k",
                                 inputs={}, datasets=tree)
        state = "written"
        acked = sys.stdin.readline().strip() == str(i)  # sent after SIGINT: it has landed
    except KeyboardInterrupt:
        print("interrupted", i, state, out.exists(), flush=True)
        acked = False
    else:
        print("LOST", i, state, out.exists(), flush=True)
    while not acked:  # the parent's acknowledgement of this step
        acked = sys.stdin.readline().strip() == str(i)
"""


def test_ctrl_c_inside_an_hdf5_write_is_never_swallowed(tmp_path):
    """SIGINT at random moments of real HDF5 writes: each one interrupts its write (no
    artefact, no temporary) or, landing after it, the code that follows; none is lost.
    Without the deferral about a quarter were swallowed by h5py and this test failed in
    4 runs of 4 (measured)."""
    n = 16
    proc = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(tmp_path), str(n)], cwd=ROOT, text=True,
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        duration = float(proc.stdout.readline().split()[1])
        rng = random.Random(19)
        lines = []
        for i in range(n):
            assert proc.stdout.readline().split() == ["write", str(i)]
            time.sleep(rng.uniform(0.0, duration))
            proc.send_signal(signal.SIGINT)
            time.sleep(0.02)
            proc.stdin.write(f"{i}\n")
            proc.stdin.flush()
            lines.append(proc.stdout.readline().split())
        proc.stdin.close()
        err = proc.stderr.read()
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not [ln for ln in lines if ln[0] == "LOST"], (lines, err)
    assert "Exception ignored" not in err, err
    for _word, i, state, exists in lines:
        if exists == "True":  # landed after the write, or at its very end (after the
            # rename): then the artefact is the complete one
            artefacts.read_datasets(tmp_path / f"a{i}.h5", "estimate", 2)
        else:
            assert state == "writing", lines
    assert sum(ln[2:] == ["writing", "False"] for ln in lines) >= n // 3, lines  # inside
    assert not _temporaries(tmp_path)


def test_ctrl_c_during_a_stage_write_keeps_the_previous_artefact(workdir, tiny_config,
                                                                  monkeypatch):
    """In-process: SIGINT delivered halfway through writing lift_table2.h5's datasets."""
    before = (workdir / "lift_table2.h5").read_bytes()
    real = artefacts._write_tree

    def half_then_sigint(group, tree):
        items = list(tree.items())
        real(group, dict(items[: len(items) // 2]))
        os.kill(os.getpid(), signal.SIGINT)
        real(group, dict(items[len(items) // 2 :]))

    monkeypatch.setattr(artefacts, "_write_tree", half_then_sigint)
    res = cli("reconstruct-lift", "--layout", "table2", "--config", tiny_config,
              "--workdir", workdir, "--force")
    assert res.exit_code == 130, res.output
    assert "interrupted" in res.output
    assert (workdir / "lift_table2.h5").read_bytes() == before
    assert not _temporaries(workdir)


_KILLED_WRITER = r"""
import sys, time
import numpy as np
from rotorid import artefacts
with artefacts.atomic_h5(sys.argv[1]) as fh:
    fh["x"] = np.arange(10.0)
    print("inside", flush=True)
    time.sleep(60)
"""


def _killed_writer(target: Path) -> Path:
    """A process killed by SIGKILL in the middle of writing ``target``; its temporary."""
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(target)], cwd=ROOT,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "inside"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    (tmp,) = target.parent.glob(f".{target.name}.*.tmp.h5")
    assert f".{proc.pid}." in tmp.name
    return tmp


def test_kill_9_during_a_write_leaves_a_temporary_the_next_command_removes(workdir,
                                                                           tiny_config):
    tmp = _killed_writer(workdir / "estimate_table2.h5")
    res = cli("report", "--config", tiny_config, "--workdir", workdir)
    assert res.exit_code == 0, res.output
    assert not tmp.exists()
    assert "removed stale temporary" in res.output and tmp.name in res.output


def test_a_live_writers_temporary_is_never_removed(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(tmp_path / "a.h5")],
                            cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "inside"
        (tmp,) = tmp_path.glob(".a.h5.*.tmp.h5")
        foreign = tmp_path / ".notes.12345.tmp.txt"  # not a name rotorid makes
        foreign.write_text("keep")
        assert artefacts.clean_stale_temporaries(tmp_path) == []
        assert tmp.exists() and foreign.exists()
    finally:
        proc.kill()
        proc.wait()
    assert artefacts.clean_stale_temporaries(tmp_path) == [tmp]  # its writer is gone now
    assert foreign.exists()


def test_kill_9_during_the_report_then_rerun_leaves_no_litter(workdir, tiny_config):
    """SIGKILL while the report's temporary folder is being filled (watched for)."""
    proc = spawn("report", "--config", tiny_config, "--workdir", workdir, "--quiet",
                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    try:
        while not list(workdir.glob(".report.tmp.*")) and time.monotonic() < deadline:
            assert proc.poll() is None, "the report finished before it was seen writing"
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
    assert _temporaries(workdir)  # the litter of issue 19
    res = cli("report", "--config", tiny_config, "--workdir", workdir, "--quiet")
    assert res.exit_code == 0, res.output
    assert not _temporaries(workdir)
    assert (workdir / "report" / "index.html").is_file()
    assert not (workdir / artefacts.LOCK_NAME).exists()


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_kill_9_at_a_random_moment_of_a_run_then_rerun_completes(tmp_path, tiny_config, seed):
    """SIGKILL anywhere in `rotorid run`; the rerun removes what it left and completes,
    and every artefact then verifies. (Slow, ~16 s each; the deterministic kills above
    cover the same paths.)"""
    wd = tmp_path / "wd"
    proc = spawn("run", "--config", tiny_config, "--workdir", wd, "--quiet",
                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(np.random.default_rng(seed).uniform(2.0, 8.0))
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    res = cli("run", "--config", tiny_config, "--workdir", wd, "--quiet")
    assert res.exit_code == 0, res.output
    assert not _temporaries(wd)
    for name, stage in [("reference.h5", "simulate-reference"), ("user_model.h5",
                        "simulate-user-model"), ("estimate_table2.h5", "estimate"),
                        ("lift_table3.h5", "reconstruct-lift")]:
        artefacts.read_datasets(wd / name, stage, SCHEMA_VERSIONS[stage])


def test_deferred_interrupt_raises_once_when_the_outermost_section_ends():
    from rotorid.interrupt import deferred_interrupt, interrupt_requested

    reached = []
    with pytest.raises(KeyboardInterrupt), deferred_interrupt():
        with deferred_interrupt():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.01)  # the handler runs here: only a flag
            assert interrupt_requested()
            reached.append("inner end")
        reached.append("outer end")  # the inner section did not raise
    assert reached == ["inner end", "outer end"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    assert not interrupt_requested()
