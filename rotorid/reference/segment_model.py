"""Cross-engine check: the user model's finite-segment topology rebuilt in Exudyn.

Per blade, ``N_b`` rigid bodies (``ObjectRigidBody`` on ``NodeRigidBodyEP`` nodes, the
segment's mass and inertia about its centre) are joined by ``RigidBodySpringDamper`` s
at the interfaces ``s = i l`` (``l = L / N_b``) with the 6x6 stiffness
``diag(EA, GAy, GAz, GJ, EIyy, EIzz) / l``; a root spring of stiffness
``diag(...) / (l / 2)`` (elem1's root half-segment) joins the pitch-bearing frame to
elem1's root end; the hub and hinges are those of :mod:`rotorid.reference.chain`. The
aerodynamics has one station per body at its centre (``dr = l``), as the user model.

This is the same model as the user model (:mod:`rotorid.multibody`) on an independent
engine and integrator: the comparison isolates implementation errors from the model
error that the beam reference (:mod:`rotorid.reference.exudyn_model`) carries. Nothing
is imported from :mod:`rotorid.multibody`.

Rotation measure
----------------
Exudyn's (non-intrinsic) ``RigidBodySpringDamper`` measures the relative displacement of
the two interface markers in marker 0's frame (the inner body) and the relative rotation
``R0^T R1`` as Tait-Bryan ``xyz`` angles in that frame; the torque is ``K_rot`` times
those angles, the damping acts on the relative angular velocity in the same frame. A
quaternion measure ``2 vec(conj(p0) p1)`` agrees with it to first order; the two differ at
second order (products of the bending and torsion angles) and third order (``theta^3/24``).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from rotorid.reference import chain
from rotorid.reference.aero_loads import (
    InflowField,
    Stations,
    evaluate_aero,
    evaluate_aero_forward,
    hub_coefficients,
    is_forward_flight,
)
from rotorid.reference.controls import applied_controls, pitch_control
from rotorid.reference.exudyn_model import (
    LoadCase,
    NodeStates,
    Progress,
    _hinge_angles,
    _settings,
)
from rotorid.reference.frames import to_rotating
from rotorid.reference.solve import solve_with_step_loads
from rotorid.spec import AeroSpec, ReferenceSpec, RotorSpec, SimulationSpec, c1_ramp

__all__ = ["SegmentResult", "simulate_segment_reference", "segment_properties"]

_STIFFNESS = ("EA", "GAy", "GAz", "GJ", "EIyy", "EIzz")


@dataclass(frozen=True)
class SegmentResult:
    """Time histories of the Exudyn finite-segment model.

    Attributes
    ----------
    time : ndarray, shape (n + 1,), s
    load_case : str
    body_s, body_radius : ndarray, shape (N_b,), m
        Body centres: span ``(i - 1/2) l`` from the root and radius.
    azimuth : ndarray, shape (n + 1, n_b), rad
    position, velocity : ndarray, shape (n + 1, n_b, N_b, 3)
        Body-centre positions (m) and absolute velocities (m/s), fixed frame.
    position_rotating, velocity_rotating : ndarray, shape (n + 1, n_b, N_b, 3)
        The same in the blade's hub-rotating axes (i1, i2, i3).
    rotation : ndarray, shape (n + 1, n_b, N_b, 3, 3)
        Body (section) frames.
    tip_position, tip_position_rotating : ndarray, shape (n + 1, n_b, 3), m
        Outer end ``x = l/2`` of the last body.
    hinge_kinds : tuple of str
    hinge_angles : ndarray, shape (n + 1, n_b, n_hinges), rad
    body_lift, body_drag : ndarray, shape (n + 1, n_b, N_b), N
    thrust : ndarray, shape (n + 1,), N
    lambda_i : ndarray, shape (n + 1,)
    wall_time : float, s
    controls, pitch, inflow_states, hub_coefficients, trim
        As :class:`rotorid.reference.exudyn_model.ReferenceResult`.
    """

    time: np.ndarray
    load_case: str
    body_s: np.ndarray
    body_radius: np.ndarray
    azimuth: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    position_rotating: np.ndarray
    velocity_rotating: np.ndarray
    rotation: np.ndarray
    tip_position: np.ndarray
    tip_position_rotating: np.ndarray
    hinge_kinds: tuple[str, ...]
    hinge_angles: np.ndarray
    body_lift: np.ndarray
    body_drag: np.ndarray
    thrust: np.ndarray
    lambda_i: np.ndarray
    wall_time: float
    controls: np.ndarray | None = None
    pitch: np.ndarray | None = None
    inflow_states: np.ndarray | None = None
    hub_coefficients: np.ndarray | None = None
    trim: object | None = None


def _mean(blade, name: str, s0: float, s1: float) -> float:
    x, w = np.polynomial.legendre.leggauss(6)
    return float(np.dot(0.5 * w, blade.at(name, 0.5 * (s0 + s1) + 0.5 * (s1 - s0) * x)))


def segment_properties(rotor: RotorSpec, bodies_per_blade: int):
    """Mass, centre of mass, inertia and spring stiffness of the segments.

    Returns
    -------
    dict with
        ``centre`` (N_b,) m: segment centres ``(i - 1/2) l``;
        ``mass`` (N_b,) kg; ``com`` (N_b,) m: centre of mass along x from the centre;
        ``inertia`` (N_b, 3) kg m^2: about the centre, section axes
        (``I_x = int i_x``, ``I_y = int i_y + m (s - s_c)^2``, same for ``z``);
        ``stiffness`` (N_b, 6): diagonal of the spring inboard of each body, the root
        spring first: ``k = 1 / sum (l_half / K_half)`` over the half-segments it spans
        (``diag(...) / (l/2)`` at the root, ``diag(...) / l`` inside a uniform blade,
        the series rule of seed eq. 6 otherwise).
    """
    blade = rotor.blade
    n = bodies_per_blade
    seg = blade.length / n
    centre = (np.arange(n) + 0.5) * seg
    x, w = np.polynomial.legendre.leggauss(8)
    mass, com, inertia = np.zeros(n), np.zeros(n), np.zeros((n, 3))
    for i in range(n):
        s = centre[i] + 0.5 * seg * x
        ww = 0.5 * seg * w
        m = blade.at("mass_per_length", s)
        d = s - centre[i]
        mass[i] = ww @ m
        com[i] = (ww @ (m * d)) / mass[i]
        inertia[i] = [ww @ blade.at("inertia_x", s),
                      ww @ (blade.at("inertia_y", s) + m * d * d),
                      ww @ (blade.at("inertia_z", s) + m * d * d)]
    half = 0.5 * seg
    stiffness = np.zeros((n, 6))
    for i in range(n):
        s0 = i * seg  # interface inboard of body i
        outer = [_mean(blade, k, s0, s0 + half) for k in _STIFFNESS]
        if i == 0:
            stiffness[i] = np.array(outer) / half
        else:
            inner = [_mean(blade, k, s0 - half, s0) for k in _STIFFNESS]
            stiffness[i] = 1.0 / (half / np.array(inner) + half / np.array(outer))
    return {"centre": centre, "mass": mass, "com": com, "inertia": inertia,
            "stiffness": stiffness, "length": seg}


def simulate_segment_reference(
    rotor: RotorSpec,
    aero: AeroSpec,
    sim: SimulationSpec,
    bodies_per_blade: int,
    load_case: LoadCase,
    progress: Progress = None,
    structural_damping: float = 0.0,
    spectral_radius: float = 0.8,
    hinge_rates: dict[str, float] | None = None,
) -> SegmentResult:
    """Run the finite-segment model in Exudyn.

    Parameters
    ----------
    rotor, aero, sim : RotorSpec, AeroSpec, SimulationSpec
    bodies_per_blade : int
        ``N_b`` rigid bodies per blade.
    load_case : {"gravity", "aero"}
    progress : callable, optional
        ``progress(k)`` after step ``k``.
    structural_damping : float, s
        Stiffness-proportional damping ``D = beta K`` on every spring (the user model's
        ``UserModelSpec.structural_damping``).
    spectral_radius : float
        Generalized-alpha spectral radius at infinity.
    hinge_rates : dict, optional
        Initial hinge rates (rad/s) by kind (verification runs).

    Returns
    -------
    SegmentResult

    Notes
    -----
    Same loading and time discretisation of the loads as
    :func:`rotorid.reference.exudyn_model.simulate_reference`: rotation at ``omega``
    from ``t = 0``, gravity and aerodynamics ramped by :func:`rotorid.spec.c1_ramp`, the
    strip loads evaluated once per step on the state extrapolated to ``t_{k+1}``.
    """
    if load_case not in ("gravity", "aero"):
        raise ValueError(f"load_case must be 'gravity' or 'aero', not {load_case!r}")
    exudyn = chain.import_exudyn()
    ii = exudyn.itemInterface
    mbs = exudyn.SystemContainer().AddSystem()
    props = segment_properties(rotor, bodies_per_blade)
    seg = props["length"]
    n_bodies = bodies_per_blade
    hub, hub_body = chain.add_hub(mbs, rotor.omega)

    blades, body_frames, gravity_loads, aero_loads = [], [], [], []
    pitch_markers: list = []
    tiny = chain.LINK_MASS_FRACTION * rotor.blade.mass
    tiny_inertia = tiny * rotor.blade.length**2 / 12.0
    for b in range(rotor.n_blades):
        psi0 = 2.0 * np.pi * b / rotor.n_blades
        rot = chain.blade_section_rotation(rotor, psi0)
        i1 = np.array([np.cos(psi0), np.sin(psi0), 0.0])
        frames = chain.free_hinge_frames(rotor, psi0)

        def frame_at(s: float, nominal_mass: float, inertia, com: float):
            p = (rotor.root_radius + s) * i1
            v, w = chain.rigid_initial_velocity(p, rotor.omega, frames, hinge_rates)
            node = chain.add_ep_node(mbs, p, rot, v, w)
            body = mbs.AddObject(ii.ObjectRigidBody(
                nodeNumber=node, mass=nominal_mass, centerOfMass=[com, 0.0, 0.0],
                inertia=[*map(float, inertia), 0.0, 0.0, 0.0]))
            return chain.RigidFrame(node, p, rot), body

        # Pitch-bearing frame: a negligible-mass body at the root radius.
        pitch_frame, pitch_body = frame_at(0.0, tiny, [tiny_inertia] * 3, 0.0)
        hinges = chain.add_hinge_chain(mbs, rotor, b, hub, hub_body, pitch_frame, pitch_body,
                                        hinge_rates, pitch_markers)
        bodies = []
        for i in range(n_bodies):
            bodies.append(frame_at(props["centre"][i], props["mass"][i], props["inertia"][i],
                                   props["com"][i]))
        for i in range(n_bodies):
            k = props["stiffness"][i]
            if i == 0:
                prev_body, prev_local = pitch_body, [0.0, 0.0, 0.0]
            else:
                prev_body, prev_local = bodies[i - 1][1], [0.5 * seg, 0.0, 0.0]
            m0 = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=prev_body, localPosition=prev_local))
            m1 = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=bodies[i][1],
                                                  localPosition=[-0.5 * seg, 0.0, 0.0]))
            mbs.AddObject(ii.RigidBodySpringDamper(
                markerNumbers=[m0, m1], stiffness=np.diag(k),
                damping=structural_damping * np.diag(k)))
        for _, body in bodies:
            m = mbs.AddMarker(ii.MarkerBodyMass(bodyNumber=body))
            gravity_loads.append(mbs.AddLoad(ii.LoadMassProportional(
                markerNumber=m, loadVector=[0.0, 0.0, 0.0])))
        if load_case == "aero":
            row = []
            for f, _ in bodies:
                m = mbs.AddMarker(ii.MarkerNodePosition(nodeNumber=f.node))
                row.append(mbs.AddLoad(ii.LoadForceVector(markerNumber=m,
                                                          loadVector=[0.0, 0.0, 0.0])))
            aero_loads.append(row)
        blades.append(SimpleNamespace(hinges=hinges))
        body_frames.append([f for f, _ in bodies])

    centre = props["centre"]
    stations = Stations(s=centre, dr=np.full(n_bodies, seg),
                        chord=np.asarray(rotor.blade.at("chord", centre), dtype=float),
                        element=np.arange(n_bodies), xi=np.zeros(n_bodies))
    mbs.Assemble()
    hub_states = NodeStates.build(mbs, [hub], "Rxyz")
    blade_states = []
    for b, bl in enumerate(blades):
        extra = [h.next for h in bl.hinges]
        blade_states.append(NodeStates.build(mbs, body_frames[b] + extra))
    body_states = NodeStates.build(mbs, [f for fr in body_frames for f in fr])

    n = sim.n_steps
    lift = np.zeros((n + 1, rotor.n_blades, n_bodies))
    drag = np.zeros_like(lift)
    thrust, lam_hist = np.zeros(n + 1), np.zeros(n + 1)
    inflow_hist, coef_hist = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    state: dict[str, Any] = {"lambda": 0.0, "field": InflowField()}
    forward_flight = is_forward_flight(rotor, aero)

    def aero_step(k: int, q: np.ndarray, v: np.ndarray):
        pos, rot, vel = body_states.evaluate(q, v)
        pos = pos.reshape(rotor.n_blades, n_bodies, 3)
        rot = rot.reshape(rotor.n_blades, n_bodies, 3, 3)
        vel = vel.reshape(rotor.n_blades, n_bodies, 3)
        scale = float(c1_ramp(k * sim.dt, sim.aero_ramp))
        if forward_flight:
            st = evaluate_aero_forward(rotor, aero, stations, pos, vel, rot, scale,
                                       state["field"], sim.dt)
            fld = st.field
            assert fld is not None and st.next_field is not None
            state["field"] = st.next_field
            inflow_hist[k] = (fld.lam0, fld.lam_c, fld.lam_s)
            coef_hist[k] = st.coefficients
        else:
            st = evaluate_aero(rotor, aero, stations, vel, rot, scale, state["lambda"], sim.dt)
            inflow_hist[k, 0] = st.lambda_i
            coef_hist[k] = hub_coefficients(rotor, pos, st.force)
        state["lambda"] = st.lambda_i
        lift[k], drag[k], thrust[k], lam_hist[k] = st.lift, st.drag, st.thrust, st.lambda_i
        return st

    control = pitch_control(
        rotor, aero, sim, pitch_markers,
        lambda q, v: _hinge_angles(rotor, blades, hub_states, blade_states, q[None], v[None])[0],
        thrust, lambda: float(state["lambda"]))

    q_hist, v_hist, _, wall = solve_with_step_loads(
        mbs, _settings(exudyn, ReferenceSpec(spectral_radius=spectral_radius), sim), rotor,
        sim, gravity_loads, aero_loads, lambda k, q, v: aero_step(k, q, v).force, progress,
        "segment model", control,
    )

    time = np.arange(n + 1) * sim.dt
    pos, rot, vel = body_states.evaluate(q_hist, v_hist)
    shape = (n + 1, rotor.n_blades, n_bodies)
    pos, vel, rot = pos.reshape(shape + (3,)), vel.reshape(shape + (3,)), rot.reshape(shape + (3, 3))
    tip = pos[:, :, -1] + 0.5 * seg * rot[:, :, -1, :, 0]
    psi = rotor.omega * time[:, None] + 2.0 * np.pi * np.arange(rotor.n_blades) / rotor.n_blades
    controls, pitch = applied_controls(rotor, control, n)
    return SegmentResult(
        time=time,
        load_case=load_case,
        body_s=centre,
        body_radius=rotor.root_radius + centre,
        azimuth=psi,
        position=pos,
        velocity=vel,
        position_rotating=to_rotating(pos, psi),
        velocity_rotating=to_rotating(vel, psi),
        rotation=rot,
        tip_position=tip,
        tip_position_rotating=to_rotating(tip[:, :, None], psi)[:, :, 0],
        hinge_kinds=tuple(h.kind for h in rotor.hinges),
        hinge_angles=_hinge_angles(rotor, blades, hub_states, blade_states, q_hist, v_hist,
                                   pitch),
        body_lift=lift,
        body_drag=drag,
        thrust=thrust,
        lambda_i=lam_hist,
        wall_time=wall,
        controls=controls,
        pitch=pitch,
        inflow_states=inflow_hist,
        hub_coefficients=coef_hist,
        trim=control.trim if control is not None and rotor.trim is not None else None,
    )
