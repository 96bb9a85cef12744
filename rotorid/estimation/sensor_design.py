"""Sensor-layout design: which K of a candidate set estimate the unknown inputs best.

Criterion (Riccati)
-------------------
The augmented system of seed eq. 3, linearised about the filter model's steady hover
state in the hub-rotating frame (:func:`steady_hover_linearisation`), is time-invariant
for sensors that turn with the blade (strain, bending moment, accelerometers in the
section axes, hub-rotating kinematics, fixed-frame ``z``). For a sensor subset ``S`` the
Kalman filter's covariance converges to the stabilising solution of the discrete
algebraic Riccati equation (DARE)

.. math:: P = F P F^T - F P H_S^T (H_S P H_S^T + R_S)^{-1} H_S P F^T + Q,

the predicted covariance; the filtered one is
``P^+ = P - P H_S^T (H_S P H_S^T + R_S)^{-1} H_S P``. The design criterion is a scalar of
the inputs' block ``P^+_pp`` (N^2): ``logdet`` (D-optimal: the volume of the inputs'
confidence ellipsoid, invariant to the inputs' scaling) or ``trace`` (A-optimal: the sum
of the input variances). Smaller is better; adding a sensor never makes it larger
(information adds; :func:`greedy_design` relies on that).

A subset that leaves an unknown-input combination undetectable (fewer position-level
sensors than inputs, seed Section 2 after Naets et al. 2015) has no stabilising DARE
solution: its input covariance grows without bound. Such subsets are ranked after every
detectable one by the same criterion after a finite horizon of Riccati steps from the
zero covariance (``2^10`` steps, :data:`HORIZON_DOUBLINGS`), so that the greedy search
still moves towards detectability.

Search
------
Greedy forward selection (add the candidate that lowers the criterion most, repeat to
``K``), then optionally a swap pass (exchange a chosen sensor for an unchosen one while
that lowers the criterion, first improvement, until no swap helps). Greedy is not
optimal in general (the log-det of a Riccati covariance is not a submodular set
function of the sensors), which is why the swap pass and the Monte Carlo check of
``rotorid design-sensors`` follow.

Pure: arrays in, frozen dataclasses out.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

Criterion = Literal["logdet", "trace"]
#: Doublings (2^10 = 1024 Riccati steps from P = 0) that rank the undetectable subsets.
HORIZON_DOUBLINGS = 10


@dataclass(frozen=True)
class LinearAugmented:
    """A time-invariant augmented system ``x_{k+1} = F x_k + w``, ``y = H x + v``.

    Attributes
    ----------
    F : ndarray, shape (n, n)
        Transition of the independent augmented states (tangent space, inputs last).
    Q : ndarray, shape (n, n)
        Process-noise covariance per step (model units squared).
    P0 : ndarray, shape (n, n)
        Initial covariance; the Riccati solves run on the states scaled by the square
        roots of its diagonal.
    H : ndarray, shape (n_c, n)
        One row per candidate sensor.
    R : ndarray, shape (n_c,)
        Noise variance per candidate (its unit squared).
    n_p : int
        Unknown inputs (the last ``n_p`` states), N.
    names : tuple of str
        One per candidate.
    """

    F: np.ndarray
    Q: np.ndarray
    P0: np.ndarray
    H: np.ndarray
    R: np.ndarray
    n_p: int
    names: tuple[str, ...]

    @property
    def n_candidates(self) -> int:
        return self.H.shape[0]


@dataclass(frozen=True)
class SubsetScore:
    """The criterion of one sensor subset.

    Attributes
    ----------
    detectable : bool
        The DARE has a stabilising solution (the inputs' covariance stays bounded).
    value : float
        The criterion of ``P^+_pp`` (logdet: ln N^2 per input summed; trace: N^2); after
        ``2^HORIZON_DOUBLINGS`` Riccati steps from zero when not detectable.
    input_std : ndarray, shape (n_p,), N
        Square roots of the diagonal of ``P^+_pp``.
    """

    detectable: bool
    value: float
    input_std: np.ndarray

    @property
    def key(self) -> tuple[int, float]:
        """Sort key: every detectable subset before any undetectable one, then value."""
        return (0 if self.detectable else 1, self.value)


def doubling(F: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray,
             max_doublings: int = 60, rtol: float = 1e-13) -> tuple[np.ndarray, bool, int]:
    r"""Predicted covariance of the Kalman filter by the structured doubling algorithm.

    The filtering Riccati recursion ``P <- F P (I + G P)^{-1} F^T + Q``,
    ``G = H^T R^{-1} H`` (seed eq. 3's filter without its state), doubled from ``P = 0``
    by :func:`rotorid.estimation.riccati.doubling` (the package's one solver): after
    ``j`` doublings ``X_j`` is the predicted covariance after ``2^j`` steps (Chu, Fan,
    Lin & Wang 2004). It converges quadratically to the stabilising DARE solution when
    ``(F, H)`` is detectable and ``(F, Q^{1/2})`` stabilisable; a few dozen small dense
    solves instead of a QZ decomposition.

    Returns
    -------
    P : ndarray, shape (n, n)
        After convergence, or after ``max_doublings`` (the last finite iterate).
    converged : bool
        ``|X' - X| <= rtol |X'|`` (max norms) was reached.
    doublings : int
    """
    from rotorid.estimation import riccati

    try:
        return riccati.doubling(riccati.RiccatiMap.step(F, H, Q, R), max_doublings, rtol)
    except (np.linalg.LinAlgError, ValueError):
        return np.asarray(Q, dtype=float), False, 0


def _posterior(P: np.ndarray, H: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``P^+ = P - K S K^T`` and the gain ``K = P H^T S^{-1}``, ``S = H P H^T + R``."""
    Rm = np.diag(R) if np.ndim(R) == 1 else np.asarray(R, dtype=float)
    if H.shape[0] == 0:
        return P, np.zeros((P.shape[0], 0))
    S = H @ P @ H.T + Rm
    K = np.linalg.solve(S, H @ P).T
    P_post = P - K @ S @ K.T
    return 0.5 * (P_post + P_post.T), K


def steady_covariance(F: np.ndarray, H: np.ndarray, Q: np.ndarray,
                      R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Steady predicted and filtered covariances of the Kalman filter (DARE).

    Solved by :func:`doubling` and checked: the closed loop ``F (I - K H)`` must be
    stable and ``P^+`` positive on its diagonal.

    Parameters
    ----------
    F : ndarray, shape (n, n)
    H : ndarray, shape (m, n)
    Q : ndarray, shape (n, n)
    R : ndarray, shape (m,) or (m, m)

    Returns
    -------
    P : ndarray, shape (n, n)
        Predicted (a priori) covariance, the stabilising DARE solution
        ``P = F P F^T - F P H^T (H P H^T + R)^{-1} H P F^T + Q``.
    P_post : ndarray, shape (n, n)
        Filtered (a posteriori) covariance ``P - P H^T (H P H^T + R)^{-1} H P``.

    Raises
    ------
    numpy.linalg.LinAlgError
        When ``(F, H)`` is not detectable (no stabilising solution).
    """
    P, converged, _ = doubling(F, H, Q, R)
    if not converged:
        raise np.linalg.LinAlgError("no stabilising DARE solution (doubling did not converge)")
    P_post, K = _posterior(P, H, R)
    A_cl = F - F @ K @ H
    if np.max(np.abs(np.linalg.eigvals(A_cl))) >= 1.0 + 1e-9 or np.min(np.diagonal(P_post)) < 0:
        raise np.linalg.LinAlgError("the DARE solution is not stabilising")
    return P, P_post


def _value(P_pp: np.ndarray, criterion: Criterion) -> float:
    if criterion == "trace":
        return float(np.trace(P_pp))
    sign, logdet = np.linalg.slogdet(P_pp)
    return float(logdet) if sign > 0 else float("inf")


def score_subset(sys: LinearAugmented, subset: Sequence[int],
                 criterion: Criterion = "logdet") -> SubsetScore:
    """The criterion of the candidates ``subset`` (indices into ``sys.H``)."""
    idx = np.asarray(list(subset), dtype=np.int64)
    # solved in states scaled by their prior std (metres next to newtons otherwise)
    d = np.sqrt(np.abs(np.diagonal(sys.P0)))
    d[d == 0.0] = 1.0
    F = sys.F * d[None, :] / d[:, None]
    Q = sys.Q / d[:, None] / d[None, :]
    H = sys.H[idx] * d[None, :]
    R = sys.R[idx]
    n_p = sys.n_p
    try:
        _, P_post = steady_covariance(F, H, Q, R)
        detectable = True
    except np.linalg.LinAlgError:
        # the finite horizon: 2^HORIZON_DOUBLINGS steps from P = 0
        P, _, _ = doubling(F, H, Q, R, max_doublings=HORIZON_DOUBLINGS, rtol=0.0)
        P_post, _ = _posterior(P, H, R)
        detectable = False
    P_pp = P_post[-n_p:, -n_p:] * d[-n_p:, None] * d[None, -n_p:]
    return SubsetScore(detectable, _value(P_pp, criterion),
                       np.sqrt(np.maximum(np.diagonal(P_pp), 0.0)))


@dataclass(frozen=True)
class DesignStep:
    """One step of the search: the subset after it and its score."""

    action: str
    subset: tuple[int, ...]
    score: SubsetScore


@dataclass(frozen=True)
class Design:
    """Result of :func:`greedy_design`.

    Attributes
    ----------
    subset : tuple of int
        Chosen candidates (indices), in the order greedy added them (swaps in place).
    score : SubsetScore
    history : tuple of DesignStep
        ``add`` per greedy step (the criterion after each added sensor) then ``swap``.
    evaluations : int
        Subsets scored (Riccati solves).
    """

    subset: tuple[int, ...]
    score: SubsetScore
    history: tuple[DesignStep, ...]
    evaluations: int


def greedy_design(
    sys: LinearAugmented,
    k: int,
    *,
    criterion: Criterion = "logdet",
    swap: bool = True,
    start: Sequence[int] = (),
    on_evaluation: Callable[[], None] | None = None,
    max_swap_passes: int = 10,
) -> Design:
    """Choose ``k`` candidates: greedy forward selection, then an optional swap pass.

    Parameters
    ----------
    sys : LinearAugmented
    k : int
        Sensors to choose (at most ``sys.n_candidates``).
    criterion : {"logdet", "trace"}
    swap : bool
        Exchange chosen and unchosen candidates while that lowers the criterion.
    start : sequence of int
        Candidates already chosen (e.g. the greedy result for ``k - 1``: greedy's nested
        layouts); they may be swapped out.
    on_evaluation : callable, optional
        Called after each subset scored (a progress bar).
    max_swap_passes : int
        At most this many passes over all (chosen, unchosen) pairs.

    Returns
    -------
    Design
    """
    n_c = sys.n_candidates
    if not 1 <= k <= n_c:
        raise ValueError(f"k = {k} sensors from {n_c} candidates")
    tick = on_evaluation or (lambda: None)
    count = [0]

    def score(sub: Sequence[int]) -> SubsetScore:
        count[0] += 1
        out = score_subset(sys, sub, criterion)
        tick()
        return out

    chosen = list(start)[:k]
    history: list[DesignStep] = []
    best = score(chosen) if chosen else None
    while len(chosen) < k:
        trials = [(score([*chosen, c]), c) for c in range(n_c) if c not in chosen]
        best, c = min(trials, key=lambda t: (t[0].key, t[1]))
        chosen.append(c)
        history.append(DesignStep(f"add {sys.names[c]}", tuple(chosen), best))
    assert best is not None
    if swap:
        for _ in range(max_swap_passes):
            improved = False
            for i in range(k):
                for c in range(n_c):
                    if c in chosen:
                        continue
                    trial = [*chosen[:i], c, *chosen[i + 1:]]
                    s = score(trial)
                    if s.key < best.key and not np.isclose(s.value, best.value, rtol=1e-12,
                                                           atol=1e-12):
                        out = sys.names[chosen[i]]
                        chosen, best, improved = trial, s, True
                        history.append(DesignStep(f"swap {out} -> {sys.names[c]}",
                                                  tuple(chosen), s))
            if not improved:
                break
    return Design(tuple(chosen), best, tuple(history), count[0])


# ----------------------------------------------------------------- the rotor's system


@dataclass(frozen=True)
class HoverLinearisation:
    """:func:`steady_hover_linearisation`'s result.

    Attributes
    ----------
    system : LinearAugmented
        In the hub-rotating frame, on the independent states (tangent space + inputs).
    x : ndarray, shape (n_x,)
        The steady hover state of blade 0 (fixed-frame components at azimuth ``psi``).
    p : ndarray, shape (n_p,), N
        The inputs held.
    psi : float, rad
    residual : float
        ``max |G(-Omega h) x_{k+1} - x_k|`` of the relative equilibrium (model units).
    state_names : tuple of str
        Of the independent states.
    basis : ndarray, shape (n_x + n_p, n)
        The independent states' directions in the model's augmented coordinates at
        ``(x, p)`` (``dx_a = basis dxi``).
    model : BladeFilterModel
        The blade-0 filter model with the candidates as its sensors.
    k : int
        The step the linearisation was taken at (azimuth ``psi``).
    """

    system: LinearAugmented
    x: np.ndarray
    p: np.ndarray
    psi: float
    residual: float
    state_names: tuple[str, ...]
    basis: np.ndarray | None = None
    model: object = None
    k: int = 0


def hover_inputs(pb, n_stations: int = 200) -> np.ndarray:
    """Steady hover value of each unknown input, N: the rigid-rotor blade-element lift
    (:func:`rotorid.aero.bemt.rigid_hover`) of every body's span given to the nearest
    input body (the filter's model has inputs on those bodies alone).

    Parameters
    ----------
    pb : Problem

    Returns
    -------
    ndarray, shape (n_p,), N
    """
    from rotorid.aero.bemt import rigid_hover
    from rotorid.multibody.system import build_user_model
    from rotorid.spec import user_aero, user_rotor

    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs)
    rotor = user_rotor(pb.rotor, pb.user_model.parameter_scale)
    _, loads = rigid_hover(rotor, user_aero(pb.aero, pb.user_model.parameter_scale),
                           n_stations)
    s = loads.r - rotor.root_radius
    dl = loads.thrust_per_length
    inputs = np.asarray(um.input_bodies)
    p = np.zeros(inputs.size)
    for i in range(um.n_bodies):
        inside = (s >= um.bodies.s_start[i]) & (s <= um.bodies.s_end[i])
        lift = float(np.trapezoid(np.where(inside, dl, 0.0), s))
        p[int(np.argmin(np.abs(inputs - i)))] += lift
    return p


def _rotation_invariant(s) -> bool:
    """A sensor whose reading is unchanged when the whole hovering rotor turns about the
    shaft (fixed-frame x and y kinematics are not: they make the problem periodic)."""
    return not (s.is_kinematic and s.frame == "fixed" and s.direction in ("x", "y"))


def steady_hover_linearisation(
    pb,
    candidates: Sequence,
    inputs: np.ndarray | None = None,
    *,
    tolerance: float = 1e-9,
    max_iterations: int = 30,
) -> HoverLinearisation:
    """The filter's model linearised about its steady hover state, hub-rotating frame.

    The filter's model (:class:`rotorid.estimation.rotor_filter.BladeFilterModel`: the
    user model without aerodynamics, gravity on, the inputs held at ``inputs``) turns with
    the hub; its steady hover state is a relative equilibrium of the BDF step,
    ``G(-Omega h) x_{k+1}(x_k) = x_k`` (``G``: the shaft rotation,
    :func:`rotorid.multibody.stepper.blade_rotation_matrix`), found by Newton's method on
    the independent states (:func:`rotorid.estimation.rotor_filter.tangent_basis`: the
    Euler-parameter norms removed; the multipliers follow the step). There the turned
    step Jacobian ``G(-Omega h) [F, G_p]`` and the sensor rows are the same at every step
    (the model is equivariant under shaft rotations): a time-invariant system. The
    process noise and ``P0`` are the config's (``filter``), carried to the independent
    states by the basis' pseudo-inverse; the candidates' noise is ``r_scale std^2``.

    Parameters
    ----------
    pb : Problem
    candidates : sequence of SensorSpec
        Rotation-invariant sensors (no fixed-frame x or y kinematics).
    inputs : ndarray, shape (n_p,), N, optional
        Held inputs; default :func:`hover_inputs`.
    tolerance : float
        Newton stops when the relative-equilibrium residual is below this (model units).

    Returns
    -------
    HoverLinearisation
    """
    from rotorid.estimation.rotor_filter import BladeFilterModel, _covariances, tangent_basis
    from rotorid.multibody.integrator import Excitation
    from rotorid.multibody.stepper import blade_rotation_matrix
    from rotorid.multibody.system import blade_state_slices, build_user_model, initial_state

    bad = [s.channel_name(0) for s in candidates if not _rotation_invariant(s)]
    if bad:
        raise ValueError(f"fixed-frame x/y sensors make the hover problem periodic: {bad}")
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    dt = pb.simulation.dt
    exc = Excitation(gravity_ramp=pb.simulation.gravity_ramp, gravity=True, aero=None)
    model = BladeFilterModel(um, 0, tuple(candidates), dt, exc)
    p = hover_inputs(pb) if inputs is None else np.asarray(inputs, dtype=float)
    # past the gravity ramp: full gravity; the azimuth there is Omega t_k
    k = int(np.ceil(pb.simulation.gravity_ramp / dt)) + 2
    psi = float(um.rotor.omega * k * dt)
    angles = dict(pb.filter.initial_hinge_angles)
    x = initial_state(um, hinge_angles=tuple(angles.get(h, 0.0) for h in um.chain.kinds),
                      azimuth=psi)[blade_state_slices(um)[0]]
    nh, N = um.n_hinges, um.n_bodies
    Grot = blade_rotation_matrix(nh, N, -um.rotor.omega * dt)
    n_x, n_p = model.n_x, model.n_p
    mu = slice(um.n_q + um.n_v, n_x)
    resid = np.inf
    for _ in range(max_iterations):
        st = model.step(x, p, k)
        r = Grot @ np.asarray(st.x_next) - x
        r[mu] = 0.0  # the multipliers follow the step (no memory in BDF1)
        resid = float(np.max(np.abs(r)))
        x = x.copy()
        x[mu] = (Grot @ np.asarray(st.x_next))[mu]
        if resid < tolerance:
            break
        T, _ = tangent_basis(model, x)
        J = (Grot @ st.F - np.eye(n_x)) @ T
        keep = slice(0, um.n_q + um.n_v)  # the multipliers' rows are no equations here
        dxi = np.linalg.lstsq(J[keep], -r[keep], rcond=None)[0]
        x = model.project(x + T @ dxi)
    else:
        raise RuntimeError(f"no steady hover state: relative-equilibrium residual {resid:.3g} "
                           f"after {max_iterations} Newton iterations")
    model._lu = None
    st = model.step(x, p, k)
    F_a = np.eye(n_x + n_p)
    F_a[:n_x, :n_x] = Grot @ st.F
    F_a[:n_x, n_x:] = Grot @ st.G
    mr = model.measure(x, p, k)
    H_a = np.hstack((mr.H_x, np.asarray(mr.H_p).reshape(-1, n_p)))
    # coordinates along the hub-rotating axes: the tangent basis of the state turned to
    # azimuth 0, turned back (the same system at every azimuth, not only at every step)
    T0, names = tangent_basis(model, blade_rotation_matrix(nh, N, -psi) @ x)
    T = blade_rotation_matrix(nh, N, psi) @ T0
    Ta = np.zeros((n_x + n_p, T.shape[1] + n_p))
    Ta[:n_x, : T.shape[1]] = T
    Ta[n_x:, T.shape[1]:] = np.eye(n_p)
    Tp = np.linalg.pinv(Ta)
    q, P0, _ = _covariances(pb, n_x, n_p, um.n_q, um.n_q + um.n_v, len(candidates), candidates)
    assert pb.noise is not None
    R = np.array([pb.filter.r_scale * pb.noise.std(s.quantity) ** 2 for s in candidates])
    system = LinearAugmented(
        F=Tp @ F_a @ Ta, Q=(Tp * q[None, :]) @ Tp.T, P0=Tp @ P0 @ Tp.T, H=H_a @ Ta, R=R,
        n_p=n_p, names=tuple(s.channel_name(0).removeprefix("blade0/") for s in candidates))
    model._lu = None
    return HoverLinearisation(system, x, p, psi, resid,
                              tuple(names) + tuple(f"p.{b}" for b in pb.filter.unknown_inputs),
                              basis=Ta, model=model, k=k)
