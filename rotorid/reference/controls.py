"""Blade pitch (collective + cyclic) and trim in the Exudyn models, applied step by step.

Shared by the beam reference (:mod:`rotorid.reference.exudyn_model`) and the segment
rebuild (:mod:`rotorid.reference.segment_model`). The pitch of blade ``b`` is a prescribed
motion: before each step the marker through which the blade root is held
(:func:`rotorid.reference.chain.add_hinge_chain`, ``pitch_marker``) is turned about the
span axis so that the constraint holds the pitch of ``t_{k+1}``

.. math:: \\theta_b(t) = \\theta_0(t) + c_1(t)\\,(\\theta_{1c}(t) \\cos\\psi_b +
          \\theta_{1s}(t) \\sin\\psi_b),

``c_1`` the aerodynamic C1 ramp (``simulation.aero_ramp``): the cyclic comes in with the
loads, so the blades start at the collective with zero pitch rate, as the straight,
rigidly rotating initial state assumes; the collective is never ramped (as in hover). The
controls come from the trim law (:mod:`rotorid.aero.trim`) when ``flight.trim`` is set.
Exudyn sees the new marker frame at the step's end time, exactly as a time-dependent
constraint offset evaluated at ``t_{k+1}`` (the only time its Newton iteration evaluates).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from rotorid.aero.trim import (
    TrimState,
    controls_at,
    initial_trim_state,
    revolution_period,
    trim_revolution,
)
from rotorid.reference.chain import pitch_marker_ht
from rotorid.spec import AeroSpec, RotorSpec, SimulationSpec, c1_ramp

__all__ = ["PitchControl", "applied_controls", "needs_pitch_control", "pitch_control"]


def needs_pitch_control(rotor: RotorSpec) -> bool:
    """Cyclic pitch or trim: the pitch varies in time (else it is the fixed collective)."""
    return rotor.trim is not None or rotor.cyclic_cos != 0.0 or rotor.cyclic_sin != 0.0


class PitchControl:
    """The ``controls`` callback of :func:`rotorid.reference.solve.solve_with_step_loads`.

    Parameters
    ----------
    rotor, aero, sim : RotorSpec, AeroSpec, SimulationSpec
    pitch_markers : list of (int, ndarray (3, 3), ndarray (3,))
        Per blade, from :func:`rotorid.reference.chain.add_hinge_chain`.
    flap_angles : callable
        ``flap_angles(q, v) -> ndarray (n_blades,)``, rad: the flap hinge angles of a state
        (relative to the shaft).
    thrust : ndarray, shape (n + 1,), N
        The run's thrust history, filled by the aerodynamic step (read for the trim).
    inflow_mean : callable
        ``inflow_mean() -> float``: the current mean induced inflow (the thrust loop's gain).

    Attributes
    ----------
    controls : ndarray, shape (n + 1, 3), rad
        Applied ``(theta0, c1 theta1c, c1 theta1s)`` at every grid time.
    pitch : ndarray, shape (n + 1, n_blades), rad
        Applied pitch of each blade.
    flap : ndarray, shape (n + 1, n_blades), rad
        Flap hinge angles read at every grid time (the trim's measurement).
    trim : TrimState
        The controller's last state.
    """

    def __init__(self, rotor: RotorSpec, aero: AeroSpec, sim: SimulationSpec,
                 pitch_markers: list, flap_angles: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 thrust: np.ndarray, inflow_mean: Callable[[], float]):
        self.rotor, self.aero, self.sim = rotor, aero, sim
        self.markers = pitch_markers
        self.flap_angles = flap_angles
        self.thrust = thrust
        self.inflow_mean = inflow_mean
        n, nb = sim.n_steps, rotor.n_blades
        self.controls = np.zeros((n + 1, 3))
        self.pitch = np.zeros((n + 1, nb))
        self.flap = np.full((n + 1, nb), math.nan)
        self.trim: TrimState = initial_trim_state(rotor, aero, sim.aero_ramp)
        self.period = revolution_period(rotor)
        #: ``(t, beta1c, beta1s, thrust, theta0, theta1c, theta1s)`` per trim update
        self.history: list[tuple[float, ...]] = []
        self._record(0, 0.0)

    def _record(self, k: int, t: float) -> np.ndarray:
        c = controls_at(self.trim, t)
        ramp = float(c1_ramp(t, self.sim.aero_ramp))
        psi = self.rotor.omega * t + 2.0 * np.pi * np.arange(self.rotor.n_blades) / self.rotor.n_blades
        self.controls[k] = (c.theta0, ramp * c.theta1c, ramp * c.theta1s)
        self.pitch[k] = c.theta0 + ramp * (c.theta1c * np.cos(psi) + c.theta1s * np.sin(psi))
        return self.pitch[k]

    def _update_trim(self, k: int) -> None:
        dt = self.sim.dt
        n_rev = int(round(self.period / dt))
        k0 = max(k - n_rev, 0) + 1  # the n_rev samples of the revolution ending at t_k
        t = np.arange(k0, k + 1) * dt
        nb = self.rotor.n_blades
        psi = self.rotor.omega * t[:, None] + 2.0 * np.pi * np.arange(nb) / nb
        self.trim = trim_revolution(self.trim, k * dt, psi, self.flap[k0:k + 1],
                                    self.thrust[k0:k + 1], self.rotor, self.aero,
                                    self.inflow_mean())
        c = self.trim.target
        self.history.append((k * dt, self.trim.beta1c, self.trim.beta1s, self.trim.thrust,
                             c.theta0, c.theta1c, c.theta1s))

    def __call__(self, mbs, k: int, q: np.ndarray, v: np.ndarray) -> None:
        dt = self.sim.dt
        self.flap[k] = self.flap_angles(q, v)
        if k * dt >= self.trim.next_update - 1e-6 * dt:
            self._update_trim(k)
        pitch = self._record(k + 1, (k + 1) * dt)
        for b, (marker, rotation, position) in enumerate(self.markers):
            mbs.SetMarkerParameter(marker, "localHT",
                                   pitch_marker_ht(rotation, position,
                                                   float(pitch[b] - self.rotor.collective)))

    def finish(self, q: np.ndarray, v: np.ndarray) -> None:
        """Read the flap angles of the final state (``t_n``)."""
        self.flap[-1] = self.flap_angles(q, v)


def pitch_control(rotor: RotorSpec, aero: AeroSpec, sim: SimulationSpec, pitch_markers: list,
                  hinge_angles: Callable[[np.ndarray, np.ndarray], np.ndarray],
                  thrust: np.ndarray, inflow_mean: Callable[[], float]) -> PitchControl | None:
    """The pitch controller of an Exudyn rotor model, or ``None`` at fixed collective.

    One setup for every Exudyn model (beam reference, segment rebuild): the trim's
    measurement is the flap hinge angle read through the model's own hinge-angle reader.

    Parameters
    ----------
    rotor, aero, sim : RotorSpec, AeroSpec, SimulationSpec
    pitch_markers : list of (int, ndarray (3, 3), ndarray (3,))
        Per blade, from :func:`rotorid.reference.chain.add_hinge_chain`.
    hinge_angles : callable
        ``hinge_angles(q, v) -> ndarray (n_blades, n_hinges)``, rad: the model's hinge
        angles (order of ``rotor.hinges``) of one state (ODE2 coordinates and velocities).
    thrust : ndarray, shape (n + 1,), N
        The run's thrust history, filled by the aerodynamic step.
    inflow_mean : callable
        ``inflow_mean() -> float``: the current mean induced inflow.

    Returns
    -------
    PitchControl or None
        ``None`` when :func:`needs_pitch_control` is false (hover at fixed collective).
    """
    if not needs_pitch_control(rotor):
        return None
    flap = [i for i, h in enumerate(rotor.hinges) if h.kind == "flap"]

    def flap_angles(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        # a hingeless rotor has no flap hinge: the trim then sees zero flapping
        if not flap:
            return np.zeros(rotor.n_blades)
        return np.asarray(hinge_angles(q, v))[:, flap[0]]

    return PitchControl(rotor, aero, sim, pitch_markers, flap_angles, thrust, inflow_mean)


def applied_controls(rotor: RotorSpec, control: PitchControl | None,
                     n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(controls (n + 1, 3), pitch (n + 1, n_blades))`` applied on the grid, rad.

    From the controller when there is one, else the fixed collective.
    """
    if control is not None:
        return control.controls, control.pitch
    controls = np.zeros((n + 1, 3))
    controls[:, 0] = rotor.collective
    return controls, np.full((n + 1, rotor.n_blades), rotor.collective)
