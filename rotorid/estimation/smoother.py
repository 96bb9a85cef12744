"""Fixed-interval Rauch-Tung-Striebel smoother of the augmented Kalman filter.

Offline identification uses the whole record: the smoothed estimate at ``t_k`` is
conditioned on every measurement, before and after ``t_k``, instead of the past ones
only (the filter, :mod:`rotorid.estimation.akf`). The smoother runs backwards over the
filter's own quantities: per step ``k`` the posterior ``(x^+_k, P^+_k)``, the prior at
the next step ``(x^-_{k+1}, P^-_{k+1})`` and the step Jacobian ``F_a`` of the
augmented model (seed eq. 10-11):

.. math::
    F_a = \\begin{bmatrix} F & G \\\\ 0 & I \\end{bmatrix}, \\qquad
    C_k = P^+_k F_a^T (P^-_{k+1})^{-1},

    x^s_k = x^+_k + C_k (x^s_{k+1} - x^-_{k+1}), \\qquad
    P^s_k = P^+_k + C_k (P^s_{k+1} - P^-_{k+1}) C_k^T,

from ``x^s_n = x^+_n``, ``P^s_n = P^+_n`` (Rauch, Tung and Striebel 1965; Saerkkae,
*Bayesian Filtering and Smoothing*, 2013, eq. 8.6; the extended smoother with ``F_a``
linearised at ``x^+_k`` and the model's own nonlinear prediction ``x^-_{k+1}``, Saerkkae
eq. 9.3). The unknown inputs are part of the augmented state, so they are smoothed with
their cross-covariances to the states: the ``G`` block of ``F_a`` couples them, and the
prior mean ``x^-_{k+1}`` is the model step *with* the input held over the step
(FilterPy's ``rts_smoother`` predicts ``F x`` and drops that input term).

Memory
------
The backward pass needs full covariances (``n_a^2`` each) per step, which a long record
cannot hold (10 min at 1 kHz: 6e5 steps x 3 x 62^2 x 8 B = 55 GB per blade of the paper
rotor). The rotor smoother (:func:`smooth_blade`) therefore checkpoints the forward pass
(:class:`Checkpoints`: the covariance and the Newton matrix at the start of every segment
of ``segment`` steps) and, going backwards segment by segment, replays the filter over
one segment from its checkpoint, recording what the backward pass needs, then smooths it
(:func:`rts_segment`). The replay is the forward pass itself (same compiled loop, same
starting data): it reproduces the filter bit for bit. The budget is stated by
:func:`memory_bytes`.

Nothing here reads the reference model.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numba
import numpy as np

from rotorid.estimation.akf import FilterProblem
from rotorid.estimation.errors import FilterDiverged
from rotorid.estimation.model import DiscreteModel, StepResult

#: Steps of the compiled filter loop per call (rotor_filter's chunk); a segment is a
#: multiple of it so that the replay makes the same calls as the forward pass.
CHUNK = 200


@numba.njit(cache=True, nogil=True)
def rts_segment(xf, Pf, xm, Pm, F, G, xs, Ps):  # pragma: no cover
    """Backward RTS recursion over one segment of ``L`` steps, in place.

    Parameters
    ----------
    xf : ndarray, shape (L, n_a)
        Posterior means ``x^+_k`` at ``k = k0 .. k0+L-1``; overwritten with ``x^s_k``.
    Pf : ndarray, shape (L, n_a, n_a)
        Posterior covariances ``P^+_k``; overwritten with ``P^s_k``.
    xm : ndarray, shape (L, n_a)
        Prior means ``x^-_{k+1}`` (the model step from ``x^+_k`` with the input held).
    Pm : ndarray, shape (L, n_a, n_a)
        Prior covariances ``P^-_{k+1} = F_a P^+_k F_a^T + Q``.
    F : ndarray, shape (L, n_x, n_x)
    G : ndarray, shape (L, n_x, n_p)
        Step Jacobians of step ``k -> k+1``.
    xs : ndarray, shape (n_a,)
        In: the smoothed mean at ``k0 + L``; out: at ``k0``.
    Ps : ndarray, shape (n_a, n_a)
        In: the smoothed covariance at ``k0 + L``; out: at ``k0``.

    Notes
    -----
    ``C^T = (P^-)^{-1} F_a P^+`` by a solve with the correlation-scaled ``P^-``
    (``D P^- D``, ``D = diag(P^-)^{-1/2}``: the states span m, rad and N, and unscaled
    the matrix's condition number is ~1e16). ``F_a P^+`` is formed blockwise: its ``p``
    rows are copies of ``P^+``.
    """
    L, n_a = xf.shape
    n_x = F.shape[1]
    A = np.empty((n_a, n_a))
    for j in range(L - 1, -1, -1):
        P = Pf[j]
        # A = F_a P^+ : the x rows [F G] P, the p rows [0 I] P
        A[:n_x, :] = np.dot(F[j], np.ascontiguousarray(P[:n_x, :]))
        if n_a > n_x:
            A[:n_x, :] += np.dot(G[j], np.ascontiguousarray(P[n_x:, :]))
            A[n_x:, :] = P[n_x:, :]
        Pmj = Pm[j]
        d = np.empty(n_a)
        for i in range(n_a):
            d[i] = 1.0 / np.sqrt(Pmj[i, i])
        Sc = np.empty((n_a, n_a))
        B = np.empty((n_a, n_a))
        for i in range(n_a):
            for c in range(n_a):
                Sc[i, c] = d[i] * Pmj[i, c] * d[c]
                B[i, c] = d[i] * A[i, c]
        Ct = np.linalg.solve(Sc, B)
        for i in range(n_a):
            for c in range(n_a):
                Ct[i, c] *= d[i]
        C = np.ascontiguousarray(Ct.T)  # C = P^+ F_a^T (P^-)^{-1}, (n_a, n_a)
        # x^s_k = x^+_k + C (x^s_{k+1} - x^-_{k+1})
        dx = xs - xm[j]
        xs[:] = xf[j] + np.dot(C, dx)
        # P^s_k = P^+_k + C (P^s_{k+1} - P^-_{k+1}) C^T
        dP = Ps - Pmj
        Pn = P + np.dot(C, np.dot(dP, Ct))
        for i in range(n_a):
            for c in range(i + 1, n_a):
                a = 0.5 * (Pn[i, c] + Pn[c, i])
                Pn[i, c] = a
                Pn[c, i] = a
        Ps[:, :] = Pn
        xf[j] = xs
        Pf[j] = Pn


@dataclass(frozen=True)
class SmootherResult:
    """Filtered and smoothed estimates of a whole run (generic models).

    Row ``k`` belongs to ``t_k = k dt`` (row 0: the initial condition).

    Attributes
    ----------
    x_filtered, x_smoothed : ndarray, shape (n + 1, n_x)
    p_filtered, p_smoothed : ndarray, shape (n + 1, n_p), N
    P_filtered, P_smoothed : ndarray, shape (n + 1, n_a, n_a)
        Full covariances of ``[x, p]`` (the generic path keeps them all: it is meant for
        small models and tests; the rotor path bounds its memory, :func:`smooth_blade`).
    """

    x_filtered: np.ndarray
    p_filtered: np.ndarray
    P_filtered: np.ndarray
    x_smoothed: np.ndarray
    p_smoothed: np.ndarray
    P_smoothed: np.ndarray


class StepRecorder:
    """A :class:`DiscreteModel` proxy that keeps the last step's result (F, G, x^-)."""

    def __init__(self, model: DiscreteModel):
        self.model = model
        self.n_x = model.n_x
        self.n_p = model.n_p
        self.last: StepResult | None = None

    def step(self, x, p, k):
        self.last = self.model.step(x, p, k)
        return self.last

    def measure(self, x, p, k):
        return self.model.measure(x, p, k)


def run_smoother(
    model: DiscreteModel,
    ys: np.ndarray,
    x0: np.ndarray,
    p0: np.ndarray,
    P0: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    *,
    dummy_indices: Sequence[int] | None = None,
    dummy_std: float = 1e-2,
) -> SmootherResult:
    """Augmented Kalman filter then RTS smoother over a record (any DiscreteModel).

    Parameters
    ----------
    model, ys, x0, p0, P0, Q, R, dummy_indices, dummy_std
        As :func:`rotorid.estimation.akf.run_filter` (``ys`` row ``j`` at ``t_{j+1}``).

    Returns
    -------
    SmootherResult

    Raises
    ------
    FilterDiverged
        From the forward pass.
    """
    pb = FilterProblem.of(model, ys, x0, p0, P0, Q, R, dummy_indices=dummy_indices,
                          dummy_std=dummy_std)
    n = pb.ys.shape[0]
    rec = StepRecorder(model)
    n_x, n_p = pb.x0.shape[0], pb.p0.shape[0]
    n_a = n_x + n_p
    st = pb.initial_state()
    xf = np.empty((n + 1, n_a))
    Pf = np.empty((n + 1, n_a, n_a))
    xm = np.empty((n, n_a))
    Pm = np.empty((n, n_a, n_a))
    Fs = np.empty((n, n_x, n_x))
    Gs = np.empty((n, n_x, n_p))
    xf[0], Pf[0] = np.r_[st.x, st.p], st.P
    for k in range(n):
        prior, st, _ = pb.step(st, k, model=rec)  # the same step as run_filter's
        assert rec.last is not None
        Fs[k] = rec.last.F
        Gs[k] = np.asarray(rec.last.G, dtype=float).reshape(n_x, n_p)
        xm[k], Pm[k] = np.r_[prior.x, prior.p], prior.P
        xf[k + 1], Pf[k + 1] = np.r_[st.x, st.p], st.P
    xs = xf.copy()
    Ps = Pf.copy()
    carry_x, carry_P = xs[n].copy(), Ps[n].copy()
    if n:
        rts_segment(xs[:n], Ps[:n], xm, Pm, Fs, Gs, carry_x, carry_P)
    return SmootherResult(xf[:, :n_x], xf[:, n_x:], Pf, xs[:, :n_x], xs[:, n_x:], Ps)


# -- the rotor: checkpoints and replay -------------------------------------------------


def segment_steps(n_steps: int, n_x: int, n_p: int) -> int:
    """Segment length (steps, a multiple of :data:`CHUNK`) that minimises the memory.

    Checkpoints cost ``n_steps / L`` times :func:`checkpoint_bytes`, a segment ``L``
    times :func:`step_bytes`: their sum is smallest at
    ``L = sqrt(n_steps checkpoint / step)``.
    """
    c, s = checkpoint_bytes(n_x, n_p), step_bytes(n_x, n_p)
    L = np.sqrt(max(n_steps, 1) * c / s)
    return int(max(1, round(L / CHUNK)) * CHUNK)


def checkpoint_bytes(n_x: int, n_p: int) -> int:
    """Bytes of one blade checkpoint: ``P`` (n_a^2) and the Newton blocks (4 (n_x/2)^2)."""
    n_a = n_x + n_p
    return 8 * (n_a * n_a + 4 * (n_x // 2) ** 2 + 8)


def step_bytes(n_x: int, n_p: int) -> int:
    """Bytes the backward pass holds per replayed step and blade.

    ``x^-`` (n_a), ``P^+`` and ``P^-`` (n_a^2 each), ``F`` (n_x^2), ``G`` (n_x n_p).
    """
    n_a = n_x + n_p
    return 8 * (n_a + 2 * n_a * n_a + n_x * n_x + n_x * n_p)


def memory_bytes(n_steps: int, n_x: int, n_p: int, n_blades: int, n_workers: int = 1
                 ) -> int:
    """The smoother's working memory beyond its outputs (bytes).

    Checkpoints of every blade plus one replayed segment per concurrent worker.
    """
    L = segment_steps(n_steps, n_x, n_p)
    n_ck = -(-max(n_steps, 1) // L) + 1
    return (n_blades * n_ck * checkpoint_bytes(n_x, n_p)
            + n_workers * L * step_bytes(n_x, n_p))


@dataclass
class Checkpoints:
    """Forward-pass state of one blade at the start of every segment.

    ``P[i]``, ``blocks[i]``, ``ref[i]``: the posterior covariance, the Newton matrix
    blocks and their reference record when the filter reaches step ``i * segment``
    (what the compiled loop needs to continue from there exactly).
    """

    segment: int
    P: list[np.ndarray]
    blocks: list[np.ndarray]
    ref: list[np.ndarray]

    @classmethod
    def empty(cls, segment: int) -> Checkpoints:
        """No checkpoint yet."""
        if segment <= 0 or segment % CHUNK:
            raise ValueError(f"segment must be a positive multiple of {CHUNK}, got {segment}")
        return cls(segment, [], [], [])

    def save(self, k: int, P: np.ndarray, blocks: np.ndarray, ref: np.ndarray) -> None:
        """Keep the state at step ``k`` if it starts a segment (called at every chunk)."""
        if k % self.segment == 0 and k // self.segment == len(self.P):
            self.P.append(P.copy())
            self.blocks.append(blocks.copy())
            self.ref.append(ref.copy())


@dataclass
class Replay:
    """What the forward pass recorded over one segment (buffers reused between segments).

    Row ``j`` belongs to step ``k = k0 + j``: ``z[j]`` the prior state at ``k + 1``,
    ``Pf[j]`` the posterior covariance at ``k``, ``Pm[j]`` the prior covariance at
    ``k + 1``, ``F[j]``, ``G[j]`` the step Jacobians.
    """

    k0: int
    z: np.ndarray
    Pf: np.ndarray
    Pm: np.ndarray
    F: np.ndarray
    G: np.ndarray

    @classmethod
    def allocate(cls, L: int, n_x: int, n_p: int) -> Replay:
        """Buffers for ``L`` steps."""
        n_a = n_x + n_p
        return cls(-1, np.empty((L, n_x)), np.empty((L, n_a, n_a)), np.empty((L, n_a, n_a)),
                   np.empty((L, n_x, n_x)), np.empty((L, n_x, n_p)))

    @classmethod
    def disabled(cls) -> Replay:
        """Size-1 placeholders (the compiled loop's signature when nothing is recorded)."""
        return cls(-1, np.empty((1, 1)), np.empty((1, 1, 1)), np.empty((1, 1, 1)),
                   np.empty((1, 1, 1)), np.empty((1, 1, 1)))


@dataclass(frozen=True)
class BladeSmoothed:
    """Smoothed estimates of one blade.

    Attributes
    ----------
    x : ndarray, shape (n_t, n_x)
        Smoothed states (Euler parameters normalised).
    p : ndarray, shape (n_t, n_p), N
    P_diag : ndarray, shape (n_t, n_a)
    P_input : ndarray, shape (n_t, n_p, n_p), N^2
    Pv : ndarray, shape (n_t, n_v, n_v), m^2/s^2
        Covariance of the body-centre velocity states ``vidx``.
    """

    x: np.ndarray
    p: np.ndarray
    P_diag: np.ndarray
    P_input: np.ndarray
    Pv: np.ndarray


def smooth_blade(
    X: np.ndarray,
    Pp: np.ndarray,
    P_last: np.ndarray,
    checkpoints: Checkpoints,
    replay: Callable[[int, int, Replay], None],
    vidx: np.ndarray,
    quat: np.ndarray,
) -> BladeSmoothed:
    """RTS smoother of one blade filter by segment replay (bounded memory).

    Parameters
    ----------
    X : ndarray, shape (n_t, n_x)
        The blade's filtered (posterior) states.
    Pp : ndarray, shape (n_t, n_p), N
        Its filtered inputs.
    P_last : ndarray, shape (n_a, n_a)
        Posterior covariance at the last step.
    checkpoints : Checkpoints
        From the forward pass.
    replay : callable(k0, k1, rec)
        Reruns the forward pass over steps ``k0 .. k1-1`` from the checkpoint at ``k0``
        into ``rec`` (``rec.k0 = k0``).
    vidx : ndarray of int, shape (n_v,)
        State indices of the body-centre velocities (their covariance block is kept).
    quat : ndarray of int, shape (n_bodies, 4)
        Euler-parameter indices: the smoothed parameters are normalised (the
        constraint projection of the filter).

    Returns
    -------
    BladeSmoothed
    """
    n_t, n_x = X.shape
    n_p = Pp.shape[1]
    n_a = n_x + n_p
    n_steps = n_t - 1
    L = checkpoints.segment
    xs_all = np.empty((n_t, n_a))
    xs_all[:, :n_x], xs_all[:, n_x:] = X, Pp
    P_diag = np.empty((n_t, n_a))
    P_input = np.empty((n_t, n_p, n_p))
    Pv = np.empty((n_t, vidx.size, vidx.size))
    carry_x = xs_all[-1].copy()
    carry_P = np.array(P_last, dtype=float)

    def keep(ks: slice, P: np.ndarray) -> None:
        """The kept parts of the smoothed covariances ``P`` (m, n_a, n_a) of steps ``ks``."""
        P_diag[ks] = np.einsum("kii->ki", P)
        P_input[ks] = P[:, n_x:, n_x:]
        Pv[ks] = P[:, vidx[:, None], vidx[None, :]]

    keep(slice(n_steps, n_steps + 1), carry_P[None])
    rec = Replay.allocate(min(L, max(n_steps, 1)), n_x, n_p)
    n_seg = -(-n_steps // L)
    if len(checkpoints.P) < n_seg:
        raise ValueError(f"{len(checkpoints.P)} checkpoints for {n_seg} segments")
    for s in range(n_seg - 1, -1, -1):
        k0, k1 = s * L, min((s + 1) * L, n_steps)
        m = k1 - k0
        rec.k0 = k0
        replay(k0, k1, rec)
        xm = np.empty((m, n_a))
        xm[:, :n_x] = rec.z[:m]
        xm[:, n_x:] = Pp[k0:k1]  # the input is held over the step
        xf = np.ascontiguousarray(xs_all[k0:k1])
        Pf = rec.Pf[:m]
        rts_segment(xf, Pf, xm, rec.Pm[:m], rec.F[:m], rec.G[:m], carry_x, carry_P)
        xs_all[k0:k1] = xf
        keep(slice(k0, k1), Pf)
    xs = xs_all[:, :n_x].copy()
    # the constraint projection of the smoothed states; the last is the filter's posterior,
    # already projected (normalising it again would move it by round-off)
    qp = xs[:-1, quat]
    xs[:-1, quat] = qp / np.linalg.norm(qp, axis=-1, keepdims=True)
    if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(P_diag))):
        raise FilterDiverged("non-finite smoothed estimate (the backward pass)")
    return BladeSmoothed(xs, xs_all[:, n_x:].copy(), P_diag, P_input, Pv)
