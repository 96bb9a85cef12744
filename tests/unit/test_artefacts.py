"""Artefacts: atomic writes, provenance, cache keys, clear errors on bad files."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from rotorid import artefacts
from rotorid.artefacts import ArtefactError


def _write(path, value=1.0, stage="simulate-user-model", chash="abc", inputs=None):
    return artefacts.write_artefact(
        path,
        stage=stage,
        schema_version=3,
        config_hash=chash,
        inputs=inputs or {},
        datasets={"time": (np.arange(4.0), "s"), "grp": {"x": (np.full(3, value), "m")}},
        attrs={"note": "test"},
        wall_seconds=0.5,
    )


def test_roundtrip_with_units_and_provenance(tmp_path):
    src = tmp_path / "in.h5"
    _write(src)
    out = tmp_path / "out.h5"
    _write(out, inputs={"reference": src})
    prov = artefacts.read_provenance(out, "simulate-user-model", 3)
    assert prov.input_hashes == {"reference": artefacts.file_sha256(src)}
    assert prov.config_hash == "abc"
    assert prov.extra == {"note": "test"}
    data = artefacts.read_datasets(out, "simulate-user-model", 3)
    np.testing.assert_array_equal(data["grp/x"], np.ones(3))
    with h5py.File(out) as fh:
        assert fh["grp/x"].attrs["units"] == "m"
        assert fh["time"].attrs["units"] == "s"


def test_failed_write_leaves_previous_file_byte_identical(tmp_path):
    out = tmp_path / "a.h5"
    _write(out)
    before = out.read_bytes()

    class Boom(Exception):
        pass

    with pytest.raises(Boom), artefacts.atomic_h5(out) as fh:
        fh.create_dataset("half", data=np.zeros(10))
        raise Boom
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.h5"]  # no temporary left behind


def test_interrupt_leaves_previous_file(tmp_path):
    out = tmp_path / "a.h5"
    _write(out)
    before = out.read_bytes()
    with pytest.raises(KeyboardInterrupt), artefacts.atomic_h5(out):
        raise KeyboardInterrupt
    assert out.read_bytes() == before


def test_missing_file_names_producer(tmp_path):
    with pytest.raises(ArtefactError, match=r"missing; it is produced by `rotorid estimate --layout t3`"):
        artefacts.read_provenance(tmp_path / "estimate_t3.h5", "estimate", 1, layout="t3")


def test_truncated_file_is_reported(tmp_path):
    out = tmp_path / "reference.h5"
    _write(out, stage="simulate-reference")
    out.write_bytes(out.read_bytes()[: out.stat().st_size // 3])
    with pytest.raises(ArtefactError) as exc:
        artefacts.read_provenance(out, "simulate-reference", 3)
    msg = str(exc.value)
    assert str(out) in msg
    assert "rotorid simulate-reference" in msg
    assert "\n" not in msg


def test_foreign_hdf5_is_reported(tmp_path):
    out = tmp_path / "user_model.h5"
    with h5py.File(out, "w") as fh:
        fh["x"] = 1.0
    with pytest.raises(ArtefactError, match="not a rotorid artefact"):
        artefacts.read_provenance(out, "simulate-user-model", 3)


def test_other_stage_and_schema_are_reported(tmp_path):
    out = tmp_path / "user_model.h5"
    _write(out, stage="simulate-reference")
    with pytest.raises(ArtefactError, match="written by stage 'simulate-reference'"):
        artefacts.read_provenance(out, "simulate-user-model", 3)
    with pytest.raises(ArtefactError, match="schema version 3"):
        artefacts.read_provenance(out, "simulate-reference", 4)


def test_up_to_date_tracks_config_and_inputs(tmp_path):
    src = tmp_path / "in.h5"
    _write(src)
    out = tmp_path / "out.h5"
    _write(out, chash="k1", inputs={"src": src})
    assert artefacts.is_up_to_date(out, "simulate-user-model", 3, "k1", {"src": src})
    assert not artefacts.is_up_to_date(out, "simulate-user-model", 3, "k2", {"src": src})
    assert not artefacts.is_up_to_date(out, "simulate-user-model", 4, "k1", {"src": src})
    _write(src, value=2.0)  # the input changed
    assert not artefacts.is_up_to_date(out, "simulate-user-model", 3, "k1", {"src": src})
