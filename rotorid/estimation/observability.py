"""Observability check of a linearised augmented system (seed Section 2, Naets 2015).

Three complementary tests on ``(F_a, H_a)``:

* the rank and conditioning of the scaled observability matrix
  ``O = [H; H F^s; H F^{2s}; ...]`` (stride ``s``) by SVD;
* the Popov-Belevitch-Hautus test at ``lambda = 1``, the eigenvalue of the random-walk
  inputs: ``[F_a - I; H_a]`` must have full column rank. It fails exactly when a
  constant input combination produces no steady output, i.e. when the static gain
  from ``p`` to the sensors is rank-deficient. Velocity sensors have zero static gain,
  hence the rule of seed Section 2 (after Naets et al. 2015): at least as many
  position-level sensors as unknown inputs;
* that counting rule itself, when the number of position-level sensors is given.

Scaling: states are divided by ``state_scale`` (e.g. ``sqrt(diag P0)``) and
measurements by their noise standard deviation, so that singular values compare
quantities of like importance rather than metres with newtons.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rotorid.estimation.model import DiscreteModel


@dataclass(frozen=True)
class ObservabilityReport:
    """Result of :func:`observability_report`.

    Attributes
    ----------
    names : tuple of str
        Names of the augmented states ``[x, p]``.
    rank : int
        Numerical rank of the scaled observability matrix.
    singular_values : ndarray, shape (n_a,)
        Of the scaled observability matrix, descending (zero-padded).
    condition_number : float
        ``sigma_max / sigma_min`` (inf when rank-deficient to machine precision).
    pbh_rank : int
        Rank of the scaled ``[F_a - I; H_a]`` (PBH test at the random-walk eigenvalue).
    weak_energy : ndarray, shape (n_a,)
        Per state, the fraction of its scaled unit vector lying in the poorly
        observable subspace (union of both tests), 0..1.
    poorly_observable : tuple of str
        Names with ``weak_energy > weak_fraction``.
    n_inputs : int
    n_position_sensors : int or None
    warnings : tuple of str
        Human-readable findings (empty when everything is fine).
    """

    names: tuple[str, ...]
    rank: int
    singular_values: np.ndarray
    condition_number: float
    pbh_rank: int
    weak_energy: np.ndarray
    poorly_observable: tuple[str, ...]
    n_inputs: int
    n_position_sensors: int | None
    warnings: tuple[str, ...]
    #: Per requested target quantity (``targets`` of :func:`observability_report`), the
    #: fraction of its scaled direction in the poorly observable subspace, 0..1.
    target_weak_energy: tuple[tuple[str, float], ...] = ()

    @property
    def observable(self) -> bool:
        """Full rank in both tests."""
        n = len(self.names)
        return self.rank == n and self.pbh_rank == n


def augmented_jacobians(
    model: DiscreteModel, x: np.ndarray, p: np.ndarray, k: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Linearise a model's augmented system at ``(x, p)``.

    Parameters
    ----------
    model : DiscreteModel
    x : ndarray, shape (n_x,)
    p : ndarray, shape (n_p,)
    k : int
        Step index.

    Returns
    -------
    F_a : ndarray, shape (n_a, n_a)
        ``[[F, G], [0, I]]`` (seed eq. 3).
    H_a : ndarray, shape (n_y, n_a)
        ``[H_x, H_p]``, evaluated at the stepped state.
    """
    st = model.step(x, p, k)
    n_x, n_p = model.n_x, model.n_p
    F_a = np.eye(n_x + n_p)
    F_a[:n_x, :n_x] = st.F
    F_a[:n_x, n_x:] = st.G
    mr = model.measure(np.asarray(st.x_next), p, k + 1)
    H_a = np.hstack((mr.H_x, np.asarray(mr.H_p).reshape(-1, n_p)))
    return F_a, H_a


def observability_matrix(
    F: np.ndarray, H: np.ndarray, horizon: int | None = None, stride: int = 1
) -> np.ndarray:
    """Stacked ``[H; H F^s; ...; H F^{(horizon-1) s}]``.

    Parameters
    ----------
    F : ndarray, shape (n, n)
    H : ndarray, shape (m, n)
    horizon : int, optional
        Number of blocks (default ``n``).
    stride : int
        Steps between blocks (``s``); use ``> 1`` when ``dt`` is much shorter than the
        slowest dynamics of interest.

    Returns
    -------
    ndarray, shape (horizon * m, n)
    """
    n = F.shape[0]
    horizon = n if horizon is None else int(horizon)
    Fs = np.linalg.matrix_power(F, int(stride))
    blocks = []
    Hi = np.asarray(H, dtype=float)
    for _ in range(horizon):
        blocks.append(Hi)
        Hi = Hi @ Fs
    return np.vstack(blocks)


def position_sensor_rule(n_position_sensors: int, n_inputs: int) -> list[str]:
    """The seed's counting rule (Section 2, after Naets et al. 2015).

    Returns
    -------
    list of str
        One warning when fewer position-level sensors than unknown inputs.
    """
    if n_position_sensors < n_inputs:
        return [
            f"only {n_position_sensors} position-level sensor(s) for {n_inputs} unknown "
            "input(s): the augmented Kalman filter needs at least as many position-level "
            "sensors as inputs (Naets et al. 2015, seed Section 2); expect drift of the "
            "estimated inputs and displacements (consider dummy displacement measurements)"
        ]
    return []


def _null_energy(mat: np.ndarray, rtol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Singular values, per-coordinate weak energy and the weak right singular vectors
    (rows, an orthonormal basis of the poorly observable subspace)."""
    n = mat.shape[1]
    _, s, vt = np.linalg.svd(mat, full_matrices=True)
    s_full = np.zeros(n)
    s_full[: s.shape[0]] = s
    smax = s_full[0] if n else 0.0
    weak = s_full <= rtol * smax
    energy = np.sum(vt[weak] ** 2, axis=0) if weak.any() else np.zeros(n)
    return s_full, energy, vt[weak]


def _weak_fraction(basis: np.ndarray, c: np.ndarray) -> float:
    """Fraction of the functional ``c`` (scaled coordinates) in the span of ``basis``."""
    nrm = float(c @ c)
    if nrm == 0.0 or basis.shape[0] == 0:
        return 0.0
    proj = basis @ c
    return float(proj @ proj) / nrm


def observability_report(
    F_a: np.ndarray,
    H_a: np.ndarray,
    *,
    n_p: int = 0,
    names: Sequence[str] | None = None,
    state_scale: np.ndarray | None = None,
    R: np.ndarray | None = None,
    horizon: int | None = None,
    stride: int = 1,
    rtol: float = 1e-10,
    weak_rtol: float = 1e-6,
    weak_fraction: float = 0.1,
    n_position_sensors: int | None = None,
    targets: Sequence[tuple[str, np.ndarray]] = (),
) -> ObservabilityReport:
    """Observability of the augmented system and the position-sensor rule.

    Parameters
    ----------
    F_a : ndarray, shape (n_a, n_a)
        Augmented step Jacobian (:func:`augmented_jacobians`).
    H_a : ndarray, shape (n_y, n_a)
    n_p : int
        Number of inputs (the last ``n_p`` augmented states).
    names : sequence of str, optional
        Names of all ``n_a`` augmented states, or of the ``n_x`` physical states only
        (inputs are then called ``p0``, ``p1``...).
    state_scale : ndarray, shape (n_a,), optional
        Typical magnitude of each state (model units); default ones.
    R : ndarray, shape (n_y,) or (n_y, n_y), optional
        Measurement-noise covariance used to scale the rows; default identity.
    horizon, stride : int
        See :func:`observability_matrix`.
    rtol : float
        Singular values below ``rtol sigma_max`` count as zero (rank).
    weak_rtol : float
        Singular values below ``weak_rtol sigma_max`` mark poorly observable directions.
    weak_fraction : float
        A state is listed as poorly observable when more than this fraction of it lies
        in the poorly observable subspace.
    n_position_sensors : int, optional
        Number of position-level sensors, for the counting rule.
    targets : sequence of (str, ndarray (n_a,))
        Linear functionals ``c^T x_a`` the user needs (an input, a hinge angle, a tip
        deflection...), in model units. Each gets the fraction of its scaled direction
        ``diag(scale) c`` in the poorly observable subspace (union of both tests); a
        functional is estimable exactly when that fraction is 0, whatever happens to the
        individual states.

    Returns
    -------
    ObservabilityReport
    """
    F_a = np.asarray(F_a, dtype=float)
    H_a = np.asarray(H_a, dtype=float)
    n_a = F_a.shape[0]
    n_x = n_a - n_p
    if names is None:
        names = [f"x{i}" for i in range(n_x)]
    names = list(names)
    if len(names) == n_x:
        names += [f"p{i}" for i in range(n_p)]
    if len(names) != n_a:
        raise ValueError(f"{len(names)} names for {n_a} augmented states")
    scale = np.ones(n_a) if state_scale is None else np.asarray(state_scale, dtype=float)

    # scaled coordinates: x = diag(scale) z, measurement rows whitened by R^{-1/2}
    F_s = F_a * scale[None, :] / scale[:, None]
    H_s = H_a * scale[None, :]
    if R is not None:
        R = np.asarray(R, dtype=float)
        if R.ndim == 1:
            H_s = H_s / np.sqrt(R)[:, None]
        else:
            H_s = np.linalg.solve(np.linalg.cholesky(R), H_s)

    O = observability_matrix(F_s, H_s, horizon=horizon, stride=stride)
    s, energy_o, weak_o = _null_energy(O, weak_rtol)
    smax = s[0] if s.size else 0.0
    rank = int(np.sum(s > rtol * smax))
    cond = float(smax / s[-1]) if s.size and s[-1] > 0 else float("inf")

    pbh = np.vstack((F_s - np.eye(n_a), H_s))
    _, energy_pbh, weak_pbh = _null_energy(pbh, weak_rtol)
    s_pbh = np.linalg.svd(pbh, compute_uv=False)
    pbh_rank = int(np.sum(s_pbh > rtol * s_pbh[0])) if s_pbh.size else 0

    energy = np.maximum(energy_o, energy_pbh)
    weak_names = tuple(nm for nm, e in zip(names, energy, strict=True) if e > weak_fraction)

    warnings: list[str] = []
    listed = ", ".join(weak_names) if weak_names else "(spread over many states)"
    if rank < n_a:
        warnings.append(
            f"augmented system is not observable: observability matrix rank {rank} of "
            f"{n_a}; unobservable or poorly observable: {listed}"
        )
    elif cond > 1.0 / weak_rtol:
        warnings.append(
            f"augmented system is poorly observable: condition number {cond:.2e}; "
            f"poorly observable: {listed}"
        )
    if pbh_rank < n_a:
        warnings.append(
            f"the unknown inputs are not identifiable from the steady sensor response "
            f"(PBH rank at lambda=1: {pbh_rank} of {n_a}); affected: {listed}"
        )
    if n_position_sensors is not None:
        warnings += position_sensor_rule(n_position_sensors, n_p)

    target_energy = tuple(
        (name, max(_weak_fraction(weak_o, scale * c), _weak_fraction(weak_pbh, scale * c)))
        for name, c in targets
    )
    return ObservabilityReport(
        target_weak_energy=target_energy,
        names=tuple(names),
        rank=rank,
        singular_values=s,
        condition_number=cond,
        pbh_rank=pbh_rank,
        weak_energy=energy,
        poorly_observable=weak_names,
        n_inputs=n_p,
        n_position_sensors=n_position_sensors,
        warnings=tuple(warnings),
    )


def model_observability_report(
    model: DiscreteModel, x: np.ndarray, p: np.ndarray, k: int = 0, **kwargs: Any
) -> ObservabilityReport:
    """:func:`observability_report` of a model linearised at ``(x, p)``.

    Parameters
    ----------
    model : DiscreteModel
    x : ndarray, shape (n_x,)
    p : ndarray, shape (n_p,)
    k : int
        Step index of the linearisation.
    **kwargs
        Passed to :func:`observability_report` (``n_p`` is taken from the model).
        Note that the model's ``step`` is called once.
    """
    F_a, H_a = augmented_jacobians(model, x, p, k)
    return observability_report(F_a, H_a, n_p=model.n_p, **kwargs)


@dataclass(frozen=True)
class ModalObservability:
    """Result of :func:`modal_observability`.

    Attributes
    ----------
    eigenvalues : ndarray, shape (n_slow,), complex
        Eigenvalues of the scaled ``F_a`` whose modes live at least ``min_life`` steps.
    information : ndarray, shape (n_slow,)
        Evidence about each slow mode over its lifetime: ``|R^{-1/2} H v|^2 L`` for the
        mode ``v`` normalised to one prior standard deviation and its lifetime ``L``
        (steps, at most ``window``). Below 1 a one-sigma excursion of the mode is hidden
        in the noise: the mode is poorly observable.
    target_weak_energy : tuple of (str, float)
        Per target functional, the fraction of its modal participation (slow modes,
        squared) on poorly observable modes, 0..1.
    """

    eigenvalues: np.ndarray
    information: np.ndarray
    target_weak_energy: tuple[tuple[str, float], ...]


def modal_observability(
    F_a: np.ndarray,
    H_a: np.ndarray,
    targets: Sequence[tuple[str, np.ndarray]],
    *,
    state_scale: np.ndarray | None = None,
    R: np.ndarray | None = None,
    window: int = 1000,
    min_life: float = 10.0,
) -> ModalObservability:
    """Which of the user's target quantities ride on modes the sensors cannot see.

    A Kalman filter needs detectability, not observability: a mode that decays within a
    few steps (the stiff axial and shear modes of the segment model, damped by BDF) is
    harmless however poorly it is measured. Each mode ``v`` of the scaled ``F_a`` that
    lives at least ``min_life`` steps (``L = min(1 / (1 - |lambda|), window)``; the
    random-walk inputs and other ``|lambda| >= 1`` modes get ``window``) is scored by the
    evidence ``|R^{-1/2} H v|^2 L`` a one-prior-sigma excursion leaves in the sensors
    over its lifetime (PBH per eigenvalue, weighted by noise and time). A target
    functional ``c`` (model units, e.g. an input, a tip deflection) is then split over
    the modes, ``c^T v_k``, and its weak energy is the share on modes with evidence
    below 1.

    Parameters
    ----------
    F_a : ndarray, shape (n_a, n_a)
    H_a : ndarray, shape (n_y, n_a)
    targets : sequence of (str, ndarray (n_a,))
    state_scale : ndarray, shape (n_a,), optional
        Prior standard deviation of each state (model units).
    R : ndarray, shape (n_y,), optional
        Measurement noise variances.
    window : int
        Longest lifetime counted, steps (e.g. one second of samples).
    min_life : float
        Modes living fewer steps are ignored.

    Returns
    -------
    ModalObservability
    """
    F_a = np.asarray(F_a, dtype=float)
    H_a = np.asarray(H_a, dtype=float)
    n_a = F_a.shape[0]
    scale = np.ones(n_a) if state_scale is None else np.asarray(state_scale, dtype=float)
    F_s = F_a * scale[None, :] / scale[:, None]
    H_s = H_a * scale[None, :]
    if R is not None:
        H_s = H_s / np.sqrt(np.asarray(R, dtype=float))[:, None]
    lam, V = np.linalg.eig(F_s)
    V = V / np.linalg.norm(V, axis=0, keepdims=True)
    mod = np.abs(lam)
    with np.errstate(divide="ignore"):
        life = np.where(mod < 1.0, 1.0 / np.maximum(1.0 - mod, 1e-300), np.inf)
    life = np.minimum(life, float(window))
    slow = life >= min_life
    info = np.sum(np.abs(H_s @ V[:, slow]) ** 2, axis=0) * life[slow]
    weak = info < 1.0
    # modal coordinates of a functional: c^T x = sum_k (c^T v_k) m_k
    out = []
    for name, c in targets:
        a = np.abs((scale * np.asarray(c, dtype=float)) @ V[:, slow]) ** 2
        tot = float(a.sum())
        out.append((name, float(a[weak].sum()) / tot if tot > 0 else 0.0))
    return ModalObservability(lam[slow], info, tuple(out))
