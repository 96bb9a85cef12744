"""Fixtures of the fault-injection suite: one tiny run of the whole pipeline, reused.

The tiny config is ``configs/smoke.yaml`` shortened to 0.3 s (300 steps): every stage
runs (Exudyn reference, user model, two filters, two lifts, report) in a few seconds.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from rotorid.cli import app
from tests.conftest import ROOT

SMOKE = ROOT / "configs" / "smoke.yaml"
runner = CliRunner()


def tiny_dict(duration: float = 0.3) -> dict:
    """The smoke config, ``duration`` s long (ramps 0.1 s)."""
    data = yaml.safe_load(SMOKE.read_text())
    data["simulation"].update({"duration": duration, "gravity_ramp": 0.1, "aero_ramp": 0.1})
    return data


def write_yaml(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def cli(*args: str):
    """Invoke the CLI in-process (Typer's runner)."""
    return runner.invoke(app, [str(a) for a in args])


def spawn(*args: str, **kwargs) -> subprocess.Popen:
    """Start ``python -m rotorid.cli ARGS`` in its own process, SIGINT at its default.

    (A child of a non-interactive shell may inherit SIGINT ignored; the real CLI never is.)
    """
    return subprocess.Popen(
        [sys.executable, "-m", "rotorid.cli", *map(str, args)],
        cwd=ROOT,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        **kwargs,
    )


@pytest.fixture(scope="session")
def tiny_config(tmp_path_factory) -> Path:
    return write_yaml(tmp_path_factory.mktemp("cfg") / "tiny.yaml", tiny_dict())


@pytest.fixture(scope="session")
def tiny_run(tiny_config, tmp_path_factory) -> Path:
    """A complete work directory of the tiny config (do not modify: copy it)."""
    wd = tmp_path_factory.mktemp("tiny") / "wd"
    res = cli("run", "--config", tiny_config, "--workdir", wd, "--quiet")
    assert res.exit_code == 0, res.output
    return wd


@pytest.fixture
def workdir(tiny_run, tmp_path) -> Path:
    """A private copy of the tiny run."""
    wd = tmp_path / "wd"
    shutil.copytree(tiny_run, wd)
    return wd
