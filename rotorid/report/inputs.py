"""Load what the report needs from a work directory into plain frozen dataclasses.

This is the report's only I/O on the input side: every read goes through the checked
readers of :mod:`rotorid.artefacts` (a missing, incomplete, foreign or outdated artefact
raises :class:`rotorid.artefacts.ArtefactError` with one line naming the file and the
command that produces it). Layouts are discovered from the ``estimate_<layout>.h5`` files
present, unless passed in.

The schema version the report expects of each stage lives in :data:`SCHEMA_VERSIONS`, the
one place to align with the stages (``SCHEMA_VERSION`` of each ``rotorid.stages`` module).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rotorid.artefacts import ArtefactError, Provenance, file_sha256, read_datasets, read_provenance

#: Schema version of each stage's artefact that this report reads.
SCHEMA_VERSIONS: dict[str, int] = {
    "simulate-reference": 3,  # 3: accelerations, element resultants, per-channel units
    "simulate-user-model": 2,
    "estimate": 2,
    "reconstruct-lift": 2,
}

REFERENCE_FILE = "reference.h5"
USER_MODEL_FILE = "user_model.h5"
CASES = ("gravity", "aero")


def estimate_file(layout: str) -> str:
    """File name of the estimate artefact of ``layout``."""
    return f"estimate_{layout}.h5"


def lift_file(layout: str) -> str:
    """File name of the lift-reconstruction artefact of ``layout``."""
    return f"lift_{layout}.h5"


@dataclass(frozen=True)
class ReferenceCase:
    """One load case of the reference model.

    Attributes
    ----------
    node_radius : ndarray, shape (n_n,), m
    steady_displacement_z : ndarray, shape (n_bl, n_n), m
        Vertical node displacement, mean over the last revolution.
    velocity_fixed : ndarray, shape (n_t, n_bl, n_n, 3), m/s
        Node velocities in the fixed frame.
    """

    node_radius: np.ndarray
    steady_displacement_z: np.ndarray
    velocity_fixed: np.ndarray


@dataclass(frozen=True)
class ReferenceData:
    """What the report reads of ``reference.h5``.

    Attributes
    ----------
    time : ndarray, shape (n_t,), s
    gravity, aero : ReferenceCase
    station_radius : ndarray, shape (n_st,), m
        Aero stations (sorted ascending on load).
    steady_lift : ndarray, shape (n_bl, n_st), N/m
        Lift per unit span, mean over the last revolution (same station order).
    body_lift : ndarray, shape (n_t, n_bl, n_b), N
        Lift integrated over each user-model body's span.
    thrust : ndarray, shape (n_t,), N
    lambda_i : ndarray, shape (n_t,), -
    """

    time: np.ndarray
    gravity: ReferenceCase
    aero: ReferenceCase
    station_radius: np.ndarray
    steady_lift: np.ndarray
    body_lift: np.ndarray
    thrust: np.ndarray
    lambda_i: np.ndarray

    def case(self, name: str) -> ReferenceCase:
        """The load case ``gravity`` or ``aero``."""
        return {"gravity": self.gravity, "aero": self.aero}[name]


@dataclass(frozen=True)
class UserModelCase:
    """One load case of the open-loop user model.

    Attributes
    ----------
    body_radius : ndarray, shape (n_b,), m
    steady_displacement_z : ndarray, shape (n_bl, n_b), m
    """

    body_radius: np.ndarray
    steady_displacement_z: np.ndarray


@dataclass(frozen=True)
class UserModelData:
    """What the report reads of ``user_model.h5``.

    Attributes
    ----------
    time : ndarray, shape (n_t,), s
    gravity, aero : UserModelCase
    thrust : ndarray, shape (n_t,), N
    lambda_i : ndarray, shape (n_t,), -
    """

    time: np.ndarray
    gravity: UserModelCase
    aero: UserModelCase
    thrust: np.ndarray
    lambda_i: np.ndarray

    def case(self, name: str) -> UserModelCase:
        """The load case ``gravity`` or ``aero``."""
        return {"gravity": self.gravity, "aero": self.aero}[name]


@dataclass(frozen=True)
class EstimateData:
    """What the report reads of ``estimate_<layout>.h5``.

    Attributes
    ----------
    layout : str
    time : ndarray, shape (n_t,), s
    p : ndarray, shape (n_t, n_bl, n_p), N
        Estimated unknown inputs.
    input_bodies : tuple of str, length n_p
    channel_names : tuple of str, length n_y
    measured, estimated : ndarray, shape (n_t, n_y), m or m/s
    body_radius : ndarray, shape (n_b,), m
    position_fixed, velocity_fixed : ndarray, shape (n_t, n_bl, n_b, 3), m and m/s
        Estimated body-centre kinematics, fixed frame.
    """

    layout: str
    time: np.ndarray
    p: np.ndarray
    input_bodies: tuple[str, ...]
    channel_names: tuple[str, ...]
    measured: np.ndarray
    estimated: np.ndarray
    body_radius: np.ndarray
    position_fixed: np.ndarray
    velocity_fixed: np.ndarray


@dataclass(frozen=True)
class LiftData:
    """What the report reads of ``lift_<layout>.h5``.

    Attributes
    ----------
    layout : str
    station_radius : ndarray, shape (n_s,), m
    steady_lift, steady_lift_std : ndarray, shape (n_bl, n_s), N/m
    """

    layout: str
    station_radius: np.ndarray
    steady_lift: np.ndarray
    steady_lift_std: np.ndarray


@dataclass(frozen=True)
class ReportInputs:
    """Everything the report reads, plus the provenance of every artefact.

    Attributes
    ----------
    reference : ReferenceData
    user_model : UserModelData
    estimates : dict of str to EstimateData
        One per layout, in :attr:`layouts` order.
    lifts : dict of str to LiftData
    provenance : dict of str to Provenance
        Keyed by artefact file name (``reference.h5``, ``estimate_table2.h5``, ...).
    layouts : tuple of str
    """

    reference: ReferenceData
    user_model: UserModelData
    estimates: dict[str, EstimateData]
    lifts: dict[str, LiftData]
    provenance: dict[str, Provenance]
    layouts: tuple[str, ...]


def discover_layouts(workdir: Path) -> tuple[str, ...]:
    """Layout names of the ``estimate_<layout>.h5`` files in ``workdir``, sorted.

    Raises
    ------
    ArtefactError
        If there is none.
    """
    found = sorted(
        p.name.removeprefix("estimate_").removesuffix(".h5")
        for p in Path(workdir).glob("estimate_*.h5")
    )
    if not found:
        raise ArtefactError(
            f"{workdir}: no estimate_<layout>.h5; it is produced by `rotorid estimate --layout NAME`"
        )
    return tuple(found)


def _strings(a: np.ndarray) -> tuple[str, ...]:
    return tuple(str(s) for s in np.atleast_1d(a))


def _load_reference(path: Path, schema: int) -> ReferenceData:
    stage = "simulate-reference"
    names = ["time", "aero/stations/radius", "aero/steady/lift", "aero/body_lift",
             "aero/thrust", "aero/lambda_i"]
    for case in CASES:
        names += [f"{case}/nodes/radius", f"{case}/steady/displacement_z",
                  f"{case}/nodes/velocity_fixed"]
    d = read_datasets(path, stage, schema, names)
    cases = {
        c: ReferenceCase(
            node_radius=np.asarray(d[f"{c}/nodes/radius"], dtype=float),
            steady_displacement_z=np.asarray(d[f"{c}/steady/displacement_z"], dtype=float),
            velocity_fixed=np.asarray(d[f"{c}/nodes/velocity_fixed"], dtype=float),
        )
        for c in CASES
    }
    r_st = np.asarray(d["aero/stations/radius"], dtype=float)
    order = np.argsort(r_st, kind="stable")
    return ReferenceData(
        time=np.asarray(d["time"], dtype=float),
        gravity=cases["gravity"],
        aero=cases["aero"],
        station_radius=r_st[order],
        steady_lift=np.asarray(d["aero/steady/lift"], dtype=float)[:, order],
        body_lift=np.asarray(d["aero/body_lift"], dtype=float),
        thrust=np.asarray(d["aero/thrust"], dtype=float),
        lambda_i=np.asarray(d["aero/lambda_i"], dtype=float),
    )


def _load_user_model(path: Path, schema: int) -> UserModelData:
    names = ["time", "aero/thrust", "aero/lambda_i"]
    for case in CASES:
        names += [f"{case}/bodies/radius", f"{case}/steady/displacement_z"]
    d = read_datasets(path, "simulate-user-model", schema, names)
    cases = {
        c: UserModelCase(
            body_radius=np.asarray(d[f"{c}/bodies/radius"], dtype=float),
            steady_displacement_z=np.asarray(d[f"{c}/steady/displacement_z"], dtype=float),
        )
        for c in CASES
    }
    return UserModelData(
        time=np.asarray(d["time"], dtype=float),
        gravity=cases["gravity"],
        aero=cases["aero"],
        thrust=np.asarray(d["aero/thrust"], dtype=float),
        lambda_i=np.asarray(d["aero/lambda_i"], dtype=float),
    )


def _load_estimate(path: Path, layout: str, schema: int) -> EstimateData:
    names = ["time", "p", "input_bodies", "channels/names", "channels/measured",
             "channels/estimated", "bodies/radius", "bodies/position_fixed",
             "bodies/velocity_fixed"]
    d = read_datasets(path, "estimate", schema, names, layout=layout)
    return EstimateData(
        layout=layout,
        time=np.asarray(d["time"], dtype=float),
        p=np.asarray(d["p"], dtype=float),
        input_bodies=_strings(d["input_bodies"]),
        channel_names=_strings(d["channels/names"]),
        measured=np.asarray(d["channels/measured"], dtype=float),
        estimated=np.asarray(d["channels/estimated"], dtype=float),
        body_radius=np.asarray(d["bodies/radius"], dtype=float),
        position_fixed=np.asarray(d["bodies/position_fixed"], dtype=float),
        velocity_fixed=np.asarray(d["bodies/velocity_fixed"], dtype=float),
    )


def _load_lift(path: Path, layout: str, schema: int) -> LiftData:
    names = ["stations/radius", "steady/lift", "steady/lift_std"]
    d = read_datasets(path, "reconstruct-lift", schema, names, layout=layout)
    return LiftData(
        layout=layout,
        station_radius=np.asarray(d["stations/radius"], dtype=float),
        steady_lift=np.asarray(d["steady/lift"], dtype=float),
        steady_lift_std=np.asarray(d["steady/lift_std"], dtype=float),
    )


def load_inputs(
    workdir: Path,
    layouts: Sequence[str] | None = None,
    schema_versions: Mapping[str, int] = SCHEMA_VERSIONS,
) -> ReportInputs:
    """Read every artefact the report needs from ``workdir``.

    Parameters
    ----------
    workdir : Path
        The work directory holding ``reference.h5``, ``user_model.h5``,
        ``estimate_<layout>.h5`` and ``lift_<layout>.h5``.
    layouts : sequence of str, optional
        Layouts to report; default: discovered from the ``estimate_*.h5`` files present.
    schema_versions : mapping of stage name to int
        Schema version expected of each stage's artefact.

    Raises
    ------
    ArtefactError
        A missing, incomplete, foreign or outdated artefact, or no layout at all.
    """
    workdir = Path(workdir)
    lays = tuple(layouts) if layouts is not None else discover_layouts(workdir)
    if not lays:
        raise ArtefactError(f"{workdir}: no layout to report")
    sv = dict(schema_versions)
    prov: dict[str, Provenance] = {}
    ref_path, um_path = workdir / REFERENCE_FILE, workdir / USER_MODEL_FILE
    prov[REFERENCE_FILE] = read_provenance(ref_path, "simulate-reference", sv["simulate-reference"])
    reference = _load_reference(ref_path, sv["simulate-reference"])
    prov[USER_MODEL_FILE] = read_provenance(um_path, "simulate-user-model", sv["simulate-user-model"])
    user_model = _load_user_model(um_path, sv["simulate-user-model"])
    estimates: dict[str, EstimateData] = {}
    lifts: dict[str, LiftData] = {}
    for lay in lays:
        ep, lp = workdir / estimate_file(lay), workdir / lift_file(lay)
        prov[ep.name] = read_provenance(ep, "estimate", sv["estimate"], layout=lay)
        made_from = prov[ep.name].input_hashes
        if "measurements" in made_from:
            raise ArtefactError(
                f"{ep}: made from a measurement file ({prov[ep.name].extra.get('measurements_source')}"
                f", `rotorid estimate --measurements`) while other estimates here come from "
                f"{ref_path.name}: a report cannot grade your measurements against the "
                "synthetic reference; put them in their own --workdir, or rerun "
                f"`rotorid estimate --layout {lay} --force` without --measurements"
            )
        if made_from.get("reference") not in (None, file_sha256(ref_path)):
            raise ArtefactError(
                f"{ep}: computed from a different {ref_path.name} than the one present; "
                f"rerun `rotorid estimate --layout {lay}`"
            )
        estimates[lay] = _load_estimate(ep, lay, sv["estimate"])
        prov[lp.name] = read_provenance(lp, "reconstruct-lift", sv["reconstruct-lift"], layout=lay)
        lifts[lay] = _load_lift(lp, lay, sv["reconstruct-lift"])
    return ReportInputs(reference, user_model, estimates, lifts, prov, lays)
