"""YAML configuration: pydantic v2 models at the boundary, frozen specs inside.

A config file is read with ``yaml.safe_load``, validated by :class:`Config`
(``extra="forbid"`` everywhere so a typo is an error, physical ranges enforced, SI units
named in every field description) and converted by :func:`to_problem` into the plain
frozen dataclasses of :mod:`rotorid.spec` that the numerical core receives.

Errors are collected into :class:`ConfigError`, which carries one
``(dotted path, given value, reason)`` triple per offending field; the CLI renders them and
exits with status 2 without writing anything.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from rotorid import spec

# ----------------------------------------------------------------------------- errors


class ConfigError(Exception):
    """An invalid or unreadable config.

    Attributes
    ----------
    path : str
        The file.
    problems : list of (str, str, str)
        ``(dotted field path, given value, reason)`` per offending field.
    """

    def __init__(self, path: str | Path, problems: list[tuple[str, str, str]]):
        self.path = str(path)
        self.problems = problems
        lines = "; ".join(f"{loc}: {reason} (given: {value})" for loc, value, reason in problems)
        super().__init__(f"invalid config {self.path}: {lines}")


# ----------------------------------------------------------------------------- models


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class HingeConfig(_Section):
    kind: Literal["lag", "flap", "pitch"] = Field(description="Hinge type (lag, flap, pitch).")
    offset: float = Field(gt=0, description="Distance of the hinge from the hub centre, m.")
    damping: float = Field(
        default=0.0, ge=0, description="Linear viscous damper on the hinge rotation, N m s/rad."
    )


class RotorConfig(_Section):
    n_blades: int = Field(default=2, ge=1, le=12, description="Number of blades, -.")
    radius: float = Field(gt=0, description="Rotor radius R (hub centre to tip), m.")
    hinges: list[HingeConfig] = Field(
        description="Root hinges in order from the hub outwards (strictly increasing offset), m."
    )

    @model_validator(mode="after")
    def _hinges_ordered(self) -> RotorConfig:
        offsets = [h.offset for h in self.hinges]
        if any(b <= a for a, b in zip(offsets, offsets[1:], strict=False)):
            raise _FieldError(("hinges",), offsets, "hinge offsets must strictly increase from the hub")
        kinds = [h.kind for h in self.hinges]
        if len(set(kinds)) != len(kinds):
            raise _FieldError(("hinges",), kinds, "each hinge kind may appear once")
        if offsets and offsets[-1] >= self.radius:
            raise _FieldError(
                ("hinges",), offsets, f"hinge offsets must lie inside the radius {self.radius} m"
            )
        return self


class DistributionConfig(_Section):
    span: list[float] = Field(
        description="Spanwise stations from the blade root, m (first 0, last = blade length)."
    )
    mass_per_length: list[float] | None = Field(default=None, description="Mass per length, kg/m.")
    chord: list[float] | None = Field(default=None, description="Chord, m.")
    EA: list[float] | None = Field(default=None, description="Axial stiffness, N.")
    EIyy: list[float] | None = Field(default=None, description="Flap bending stiffness, N m^2.")
    EIzz: list[float] | None = Field(default=None, description="Lag bending stiffness, N m^2.")
    GJ: list[float] | None = Field(default=None, description="Torsional stiffness, N m^2.")

    @model_validator(mode="after")
    def _consistent(self) -> DistributionConfig:
        s = self.span
        if len(s) < 2 or any(b <= a for a, b in zip(s, s[1:], strict=False)) or s[0] != 0.0:
            raise ValueError("span must start at 0 and strictly increase, with at least 2 values")
        for name in ("mass_per_length", "chord", "EA", "EIyy", "EIzz", "GJ"):
            vals = getattr(self, name)
            if vals is None:
                continue
            if len(vals) != len(s):
                raise ValueError(f"{name} has {len(vals)} values but span has {len(s)}")
            if any(v <= 0 for v in vals):
                raise ValueError(f"{name} values must all be > 0")
        return self


class BladeConfig(_Section):
    mass: float = Field(gt=0, description="Total blade mass, kg.")
    chord: float = Field(gt=0, description="Chord, m.")
    length: float = Field(gt=0, description="Blade length from the root (pitch bearing) to tip, m.")
    EA: float = Field(gt=0, description="Axial stiffness, N.")
    EIyy: float = Field(gt=0, description="Flap bending stiffness (about the chord line), N m^2.")
    EIzz: float = Field(gt=0, description="Lag bending stiffness, N m^2.")
    GJ: float = Field(gt=0, description="Torsional stiffness, N m^2/rad.")
    GA: float | None = Field(
        default=None,
        gt=0,
        description="Shear stiffness (both directions), N; default EA * 5/6 / 2.6 "
        "(isotropic material, nu = 0.3, rectangular-section shear factor).",
    )
    torsional_inertia_per_length: float | None = Field(
        default=None,
        gt=0,
        description="Section mass moment of inertia about the span axis per length, kg m; "
        "default thin strip m' c^2 / 12.",
    )
    distribution: DistributionConfig | None = Field(
        default=None, description="Optional tabulated spanwise distributions (override uniform)."
    )

    @model_validator(mode="after")
    def _distribution_spans_blade(self) -> BladeConfig:
        d = self.distribution
        if d is not None and not math.isclose(d.span[-1], self.length, rel_tol=1e-9):
            raise ValueError(
                f"distribution.span must end at the blade length {self.length} m, got {d.span[-1]}"
            )
        return self


class FlightConfig(_Section):
    rotor_speed_rpm: float = Field(gt=0, description="Rotor speed, rev/min (60 rpm = 2 pi rad/s).")
    collective_deg: float = Field(ge=-20, le=20, description="Collective pitch theta, deg.")
    gravity: float = Field(default=9.81, ge=0, description="Gravity magnitude along -z, m/s^2.")
    air_density: float = Field(default=1.225, gt=0, le=2.0, description="Air density, kg/m^3.")
    advance_ratio: float = Field(
        default=0.0, ge=0.0, le=0.0, description="Advance ratio mu, - (only hover, 0, is modelled)."
    )


class InflowConfig(_Section):
    model: Literal["uniform"] = Field(default="uniform", description="Inflow model.")
    tolerance: float = Field(
        default=1e-12, gt=0, lt=1e-3, description="Newton tolerance on lambda_i, -."
    )
    max_iterations: int = Field(default=50, ge=1, le=1000, description="Newton iteration cap, -.")
    time_constant: float = Field(
        default=0.0, ge=0, description="First-order lag on lambda_i (0: none), s."
    )


class AeroConfig(_Section):
    lift_model: Literal["linear", "polar"] = Field(
        default="linear", description="C_L = a alpha (linear, seed) or tabulated polar."
    )
    lift_slope: float = Field(default=5.73, gt=0, le=10, description="Lift slope a, 1/rad.")
    drag_model: Literal["constant", "polar"] = Field(
        default="constant", description="Constant profile drag or the polar's C_D."
    )
    drag_coefficient: float = Field(
        default=0.0, ge=0, le=0.5, description="Constant profile drag C_D0, -."
    )
    polar_file: str | None = Field(
        default=None,
        description="Polar CSV (alpha deg, C_L, C_D); relative paths from the repository root.",
    )
    inflow: InflowConfig = Field(default_factory=InflowConfig, description="Uniform inflow.")

    @model_validator(mode="after")
    def _polar_needed(self) -> AeroConfig:
        if "polar" in (self.lift_model, self.drag_model) and not self.polar_file:
            raise ValueError("lift_model or drag_model 'polar' needs polar_file")
        return self


class ReferenceConfig(_Section):
    engine: Literal["exudyn"] = Field(default="exudyn", description="Reference engine.")
    nodes_per_blade: int = Field(default=5, ge=2, le=65, description="Beam nodes per blade, -.")
    aero_gauss_points: int = Field(
        default=4, ge=1, le=10, description="Aero Gauss points per beam element, -."
    )
    spectral_radius: float = Field(
        default=0.8, ge=0, le=1, description="Generalized-alpha spectral radius, -."
    )
    prestressed_start: bool = Field(
        default=False,
        description="Start the blades stretched by their centrifugal load (no spin-up axial "
        "vibration for strain gauges and spanwise accelerometers; docs/sensors.md).",
    )


class UserModelConfig(_Section):
    bodies_per_blade: int = Field(default=4, ge=2, le=64, description="Rigid bodies N_b, -.")
    bdf_order: Literal[1, 2] = Field(default=1, description="BDF order (1 as the seed), -.")
    structural_damping: float = Field(
        default=1e-4, ge=0, le=1, description="Stiffness-proportional damping beta (D = beta K), s."
    )
    newton_tolerance: float = Field(
        default=1e-10, gt=0, lt=1e-2,
        description="Newton tolerance on the step max |dz_i| / (1 + |z_i|), -; the filter's "
        "step Jacobians F, G are exact to about 100 x this (relative).",
    )
    newton_max_iterations: int = Field(default=20, ge=1, le=200, description="Newton cap, -.")
    corotating_bdf: bool = Field(
        default=True,
        description="BDF on hub-rotating components (exact for rigid rotation); false = "
        "the seed's plain fixed-frame BDF, which damps the rotation numerically.",
    )


class SimulationConfig(_Section):
    dt: float = Field(gt=0, le=0.1, description="Time step, s.")
    duration: float = Field(gt=0, description="Simulated time, s.")
    gravity_ramp: float = Field(default=1.0, ge=0, description="Gravity C1 ramp time, s.")
    aero_ramp: float = Field(default=1.0, ge=0, description="Aerodynamic load C1 ramp time, s.")

    @model_validator(mode="after")
    def _duration(self) -> SimulationConfig:
        if self.duration <= max(self.gravity_ramp, self.aero_ramp):
            raise _FieldError(
                ("duration",),
                self.duration,
                f"must exceed the ramp times (gravity {self.gravity_ramp} s, "
                f"aero {self.aero_ramp} s)",
            )
        if self.duration < 2 * self.dt:
            raise _FieldError(("duration",), self.duration, "must cover at least two time steps")
        return self


_STATION_DIRECTIONS = {
    "strain": ("flap", "lag"),
    "bending_moment": ("flap", "lag"),
    "acceleration": ("spanwise", "chordwise", "normal"),
}


class SensorConfig(_Section):
    body: str | None = Field(
        default=None, pattern=r"^elem[1-9][0-9]*$",
        description="Body name elem1 ... elemN_b (position and velocity sensors only).",
    )
    quantity: Literal["position", "velocity", "strain", "bending_moment", "acceleration"] = Field(
        description="Measured quantity: position (m), velocity (m/s) of a body centre; surface "
        "strain (-), bending moment (N m) or specific force (acceleration minus gravity, m/s^2) "
        "at a radial station."
    )
    direction: Literal["x", "y", "z", "flap", "lag", "spanwise", "chordwise", "normal"] = Field(
        description="x|y|z (position, velocity); flap|lag (strain, bending_moment); "
        "spanwise|chordwise|normal (acceleration, the blade's local section axes)."
    )
    frame: Literal["fixed", "rotating", "local"] | None = Field(
        default=None,
        description="fixed (inertial, default) or rotating (hub) axes for position and "
        "velocity; local (the default and only choice) for the station quantities.",
    )
    radius: float | None = Field(
        default=None, gt=0,
        description="Radial station from the hub centre, m (strain, bending_moment, "
        "acceleration; between the blade root and the tip).",
    )
    gauge_offset: float | None = Field(
        default=None, gt=0,
        description="Strain gauge distance from the neutral axis, m (strain only; default half "
        "the section thickness, 0.06 chord for a NACA0012).",
    )

    @model_validator(mode="after")
    def _consistent(self) -> SensorConfig:
        q = self.quantity
        if q in ("position", "velocity"):
            if self.body is None:
                raise _FieldError(("body",), None, f"this {q} sensor needs a body (elem1 ... elemN_b)")
            for name in ("radius", "gauge_offset"):
                if getattr(self, name) is not None:
                    raise _FieldError(
                        (name,), getattr(self, name), f"this {q} sensor sits at a body centre; "
                        f"{name} is for strain, bending_moment and acceleration sensors"
                    )
            if self.direction not in ("x", "y", "z"):
                raise _FieldError(("direction",), self.direction, f"this {q} sensor needs x, y or z")
            if self.frame == "local":
                raise _FieldError(("frame",), self.frame, f"this {q} sensor is fixed or rotating")
            return self
        if self.body is not None:
            raise _FieldError(
                ("body",), self.body, f"this {q} sensor sits at a radius (radius: m), not on a body"
            )
        if self.radius is None:
            raise _FieldError(("radius",), None, f"this {q} sensor needs its radial station, m")
        allowed = _STATION_DIRECTIONS[q]
        if self.direction not in allowed:
            raise _FieldError(
                ("direction",), self.direction, f"this {q} sensor needs one of {', '.join(allowed)}"
            )
        if self.frame not in (None, "local"):
            raise _FieldError(("frame",), self.frame, f"this {q} sensor is in the blade's local axes")
        if self.gauge_offset is not None and q != "strain":
            raise _FieldError(("gauge_offset",), self.gauge_offset, "only strain sensors have it")
        return self


class SensorsConfig(_Section):
    layouts: dict[str, list[SensorConfig]] = Field(
        description="Named sensor layouts (replicated on every blade)."
    )

    @model_validator(mode="after")
    def _non_empty(self) -> SensorsConfig:
        for name, sensors in self.layouts.items():
            if not sensors:
                raise ValueError(f"layout {name!r} has no sensors")
        return self


class NoiseConfig(_Section):
    position_std: float = Field(gt=0, description="Position noise standard deviation, m.")
    velocity_std: float = Field(gt=0, description="Velocity noise standard deviation, m/s.")
    strain_std: float = Field(
        default=1e-6, gt=0, description="Strain noise standard deviation, - (1e-6: 1 microstrain)."
    )
    moment_std: float = Field(
        default=10.0, gt=0, description="Bending-moment noise standard deviation, N m."
    )
    acceleration_std: float = Field(
        default=0.5, gt=0, description="Accelerometer noise standard deviation, m/s^2."
    )
    seed: int = Field(default=20201, ge=0, description="Seed of the noise generator, -.")


class FilterConfig(_Section):
    unknown_inputs: list[str] = Field(
        default=["elem3", "elem4"], description="Bodies whose lift force is estimated."
    )
    q_position: float = Field(
        default=1e-12, ge=0,
        description="Q per step, position-level states: m^2 (rad^2 for hinge angles, "
        "-^2 for Euler parameters and multipliers).",
    )
    q_velocity: float = Field(
        default=1e-6, ge=0,
        description="Q per step, velocity-level states: m^2/s^2 (rad^2/s^2 for angular rates).",
    )
    q_input: float = Field(default=1.0, gt=0, description="Q, input random walk, N^2.")
    r_scale: float = Field(default=1.0, gt=0, description="R = r_scale * noise variance, -.")
    p0_position: float = Field(
        default=1e-6, gt=0, description="P0, position-level states: m^2 (rad^2 for angles)."
    )
    p0_velocity: float = Field(
        default=1e-4, gt=0, description="P0, velocity-level states: m^2/s^2 (rad^2/s^2)."
    )
    p0_input: float = Field(default=1e4, gt=0, description="P0, inputs, N^2.")
    initial_input: float = Field(default=0.0, description="Initial input guess, N.")
    initial_hinge_angles_deg: dict[Literal["lag", "flap"], float] = Field(
        default_factory=dict,
        description="Initial hinge angles of the filter state by hinge kind, deg, the same on "
        "every blade (unlisted hinges start at 0; lag positive = lead, flap positive = tip "
        "up); the blades start straight along the hinged chain, turning rigidly.",
    )
    dummy_measurements: bool = Field(
        default=False, description="Zero-displacement dummy measurements (Naets 2015)."
    )
    dummy_std: float = Field(default=1e-2, gt=0, description="Dummy measurement std, m.")

    @model_validator(mode="after")
    def _inputs(self) -> FilterConfig:
        for b in self.unknown_inputs:
            if not b.startswith("elem") or not b[4:].isdigit() or int(b[4:]) < 1:
                raise _FieldError(("unknown_inputs",), b, "not a body name elem1 ... elemN_b")
        if len(set(self.unknown_inputs)) != len(self.unknown_inputs):
            raise _FieldError(("unknown_inputs",), self.unknown_inputs, "lists a body twice")
        return self


class LiftConfig(_Section):
    n_stations: int = Field(default=50, ge=2, le=2000, description="Stations root to tip, -.")


class ReportConfig(_Section):
    dpi: int = Field(default=120, ge=50, le=600, description="Figure resolution, dots/inch.")
    reference_color: str = Field(default="black", description="Matplotlib colour of the reference.")
    estimate_color: str = Field(default="tab:red", description="Colour of estimates.")
    user_model_color: str = Field(default="tab:blue", description="Colour of the user model.")


class Config(_Section):
    """The whole rotorid configuration file."""

    rotor: RotorConfig
    blade: BladeConfig
    flight: FlightConfig
    aero: AeroConfig = Field(default_factory=AeroConfig)
    reference_model: ReferenceConfig = Field(default_factory=ReferenceConfig)
    user_model: UserModelConfig = Field(default_factory=UserModelConfig)
    simulation: SimulationConfig
    sensors: SensorsConfig
    noise: NoiseConfig
    filter: FilterConfig = Field(default_factory=FilterConfig)
    lift: LiftConfig = Field(default_factory=LiftConfig)
    report: ReportConfig = Field(default_factory=ReportConfig)

    @model_validator(mode="after")
    def _cross_checks(self) -> Config:
        nb = self.user_model.bodies_per_blade
        root = self.rotor.radius - self.blade.length
        if root <= 0:
            raise _FieldError(
                ("blade", "length"),
                self.blade.length,
                f"must be shorter than rotor.radius {self.rotor.radius} m",
            )
        offsets = [h.offset for h in self.rotor.hinges]
        if offsets and offsets[-1] > root + 1e-9:
            raise _FieldError(
                ("rotor", "hinges"),
                offsets,
                f"the outermost hinge lies outboard of the blade root "
                f"rotor.radius - blade.length = {root:.6g} m",
            )
        for name, sensors in self.sensors.layouts.items():
            for i, s in enumerate(sensors):
                if s.radius is not None and not root - 1e-9 <= s.radius <= self.rotor.radius + 1e-9:
                    raise _FieldError(
                        ("sensors", "layouts", name, i, "radius"),
                        s.radius,
                        f"must lie on the blade, between its root {root:.6g} m and the tip "
                        f"{self.rotor.radius:.6g} m",
                    )
                if s.body is not None and int(s.body[4:]) > nb:
                    raise _FieldError(
                        ("sensors", "layouts", name, i, "body"),
                        s.body,
                        f"no such body: the user model has elem1 ... elem{nb}",
                    )
        self._check_reference_stations(root)
        for i, b in enumerate(self.filter.unknown_inputs):
            if int(b[4:]) > nb:
                raise _FieldError(
                    ("filter", "unknown_inputs", i),
                    b,
                    f"no such body: the user model has elem1 ... elem{nb}",
                )
        free = [h.kind for h in self.rotor.hinges if h.kind != "pitch"]
        for kind, angle in self.filter.initial_hinge_angles_deg.items():
            if kind not in free:
                raise _FieldError(
                    ("filter", "initial_hinge_angles_deg", kind),
                    angle,
                    f"the rotor has no free {kind} hinge (free hinges: {free or 'none'})",
                )
            if not abs(angle) < 90.0:
                raise _FieldError(
                    ("filter", "initial_hinge_angles_deg", kind),
                    angle,
                    "must lie strictly between -90 and 90 deg",
                )
        return self

    def _check_reference_stations(self, root: float) -> None:
        """Station sensors the reference's beam mesh can resolve (docs/sensors.md)."""
        from rotorid.reference.mesh import StationError, blade_mesh

        where: list[tuple[str, int, float]] = []
        gauges: list[float] = []
        accels: list[float] = []
        for name, sensors in self.sensors.layouts.items():
            for i, s in enumerate(sensors):
                if s.radius is not None:
                    where.append((name, i, s.radius - root))
                    (accels if s.quantity == "acceleration" else gauges).append(s.radius - root)
        try:
            blade_mesh(self.blade.length, self.reference_model.nodes_per_blade, gauges, accels,
                       root)
        except StationError as err:
            span, reason = err.span, str(err)
            name, i, _ = min(where, key=lambda w: abs(w[2] - span))
            raise _FieldError(("sensors", "layouts", name, i, "radius"), root + span,
                              reason) from None


class _FieldError(ValueError):
    """A cross-field error that knows the exact field it belongs to."""

    def __init__(self, loc: tuple[Any, ...], value: Any, reason: str):
        self.loc = loc
        self.value = value
        self.reason = reason
        super().__init__(reason)


# ----------------------------------------------------------------------------- loading


def _short(value: Any) -> str:
    text = json.dumps(value, default=str) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def parse_config(data: Any, path: str | Path = "<config>") -> Config:
    """Validate a mapping (already parsed YAML) into a :class:`Config`.

    Raises
    ------
    ConfigError
        Listing every offending field with its dotted path, the given value and the reason.
    """
    if not isinstance(data, dict):
        raise ConfigError(path, [("<root>", _short(data), "the config must be a YAML mapping")])
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        problems = []
        for err in exc.errors():
            ctx_err = (err.get("ctx") or {}).get("error")
            if isinstance(ctx_err, _FieldError):
                loc = tuple(err["loc"]) + ctx_err.loc
                value, reason = ctx_err.value, ctx_err.reason
            else:
                loc, value, reason = err["loc"], err.get("input"), err["msg"]
                reason = reason.removeprefix("Value error, ")
                if err["type"] == "extra_forbidden":
                    reason = "unknown key (typo?)"
            dotted = ".".join(str(p) for p in loc) or "<root>"
            problems.append((dotted, _short(value), reason))
        raise ConfigError(path, problems) from None


def load_config(path: str | Path) -> Config:
    """Read and validate a YAML config file.

    Raises
    ------
    ConfigError
        If the file is missing, is not valid YAML or fails validation.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(path, [("<file>", str(path), f"cannot read: {exc.strerror}")]) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "?"
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(path, [("<yaml>", where, f"malformed YAML: {problem}")]) from None
    return parse_config(data, path)


# ----------------------------------------------------------------------------- hashing

#: Config subsections each stage reads (dotted paths into the validated config). The cache
#: key of a stage hashes exactly these, so editing e.g. ``report`` never reruns a solver.
STAGE_READS: dict[str, tuple[str, ...]] = {
    "simulate-reference": (
        "rotor",
        "blade",
        "flight",
        "aero",
        "reference_model",
        "simulation",
        "sensors",
        "noise",
        "user_model.bodies_per_blade",
    ),
    "simulate-user-model": ("rotor", "blade", "flight", "aero", "user_model", "simulation"),
    "estimate": (
        "rotor",
        "blade",
        "flight",
        "user_model",
        "simulation",
        "sensors.layouts.{layout}",
        "noise",
        "filter",
    ),
    "reconstruct-lift": ("rotor", "blade", "flight", "aero", "lift"),
    "report": ("report",),
}


def _select(dump: dict[str, Any], dotted: str) -> Any:
    node: Any = dump
    for part in dotted.split("."):
        node = node[part]
    return node


def section_hash(config: Config, stage: str, **fmt: str) -> str:
    """SHA-256 of exactly the config subsections ``stage`` reads (canonical JSON).

    A stage reading ``aero`` with a polar file also hashes the file's bytes, so editing the
    polar reruns it.
    """
    dump = config.model_dump(mode="json")
    picked = {p.format(**fmt): _select(dump, p.format(**fmt)) for p in STAGE_READS[stage]}
    polar = config.aero.polar_file
    if "aero" in STAGE_READS[stage] and polar:
        path = Path(polar) if Path(polar).is_absolute() else repo_root() / polar
        try:
            picked["aero.polar_file.sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError:
            picked["aero.polar_file.sha256"] = "unreadable"
    blob = json.dumps(picked, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()


# ----------------------------------------------------------------------------- conversion


def repo_root() -> Path:
    """The repository root (where ``data/`` and ``configs/`` live)."""
    return Path(__file__).resolve().parent.parent


def _blade_spec(b: BladeConfig) -> spec.BladeSpec:
    d = b.distribution
    span = np.array(d.span if d else [0.0, b.length], dtype=float)
    ones = np.ones_like(span)

    def prop(name: str, uniform: float) -> np.ndarray:
        vals = getattr(d, name, None) if d else None
        return np.array(vals, dtype=float) if vals is not None else uniform * ones

    mpl = prop("mass_per_length", b.mass / b.length)
    if d is not None and d.mass_per_length is not None:
        # A tabulated distribution is rescaled so that the blade keeps its stated total mass.
        mpl = mpl * (b.mass / float(np.trapezoid(mpl, span)))
    chord = prop("chord", b.chord)
    EA = prop("EA", b.EA)
    GA = EA * (5.0 / 6.0) / 2.6 if b.GA is None else b.GA * ones
    ix = mpl * chord**2 / 12.0 if b.torsional_inertia_per_length is None else (
        b.torsional_inertia_per_length * ones
    )
    return spec.BladeSpec(
        length=b.length,
        span=span,
        mass_per_length=mpl,
        chord=chord,
        EA=EA,
        GAy=GA,
        GAz=GA.copy(),
        GJ=prop("GJ", b.GJ),
        EIyy=prop("EIyy", b.EIyy),
        EIzz=prop("EIzz", b.EIzz),
        inertia_x=ix,
        # Thin strip: the flap-axis section inertia is negligible, the lag-axis one equals
        # the torsional one (perpendicular-axis theorem with zero thickness).
        inertia_y=1e-3 * ix,
        inertia_z=ix.copy(),
    )


#: Half the thickness of a NACA0012 section, in chords: the default strain-gauge offset.
DEFAULT_GAUGE_OFFSET_CHORDS = 0.06


def _sensor_spec(s: SensorConfig, blade: BladeConfig) -> spec.SensorSpec:
    """The frozen sensor, with its frame and gauge offset defaults resolved."""
    if s.quantity in spec.KINEMATIC_QUANTITIES:
        return spec.SensorSpec(s.body, s.quantity, s.direction, s.frame or "fixed")
    offset = s.gauge_offset
    if s.quantity == "strain" and offset is None:
        offset = DEFAULT_GAUGE_OFFSET_CHORDS * blade.chord
    return spec.SensorSpec(None, s.quantity, s.direction, "local", radius=s.radius,
                           gauge_offset=offset)


def to_problem(config: Config) -> spec.Problem:
    """Convert a validated config into the frozen :class:`rotorid.spec.Problem`."""
    c = config
    polar = None
    if c.aero.polar_file:
        from rotorid.aero.polar import read_polar_csv

        p = Path(c.aero.polar_file)
        try:
            polar = read_polar_csv(p if p.is_absolute() else repo_root() / p)
        except (OSError, ValueError) as exc:
            raise ConfigError(
                "<config>", [("aero.polar_file", repr(c.aero.polar_file), str(exc))]
            ) from None
    blade = _blade_spec(c.blade)
    rotor = spec.RotorSpec(
        n_blades=c.rotor.n_blades,
        root_radius=c.rotor.radius - c.blade.length,
        radius=c.rotor.radius,
        hinges=tuple(spec.HingeSpec(h.kind, h.offset, h.damping) for h in c.rotor.hinges),
        blade=blade,
        omega=c.flight.rotor_speed_rpm * 2.0 * math.pi / 60.0,
        collective=math.radians(c.flight.collective_deg),
        gravity=c.flight.gravity,
        air_density=c.flight.air_density,
        advance_ratio=c.flight.advance_ratio,
    )
    aero = spec.AeroSpec(
        lift_model=c.aero.lift_model,
        lift_slope=c.aero.lift_slope,
        drag_model=c.aero.drag_model,
        drag_coefficient=c.aero.drag_coefficient,
        polar=polar,
        inflow_tolerance=c.aero.inflow.tolerance,
        inflow_max_iterations=c.aero.inflow.max_iterations,
        inflow_time_constant=c.aero.inflow.time_constant,
    )
    layouts = tuple(
        spec.LayoutSpec(
            name,
            tuple(_sensor_spec(s, c.blade) for s in sensors),
        )
        for name, sensors in c.sensors.layouts.items()
    )
    f = c.filter
    return spec.Problem(
        rotor=rotor,
        aero=aero,
        user_model=spec.UserModelSpec(
            bodies_per_blade=c.user_model.bodies_per_blade,
            bdf_order=c.user_model.bdf_order,
            structural_damping=c.user_model.structural_damping,
            newton_tolerance=c.user_model.newton_tolerance,
            newton_max_iterations=c.user_model.newton_max_iterations,
            corotating_bdf=c.user_model.corotating_bdf,
        ),
        reference=spec.ReferenceSpec(
            engine=c.reference_model.engine,
            nodes_per_blade=c.reference_model.nodes_per_blade,
            aero_gauss_points=c.reference_model.aero_gauss_points,
            spectral_radius=c.reference_model.spectral_radius,
            prestressed_start=c.reference_model.prestressed_start,
        ),
        simulation=spec.SimulationSpec(
            dt=c.simulation.dt,
            duration=c.simulation.duration,
            gravity_ramp=c.simulation.gravity_ramp,
            aero_ramp=c.simulation.aero_ramp,
        ),
        layouts=layouts,
        noise=spec.NoiseSpec(
            c.noise.position_std, c.noise.velocity_std, c.noise.seed,
            strain_std=c.noise.strain_std, moment_std=c.noise.moment_std,
            acceleration_std=c.noise.acceleration_std,
        ),
        filter=spec.FilterSpec(
            unknown_inputs=tuple(f.unknown_inputs),
            q_position=f.q_position,
            q_velocity=f.q_velocity,
            q_input=f.q_input,
            r_scale=f.r_scale,
            p0_position=f.p0_position,
            p0_velocity=f.p0_velocity,
            p0_input=f.p0_input,
            initial_input=f.initial_input,
            initial_hinge_angles=tuple(
                (k, math.radians(v)) for k, v in f.initial_hinge_angles_deg.items()
            ),
            dummy_measurements=f.dummy_measurements,
            dummy_std=f.dummy_std,
        ),
        lift=spec.LiftSpec(n_stations=c.lift.n_stations),
    )


def load_problem(path: str | Path) -> spec.Problem:
    """Read, validate and convert a config file in one go."""
    return to_problem(load_config(path))
