"""The discrete-time model protocol the augmented Kalman filter runs on.

A model advances the physical state ``x`` by one time step given the unknown inputs
``p`` (held constant over the step, the zeroth-order input model of seed eq. 2-3) and
returns the Jacobians of the step. For the multibody user model the step is one BDF
solve of the GGL residual (seed eq. 11) and the Jacobians follow from the implicit
function theorem (:func:`implicit_step_jacobians`); for the linear oracle models they
are the constant matrices ``A`` and ``B`` of seed eq. 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, cast, runtime_checkable

import numpy as np
import scipy.linalg


@dataclass(frozen=True)
class StepResult:
    """Result of one model step ``x_k -> x_{k+1}``.

    Attributes
    ----------
    x_next : ndarray, shape (n_x,)
        State at step ``k + 1`` (SI units of the model's states).
    F : ndarray, shape (n_x, n_x)
        ``d x_{k+1} / d x_k``.
    G : ndarray, shape (n_x, n_p)
        ``d x_{k+1} / d p`` (state units per input unit, e.g. m/N).
    """

    x_next: np.ndarray
    F: np.ndarray
    G: np.ndarray


@dataclass(frozen=True)
class MeasureResult:
    """Predicted measurement and its Jacobians.

    Attributes
    ----------
    y : ndarray, shape (n_y,)
        Model prediction of the measurement (m, m/s, ...).
    H_x : ndarray, shape (n_y, n_x)
        ``d y / d x``.
    H_p : ndarray, shape (n_y, n_p)
        ``d y / d p`` (``D`` of seed eq. 1; zero for displacement/velocity sensors).
    """

    y: np.ndarray
    H_x: np.ndarray
    H_p: np.ndarray


@runtime_checkable
class DiscreteModel(Protocol):
    """What the augmented Kalman filter needs from a model.

    Attributes
    ----------
    n_x : int
        Number of physical states (for the GGL model ``x = [q, v, lambda_s, mu_s]``,
        seed eq. 9).
    n_p : int
        Number of unknown inputs (forces, N).

    Notes
    -----
    ``step(x, p, k)`` integrates from ``t_k = k dt`` to ``t_{k+1}`` with ``p`` held
    constant and zero noise; ``measure(x, p, k)`` evaluates the sensors at ``t_k``.
    Both must be free of side effects the filter could observe (the filter may call
    them with any state). Jacobians must be exact, not finite differences, for the
    filter to reproduce the linear Kalman filter on linear models.
    """

    n_x: int
    n_p: int

    def step(self, x: np.ndarray, p: np.ndarray, k: int) -> StepResult:
        """Advance ``x`` from step ``k`` to ``k + 1`` with inputs ``p``."""
        ...

    def measure(self, x: np.ndarray, p: np.ndarray, k: int) -> MeasureResult:
        """Predicted measurement at step ``k``."""
        ...


def implicit_step_jacobians(
    J_new: Any, J_prev: np.ndarray, J_p: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Step Jacobians of an implicit integrator from its residual Jacobians.

    Parameters
    ----------
    J_new : ndarray, shape (n_x, n_x), or LU factorisation
        ``dr/dx_{k+1}`` of the discretised residual ``r(x_{k+1}, x_k, p) = 0``. May be
        given as a dense matrix, as the ``(lu, piv)`` tuple of
        :func:`scipy.linalg.lu_factor` (e.g. the factorisation of the last Newton
        iteration, reused at no cost), or as any object with a ``solve(b)`` method
        (``scipy.sparse.linalg.SuperLU``).
    J_prev : ndarray, shape (n_x, n_x)
        ``dr/dx_k`` (for BDF1 ``-alpha`` times the mass-like matrix of the
        differentiated states).
    J_p : ndarray, shape (n_x, n_p)
        ``dr/dp``.

    Returns
    -------
    F : ndarray, shape (n_x, n_x)
        ``d x_{k+1} / d x_k``.
    G : ndarray, shape (n_x, n_p)
        ``d x_{k+1} / d p``.

    Notes
    -----
    Implicit function theorem on ``r(x_{k+1}(x_k, p), x_k, p) = 0``:

    .. math:: F = -J_{new}^{-1} J_{prev}, \\qquad G = -J_{new}^{-1} J_p

    Both right-hand sides are solved with a single factorisation (one LU when a dense
    matrix is given, none when a factorisation is given).
    """
    J_prev = np.asarray(J_prev, dtype=float)
    J_p = np.asarray(J_p, dtype=float)
    n_x = J_prev.shape[1]
    rhs = np.hstack([J_prev, J_p.reshape(J_prev.shape[0], -1)])
    if isinstance(J_new, tuple):
        sol = scipy.linalg.lu_solve(J_new, rhs)
    elif hasattr(J_new, "solve"):
        sol = np.asarray(J_new.solve(rhs))
    else:
        sol = scipy.linalg.lu_solve(scipy.linalg.lu_factor(np.asarray(J_new, float)), rhs)
    sol = -sol
    return sol[:, :n_x], sol[:, n_x:]


def _as_2d(a: Any, rows: int, cols: int, name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.size == 0:
        return np.zeros((rows, cols))
    if arr.shape != (rows, cols):
        raise ValueError(f"{name} has shape {arr.shape}, expected {(rows, cols)}")
    return arr


@dataclass(frozen=True)
class LinearModel:
    """Linear time-invariant discrete model, seed eq. 1.

    .. math::
        x_{k+1} = A x_k + B p_k, \\qquad y_k = C x_k + D p_k

    Parameters
    ----------
    A : ndarray, shape (n_x, n_x)
    B : ndarray, shape (n_x, n_p)
        ``n_p`` may be 0 (plain Kalman filter).
    C : ndarray, shape (n_y, n_x)
    D : ndarray, shape (n_y, n_p), optional
        Zero when omitted.
    state_names : tuple of str, optional
        One name per state (used by the observability report).
    input_names : tuple of str, optional
        One name per input.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray | None = None
    state_names: tuple[str, ...] = field(default_factory=tuple)
    input_names: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        A = np.asarray(self.A, dtype=float)
        n_x = A.shape[0]
        C = np.asarray(self.C, dtype=float).reshape(-1, n_x)
        B = np.asarray(self.B, dtype=float).reshape(n_x, -1)
        n_p = B.shape[1]
        if self.D is None:
            D = np.zeros((C.shape[0], n_p))
        else:
            D = _as_2d(self.D, C.shape[0], n_p, "D")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "D", D)

    @property
    def n_x(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def n_p(self) -> int:
        """Number of unknown inputs."""
        return self.B.shape[1]

    @property
    def n_y(self) -> int:
        """Number of measurements."""
        return self.C.shape[0]

    def step(self, x: np.ndarray, p: np.ndarray, k: int) -> StepResult:
        """``x_{k+1} = A x_k + B p``; Jacobians ``F = A``, ``G = B``."""
        return StepResult(self.A @ x + self.B @ p, self.A, self.B)

    def measure(self, x: np.ndarray, p: np.ndarray, k: int) -> MeasureResult:
        """``y = C x + D p``; Jacobians ``H_x = C``, ``H_p = D``."""
        D = cast(np.ndarray, self.D)  # filled in by __post_init__
        return MeasureResult(self.C @ x + D @ p, self.C, D)


def bdf1_spring_mass_damper(
    m: float | Sequence[float],
    c: float | Sequence[float],
    k: float | Sequence[float],
    dt: float,
    n_masses: int = 1,
    *,
    input_masses: Sequence[int] = (0,),
    position_sensors: Sequence[int] = (0,),
    velocity_sensors: Sequence[int] = (),
) -> LinearModel:
    """Chain of masses discretised with BDF1 (backward Euler): the linear oracle.

    Mass 0 is tied to the ground by spring ``k[0]`` and damper ``c[0]``; mass ``i``
    is tied to mass ``i - 1`` by ``k[i]`` and ``c[i]``. Unknown forces act on
    ``input_masses``; sensors read the displacement of ``position_sensors`` and the
    velocity of ``velocity_sensors`` (in that order).

    Parameters
    ----------
    m : float or sequence of float, kg
        Masses (a scalar applies to every mass).
    c : float or sequence of float, N s/m
    k : float or sequence of float, N/m
    dt : float, s
    n_masses : int
    input_masses : sequence of int
        0-based indices of the masses loaded by an unknown force (N).
    position_sensors, velocity_sensors : sequence of int
        0-based indices of the measured masses.

    Returns
    -------
    LinearModel
        States ``x = [q_0 .. q_{n-1}, v_0 .. v_{n-1}]`` (m, m/s), named ``q0``, ``v0``...;
        inputs named ``f<i>``.

    Notes
    -----
    With :math:`\\dot x = A_c x + B_c p` and BDF1 (seed eq. 8 with
    :math:`\\alpha = 1/\\Delta t`), the input held over the step:

    .. math:: x_{k+1} = (I - \\Delta t A_c)^{-1} (x_k + \\Delta t B_c p)
    """
    n = int(n_masses)
    mv = np.broadcast_to(np.asarray(m, dtype=float), (n,))
    cv = np.broadcast_to(np.asarray(c, dtype=float), (n,))
    kv = np.broadcast_to(np.asarray(k, dtype=float), (n,))

    def chain(e: np.ndarray) -> np.ndarray:
        mat = np.zeros((n, n))
        for i in range(n):
            mat[i, i] += e[i]
            if i > 0:
                mat[i - 1, i - 1] += e[i]
                mat[i, i - 1] -= e[i]
                mat[i - 1, i] -= e[i]
        return mat

    K = chain(kv)
    Cd = chain(cv)
    Minv = np.diag(1.0 / mv)
    Ac = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ Cd]])
    E = np.zeros((n, len(input_masses)))
    for j, i in enumerate(input_masses):
        E[i, j] = 1.0
    Bc = np.vstack([np.zeros((n, len(input_masses))), Minv @ E])
    lu = scipy.linalg.lu_factor(np.eye(2 * n) - dt * Ac)
    A = scipy.linalg.lu_solve(lu, np.eye(2 * n))
    B = scipy.linalg.lu_solve(lu, dt * Bc) if Bc.shape[1] else np.zeros((2 * n, 0))
    rows = [np.eye(2 * n)[i] for i in position_sensors]
    rows += [np.eye(2 * n)[n + i] for i in velocity_sensors]
    C = np.array(rows).reshape(-1, 2 * n)
    names = tuple(f"q{i}" for i in range(n)) + tuple(f"v{i}" for i in range(n))
    return LinearModel(
        A,
        B,
        C,
        None,
        state_names=names,
        input_names=tuple(f"f{i}" for i in input_masses),
    )
