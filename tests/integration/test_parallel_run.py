"""Worker processes (rotorid.parallel) change where the work runs, never its results.

The reference's two load cases and the layouts' estimate + reconstruct-lift, run in
spawned workers, give the artefacts of the serial run bit for bit (Exudyn and the filter
are deterministic); a worker's error reaches the parent with its type and fields. The
cases are a fraction of a second of the smoke rotor, with the step threshold lowered so
that the workers engage (they do from ``parallel.MIN_STEPS`` steps in a real run).
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import yaml

from rotorid import parallel
from rotorid.api import run
from rotorid.config import ConfigError
from rotorid.estimation.errors import FilterDiverged
from rotorid.measurements import MeasurementError
from tests.conftest import ROOT

SMOKE = ROOT / "configs" / "smoke.yaml"


def _datasets(path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as fh:
        fh.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                      if isinstance(obj, h5py.Dataset) else None)
    return out


def _differing(a: dict, b: dict) -> list[str]:
    assert a.keys() == b.keys()
    return [k for k in a if not np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f")]


def test_layouts_on_workers_write_the_serial_artefacts(tmp_path, monkeypatch):
    cfg = yaml.safe_load(SMOKE.read_text())
    cfg["simulation"].update(duration=0.3, gravity_ramp=0.1, aero_ramp=0.1)
    cfg["sensors"]["layouts"] = {k: cfg["sensors"]["layouts"][k] for k in ("table2", "table3")}
    stages = ["simulate-reference", "simulate-user-model", "estimate", "reconstruct-lift"]
    run(cfg, tmp_path / "serial", stages, jobs=1)
    monkeypatch.setattr(parallel, "MIN_STEPS", 0)  # both load cases and both layouts
    assert parallel.worth_processes(2, 300, 2) == 2
    out = run(cfg, tmp_path / "workers", stages, jobs=2)
    assert list(out) == ["simulate-reference", "simulate-user-model", "estimate[table2]",
                         "reconstruct-lift[table2]", "estimate[table3]",
                         "reconstruct-lift[table3]"]
    for name in ("reference.h5", "estimate_table2.h5", "estimate_table3.h5",
                 "lift_table2.h5", "lift_table3.h5"):
        a = _datasets(tmp_path / "serial" / name)
        b = _datasets(tmp_path / "workers" / name)
        assert _differing(a, b) == [], name
    # up to date on a second run: the workers' artefacts carry the serial provenance
    again = run(cfg, tmp_path / "workers", stages, jobs=2)
    assert not any(o.ran for o in again.values())


def test_a_workers_error_reaches_the_parent_with_its_fields():
    errors = [ConfigError("c.yaml", [("filter.q_input", "-1", "must be positive")]),
              MeasurementError("rig.csv", [("column theta0", "abc", "not a number")]),
              FilterDiverged("covariance not PSD", 12, 0.012, 1)]
    with parallel.process_pool(1) as pool:  # unwrap((False, err)) raises err in the worker
        outcomes = [pool.submit(parallel.portable, parallel.unwrap, (False, err)).result()
                    for err in errors]
    for err, outcome in zip(errors, outcomes, strict=True):
        with pytest.raises(type(err)) as got:
            parallel.unwrap(outcome)
        assert str(got.value) == str(err) and vars(got.value) == vars(err)


def test_an_unpicklable_error_still_reaches_the_parent():
    class Local(Exception):  # defined in a function: pickle cannot find it
        pass

    ok, value = parallel.portable(parallel.unwrap, (False, Local("the message")))
    assert not ok and isinstance(value, RuntimeError) and "Local: the message" in str(value)


def test_figures_written_by_workers_are_the_same_png_bytes(tmp_path):
    from rotorid.report.style import ReportStyle, plt, rendering_in_workers, save

    def figures():  # a line plot with a legend and a polar colour map, as the report's
        fig, ax = plt.subplots(figsize=(4, 3))
        t = np.linspace(0.0, 1.0, 500)
        ax.plot(t, np.sin(2 * np.pi * 3 * t), label="sin")
        ax.fill_between(t, -0.5, 0.5, alpha=0.2)
        ax.legend()
        yield fig, "line.png"
        fig = plt.figure(figsize=(4, 4))
        ax = fig.add_subplot(projection="polar")
        psi, r = np.linspace(0, 2 * np.pi, 60), np.linspace(1.0, 7.0, 20)
        ax.pcolormesh(psi, r, np.outer(r, np.cos(psi)), shading="nearest")
        yield fig, "disk.png"

    style = ReportStyle(dpi=60)
    for fig, name in figures():
        save(fig, tmp_path / "here", name, style)
    with rendering_in_workers(2):
        paths = [save(fig, tmp_path / "workers", name, style) for fig, name in figures()]
    for p in paths:
        assert p.read_bytes() == (tmp_path / "here" / p.name).read_bytes(), p.name
