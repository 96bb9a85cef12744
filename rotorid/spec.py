"""Plain frozen dataclasses the numerical core receives.

The YAML configuration is validated by pydantic in :mod:`rotorid.config` and then
converted into these objects (SI units everywhere, angles in radians). Nothing in the
numerical core re-validates: by the time a spec exists its values are physical.

Frames and sign conventions (see ``docs/model.md``)
---------------------------------------------------
* Fixed (inertial) frame: ``z`` up along the shaft, gravity along ``-z``.
* The hub turns about ``+z`` at ``omega``; blade ``b`` (0-based) sits at azimuth
  ``psi_b(t) = omega t + 2 pi b / n_blades``.
* Hub-rotating frame of blade ``b``: ``i1`` radial outward, ``i3 = z``,
  ``i2 = i3 x i1`` (the direction the blade moves in).
* Blade section frame: ``x`` along the span (outward), ``y`` along the chord towards
  the leading edge, ``z`` normal to the chord.
* Hinges, in the order they appear from the hub: ``lag`` is a rotation about the local
  ``+z`` axis (positive = lead, towards ``+i2``); ``flap`` a rotation about the local
  ``-y`` axis (positive = tip up); ``pitch`` a rotation about the local ``+x`` axis
  (positive = nose up), held at the collective.
* Spanwise coordinate ``s`` runs from the blade root (the pitch bearing, radius
  ``root_radius``) to the tip; the rotor radius is ``root_radius + length``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from rotorid.estimation.input_model import InputModel

HingeKind = Literal["lag", "flap", "pitch"]
Quantity = Literal["position", "velocity", "strain", "bending_moment", "acceleration"]
Direction = Literal["x", "y", "z", "flap", "lag", "spanwise", "chordwise", "normal"]
Frame = Literal["fixed", "rotating", "local"]

#: Quantities measured at a user-model body centre (the seed's Tables 2-3).
KINEMATIC_QUANTITIES = ("position", "velocity")
#: Quantities measured at a radial station of the blade (feasible sensors).
STATION_QUANTITIES = ("strain", "bending_moment", "acceleration")
#: UDUNITS string of each quantity.
QUANTITY_UNITS = {
    "position": "m",
    "velocity": "m/s",
    "strain": "1",
    "bending_moment": "N m",
    "acceleration": "m/s2",
}


@dataclass(frozen=True)
class HingeSpec:
    """One root hinge.

    Attributes
    ----------
    kind : {"lag", "flap", "pitch"}
    offset : float, m
        Distance of the hinge from the hub centre along the undeformed blade axis.
    damping : float, N m s/rad
        Linear viscous damper on the hinge rotation (ignored for ``pitch``, which is
        held at the collective).
    """

    kind: HingeKind
    offset: float
    damping: float = 0.0


@dataclass(frozen=True)
class BladeSpec:
    """Structural blade properties, tabulated along the span.

    All arrays have shape ``(n_s,)`` and are sampled at ``span`` (m, from the blade root
    at the pitch bearing, strictly increasing, first value 0, last value ``length``);
    properties are linearly interpolated in between. A uniform blade has two rows.

    Attributes
    ----------
    length : float, m
    span : ndarray, shape (n_s,), m
    mass_per_length : ndarray, kg/m
    chord : ndarray, m
    EA : ndarray, N
    GAy, GAz : ndarray, N
        Shear stiffness in the chordwise (y) and normal (z) directions.
    GJ : ndarray, N m^2
    EIyy, EIzz : ndarray, N m^2
        Bending stiffness about the section y axis (flap bending) and z axis (lag bending).
    inertia_x, inertia_y, inertia_z : ndarray, kg m
        Section mass moments of inertia per unit length about the section axes.
    """

    length: float
    span: np.ndarray
    mass_per_length: np.ndarray
    chord: np.ndarray
    EA: np.ndarray
    GAy: np.ndarray
    GAz: np.ndarray
    GJ: np.ndarray
    EIyy: np.ndarray
    EIzz: np.ndarray
    inertia_x: np.ndarray
    inertia_y: np.ndarray
    inertia_z: np.ndarray

    def at(self, name: str, s: np.ndarray | float) -> np.ndarray:
        """Linearly interpolate property ``name`` at span positions ``s`` (m from root)."""
        return np.interp(s, self.span, getattr(self, name))

    @property
    def mass(self) -> float:
        """Total blade mass, kg."""
        return float(np.trapezoid(self.mass_per_length, self.span))


@dataclass(frozen=True)
class TrimSpec:
    """Trim controller settings (:mod:`rotorid.aero.trim`).

    Attributes
    ----------
    flapping : bool
        Cyclic pitch drives the first-harmonic flapping (beta1c, beta1s, relative to the
        shaft) to zero.
    thrust : float or None, N
        Thrust target along the shaft, reached with the collective (None: collective held).
    tolerance : float, rad
        Flapping harmonics below this count as trimmed.
    thrust_tolerance : float
        Relative thrust error below this counts as trimmed.
    max_revolutions : int
        The controller acts for at most this many revolutions after its first update.
    start_revolutions : float
        Revolutions after the aerodynamic ramp before the first update.
    gain : float
        Fraction of the Newton correction applied per update (0 < gain <= 1).
    revolutions_per_update : int
        Revolutions between updates (the last one of them is measured).
    """

    flapping: bool = True
    thrust: float | None = None
    tolerance: float = 8.726646259971648e-4  # 0.05 deg
    thrust_tolerance: float = 0.005
    max_revolutions: int = 30
    start_revolutions: float = 1.0
    gain: float = 0.7
    revolutions_per_update: int = 2


@dataclass(frozen=True)
class RotorSpec:
    """Rotor geometry and flight condition.

    Attributes
    ----------
    n_blades : int
    root_radius : float, m
        Radius of the blade root (the outermost hinge, normally the pitch bearing).
    radius : float, m
        Rotor radius ``R = root_radius + blade.length``.
    hinges : tuple of HingeSpec
        Ordered from the hub outwards (increasing offset).
    blade : BladeSpec
    omega : float, rad/s
        Rotor speed.
    collective : float, rad
        Collective pitch angle theta.
    gravity : float, m/s^2
        Magnitude of gravity (acts along -z).
    air_density : float, kg/m^3
    advance_ratio : float
        mu of seed eq. 18, ``V cos(alpha_s) / (Omega R)`` (0 in hover).
    shaft_tilt : float, rad
        alpha_s, forward positive, about the hub y axis (``docs/forward_flight.md``).
    cyclic_cos, cyclic_sin : float, rad
        theta1c, theta1s: the pitch of blade b is
        ``collective + cyclic_cos cos(psi_b) + cyclic_sin sin(psi_b)`` (start values of the
        trim when ``trim`` is set).
    trim : TrimSpec or None
        Trim controller acting during the run (None: controls held).
    """

    n_blades: int
    root_radius: float
    radius: float
    hinges: tuple[HingeSpec, ...]
    blade: BladeSpec
    omega: float
    collective: float
    gravity: float
    air_density: float
    advance_ratio: float = 0.0
    shaft_tilt: float = 0.0
    cyclic_cos: float = 0.0
    cyclic_sin: float = 0.0
    trim: TrimSpec | None = None

    @property
    def lambda_inf(self) -> float:
        """Free-stream inflow ratio through the disk ``mu tan(alpha_s)`` (down positive)."""
        return float(self.advance_ratio * np.tan(self.shaft_tilt))

    @property
    def disk_area(self) -> float:
        """Rotor disk area ``pi R^2``, m^2."""
        return float(np.pi * self.radius**2)

    def hinge(self, kind: HingeKind) -> HingeSpec | None:
        """The hinge of the given kind, or None."""
        for h in self.hinges:
            if h.kind == kind:
                return h
        return None


@dataclass(frozen=True)
class PolarSpec:
    """Tabulated airfoil polar.

    Attributes
    ----------
    alpha : ndarray, shape (n,), rad
        Strictly increasing angle of attack.
    cl, cd : ndarray, shape (n,)
        Lift and drag coefficients.
    source : str
        Citation of the data.
    """

    alpha: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    source: str = ""


@dataclass(frozen=True)
class AeroSpec:
    """Blade-element aerodynamics (seed Section 4).

    Attributes
    ----------
    lift_model : {"linear", "polar"}
        ``linear``: C_L = lift_slope * alpha (the seed); ``polar``: interpolate ``polar``.
    lift_slope : float, 1/rad
    drag_model : {"constant", "polar"}
    drag_coefficient : float
        Constant profile drag coefficient C_D0 (used when ``drag_model == "constant"``).
    polar : PolarSpec or None
    inflow_tolerance : float
        Absolute tolerance on lambda_i for the Newton iteration on seed eq. 18.
    inflow_max_iterations : int
    inflow_time_constant : float, s
        First-order lag on lambda_i (0: no lag, lambda_i follows the thrust each step).
    inflow_model : {"uniform", "drees", "pitt_peters"}
        Inflow field over the disk (:mod:`rotorid.aero.forward`).
    """

    lift_model: Literal["linear", "polar"] = "linear"
    lift_slope: float = 2.0 * np.pi
    drag_model: Literal["constant", "polar"] = "constant"
    drag_coefficient: float = 0.0
    polar: PolarSpec | None = None
    inflow_tolerance: float = 1e-12
    inflow_max_iterations: int = 50
    inflow_time_constant: float = 0.0
    inflow_model: Literal["uniform", "drees", "pitt_peters"] = "uniform"


@dataclass(frozen=True)
class UserModelSpec:
    """Finite-segment user model settings (seed Sections 3 and 5).

    Attributes
    ----------
    bodies_per_blade : int
        N_b rigid bodies per blade, named ``elem1`` ... ``elemN_b`` root to tip.
    bdf_order : {1, 2}
    structural_damping : float, s
        Stiffness-proportional damping coefficient beta: D = beta K on every elastic element.
    newton_tolerance : float
        Convergence tolerance on the scaled Newton residual.
    newton_max_iterations : int
    corotating_bdf : bool
        Apply the BDF formula to the states' components in the hub-rotating frame
        (exact for rigid rotation, same order); False is the seed's plain fixed-frame
        formula, whose numerical damping of the rotation biases the lag angle.
    parameter_scale : tuple of (str, float)
        Factors on the user's parameters (``user_model.parameter_scale``), applied by
        :func:`user_rotor` and :func:`user_aero` to the user model, the filter and the lift
        reconstruction, never to the reference.
    """

    bodies_per_blade: int = 4
    bdf_order: Literal[1, 2] = 1
    structural_damping: float = 1e-4
    newton_tolerance: float = 1e-10
    newton_max_iterations: int = 20
    corotating_bdf: bool = True
    #: ``(name, factor)`` of :data:`PARAMETER_SCALE_KEYS`: the user's model error
    #: (:func:`user_rotor`, :func:`user_aero`); empty: the reference's parameters.
    parameter_scale: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class SimulationSpec:
    """Time grid and load ramps.

    Attributes
    ----------
    dt : float, s
    duration : float, s
    gravity_ramp : float, s
        Gravity rises from 0 to full along a C1 ramp over this time.
    aero_ramp : float, s
        Aerodynamic loads rise from 0 to full along a C1 ramp over this time.
    """

    dt: float
    duration: float
    gravity_ramp: float
    aero_ramp: float

    @property
    def n_steps(self) -> int:
        """Number of time steps (the time grid has ``n_steps + 1`` points)."""
        return int(round(self.duration / self.dt))

    @property
    def time(self) -> np.ndarray:
        """Time grid, shape (n_steps + 1,), s."""
        return np.arange(self.n_steps + 1) * self.dt


def c1_ramp(t: np.ndarray | float, t_ramp: float) -> np.ndarray | float:
    """C1 smooth ramp from 0 (t <= 0) to 1 (t >= t_ramp): 3 x^2 - 2 x^3 with x = t / t_ramp.

    Both the user model and the reference model use exactly this ramp for gravity and
    aerodynamics, so that their transients are comparable.
    """
    if t_ramp <= 0.0:
        return np.ones_like(t) if isinstance(t, np.ndarray) else 1.0
    x = np.clip(np.asarray(t, dtype=float) / t_ramp, 0.0, 1.0)
    y = x * x * (3.0 - 2.0 * x)
    return y if isinstance(t, np.ndarray) else float(y)


@dataclass(frozen=True)
class SensorSpec:
    """One sensor channel, replicated on every blade.

    Attributes
    ----------
    body : str or None
        ``elem1`` ... ``elemN_b`` for the kinematic quantities (position, velocity), measured
        at the body's centre of mass (on the blade axis); None for station quantities.
    quantity : {"position", "velocity", "strain", "bending_moment", "acceleration"}
    direction : str
        ``x``, ``y``, ``z`` for position and velocity (axes of ``frame``); ``flap`` (bending
        out of the chord plane) or ``lag`` (bending in the chord plane) for strain and
        bending moment; ``spanwise``, ``chordwise`` or ``normal`` (the blade section's local
        axes x, y, z at the station, deformed) for acceleration.
    frame : {"fixed", "rotating", "local"}
        ``fixed``: inertial axes (as the seed); ``rotating``: the blade's hub-rotating
        axes i1, i2, i3; ``local``: the blade section's own axes at the station (strain,
        bending moment, acceleration).
    radius : float or None, m
        Radial station from the hub centre of a strain gauge, moment bridge or
        accelerometer (between the blade root and the tip); None for kinematic sensors.
    gauge_offset : float or None, m
        Distance of a strain gauge from the section's neutral axis (along the section normal
        for flap, along the chord for lag); resolved from the config's default (half the
        section thickness) before the spec is built. None for other quantities.

    Notes
    -----
    An accelerometer measures the specific force ``R_s^T (a - g)`` in its own axes (a
    DC-response sensor: the centripetal ``Omega^2 r`` is part of the signal).
    """

    body: str | None
    quantity: Quantity
    direction: Direction
    frame: Frame = "fixed"
    radius: float | None = None
    gauge_offset: float | None = None

    @property
    def is_kinematic(self) -> bool:
        """True for position and velocity sensors at a body centre."""
        return self.quantity in KINEMATIC_QUANTITIES

    @property
    def body_index(self) -> int:
        """0-based body index along the blade (kinematic sensors only)."""
        if self.body is None:
            raise ValueError(f"a {self.quantity} sensor sits at a radius, not on a body")
        return int(self.body.removeprefix("elem")) - 1

    @property
    def location(self) -> str:
        """``elemK`` for a kinematic sensor, ``r<radius in m>`` for a station sensor."""
        return self.body if self.body is not None else f"r{self.radius:.6g}"

    @property
    def units(self) -> str:
        """UDUNITS string of the measured quantity (``1`` for strain)."""
        return QUANTITY_UNITS[self.quantity]

    def channel_name(self, blade: int) -> str:
        """Unique channel name, e.g. ``blade0/elem3/position/z/fixed`` or
        ``blade1/r2.5/strain/flap/local``."""
        return f"blade{blade}/{self.location}/{self.quantity}/{self.direction}/{self.frame}"


@dataclass(frozen=True)
class LayoutSpec:
    """A named sensor layout (e.g. the seed's Table 2 or Table 3)."""

    name: str
    sensors: tuple[SensorSpec, ...]


@dataclass(frozen=True)
class NoiseSpec:
    """Gaussian measurement noise.

    Attributes
    ----------
    position_std : float, m
    velocity_std : float, m/s
    seed : int
        Seed of the ``numpy.random.Generator`` that draws the noise.
    strain_std : float, - (strain)
    moment_std : float, N m
    acceleration_std : float, m/s^2
    """

    position_std: float
    velocity_std: float
    seed: int
    strain_std: float = 1e-6
    moment_std: float = 10.0
    acceleration_std: float = 0.5

    def std(self, quantity: str) -> float:
        """Standard deviation of the noise of one quantity, in its SI unit."""
        return {
            "position": self.position_std,
            "velocity": self.velocity_std,
            "strain": self.strain_std,
            "bending_moment": self.moment_std,
            "acceleration": self.acceleration_std,
        }[quantity]


@dataclass(frozen=True)
class FilterSpec:
    """Augmented Kalman filter tuning (seed Sections 2 and 3.1).

    Attributes
    ----------
    unknown_inputs : tuple of str
        Bodies whose lift force is estimated (on every blade), e.g. ("elem3", "elem4").
    q_position, q_velocity : float
        Process-noise variance per step of position-level (m^2 or rad^2) and
        velocity-level (m^2/s^2 or rad^2/s^2) states.
    q_input : float, N^2
        Random-walk variance per step of each unknown input (eq. 10-11).
    r_scale : float
        R = r_scale * diag(noise std^2).
    p0_position, p0_velocity : float
        Initial covariance of position- and velocity-level states.
    p0_input : float, N^2
    initial_input : float, N
        Initial guess of each unknown input.
    initial_hinge_angles : tuple of (str, float)
        Initial hinge angles of the filter state, ``(kind, rad)`` pairs, the same on every
        blade; hinges not listed start at zero.
    dummy_measurements : bool or tuple of str
        Add zero-displacement dummy measurements (Naets et al. 2015): to every layout
        (True) or to the named layouts only (see :meth:`dummy_for`).
    dummy_std : float, m
    gain : {"steady", "full"}
        ``steady``: the Riccati solution's (or revolution-periodic) gain and covariance
        on a settled stationary stretch (:mod:`rotorid.estimation.riccati`), ``full``: the
        covariance propagated at every step
        (:func:`rotorid.estimation._rotor_kernels.filter_steps`).
    steady_tolerance : float
        Engagement and check test of the steady gain (see ``docs/filter.md``).
    update_form : {"symmetric", "joseph"}
        Covariance update of the compiled loop's full steps:
        :func:`rotorid.estimation._rotor_kernels.symmetric_update_sparse` (``P - U^T U``)
        or :func:`~rotorid.estimation._rotor_kernels.joseph_update_sparse`; ``gain:
        steady`` always uses the symmetric form.
    smoother : bool
        Also run the fixed-interval RTS smoother (:mod:`rotorid.estimation.smoother`).
    input_model : {"random_walk", "harmonic"}
        The unknown inputs' model (:mod:`rotorid.estimation.input_model`).
    input_harmonics : int
        ``H`` of the harmonic model (0 for the random walk).
    q_input_harmonics : tuple of float, N^2
        Random-walk variance per step of the harmonic coefficients of harmonic 0 .. H.
    """

    unknown_inputs: tuple[str, ...] = ("elem3", "elem4")
    q_position: float = 1e-12
    q_velocity: float = 1e-6
    q_input: float = 1.0
    r_scale: float = 1.0
    p0_position: float = 1e-6
    p0_velocity: float = 1e-4
    p0_input: float = 1e4
    initial_input: float = 0.0
    initial_hinge_angles: tuple[tuple[str, float], ...] = ()
    dummy_measurements: bool | tuple[str, ...] = False
    dummy_std: float = 1e-2
    gain: str = "full"
    steady_tolerance: float = 1e-3
    update_form: str = "symmetric"
    smoother: bool = False
    input_model: str = "random_walk"
    input_harmonics: int = 0
    q_input_harmonics: tuple[float, ...] = ()

    def inputs(self) -> InputModel:
        """The input model as :class:`rotorid.estimation.input_model.InputModel`."""
        from rotorid.estimation.input_model import InputModel

        return InputModel(self.input_model, self.input_harmonics, self.q_input_harmonics)

    def dummy_for(self, layout: str) -> bool:
        """True if layout ``layout`` gets the dummy measurements."""
        d = self.dummy_measurements
        return d if isinstance(d, bool) else layout in d


@dataclass(frozen=True)
class LiftSpec:
    """Lift reconstruction (seed Section 5.3).

    Attributes
    ----------
    n_stations : int
        Stations from the blade root to the tip at which dL(r) is evaluated.
    band_nis_calibration : bool
        Scale the filter covariances of the bands by the NIS factor
        (:func:`rotorid.band.nis_variance_factor`).
    band_model_error : bool
        Add the model-error terms of :mod:`rotorid.band` to the lift and input bands.
    """

    n_stations: int = 50
    band_nis_calibration: bool = True
    band_model_error: bool = True


@dataclass(frozen=True)
class ReferenceSpec:
    """Independent-engine reference model.

    Attributes
    ----------
    engine : {"exudyn"}
    nodes_per_blade : int
        Beam nodes per blade (the config schema defaults to 25, docs/modes.md; this
        dataclass keeps 5, the seed's MBDyn mesh, for direct constructions).
    aero_gauss_points : int
        Gauss points per beam element at which the aerodynamic loads are evaluated.
    spectral_radius : float
        Generalized-alpha spectral radius at infinity.
    prestressed_start : bool
        Start the turning blades in the axial equilibrium of their centrifugal load (the
        beam's own discrete statics) instead of straight and unstressed, so that the
        spin-up starts no axial vibration (which strain gauges and spanwise
        accelerometers see; docs/sensors.md).
    """

    engine: Literal["exudyn"] = "exudyn"
    nodes_per_blade: int = 5
    aero_gauss_points: int = 4
    spectral_radius: float = 0.8
    prestressed_start: bool = False


@dataclass(frozen=True)
class Problem:
    """Everything the numerical core needs, assembled from one validated config."""

    rotor: RotorSpec
    aero: AeroSpec
    user_model: UserModelSpec
    reference: ReferenceSpec
    simulation: SimulationSpec
    layouts: tuple[LayoutSpec, ...] = field(default_factory=tuple)
    noise: NoiseSpec | None = None
    filter: FilterSpec = field(default_factory=FilterSpec)
    lift: LiftSpec = field(default_factory=LiftSpec)

    def layout(self, name: str) -> LayoutSpec:
        """The layout called ``name`` (KeyError naming the known ones otherwise)."""
        for lay in self.layouts:
            if lay.name == name:
                return lay
        known = ", ".join(lay.name for lay in self.layouts) or "none"
        raise KeyError(f"unknown sensor layout {name!r}; the config defines: {known}")


def rotor_out_of_hover(rotor: RotorSpec) -> bool:
    """Whether the rotor itself is out of hover (advance ratio, shaft tilt, cyclic pitch or
    trim: the ``flight.*`` features of :func:`forward_flight_features`; the inflow model is
    the aerodynamics', which the estimator's model leaves out)."""
    return (rotor.advance_ratio > 0.0 or rotor.shaft_tilt != 0.0 or rotor.cyclic_cos != 0.0
            or rotor.cyclic_sin != 0.0 or rotor.trim is not None)


def forward_flight_features(rotor: RotorSpec, aero: AeroSpec) -> tuple[tuple[str, str], ...]:
    """The config fields that take the rotor out of the seed's hover case.

    Returns ``(dotted config field, value)`` for every forward-flight feature in use:
    ``flight.advance_ratio > 0``, a shaft tilt, cyclic pitch, trim or a non-uniform inflow
    model. Empty in hover with uniform inflow, the case the estimation and the lift
    reconstruction support (issue 14 extends them).
    """
    out = []
    if rotor.advance_ratio > 0.0:
        out.append(("flight.advance_ratio", f"{rotor.advance_ratio:g}"))
    if rotor.shaft_tilt != 0.0:
        out.append(("flight.shaft_tilt_deg", f"{np.degrees(rotor.shaft_tilt):g}"))
    if rotor.cyclic_cos != 0.0 or rotor.cyclic_sin != 0.0:
        out.append(("flight.cyclic_deg", f"{{cos: {np.degrees(rotor.cyclic_cos):g}, "
                    f"sin: {np.degrees(rotor.cyclic_sin):g}}}"))
    if rotor.trim is not None:
        out.append(("flight.trim", "set"))
    if aero.inflow_model != "uniform":
        out.append(("aero.inflow.model", aero.inflow_model))
    return tuple(out)


#: The user-model parameters ``user_model.parameter_scale`` may scale.
PARAMETER_SCALE_KEYS = ("EIyy", "EIzz", "GJ", "EA", "mass", "lift_slope", "hinge_damping")


def user_rotor(rotor: RotorSpec, scale: tuple[tuple[str, float], ...]) -> RotorSpec:
    """The rotor as the user's model believes it: structural factors of ``scale`` applied.

    ``EIyy``, ``EIzz``, ``GJ`` scale those stiffnesses, ``EA`` the axial and shear
    stiffnesses, ``mass`` the mass per length and the section inertias (so the blade's
    mass and its rotary inertia scale alike), ``hinge_damping`` every hinge's damper.
    ``lift_slope`` is aerodynamic (:func:`user_aero`). Empty ``scale``: ``rotor`` itself.
    """
    if not scale:
        return rotor
    import dataclasses

    f = dict(scale)
    unknown = sorted(set(f) - set(PARAMETER_SCALE_KEYS))
    if unknown:
        raise ValueError(f"unknown parameter_scale keys {unknown}")
    b = rotor.blade
    m = f.get("mass", 1.0)
    ea = f.get("EA", 1.0)
    blade = dataclasses.replace(
        b, EIyy=b.EIyy * f.get("EIyy", 1.0), EIzz=b.EIzz * f.get("EIzz", 1.0),
        GJ=b.GJ * f.get("GJ", 1.0), EA=b.EA * ea, GAy=b.GAy * ea, GAz=b.GAz * ea,
        mass_per_length=b.mass_per_length * m, inertia_x=b.inertia_x * m,
        inertia_y=b.inertia_y * m, inertia_z=b.inertia_z * m,
    )
    hd = f.get("hinge_damping", 1.0)
    hinges = tuple(dataclasses.replace(h, damping=h.damping * hd) for h in rotor.hinges)
    return dataclasses.replace(rotor, blade=blade, hinges=hinges)


def user_aero(aero: AeroSpec, scale: tuple[tuple[str, float], ...]) -> AeroSpec:
    """The aerodynamics as the user's model believes them (``lift_slope`` of ``scale``)."""
    f = dict(scale).get("lift_slope", 1.0)
    if f == 1.0:
        return aero
    import dataclasses

    return dataclasses.replace(aero, lift_slope=aero.lift_slope * f)
