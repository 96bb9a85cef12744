"""The augmented Kalman filter on the finite-segment rotor (seed Sections 3.1 and 5.2).

The filter's model is the user model **without** embedded aerodynamics: gravity, the
prescribed hub rotation, and the unknown lift forces ``p`` on the bodies named in
``FilterSpec.unknown_inputs`` (each along its body's local z axis at the aerodynamic
centre), a zeroth-order random walk appended to the state (seed eq. 10-11). All other
aerodynamic forces are left out and the filter must compensate, as in the seed.

Structure exploited
-------------------
With the hub motion prescribed and no aerodynamic coupling in the filter's model, blades
are dynamically independent; every blade carries its own sensors and inputs, and P0, Q, R
are block-diagonal by blade. The augmented filter therefore decomposes *exactly* into one
filter per blade (no approximation: the cross-covariances stay zero). Each blade filter has
the state ``x_b = z_b = [q_b, v_b, mu_b]`` of seed eq. 9 (this formulation has no
velocity-level constraint, see :mod:`rotorid.multibody.system`).

Transition
----------
Prediction is one BDF step of the GGL residual with ``p`` held (modified Newton, reusing
the previous step's factorised Newton matrix, from a predictor that linearises the
previous step); the step Jacobians come from the implicit function theorem on that same
discrete residual with the exact analytic Jacobians, evaluated within ``100 x``
``user_model.newton_tolerance`` of the converged state (so ``F`` and ``G`` are exact to
that relative accuracy, 1e-8 by default): ``F = -J_new^{-1} J_prev``,
``G = -J_new^{-1} J_p``. ``J_new`` is factorised by block elimination of the kinematic
rows and only the ``(v, mu)`` rows of ``F`` and ``G`` are formed in the compiled loop
(:mod:`rotorid.estimation._rotor_kernels`, ``docs/performance.md``).

Speed
-----
A blade step is one compiled call (:mod:`rotorid.estimation._rotor_kernels`), and
:func:`run_rotor_filter` runs each blade's whole filter loop (step, covariance
prediction, measurement, update, projection) compiled, in stretches of 200 steps,
one thread per blade when there are several cores (the kernels release the GIL). Steps
with a missing measurement, and any step the compiled loop cannot complete, are redone
by the Python path (:func:`rotorid.estimation.akf.predict` / ``update`` on
:class:`BladeFilterModel`), which handles dropouts and raises the canonical errors.
The compiled loop's update is the optimal gain's symmetric form ``P - U^T U``
(``filter.update_form: symmetric``, the default; ``joseph`` for the Joseph form, which the
Python path always uses). ``filter.gain: steady`` (experimental, ``docs/filter.md``)
stores the gain of a stationary hover stretch (:func:`_steady_tables`).

Measurements
------------
Every sensor kind (body-centre positions and velocities, strain and bending moment at a
station, accelerometers with their input feed-through) is predicted by one kernel,
:func:`rotorid.multibody.sensors.blade_measure`, with exact ``H = [C, D]``; the compiled
loop packs its rows sparse for the Joseph update (``docs/filter.md``).

Time base
---------
The filter steps on a :class:`TimeBase` ``(t_k, psi_k, Omega_k)``: the config's grid at
its constant speed, or a measurement record's own sample times with the hub azimuth and
speed it carries (``rotorid.measurements.hub_motion``). Each step takes its own
``h = t_{k+1} - t_k``; the root joint follows ``psi_{k+1}``, ``Omega_{k+1}``
(``docs/filter.md``, "Time base and hub rotation"). A channel absent on a blade is left
out of that blade's filter; ``R`` may be given per channel
(a record's noise std overrides the per-quantity noise of ``R``). The sensors of every
kind are measured at the record's azimuth ``psi_{k+1}`` and speed ``Omega_{k+1}``.

Forward flight
--------------
The blade pitch follows known pitch controls ``(theta_0, theta_1c, theta_1s)`` per sample
at each blade's azimuth (``run_rotor_filter(..., controls=)``: a rig's recorded commands),
and gravity is along the tilted shaft's hub axes (:func:`filter_gravity`); both in the
compiled loop and in the Python path. ``filter.gain: steady`` falls back to full there
(:data:`STEADY_FORWARD_FLIGHT`). ``docs/filter.md``, "Forward flight".

Constraints
-----------
The only position-level constraints are the Euler-parameter norms. The prediction
satisfies them to the Newton tolerance; after each correction the corrected state is
projected back onto the constraint manifold by normalising every body's Euler parameters
(a first-order-neutral projection: the correction's component along ``p`` is removed), so
the corrected state satisfies them to round-off.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from rotorid.estimation import _rotor_kernels as rk
from rotorid.estimation import smoother as sm
from rotorid.estimation._rotor_kernels import blade_step, full_step_jacobians
from rotorid.estimation.akf import FilterState, check_covariance, predict, update
from rotorid.estimation.errors import FilterDiverged
from rotorid.estimation.input_model import HarmonicInputModel, physical_inputs
from rotorid.estimation.model import MeasureResult, StepResult
from rotorid.estimation.observability import modal_observability, observability_report
from rotorid.multibody.integrator import BDF_COEFFICIENTS, Excitation
from rotorid.multibody.sensors import (
    SensorTable,
    blade_measure,
    dummy_table,
    measure_series,
    sensor_table,
)
from rotorid.multibody.stepper import set_pitch_controls
from rotorid.multibody.system import (
    UserModel,
    blade_azimuth,
    blade_state_slices,
    build_user_model,
    initial_state,
    mass_diagonal,
)
from rotorid.spec import LayoutSpec, Problem, SensorSpec, c1_ramp, rotor_out_of_hover

_AXIS = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class TimeBase:
    """Sample times and hub rotation the filter steps on (a record's own time base).

    Attributes
    ----------
    time : ndarray, shape (n_t,), s
        Strictly increasing; step ``k`` goes from ``time[k]`` to ``time[k + 1]``.
    psi : ndarray, shape (n_t,), rad
        Hub azimuth (of blade 0; blade ``b`` is at ``psi + 2 pi b / n_blades``).
    omega : ndarray, shape (n_t,), rad/s
        Hub speed.
    """

    time: np.ndarray
    psi: np.ndarray
    omega: np.ndarray

    @classmethod
    def uniform(cls, omega: float, dt: float, n_t: int) -> TimeBase:
        """``t_k = k dt`` and the constant speed ``omega`` from azimuth 0 (the config's)."""
        t = np.arange(n_t) * dt
        return cls(t, omega * t, np.full(n_t, float(omega)))


class BladeFilterModel:
    """One blade of the user model as a :class:`rotorid.estimation.model.DiscreteModel`.

    Parameters
    ----------
    model : UserModel
        Built with the filter's input bodies.
    blade : int
    sensors : tuple of SensorSpec
        The layout's sensors (replicated on this blade): any of position, velocity,
        strain, bending_moment, acceleration (:mod:`rotorid.multibody.sensors`).
    dt : float, s
    exc : Excitation
        Gravity ramp (from the first sample time); no aerodynamics.
    dummy_bodies : tuple of int
        0-based bodies whose elastic offset from the hinged chord line gets a dummy
        zero measurement (:meth:`measure_dummy`; Naets et al. 2015 adapted to a coned
        rotor, ``docs/filter.md``).
    timebase : TimeBase, optional
        Sample times, hub azimuth and speed; default ``t_k = k dt`` at the config's
        constant speed. Step ``k`` then has ``h = t_{k+1} - t_k``; the sensors are
        measured at the azimuth and speed of their sample.
    controls : ndarray, shape (n_t, 3), rad, optional
        Known pitch controls ``(theta_0, theta_1c, theta_1s)`` at the samples (forward
        flight: the blade pitch is ``theta_0 + theta_1c cos psi_b + theta_1s sin psi_b`` at
        its azimuth, :func:`rotorid.aero.forward.cyclic_pitch`); step ``k`` and the
        measurement at sample ``k + 1`` use row ``k + 1``. Default: the chain's (the
        config's collective and cyclic, constant).
    gravity_hub : (float, float), m/s^2, optional
        Gravity along the hub's ``-x`` and ``-z`` before the ramp (a tilted shaft,
        :func:`rotorid.aero.forward.gravity_hub`); default ``(0, g)`` along the shaft.
    """

    def __init__(
        self,
        model: UserModel,
        blade: int,
        sensors: tuple[SensorSpec, ...],
        dt: float,
        exc: Excitation,
        dummy_bodies: tuple[int, ...] = (),
        timebase: TimeBase | None = None,
        controls: np.ndarray | None = None,
        gravity_hub: tuple[float, float] | None = None,
    ):
        self.um = model
        self.blade = blade
        self.sensors = sensors
        self.dt = dt
        self.exc = exc
        self.timebase = timebase
        self.controls = None if controls is None else np.ascontiguousarray(controls, float)
        gx, gz = (0.0, model.rotor.gravity) if gravity_hub is None else gravity_hub
        self.gravity_x, self.gravity_z = float(gx), float(gz)
        # this blade's own chain parameters: the known controls are written into them per
        # step (blades run on threads of their own)
        self._chain = model.chain.params.copy()
        self._offset = 2.0 * np.pi * blade / model.n_blades
        self.n_x = model.n_blade_state
        self.n_p = model.n_inputs_per_blade
        self._E = mass_diagonal(model)
        nh, n_b = model.n_hinges, model.n_bodies
        # Modified-Newton matrix: J_new at hub angle _ref[0] by block elimination
        # (_rotor_kernels.factor_newton), valid iff _ref[1] == 1 (kept between steps).
        self._blocks = np.zeros((4, self.n_x // 2, self.n_x // 2))
        self._ref = np.zeros(5)
        self._input_bodies = np.asarray(model.input_bodies, dtype=np.int64)
        a = BDF_COEFFICIENTS[1]
        # model constants of _rotor_kernels.blade_step, from omega to E
        self._consts = (
            model.rotor.omega, model.frame_rate, a[0], a[1], nh, model.bodies.mass,
            model.bodies.inertia, model.c_inner, model.c_outer, model.stiffness,
            model.spec.structural_damping, self._chain, model.chain.damping,
            model.c_ac, self._input_bodies, self._E,
        )
        self._tol = model.spec.newton_tolerance
        self._max_iter = 4 * model.spec.newton_max_iterations
        # the layout as the measurement kernel's table (multibody.sensors.blade_measure)
        self.table = sensor_table(model, sensors)
        self.dummy = dummy_table(model, dummy_bodies)
        # the compiled loop measures channels and dummies with one table
        self.table_all = SensorTable(
            np.concatenate((self.table.kinds, self.dummy.kinds)),
            np.concatenate((self.table.ints, self.dummy.ints)),
            np.concatenate((self.table.floats, self.dummy.floats)),
        )
        # the measurement kernel's constants after (psi, omega), which come per sample
        self._dummy_consts = (
            nh, model.bodies.mass, model.bodies.inertia, model.c_inner,
            model.c_outer, model.stiffness, model.spec.structural_damping,
            self._chain, model.chain.damping, model.c_ac, self._input_bodies,
            self.dummy.kinds, self.dummy.ints, self.dummy.floats,
        )
        self._meas_consts = (
            nh, model.bodies.mass, model.bodies.inertia, model.c_inner,
            model.c_outer, model.stiffness, model.spec.structural_damping,
            self._chain, model.chain.damping, model.c_ac, self._input_bodies,
            self.table.kinds, self.table.ints, self.table.floats,
        )
        self.quat_index = (nh + 7 * np.arange(n_b))[:, None] + 3 + np.arange(4)

    @property
    def _lu(self) -> np.ndarray | None:
        """The stored factorised Newton matrix, None before the first step.

        Assigning None makes the next step start Newton from a fresh Jacobian.
        """
        return self._blocks if self._ref[1] else None

    @_lu.setter
    def _lu(self, value: np.ndarray | None) -> None:
        if value is not None:
            raise ValueError("only None can be assigned (restart Newton from scratch)")
        self._ref[1] = 0.0

    def _time(self, k: int) -> tuple[float, float, float]:
        """``(t_k, hub azimuth of this blade at t_k, hub speed at t_k)``."""
        tb = self.timebase
        if tb is None:
            t = k * self.dt
            return t, blade_azimuth(self.um, self.blade, t), self.um.rotor.omega
        n = tb.time.shape[0]
        if k < n:
            return float(tb.time[k]), float(tb.psi[k]) + self._offset, float(tb.omega[k])
        # past the last sample (the observability check of a one-sample record): go on
        # at the last speed with steps of dt
        dt_k = (k - n + 1) * self.dt
        return (float(tb.time[-1]) + dt_k,
                float(tb.psi[-1] + tb.omega[-1] * dt_k) + self._offset, float(tb.omega[-1]))

    def set_controls(self, k: int) -> None:
        """Write the known pitch controls of sample ``k`` into this blade's chain (none
        given: the chain keeps the config's; past the last sample: the last row)."""
        if self.controls is not None:
            set_pitch_controls(self._chain, self.controls[min(k, self.controls.shape[0] - 1)])

    # -- DiscreteModel -----------------------------------------------------------------
    def step(self, x: np.ndarray, p: np.ndarray, k: int) -> StepResult:
        """One BDF1 step from ``t_k`` with ``p`` held; F, G by the implicit function theorem.

        Newton is modified Newton on the exact Jacobian of the previous step's converged
        state, turned with the hub: the model is equivariant under rotations ``G`` about
        the shaft, so ``J(G z)^{-1} = G J(z)^{-1} G^T`` (see
        :mod:`rotorid.multibody.stepper`). The first guess is ``x`` turned by the hub's
        rotation over the step (exact for a rigidly turning blade; the compiled filter loop
        uses the linearised previous step instead). The exact Jacobians evaluated within
        ``100 tol`` of the solution give F and G, and their factorisation (block
        elimination) is the next step's Newton matrix. One compiled call,
        :func:`rotorid.estimation._rotor_kernels.blade_step`, then
        :func:`~rotorid.estimation._rotor_kernels.full_step_jacobians` for the whole F, G.
        """
        um = self.um
        t_new, psi_new, om_new = self._time(k + 1)
        h = t_new - self._time(k)[0]
        t0 = 0.0 if self.timebase is None else float(self.timebase.time[0])
        ramp = c1_ramp(t_new - t0, self.exc.gravity_ramp) if self.exc.gravity else 0.0
        g_eff = self.gravity_z * ramp if self.exc.gravity else 0.0
        g_x = self.gravity_x * ramp if self.exc.gravity else 0.0
        self.set_controls(k + 1)
        P_body = np.zeros(um.n_bodies)
        P_body[self._input_bodies] = p
        n, m = self.n_x, self.n_x // 2
        z = np.empty(n)
        Phi = np.empty((m, n))
        Gb = np.empty((m, self.n_p))
        ok = blade_step(
            np.ascontiguousarray(x, dtype=float), P_body, t_new, h,
            psi_new, g_eff, om_new, *self._consts[1:], self._tol,
            self._max_iter, self._blocks, self._ref, z, Phi, Gb, np.zeros(m), False,
            np.zeros(n), np.zeros(self.n_p), 0.0, np.zeros(n), False, np.zeros((1, 1)),
            np.zeros((1, 1)), np.zeros(1), 0.0, False, g_x, None, False, 0.0,
        )
        if not ok:
            raise FilterDiverged(f"user-model Newton did not converge (blade {self.blade})", step=k)
        F = np.empty((n, n))
        G = np.empty((n, self.n_p))
        a1 = BDF_COEFFICIENTS[1][1]
        full_step_jacobians(self._blocks, Phi, Gb, -a1 / h, um.frame_rate, h, um.n_hinges,
                            um.n_bodies, F, G)
        return StepResult(z, F, G)

    def measure(self, x: np.ndarray, p: np.ndarray, k: int) -> MeasureResult:
        """Sensor predictions with exact Jacobians ``H = [C, D]``.

        Body-centre positions and velocities are selections of state components (turned
        onto the hub-rotating axes for ``rotating`` sensors); strains and bending moments
        come from the interface springs, accelerations from the DAE's accelerations at
        ``(x, p)`` (``D != 0``): :func:`rotorid.multibody.sensors.blade_measure`, the
        kernel the compiled filter loop calls.
        """
        _, psi, om = self._time(k)
        self.set_controls(k)
        P_body = np.zeros(self.um.n_bodies)
        P_body[self._input_bodies] = p
        n_s = len(self.sensors)
        y = np.empty(n_s)
        H = np.zeros((n_s, self.n_x + self.n_p))
        blade_measure(np.ascontiguousarray(x, dtype=float), P_body, psi, om,
                      *self._meas_consts, y, H, True)
        return MeasureResult(y, H[:, : self.n_x], H[:, self.n_x :])

    def measure_dummy(self, x: np.ndarray, p: np.ndarray, k: int) -> MeasureResult:
        """The dummy pseudo-sensors (elastic offsets of ``dummy_bodies``) and their ``H``."""
        _, psi, om = self._time(k)
        self.set_controls(k)
        P_body = np.zeros(self.um.n_bodies)
        P_body[self._input_bodies] = p
        n_d = self.dummy.kinds.shape[0]
        y = np.empty(n_d)
        H = np.zeros((n_d, self.n_x + self.n_p))
        blade_measure(np.ascontiguousarray(x, dtype=float), P_body, psi, om,
                      *self._dummy_consts, y, H, True)
        return MeasureResult(y, H[:, : self.n_x], H[:, self.n_x :])

    # -- constraint projection ---------------------------------------------------------
    def project(self, x: np.ndarray) -> np.ndarray:
        """Normalise every body's Euler parameters (the position-level constraints)."""
        x = x.copy()
        qp = x[self.quat_index]
        x[self.quat_index] = qp / np.linalg.norm(qp, axis=1, keepdims=True)
        return x

    def state_names(self) -> list[str]:
        """Human-readable names of the blade state components."""
        um = self.um
        kinds = [f"{k}_angle" for k in um.chain.kinds]
        names = list(kinds)
        for i in range(um.n_bodies):
            names += [f"elem{i + 1}.{c}" for c in ("x", "y", "z", "p0", "p1", "p2", "p3")]
        names += [f"{k}_rate" for k in um.chain.kinds]
        for i in range(um.n_bodies):
            names += [f"elem{i + 1}.{c}" for c in ("vx", "vy", "vz", "wx", "wy", "wz")]
        names += [f"elem{i + 1}.mu" for i in range(um.n_bodies)]
        return names


@dataclass(frozen=True)
class RotorEstimate:
    """Everything the estimate stage writes (see ``docs/artefacts.md``)."""

    x: np.ndarray
    p: np.ndarray
    P_diag: np.ndarray
    P_input: np.ndarray
    y_pred: np.ndarray
    y_post: np.ndarray
    innovations: np.ndarray
    nis: np.ndarray
    body_radius: np.ndarray
    position_fixed: np.ndarray
    velocity_fixed: np.ndarray
    position_rotating: np.ndarray
    velocity_rotating: np.ndarray
    velocity_cov_rotating: np.ndarray
    state_names: list[str]
    warnings: list[str]
    constraint_residual: float
    observability: ObservabilitySummary | None = None
    #: Mean modified-Newton iterations and exact Jacobian evaluations per blade step.
    newton_iterations_per_step: float = float("nan")
    jacobians_per_step: float = float("nan")
    #: (n_y,) the diagonal of R used per channel (its unit squared), NaN where absent.
    r_diag: np.ndarray | None = None
    #: (n_y,) whether the channel was used (False: absent on that blade).
    present: np.ndarray | None = None
    #: The sample times and hub rotation the filter stepped on.
    timebase: TimeBase | None = None
    #: ``filter.gain`` and the fraction of blade steps that used the steady gain; the
    #: number of check steps and of those that sent the filter back to the full update.
    gain: str = "full"
    steady_fraction: float = 0.0
    steady_checks: int = 0
    steady_failed_checks: int = 0
    #: (n_t, n_blades) the convergence measure of each full step compared with the table
    #: (``_rotor_kernels._steady_error``), NaN where none was made.
    steady_error: np.ndarray | None = None
    #: The RTS smoother's estimates (``filter.smoother``), None when not smoothed.
    smoothed: SmoothedEstimate | None = None
    #: ``filter.input_model`` and its ``H`` (0 for the random walk); with the harmonic
    #: model the coefficients ``c`` (n_t, n_blades, n_p (2H + 1)) N, input-major
    #: (:mod:`rotorid.estimation.input_model`), and their covariance (..., n_c, n_c) N^2
    #: (``p`` and ``P_input`` are then ``T(psi_b) c`` and ``T P_c T^T``).
    input_model: str = "random_walk"
    input_harmonics: int = 0
    input_coefficients: np.ndarray | None = None
    input_coefficients_cov: np.ndarray | None = None
    #: (n_t, 3) rad, the known pitch controls the filter's model followed, None when it
    #: held the config's (hover).
    controls: np.ndarray | None = None


@dataclass(frozen=True)
class SmoothedEstimate:
    """Fixed-interval smoothed estimates (:mod:`rotorid.estimation.smoother`).

    The arrays have the shapes and units of the filtered ones in :class:`RotorEstimate`
    (``x`` (n_t, n_blades, n_x), ``p`` (n_t, n_blades, n_p) N, ``P_diag``, ``P_input``,
    body positions/velocities (n_t, n_blades, n_bodies, 3) m, m/s, and the covariance of
    the rotating ``[v_i2, v_i3]`` (n_t, n_blades, 2 n_bodies, 2 n_bodies) m^2/s^2).

    Attributes
    ----------
    wall_seconds : float, s
        Wall time of the backward pass (segment replays included).
    segment : int
        Steps per checkpointed segment.
    """

    x: np.ndarray
    p: np.ndarray
    P_diag: np.ndarray
    P_input: np.ndarray
    position_fixed: np.ndarray
    velocity_fixed: np.ndarray
    position_rotating: np.ndarray
    velocity_rotating: np.ndarray
    velocity_cov_rotating: np.ndarray
    wall_seconds: float
    segment: int


def _covariances(pb: Problem, n_x: int, n_p: int, v0: int, mu0: int, n_y: int, sensors):
    f = pb.filter
    q = np.full(n_x + n_p, f.q_position)
    q[v0:mu0] = f.q_velocity
    q[mu0:n_x] = f.q_position
    q[n_x:] = f.q_input
    p0 = np.full(n_x + n_p, f.p0_position)
    p0[v0:mu0] = f.p0_velocity
    p0[mu0:n_x] = f.p0_position
    p0[n_x:] = f.p0_input
    assert pb.noise is not None
    std = np.array([pb.noise.std(s.quantity) for s in sensors])
    return q, np.diag(p0), f.r_scale * std**2


def run_rotor_filter(
    pb: Problem,
    layout: LayoutSpec,
    ys: np.ndarray,
    progress: Callable[[int], None] | None = None,
    timebase: TimeBase | None = None,
    present: np.ndarray | None = None,
    noise_std: np.ndarray | None = None,
    smooth: bool | None = None,
    segment: int | None = None,
    controls: np.ndarray | None = None,
) -> RotorEstimate:
    """Run the per-blade augmented Kalman filters on the measurements of ``layout``.

    Parameters
    ----------
    pb : Problem
    layout : LayoutSpec
    ys : ndarray, shape (n_t, n_blades * n_sensors)
        Measurements, blade-major (blade 0's channels in layout order first); row 0 is
        at the first sample time and is not used (the filter starts from the initial
        state there).
    progress : callable, optional
    timebase : TimeBase, optional
        The samples' times and the hub's azimuth and speed (a record's own time base);
        default the config's grid ``k dt`` at its constant rotor speed.
    present : ndarray of bool, shape (n_blades * n_sensors,), optional
        False for a channel the blade does not have (a failed gauge): that blade's filter
        is built without the sensor (no update from it). Every blade needs one channel.
    noise_std : ndarray, shape (n_blades * n_sensors,), optional
        Noise standard deviation per channel (its unit); NaN entries take the config's
        ``noise`` for the quantity. ``R = r_scale * std^2``.
    smooth : bool, optional
        Also run the fixed-interval RTS smoother (:mod:`rotorid.estimation.smoother`;
        ``RotorEstimate.smoothed``); default ``pb.filter.smoother``.
    segment : int, optional
        Smoother segment (steps, a multiple of 200) between checkpoints; default the
        memory-optimal :func:`rotorid.estimation.smoother.segment_steps`.
    controls : ndarray, shape (n_t, 3), rad, optional
        Known pitch controls ``(theta_0, theta_1c, theta_1s)`` at the samples (a rig's or a
        flight test's recorded swashplate commands; ``docs/filter.md``, "Forward flight"):
        the filter's blade pitch follows them at each blade's azimuth. Default: the
        config's collective and cyclic, held. Gravity is along the tilted shaft's hub
        axes (``flight.shaft_tilt_deg``, :func:`rotorid.aero.forward.gravity_hub`).

    Returns
    -------
    RotorEstimate

    Raises
    ------
    FilterDiverged
        Naming the blade, the step and the time.
    """
    from threadpoolctl import threadpool_limits

    # Small dense matrices (~60): a threaded BLAS only adds synchronisation overhead.
    with threadpool_limits(limits=1, user_api="blas"):
        return _run(pb, layout, ys, progress, timebase, present, noise_std,
                    pb.filter.smoother if smooth is None else smooth, segment, controls)


def _usable_cores() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one), at most
    ``ROTORID_THREADS`` when set (a study's worker runs one thread: the parallelism is
    the variants')."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        n = os.cpu_count() or 1
    cap = os.environ.get("ROTORID_THREADS", "")
    return max(1, min(n, int(cap))) if cap.isdigit() else n


def filter_gravity(pb: Problem) -> tuple[float, float]:
    """Gravity of the filter's model along the hub's ``-x`` and ``-z`` (m/s^2, before the
    ramp): :func:`rotorid.aero.forward.gravity_hub` of the shaft tilt (``(0, g)`` in
    hover, exactly)."""
    from rotorid.aero.forward import gravity_hub

    gx, _, gz = gravity_hub(pb.rotor.gravity, pb.rotor.shaft_tilt)
    return -gx, -gz


def _run(pb, layout, ys, progress, timebase=None, present=None, noise_std=None,
         smooth=False, segment=None, controls=None) -> RotorEstimate:
    um = build_user_model(
        pb.rotor, pb.user_model, pb.filter.unknown_inputs,
        corotating=pb.user_model.corotating_bdf,
    )
    dt = pb.simulation.dt
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    n_bl, n_b = um.n_blades, um.n_bodies
    n_x, n_p = um.n_blade_state, um.n_inputs_per_blade
    n_s = len(layout.sensors)
    n_t = ys.shape[0]
    tb = TimeBase.uniform(um.rotor.omega, dt, n_t) if timebase is None else timebase
    if tb.time.shape != (n_t,) or tb.psi.shape != (n_t,) or tb.omega.shape != (n_t,):
        raise ValueError(f"time base of {tb.time.shape} samples for {n_t} measurement rows")
    if n_t > 1 and not np.all(np.diff(tb.time) > 0.0):
        raise ValueError("the sample times must increase strictly")
    if controls is not None:
        controls = np.ascontiguousarray(controls, dtype=float)
        if controls.shape != (n_t, 3) or not np.all(np.isfinite(controls)):
            raise ValueError(f"controls of shape {controls.shape} (finite, rad) for {n_t} "
                             "measurement rows: expected (n_t, 3)")
    g_hub = filter_gravity(pb)
    pres = np.ones(n_bl * n_s, dtype=bool) if present is None else np.asarray(present, bool)
    # the sensors each blade has (a failed gauge is left out of that blade's filter)
    cols_b = [np.flatnonzero(pres[b * n_s:(b + 1) * n_s]) for b in range(n_bl)]
    for b, c in enumerate(cols_b):
        if c.size == 0:
            raise ValueError(f"blade {b} has none of layout {layout.name!r}'s channels: its "
                             "inputs cannot be estimated")
    angles = dict(pb.filter.initial_hinge_angles)
    z0 = initial_state(um, hinge_angles=tuple(angles.get(k, 0.0) for k in um.chain.kinds),
                       azimuth=float(tb.psi[0]), omega=float(tb.omega[0]))
    slices = blade_state_slices(um)
    dummy_bodies = um.input_bodies if pb.filter.dummy_for(layout.name) else ()
    models = [BladeFilterModel(um, b, tuple(layout.sensors[j] for j in cols_b[b]), dt, exc,
                               dummy_bodies, timebase=tb, controls=controls,
                               gravity_hub=g_hub) for b in range(n_bl)]
    v0, mu0 = um.n_q, um.n_q + um.n_v
    Qd, P0, Rd = _covariances(pb, n_x, n_p, v0, mu0, n_s, layout.sensors)
    r_all = np.tile(np.asarray(Rd, dtype=float), n_bl)
    if noise_std is not None:
        sd = np.asarray(noise_std, dtype=float)
        r_all = np.where(np.isfinite(sd), pb.filter.r_scale * sd**2, r_all)
    Rd_b = [np.ascontiguousarray(r_all[b * n_s + cols_b[b]]) for b in range(n_bl)]
    states = [
        FilterState(z0[slices[b]].copy(), np.full(n_p, pb.filter.initial_input), P0.copy())
        for b in range(n_bl)
    ]
    # Dummy measurements (Naets et al. 2015, filter.dummy_measurements): the elastic
    # offset of each input body from the hinged chord line is 0 (BladeFilterModel's
    # pseudo-sensors, multibody.sensors.dummy_table).
    obs = _observability_warnings(models[0], states[0], Qd, Rd_b[0], layout, pb)
    warnings = obs.warnings
    seen = {(tuple(cols_b[0]), Rd_b[0].tobytes())}
    for b in range(1, n_bl):
        # a blade with another channel subset or noise gets its own check
        key = (tuple(cols_b[b]), Rd_b[b].tobytes())
        if key in seen:
            continue
        seen.add(key)
        missing = [layout.sensors[j].channel_name(b) for j in range(n_s) if j not in cols_b[b]]
        what = f" (without {', '.join(missing)})" if missing else ""
        warnings += [f"blade {b}{what}: {w}" for w in _observability_warnings(
            models[b], states[b], Qd, Rd_b[b], layout, pb).warnings
            if w not in warnings]

    # The input model (filter.input_model, estimation.input_model): with the harmonic
    # model the filter's input states are the coefficients c (n_c), p = T(psi_b) c; the
    # observability check above is the random walk's (the same sensors and forces).
    im = pb.filter.inputs()
    n_harm = im.n_harmonics if im.harmonic else -1
    n_c = im.n_states(n_p)
    pmodels: list = models
    if im.harmonic:
        if smooth:
            from rotorid.config import HARMONIC_SMOOTHER_REASON

            raise ValueError(f"filter.smoother: {HARMONIC_SMOOTHER_REASON}")
        if pb.filter.gain == "steady":
            raise ValueError("filter.gain: steady is not available with input_model "
                             "harmonic (its input model is time-varying): use gain full")
        c0 = np.zeros(n_c)
        c0[:: im.n_terms] = pb.filter.initial_input
        P0 = np.diag(np.concatenate((np.diagonal(P0)[:n_x], np.full(n_c, pb.filter.p0_input))))
        Qd = np.concatenate((np.asarray(Qd, dtype=float)[:n_x], im.q_diag(n_p)))
        states = [FilterState(st.x, c0.copy(), P0.copy()) for st in states]
        pmodels = [HarmonicInputModel(m, (lambda k, m=m: m._time(k)[1]), im.n_harmonics)
                   for m in models]
    X = np.empty((n_t, n_bl, n_x))
    Pp = np.empty((n_t, n_bl, n_c))
    Pdiag = np.empty((n_t, n_bl, n_x + n_c))
    Pin = np.empty((n_t, n_bl, n_c, n_c))
    ypred = np.full((n_t, n_bl * n_s), np.nan)
    innov = np.full((n_t, n_bl * n_s), np.nan)
    nis = np.full(n_t, np.nan)
    ov = um.n_q + um.n_hinges + 6 * np.arange(n_b)
    vidx = (ov[:, None] + np.arange(3)).ravel()  # body-centre velocity states (3 n_b)
    # the covariance of the rotating-frame body velocities (the lift's band), recorded by
    # the loop (no per-step copy of the fixed-frame velocity block: a 10-min record at
    # 1 kHz holds only the diagonal, the input block and this, docs/performance.md)
    Vc = np.empty((n_t, n_bl, 2 * n_b, 2 * n_b))
    psi_b_all = tb.psi[:, None] + 2 * np.pi * np.arange(n_bl)[None, :] / n_bl

    def record(k: int, b: int, st: FilterState) -> None:
        X[k, b], Pp[k, b] = st.x, st.p
        Pdiag[k, b] = np.diagonal(st.P)
        Pin[k, b] = st.P[n_x:, n_x:]
        rk.rotating_velocity_cov(st.P, float(psi_b_all[k, b]), vidx, Vc[k, b])

    for b in range(n_bl):
        record(0, b, states[b])
    # Per-blade buffers of the compiled loop (_rotor_kernels.filter_steps).
    ys_b = [np.ascontiguousarray(ys[:, b * n_s + cols_b[b]], dtype=float)
            for b in range(n_bl)]
    ypred_b = [np.full((n_t, c.size), np.nan) for c in cols_b]
    innov_b = [np.full((n_t, c.size), np.nan) for c in cols_b]
    nis_b = [np.full(n_t, np.nan) for _ in range(n_bl)]
    P_b = [np.ascontiguousarray(st.P) for st in states]
    # the gravity ramp starts at the first sample (a record's start time is arbitrary)
    g_ramp = c1_ramp(tb.time - tb.time[0], exc.gravity_ramp)
    g_eff = g_hub[1] * g_ramp
    g_x = np.ascontiguousarray(g_hub[0] * g_ramp, dtype=float)
    use_ctrl = controls is not None
    ctrl = controls if use_ctrl else np.zeros((1, 3))
    tt = np.ascontiguousarray(tb.time, dtype=float)
    psi_hub = np.ascontiguousarray(tb.psi, dtype=float)
    om_hub = np.ascontiguousarray(tb.omega, dtype=float)
    Qd = np.ascontiguousarray(Qd, dtype=float)
    no_rec = sm.Replay.disabled()
    # the smoother's checkpoints of each blade's forward pass (smoother.Checkpoints)
    if smooth:
        seg = sm.segment_steps(n_t - 1, n_x, n_p) if segment is None else segment
        ckpts = [sm.Checkpoints.empty(seg) for _ in range(n_bl)]
    else:
        ckpts = []

    # Steady-state gain tables per blade (_rotor_kernels.filter_steps, docs/filter.md).
    gain_err = np.full((n_bl, n_t), np.nan)
    steady_ok = not rotor_out_of_hover(pb.rotor)
    if pb.filter.gain == "steady" and not steady_ok:
        warnings = [*warnings, STEADY_FORWARD_FLIGHT]
    tabs = [_steady_tables(pb, layout.sensors, cols_b[b], m.table_all.kinds.shape[0],
                           n_x + n_c, tb, P0, allow=steady_ok) for b, m in enumerate(models)]
    # (the steady gain is refused with a harmonic input model above: n_c == n_p here)
    riccati_cache = [RiccatiCache() for _ in range(n_bl)]
    p_scale = np.sqrt(np.diagonal(P0))  # the states' units for the Riccati solve

    def python_step(k: int, b: int, rec: sm.Replay = no_rec) -> None:
        """Step ``k`` of blade ``b`` by the Python path (dropouts; the canonical errors)."""
        m = pmodels[b]
        st = FilterState(X[k, b].copy(), Pp[k, b].copy(), P_b[b].copy())
        tap = sm.StepRecorder(m)
        prior = predict(st, tap, Qd, k)
        if rec.k0 >= 0:  # what the smoother's backward pass needs (smoother.Replay)
            assert tap.last is not None
            j = k - rec.k0
            rec.Pf[j], rec.z[j], rec.Pm[j] = st.P, prior.x, prior.P
            rec.F[j], rec.G[j] = tap.last.F, tap.last.G
        st, dg = update(
            prior,
            ys_b[b][k + 1], m, Rd_b[b], k + 1,
            dummy_std=pb.filter.dummy_std,
            dummy_measure=m.measure_dummy if dummy_bodies else None,
        )
        st = FilterState(m.project(st.x), st.p, st.P)
        record(k + 1, b, st)
        P_b[b][...] = st.P
        ypred_b[b][k + 1] = dg.y_pred
        innov_b[b][k + 1] = dg.innovation
        nis_b[b][k + 1] = dg.nis

    def run_blade(b: int, k0: int, k1: int, rec: sm.Replay = no_rec
                  ) -> tuple[int, FilterDiverged] | None:
        """Steps ``k0 .. k1-1`` of blade ``b``; the first failure as ``(k, error)``.

        ``rec``: what the smoother records of these steps (disabled by default).
        """
        m = models[b]
        tab = tabs[b]
        status = np.zeros(2, dtype=np.int64)
        blocks_save = np.empty_like(m._blocks)
        ref_save = np.empty_like(m._ref)
        k = k0
        while k < k1:
            try:
                rk.filter_steps(  # type: ignore[call-arg]  # mypy miscounts the unpacked tuples
                    k, k1, ys_b[b], X, Pp, Pdiag, Pin, Vc, ypred_b[b], innov_b[b], nis_b[b],
                    P_b[b], status, blocks_save, ref_save, b, n_bl, tt, psi_hub, om_hub,
                    *m._consts[1:4], g_eff, *m._consts[4:], m._tol, m._max_iter, m._blocks,
                    m._ref, Qd, Rd_b[b],
                    m.table_all.kinds, m.table_all.ints, m.table_all.floats,
                    pb.filter.dummy_std,
                    m.quat_index, vidx, *tab, gain_err[b], rec.k0, rec.z, rec.Pf, rec.Pm,
                    rec.F, rec.G, g_x, ctrl, use_ctrl, n_harm,
                )
            except Exception:  # a kernel raised at step status[1]: redo it in Python
                status[0] = rk.STOP_FAILED
            if status[0] == rk.STOP_NONE:
                break
            k = int(status[1])
            m._blocks[...], m._ref[...] = blocks_save, ref_save
            _leave_steady(tab, m, P_b[b])
            try:
                python_step(k, b, rec)
            except FilterDiverged as exc_:
                return k, exc_
            k += 1
        if tab[0] > 0:
            _engage_riccati(tab, riccati_cache[b], m, X[k1, b], Pp[k1, b], P_b[b], k1,
                            nis_b[b][max(k0 + 1, 1):k1 + 1], Rd_b[b], Qd, p_scale,
                            pb.filter.dummy_std, tb)
        if k1 % 200 == 0:
            try:
                check_covariance(P_b[b], k1)
            except FilterDiverged as exc_:
                return k1 - 1, exc_
        return None

    n_workers = min(n_bl, _usable_cores())
    # Blades are independent: on several cores each runs on its own thread (the
    # compiled loop releases the GIL); chunks of 200 steps keep the periodic PSD check
    # and the progress callback.
    pool = ThreadPoolExecutor(n_workers) if n_workers > 1 else None
    try:
        for k0 in range(0, n_t - 1, 200):
            k1 = min(k0 + 200, n_t - 1)
            for b in range(n_bl if ckpts else 0):
                ckpts[b].save(k0, P_b[b], models[b]._blocks, models[b]._ref)
            if pool is None:
                outcome = [run_blade(b, k0, k1) for b in range(n_bl)]
            else:
                outcome = list(pool.map(run_blade, range(n_bl), [k0] * n_bl, [k1] * n_bl))
            failed = [(o[0], b, o[1]) for b, o in enumerate(outcome) if o is not None]
            if failed:
                # the first failure in the order of the sequential loop (step, then blade)
                k, b, exc_ = min(failed, key=lambda f: (f[0], f[1]))
                t_fail = None if exc_.step is None else float(tt[min(exc_.step, n_t - 1)])
                raise exc_.located(time=t_fail, block=b) from exc_.__cause__
            if progress is not None:
                for k in range(k0, k1):
                    progress(k + 1)
        newton = [float(m._ref[2]) for m in models], [float(m._ref[3]) for m in models]
        smoothed = None
        if ckpts:
            t_s = time.perf_counter()

            def replay(b: int, k0: int, k1: int, rec: sm.Replay) -> None:
                """The forward pass of blade ``b`` over ``k0 .. k1-1`` again, recorded."""
                i = k0 // ckpts[b].segment
                P_b[b][...] = ckpts[b].P[i]
                models[b]._blocks[...], models[b]._ref[...] = ckpts[b].blocks[i], ckpts[b].ref[i]
                for k in range(k0, k1, 200):
                    out = run_blade(b, k, min(k + 200, k1), rec)
                    if out is not None:  # pragma: no cover - the forward pass got through
                        raise out[1]

            def smooth(b: int) -> sm.BladeSmoothed:
                return sm.smooth_blade(
                    X[:, b], Pp[:, b], P_b[b], ckpts[b],
                    lambda k0, k1, rec: replay(b, k0, k1, rec), vidx, models[b].quat_index)

            blades = (list(pool.map(smooth, range(n_bl))) if pool is not None
                      else [smooth(b) for b in range(n_bl)])
            smoothed = (blades, time.perf_counter() - t_s)
    finally:
        if pool is not None:
            pool.shutdown()
    coefficients = None
    if im.harmonic:
        # the physical inputs p = T(psi_b) c and T P_c T^T (estimation.input_model)
        coefficients = (Pp, Pin)
        Pp, Pin = physical_inputs(Pp, Pin, psi_b_all, im.n_harmonics)
        Pdiag = np.concatenate((Pdiag[..., :n_x], np.diagonal(Pin, axis1=-2, axis2=-1)),
                               axis=-1)
    sst = [t[-1] for t in tabs]
    for b in range(n_bl):
        cols = b * n_s + cols_b[b]
        ypred[1:, cols] = ypred_b[b][1:]
        innov[1:, cols] = innov_b[b][1:]
    nis[1:] = 0.0
    for b in range(n_bl):
        nis[1:] += nis_b[b][1:]

    # Full field from the corrected states (positions and velocities are states).
    oq = um.n_hinges + 7 * np.arange(n_b)
    pos_f, vel_f, pos_r, vel_r, _ = _kinematics(X, None, tb, n_bl, oq, ov, n_b)
    psi = tb.psi[:, None] + 2 * np.pi * np.arange(n_bl)[None, :] / n_bl
    vcov = Vc  # the loop's own (rk.rotating_velocity_cov)
    ypost = np.full((n_t, n_bl * n_s), np.nan)
    field = {("position", "fixed"): pos_f, ("velocity", "fixed"): vel_f,
             ("position", "rotating"): pos_r, ("velocity", "rotating"): vel_r}
    station = [j for j, sen in enumerate(layout.sensors) if not sen.is_kinematic]
    for j, sen in enumerate(layout.sensors):
        if not sen.is_kinematic:
            continue
        vals = field[(sen.quantity, sen.frame)][:, :, sen.body_index, _AXIS[sen.direction]]
        for b in range(n_bl):
            ypost[1:, b * n_s + j] = vals[1:, b]
    if station:
        # strains, moments, accelerations of the posterior states and inputs, at each
        # sample's azimuth and speed; every channel of the layout (also those absent on a
        # blade: the posterior's prediction of them)
        full = sensor_table(um, tuple(layout.sensors))
        consts = models[0]._meas_consts[:-3] + (full.kinds, full.ints, full.floats)
        out = np.empty((n_t, n_s))
        for b in range(n_bl):
            args = (np.ascontiguousarray(X[:, b]), np.ascontiguousarray(Pp[:, b]),
                    np.ascontiguousarray(psi[:, b]), om_hub)
            if use_ctrl:  # the pitch of each sample (a copy of the chain: threads done)
                c_ = consts[:7] + (consts[7].copy(),) + consts[8:]
                measure_series(*args, *c_, out, controls)
            else:
                measure_series(*args, *consts, out)
            for j in station:
                ypost[1:, b * n_s + j] = out[1:, j]
    n_blade_steps = n_bl * max(n_t - 1, 1)
    smoothed_estimate = None
    if smoothed is not None:
        blades, wall_s = smoothed
        Xs = np.stack([r.x for r in blades], axis=1)
        Pvs = np.stack([r.Pv for r in blades], axis=1)
        kin = _kinematics(Xs, Pvs, tb, n_bl, oq, ov, n_b)
        smoothed_estimate = SmoothedEstimate(
            x=Xs, p=np.stack([r.p for r in blades], axis=1),
            P_diag=np.stack([r.P_diag for r in blades], axis=1),
            P_input=np.stack([r.P_input for r in blades], axis=1),
            position_fixed=kin[0], velocity_fixed=kin[1], position_rotating=kin[2],
            velocity_rotating=kin[3], velocity_cov_rotating=kin[4],
            wall_seconds=wall_s, segment=ckpts[0].segment,
        )
    qp = X[:, :, models[0].quat_index]
    worst_constraint = float(np.max(np.abs((qp * qp).sum(-1) - 1.0)))
    return RotorEstimate(
        x=X, p=Pp, P_diag=Pdiag, P_input=Pin, y_pred=ypred, y_post=ypost,
        innovations=innov, nis=nis, body_radius=pb.rotor.root_radius + um.bodies.s_cm,
        position_fixed=pos_f, velocity_fixed=vel_f, position_rotating=pos_r,
        velocity_rotating=vel_r, velocity_cov_rotating=vcov,
        state_names=models[0].state_names() + [f"p.{b}" for b in pb.filter.unknown_inputs],
        warnings=warnings, constraint_residual=worst_constraint, observability=obs,
        newton_iterations_per_step=sum(newton[0]) / n_blade_steps,
        jacobians_per_step=sum(newton[1]) / n_blade_steps, smoothed=smoothed_estimate,
        r_diag=np.where(pres, r_all, np.nan), present=pres, timebase=tb,
        gain=pb.filter.gain if steady_ok else "full", controls=controls,
        steady_fraction=float(sum(s_[rk.SST_FAST] for s_ in sst)) / n_blade_steps,
        steady_checks=int(sum(s_[rk.SST_CHECKS] for s_ in sst)),
        steady_failed_checks=int(sum(s_[rk.SST_FAILED] for s_ in sst)),
        steady_error=gain_err.T,
        input_model=im.kind, input_harmonics=im.n_harmonics,
        input_coefficients=None if coefficients is None else coefficients[0],
        input_coefficients_cov=None if coefficients is None else coefficients[1],
    )


#: Stationary stretches compare a full step with the one this many steps before (a
#: time-invariant problem: any lag is a period), and use the steady gain after
#: ``STEADY_AGREE`` successive comparisons agree.
STEADY_LAG = 20
STEADY_AGREE = 5
#: Steps between two check steps while the steady gain is used (at most; a periodic
#: table checks once per revolution).
STEADY_CHECK_STEPS = 100
#: Largest gain table per blade (a periodic table holds a covariance per step of a
#: revolution); a larger one leaves the filter full.
STEADY_TABLE_BYTES = 64 * 2**20
#: Resolution of the convergence test per state, as a fraction of its initial variance
#: (``_rotor_kernels._steady_error``): 1e-9 m^2 for positions at the paper's P0.
STEADY_FLOOR = 1e-3


#: Why ``filter.gain: steady`` falls back to the full gain in forward flight (logged).
STEADY_FORWARD_FLIGHT = (
    "filter.gain: steady is not valid in forward flight yet (the cyclic pitch, the tilted "
    "gravity and the azimuthally varying inputs make the blade problem neither "
    "time-invariant nor periodic at a fixed gain): the full gain is used")


def _steady_tables(pb: Problem, sensors, cols: np.ndarray, m: int, n_a: int, tb: TimeBase,
                   P0: np.ndarray, allow: bool = True):
    """The steady-gain arguments of ``filter_steps`` for one blade: ``(n_tab, stride,
    n_agree, periodic, symmetric, steady_tol, floor, n_check, Ktab, Ltab, Ptab, sst)``; ``n_tab = 0`` leaves the
    covariance propagated at every step (``symmetric``: in the cheaper update form).

    A layout whose sensors are all invariant under shaft rotations (strain, moments,
    accelerations in the section's axes, hub-rotating kinematics, fixed-frame z) makes the
    hover problem time-invariant in the hub-rotating frame: its table is one gain, compared
    every ``STEADY_LAG`` steps. A fixed-frame x or y sensor makes it periodic over a revolution:
    the table has one entry per step of a revolution, which needs a whole number of steps
    per revolution on the time base (else, or above ``STEADY_TABLE_BYTES``, full).
    """
    f = pb.filter
    periodic = any(sensors[j].is_kinematic and sensors[j].frame == "fixed"
                   and sensors[j].direction in ("x", "y") for j in cols)
    n_tab, stride, n_agree = 0, 1, 1
    # the smoother records full steps: no table while smoothing (docs/filter.md)
    if f.gain == "steady" and allow and not f.smoother and tb.time.shape[0] > 1:
        if not periodic:
            n_tab, stride, n_agree = 1, STEADY_LAG, STEADY_AGREE
        else:
            turn = 2.0 * np.pi / abs(float(tb.omega[1]) * float(tb.time[1] - tb.time[0]))
            if np.isfinite(turn) and abs(turn - round(turn)) < 1e-6 and round(turn) >= 2:
                n_tab = n_agree = int(round(turn))
        if n_tab * (n_a * n_a + m * n_a + m * m) * 8 > STEADY_TABLE_BYTES:
            n_tab = 0
    size = max(n_tab, 1)
    n_check = max(STEADY_CHECK_STEPS, n_tab) if periodic else STEADY_CHECK_STEPS
    sst = np.zeros(rk.SST_SIZE)
    # the table comes from the Riccati solution (_engage_riccati), not from the filter's
    # own covariance converging (docs/filter.md)
    sst[rk.SST_RICCATI] = 1.0 if n_tab > 0 else 0.0
    # the full steps' update form; the steady gain (hover only) always the symmetric one
    symmetric = (f.gain == "steady" and allow) or f.update_form == "symmetric"
    return (n_tab, stride, n_agree, periodic, symmetric, float(f.steady_tolerance),
            STEADY_FLOOR * np.ascontiguousarray(np.diagonal(P0)), n_check,
            np.zeros((size, m, n_a)),
            np.zeros((size, m, m)), np.zeros((size, n_a, n_a)), sst)


def _leave_steady(tab, model: BladeFilterModel, P: np.ndarray) -> None:
    """Before a step redone in Python: ``P`` of the last step if the steady gain was in
    use, and a fresh table (the Python step breaks the stationary stretch)."""
    sst = tab[-1]
    if sst[rk.SST_FROZEN]:
        um = model.um
        rk.materialize(tab[-2], sst, um.n_hinges, um.n_bodies, model.n_x, P)
    sst[rk.SST_FROZEN] = 0.0
    sst[rk.SST_CONV] = 0.0
    sst[rk.SST_COUNT] = 0.0


#: Stationary steps before the Riccati solution is tried (the state has settled), and
#: the largest mean NIS per channel over the last chunk that counts as settled; a larger
#: one while the table is in use goes back to full steps.
STEADY_SETTLE_STEPS = 200
STEADY_NIS_FACTOR = 3.0
#: Chunks (of 200 steps) between two Riccati solutions while the table is not in use
#: (a periodic solution over a revolution costs ~0.9 s of CPU, a steady one ~10 ms).
STEADY_RESOLVE = 2
STEADY_PERIODIC_RESOLVE = 10
#: Failed check steps after which a stationary stretch stays on full steps.
STEADY_MAX_FAILED = 2
#: What engages the table once the operating point has settled (two successive Riccati
#: solutions agree): ``"converged"`` also needs the full filter's covariance within
#: ``filter.steady_tolerance`` of the solution (the default); ``"settled"`` engages with
#: ``P := P_inf`` at once (the steady-state filter of practice; measured in
#: ``bench/bench_steady_fidelity.py --engage settled``, docs/filter.md).
STEADY_ENGAGE = "converged"


@dataclass
class RiccatiCache:
    """The Riccati solution of one stationary stretch of one blade (:func:`_engage_riccati`).

    ``stretch``: the step at which the stretch's table started (``k - SST_COUNT``);
    ``gains``: per table phase, ``(K^T, L, P+)`` on hub-rotating axes; ``failed``: the
    solution does not exist or the full filter's covariance is not within tolerance yet.
    """

    stretch: int = -1
    gains: list | None = None
    error: float = float("inf")
    tries: int = 0
    age: int = 0
    failures: int = 0
    #: distance of the last two solutions (covariance_distance): how far the operating
    #: point moved between them
    moved: float = float("inf")
    #: a periodic table's full covariances at chunk ends (step -> P on rotating axes)
    ring: dict = field(default_factory=dict)
    failed_seen: float = 0.0


def covariance_distance(P: np.ndarray, P_ref: np.ndarray, floor: np.ndarray) -> float:
    """``max_ij |P_ij - R_ij| / sqrt((R_ii + f_i)(R_jj + f_j))``: the difference of two
    covariances (n_a, n_a) in the reference's standard deviations (correlation units),
    with the resolution ``floor`` (n_a,) of each variance (``STEADY_FLOOR P0_ii``)."""
    d = np.sqrt(np.diagonal(P_ref) + floor)
    return float(np.max(np.abs(P - P_ref) / np.outer(d, d)))


def _engage_riccati(tab, cache: RiccatiCache, model: BladeFilterModel, x: np.ndarray,
                    p: np.ndarray, P: np.ndarray, k: int, nis_recent: np.ndarray,
                    r_diag: np.ndarray, q_diag: np.ndarray, scale: np.ndarray,
                    dummy_std: float, tb: TimeBase) -> None:
    """After step ``k`` of a blade: use the steady (or periodic) gain from here on if the
    stretch is stationary and settled and the full filter's covariance ``P`` (n_a, n_a)
    is within ``filter.steady_tolerance`` of the Riccati solution.

    The solution (:mod:`rotorid.estimation.riccati`), linearised at the current
    posterior ``(x, p)``, is computed every ``STEADY_RESOLVE`` chunks (a periodic one
    first once the covariance repeats over a revolution, then every
    ``STEADY_PERIODIC_RESOLVE``) while the table is not in use; two successive solutions
    must agree (the operating point has settled) before it fills the table ``tab``
    (:func:`_steady_tables`); the compiled loop then runs the table's steps with check
    steps (``docs/filter.md``). While the table is in use, a mean NIS per channel above
    ``STEADY_NIS_FACTOR`` over the last chunk (``nis_recent``) goes back to full steps.
    """
    from rotorid.estimation import riccati

    n_tab, tol, floor, Ktab, Ltab, Ptab, sst = tab[0], tab[5], tab[6], *tab[8:]
    if n_tab == 0 or not sst[rk.SST_RICCATI]:
        return
    n_ch = model.table.kinds.shape[0]
    nis_ok = bool(nis_recent.size) and bool(np.all(np.isfinite(nis_recent))) and (
        float(np.mean(nis_recent)) <= STEADY_NIS_FACTOR * max(n_ch, 1))
    um = model.um
    if sst[rk.SST_FROZEN]:
        if not nis_ok:  # the innovations say the operating point moved
            _leave_steady(tab, model, P)
        return
    count = int(sst[rk.SST_COUNT])
    stretch = k - count
    if cache.stretch != stretch:
        cache.stretch, cache.gains, cache.tries, cache.failures = stretch, None, 0, 0
        cache.moved = float("inf")
        cache.ring.clear()
    if sst[rk.SST_FAILED] != cache.failed_seen:
        # a check step disagreed: the operating point moved, solve again when settled
        cache.failures += int(sst[rk.SST_FAILED] - cache.failed_seen)
        cache.failed_seen = float(sst[rk.SST_FAILED])
        cache.gains, cache.moved = None, float("inf")
    if cache.failures >= STEADY_MAX_FAILED:
        return  # the linearisation keeps moving (the plain BDF's drift): full steps
    if count < STEADY_SETTLE_STEPS or not nis_ok or k + 1 >= tb.time.shape[0]:
        return
    # the next step must continue the stretch (else the kernel starts a new table)
    h = float(tb.time[k + 1] - tb.time[k])
    if abs(h - sst[rk.SST_H]) > 1e-9 * h or abs(float(tb.omega[k + 1]) - sst[rk.SST_OMEGA]) > (
            1e-9 * abs(sst[rk.SST_OMEGA])):
        return
    cache.age += 1
    if n_tab > 1 and n_tab % 200 == 0:
        # a periodic solution costs ~0.9 s: solve only once the full filter's covariance
        # repeats over a revolution (chunk ends a revolution apart, on rotating axes)
        Pt_k = np.empty_like(P)
        rk.rotate_covariance(P, -model._time(k)[1], um.n_hinges, um.n_bodies, model.n_x,
                             Pt_k)
        old = cache.ring.pop(k - n_tab, None)
        cache.ring[k] = Pt_k
        if cache.gains is None and (old is None or not covariance_distance(
                Pt_k, old, floor) <= tol):
            return
    if cache.gains is None or cache.age >= (STEADY_RESOLVE if n_tab == 1
                                            else STEADY_PERIODIC_RESOLVE):
        # (again) at the current state: the operating point must not have moved since
        # the last solution (the plain BDF1's lag drift, a lag angle still settling)
        cache.tries += 1
        cache.age = 0
        _, psi_1, om_1 = model._time(k + 1)
        phases = psi_1 + om_1 * h * np.arange(n_tab)
        try:
            lin = riccati.blade_linearisation(model, x, p, k, r_diag, dummy_std, phases)
            gains = riccati.blade_gains(lin, q_diag, scale)
        except (ValueError, np.linalg.LinAlgError, FilterDiverged):
            cache.gains = None
            return
        # table index of gains[i]: the phase of the (i+1)-th step from here
        idx = [(count + i) % n_tab for i in range(n_tab)]
        prev = cache.gains
        cache.gains = [None] * n_tab
        for i, g in enumerate(gains):
            cache.gains[idx[i]] = (np.ascontiguousarray(g.K.T), g.L, g.P_post)
        j = (count - 1) % n_tab
        cache.moved = (float("inf") if prev is None else
                       covariance_distance(cache.gains[j][2], prev[j][2], floor))
    if not cache.moved <= tol:
        return
    # the full filter's covariance of step k against the solution's, turned to zero
    Pt = np.empty_like(P)
    _, psi_k, _ = model._time(k)
    rk.rotate_covariance(P, -psi_k, um.n_hinges, um.n_bodies, model.n_x, Pt)
    ref = cache.gains[(count - 1) % n_tab]
    cache.error = covariance_distance(Pt, ref[2], floor)
    if STEADY_ENGAGE == "converged" and not cache.error <= tol:
        return
    for j, (Kt, L, Pp) in enumerate(cache.gains):
        Ktab[j], Ltab[j], Ptab[j] = Kt, L, Pp
    sst[rk.SST_FROZEN] = 1.0
    sst[rk.SST_SINCE_CHECK] = 0.0


def _kinematics(X, Pv, tb, n_bl, oq, ov, n_b):
    """Body-centre positions and velocities (fixed and hub-rotating) and the covariance
    of the rotating ``[v_i2, v_i3]`` from states ``X`` (n_t, n_bl, n_x) and velocity
    covariances ``Pv`` (n_t, n_bl, 3 n_b, 3 n_b) on the time base ``tb`` (``Pv`` None: no
    covariance, the filter's loop records it itself)."""
    n_t = X.shape[0]
    pos_f = X[:, :, oq[:, None] + np.arange(3)]
    vel_f = X[:, :, ov[:, None] + np.arange(3)]
    psi = tb.psi[:, None] + 2 * np.pi * np.arange(n_bl)[None, :] / n_bl
    c, s_ = np.cos(psi), np.sin(psi)
    Rt = np.zeros((n_t, n_bl, 3, 3))  # R_z(psi)^T
    Rt[..., 0, 0], Rt[..., 0, 1], Rt[..., 1, 0], Rt[..., 1, 1] = c, s_, -s_, c
    Rt[..., 2, 2] = 1.0
    RtT = np.swapaxes(Rt, -1, -2)
    pos_r = pos_f @ RtT  # R_z(psi)^T x per body (batched matmul: einsum is 10x slower)
    vel_r = vel_f @ RtT
    # Covariance of [v_i2 (bodies), v_i3 (bodies)]: M P_v M^T with M the i2/i3 rows of Rt.
    if Pv is None:
        return pos_f, vel_f, pos_r, vel_r, None
    M = np.zeros((n_t, n_bl, 2 * n_b, 3 * n_b))
    for i in range(n_b):
        M[:, :, i, 3 * i : 3 * i + 3] = Rt[:, :, 1, :]
        M[:, :, n_b + i, 3 * i : 3 * i + 3] = Rt[:, :, 2, :]
    vcov = (M @ Pv) @ np.swapaxes(M, -1, -2)
    return pos_f, vel_f, pos_r, vel_r, vcov


def tangent_basis(model: BladeFilterModel, x: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Basis of the independent state directions at ``x`` and their names.

    Hinge angles, body positions and all velocities are independent; each body's Euler
    parameters contribute the three tangent directions ``dp = L(p)^T dtheta / 2`` (small
    body-frame rotations) and not their norm direction; the algebraic multipliers ``mu``
    are left out (they carry no memory in the BDF step).

    Returns
    -------
    T : ndarray, shape (n_x, n_min)
    names : list of str, length n_min
    """
    from rotorid.multibody.system import blade_tangent_basis

    um = model.um
    names_all = model.state_names()
    n_x = model.n_x
    # the constrained system's null-space basis of the user model (also its modal analysis)
    Tq = blade_tangent_basis(um, x)
    quat = set(model.quat_index.ravel().tolist())
    cols: list[np.ndarray] = []
    names: list[str] = []
    for i in range(um.n_q + um.n_v):
        if i in quat:
            continue
        e = np.zeros(n_x)
        e[i] = 1.0
        cols.append(e)
        names.append(names_all[i])
    for j in range(um.n_bodies):
        ov = um.v_index(j)
        for a in range(3):
            e = np.zeros(n_x)
            e[: um.n_q] = Tq[:, ov + 3 + a]
            cols.append(e)
            names.append(f"elem{j + 1}.rot{'xyz'[a]}")
    return np.stack(cols, axis=1), names


@dataclass(frozen=True)
class ObservabilitySummary:
    """The estimate stage's observability findings (``observability/`` in the artefact).

    Attributes
    ----------
    warnings : list of str
        What the user should act on (printed by the stage).
    state_names : list of str
        Independent augmented states (:func:`tangent_basis` + inputs).
    weak_energy : ndarray, shape (n_min,)
        Per state, the fraction in the poorly observable subspace (0..1).
    target_names : list of str
        The quantities the user asked for: inputs, hinge angles, tip deflection, the
        body velocities the lift reconstruction uses.
    target_weak_energy : ndarray, shape (n_targets,)
    rank : int
        Of the scaled observability matrix (stride 20 steps).
    """

    warnings: list[str]
    state_names: list[str]
    weak_energy: np.ndarray
    target_names: list[str]
    target_weak_energy: np.ndarray
    rank: int


def _targets(model: BladeFilterModel, x: np.ndarray, input_names) -> list[tuple[str, np.ndarray]]:
    """Functionals ``c`` (n_a,) of what the user needs from the filter, at state ``x``.

    Unknown inputs, hinge angles, tip deflection (hub-rotating in-plane ``i2`` and
    out-of-plane ``i3``) and the out-of-plane velocity ``v_i3`` of every body (the lift
    reconstruction's angle of attack, :mod:`rotorid.lift`). The in-plane ``v_i2`` is left
    out: it is the prescribed ``Omega r`` to within its prior (1 cm/s against ~40 m/s,
    < 0.1 % of the lift), and the lag angle covers its elastic part.
    """
    um = model.um
    n_x, n_p = model.n_x, model.n_p
    n_a = n_x + n_p
    out: list[tuple[str, np.ndarray]] = []
    for j, name in enumerate(input_names):
        c = np.zeros(n_a)
        c[n_x + j] = 1.0
        out.append((f"input p.{name}", c))
    for h, kind in enumerate(um.chain.kinds):
        c = np.zeros(n_a)
        c[h] = 1.0
        out.append((f"{kind} hinge angle", c))
    from rotorid.multibody.quaternion import rotation_matrix_derivatives

    psi = model._time(0)[1]  # the record's azimuth at the first sample
    Rt = np.array([[np.cos(psi), np.sin(psi), 0.0], [-np.sin(psi), np.cos(psi), 0.0],
                   [0.0, 0.0, 1.0]])
    last = um.n_bodies - 1
    o = um.q_index(last)
    dR = rotation_matrix_derivatives(np.ascontiguousarray(x[o + 3 : o + 7]))
    for row, label in ((2, "out of plane"), (1, "in plane")):
        c = np.zeros(n_a)
        c[o : o + 3] = Rt[row]
        for k in range(4):
            c[o + 3 + k] = Rt[row] @ (dR[k] @ um.c_outer[last])
        out.append((f"tip deflection {label}", c))
    for i in range(um.n_bodies):
        ov = um.n_q + um.v_index(i)
        c = np.zeros(n_a)
        c[ov : ov + 3] = Rt[2]
        out.append((f"elem{i + 1} velocity i3 (lift)", c))
    return out


def _observability_warnings(model, state, Qd, Rd, layout, pb) -> ObservabilitySummary:
    """Observability of the linearised augmented blade system at the initial state, on
    its independent states (see :func:`tangent_basis`), plus the seed's counting rule.

    The warnings speak about what the user asked for (:func:`_targets`): a target is
    poorly observable when more than 10 % of its scaled direction lies in the poorly
    observable subspace. Individual states that are poorly observable but do not
    affect any target (axial stretch of the stiff interface springs, the Euler-parameter
    directions of spin about the span...) are listed in the artefact, not printed.
    """
    from rotorid.estimation.observability import augmented_jacobians

    n_dummy = model.dummy.kinds.shape[0]
    n_pos = model.table.n_position_level + n_dummy
    F_a, H_a = augmented_jacobians(model, state.x, state.p, 0)
    model._lu = None  # the check stepped the model: the filter starts afresh
    R = np.asarray(Rd, dtype=float)
    if n_dummy:
        # the dummy rows are measurements for the filter too
        md = model.measure_dummy(state.x, state.p, 1)
        H_a = np.vstack((H_a, np.hstack((md.H_x, md.H_p))))
        R = np.concatenate((R, np.full(n_dummy, pb.filter.dummy_std**2)))
    T, names = tangent_basis(model, state.x)
    n_x, n_p = model.n_x, model.n_p
    Ta = np.zeros((n_x + n_p, T.shape[1] + n_p))
    Ta[:n_x, : T.shape[1]] = T
    Ta[n_x:, T.shape[1]:] = np.eye(n_p)
    Ta_pinv = np.linalg.pinv(Ta)
    F_min = Ta_pinv @ F_a @ Ta
    H_min = H_a @ Ta
    scale = np.sqrt(np.abs(Ta_pinv @ np.diagonal(state.P)))
    scale[scale == 0] = 1.0
    targets = [(nm, Ta.T @ c) for nm, c in _targets(model, state.x, pb.filter.unknown_inputs)]
    all_names = names + [f"p.{b}" for b in pb.filter.unknown_inputs]
    rep = observability_report(
        F_min, H_min, n_p=n_p, names=all_names, state_scale=scale, R=R, stride=20,
        n_position_sensors=n_pos, targets=targets,
    )
    # modes that die out within 0.1 s are detectable whatever the sensors (their error
    # decays); evidence is counted over at most one second
    modal = modal_observability(F_min, H_min, targets, state_scale=scale, R=R,
                                window=int(round(1.0 / pb.simulation.dt)),
                                min_life=0.1 / pb.simulation.dt)
    out = [w for w in rep.warnings if "observable" not in w and "identifiable" not in w]
    weak_t = [(nm, e) for nm, e in modal.target_weak_energy if e > 0.1]
    if weak_t:
        groups: dict[str, list[str]] = {}
        for nm, e in weak_t:
            key = ("inputs" if nm.startswith("input") else "lift" if "(lift)" in nm
                   else "other")
            groups.setdefault(key, []).append(f"{nm} ({100 * e:.0f} % unobservable)")
        advice = []
        if "inputs" in groups or "lift" in groups:
            advice.append("their estimates follow the prior and the process noise, not the "
                          "sensors: add position-level sensors (strain gauges or "
                          "displacements) on the bodies carrying the inputs, at least one "
                          "per unknown input")
        else:
            advice.append("the inputs and the lift are unaffected")
        listed = "; ".join(v for k in ("inputs", "lift", "other") for v in groups.get(k, []))
        out.append(f"poorly observable from layout {layout.name!r}: {listed}; "
                   + "; ".join(advice) + " (per-state list: observability/ in the artefact)")
    return ObservabilitySummary(
        warnings=out, state_names=all_names, weak_energy=np.asarray(rep.weak_energy),
        target_names=[nm for nm, _ in modal.target_weak_energy],
        target_weak_energy=np.array([e for _, e in modal.target_weak_energy]),
        rank=rep.rank,
    )
