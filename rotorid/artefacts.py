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

import fnmatch
import hashlib
import json
import os
import tempfile
import time
from collections.abc import Collection, Iterator, Mapping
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
    """Write a nested dataset tree into ``group`` in the netCDF-4 layout.

    Each leaf is ``(array, units)``, ``(array, units, dims)`` or ``(array, units, dims,
    attrs)`` (see :func:`write_artefact`); a mapping is a subgroup. After every dataset is
    written, the netCDF-4 dimensions are made (:func:`_attach_dimensions`).
    """
    written: list[tuple[h5py.Dataset, tuple[str, ...]]] = []
    _write_datasets(group, tree, written)
    _attach_dimensions(group, written)


# ----------------------------------------------------------------------------- netCDF-4 layout
#
# Dimensions follow the netCDF-4 data model on plain HDF5 (what netCDF-C and h5netcdf write):
# a dataset whose dims are its own name, ``(name,)``, is a coordinate variable and becomes an
# HDF5 dimension scale; every other dataset's axes are attached to the scale of their
# dimension found in the dataset's group or the nearest ancestor. A dimension without a
# coordinate variable gets a netCDF "dimension but not a variable" scale at the root. Each
# group that uses a coordinate (or a ``coordinates``/``component_units`` variable) defined in
# an ancestor gets a hard link to it, so ``xarray.open_dataset(path, group=...)`` shows the
# coordinate values too (one copy on disk; ``xarray.open_datatree`` deduplicates them).

#: The NAME netCDF-C gives the scale of a dimension that has no coordinate variable.
_NOT_A_VARIABLE = "This is a netCDF dimension but not a netCDF variable."


@dataclass(frozen=True)
class ComponentUnits:
    """Units that differ along one axis, listed in the variable ``variable``.

    A leaf with this in place of a units string gets no ``units`` attribute but
    ``component_units = variable``: a dataset of UDUNITS strings, one per component of
    the axis it shares with the leaf (e.g. ``x_units`` along ``state``). The variable is
    also listed in the CF ``coordinates`` attribute, so xarray attaches it to the leaf.
    """

    variable: str


def _leaf(item: Any) -> tuple[np.ndarray, Any, tuple[str, ...] | None, dict[str, Any]]:
    if not isinstance(item, tuple) or not 2 <= len(item) <= 4:
        raise TypeError(f"a dataset tree leaf is (array, units[, dims[, attrs]]), got {item!r}")
    data, units = item[0], item[1]
    dims = tuple(item[2]) if len(item) > 2 and item[2] is not None else None
    attrs = dict(item[3]) if len(item) > 3 else {}
    return np.asarray(data), units, dims, attrs


def _write_datasets(
    group: h5py.Group, tree: Mapping[str, Any], written: list[tuple[h5py.Dataset, tuple[str, ...]]]
) -> None:
    for name, item in tree.items():
        if isinstance(item, Mapping):
            _write_datasets(group.require_group(name), item, written)
            continue
        arr, units, dims, attrs = _leaf(item)
        if dims is not None and len(dims) != arr.ndim:
            raise ValueError(f"{group.name}/{name}: {arr.ndim} axes but dims {dims}")
        if arr.dtype.kind in "USO":
            ds = group.create_dataset(name, data=arr.astype(str).astype(h5py.string_dtype()))
        else:
            big = arr.size > 4096
            ds = group.create_dataset(
                name, data=arr, compression="gzip" if big else None, shuffle=big or None
            )
        if isinstance(units, ComponentUnits):
            ds.attrs["component_units"] = units.variable
            known = str(attrs.get("coordinates", "")).split()
            attrs["coordinates"] = " ".join([*known, units.variable])
        elif units is not None:
            ds.attrs["units"] = units
        for key, value in attrs.items():
            ds.attrs[key] = value
        if dims:
            written.append((ds, dims))


def _parents(group: h5py.Group) -> Iterator[h5py.Group]:
    """``group`` and its ancestors up to the file's root."""
    while True:
        yield group
        if group.name == "/":
            return
        group = group.parent


def _find(group: h5py.Group, name: str) -> h5py.Dataset | None:
    for g in _parents(group):
        obj = g.get(name)
        if isinstance(obj, h5py.Dataset):
            return obj
    return None


def _attach_dimensions(root: h5py.Group, written: list[tuple[h5py.Dataset, tuple[str, ...]]]
                       ) -> None:
    dim_only: set[str] = set()
    for ds, dims in written:
        if dims == (ds.name.rsplit("/", 1)[-1],):
            ds.make_scale(dims[0])
    for ds, dims in written:
        own = ds.name.rsplit("/", 1)[-1]
        if dims == (own,):
            continue
        group = ds.parent
        for axis, dim in enumerate(dims):
            scale = _find(group, dim)
            if scale is None:
                scale = root.create_dataset(dim, shape=(ds.shape[axis],), dtype="f4")
                scale.make_scale(f"{_NOT_A_VARIABLE}{ds.shape[axis]:10d}")
                dim_only.add(scale.name)
            elif not scale.is_scale:
                raise ValueError(f"{ds.name}: dimension {dim!r} clashes with dataset {scale.name}")
            if scale.shape != (ds.shape[axis],):
                raise ValueError(
                    f"{ds.name}: axis {axis} ({dim}) has {ds.shape[axis]} entries, "
                    f"its dimension {scale.name} has {scale.shape[0]}"
                )
            ds.dims[axis].attach_scale(scale)
            if scale.parent != group and scale.name not in dim_only:
                _link(group, dim, scale)
        for name in str(ds.attrs.get("coordinates", "")).split():
            target = _find(group, name)
            if target is None:
                raise ValueError(f"{ds.name}: names {name!r}, which is not in scope")
            _link(group, name, target)


def _link(group: h5py.Group, name: str, target: h5py.Dataset) -> None:
    """Hard-link ``target`` into ``group`` as ``name`` (once)."""
    if name not in group:
        group[name] = target
    elif group[name] != target:
        raise ValueError(f"{group.name}/{name}: clashes with {target.name}")


#: Time histories that stay 64-bit under ``output.float32``: the unwrapped azimuth grows
#: without bound (float32 would resolve only 2.4e-4 rad after 10 minutes at 60 rpm).
FLOAT64_ALWAYS = ("azimuth",)


def select_store(
    tree: Mapping[str, Any], *, store: str, float32: bool, summary_drop: Collection[str] = ()
) -> dict[str, Any]:
    """The part of a dataset tree that the ``output`` config keeps.

    Parameters
    ----------
    tree : nested dataset tree (see :func:`write_artefact`).
    store : ``"full"`` keeps everything; ``"summary"`` drops the leaves whose slash path
        matches a pattern of ``summary_drop`` (:func:`fnmatch.fnmatchcase`, e.g. ``*/q``).
    float32 : store time histories (floating leaves whose first dimension is ``time``,
        except the ``time`` coordinate itself and :data:`FLOAT64_ALWAYS`) as 32-bit floats;
        coordinates, radii, steady values and the azimuth stay 64-bit.
    """
    if store not in ("full", "summary"):
        raise ValueError(f"output.store: {store!r} is neither 'full' nor 'summary'")

    def walk(node: Mapping[str, Any], prefix: str) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for name, item in node.items():
            path = f"{prefix}{name}"
            if isinstance(item, Mapping):
                sub = walk(item, path + "/")
                if sub:
                    out[name] = sub
                continue
            if store == "summary" and any(fnmatch.fnmatchcase(path, p) for p in summary_drop):
                continue
            arr, units, dims, attrs = _leaf(item)
            if (float32 and dims and dims[0] == "time" and dims != (name,)
                    and path not in FLOAT64_ALWAYS
                    and arr.dtype.kind == "f" and arr.dtype.itemsize > 4):
                item = (arr.astype(np.float32), units, dims, attrs)
            out[name] = item
        return out

    return walk(tree, "")


def _all_datasets(group: h5py.Group, prefix: str = "") -> dict[str, Any]:
    """Every dataset under ``group`` by slash path, a hard-linked coordinate at each path."""
    out: dict[str, Any] = {}
    for name, obj in group.items():
        if isinstance(obj, h5py.Group):
            out.update(_all_datasets(obj, f"{prefix}{name}/"))
        elif _NOT_A_VARIABLE not in str(obj.attrs.get("NAME", "")):
            out[f"{prefix}{name}"] = obj[()]
    return out


def dimension_names(path: str | Path, dataset: str) -> tuple[str, ...]:
    """The netCDF dimension names of ``dataset`` in the artefact ``path`` (from its scales)."""
    with h5py.File(path, "r") as fh:
        ds = fh[dataset]
        if ds.is_scale:
            return (ds.name.rsplit("/", 1)[-1],)
        return tuple(d[0].name.rsplit("/", 1)[-1] if len(d) else "" for d in ds.dims)


def current_umask() -> int:
    """The process's file-mode creation mask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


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
    os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp makes it private; an artefact is shared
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
    config_yaml: str | None = None,
) -> Path:
    """Write one stage's artefact atomically.

    Parameters
    ----------
    path : path of the artefact.
    stage : stage name, e.g. ``"simulate-user-model"``.
    schema_version : the stage's hand-bumped schema version.
    config_hash : :func:`rotorid.config.section_hash` of the subsections the stage read.
    inputs : ``{role: path}`` of the input artefacts; their SHA-256 is recorded.
    datasets : nested ``{name: leaf | {sub: ...}}``; a leaf is ``(array, units)``,
        ``(array, units, dims)`` or ``(array, units, dims, attrs)``: ``units`` a UDUNITS
        string (``"1"`` if dimensionless), ``None`` for text labels or a
        :class:`ComponentUnits`; ``dims`` one netCDF dimension name per axis (a dataset
        whose dims are ``(its own name,)`` is that dimension's coordinate); ``attrs``
        extra dataset attributes (``long_name``, CF ``coordinates``, ``comment``).
    attrs : extra JSON-serialisable root attributes (stored under ``extra``).
    wall_seconds : the stage's wall time, s.
    config_yaml : the full validated config as YAML text (root attribute ``config_yaml``).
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
        if config_yaml is not None:
            fh.attrs["config_yaml"] = config_yaml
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
                out.update(_all_datasets(fh))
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
