"""YAML configuration: pydantic v2 models at the boundary, frozen specs inside.

A config file is read by :func:`read_yaml` (PyYAML's safe loader, bounded in size, depth,
aliases and integer length, refusing duplicate keys, YAML 1.2 floats such as ``1e-3``),
validated by :class:`Config` (``extra="forbid"`` everywhere so a typo is an error, strict
types, finite numbers, physical ranges, the run's budget; SI units named in every field
description) and converted by :func:`to_problem` into the plain frozen dataclasses of
:mod:`rotorid.spec` that the numerical core receives.

Errors are collected into :class:`ConfigError`, which carries one
``(dotted path, given value, reason)`` triple per offending field; the CLI renders them and
exits with status 2 without writing anything.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import stat
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    StringConstraints,
    ValidationError,
    field_validator,
    model_validator,
)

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

    def __reduce__(self) -> tuple[Any, tuple[str, list[tuple[str, str, str]]]]:
        # picklable with its fields (a worker process raises it in the parent)
        return type(self), (self.path, self.problems)


# ----------------------------------------------------------------------------- models


#: Longest string a config may hold (a path, a colour name, a layout name).
MAX_STRING = 4096

#: A layout name: it names files (``estimate_<layout>.h5``) and figures, so a safe
#: identifier, never a path.
LayoutName = Annotated[str, StringConstraints(pattern=r"^[A-Za-z][A-Za-z0-9_-]{0,63}$")]
#: A user-model body name ``elemK`` (the user model has at most 64 bodies per blade).
BodyName = Annotated[str, StringConstraints(pattern=r"^elem[1-9][0-9]{0,2}$")]


class _Section(BaseModel):
    # strict: a YAML ``true`` is not 1 kg and ``"3"`` is not 3 (an int is still accepted
    # for a float); allow_inf_nan=False: ``.inf`` and ``.nan`` are refused in every number.
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False,
                              str_max_length=MAX_STRING)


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


class CyclicConfig(_Section):
    cos: float = Field(default=0.0, ge=-15.0, le=15.0,
                       description="theta1c, the cos(psi) pitch harmonic, deg.")
    sin: float = Field(default=0.0, ge=-15.0, le=15.0,
                       description="theta1s, the sin(psi) pitch harmonic, deg.")


class TrimConfig(_Section):
    flapping: bool = Field(
        default=True,
        description="Cyclic pitch drives the first-harmonic flapping (relative to the shaft) "
        "to zero.",
    )
    thrust_N: float | None = Field(
        default=None, gt=0.0, le=1e7,
        description="Thrust target along the shaft on the collective (null: collective held), N.",
    )
    tolerance_deg: float = Field(
        default=0.05, gt=0.0, le=5.0,
        description="Converged when |beta1c|, |beta1s| (and the thrust error expressed as "
        "collective) are below this, deg.",
    )
    thrust_tolerance: float = Field(
        default=0.005, gt=0.0, le=0.5,
        description="Converged when |T - thrust_N| / thrust_N is below this, -.",
    )
    max_revolutions: int = Field(
        default=30, ge=1, le=1000,
        description="The controller acts for at most this many revolutions after its first "
        "update, -.",
    )
    revolutions_per_update: int = Field(
        default=2, ge=1, le=10,
        description="Revolutions between updates; the last one is measured (the new controls "
        "ramp in over the first half revolution), -.",
    )
    start_revolutions: float = Field(
        default=1.0, ge=0.0, le=100.0,
        description="Revolutions after the aero ramp before the first update, rev.",
    )
    gain: float = Field(
        default=0.7, gt=0.0, le=1.0,
        description="Fraction of the Newton correction applied per revolution, -.",
    )

    @model_validator(mode="after")
    def _something_to_trim(self) -> TrimConfig:
        if not self.flapping and self.thrust_N is None:
            raise _FieldError(("flapping",), self.flapping,
                              "trim needs flapping: true or a thrust_N target")
        return self


class FlightConfig(_Section):
    rotor_speed_rpm: float = Field(gt=0, description="Rotor speed, rev/min (60 rpm = 2 pi rad/s).")
    collective_deg: float = Field(ge=-20, le=20, description="Collective pitch theta, deg.")
    gravity: float = Field(default=9.81, ge=0, description="Gravity magnitude along -z, m/s^2.")
    speed_of_sound: float = Field(
        default=340.3, gt=0, le=2000,
        description="Speed of sound a, m/s (ISA sea level 340.3): the rotor's Mach number at "
        "0.75 R, at which a C81 aero.polar_file is read and `rotorid polar` generates.",
    )
    air_viscosity: float = Field(
        default=1.789e-5, gt=0, le=1e-3,
        description="Dynamic viscosity of the air mu, Pa s (ISA sea level 1.789e-5): the "
        "rotor's Reynolds number at 0.75 R for `rotorid polar`.",
    )
    air_density: float = Field(default=1.225, gt=0, le=2.0, description="Air density, kg/m^3.")
    advance_ratio: float = Field(
        default=0.0, ge=0.0, le=0.4,
        description="Advance ratio mu = V cos(alpha_s) / (Omega R), - (0: hover; "
        "docs/forward_flight.md).",
    )
    shaft_tilt_deg: float = Field(
        default=0.0, ge=-20.0, le=20.0,
        description="Shaft tilt alpha_s about the hub y axis, forward positive, deg "
        "(lambda_inf = mu tan alpha_s; gravity stays vertical).",
    )
    cyclic_deg: CyclicConfig = Field(
        default_factory=lambda: CyclicConfig(),
        description="Cyclic pitch theta = theta0 + theta1c cos psi + theta1s sin psi, deg "
        "(the start values when trim is on).",
    )
    trim: TrimConfig | None = Field(
        default=None,
        description="Trim controller acting during the run (null: controls held fixed).",
    )


class InflowConfig(_Section):
    model: Literal["uniform", "drees", "pitt_peters"] = Field(
        default="uniform",
        description="Inflow model: uniform (Glauert momentum), drees (linear, Drees' k_x, "
        "k_y), pitt_peters (3-state dynamic inflow); docs/forward_flight.md.",
    )
    tolerance: float = Field(
        default=1e-12, gt=0, lt=1e-3, description="Newton tolerance on lambda_i, -."
    )
    max_iterations: int = Field(default=50, ge=1, le=1000, description="Newton iteration cap, -.")
    time_constant: float = Field(
        default=0.0, ge=0, description="First-order lag on lambda_i (0: none), s "
        "(uniform and drees; pitt_peters carries its own dynamics)."
    )

    @model_validator(mode="after")
    def _lag_not_with_dynamic_inflow(self) -> InflowConfig:
        if self.model == "pitt_peters" and self.time_constant > 0.0:
            raise _FieldError(("time_constant",), self.time_constant,
                              "pitt_peters is a dynamic inflow model with its own time "
                              "constants: set time_constant to 0")
        return self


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
        description="Polar file over -180..180 deg: CSV (alpha deg, C_L, C_D) or C81 (suffix "
        ".c81); relative paths from the config's folder, then the repository root.",
    )
    polar_mach: float | None = Field(
        default=None, ge=0, lt=1,
        description="Mach number at which a C81 polar_file is read (linear between its Mach "
        "columns), -; default the rotor's 0.75 R Mach number (flight.speed_of_sound).",
    )
    inflow: InflowConfig = Field(default_factory=InflowConfig, description="Inflow model.")

    @model_validator(mode="after")
    def _polar_needed(self) -> AeroConfig:
        if "polar" in (self.lift_model, self.drag_model) and not self.polar_file:
            raise ValueError("lift_model or drag_model 'polar' needs polar_file")
        if self.polar_mach is not None and not (
                self.polar_file and self.polar_file.lower().endswith(".c81")):
            raise _FieldError(("polar_mach",), self.polar_mach,
                              "applies to a C81 polar_file only (a CSV polar has one Mach "
                              "number)")
        return self


class ReferenceConfig(_Section):
    engine: Literal["exudyn"] = Field(default="exudyn", description="Reference engine.")
    # 25 nodes: the linear (two-node, constant-curvature) Exudyn beam element converges in
    # h^2, and 24 elements put the second flap mode of the uniform rotating cantilever within
    # 0.4 % of the classical table (5 nodes, the seed's mesh: +16.5 %; docs/modes.md). The
    # paper configs keep the seed's 5 explicitly.
    nodes_per_blade: int = Field(
        default=25, ge=2, le=65,
        description="Beam nodes per blade, - (default 25: the first two flap and lag modes "
        "converged within 0.5 %; the seed's mesh is 5).")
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


class ParameterScaleConfig(_Section):
    """Relative errors of the user's model (the user model, the filter and the lift
    reconstruction), never the reference: the user believes ``scale x`` the true value."""

    EIyy: float = Field(default=1.0, gt=0, le=10, description="Factor on the flap bending "
                        "stiffness EIyy (blade and distribution), -.")
    EIzz: float = Field(default=1.0, gt=0, le=10, description="Factor on the lag bending "
                        "stiffness EIzz, -.")
    GJ: float = Field(default=1.0, gt=0, le=10, description="Factor on the torsional "
                      "stiffness GJ, -.")
    EA: float = Field(default=1.0, gt=0, le=10, description="Factor on the axial stiffness "
                      "EA (and the shear stiffness GA), -.")
    mass: float = Field(default=1.0, gt=0, le=10, description="Factor on the mass per length "
                        "and the section inertias, -.")
    lift_slope: float = Field(default=1.0, gt=0, le=10, description="Factor on "
                              "aero.lift_slope (linear lift model), -.")
    hinge_damping: float = Field(default=1.0, ge=0, le=100, description="Factor on every "
                                 "hinge's damping, -.")


class UserModelConfig(_Section):
    parameter_scale: ParameterScaleConfig | None = Field(
        default=None,
        description="Model error of the user's model alone (the user model, the filter, the "
        "lift reconstruction; never the reference), e.g. {EIyy: 1.1} for a 10 % flap "
        "stiffness error; default none: identical to the reference's parameters.",
    )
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

    @field_validator("bdf_order", mode="before")
    @classmethod
    def _not_bool(cls, value: Any) -> Any:
        if isinstance(value, bool):  # True == 1 would pass the Literal
            raise ValueError("must be the integer 1 or 2, not a boolean")
        return value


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
    body: BodyName | None = Field(
        default=None,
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
    layouts: dict[LayoutName, list[SensorConfig]] = Field(
        min_length=1,
        description="Named sensor layouts (replicated on every blade); a name is a letter "
        "then up to 63 letters, digits, '_' or '-' (it names the layout's files).",
    )

    @model_validator(mode="after")
    def _non_empty(self) -> SensorsConfig:
        for name, sensors in self.layouts.items():
            if not sensors:
                raise _FieldError(("layouts", name), [], "this layout has no sensors")
            seen: dict[tuple[Any, ...], int] = {}
            for i, s in enumerate(sensors):
                frame = s.frame or ("fixed" if s.quantity in ("position", "velocity") else "local")
                key = (s.body, s.quantity, s.direction, frame, s.radius)
                if key in seen:
                    raise _FieldError(
                        ("layouts", name, i), s.model_dump(exclude_none=True),
                        f"the same sensor as entry {seen[key]} of this layout",
                    )
                seen[key] = i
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


#: Why ``filter.smoother`` is refused with ``filter.input_model: harmonic``.
HARMONIC_SMOOTHER_REASON = ("the RTS smoother does not support input_model harmonic yet: "
                            "set smoother false (and no --smooth) or input_model random_walk")


class FilterConfig(_Section):
    unknown_inputs: list[BodyName] = Field(
        default=["elem3", "elem4"], min_length=1,
        description="Bodies whose lift force is estimated (at least one).",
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
    dummy_measurements: bool | list[str] = Field(
        default=False,
        description="Zero-displacement dummy measurements (Naets 2015): true for every "
        "layout, or the names of the layouts that get them (e.g. [accel]: acceleration-only "
        "layouts drift without them, docs/filter.md).",
    )
    dummy_std: float = Field(default=1e-2, gt=0, description="Dummy measurement std, m.")
    gain: Literal["steady", "full"] = Field(
        default="full",
        description="full: the covariance propagated and updated (Joseph form) at every "
        "step; steady (experimental): the symmetric update form and, on a settled hover "
        "stretch (time-invariant in the hub-rotating frame, periodic over a revolution "
        "with fixed-frame x/y sensors), the gain and covariance of the Riccati equation "
        "solved once instead of the covariance propagation, back to the full update when "
        "the operating point moves (docs/filter.md, 'Steady-state gain').",
    )
    update_form: Literal["symmetric", "joseph"] = Field(
        default="symmetric",
        description="Covariance update of the compiled loop's full steps: symmetric, the "
        "optimal gain's P - U^T U (half the work; equal to the Joseph form to ~1e-10 of "
        "each quantity's scale, docs/performance.md); joseph, (I-KH) P (I-KH)^T + K R K^T "
        "(the form before issue 20). gain: steady always uses the symmetric form; the "
        "Python path (dropouts, redone steps) always Joseph's.",
    )
    steady_tolerance: float = Field(
        default=1e-3, gt=0, le=1.0,
        description="Steady gain: largest difference, in correlation units (each entry "
        "over the product of the two standard deviations), between the full filter's "
        "covariance and the Riccati solution for the table to be used, and between two "
        "solutions 0.4 s apart; also the check steps' test (docs/filter.md), -.",
    )
    smoother: bool = Field(
        default=False,
        description="Also run the fixed-interval Rauch-Tung-Striebel smoother (offline "
        "identification on the whole record, docs/filter.md); the estimate keeps both and "
        "the lift and report use the smoothed one. `rotorid estimate --smooth` sets it.",
    )

    input_model: Literal["random_walk", "harmonic"] = Field(
        default="random_walk",
        description="Model of the unknown inputs: random_walk (seed eq. 10-11, each input "
        "a random walk) or harmonic (each input a Fourier series in the blade azimuth up "
        "to input_harmonics, a random walk on its coefficients: follows the 1/rev, 2/rev "
        "lift of forward flight without lag, docs/filter.md, 'Input model').",
    )
    input_harmonics: int = Field(
        default=2, ge=1, le=8,
        description="Highest azimuthal harmonic of the harmonic input model (per rev), -.",
    )
    q_input_harmonics: list[Annotated[float, Field(gt=0)]] | None = Field(
        default=None,
        description="Q per step of the harmonic model's coefficients, harmonic 0 (mean), "
        "1, ..., input_harmonics (cosine and sine alike), N^2; default q_input for all.",
    )

    @model_validator(mode="after")
    def _inputs(self) -> FilterConfig:
        if len(set(self.unknown_inputs)) != len(self.unknown_inputs):
            raise _FieldError(("unknown_inputs",), self.unknown_inputs, "lists a body twice")
        if self.input_model == "harmonic":
            q = self.q_input_harmonics
            if q is not None and len(q) != self.input_harmonics + 1:
                raise _FieldError(("q_input_harmonics",), q,
                                  f"needs input_harmonics + 1 = {self.input_harmonics + 1} "
                                  "values (harmonic 0 to input_harmonics)")
            if self.gain == "steady":
                raise _FieldError(("gain",), self.gain,
                                  "the steady gain is not available with input_model "
                                  "harmonic (its input model is time-varying): use gain full")
            if self.smoother:
                raise _FieldError(("smoother",), self.smoother, HARMONIC_SMOOTHER_REASON)
        return self


class LiftConfig(_Section):
    n_stations: int = Field(default=50, ge=2, le=2000, description="Stations root to tip, -.")
    band_nis_calibration: bool = Field(
        default=True,
        description="Scale the filter covariances behind every band (lift, inputs, hinge "
        "angles) by max(1, mean NIS / n_y) over the second half of the record: the filter's "
        "own innovations say by how much it underestimates its uncertainty "
        "(docs/metrics.md, 'What the bands hold').",
    )
    band_model_error: bool = Field(
        default=True,
        description="Add the reconstruction's model error to the lift band (rotor-plane vs "
        "section-frame velocity components, velocity states vs the position states' rigid "
        "rotation) and the inputs' discrepancy from the body-integrated reconstructed lift "
        "to the input band (rotorid/band.py).",
    )


class ModesConfig(_Section):
    """Modal analysis and fan diagram (``rotorid modes``, issue 17)."""

    rpm_min: float = Field(default=0.0, ge=0, le=2000,
                           description="Lowest rotor speed of the fan diagram, rpm.")
    rpm_max: float | None = Field(
        default=None, gt=0, le=2000,
        description="Highest rotor speed of the fan diagram, rpm (default twice "
        "flight.rotor_speed_rpm).")
    n_speeds: int = Field(default=13, ge=1, le=200, description="Speeds of the fan diagram, -.")
    n_modes: int = Field(default=12, ge=1, le=60, description="Lowest modes kept per model, -.")
    gravity: bool = Field(default=False,
                          description="Include gravity in the steady rotating state (droop).")
    aerodynamics: bool = Field(
        default=False, description="Include the quasi-steady strip aerodynamics at the "
        "solved uniform inflow in both models' linearisations (hover only).")
    reference_nodes: int | None = Field(
        default=None, ge=2, le=65,
        description="Also linearise the reference at this many uniform beam nodes (a "
        "converged beam beside the configured reference_model.nodes_per_blade, e.g. 25), "
        "stored as modes.h5 group reference_converged, -; unset: the configured mesh only.")

    @model_validator(mode="after")
    def _range(self) -> ModesConfig:
        if self.rpm_max is not None and self.rpm_max < self.rpm_min:
            raise _FieldError(("rpm_max",), self.rpm_max,
                              f"must not be below rpm_min = {self.rpm_min:g} rpm")
        return self


class ReportConfig(_Section):
    dpi: int = Field(default=120, ge=50, le=600, description="Figure resolution, dots/inch.")
    figures: bool = Field(
        default=True,
        description="Draw the report's figures; false: metrics.json and index.html only (a "
        "study's variants, where the figures cost more than the stages on short runs).",
    )
    reference_color: str = Field(default="black", description="Matplotlib colour of the reference.")
    estimate_color: str = Field(default="tab:red", description="Colour of estimates.")
    user_model_color: str = Field(default="tab:blue", description="Colour of the user model.")

    @field_validator("reference_color", "estimate_color", "user_model_color")
    @classmethod
    def _colour(cls, value: str) -> str:
        from matplotlib.colors import is_color_like

        if not is_color_like(value):
            raise ValueError("not a matplotlib colour (a name such as 'black' or 'tab:red', "
                             "'#rrggbb', or a grey level '0.5')")
        return value


class OutputConfig(_Section):
    """What the stages keep in their HDF5 artefacts (``docs/artefacts.md``, "Store")."""

    store: Literal["full", "summary"] = Field(
        default="full",
        description="full: every dataset; summary: what the lift and the report read plus "
        "the small labelled results, without the full state, covariance diagonal and "
        "duplicate frames (0.44 of the size on the paper case, docs/artefacts.md).",
    )
    float32: bool = Field(
        default=False,
        description="Store time histories as 32-bit floats (coordinates stay 64-bit): 0.39 "
        "of the size on the paper case; 7 significant digits.",
    )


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
    modes: ModesConfig = Field(default_factory=ModesConfig)
    output: OutputConfig = Field(default_factory=OutputConfig)

    #: The file this config was read from (set by :func:`load_config`): relative
    #: ``aero.polar_file`` paths resolve against its folder, and errors found later (the
    #: polar file) name it.
    _source: Path | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _budget(self) -> Config:
        sim = self.simulation
        steps = sim.duration / sim.dt
        if steps > MAX_STEPS:
            raise _FieldError(
                ("simulation", "duration"), sim.duration,
                f"{steps:.3g} time steps of dt = {sim.dt:g} s: at most {MAX_STEPS:.3g} per run "
                "(shorten simulation.duration or enlarge simulation.dt)",
            )
        need, have = run_memory_bytes(self), physical_memory_bytes()
        if need > have / 2:
            raise _FieldError(
                ("simulation", "duration"), sim.duration,
                f"the run would hold about {need / 2**30:.3g} GiB of results in memory; this "
                f"machine has {have / 2**30:.3g} GiB (at most half of it is used): shorten "
                "simulation.duration or enlarge simulation.dt",
            )
        return self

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
        dummy = self.filter.dummy_measurements
        if isinstance(dummy, list):
            for i, name in enumerate(dummy):
                if name not in self.sensors.layouts:
                    raise _FieldError(
                        ("filter", "dummy_measurements", i), name,
                        "no such layout in sensors.layouts (known: "
                        + ", ".join(self.sensors.layouts) + ")",
                    )
        for i, b in enumerate(self.filter.unknown_inputs):
            if int(b[4:]) > nb:
                raise _FieldError(
                    ("filter", "unknown_inputs", i),
                    b,
                    f"no such body: the user model has elem1 ... elem{nb}",
                )
        trim = self.flight.trim
        if trim is not None and trim.flapping and "flap" not in [h.kind for h in
                                                                 self.rotor.hinges]:
            raise _FieldError(("flight", "trim", "flapping"), True,
                              "flapping trim acts on the flap hinge angle: the rotor has no "
                              "flap hinge")
        fl = self.flight
        if (fl.trim is not None or fl.cyclic_deg.cos != 0.0 or fl.cyclic_deg.sin != 0.0):
            kinds = [h.kind for h in sorted(self.rotor.hinges, key=lambda h: h.offset)]
            if "pitch" in kinds and any(k != "pitch" for k in kinds[kinds.index("pitch"):]):
                raise _FieldError(("rotor", "hinges"), kinds,
                                  "cyclic pitch and trim need the pitch bearing outboard of "
                                  "the lag and flap hinges")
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


#: Time steps one run may take (10 min of record at 1 kHz is 600 000).
MAX_STEPS = 5_000_000


def run_memory_bytes(config: Config) -> float:
    """Estimate of the largest result arrays a run holds at once, bytes (float64).

    Counts per time step what the stages store (the report loads every artefact): the
    reference's beam nodes (4 three-vectors per node and case) and aero stations, the
    sensors, the user model's states, each layout's filter state, covariance diagonal,
    channels and body kinematics, and each layout's lift; times 2 for the copies made
    while writing and plotting. An order of magnitude, for refusing impossible runs.
    """
    nb = config.rotor.n_blades
    nodes = config.reference_model.nodes_per_blade
    stations = (nodes - 1) * config.reference_model.aero_gauss_points
    bodies = config.user_model.bodies_per_blade
    hinges = len(config.rotor.hinges)
    n_x = bodies * 13 + 2 * hinges + len(config.filter.unknown_inputs)
    channels = sum(len(s) for s in config.sensors.layouts.values()) * nb
    per_step = 2 * nb * (12 * nodes + 2 * stations + bodies + hinges + 2)  # reference
    per_step += 2 * channels  # measured and true
    per_step += 2 * nb * bodies * 14  # user model, two cases
    for sensors in config.sensors.layouts.values():
        n_y = len(sensors) * nb
        per_step += nb * 2 * n_x + 5 * n_y + nb * bodies * 15  # estimate
        per_step += nb * config.lift.n_stations * 4  # lift with its band
        if config.filter.smoother:
            # smoothed/ as large as the filtered estimate, and the filtered lift kept; the
            # smoother's own working memory is bounded (estimation.smoother.memory_bytes)
            per_step += nb * 2 * n_x + nb * bodies * 15 + nb * config.lift.n_stations * 4
    steps = config.simulation.duration / config.simulation.dt + 1
    return 2.0 * 8.0 * per_step * steps


def physical_memory_bytes() -> float:
    """The machine's physical memory, bytes (16 GiB where the OS does not say)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return 16.0 * 2**30


class _FieldError(ValueError):
    """A cross-field error that knows the exact field it belongs to."""

    def __init__(self, loc: tuple[Any, ...], value: Any, reason: str):
        self.loc = loc
        self.value = value
        self.reason = reason
        super().__init__(reason)


# ----------------------------------------------------------------------------- loading


_PATTERN_REASONS = {
    r"^[A-Za-z][A-Za-z0-9_-]{0,63}$": "not a layout name: a letter, then up to 63 letters, "
    "digits, '_' or '-' (the name becomes part of file names)",
    r"^elem[1-9][0-9]{0,2}$": "not a body name elem1 ... elemN_b",
}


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
                elif err["type"] == "string_pattern_mismatch":
                    pattern = str((err.get("ctx") or {}).get("pattern"))
                    reason = _PATTERN_REASONS.get(pattern, reason)
                elif err["type"] == "missing":
                    value, reason = "(missing)", "a required field is missing"
            dotted = ".".join(_short(p) if isinstance(p, str) and len(p) > 40 else str(p)
                              for p in loc) or "<root>"
            problems.append((dotted, _short(value), reason))
        raise ConfigError(path, problems) from None


#: What reading one config file may cost, checked before anything is built: a config is a
#: few kB of hand-written YAML (the paper's is 3.5 kB), so these bounds only refuse files
#: that are not configs or that are built to exhaust memory or time.
MAX_CONFIG_BYTES = 1 << 20
#: Nesting of mappings and lists (the schema needs 5).
MAX_DEPTH = 32
#: YAML aliases (``*name``) in one file.
MAX_ALIASES = 200
#: Nodes of the document with every alias expanded (a YAML "billion laughs" bomb of a
#: kilobyte expands to billions).
MAX_NODES = 200_000
#: Digits of an integer literal (a seed or a count has at most a handful).
MAX_INT_DIGITS = 30


class _Refused(yaml.YAMLError):
    """A YAML document refused by a cost bound or a strictness rule (duplicate key)."""

    def __init__(self, mark: Any, where: str, reason: str):
        self.problem_mark = mark
        self.where = where
        self.reason = reason
        super().__init__(reason)


def _at(mark: Any) -> str:
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "?"


class _StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with bounded nesting and aliases and no duplicate keys.

    Also reads YAML 1.2 floats such as ``1e-3`` as numbers (YAML 1.1, PyYAML's default,
    reads them as strings, which strict validation would then refuse).
    """

    def __init__(self, stream: str):
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                mark = self.peek_event().start_mark
                raise _Refused(mark, _at(mark), f"more than {MAX_ALIASES} aliases (*name)")
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise _Refused(mark, _at(mark), f"nested deeper than {MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, Any] = {}
            for key_node, _value in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # ``<<: *base`` then overriding a key is intended
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.setdefault(key, key_node.start_mark)
                except TypeError:
                    raise _Refused(key_node.start_mark, _at(key_node.start_mark),
                                   "a mapping key must be a plain value") from None
                if first is not key_node.start_mark:
                    raise _Refused(
                        key_node.start_mark, _at(key_node.start_mark),
                        f"duplicate key {_short(key)} (first at {_at(first)}): "
                        "the later value would silently replace the earlier one",
                    )
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node: Any) -> Any:
        digits = sum(ch.isdigit() for ch in str(node.value))
        if digits > MAX_INT_DIGITS:
            raise _Refused(node.start_mark, _at(node.start_mark),
                           f"an integer of {digits} digits (at most {MAX_INT_DIGITS})")
        return super().construct_yaml_int(node)


_StrictLoader.add_constructor("tag:yaml.org,2002:int", _StrictLoader.construct_yaml_int)
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def _expanded_nodes(root: Any) -> int:
    """Nodes of a composed YAML graph with aliases expanded (aliases share node objects).

    Raises
    ------
    _Refused
        On a recursive alias or more than :data:`MAX_NODES` expanded nodes.
    """
    sizes: dict[int, int] = {}
    # Iterative post-order walk; "open" marks a node whose children are being counted,
    # so meeting it again is a cycle (an alias to an enclosing anchor).
    stack: list[tuple[Any, bool]] = [(root, False)]
    open_: set[int] = set()
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            open_.discard(key)
            children = _children(node)
            sizes[key] = 1 + sum(sizes[id(c)] for c in children)
            if sizes[key] > MAX_NODES:
                raise _Refused(node.start_mark, _at(node.start_mark),
                               f"expands to more than {MAX_NODES} values (counting every "
                               "alias as a copy): not a config")
            continue
        if key in sizes:
            continue
        if key in open_:
            raise _Refused(node.start_mark, _at(node.start_mark), "a recursive alias")
        open_.add(key)
        stack.append((node, True))
        for c in _children(node):
            if id(c) in open_:
                raise _Refused(c.start_mark, _at(c.start_mark),
                               "a recursive alias (refers to a value that contains it)")
            if id(c) not in sizes:
                stack.append((c, False))
    return sizes[id(root)]


def _children(node: Any) -> list[Any]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def _read_text(path: Path) -> str:
    """The file's text, refusing what is not a small regular UTF-8 text file."""
    def refuse(reason: str) -> ConfigError:
        return ConfigError(path, [("<file>", _short(str(path)), reason)])

    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        hint = ""
        if isinstance(exc, FileNotFoundError) and len(path.parts) == 1:
            hint = f" (shipped configs: {', '.join(packaged_configs())})"
        raise refuse(f"cannot read: {exc.strerror}{hint}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        if stat.S_ISDIR(st.st_mode):
            raise refuse("is a directory, not a config file")
        raise refuse("not a regular file (a device, FIFO or socket), not a config file")
    with os.fdopen(fd, "rb") as fh:
        try:
            data = fh.read(MAX_CONFIG_BYTES + 1)
        except OSError as exc:
            raise refuse(f"cannot read: {exc.strerror}") from None
    if len(data) > MAX_CONFIG_BYTES:
        raise refuse(f"larger than {MAX_CONFIG_BYTES} bytes: not a config file")
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise refuse("UTF-16 text: save the config as UTF-8")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise refuse(
            f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}): a binary "
            "file, or text in another encoding such as latin-1; save it as UTF-8"
        ) from None
    if "\x00" in text:
        raise refuse(f"contains a NUL byte at offset {text.index(chr(0))}: a binary file")
    return text


def _parse_yaml(text: str) -> Any:
    """One YAML document, within the cost bounds; raises ``yaml.YAMLError``."""
    loader = _StrictLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_nodes(node)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def read_yaml(path: str | Path) -> Any:
    """A config file's YAML as plain Python data, read exactly as :func:`load_config` does.

    Use this rather than ``yaml.safe_load`` to edit a config in a script: PyYAML's YAML 1.1
    reads ``4.0e5`` as the string ``'4.0e5'``, which validation refuses as a number.

    Raises
    ------
    ConfigError
        If the file is unreadable, not YAML or exceeds a bound.
    """
    path = Path(path)
    text = _read_text(path)
    try:
        return _parse_yaml(text)
    except _Refused as exc:
        raise ConfigError(path, [("<yaml>", exc.where, exc.reason)]) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(path, [("<yaml>", _at(mark), f"malformed YAML: {problem}")]) from None
    except (ValueError, RecursionError, MemoryError) as exc:  # a last line of defence
        raise ConfigError(path, [("<yaml>", "?", f"unreadable YAML: {type(exc).__name__}")]
                          ) from None


def load_config(path: str | Path) -> Config:
    """Read and validate a YAML config file.

    The file must be a regular UTF-8 file of at most :data:`MAX_CONFIG_BYTES`, nested at
    most :data:`MAX_DEPTH` deep, with at most :data:`MAX_ALIASES` aliases expanding to at
    most :data:`MAX_NODES` values and no duplicate key.

    Raises
    ------
    ConfigError
        If the file is missing or unreadable, is not valid YAML, exceeds a bound or fails
        validation.
    """
    path = Path(path)
    data = read_yaml(path)
    config = parse_config(data, path)
    config._source = path
    return config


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
        "output",
    ),
    "simulate-user-model": (
        "rotor", "blade", "flight", "aero", "user_model", "simulation", "output",
    ),
    "estimate": (
        "rotor",
        "blade",
        "flight",
        "user_model",
        "simulation",
        "sensors.layouts.{layout}",
        "noise",
        "filter",
        "output",
    ),
    "reconstruct-lift": (
        "rotor", "blade", "flight", "aero", "lift", "simulation.aero_ramp", "output",
        "user_model.parameter_scale",
    ),
    "report": ("report",),
    "modes": ("rotor", "blade", "flight", "aero", "reference_model", "user_model", "modes",
              "output"),
}


def _select(dump: dict[str, Any], dotted: str) -> Any:
    node: Any = dump
    for part in dotted.split("."):
        node = node[part]
    return node


def _polar_sha256(config: Config) -> str:
    try:
        return hashlib.sha256(_read_polar_bytes(config)).hexdigest()
    except ConfigError:
        return "unreadable"


#: Key of the polar file's SHA-256 among a stage's section values (stages reading ``aero``).
POLAR_KEY = "aero.polar_file.sha256"


def section_values(config: Config, stage: str, **fmt: str) -> dict[str, Any]:
    """The config subsections ``stage`` reads, ``{dotted path: JSON value}``.

    A stage reading ``aero`` with a polar file also gets the file's SHA-256 under
    :data:`POLAR_KEY`. Stored in every artefact (``config_sections``), so that the stages
    reading it can tell whether it was made from the same sections
    (:func:`section_differences`).
    """
    dump = config.model_dump(mode="json")
    picked = {p.format(**fmt): _select(dump, p.format(**fmt)) for p in STAGE_READS[stage]}
    if "aero" in STAGE_READS[stage] and config.aero.polar_file:
        picked[POLAR_KEY] = _polar_sha256(config)
    return picked


def section_hash(config: Config, stage: str, **fmt: str) -> str:
    """SHA-256 of exactly the config subsections ``stage`` reads (canonical JSON).

    A stage reading ``aero`` with a polar file also hashes the file's bytes, so editing the
    polar reruns it.
    """
    picked = section_values(config, stage, **fmt)
    blob = json.dumps(picked, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()


def config_yaml(config: Config) -> str:
    """The full validated config (every default filled in) as YAML text, for artefacts.

    An absolute ``aero.polar_file`` is replaced by its file name (an artefact names no path
    of the machine that made it); a comment line gives the replaced file's SHA-256.
    """
    dump = config.model_dump(mode="json")
    head = "# rotorid validated config (every default filled in)\n"
    polar = dump.get("aero", {}).get("polar_file")
    if polar and Path(polar).is_absolute():
        dump["aero"]["polar_file"] = Path(polar).name
        try:
            digest = hashlib.sha256(Path(polar).read_bytes()).hexdigest()
        except OSError:
            digest = "unreadable"
        head += f"# aero.polar_file: absolute path replaced by its name; sha256 {digest}\n"
    return head + yaml.safe_dump(dump, sort_keys=False)


#: Marks a value absent on one side in :func:`section_differences`.
ABSENT = "<absent>"


def _descend(node: Any, dotted: str) -> Any:
    for part in dotted.split(".") if dotted else ():
        if not isinstance(node, dict) or part not in node:
            return ABSENT
        node = node[part]
    return node


def _leaf_differences(where: str, a: Any, b: Any, out: list[tuple[str, Any, Any]]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            _leaf_differences(f"{where}.{k}", a.get(k, ABSENT), b.get(k, ABSENT), out)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b) and any(
        isinstance(x, dict | list) for x in a + b
    ):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _leaf_differences(f"{where}[{i}]", x, y, out)
    elif a != b:
        out.append((where, a, b))


def section_differences(
    recorded: dict[str, Any], config: Config, stage: str, **fmt: str
) -> list[tuple[str, Any, Any]]:
    """Where ``config`` differs from the sections an input artefact was made with.

    Only the sections ``stage`` shares with the input count: a key the input recorded
    that ``stage`` also reads, in whole or in part (``user_model.bodies_per_blade`` of
    the reference against ``user_model`` of the estimate; ``sensors.layouts.table2`` of
    the estimate within the reference's ``sensors``).

    Parameters
    ----------
    recorded : dict
        The input artefact's ``config_sections`` (:func:`section_values` when it was made).
    config : Config
        The config at hand.
    stage : str
        The stage reading the input (``**fmt`` fills its ``{layout}``).

    Returns
    -------
    list of (dotted field, value in the input, value in ``config``)
        Leaf fields that differ; :data:`ABSENT` where a side lacks the field. Empty if the
        input was made from the same shared sections.
    """
    current = section_values(config, stage, **fmt)
    dump = config.model_dump(mode="json")

    def now(key: str) -> Any:
        if key == POLAR_KEY:
            return _polar_sha256(config) if config.aero.polar_file else ABSENT
        return _descend(dump, key)

    pairs: dict[str, tuple[Any, Any]] = {}
    for r in current:
        if r in recorded:
            pairs[r] = (recorded[r], current[r])
            continue
        coarser = [k for k in recorded if r.startswith(k + ".")]
        if coarser:
            pairs[r] = (_descend(recorded[coarser[0]], r[len(coarser[0]) + 1 :]), current[r])
        for k in recorded:
            if k.startswith(r + "."):
                pairs[k] = (recorded[k], now(k))
    out: list[tuple[str, Any, Any]] = []
    for key in sorted(pairs):
        _leaf_differences(key, *pairs[key], out)
    return [d for d in out if d[0] not in ADDITIVE_FIELDS]


#: Fields that only add outputs to their stage's artefact without changing the others
#: (``filter.smoother`` adds ``smoothed/`` to the estimate): they are in the stage's cache
#: key, but a reader of the artefact need not agree on them (``rotorid estimate --smooth``
#: with a config that leaves the smoother off).
ADDITIVE_FIELDS: frozenset[str] = frozenset({"filter.smoother"})


# ----------------------------------------------------------------------------- conversion


def packaged_config_dir() -> Path:
    """The folder of the configs shipped with rotorid (``rotorid/configs/``, package data;
    in a source checkout it is the repository's ``configs/``)."""
    return Path(__file__).resolve().parent / "configs"


def packaged_configs() -> list[str]:
    """Names of the shipped configs (``paper``, ``smoke``, ...), sorted."""
    return sorted(p.stem for p in packaged_config_dir().glob("*.yaml"))


def resolve_config(config: str | Path) -> Path:
    """The config file ``--config`` names.

    An existing file is used as given. A bare name (no folder, no ``.yaml``), e.g.
    ``paper``, names a shipped config, so the default config is found from any directory;
    ``paper.yaml`` with no such file here also finds the shipped one. Anything else is
    returned as given (loading it then says "cannot read").
    """
    path = Path(config)
    if path.is_file():
        return path
    if len(path.parts) == 1 and path.suffix in ("", ".yaml"):
        shipped = packaged_config_dir() / f"{path.stem}.yaml"
        if shipped.is_file():
            return shipped
    return path


def repo_root() -> Path:
    """The repository root (where ``data/`` and ``configs/`` live)."""
    return Path(__file__).resolve().parent.parent


#: Largest polar file read (a polar is a few hundred lines).
MAX_POLAR_BYTES = 1 << 20


def polar_path(config: Config) -> Path | None:
    """The resolved ``aero.polar_file``, or None.

    An absolute path is used as given; a relative one resolves against the folder of the
    config file (so a config and its polar travel together, packaged configs included),
    then, where no such file exists there, against the repository root.
    """
    name = config.aero.polar_file
    if not name:
        return None
    p = Path(name)
    if p.is_absolute():
        return p
    src = config._source
    if src is not None and (src.parent / p).exists():
        return src.parent / p
    return repo_root() / p


def _polar_error(config: Config, reason: str) -> ConfigError:
    where = config._source if config._source is not None else "<config>"
    return ConfigError(where, [("aero.polar_file", _short(config.aero.polar_file), reason)])


def _read_polar_bytes(config: Config) -> bytes:
    """The polar file's bytes, refusing what is not a small regular file."""
    path = polar_path(config)
    assert path is not None
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise _polar_error(config, f"cannot read {_short(str(path))}: {exc.strerror}") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        if stat.S_ISDIR(mode):
            raise _polar_error(config, f"{_short(str(path))} is a directory, not a polar file")
        raise _polar_error(config, f"{_short(str(path))} is not a regular file (a device, "
                                   "FIFO or socket), not a polar file")
    with os.fdopen(fd, "rb") as fh:
        data = fh.read(MAX_POLAR_BYTES + 1)
    if len(data) > MAX_POLAR_BYTES:
        raise _polar_error(config, f"larger than {MAX_POLAR_BYTES} bytes: not a polar file")
    return data


def reference_mach(config: Config) -> float:
    """The Mach number a C81 polar is read at: ``aero.polar_mach``, else the rotor's 0.75 R
    Mach number ``Omega 0.75 R / a`` (hover)."""
    if config.aero.polar_mach is not None:
        return config.aero.polar_mach
    omega = config.flight.rotor_speed_rpm * 2.0 * math.pi / 60.0
    return 0.75 * omega * config.rotor.radius / config.flight.speed_of_sound


def polar_conditions(config: Config) -> Any:
    """Reynolds and Mach numbers of the rotor's 0.75 R section in hover (for `rotorid
    polar`): :class:`rotorid.aero.neuralfoil_polar.RotorConditions`."""
    from rotorid.aero.neuralfoil_polar import rotor_conditions

    blade = _blade_spec(config.blade)
    r0 = config.rotor.radius - config.blade.length
    chord = float(np.interp(0.75 * config.rotor.radius - r0, blade.span, blade.chord))
    omega = config.flight.rotor_speed_rpm * 2.0 * math.pi / 60.0
    return rotor_conditions(omega, config.rotor.radius, chord, config.flight.air_density,
                            config.flight.air_viscosity, config.flight.speed_of_sound)


def _read_polar(config: Config) -> spec.PolarSpec:
    from rotorid.aero.polar import read_polar

    path = polar_path(config)
    assert path is not None
    data = _read_polar_bytes(config)
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _polar_error(config, f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                                   f"{exc.start}): not a polar file") from None
    try:
        return read_polar(path, reference_mach(config))
    except (OSError, ValueError) as exc:
        # The reader quotes the offending line: keep the message short and on one line.
        reason = " ".join(str(exc).split())
        raise _polar_error(config, reason if len(reason) <= 200 else reason[:197] + "...") from None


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


def _trim_spec(t: TrimConfig | None) -> spec.TrimSpec | None:
    if t is None:
        return None
    return spec.TrimSpec(
        flapping=t.flapping, thrust=t.thrust_N, tolerance=math.radians(t.tolerance_deg),
        thrust_tolerance=t.thrust_tolerance, max_revolutions=t.max_revolutions,
        start_revolutions=t.start_revolutions, gain=t.gain,
        revolutions_per_update=t.revolutions_per_update,
    )


def to_problem(config: Config) -> spec.Problem:
    """Convert a validated config into the frozen :class:`rotorid.spec.Problem`."""
    c = config
    polar = _read_polar(c) if c.aero.polar_file else None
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
        shaft_tilt=math.radians(c.flight.shaft_tilt_deg),
        cyclic_cos=math.radians(c.flight.cyclic_deg.cos),
        cyclic_sin=math.radians(c.flight.cyclic_deg.sin),
        trim=_trim_spec(c.flight.trim),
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
        inflow_model=c.aero.inflow.model,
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
            parameter_scale=(() if c.user_model.parameter_scale is None else tuple(
                (k, float(v)) for k, v in c.user_model.parameter_scale.model_dump().items()
                if v != 1.0)),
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
            dummy_measurements=(f.dummy_measurements if isinstance(f.dummy_measurements, bool)
                                else tuple(f.dummy_measurements)),
            dummy_std=f.dummy_std,
            gain=f.gain,
            steady_tolerance=f.steady_tolerance,
            update_form=f.update_form,
            smoother=f.smoother,
            input_model=f.input_model,
            input_harmonics=f.input_harmonics if f.input_model == "harmonic" else 0,
            q_input_harmonics=(
                () if f.input_model != "harmonic"
                else tuple(f.q_input_harmonics) if f.q_input_harmonics is not None
                else (f.q_input,) * (f.input_harmonics + 1)
            ),
        ),
        lift=spec.LiftSpec(n_stations=c.lift.n_stations,
                           band_nis_calibration=c.lift.band_nis_calibration,
                           band_model_error=c.lift.band_model_error),
    )


def load_problem(path: str | Path) -> spec.Problem:
    """Read, validate and convert a config file in one go."""
    return to_problem(load_config(path))
