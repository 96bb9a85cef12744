"""`rotorid simulate-reference` and `measurements export` on a config with station sensors."""

from __future__ import annotations

import csv

import h5py
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from rotorid.cli import app
from rotorid.measurements import read_measurement_csv
from tests.conftest import ROOT

pytestmark = pytest.mark.exudyn
pytest.importorskip("exudyn")

runner = CliRunner()

GAUGES = [
    {"quantity": "strain", "direction": "flap", "radius": 1.5},
    {"quantity": "strain", "direction": "lag", "radius": 4.0, "gauge_offset": 0.1},
    {"quantity": "bending_moment", "direction": "flap", "radius": 1.5},
    {"quantity": "acceleration", "direction": "normal", "radius": 6.0},
    {"quantity": "acceleration", "direction": "spanwise", "radius": 4.0},
]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    wd = tmp_path_factory.mktemp("stations")
    cfg = yaml.safe_load((ROOT / "configs" / "smoke.yaml").read_text())
    cfg["simulation"].update(duration=0.2, gravity_ramp=0.1, aero_ramp=0.1)
    cfg["reference_model"]["prestressed_start"] = True  # as gauge layouts should
    cfg["sensors"]["layouts"]["gauges"] = GAUGES + [
        {"body": "elem3", "quantity": "position", "direction": "z"}]
    path = wd / "stations.yaml"
    path.write_text(yaml.safe_dump(cfg))
    res = runner.invoke(app, ["simulate-reference", "--config", str(path), "--workdir", str(wd),
                              "--quiet"])
    assert res.exit_code == 0, res.output
    return wd, path


def test_reference_samples_the_station_channels_with_units(run):
    wd, _ = run
    with h5py.File(wd / "reference.h5", "r") as f:
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["sensors/names"][()]]
        units = [u.decode() if isinstance(u, bytes) else str(u) for u in f["sensors/units"][()]]
        true = f["sensors/true"][()]
        span = f["aero/elements/span"][()]
        node_s = f["aero/nodes/span"][()]
    by_name = dict(zip(names, units, strict=True))
    root = 0.432
    assert by_name["blade0/r1.5/strain/flap/local"] == "1"
    assert by_name["blade1/r4/strain/lag/local"] == "1"
    assert by_name["blade0/r1.5/bending_moment/flap/local"] == "N m"
    assert by_name["blade0/r6/acceleration/normal/local"] == "m/s2"
    assert by_name["blade0/elem3/position/z/fixed"] == "m"
    assert by_name["blade0/elem4/position/y/fixed"] == "m"
    # the mesh: gauges at element midpoints, the accelerometer away from a gauge on a node
    for r in (1.5, 4.0):
        assert np.min(np.abs(span - (r - root))) < 1e-9
    assert np.min(np.abs(node_s - (6.0 - root))) < 1e-9
    # spanwise specific force -Omega^2 r, without the spin-up vibration of a straight start
    # (which would spread it by about 100 m/s2 here): the prestressed start got through
    k = names.index("blade0/r4/acceleration/spanwise/local")
    np.testing.assert_allclose(true[:, k], -(2 * np.pi) ** 2 * 4.0, rtol=2e-3)
    assert np.all(np.isfinite(true))


def test_measurements_export_writes_the_station_channels(run, tmp_path):
    wd, cfg = run
    out = tmp_path / "m.csv"
    res = runner.invoke(app, ["measurements", "export", str(out), "--config", str(cfg),
                              "--workdir", str(wd), "--layout", "gauges"])
    assert res.exit_code == 0, res.output
    lines = out.read_text().splitlines()
    header = next(csv.reader([next(x for x in lines if not x.startswith("#"))]))
    assert "blade1/r6/acceleration/normal/local" in header
    unit_line = next(x for x in lines if x.startswith("#") and "units: " in x)
    units = unit_line.split("units: ", 1)[1].split(",")
    assert dict(zip(header, units, strict=True))["blade0/r1.5/bending_moment/flap/local"] == "N m"
    with h5py.File(wd / "reference.h5", "r") as f:
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["sensors/names"][()]]
        measured = f["sensors/measured"][()]
        time = f["time"][()]
    back = read_measurement_csv(out, header[1:], time)
    for j, n in enumerate(header[1:]):
        np.testing.assert_array_equal(back[:, j], measured[:, names.index(n)])
