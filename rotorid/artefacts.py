"""HDF5 artefacts: provenance, atomic writes, cache keys and checked reads.

Every stage writes exactly one HDF5 file. Its root attributes record the stage name, the
rotorid version, the stage's schema version (bumped by hand when the layout or the maths
changes), the SHA-256 of the config subsections the stage reads, the SHA-256 of each input
artefact, the creation time and the stage's wall time. Every dataset carries a ``units``
attribute.

Writes go to a temporary file in the same folder, which is renamed over the target only
after it is complete and closed, so a failing or interrupted stage leaves the previous
artefact untouched and never a valid-looking partial file.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from rotorid import __version__

#: The command that produces each artefact, for error messages.
PRODUCER = {
    "simulate-reference": "rotorid simulate-reference",
    "simulate-user-model": "rotorid simulate-user-model",
    "estimate": "rotorid estimate --layout {layout}",
    "reconstruct-lift": "rotorid reconstruct-lift --layout {layout}",
}

#: Marker attribute written last: a file without it was never completed.
_COMPLETE = "rotorid_complete"


class ArtefactError(Exception):
    """A missing, truncated, foreign or outdated artefact (one-line message)."""


@dataclass(frozen=True)
class Provenance:
    """The provenance attributes of an artefact."""

    stage: str
    version: str
    schema_version: int
    config_hash: str
    input_hashes: dict[str, str]
    created: str
    wall_seconds: float
    extra: dict[str, Any]


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _producer(stage: str, layout: str | None) -> str:
    return PRODUCER.get(stage, f"rotorid {stage}").format(layout=layout or "NAME")


def _write_tree(group: h5py.Group, tree: Mapping[str, Any]) -> None:
    """Write ``{name: (array, units) | {subtree}}`` into an h5py group."""
    for name, item in tree.items():
        if isinstance(item, Mapping):
            _write_tree(group.require_group(name), item)
            continue
        data, units = item
        arr = np.asarray(data)
        if arr.dtype.kind in "US":
            arr = arr.astype(h5py.string_dtype())
            ds = group.create_dataset(name, data=arr)
        else:
            ds = group.create_dataset(name, data=arr, compression="gzip" if arr.size > 4096 else None)
        ds.attrs["units"] = units


@contextmanager
def atomic_h5(path: str | Path) -> Iterator[h5py.File]:
    """Open a temporary HDF5 file next to ``path``; rename it over ``path`` on success.

    On any exception (including KeyboardInterrupt) the temporary file is removed and
    ``path`` is left exactly as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp.h5", dir=path.parent)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as fh:
            yield fh
            fh.attrs[_COMPLETE] = True
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_artefact(
    path: str | Path,
    *,
    stage: str,
    schema_version: int,
    config_hash: str,
    inputs: Mapping[str, str | Path],
    datasets: Mapping[str, Any],
    attrs: Mapping[str, Any] | None = None,
    wall_seconds: float = float("nan"),
) -> Path:
    """Write one stage's artefact atomically.

    Parameters
    ----------
    path : path of the artefact.
    stage : stage name, e.g. ``"simulate-user-model"``.
    schema_version : the stage's hand-bumped schema version.
    config_hash : :func:`rotorid.config.section_hash` of the subsections the stage read.
    inputs : ``{role: path}`` of the input artefacts; their SHA-256 is recorded.
    datasets : nested ``{name: (array, units) | {sub: ...}}``.
    attrs : extra JSON-serialisable root attributes (stored under ``extra``).
    wall_seconds : the stage's wall time, s.
    """
    input_hashes = {role: file_sha256(p) for role, p in inputs.items()}
    with atomic_h5(path) as fh:
        fh.attrs["stage"] = stage
        fh.attrs["rotorid_version"] = __version__
        fh.attrs["schema_version"] = int(schema_version)
        fh.attrs["config_sha256"] = config_hash
        fh.attrs["input_sha256"] = json.dumps(input_hashes, sort_keys=True)
        fh.attrs["created"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        fh.attrs["wall_seconds"] = float(wall_seconds)
        fh.attrs["extra"] = json.dumps(dict(attrs or {}), sort_keys=True, default=_json_default)
        _write_tree(fh, datasets)
    return Path(path)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj)}")


def read_provenance(
    path: str | Path, stage: str, schema_version: int | None = None, layout: str | None = None
) -> Provenance:
    """Open an artefact and check it is complete, of ``stage`` and of the schema version.

    Raises
    ------
    ArtefactError
        One line naming the file and the command that produces it.
    """
    path = Path(path)
    make = _producer(stage, layout)
    if not path.exists():
        raise ArtefactError(f"{path}: missing; it is produced by `{make}`")
    try:
        with h5py.File(path, "r") as fh:
            a = dict(fh.attrs)
    except (OSError, ValueError) as exc:
        raise ArtefactError(
            f"{path}: not a readable HDF5 file ({type(exc).__name__}); rerun `{make}`"
        ) from None
    if not a.get(_COMPLETE, False) or "stage" not in a:
        raise ArtefactError(f"{path}: incomplete or not a rotorid artefact; rerun `{make}`")
    if a["stage"] != stage:
        raise ArtefactError(
            f"{path}: written by stage {a['stage']!r}, expected {stage!r}; rerun `{make}`"
        )
    if schema_version is not None and int(a["schema_version"]) != schema_version:
        raise ArtefactError(
            f"{path}: schema version {int(a['schema_version'])}, this rotorid reads "
            f"{schema_version}; rerun `{make} --force`"
        )
    return Provenance(
        stage=str(a["stage"]),
        version=str(a["rotorid_version"]),
        schema_version=int(a["schema_version"]),
        config_hash=str(a["config_sha256"]),
        input_hashes=json.loads(a["input_sha256"]),
        created=str(a["created"]),
        wall_seconds=float(a["wall_seconds"]),
        extra=json.loads(a["extra"]),
    )


def read_datasets(
    path: str | Path,
    stage: str,
    schema_version: int,
    names: list[str] | None = None,
    layout: str | None = None,
) -> dict[str, np.ndarray]:
    """Read datasets (all, or the dotted/slashed ``names``) from a checked artefact."""
    read_provenance(path, stage, schema_version, layout)
    out: dict[str, np.ndarray] = {}
    make = _producer(stage, layout)
    try:
        with h5py.File(path, "r") as fh:
            if names is None:
                fh.visititems(
                    lambda n, obj: out.__setitem__(n, obj[()])
                    if isinstance(obj, h5py.Dataset)
                    else None
                )
            else:
                for n in names:
                    if n not in fh:
                        raise ArtefactError(f"{path}: dataset {n!r} missing; rerun `{make} --force`")
                    out[n] = fh[n][()]
    except (OSError, KeyError) as exc:
        raise ArtefactError(f"{path}: unreadable ({exc}); rerun `{make} --force`") from None
    for k, v in list(out.items()):
        if isinstance(v, np.ndarray) and v.dtype.kind == "O":
            out[k] = v.astype(str)
        elif isinstance(v, bytes):
            out[k] = np.asarray(v.decode())
    return out


def is_up_to_date(
    path: str | Path,
    stage: str,
    schema_version: int,
    config_hash: str,
    inputs: Mapping[str, str | Path],
) -> bool:
    """True if ``path`` is a complete artefact of ``stage`` with the same cache key."""
    try:
        prov = read_provenance(path, stage, schema_version)
    except ArtefactError:
        return False
    if prov.config_hash != config_hash or prov.version != __version__:
        return False
    current = {role: file_sha256(p) for role, p in inputs.items() if Path(p).exists()}
    return current == prov.input_hashes
