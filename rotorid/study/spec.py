"""The study file: a base config and the fields to vary, expanded into variants.

A study file (YAML, read by :func:`rotorid.config.read_yaml`) is validated by
:class:`StudyConfig` (``extra="forbid"``: a typo is an error naming the field), then
expanded by :func:`expand` into :class:`Variant` s: the Cartesian product of the ``grid``
values, times ``random.draws`` random draws (seeded: the same draws for every grid point,
common random numbers, so grid points are compared on the same noise). Each variant's
config is the base config with its dotted paths replaced, validated through the config's
own schema (:func:`rotorid.config.parse_config`) before anything runs; a bad value is
reported naming the variant and the field (:class:`StudyError`, exit status 2).

A variant is identified by the SHA-256 of its whole validated config (canonical JSON,
:func:`config_digest`): its work directory is ``variants/<digest[:16]>/`` under the study
folder, so a rerun finds finished variants and an added variant runs alone. Pure: no file
is written here.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from rotorid.config import (
    Config,
    ConfigError,
    load_config,
    parse_config,
    polar_path,
    read_yaml,
    resolve_config,
)

#: Longest study: variants expanded from one file.
MAX_VARIANTS = 1_000_000
#: Characters of the config digest that name a variant's work directory.
DIGEST_CHARS = 16


class StudyError(ConfigError):
    """An invalid study file or variant: ``(field, given value, reason)`` per problem."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class Draw(_Strict):
    """One random field: exactly one distribution.

    ``uniform: [low, high]``, ``log_uniform: [low, high]`` (both > 0),
    ``normal: [mean, std]``, ``relative_normal: s`` (the base value times ``1 + s N(0, 1)``:
    a model-parameter perturbation of relative standard deviation ``s``),
    ``integers: [low, high]`` (both included: noise seeds), ``choice: [a, b, ...]``.
    """

    uniform: list[float] | None = Field(default=None, min_length=2, max_length=2,
                                        description="[low, high).")
    log_uniform: list[float] | None = Field(
        default=None, min_length=2, max_length=2, description="[low, high), log-uniform, both > 0.")
    normal: list[float] | None = Field(default=None, min_length=2, max_length=2,
                                       description="[mean, std].")
    relative_normal: float | None = Field(
        default=None, ge=0, description="Relative std s: base value * (1 + s N(0,1)), -.")
    integers: list[int] | None = Field(default=None, min_length=2, max_length=2,
                                       description="[low, high], inclusive.")
    choice: list[Any] | None = Field(default=None, min_length=1, description="Values to pick.")

    @model_validator(mode="after")
    def _one(self) -> Draw:
        given = [k for k in type(self).model_fields if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one distribution of uniform, log_uniform, normal, "
                             f"relative_normal, integers, choice (given: {given or 'none'})")
        lo_hi = self.uniform or self.log_uniform or self.integers
        if lo_hi is not None and not lo_hi[0] <= lo_hi[1]:
            raise ValueError(f"low {lo_hi[0]} must not exceed high {lo_hi[1]}")
        if self.log_uniform is not None and self.log_uniform[0] <= 0:
            raise ValueError("log_uniform bounds must be > 0")
        if self.normal is not None and self.normal[1] < 0:
            raise ValueError("normal std must be >= 0")
        return self

    def sample(self, rng: np.random.Generator, base: Any, where: str) -> Any:
        """One value (a plain float, int or the chosen item)."""
        if self.uniform is not None:
            lo, hi = self.uniform
            return float(rng.uniform(lo, hi))
        if self.log_uniform is not None:
            lo, hi = self.log_uniform
            return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
        if self.normal is not None:
            mean, std = self.normal
            return float(rng.normal(mean, std))
        if self.integers is not None:
            return int(rng.integers(self.integers[0], self.integers[1], endpoint=True))
        if self.choice is not None:
            return copy.deepcopy(self.choice[int(rng.integers(len(self.choice)))])
        if isinstance(base, bool) or not isinstance(base, int | float):
            raise StudyError(where, [(where, _short(base),
                                      "relative_normal needs a number in the base config")])
        return float(base) * (1.0 + float(self.relative_normal or 0.0) * float(rng.normal()))


class RandomConfig(_Strict):
    draws: int = Field(ge=1, le=MAX_VARIANTS, description="Random draws (per grid point), -.")
    seed: int = Field(ge=0, description="Seed of the study's generator, -.")
    fields: dict[str, Draw] = Field(min_length=1, description="Dotted config path: draw.")


class StudyConfig(_Strict):
    """A study file."""

    base: str = Field(description="Base config: a file (relative to the study file) or a "
                                  "shipped config's name (smoke, paper).")
    layouts: list[str] | None = Field(
        default=None, min_length=1,
        description="Layouts to estimate in every variant (default: all of the config).")
    set: dict[str, Any] = Field(
        default_factory=dict,
        description="Dotted config path: value, applied to the base config for every variant "
                    "(e.g. a shorter simulation.duration); not a varied field.")
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] = Field(
        default_factory=dict, description="Dotted config path: values; every combination.")
    random: RandomConfig | None = Field(default=None, description="Random draws.")

    @model_validator(mode="after")
    def _something(self) -> StudyConfig:
        varied = set(self.grid) | set(self.random.fields if self.random else ())
        fixed = sorted(varied & set(self.set))
        if fixed:
            raise ValueError(f"{fixed[0]} is both set and varied")
        if self.random is not None:
            both = sorted(set(self.grid) & set(self.random.fields))
            if both:
                raise ValueError(f"{both[0]} is both in grid and in random.fields")
        return self


@dataclass(frozen=True)
class Variant:
    """One run of the pipeline.

    Attributes
    ----------
    index : int
        Position in the study (grid-major, then draw).
    values : dict
        ``{dotted path: value}`` of the varied fields (JSON values).
    config : Config
        The validated config.
    digest : str
        :func:`config_digest` of ``config`` (its work directory's name is the first
        :data:`DIGEST_CHARS`).
    draw : int
        Random draw number (0 without ``random``); variants of one grid point differ by it.
    """

    index: int
    values: dict[str, Any]
    config: Config
    digest: str
    draw: int = 0

    @property
    def name(self) -> str:
        """The work directory's name."""
        return self.digest[:DIGEST_CHARS]


@dataclass(frozen=True)
class Study:
    """A validated, expanded study."""

    path: Path
    spec: StudyConfig
    base_path: Path
    base: Config
    variants: tuple[Variant, ...]

    @property
    def varied(self) -> tuple[str, ...]:
        """Dotted paths varied, grid first then random, in file order."""
        rnd = tuple(self.spec.random.fields) if self.spec.random else ()
        return tuple(self.spec.grid) + rnd

    @property
    def layouts(self) -> list[str]:
        """Layouts estimated in every variant."""
        return list(self.spec.layouts or self.base.sensors.layouts)


def _short(value: Any) -> str:
    text = json.dumps(value, default=str) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def config_digest(config: Config) -> str:
    """SHA-256 of a validated config's values (canonical JSON, every default filled in)."""
    blob = json.dumps(config.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def get_path(data: Any, dotted: str) -> Any:
    """The value at ``a.b.0.c`` (list items by index); KeyError if absent."""
    node = data
    for part in dotted.split("."):
        if isinstance(node, list):
            node = node[int(part)] if part.isdigit() and int(part) < len(node) else _missing(part)
        elif isinstance(node, dict):
            node = node[part] if part in node else _missing(part)
        else:
            _missing(part)
    return node


def _missing(part: str) -> Any:
    raise KeyError(part)


def set_path(data: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``a.b.0.c`` in nested dicts and lists in place (missing mappings are created, so
    that the config's schema, not this function, names an unknown key).

    Raises
    ------
    ValueError
        If the path runs through a value that is neither a mapping nor a list, or a list
        index is not an integer in range.
    """
    parts = dotted.split(".")
    if any(not p for p in parts):
        raise ValueError("an empty part in the dotted path")
    node: Any = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ValueError(f"{where}: a list of {len(node)} items needs an index "
                                 f"0 ... {len(node) - 1}")
            if last:
                node[int(part)] = copy.deepcopy(value)
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = copy.deepcopy(value)
            else:
                if node.get(part) is None:
                    node[part] = {}
                node = node[part]
        else:
            raise ValueError(f"{'.'.join(parts[:i])} is a value ({_short(node)}), not a "
                             "mapping: the path cannot go further")


def base_dump(config: Config) -> dict[str, Any]:
    """The base config as JSON data, every default filled in; a relative polar file made
    absolute (variants are validated away from the base config's folder)."""
    dump = config.model_dump(mode="json")
    polar = polar_path(config)
    if polar is not None:
        dump["aero"]["polar_file"] = str(polar.resolve())
    return dump


def _grid_points(grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grid.values())]


def _draws(spec: StudyConfig, dump: dict[str, Any]) -> list[dict[str, Any]]:
    if spec.random is None:
        return [{}]
    rng = np.random.default_rng(spec.random.seed)
    out = []
    for _ in range(spec.random.draws):
        one: dict[str, Any] = {}
        for path, draw in spec.random.fields.items():
            where = f"random.fields.{path}"
            try:
                base = get_path(dump, path)
            except KeyError:
                base = None
            one[path] = draw.sample(rng, base, where)
        out.append(one)
    return out


def _study_problems(exc: ValidationError) -> list[tuple[str, str, str]]:
    problems = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"]) or "<root>"
        reason = err["msg"].removeprefix("Value error, ")
        value = err.get("input")
        if err["type"] == "extra_forbidden":
            reason = "unknown key (typo?)"
        elif err["type"] == "missing":
            value, reason = "(missing)", "a required field is missing"
        problems.append((loc, _short(value), reason))
    return problems


def parse_study(data: Any, path: str | Path) -> StudyConfig:
    """Validate a study file's data.

    Raises
    ------
    StudyError
        Naming every offending field.
    """
    if not isinstance(data, dict):
        raise StudyError(path, [("<root>", _short(data), "a study file must be a YAML mapping")])
    try:
        return StudyConfig.model_validate(data)
    except ValidationError as exc:
        raise StudyError(path, _study_problems(exc)) from None


def _count(spec: StudyConfig) -> int:
    n = math.prod(len(v) for v in spec.grid.values())
    return n * (spec.random.draws if spec.random else 1)


def expand(spec: StudyConfig, base: Config, path: str | Path = "<study>") -> tuple[Variant, ...]:
    """Every variant of the study, each config validated.

    Raises
    ------
    StudyError
        Naming each failing variant (index and varied values) and field, with the value
        and the reason (up to 20 problems; every variant is checked).
    """
    n = _count(spec)
    if n > MAX_VARIANTS:
        raise StudyError(path, [("grid", str(n), f"more than {MAX_VARIANTS} variants")])
    dump = base_dump(base)
    # The study draws its own figures: a variant's report writes metrics.json alone
    # (its figures cost more than the stages on a short run) unless the study says so.
    dump["report"]["figures"] = False
    for k, v in spec.set.items():
        try:
            set_path(dump, k, v)
        except ValueError as exc:
            raise StudyError(path, [(f"set.{k}", _short(v), str(exc))]) from None
    try:
        with_set = parse_config(copy.deepcopy(dump), f"{path} (base with set)")
    except ConfigError as err:
        raise StudyError(path, [(f"set: {loc}", value, reason)
                                for loc, value, reason in err.problems]) from None
    lays = spec.layouts or []
    for i, lay in enumerate(lays):
        # a layout the study's set adds (sensors.layouts.<name>) counts
        if lay not in with_set.sensors.layouts:
            raise StudyError(path, [(f"layouts.{i}", _short(lay), "no such layout in the base "
                                     f"config (it has {', '.join(with_set.sensors.layouts)})")])
    draws = _draws(spec, dump)
    variants: list[Variant | None] = []  # None: an invalid variant (keeps the indices)
    problems: list[tuple[str, str, str]] = []
    for point, (j, draw) in itertools.product(_grid_points(spec.grid), enumerate(draws)):
        values = {**point, **draw}
        index = len(variants)
        label = f"variant {index} ({', '.join(f'{k}={_short(v)}' for k, v in values.items())})"
        data = copy.deepcopy(dump)
        bad = False
        for k, v in values.items():
            try:
                set_path(data, k, v)
            except ValueError as exc:
                problems.append((f"{label}: {k}", _short(v), str(exc)))
                bad = True
        if not bad:
            try:
                cfg = parse_config(data, label)
            except ConfigError as err:
                problems += [(f"{label}: {loc}", value, reason)
                             for loc, value, reason in err.problems]
                bad = True
        if bad:
            variants.append(None)
            continue
        if lays:
            for lay in lays:
                if lay not in cfg.sensors.layouts:
                    problems.append((f"{label}: sensors.layouts", _short(lay),
                                     f"the study's layout {lay!r} is not in this variant"))
        variants.append(Variant(index, values, cfg, config_digest(cfg), draw=j))
    if problems:
        shown = problems[:20]
        if len(problems) > 20:
            shown.append(("...", "", f"and {len(problems) - 20} more problems"))
        raise StudyError(path, shown)
    return tuple(v for v in variants if v is not None)


def load_study(path: str | Path) -> Study:
    """Read, validate and expand a study file.

    ``base`` resolves against the study file's folder, then as a shipped config's name.

    Raises
    ------
    StudyError
        An invalid study file or variant (the config's own errors for the base config).
    """
    path = Path(path)
    spec = parse_study(read_yaml(path), path)
    local = path.parent / spec.base
    base_path = local if local.is_file() else resolve_config(spec.base)
    base = load_config(base_path)
    return Study(path, spec, base_path, base, expand(spec, base, path))


_UNIT = re.compile(r"^(?:-|[A-Za-z0-9/^]{1,8}(?: [A-Za-z0-9/^]{1,8}){0,3})$")


def _model_in(annotation: Any) -> Any:
    """The pydantic model inside ``X``, ``X | None``, ``list[X]``, ``dict[str, X]``."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def field_info(dotted: str) -> tuple[str | None, str | None]:
    """The config schema's description of a dotted field and the unit it names.

    Returns ``(description, UDUNITS unit)``; the unit is read from the description's
    ``", <unit>."`` convention (``-`` is ``1``), None where it names none (or the path is
    inside a list or mapping of values).
    """
    model: Any = Config
    info = None
    for part in dotted.split("."):
        if model is None:
            return None, None
        if part.isdigit() or part not in getattr(model, "model_fields", {}):
            if info is not None and typing.get_origin(info.annotation) in (list, dict):
                continue  # an item of a list / a key of a mapping: the model stays
            return None, None
        info = model.model_fields[part]
        model = _model_in(info.annotation)
    if info is None or not info.description:
        return None, None
    bare = re.sub(r"\([^()]*\)", "", info.description)  # "(60 rpm = 2 pi rad/s)"
    unit = bare.rsplit(",", 1)[-1].strip().rstrip(".").strip() if "," in bare else ""
    if not _UNIT.match(unit):
        return info.description, None
    return info.description, ("1" if unit == "-" else unit)
