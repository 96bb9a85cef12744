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
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from rotorid.artefacts import ArtefactError, Provenance, file_sha256, read_datasets, read_provenance

#: Schema version of each stage's artefact that this report reads.
SCHEMA_VERSIONS: dict[str, int] = {
    "simulate-reference": 6,
    "simulate-user-model": 4,
    "estimate": 7,
    "reconstruct-lift": 10,
    "modes": 2,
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
    lift : ndarray, shape (n_t, n_bl, n_st), N/m
        Lift per unit span at the aero stations over time (same station order).
    hinge_angles : dict of str to ndarray, shape (n_t, n_bl), rad
        Hinge angle of each hinge kind (``lag``, ``flap``, ...) of the aero case.
    """

    time: np.ndarray
    gravity: ReferenceCase
    aero: ReferenceCase
    station_radius: np.ndarray
    steady_lift: np.ndarray
    body_lift: np.ndarray
    thrust: np.ndarray
    lambda_i: np.ndarray
    lift: np.ndarray
    hinge_angles: dict[str, np.ndarray]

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
    hinge_angles : dict of str to ndarray, shape (n_t, n_bl), rad
        Hinge angle of each free hinge kind of the aero case (empty if the artefact has none).
    """

    time: np.ndarray
    gravity: UserModelCase
    aero: UserModelCase
    thrust: np.ndarray
    lambda_i: np.ndarray
    hinge_angles: dict[str, np.ndarray] = field(default_factory=dict)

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
    measured, estimated : ndarray, shape (n_t, n_y), unit of each channel
    body_radius : ndarray, shape (n_b,), m
    position_fixed, velocity_fixed : ndarray, shape (n_t, n_bl, n_b, 3), m and m/s
        Estimated body-centre kinematics, fixed frame.
    p_cov : ndarray, shape (n_t, n_bl, n_p, n_p), N^2
        Filter covariance of the inputs.
    nis : ndarray, shape (n_t,), -
        Normalised innovation squared summed over the blades (NaN where not computed,
        e.g. row 0).
    innovations : ndarray, shape (n_t, n_y), unit of each channel
    channel_units : tuple of str or None
        UDUNITS string per channel (``channels/units``), when the artefact has it.
    hinge_angles : dict of str to ndarray, shape (n_t, n_bl), rad
        Estimated hinge angle of each hinge kind found in ``state_names``.
    warnings : tuple of str or None
        The filter's observability and consistency warnings (``extra.warnings`` of the
        artefact); None when the artefact does not record them.
    n_used : int or None
        Channels the filter used per step, all blades (``extra.n_measurements``: the NIS's
        degrees of freedom); None: every channel of ``channel_names``.
    smoothed : bool
        True when ``p``, ``position_fixed``, ``velocity_fixed``, ``p_cov`` and
        ``hinge_angles`` are the RTS smoother's (``smoothed/`` of the artefact); the
        filter's are then in :attr:`filtered`. The NIS, innovations and channel
        estimates are always the filter's.
    filtered : FilteredKinematics or None
        The filtered counterparts when :attr:`smoothed`.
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
    p_cov: np.ndarray
    nis: np.ndarray
    innovations: np.ndarray
    channel_units: tuple[str, ...] | None = None
    hinge_angles: dict[str, np.ndarray] = field(default_factory=dict)
    warnings: tuple[str, ...] | None = None
    n_used: int | None = None
    smoothed: bool = False
    filtered: FilteredKinematics | None = None

    def as_filtered(self) -> EstimateData:
        """This estimate with the filtered kinematics and inputs in the primary fields."""
        f = self.filtered
        if f is None:
            return self
        return replace(self, p=f.p, position_fixed=f.position_fixed,
                       velocity_fixed=f.velocity_fixed, p_cov=f.p_cov,
                       hinge_angles=f.hinge_angles, smoothed=False, filtered=None)

    @property
    def dof(self) -> int:
        """Degrees of freedom of the NIS: :attr:`n_used`, else every channel."""
        return len(self.channel_names) if self.n_used is None else self.n_used


@dataclass(frozen=True)
class FilteredKinematics:
    """The filter's inputs and kinematics of a smoothed estimate (shapes as in
    :class:`EstimateData`)."""

    p: np.ndarray
    position_fixed: np.ndarray
    velocity_fixed: np.ndarray
    p_cov: np.ndarray
    hinge_angles: dict[str, np.ndarray]


@dataclass(frozen=True)
class LiftData:
    """What the report reads of ``lift_<layout>.h5``.

    Attributes
    ----------
    layout : str
    station_radius : ndarray, shape (n_s,), m
    steady_lift, steady_lift_std : ndarray, shape (n_bl, n_s), N/m
    time : ndarray, shape (n_t,), s
    lift, lift_std : ndarray, shape (n_t, n_bl, n_s), N/m
        Reconstructed lift per unit span over time and one standard deviation.
    thrust : ndarray, shape (n_t,), N
    lambda_i : ndarray, shape (n_t,), -
    aero_ramp : float or None, s
        The C1 aerodynamic ramp time the reconstruction applied (``extra.aero_ramp``;
        0: none), None if the artefact does not say.
    p_std : ndarray, shape (n_t, n_bl, n_p), N, or None
        Band of the direct inputs with model error (``direct/p_std``, issue 15).
    hinge_names : tuple of str
    hinge_angles, hinge_angles_std : ndarray, shape (n_t, n_bl, n_h), rad, or None
        Estimated hinge angles and their band (``band/``).
    nis_factor : float or None
        The band's NIS variance factor (``extra.nis_factor``).
    estimate : str
        ``"smoothed"`` or ``"filtered"``: the estimate the lift was reconstructed from
        (``extra.estimate``).
    filtered : LiftData or None
        The lift of the filtered estimate (``filtered/``) when this one is smoothed.
    forward : bool
        The reconstruction is in forward flight (the artefact has ``forward/``, issue 14).
    """

    layout: str
    station_radius: np.ndarray
    steady_lift: np.ndarray
    steady_lift_std: np.ndarray
    time: np.ndarray
    lift: np.ndarray
    lift_std: np.ndarray
    thrust: np.ndarray
    lambda_i: np.ndarray
    aero_ramp: float | None = None
    p_std: np.ndarray | None = None
    hinge_names: tuple[str, ...] = ()
    hinge_angles: np.ndarray | None = None
    hinge_angles_std: np.ndarray | None = None
    nis_factor: float | None = None
    estimate: str = "filtered"
    filtered: LiftData | None = None
    forward: bool = False

    def as_filtered(self) -> LiftData:
        """The lift of the filtered estimate (this one if it is)."""
        return self if self.filtered is None else self.filtered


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


def _present(path: Path, names: Sequence[str]) -> list[str]:
    """The ``names`` that exist in ``path`` (for optional datasets; the file was checked)."""
    try:
        with h5py.File(path, "r") as fh:
            return [n for n in names if n in fh]
    except OSError:
        return []



def present_datasets(path: Path, names: Sequence[str]) -> list[str]:
    """Those of ``names`` the artefact at ``path`` holds (optional datasets)."""
    return _present(path, names)


def _hinge_names(d: Mapping[str, np.ndarray], key: str, n_h: int) -> tuple[str, ...]:
    if key in d:
        names = _strings(d[key])
        if len(names) == n_h:
            return names
    return tuple(f"hinge{i}" for i in range(n_h))


def _load_reference(path: Path, schema: int) -> ReferenceData:
    stage = "simulate-reference"
    names = ["time", "aero/stations/radius", "aero/steady/lift", "aero/body_lift",
             "aero/thrust", "aero/lambda_i", "aero/lift", "aero/hinge_angles"]
    for case in CASES:
        names += [f"{case}/nodes/radius", f"{case}/steady/displacement_z",
                  f"{case}/nodes/velocity_fixed"]
    names += _present(path, ["aero/hinge_names"])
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
    angles = np.asarray(d["aero/hinge_angles"], dtype=float)  # (n_t, n_bl, n_h)
    kinds = _hinge_names(d, "aero/hinge_names", angles.shape[-1])
    return ReferenceData(
        time=np.asarray(d["time"], dtype=float),
        gravity=cases["gravity"],
        aero=cases["aero"],
        station_radius=r_st[order],
        steady_lift=np.asarray(d["aero/steady/lift"], dtype=float)[:, order],
        body_lift=np.asarray(d["aero/body_lift"], dtype=float),
        thrust=np.asarray(d["aero/thrust"], dtype=float),
        lambda_i=np.asarray(d["aero/lambda_i"], dtype=float),
        lift=np.asarray(d["aero/lift"], dtype=float)[..., order],
        hinge_angles={k: angles[..., i] for i, k in enumerate(kinds)},
    )


def _load_user_model(path: Path, schema: int) -> UserModelData:
    names = ["time", "aero/thrust", "aero/lambda_i"]
    names += _present(path, ["aero/hinge_angles", "aero/hinge_names"])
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
        hinge_angles=_user_model_hinges(d),
    )


def _user_model_hinges(d: Mapping[str, Any]) -> dict[str, np.ndarray]:
    if "aero/hinge_angles" not in d:
        return {}
    angles = np.asarray(d["aero/hinge_angles"], dtype=float)  # (n_t, n_bl, n_h)
    kinds = _hinge_names(d, "aero/hinge_names", angles.shape[-1])
    return {k: angles[..., i] for i, k in enumerate(kinds)}


def estimate_hinge_angles(x: np.ndarray, state_names: Sequence[str]) -> dict[str, np.ndarray]:
    """Hinge angles ``<kind>_angle`` of the estimated state, ``{kind: (n_t, n_bl)}``, rad.

    ``x`` : (n_t, n_bl, n_x); ``state_names`` names its last axis (a longer list, e.g. with
    the inputs appended, is fine: only names inside ``n_x`` count).
    """
    out: dict[str, np.ndarray] = {}
    for i, name in enumerate(list(state_names)[: x.shape[-1]]):
        if name.endswith("_angle") and "." not in name:
            out[name.removesuffix("_angle")] = np.asarray(x[..., i], dtype=float)
    return out


def estimate_angles(d: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Hinge angles of an estimate's datasets: ``hinge_angles`` (n_t, n_bl, n_h) named by the
    ``hinge`` coordinate when the artefact has them, else from ``x`` and ``state_names``;
    ``{}`` when neither is there (e.g. a summary store without ``x``)."""
    if "hinge_angles" in d and "hinge" in d:
        a = np.asarray(d["hinge_angles"], dtype=float)
        kinds = _strings(d["hinge"])
        if a.ndim == 3 and a.shape[-1] == len(kinds):
            return {k: a[..., i] for i, k in enumerate(kinds)}
    if "state_names" in d and "x" in d:
        return estimate_hinge_angles(np.asarray(d["x"]), _strings(d["state_names"]))
    return {}


def _n_used(extra: Mapping[str, object]) -> int | None:
    n = extra.get("n_measurements")
    return int(n) if isinstance(n, int | float) and not isinstance(n, bool) and n > 0 else None


def _warnings(extra: Mapping[str, object]) -> tuple[str, ...] | None:
    w = extra.get("warnings")
    if w is None:
        return None
    if isinstance(w, str):
        return (w,)
    if isinstance(w, list | tuple):
        return tuple(str(x) for x in w)
    return (str(w),)


def _load_estimate(path: Path, layout: str, schema: int,
                   extra: Mapping[str, object] | None = None) -> EstimateData:
    names = ["time", "p", "input_bodies", "channels/names", "channels/measured",
             "channels/estimated", "bodies/radius", "bodies/position_fixed",
             "bodies/velocity_fixed", "P_input", "nis", "innovations"]
    names += _present(path, ["channels/units", "state_names", "x", "hinge_angles", "hinge"])
    smoothed = bool((extra or {}).get("smoothed", False))
    sm_names = ["smoothed/p", "smoothed/bodies/position_fixed", "smoothed/bodies/velocity_fixed",
                "smoothed/P_input", "smoothed/hinge_angles"]
    d = read_datasets(path, "estimate", schema, names + (sm_names if smoothed else []),
                      layout=layout)
    angles = estimate_angles(d)
    filtered = None
    if smoothed:
        filtered = FilteredKinematics(
            p=np.asarray(d["p"], dtype=float),
            position_fixed=np.asarray(d["bodies/position_fixed"], dtype=float),
            velocity_fixed=np.asarray(d["bodies/velocity_fixed"], dtype=float),
            p_cov=np.asarray(d["P_input"], dtype=float), hinge_angles=angles)
        for key in ("p", "bodies/position_fixed", "bodies/velocity_fixed", "P_input",
                    "hinge_angles"):
            d[key] = d[f"smoothed/{key}"]
        angles = estimate_angles(d)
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
        p_cov=np.asarray(d["P_input"], dtype=float),
        nis=np.asarray(d["nis"], dtype=float),
        innovations=np.asarray(d["innovations"], dtype=float),
        channel_units=_strings(d["channels/units"]) if "channels/units" in d else None,
        hinge_angles=angles,
        warnings=_warnings(extra or {}),
        n_used=_n_used(extra or {}),
        smoothed=smoothed,
        filtered=filtered,
    )


def _load_lift(path: Path, layout: str, schema: int,
               extra: Mapping[str, object] | None = None) -> LiftData:
    names = ["stations/radius", "steady/lift", "steady/lift_std", "time", "lift", "lift_std",
             "thrust", "lambda_i"]
    names += _present(path, ["direct/p_std", "hinge", "band/hinge_angles",
                             "band/hinge_angles_std", "forward/inflow"])
    smoothed = (extra or {}).get("estimate") == "smoothed"
    f_names = ["filtered/steady/lift", "filtered/steady/lift_std", "filtered/lift",
               "filtered/lift_std", "filtered/thrust"]
    d = read_datasets(path, "reconstruct-lift", schema, names + (f_names if smoothed else []),
                      layout=layout)
    ramp = (extra or {}).get("aero_ramp")
    kappa = (extra or {}).get("nis_factor")
    opt = lambda k: np.asarray(d[k], dtype=float) if k in d else None  # noqa: E731
    filtered = None
    if smoothed:
        filtered = LiftData(
            layout=layout,
            station_radius=np.asarray(d["stations/radius"], dtype=float),
            steady_lift=np.asarray(d["filtered/steady/lift"], dtype=float),
            steady_lift_std=np.asarray(d["filtered/steady/lift_std"], dtype=float),
            time=np.asarray(d["time"], dtype=float),
            lift=np.asarray(d["filtered/lift"], dtype=float),
            lift_std=np.asarray(d["filtered/lift_std"], dtype=float),
            thrust=np.asarray(d["filtered/thrust"], dtype=float),
            lambda_i=np.asarray(d["lambda_i"], dtype=float),
            aero_ramp=None if ramp is None else float(ramp),  # type: ignore[arg-type]
        )
    return LiftData(
        layout=layout,
        station_radius=np.asarray(d["stations/radius"], dtype=float),
        steady_lift=np.asarray(d["steady/lift"], dtype=float),
        steady_lift_std=np.asarray(d["steady/lift_std"], dtype=float),
        time=np.asarray(d["time"], dtype=float),
        lift=np.asarray(d["lift"], dtype=float),
        lift_std=np.asarray(d["lift_std"], dtype=float),
        thrust=np.asarray(d["thrust"], dtype=float),
        lambda_i=np.asarray(d["lambda_i"], dtype=float),
        aero_ramp=None if ramp is None else float(ramp),  # type: ignore[arg-type]
        p_std=opt("direct/p_std"),
        hinge_names=_strings(d["hinge"]) if "hinge" in d else (),
        hinge_angles=opt("band/hinge_angles"),
        hinge_angles_std=opt("band/hinge_angles_std"),
        nis_factor=None if kappa is None else float(kappa),  # type: ignore[arg-type]
        estimate="smoothed" if smoothed else "filtered",
        filtered=filtered,
        forward="forward/inflow" in d,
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
        estimates[lay] = _load_estimate(ep, lay, sv["estimate"], prov[ep.name].extra)
        prov[lp.name] = read_provenance(lp, "reconstruct-lift", sv["reconstruct-lift"], layout=lay)
        lifts[lay] = _load_lift(lp, lay, sv["reconstruct-lift"], prov[lp.name].extra)
    return ReportInputs(reference, user_model, estimates, lifts, prov, lays)
