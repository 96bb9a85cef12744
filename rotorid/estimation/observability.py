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


def _null_energy(mat: np.ndarray, rtol: float) -> tuple[np.ndarray, np.ndarray, int]:
    n = mat.shape[1]
    _, s, vt = np.linalg.svd(mat, full_matrices=True)
    s_full = np.zeros(n)
    s_full[: s.shape[0]] = s
    smax = s_full[0] if n else 0.0
    weak = s_full <= rtol * smax
    energy = np.sum(vt[weak] ** 2, axis=0) if weak.any() else np.zeros(n)
    return s_full, energy, int(np.sum(~weak))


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
    s, energy_o, _ = _null_energy(O, weak_rtol)
    smax = s[0] if s.size else 0.0
    rank = int(np.sum(s > rtol * smax))
    cond = float(smax / s[-1]) if s.size and s[-1] > 0 else float("inf")

    pbh = np.vstack((F_s - np.eye(n_a), H_s))
    _, energy_pbh, _ = _null_energy(pbh, weak_rtol)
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

    return ObservabilityReport(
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
