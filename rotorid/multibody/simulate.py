"""User-model simulation stage core: integrate the rotor under gravity or aerodynamics.

Pure function: specs in, :class:`UserModelResult` out (the lead's stage writes HDF5).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from rotorid.multibody.integrator import (
    Excitation,
    StepState,
    aero_section_loads,
    history,
    residual_only,
    solve_step,
)
from rotorid.multibody.quaternion import rotation_matrix
from rotorid.multibody.system import (
    UserModel,
    blade_state_slices,
    build_user_model,
    initial_state,
)
from rotorid.signals import last_revolution_mean
from rotorid.spec import AeroSpec, RotorSpec, SimulationSpec, UserModelSpec, c1_ramp

__all__ = ["UserModelResult", "simulate_user_model", "rotor_thrust", "simulate_model"]


@dataclass(frozen=True)
class UserModelResult:
    """Time histories of the user model (``n`` steps, ``n + 1`` samples).

    Attributes
    ----------
    time : ndarray, shape (n+1,), s
    q : ndarray, shape (n+1, n_blades, n_q)
        Coordinates per blade (hinge angles rad, body centres m, Euler parameters).
    v : ndarray, shape (n+1, n_blades, n_v)
        Velocities per blade (rad/s, m/s, body-frame rad/s).
    lam : ndarray, shape (n+1, n_blades, 0)
        Velocity-level multipliers (none exist in this formulation, see system.py).
    mu : ndarray, shape (n+1, n_blades, N_b)
        GGL multipliers of the Euler-parameter norm constraints, 1/s.
    position_fixed, velocity_fixed : ndarray, shape (n+1, n_blades, N_b, 3), m, m/s
    position_rotating, velocity_rotating : ndarray, shape (n+1, n_blades, N_b, 3), m, m/s
        Positions and absolute (inertial) velocities in each blade's hub-rotating axes
        (i1, i2, i3), the convention of the reference model's sensors.
    hinge_kinds : tuple of str
    hinge_angles, hinge_rates : ndarray, shape (n+1, n_blades, n_h), rad, rad/s
    hub_torque : ndarray, shape (n+1,), N m
        Torque about +z that drives the hub at the prescribed speed.
    applied_force : ndarray, shape (n+1, n_blades, N_b, 3), N
        External force on each body, fixed frame (gravity plus aerodynamics).
    body_radius : ndarray, shape (N_b,), m
        Undeformed spanwise radius of each body centre from the shaft.
    steady_vertical_displacement : ndarray, shape (n_blades, N_b), m
        Mean fixed-frame z of each body centre over the last full revolution (last 10 %
        of the run when the rotor does not turn); the undeformed centres lie at z = 0.
    thrust : ndarray, shape (n+1,), N
        Rotor aerodynamic thrust (zeros for the gravity case).
    lambda_i : ndarray, shape (n+1,)
        Induced inflow ratio used for the step ending at each sample.
    kinetic_energy, potential_energy, elastic_energy : ndarray, shape (n+1,), J
    dissipation : ndarray, shape (n+1,), W
        Power dissipated by hinge dampers and structural damping.
    newton_iterations : ndarray, shape (n+1,), int
    """

    time: np.ndarray
    q: np.ndarray
    v: np.ndarray
    lam: np.ndarray
    mu: np.ndarray
    position_fixed: np.ndarray
    velocity_fixed: np.ndarray
    position_rotating: np.ndarray
    velocity_rotating: np.ndarray
    hinge_kinds: tuple[str, ...]
    hinge_angles: np.ndarray
    hinge_rates: np.ndarray
    hub_torque: np.ndarray
    applied_force: np.ndarray
    body_radius: np.ndarray
    steady_vertical_displacement: np.ndarray
    thrust: np.ndarray
    lambda_i: np.ndarray
    kinetic_energy: np.ndarray
    potential_energy: np.ndarray
    elastic_energy: np.ndarray
    dissipation: np.ndarray
    newton_iterations: np.ndarray


def rotor_thrust(model: UserModel, z: np.ndarray, exc: Excitation, t: float):
    """Rotor thrust (N) at state ``z`` and its derivative w.r.t. ``lambda_i`` (N)."""
    rot = model.rotor
    du = np.array([0.0, 0.0, -rot.omega * rot.radius])
    thrust, dthrust = 0.0, 0.0
    for sl in blade_state_slices(model):
        zb = z[sl]
        f, D, _ = aero_section_loads(model, zb, exc, t)
        for i in range(model.n_bodies):
            o = model.q_index(i)
            R = rotation_matrix(np.ascontiguousarray(zb[o + 3 : o + 7]))
            thrust += float((R @ f[i])[2])
            dthrust += float((R @ (D[i] @ (R.T @ du)))[2])
    return thrust, dthrust


def simulate_user_model(
    rotor: RotorSpec,
    user_model_spec: UserModelSpec,
    sim_spec: SimulationSpec,
    load_case: Literal["gravity", "aero"],
    aero_spec: AeroSpec | None = None,
    progress: Callable[[int], None] | None = None,
    aero_centre_offset: float = 0.0,
    corotating: bool = False,
) -> UserModelResult:
    """Integrate the finite-segment rotor from the undeformed rigidly turning state.

    Parameters
    ----------
    rotor : RotorSpec
    user_model_spec : UserModelSpec
    sim_spec : SimulationSpec
        Time step, duration and the C1 ramps of gravity and aerodynamics.
    load_case : {"gravity", "aero"}
        Gravity only, or gravity plus embedded aerodynamics with uniform inflow.
    aero_spec : AeroSpec, optional
        Required for ``"aero"``.
    progress : callable, optional
        Called with the step index after every step.
    aero_centre_offset : float, m
        Chordwise offset of the aerodynamic centre from the blade axis.
    corotating : bool
        Co-rotating BDF, or the seed's plain fixed-frame BDF (default; see
        :mod:`rotorid.multibody.integrator`; plain BDF1 at dt = 1 ms adds a spurious
        numerical drag that lags the paper blades by 6 degrees).

    Returns
    -------
    UserModelResult
    """
    if load_case not in ("gravity", "aero"):
        raise ValueError(f"unknown load case {load_case!r}")
    if load_case == "aero" and aero_spec is None:
        raise ValueError("the aero load case needs an AeroSpec")
    model = build_user_model(rotor, user_model_spec, aero_centre_offset=aero_centre_offset,
                             corotating=corotating)
    exc = Excitation(
        gravity_ramp=sim_spec.gravity_ramp,
        gravity=True,
        aero=aero_spec if load_case == "aero" else None,
        aero_ramp=sim_spec.aero_ramp,
    )
    return simulate_model(model, sim_spec.time, exc, progress=progress)


def simulate_model(
    model: UserModel,
    time: np.ndarray,
    exc: Excitation,
    z0: np.ndarray | None = None,
    progress: Callable[[int], None] | None = None,
    order: int | None = None,
    P: np.ndarray | None = None,
    compiled: bool = True,
) -> UserModelResult:
    """Integrate an assembled model on the time grid ``time`` (shape (n+1,), s).

    ``z0`` defaults to :func:`initial_state`; with ``exc.aero`` the uniform inflow is
    re-solved before every step from the thrust of the current state (seed eq. 18, held
    during the step, with the optional first-order lag of ``AeroSpec``). ``P`` (shape
    (n_inputs,), N) are constant input forces. The compiled steppers run the loop
    (:mod:`rotorid.multibody.stepper` without aerodynamics,
    :mod:`rotorid.multibody.aero_stepper` with them); ``compiled=False`` runs the
    aerodynamic case in the Python loop (the reference the compiled one is tested
    against, and its fallback for a step it cannot finish).
    """
    from rotorid.aero.inflow import lag_inflow, solve_uniform_inflow

    rot = model.rotor
    nt = time.shape[0]
    nb, N = model.n_blades, model.n_bodies
    z = initial_state(model, time[0]) if z0 is None else z0.copy()
    Z = np.empty((nt, model.n_state))
    Z[0] = z
    hub = np.zeros(nt)
    elastic = np.zeros(nt)
    diss = np.zeros(nt)
    thrust = np.zeros(nt)
    lam_hist = np.zeros(nt)
    iters = np.zeros(nt, dtype=np.int64)
    forces = np.zeros((nt, nb, N, 3))
    state = StepState(t=float(time[0]), z=z)
    cache: dict = {}
    lam = 0.0
    slices = blade_state_slices(model)

    def record(k: int, zk: np.ndarray, hist: tuple, h: float) -> None:
        tk = float(time[k])
        g = rot.gravity * c1_ramp(tk, exc.gravity_ramp) if exc.gravity else 0.0
        # BDF1 rate from the previous sample: only the damping diagnostics use it
        hub[k] = 0.0
        for b, sl in enumerate(slices):
            zb = zk[sl]
            zdot = (zb - hist[0][sl]) / h
            _, (q_psi, en, dis), f = residual_only(model, zb, zdot, b, tk, P, exc, g)
            hub[k] -= q_psi
            elastic[k] += en
            diss[k] += dis
            forces[k, b, :, 2] = -model.bodies.mass * g
            if exc.aero is not None:
                for i in range(N):
                    o = model.q_index(i)
                    R = rotation_matrix(np.ascontiguousarray(zb[o + 3 : o + 7]))
                    forces[k, b, i] += R @ f[i]

    h0 = float(time[1] - time[0]) if nt > 1 else 1.0
    if exc.aero is None:
        _integrate_no_aero(model, time, exc, Z, iters, progress, order, P)
        for k in range(nt):
            hist: tuple[np.ndarray, ...] = (Z[k - 1],) if k > 0 else (Z[0],)
            hk = float(time[k] - time[k - 1]) if k > 0 else h0
            record(k, Z[k], hist, hk)
        return _package(model, time, Z, hub, elastic, diss, thrust, lam_hist, iters, forces, exc)
    record(0, z, (z,), h0)
    k = 0
    while k < nt - 1:
        if compiled:
            k = _integrate_aero(model, time, exc, Z, hub, elastic, diss, thrust, lam_hist,
                                iters, forces, progress, order, P, k, lam)
            if k == nt - 1:
                break
            # the compiled loop could not finish step k: the Python loop redoes it (and
            # raises the canonical error if the step really fails), then the compiled
            # loop takes over again from a fresh Newton matrix
            lam = float(lam_hist[k])
            state = StepState(t=float(time[k]), z=Z[k].copy(),
                              z_prev=Z[k - 1].copy() if k > 0 else None,
                              t_prev=float(time[k - 1]) if k > 0 else None)
            exc = Excitation(exc.gravity_ramp, exc.gravity, exc.aero, exc.aero_ramp, lam)
            cache.clear()
        t_new = float(time[k + 1])
        ex_t = exc

        def thrust_fn(lmb: float, zk=state.z, tt=t_new, ex_t=ex_t) -> tuple[float, float]:
            e = Excitation(ex_t.gravity_ramp, ex_t.gravity, ex_t.aero, ex_t.aero_ramp, lmb)
            return rotor_thrust(model, zk, e, tt)

        a = exc.aero
        assert a is not None
        sol = solve_uniform_inflow(
            thrust_fn, rot.air_density, rot.disk_area, rot.omega, rot.radius,
            rot.advance_ratio, a.inflow_tolerance, a.inflow_max_iterations,
            lambda_guess=lam if k > 0 else None,
        )
        lam = lag_inflow(lam, sol.lambda_i, t_new - state.t, a.inflow_time_constant)
        exc = Excitation(exc.gravity_ramp, exc.gravity, exc.aero, exc.aero_ramp, lam)
        hist_prev = state
        state, used, it = solve_step(model, state, P, t_new, exc, order, cache)
        Z[k + 1] = state.z
        iters[k + 1] = it
        hist = history(hist_prev, used)
        record(k + 1, state.z, hist, t_new - hist_prev.t)
        lam_hist[k + 1] = lam
        g_now = rot.gravity * c1_ramp(t_new, exc.gravity_ramp) if exc.gravity else 0.0
        thrust[k + 1] = float(np.sum(forces[k + 1, :, :, 2])) + float(
            np.sum(model.bodies.mass) * nb * g_now
        )
        if progress is not None:
            progress(k)
        k += 1
    return _package(model, time, Z, hub, elastic, diss, thrust, lam_hist, iters, forces, exc)


def _package(model, time, Z, hub, elastic, diss, thrust, lam_hist, iters, forces, exc):
    rot = model.rotor
    nt = time.shape[0]
    nb, N, nh = model.n_blades, model.n_bodies, model.n_hinges
    nq, nv = model.n_q, model.n_v
    Zb = Z.reshape(nt, nb, model.n_blade_state)
    # body-centre kinematics and mechanical energy, vectorised over time and blades
    # (kinematics.body_kinematics / mechanical_energy per sample)
    oq = nh + 7 * np.arange(N)
    ov = nq + nh + 6 * np.arange(N)
    pf = Zb[:, :, oq[:, None] + np.arange(3)]
    vf = Zb[:, :, ov[:, None] + np.arange(3)]
    w = Zb[:, :, ov[:, None] + 3 + np.arange(3)]
    psi = rot.omega * time[:, None] + 2.0 * np.pi * np.arange(nb)[None, :] / nb
    c, s_ = np.cos(psi)[:, :, None], np.sin(psi)[:, :, None]
    pr = np.stack([c * pf[..., 0] + s_ * pf[..., 1], -s_ * pf[..., 0] + c * pf[..., 1],
                   pf[..., 2]], axis=-1)
    vr = np.stack([c * vf[..., 0] + s_ * vf[..., 1], -s_ * vf[..., 0] + c * vf[..., 1],
                   vf[..., 2]], axis=-1)
    m = model.bodies.mass
    g = rot.gravity * c1_ramp(time, exc.gravity_ramp) if exc.gravity else np.zeros(nt)
    kin = 0.5 * np.einsum("i,kbi->k", m, np.sum(vf * vf, axis=-1))
    kin += 0.5 * np.einsum("ia,kbia->k", model.bodies.inertia, w * w)
    pot = g * np.einsum("i,kbi->k", m, pf[..., 2])
    return UserModelResult(
        time=time.copy(),
        q=Zb[:, :, :nq].copy(),
        v=Zb[:, :, nq : nq + nv].copy(),
        lam=np.zeros((nt, nb, 0)),
        mu=Zb[:, :, nq + nv :].copy(),
        position_fixed=pf,
        velocity_fixed=vf,
        position_rotating=pr,
        velocity_rotating=vr,
        hinge_kinds=model.chain.kinds,
        hinge_angles=Zb[:, :, :nh].copy(),
        hinge_rates=Zb[:, :, nq : nq + nh].copy(),
        hub_torque=hub,
        applied_force=forces,
        body_radius=rot.root_radius + model.bodies.s_cm,
        steady_vertical_displacement=last_revolution_mean(time, pf[..., 2], rot.omega),
        thrust=thrust,
        lambda_i=lam_hist,
        kinetic_energy=kin,
        potential_energy=pot,
        elastic_energy=elastic,
        dissipation=diss,
        newton_iterations=iters,
    )


_CHUNK = 250


def _integrate_aero(model, time, exc, Z, hub, elastic, diss, thrust, lam_hist, iters, forces,
                    progress, order, P, k_begin=0, lam0=0.0) -> int:
    """The aerodynamic case by :func:`rotorid.multibody.aero_stepper.integrate_aero`.

    Fills the records from step ``k_begin + 1`` on (the lagged inflow after step
    ``k_begin`` is ``lam0``); returns the last step done (``nt - 1`` unless a step
    failed in the compiled loop).
    """
    from rotorid.aero.airfoil import airfoil_tables
    from rotorid.multibody.aero_stepper import integrate_aero
    from rotorid.multibody.integrator import _inputs_per_body
    from rotorid.multibody.system import mass_diagonal

    rot = model.rotor
    a = exc.aero
    nb, n = model.n_blades, model.n_blade_state
    nt = time.shape[0]
    order = model.spec.bdf_order if order is None else order
    af = airfoil_tables(a)
    Pb = np.stack([_inputs_per_body(model, P, b) for b in range(nb)])
    E = mass_diagonal(model)
    jinv = np.zeros((nb, n, n))
    psi_ref = np.zeros(nb)
    h_ref = np.zeros(nb)
    have = np.zeros(nb, dtype=np.bool_)
    lam_state = np.array([lam0])  # the lagged inflow (0 at the start, as the Python loop)
    for k0 in range(k_begin, nt - 1, _CHUNK):
        k1 = min(k0 + _CHUNK, nt - 1)
        done = integrate_aero(
            Z, k0, k1, time, order, nb, model.n_hinges, model.bodies.mass,
            model.bodies.inertia, model.c_inner, model.c_outer, model.stiffness,
            model.spec.structural_damping, model.chain.params, model.chain.damping, rot.omega,
            rot.gravity if exc.gravity else 0.0, exc.gravity_ramp, exc.aero_ramp, Pb,
            model.c_ac, E, model.spec.newton_tolerance, model.spec.newton_max_iterations,
            np.ascontiguousarray(model.bodies.chord, dtype=float),
            np.ascontiguousarray(model.bodies.length, dtype=float), rot.air_density,
            rot.radius, rot.disk_area, rot.advance_ratio, af.lift_kind, af.slope,
            af.drag_kind, af.cd0, af.x, af.cl, af.cd, a.inflow_tolerance,
            a.inflow_max_iterations,
            a.inflow_time_constant, lam_state, jinv, psi_ref, h_ref, have, model.frame_rate,
            hub, elastic, diss, forces, thrust, lam_hist, iters,
        )
        if progress is not None:
            for k in range(k0, done):
                progress(k)
        if done < k1:
            return int(done)
    return nt - 1


def _integrate_no_aero(model, time, exc, Z, iters, progress, order, P):
    from rotorid.multibody.integrator import ConvergenceError, _inputs_per_body
    from rotorid.multibody.stepper import integrate_compiled
    from rotorid.multibody.system import mass_diagonal

    rot = model.rotor
    nb, n = model.n_blades, model.n_blade_state
    nt = time.shape[0]
    order = model.spec.bdf_order if order is None else order
    q_psi = np.zeros((nt, nb))
    jinv = np.zeros((nb, n, n))
    psi_ref = np.zeros(nb)
    h_ref = np.zeros(nb)
    have = np.zeros(nb, dtype=np.bool_)
    Pb = np.stack([_inputs_per_body(model, P, b) for b in range(nb)])
    E = mass_diagonal(model)
    for k0 in range(0, nt - 1, _CHUNK):
        k1 = min(k0 + _CHUNK, nt - 1)
        ok = integrate_compiled(
            Z, k0, k1, time, order, nb, model.n_hinges, model.bodies.mass,
            model.bodies.inertia, model.c_inner, model.c_outer, model.stiffness,
            model.spec.structural_damping, model.chain.params, model.chain.damping, rot.omega,
            rot.gravity if exc.gravity else 0.0, exc.gravity_ramp, Pb, model.c_ac, E,
            model.spec.newton_tolerance, model.spec.newton_max_iterations, q_psi, iters, jinv,
            psi_ref, h_ref, have, model.frame_rate,
        )
        if not ok:
            raise ConvergenceError(f"Newton did not converge between t = {time[k0]} and {time[k1]}")
        if progress is not None:
            for k in range(k0, k1):
                progress(k)
