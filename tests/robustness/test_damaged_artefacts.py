"""Fault injection: flipped bytes in artefacts are detected, named, and repaired by a run.

Issue 19 item 1: a flipped byte in a small uncompressed dataset of ``estimate_table3.h5``
once turned a 0.67 % lift error into 36.8 % with every command succeeding. Every artefact
is now sealed (SHA-256 of its HDF5 bytes in its user block, verified before HDF5 parses
it), and every chunkable dataset carries Fletcher-32 for other HDF5 readers.
"""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rotorid import artefacts
from rotorid.artefacts import ArtefactError, DamagedArtefact
from rotorid.stages.reference import SCHEMA_VERSION as REFERENCE_SCHEMA
from tests.robustness.conftest import cli


def _flip(path, offset: int, mask: int = 0xFF) -> None:
    with open(path, "r+b") as fh:
        fh.seek(offset)
        b = fh.read(1)[0]
        fh.seek(offset)
        fh.write(bytes([b ^ mask]))


def _chunk_offset(path, name: str) -> int:
    """File offset of the first byte of dataset ``name``'s first chunk."""
    with h5py.File(path) as fh:
        return fh[name].id.get_chunk_info(0).byte_offset


def _small_artefact(path):
    return artefacts.write_artefact(
        path, stage="estimate", schema_version=2, config_hash="k", inputs={},
        datasets={
            "small": (np.array([1.5, 2.5, 3.5]), "m"),  # uncompressed (below the gzip size)
            "big": (np.linspace(0.0, 1.0, 20000), "m"),  # gzip-compressed chunks
            "names": (np.array(["elem3", "elem4"]), "-"),
            "scalar": (np.float64(7.0), "N"),
        },
        attrs={"layout": "t3"}, wall_seconds=0.5,
        config_sections={"flight": {"rotor_speed_rpm": 60.0}},
    )


@pytest.fixture
def small(tmp_path):
    return _small_artefact(tmp_path / "estimate_t3.h5")


def _assert_refused(path, layout="t3"):
    for read in (
        lambda: artefacts.read_provenance(path, "estimate", 2, layout=layout),
        lambda: artefacts.read_datasets(path, "estimate", 2, ["small"], layout=layout),
        lambda: artefacts.read_datasets(path, "estimate", 2, layout=layout),
    ):
        with pytest.raises(DamagedArtefact) as exc:
            read()
        msg = str(exc.value)
        assert str(path) in msg and "damaged" in msg and "\n" not in msg
        assert f"rotorid estimate --layout {layout}" in msg  # the stage that makes it
    assert not artefacts.is_up_to_date(path, "estimate", 2, "k", {})


def test_intact_artefact_reads_back(small):
    d = artefacts.read_datasets(small, "estimate", 2)
    np.testing.assert_array_equal(d["small"], [1.5, 2.5, 3.5])
    assert artefacts.is_up_to_date(small, "estimate", 2, "k", {})
    assert artefacts.read_provenance(small, "estimate", 2).sections == {
        "flight": {"rotor_speed_rpm": 60.0}}


def test_flip_in_small_uncompressed_dataset_is_detected(small):
    off = _chunk_offset(small, "small")
    with open(small, "rb") as fh:  # the value 1.5 really is stored there, uncompressed
        fh.seek(off)
        assert np.frombuffer(fh.read(8)) == 1.5
    _flip(small, off + 7, 0x01)  # a one-bit change of the sign/exponent byte: -> a valid float
    _assert_refused(small)


def test_flip_in_compressed_chunk_is_detected_by_rotorid_and_by_hdf5_itself(small):
    _flip(small, _chunk_offset(small, "big") + 100)
    _assert_refused(small)
    # Fletcher-32: a plain h5py reader (no rotorid) refuses the damaged chunk too
    with h5py.File(small) as fh, pytest.raises(OSError, match="filter returned failure"):
        fh["big"][()]


def test_flip_in_an_attribute_is_detected(small):
    raw = small.read_bytes()
    off = raw.find(b"rotor_speed_rpm")
    assert off > 0
    _flip(small, off + len("rotor_speed_rpm\": 6"), 0x06)  # 60.0 -> 66.0, still valid JSON
    _assert_refused(small)


def test_flip_in_the_seal_is_detected(small):
    _flip(small, 60)  # inside the hex digest
    _assert_refused(small)
    _flip(small, 60)
    _flip(small, 0)  # the magic
    _assert_refused(small)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_single_byte_change_is_detected(tmp_path_factory, data):
    """Property: whatever byte changes, to whatever value, the artefact is refused (no read
    ever returns other values, and HDF5, which can crash on a damaged file, never sees it)."""
    path = _small_artefact(tmp_path_factory.mktemp("h") / "estimate_t3.h5")
    size = path.stat().st_size
    offset = data.draw(st.integers(0, size - 1), label="offset")
    mask = data.draw(st.integers(1, 255), label="xor mask")
    _flip(path, offset, mask)
    _assert_refused(path)


def test_truncation_and_appended_bytes_are_detected(small):
    raw = small.read_bytes()
    small.write_bytes(raw + b"\0")
    _assert_refused(small)
    small.write_bytes(raw[:-1])
    _assert_refused(small)


def test_older_or_foreign_hdf5_is_refused_and_rebuilt(tmp_path):
    p = tmp_path / "estimate_t3.h5"
    with h5py.File(p, "w") as fh:  # an HDF5 file without the seal (older rotorid, other tool)
        fh.attrs["stage"] = "estimate"
        fh["x"] = 1.0
    with pytest.raises(ArtefactError, match="not a rotorid artefact of this version"):
        artefacts.read_provenance(p, "estimate", 2)
    assert not artefacts.is_up_to_date(p, "estimate", 2, "k", {})
    assert not artefacts.freshness(p, "estimate", 2, "k", {}).damaged


# ----------------------------------------------------------------------------- CLI


def _lift_error(wd, layout="table3") -> float:
    m = json.loads((wd / "report" / "metrics.json").read_text())
    return m["lift_reconstructed_rel_error_pct"][layout]


def test_damaged_estimate_is_named_by_report_and_rebuilt_by_run(workdir, tiny_config):
    """The issue's case: a flip in the small uncompressed ``p`` of estimate_table3.h5."""
    before = _lift_error(workdir)
    est = workdir / "estimate_table3.h5"
    with h5py.File(est) as fh:
        assert fh["p"].compression is None
    _flip(est, _chunk_offset(est, "p") + 1000)
    res = cli("report", "--config", tiny_config, "--workdir", workdir)
    assert res.exit_code == 1, res.output
    assert "estimate_table3.h5: damaged" in res.output
    assert "rotorid estimate --layout table3" in res.output
    assert "Traceback" not in res.output
    res = cli("run", "--config", tiny_config, "--workdir", workdir)
    assert res.exit_code == 0, res.output
    assert "warning" in res.output and "estimate_table3.h5: damaged" in res.output
    assert "estimate [table3]: wrote" in res.output  # rebuilt, not reused
    assert "estimate [table2]: up to date" in res.output  # the intact ones are kept
    assert _lift_error(workdir) == pytest.approx(before, rel=1e-12, abs=1e-12)


def test_damaged_reference_thrust_is_rebuilt_even_with_quiet(workdir, tiny_config):
    ref = workdir / "reference.h5"
    _flip(ref, _chunk_offset(ref, "aero/thrust") + 3)
    res = cli("estimate", "--layout", "table2", "--config", tiny_config, "--workdir", workdir)
    assert res.exit_code == 1 and "reference.h5: damaged" in res.output, res.output
    res = cli("run", "--config", tiny_config, "--workdir", workdir, "--quiet")
    assert res.exit_code == 0, res.output
    assert "reference.h5: damaged" in res.output  # reported even with --quiet
    artefacts.read_datasets(ref, "simulate-reference", REFERENCE_SCHEMA,
                            ["aero/thrust"])  # intact again
