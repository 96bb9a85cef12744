"""Finite-segment multibody user model of the rotor (seed Sections 3, 3.1 and 5).

Index-2 GGL DAE in absolute coordinates (body positions and Euler parameters), BDF1/BDF2
with Newton and exact Jacobians, per-blade block structure. See ``docs/user_model.md``.

Main entry points:

* :func:`build_user_model` -- assemble the model from a :class:`~rotorid.spec.RotorSpec`;
* :func:`step` -- one BDF step with the Jacobians the Kalman filter needs;
* :func:`body_kinematics` -- sensor kinematics with exact Jacobians;
* :func:`simulate_user_model` -- the stage core (gravity or aero load case).
"""

from rotorid.multibody.free_hub import FreeHubResult, simulate_free_hub
from rotorid.multibody.integrator import (
    BDF_COEFFICIENTS,
    ConvergenceError,
    Excitation,
    StepResult,
    StepState,
    evaluate,
    history_jacobians,
    solve_step,
    static_equilibrium,
    step,
)
from rotorid.multibody.kinematics import (
    body_kinematics,
    mechanical_energy,
    shaft_angular_momentum,
)
from rotorid.multibody.simulate import (
    UserModelResult,
    rotor_thrust,
    simulate_model,
    simulate_user_model,
)
from rotorid.multibody.system import (
    UserModel,
    blade_azimuth,
    blade_state_slices,
    build_user_model,
    initial_state,
    mass_diagonal,
)

__all__ = [
    "BDF_COEFFICIENTS",
    "ConvergenceError",
    "Excitation",
    "FreeHubResult",
    "StepResult",
    "StepState",
    "UserModel",
    "UserModelResult",
    "blade_azimuth",
    "blade_state_slices",
    "body_kinematics",
    "build_user_model",
    "evaluate",
    "history_jacobians",
    "initial_state",
    "mass_diagonal",
    "mechanical_energy",
    "rotor_thrust",
    "shaft_angular_momentum",
    "simulate_free_hub",
    "simulate_model",
    "simulate_user_model",
    "solve_step",
    "static_equilibrium",
    "step",
]
