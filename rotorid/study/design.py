"""The design file of ``rotorid design-sensors``: a base config and the candidate sensors.

A design file (YAML, read by :func:`rotorid.config.read_yaml`, validated by
:class:`DesignConfig`: ``extra="forbid"``, a bad value is an error naming the field, exit
status 2) names

- ``base``: the config whose rotor, user model, filter tuning and noise the design uses
  (a file relative to the design file, or a shipped config's name);
- ``candidates``: groups of ``quantity x directions x stations``, stations as ``radii``
  (m, strain, bending moment, acceleration) or ``bodies`` (position, velocity, with a
  ``frame``);
- ``k``: the layout sizes to design, the ``criterion`` and the optional ``swap`` pass;
- ``verify``: the Monte Carlo check on Dask (noise-seed draws of the whole pipeline
  through the study engine, :mod:`rotorid.study`), with the base config's layouts to
  compare against (e.g. the seed's Tables 2 and 3).

:func:`verify_study` turns the designed layouts into a :class:`rotorid.study.spec.Study`
of the existing engine: no second pipeline. Pure apart from reading the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from rotorid.config import (
    Config,
    ConfigError,
    load_config,
    read_yaml,
    resolve_config,
    to_problem,
)
from rotorid.study.spec import (
    Draw,
    RandomConfig,
    Study,
    StudyConfig,
    StudyError,
    _study_problems,
    expand,
)

#: Name of the candidates' layout when the base config validates them.
CANDIDATES = "design_candidates"
#: Most candidates a design may list (each greedy step scores every remaining one).
MAX_CANDIDATES = 400


class DesignError(StudyError):
    """An invalid design file: ``(field, given value, reason)`` per problem."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class CandidateGroup(_Strict):
    """``quantity`` x ``directions`` x (``radii`` or ``bodies``)."""

    quantity: Literal["position", "velocity", "strain", "bending_moment", "acceleration"] = Field(
        description="Measured quantity (as a config's sensors).")
    directions: list[Literal["x", "y", "z", "flap", "lag", "spanwise", "chordwise",
                             "normal"]] = Field(min_length=1, description="Directions, -.")
    radii: list[float] | None = Field(
        default=None, min_length=1,
        description="Radial stations from the hub centre, m (strain, bending_moment, "
                    "acceleration).")
    bodies: list[str] | None = Field(default=None, min_length=1,
                                     description="Bodies elem1 ... (position, velocity).")
    frame: Literal["fixed", "rotating"] | None = Field(
        default=None, description="Axes of position and velocity sensors (default rotating).")

    @model_validator(mode="after")
    def _stations(self) -> CandidateGroup:
        kinematic = self.quantity in ("position", "velocity")
        if kinematic and self.bodies is None:
            raise ValueError(f"a {self.quantity} group needs bodies (elem1 ...)")
        if not kinematic and self.radii is None:
            raise ValueError(f"a {self.quantity} group needs radii, m")
        if kinematic and self.radii is not None:
            raise ValueError(f"a {self.quantity} group sits at bodies, not radii")
        if not kinematic and (self.bodies is not None or self.frame is not None):
            raise ValueError(f"a {self.quantity} group sits at radii in the section's axes "
                             "(no bodies, no frame)")
        if kinematic and (self.frame or "rotating") == "fixed":
            bad = [d for d in self.directions if d in ("x", "y")]
            if bad:
                raise ValueError(f"fixed-frame {bad[0]} {self.quantity} makes the hover problem "
                                 "periodic (the criterion needs a steady one): use frame: "
                                 "rotating, or fixed z")
        return self

    def sensors(self) -> list[dict[str, Any]]:
        """The group's sensors as config entries (``sensors.layouts`` items)."""
        out: list[dict[str, Any]] = []
        for d in self.directions:
            if self.bodies is not None:
                out += [{"body": b, "quantity": self.quantity, "direction": d,
                         "frame": self.frame or "rotating"} for b in self.bodies]
            else:
                out += [{"quantity": self.quantity, "direction": d, "radius": float(r)}
                        for r in self.radii or ()]
        return out


class VerifyConfig(_Strict):
    """The Monte Carlo check of the designed layouts."""

    draws: int = Field(default=8, ge=1, le=100_000, description="Noise seeds per layout, -.")
    seed: int = Field(default=0, ge=0, description="Seed of the noise-seed draws, -.")
    compare: list[str] = Field(default_factory=list,
                               description="Base-config layouts run alongside (e.g. table2).")
    set: dict[str, Any] = Field(
        default_factory=dict,
        description="Dotted config path: value for every variant (a shorter "
                    "simulation.duration); as a study's set.")


class DesignConfig(_Strict):
    """A design file."""

    base: str = Field(description="Base config: a file (relative to the design file) or a "
                                  "shipped config's name.")
    candidates: list[CandidateGroup] = Field(min_length=1, description="Candidate groups.")
    k: list[int] = Field(min_length=1, description="Layout sizes to design, -.")
    criterion: Literal["logdet", "trace"] = Field(
        default="logdet", description="logdet (D-optimal) or trace (A-optimal) of the "
                                      "inputs' steady filtered covariance, -.")
    swap: bool = Field(default=True, description="Swap pass after greedy, -.")
    inputs_N: list[float] | None = Field(
        default=None, description="Inputs held in the steady hover state, N (default: the "
                                  "rigid-rotor blade-element lift, per input body).")
    verify: VerifyConfig | None = Field(default_factory=VerifyConfig,
                                        description="Monte Carlo check (null: none).")

    @model_validator(mode="after")
    def _sizes(self) -> DesignConfig:
        if any(k < 1 for k in self.k) or len(set(self.k)) != len(self.k):
            raise ValueError(f"k must list distinct sizes >= 1 (given {self.k})")
        return self


def parse_design(data: Any, path: str | Path) -> DesignConfig:
    """Validate a design file's data (:class:`DesignError` naming each field)."""
    if not isinstance(data, dict):
        raise DesignError(path, [("<root>", repr(data)[:60], "a design file must be a mapping")])
    try:
        return DesignConfig.model_validate(data)
    except ValidationError as exc:
        raise DesignError(path, _study_problems(exc)) from None


def candidate_entries(design: DesignConfig, base: Config,
                      path: str | Path = "<design>") -> list[dict[str, Any]]:
    """Every candidate, validated as a config's sensor on the base config's blade.

    Raises
    ------
    DesignError
        A duplicate, more than :data:`MAX_CANDIDATES`, or a sensor the base config refuses
        (a station off the blade, an unknown body), naming ``candidates.<i>``.
    """
    entries: list[dict[str, Any]] = []
    where: list[str] = []
    for i, g in enumerate(design.candidates):
        for e in g.sensors():
            entries.append(e)
            where.append(f"candidates.{i}")
    if len(entries) > MAX_CANDIDATES:
        raise DesignError(path, [("candidates", str(len(entries)),
                                  f"more than {MAX_CANDIDATES} candidates")])
    if max(design.k) > len(entries):
        raise DesignError(path, [("k", str(max(design.k)),
                                  f"more sensors than the {len(entries)} candidates")])
    seen: dict[tuple, str] = {}
    for e, w in zip(entries, where, strict=True):
        key = tuple(sorted(e.items()))
        if key in seen:
            raise DesignError(path, [(w, str(e), f"the same candidate as in {seen[key]}")])
        seen[key] = w
    # the base config validates each candidate (bodies, stations on the blade)
    data = base.model_dump(mode="json")
    data["sensors"]["layouts"][CANDIDATES] = entries
    from rotorid.config import parse_config

    try:
        parse_config(data, f"{path} (candidates on {base.rotor.radius} m rotor)")
    except ConfigError as err:
        probs = []
        for loc, value, reason in err.problems:
            parts = loc.split(".")
            if parts[:3] == ["sensors", "layouts", CANDIDATES] and len(parts) > 3:
                j = int(parts[3])
                loc = f"{where[j]} ({entries[j]})"
            probs.append((loc, value, reason))
        raise DesignError(path, probs) from None
    return entries


def load_design(path: str | Path) -> tuple[DesignConfig, Path, Config, list[dict[str, Any]]]:
    """Read and validate a design file: ``(design, base path, base config, candidates)``."""
    path = Path(path)
    design = parse_design(read_yaml(path), path)
    local = path.parent / design.base
    base_path = local if local.is_file() else resolve_config(design.base)
    base = load_config(base_path)
    pb = to_problem(base)
    from rotorid.spec import forward_flight_features

    # the criterion is the steady hover problem's (time-invariant in the rotating frame)
    for field, value in forward_flight_features(pb.rotor, pb.aero):
        raise DesignError(path, [(f"base: {field}", value, "design-sensors linearises about "
                                  "the steady hover state: a hover base config is needed")])
    if getattr(pb.filter, "input_model", "random_walk") != "random_walk":
        raise DesignError(path, [("base: filter.input_model", pb.filter.input_model,
                                  "the criterion is for random-walk inputs")])
    if design.inputs_N is not None and len(design.inputs_N) != len(pb.filter.unknown_inputs):
        raise DesignError(path, [("inputs_N", str(design.inputs_N),
                                  f"one value per unknown input "
                                  f"({', '.join(pb.filter.unknown_inputs)})")])
    if design.verify is not None:
        for i, lay in enumerate(design.verify.compare):
            if lay not in base.sensors.layouts:
                raise DesignError(path, [(f"verify.compare.{i}", lay, "no such layout in "
                                          f"the base config ({', '.join(base.sensors.layouts)})")])
    return design, base_path, base, candidate_entries(design, base, path)


def layout_name(k: int) -> str:
    """Name of the designed ``k``-sensor layout."""
    return f"design_k{k}"


def verify_study(design: DesignConfig, base_path: Path, base: Config,
                 layouts: dict[str, list[dict[str, Any]]], study_path: Path) -> Study:
    """The Monte Carlo check as a study of the existing engine.

    The base config with the designed ``layouts`` added (``set: sensors.layouts.<name>``)
    and the verify section's ``set``; ``verify.draws`` noise seeds (``noise.seed`` drawn
    from ``verify.seed``), every variant estimating the designed layouts and the compared
    ones on the same noise.
    """
    assert design.verify is not None
    v = design.verify
    setv: dict[str, Any] = {f"sensors.layouts.{n}": s for n, s in layouts.items()}
    setv.update(v.set)
    spec = StudyConfig(
        base=str(base_path.resolve()),
        layouts=[*layouts, *v.compare],
        set=setv,
        random=RandomConfig(draws=v.draws, seed=v.seed,
                            fields={"noise.seed": Draw(integers=[0, 2**31 - 1])}),
    )
    return Study(study_path, spec, base_path, base, expand(spec, base, study_path))
