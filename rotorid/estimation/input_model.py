"""Input models of the augmented filter: the random walk and its azimuthal harmonics.

The seed appends each unknown lift force ``p_j`` to the state as a zeroth-order random
walk (eq. 10-11): ``p_{k+1} = p_k + w_k``. In forward flight the lift varies around the
azimuth (1/rev, 2/rev, ...) and a random walk can only follow it with a lag (its
steady-state gain is a first-order low-pass, ``docs/filter.md``, "Input model"). The
harmonic model (``filter.input_model: harmonic``) writes each input as a truncated
Fourier series in the blade azimuth ``psi_b`` and puts the random walk on its
coefficients instead:

.. math::
    p_j(t) = c_{j0} + \\sum_{h=1}^{H} (c_{jhc} \\cos h\\psi_b + c_{jhs} \\sin h\\psi_b),
    \\qquad c_{k+1} = c_k + w_k,

i.e. ``p = T(psi_b) c`` with ``T`` (n_p, n_p (2H + 1)) block diagonal, one row
``t(psi) = [1, cos psi, sin psi, ..., cos H psi, sin H psi]`` per input. The augmented
state holds ``c`` (input-major: ``c[j (2H + 1) + l]``); the model step uses
``p = T(psi_b) c`` at the step's end (the BDF1 step evaluates the force there), so
``G_c = G T(psi_b)``, and the measurement ``D_c = D T(psi_b)`` at the sample's azimuth.
A lift that is periodic in the azimuth with harmonics up to ``H`` is then a constant of
the model: the filter follows it with no steady lag (``tests/unit/test_input_model.py``).

Only the blade azimuth enters ``T``; the filter never reads the reference. The estimate
artefact reports the physical inputs ``p = T c`` and their covariance ``T P_c T^T``
(:func:`physical_inputs`), so the lift reconstruction and the report are unchanged.

The compiled kernels here (:func:`harmonic_basis`, :func:`expand_inputs`,
:func:`expand_columns`) are the one place of the expansion: the compiled filter loop
(:func:`rotorid.estimation._rotor_kernels.filter_steps`) and the Python path
(:class:`HarmonicInputModel`) both call them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from rotorid.estimation.model import MeasureResult, StepResult


@njit(cache=True, nogil=True)
def harmonic_basis(psi, n_harm, out):  # pragma: no cover
    """``out`` (2 n_harm + 1,) = ``[1, cos psi, sin psi, ..., cos H psi, sin H psi]``.

    ``psi`` rad (the blade azimuth); ``n_harm`` = H, 0 gives ``[1]`` (the random walk).
    """
    out[0] = 1.0
    for h in range(1, n_harm + 1):
        out[2 * h - 1] = np.cos(h * psi)
        out[2 * h] = np.sin(h * psi)


@njit(cache=True, nogil=True)
def expand_inputs(c, t, p):  # pragma: no cover
    """``p = T c``: ``p`` (n_p,) N from the coefficients ``c`` (n_p L,) N and the basis
    ``t`` (L,) of :func:`harmonic_basis` (``L = 2 H + 1``)."""
    L = t.shape[0]
    for j in range(p.shape[0]):
        acc = 0.0
        for m in range(L):
            acc += t[m] * c[j * L + m]
        p[j] = acc


@njit(cache=True, nogil=True)
def expand_columns(Mp, t, Mc):  # pragma: no cover
    """``Mc = Mp T``: ``Mp`` (r, n_p) (``G`` or ``D``, per N) to ``Mc`` (r, n_p L)."""
    L = t.shape[0]
    for i in range(Mp.shape[0]):
        for j in range(Mp.shape[1]):
            v = Mp[i, j]
            for m in range(L):
                Mc[i, j * L + m] = v * t[m]


@dataclass(frozen=True)
class InputModel:
    """The filter's model of the unknown inputs (``filter.input_model``).

    Attributes
    ----------
    kind : {"random_walk", "harmonic"}
    n_harmonics : int
        ``H``, the highest azimuthal harmonic of the harmonic model (0 for the random walk).
    q_harmonics : tuple of float, N^2
        Random-walk variance per step of the coefficients of harmonic ``0 .. H`` (the same
        for the cosine and the sine coefficient of a harmonic).
    """

    kind: str = "random_walk"
    n_harmonics: int = 0
    q_harmonics: tuple[float, ...] = ()

    @property
    def harmonic(self) -> bool:
        """True for the harmonic model (the state holds coefficients)."""
        return self.kind == "harmonic"

    @property
    def n_terms(self) -> int:
        """``L = 2 H + 1`` coefficients per input."""
        return 2 * self.n_harmonics + 1

    def n_states(self, n_p: int) -> int:
        """Input states per blade: ``n_p`` (random walk) or ``n_p (2 H + 1)``."""
        return n_p * self.n_terms if self.harmonic else n_p

    def q_diag(self, n_p: int) -> np.ndarray:
        """(n_states,) random-walk variances of the coefficients, input-major, N^2."""
        qh = np.asarray(self.q_harmonics, dtype=float)
        per = np.concatenate(([qh[0]], np.repeat(qh[1:], 2)))
        return np.tile(per, n_p)

    def coefficient_names(self, inputs: tuple[str, ...] | list[str]) -> list[str]:
        """``p.<body>.0``, ``p.<body>.1c``, ``p.<body>.1s``, ... (input-major)."""
        terms = ["0"] + [f"{h}{cs}" for h in range(1, self.n_harmonics + 1) for cs in "cs"]
        return [f"p.{b}.{t}" for b in inputs for t in terms]


def basis(psi: float, n_harm: int) -> np.ndarray:
    """``t(psi)`` (2 H + 1,) of :func:`harmonic_basis`."""
    t = np.empty(2 * n_harm + 1)
    harmonic_basis(float(psi), n_harm, t)
    return t


def basis_matrix(psi: float, n_harm: int, n_p: int) -> np.ndarray:
    """``T(psi)`` (n_p, n_p (2 H + 1)), block diagonal."""
    return np.kron(np.eye(n_p), basis(psi, n_harm)[None, :])


def physical_inputs(c: np.ndarray, P_cc: np.ndarray, psi: np.ndarray, n_harm: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The inputs ``p = T(psi) c`` and their covariance ``T P_c T^T`` over a record.

    Parameters
    ----------
    c : ndarray, shape (..., n_p L), N
        Coefficients (input-major, ``L = 2 H + 1``).
    P_cc : ndarray, shape (..., n_p L, n_p L), N^2
    psi : ndarray, shape (...), rad
        The blade azimuth of each sample.
    n_harm : int

    Returns
    -------
    p : ndarray, shape (..., n_p), N
    P_pp : ndarray, shape (..., n_p, n_p), N^2
    """
    L = 2 * n_harm + 1
    psi = np.asarray(psi, dtype=float)
    t = np.empty(psi.shape + (L,))
    t[..., 0] = 1.0
    for h in range(1, n_harm + 1):
        t[..., 2 * h - 1] = np.cos(h * psi)
        t[..., 2 * h] = np.sin(h * psi)
    n_p = c.shape[-1] // L
    cr = c.reshape(c.shape[:-1] + (n_p, L))
    p = np.einsum("...l,...jl->...j", t, cr)
    Pr = P_cc.reshape(P_cc.shape[:-2] + (n_p, L, n_p, L))
    # T P T^T without forming T: contract each L-block with t on both sides
    P_pp = np.einsum("...l,...jlim,...m->...ji", t, Pr, t, optimize=True)
    return p, P_pp


class HarmonicInputModel:
    """A blade model with the harmonic input model, as a ``DiscreteModel`` on ``[x, c]``.

    Wraps a model whose inputs are the physical forces ``p`` (``step``, ``measure`` and
    optionally ``measure_dummy`` and ``project``): ``step(x, c, k)`` steps the inner
    model with ``p = T(psi_{k+1}) c`` and returns ``G T``; ``measure(x, c, k)`` measures
    with ``p = T(psi_k) c`` and returns ``D T`` (the Python path of the filter, dropout
    steps; the compiled loop does the same in
    :func:`rotorid.estimation._rotor_kernels.filter_steps`).

    Parameters
    ----------
    inner : DiscreteModel
        Physical-input model (``n_p`` inputs, N).
    azimuth : callable
        ``azimuth(k)``: the blade azimuth at sample ``k``, rad.
    n_harm : int
        ``H``.
    """

    def __init__(self, inner: Any, azimuth: Callable[[int], float], n_harm: int):
        self.inner = inner
        self.azimuth = azimuth
        self.n_harm = int(n_harm)
        self.n_x = inner.n_x
        self.n_inputs = inner.n_p
        self.n_p = inner.n_p * (2 * self.n_harm + 1)

    def _T(self, k: int) -> np.ndarray:
        return basis_matrix(self.azimuth(k), self.n_harm, self.n_inputs)

    def step(self, x: np.ndarray, c: np.ndarray, k: int) -> StepResult:
        """The inner step with ``p = T(psi_{k+1}) c``; ``G_c = G T(psi_{k+1})``."""
        T = self._T(k + 1)
        res = self.inner.step(x, T @ c, k)
        return StepResult(res.x_next, res.F, np.asarray(res.G) @ T)

    def measure(self, x: np.ndarray, c: np.ndarray, k: int) -> MeasureResult:
        """The inner measurement with ``p = T(psi_k) c``; ``D_c = D T(psi_k)``."""
        T = self._T(k)
        res = self.inner.measure(x, T @ c, k)
        return MeasureResult(res.y, res.H_x, np.asarray(res.H_p) @ T)

    def measure_dummy(self, x: np.ndarray, c: np.ndarray, k: int) -> MeasureResult:
        """The inner model's dummy pseudo-sensors, their input columns times ``T``."""
        T = self._T(k)
        res = self.inner.measure_dummy(x, T @ c, k)
        return MeasureResult(res.y, res.H_x, np.asarray(res.H_p) @ T)

    def project(self, x: np.ndarray) -> np.ndarray:
        """The inner model's constraint projection."""
        return self.inner.project(x)
