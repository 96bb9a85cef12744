"""Reference model: the rotor with geometrically exact beam blades in Exudyn.

The seed (Cumbo et al., Section 5.1) takes its reference data from an MBDyn model whose
blades are finite-volume beams on 5 nodes, so that the filter's finite-segment user model
carries genuine model error. Here Exudyn plays that part: each blade is a chain of
``ObjectBeamGeometricallyExact`` elements (shear-deformable, geometrically exact, on
``NodeRigidBodyEP`` nodes), on the hub and root hinges of :mod:`rotorid.reference.chain`,
integrated by Exudyn's own generalized-alpha solver. Nothing comes from
:mod:`rotorid.multibody`; only the shared pure aerodynamics of :mod:`rotorid.aero` is used.

See ``docs/reference_model.md``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from rotorid.reference import chain
from rotorid.reference.aero_loads import (
    AeroState,
    InflowField,
    consistent_nodal_forces,
    evaluate_aero,
    evaluate_aero_forward,
    gauss_stations,
    hub_coefficients,
    interpolate_positions,
    interpolate_stations,
    is_forward_flight,
    per_segment_sum,
    segment_stations,
)
from rotorid.reference.controls import applied_controls, pitch_control
from rotorid.reference.frames import (
    euler_parameters_to_matrix,
    tait_bryan_xyz_to_matrix,
    to_rotating,
)
from rotorid.reference.mesh import BladeMesh, blade_mesh, sensor_stations
from rotorid.reference.solve import gravity_vector, solve_with_step_loads
from rotorid.signals import last_revolution_mean
from rotorid.spec import (
    AeroSpec,
    LayoutSpec,
    ReferenceSpec,
    RotorSpec,
    SimulationSpec,
    c1_ramp,
)

__all__ = ["ReferenceResult", "simulate_reference", "LoadCase", "NodeStates",
           "StaticSections", "solve_static_sections", "reference_mesh", "centrifugal_stretch"]

LoadCase = Literal["gravity", "aero"]
Progress = Callable[[int], None] | None


@dataclass(frozen=True)
class ReferenceResult:
    """Time histories of the beam reference model.

    ``n`` time steps (``n + 1`` grid points), ``n_b`` blades, ``n_nodes`` beam nodes per
    blade, ``n_st`` aerodynamic stations per blade, ``N_b`` user-model bodies per blade.

    Attributes
    ----------
    time : ndarray, shape (n + 1,), s
        The ``SimulationSpec`` grid.
    load_case : {"gravity", "aero"}
        ``gravity``: rotation and gravity; ``aero``: rotation, gravity and aerodynamics.
    node_s : ndarray, shape (n_nodes,), m
        Spanwise positions of the nodes from the blade root (pitch bearing).
    node_radius : ndarray, shape (n_nodes,), m
        Undeformed radii ``root_radius + node_s``.
    azimuth : ndarray, shape (n + 1, n_b), rad
        ``psi_b(t) = omega t + 2 pi b / n_b``.
    position, velocity : ndarray, shape (n + 1, n_b, n_nodes, 3), m and m/s
        Node (beam axis) positions and absolute velocities, fixed frame.
    acceleration : ndarray, shape (n + 1, n_b, n_nodes, 3), m/s^2
        Node accelerations, fixed frame: the generalized-alpha integrator's, which satisfy
        the equations of motion at each grid time (never differences of positions); at
        ``t = 0`` Exudyn's consistent initial accelerations.
    gravity : ndarray, shape (n + 1, 3), m/s^2
        The gravitational acceleration applied at each grid time, ``-g c1(t) e_z`` (the
        ramped gravity the accelerometers' specific force is relative to).
    position_rotating, velocity_rotating : ndarray, shape (n + 1, n_b, n_nodes, 3)
        The same vectors in components along the blade's hub-rotating axes (i1, i2, i3).
        The velocity is the absolute (inertial) velocity, not the rate of the rotating
        components: its i2 component is about ``omega r``.
    rotation : ndarray, shape (n + 1, n_b, n_nodes, 3, 3)
        Section frames (columns x span, y chord to the leading edge, z normal; fixed
        components).
    gauge_s : ndarray, shape (n_g,), m
        Gauge stations of the layouts the mesh was built for (element midpoints).
    element_s : ndarray, shape (n_nodes - 1,), m
        Beam element midpoints, where Exudyn's section resultants below are evaluated.
    axial_strain : ndarray, shape (n + 1, n_b, n_nodes - 1)
        Axial strain ``eps_xx`` of each element (Exudyn ``StrainLocal[0]``).
    curvature : ndarray, shape (n + 1, n_b, n_nodes - 1, 3), 1/m
        ``[kappa_x (twist), kappa_y, kappa_z]`` of each element (``CurvatureLocal``).
    section_moment : ndarray, shape (n + 1, n_b, n_nodes - 1, 3), N m
        ``[GJ kappa_x, EI_y kappa_y, EI_z kappa_z]`` (``TorqueLocal``): the moment the
        outboard part of the blade exerts on the inboard part, section axes.
    hinge_kinds : tuple of str
        ``RotorSpec.hinges`` kinds, in that order.
    hinge_angles : ndarray, shape (n + 1, n_b, n_hinges), rad
        Lag (positive lead), flap (positive up) and pitch (held at the collective).
    station_s, station_radius, station_dr : ndarray, shape (n_st,), m
        Aerodynamic Gauss stations (``aero_gauss_points`` per beam element).
    lift_per_length, drag_per_length : ndarray, shape (n + 1, n_b, n_st), N/m
        Lift and drag per unit span at the stations (zero for ``gravity``).
    lift_per_length_mean, drag_per_length_mean : ndarray, shape (n_b, n_st), N/m
        Their mean over the last full revolution.
    bodies_per_blade : int
    body_lift : ndarray, shape (n + 1, n_b, N_b), N
        Lift integrated over each user-model body's span ``[(i-1) L/N_b, i L/N_b]``
        (``aero_gauss_points`` Gauss points per body span).
    thrust : ndarray, shape (n + 1,), N
        Rotor thrust (vertical aerodynamic force).
    lambda_i : ndarray, shape (n + 1,)
        Induced inflow ratio (the mean ``lambda_0`` in forward flight).
    wall_time : float, s
        Wall-clock time of the Exudyn run.
    controls : ndarray, shape (n + 1, 3), rad
        Applied ``(theta0, theta1c, theta1s)`` (the cyclic ramped in with the loads,
        :mod:`rotorid.reference.controls`); ``(collective, 0, 0)`` in hover.
    pitch : ndarray, shape (n + 1, n_b), rad
        Applied pitch of each blade.
    inflow_states : ndarray, shape (n + 1, 3)
        Induced inflow field ``(lambda_0, lambda_c, lambda_s)`` the loads used (Pitt-Peters:
        ``nu0, nu_c, nu_s``); ``(lambda_i, 0, 0)`` in hover.
    hub_coefficients : ndarray, shape (n + 1, 3)
        ``(C_T, C_L, C_M)`` of the station loads (:func:`rotorid.aero.forward.hub_load_coefficients`).
    trim : TrimState or None
        The trim controller's last state (``flight.trim``), else None.
    """

    time: np.ndarray
    load_case: str
    node_s: np.ndarray
    node_radius: np.ndarray
    azimuth: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    gravity: np.ndarray
    position_rotating: np.ndarray
    velocity_rotating: np.ndarray
    rotation: np.ndarray
    gauge_s: np.ndarray
    element_s: np.ndarray
    axial_strain: np.ndarray
    curvature: np.ndarray
    section_moment: np.ndarray
    hinge_kinds: tuple[str, ...]
    hinge_angles: np.ndarray
    station_s: np.ndarray
    station_radius: np.ndarray
    station_dr: np.ndarray
    lift_per_length: np.ndarray
    drag_per_length: np.ndarray
    lift_per_length_mean: np.ndarray
    drag_per_length_mean: np.ndarray
    bodies_per_blade: int
    body_lift: np.ndarray
    thrust: np.ndarray
    lambda_i: np.ndarray
    wall_time: float
    controls: np.ndarray | None = None
    pitch: np.ndarray | None = None
    inflow_states: np.ndarray | None = None
    hub_coefficients: np.ndarray | None = None
    trim: object | None = None


@dataclass
class NodeStates:
    """Reads rigid-body node states from Exudyn's ODE2 coordinate vectors (numpy only).

    Built after ``mbs.Assemble()``; :meth:`frames` turns coordinate vectors into positions,
    rotation matrices and velocities of the given nodes.
    """

    frames: list
    index: np.ndarray  # (n, 7) ODE2 indices (EP) or (n, 6) (Rxyz)
    ref_pos: np.ndarray
    ref_par: np.ndarray
    kind: str

    @classmethod
    def build(cls, mbs, frames: list, kind: str = "EP") -> NodeStates:
        ncoord = 7 if kind == "EP" else 6
        index = np.array([mbs.GetNodeODE2Index(f.node) + np.arange(ncoord) for f in frames])
        ref = np.array([mbs.GetNodeParameter(f.node, "referenceCoordinates") for f in frames],
                       dtype=float)
        return cls(frames, index, ref[:, :3], ref[:, 3:], kind)

    def evaluate(self, q: np.ndarray, v: np.ndarray):
        """Positions (..., n, 3), rotations (..., n, 3, 3), velocities (..., n, 3)."""
        qn = q[..., self.index]
        pos = self.ref_pos + qn[..., :3]
        par = self.ref_par + qn[..., 3:]
        if self.kind == "EP":
            # unit Euler parameters (a no-op on Exudyn's states, which keep the norm
            # constraint; needed on extrapolated states)
            par = par / np.linalg.norm(par, axis=-1, keepdims=True)
            rot = euler_parameters_to_matrix(par)
        else:
            rot = tait_bryan_xyz_to_matrix(par)
        return pos, rot, v[..., self.index[:, :3]]

    def acceleration(self, a: np.ndarray) -> np.ndarray:
        """Node accelerations (..., n, 3) from ODE2 accelerations (position coordinates)."""
        return a[..., self.index[:, :3]]


#: Exudyn outputs of every beam element, read at its midpoint (``localPosition`` 0).
_SECTION_OUTPUTS = ("StrainLocal", "CurvatureLocal", "TorqueLocal")


def reference_mesh(rotor: RotorSpec, reference: ReferenceSpec,
                   layouts: Sequence[LayoutSpec] = ()) -> BladeMesh:
    """The beam mesh of every blade, adapted to the station sensors of ``layouts``.

    See :mod:`rotorid.reference.mesh`: gauges at element midpoints, accelerometers at nodes;
    the uniform ``nodes_per_blade`` mesh when the layouts have only kinematic sensors.
    """
    gauges, accels = sensor_stations(layouts, rotor.root_radius)
    return blade_mesh(rotor.blade.length, reference.nodes_per_blade, gauges, accels,
                      rotor.root_radius)


def _add_section_sensors(mbs, blades) -> list[list[list[int]]]:
    """Exudyn sensors (stored internally) of every element's midpoint resultants.

    Returns ``[blade][output][element]`` sensor numbers, outputs as in ``_SECTION_OUTPUTS``.
    """
    exudyn = chain.import_exudyn()
    ii = exudyn.itemInterface
    return [[[mbs.AddSensor(ii.SensorBody(
        bodyNumber=beam, localPosition=[0.0, 0.0, 0.0], storeInternal=True, writeToFile=False,
        outputVariableType=getattr(exudyn.OutputVariableType, name)))
        for beam in bl.beams] for name in _SECTION_OUTPUTS] for bl in blades]


def _section_history(mbs, sensors, time: np.ndarray):
    """``(axial_strain, curvature, moment)`` histories from :func:`_add_section_sensors`.

    Shapes (n_t, n_b, n_el), (n_t, n_b, n_el, 3), (n_t, n_b, n_el, 3).
    """
    out = []
    for k in range(len(_SECTION_OUTPUTS)):
        per_blade = []
        for blade in sensors:
            rows = []
            for sensor in blade[k]:
                d = np.asarray(mbs.GetSensorStoredData(sensor))
                # one sample per grid time, t = 0 included (sensors.writePeriod = dt)
                if d.shape[0] != time.shape[0] or not np.allclose(d[:, 0], time, atol=1e-9):
                    raise RuntimeError("Exudyn's section sensors are not on the simulation "
                                       f"grid ({d.shape[0]} samples, {time.shape[0]} expected)")
                rows.append(d[:, 1:])
            per_blade.append(np.stack(rows, axis=1))
        out.append(np.stack(per_blade, axis=1))
    strain, curvature, moment = out
    return strain[..., 0], curvature, moment


def centrifugal_stretch(node_s: np.ndarray, mass_per_length: np.ndarray, ea: np.ndarray,
                        root_radius: float, omega: float) -> np.ndarray:
    """Axial node displacements of the beam in steady rotation (its own discrete statics).

    Parameters
    ----------
    node_s : ndarray, shape (n_nodes,), m
    mass_per_length, ea : ndarray, shape (n_nodes - 1,), kg/m and N
        Element values (as the ``BeamSection`` s).
    root_radius : float, m
        Radius of the root node, held radially by the hinges or the clamp.
    omega : float, rad/s

    Returns
    -------
    ndarray, shape (n_nodes,), m
        ``u_0 = 0``, ``u_{e+1} = u_e + N_e l_e / EA_e``.

    Notes
    -----
    With the axis interpolated linearly, the centrifugal load of element ``e`` on
    ``[r_a, r_b]`` is consistent: ``m Omega^2 l (r_a / 3 + r_b / 6)`` on its inner node and
    ``m Omega^2 l (r_a / 6 + r_b / 3)`` on its outer node (Exudyn's consistent mass times
    the centripetal acceleration). The element's axial force ``N_e`` is the sum of the
    loads on the nodes outboard of it. The stretch's own contribution to the load (1e-5
    relative) is left out.
    """
    r = root_radius + np.asarray(node_s, dtype=float)
    length = np.diff(r)
    w = np.asarray(mass_per_length) * omega**2 * length
    load = np.zeros(r.size)
    load[:-1] += w * (r[:-1] / 3.0 + r[1:] / 6.0)
    load[1:] += w * (r[:-1] / 6.0 + r[1:] / 3.0)
    tension = np.cumsum(load[::-1])[::-1][1:]  # N_e = sum of the loads on nodes e+1 ...
    return np.concatenate([[0.0], np.cumsum(tension * length / np.asarray(ea))])


def _section(blade, s0: float, s1: float):
    """Exudyn BeamSection with the element mean of the tabulated properties."""
    exudyn = chain.import_exudyn()
    x, w = np.polynomial.legendre.leggauss(4)
    s = 0.5 * (s0 + s1) + 0.5 * (s1 - s0) * x
    w = 0.5 * w

    def mean(name: str) -> float:
        return float(np.dot(w, blade.at(name, s)))

    sec = exudyn.BeamSection()
    # Exudyn's section stiffness order [EA, GAy, GAz, GJ, EIy, EIz] in the beam's local
    # (x span, y, z) frame, which the node orientations make the blade section frame.
    sec.stiffnessMatrix = np.diag([mean(n) for n in ("EA", "GAy", "GAz", "GJ", "EIyy", "EIzz")])
    sec.massPerLength = mean("mass_per_length")
    sec.inertia = np.diag([mean("inertia_x"), mean("inertia_y"), mean("inertia_z")])
    return sec


@dataclass
class _Blade:
    nodes: list  # RigidFrame per beam node
    beams: list
    hinges: list  # HingeRecord
    psi0: float


def _build(mbs, rotor: RotorSpec, reference: ReferenceSpec, hinge_rates,
           node_s: np.ndarray | None = None, pitch_markers: list | None = None):
    """Hub, hinges and beam blades; returns the hub frame, the blades and the node spans.

    ``node_s`` (m from the blade root) defaults to ``nodes_per_blade`` uniform nodes.
    """
    exudyn = chain.import_exudyn()
    ii = exudyn.itemInterface
    hub, hub_body = chain.add_hub(mbs, rotor.omega)
    if node_s is None:
        node_s = np.linspace(0.0, rotor.blade.length, reference.nodes_per_blade)
    n_nodes = len(node_s)
    blades = []
    for b in range(rotor.n_blades):
        psi0 = 2.0 * np.pi * b / rotor.n_blades
        frames = chain.free_hinge_frames(rotor, psi0)
        rot = chain.blade_section_rotation(rotor, psi0)
        i1 = np.array([np.cos(psi0), np.sin(psi0), 0.0])
        sections = [_section(rotor.blade, node_s[k], node_s[k + 1]) for k in range(n_nodes - 1)]
        stretch = np.zeros(n_nodes)
        if reference.prestressed_start:
            stretch = centrifugal_stretch(
                node_s, np.array([sec.massPerLength for sec in sections]),
                np.array([np.asarray(sec.stiffnessMatrix)[0, 0] for sec in sections]),
                rotor.root_radius, rotor.omega)
        nodes = []
        for s, u in zip(node_s, stretch, strict=True):
            p = (rotor.root_radius + s) * i1
            v, w = chain.rigid_initial_velocity(p + u * i1, rotor.omega, frames, hinge_rates)
            node = chain.add_ep_node(mbs, p, rot, v, w, u * i1 if u else None)
            nodes.append(chain.RigidFrame(node, p, rot))
        beams = []
        for k in range(n_nodes - 1):
            beams.append(mbs.AddObject(ii.ObjectBeamGeometricallyExact(
                nodeNumbers=[nodes[k].node, nodes[k + 1].node],
                length=float(node_s[k + 1] - node_s[k]),
                sectionData=sections[k])))
        # A massless rigid body on the root node carries the hinge marker at an offset
        # (MarkerNodeRigid allows no translation in its localHT).
        root_body = mbs.AddObject(ii.ObjectRigidBody(nodeNumber=nodes[0].node, mass=0.0,
                                                     inertia=[0.0] * 6))
        hinges = chain.add_hinge_chain(mbs, rotor, b, hub, hub_body, nodes[0], root_body,
                                       hinge_rates, pitch_markers)
        blades.append(_Blade(nodes, beams, hinges, psi0))
    return hub, blades, node_s


def _settings(exudyn, reference: ReferenceSpec, sim: SimulationSpec):
    s = exudyn.SimulationSettings()
    s.solution.file.write = False
    s.solution.sensors.writePeriod = sim.dt
    ti = s.timeIntegration
    ti.numberOfSteps = sim.n_steps
    ti.endTime = sim.n_steps * sim.dt
    ti.verboseMode = 0
    ti.adaptiveStep = False  # a fixed grid: one pre-step call per SimulationSpec step
    ti.generalizedAlpha.spectralRadius = reference.spectral_radius
    ti.newton.useModifiedNewton = True
    ti.newton.relativeTolerance = 1e-8
    # Residuals are forces (N): 1e-6 per coordinate is far below the loads (1e2-1e4 N) and
    # above the round-off of springs of 1e9 N/m, which a non-rotating start (tiny initial
    # residual, so no relative goal) would otherwise never get under.
    ti.newton.absoluteTolerance = 1e-6
    # Sparse LU: about half the wall time of the dense default on the 2-blade rotor.
    s.linearSolver.solverType = exudyn.LinearSolverType.EigenSparse
    return s


def _hinge_angles(rotor: RotorSpec, blades, hub_states: NodeStates, blade_states,
                  q: np.ndarray, v: np.ndarray, pitch: np.ndarray | None = None) -> np.ndarray:
    """(n_t, n_b, n_hinges) hinge angles from the body rotations.

    ``pitch`` (n_t, n_b), rad: the applied pitch (cyclic, trim); default the collective.
    """
    n_t = q.shape[0]
    out = np.zeros((n_t, rotor.n_blades, len(rotor.hinges)))
    _, hub_rot, _ = hub_states.evaluate(q, v)
    for b, bl in enumerate(blades):
        _, rots, _ = blade_states[b].evaluate(q, v)
        by_node = {f.node: rots[:, i] for i, f in enumerate(blade_states[b].frames)}
        by_node[hub_states.frames[0].node] = hub_rot[:, 0]
        for h in bl.hinges:
            rel = np.swapaxes(by_node[h.prev.node] @ h.rot_prev, -1, -2) @ (
                by_node[h.next.node] @ h.rot_next)
            out[:, b, h.spec_index] = chain.hinge_angle(h.kind, rel)
        for k, spec in enumerate(rotor.hinges):
            if spec.kind == "pitch":
                out[:, b, k] = rotor.collective if pitch is None else pitch[:, b]
    return out


def _hinge_reader(mbs, rotor: RotorSpec, blades, hub_states: NodeStates, kinds: tuple[str, ...]
                  ) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``read(q, v) -> (n_b, n_hinges)``: the angles of the hinges of ``kinds`` of one state.

    The per-step reader of the trim (its flap measurement): the same arithmetic as
    :func:`_hinge_angles` on only the frames these hinges join (two per hinge instead of
    every node of every blade), so the same values bit for bit; the other hinges' columns
    are NaN (not read).
    """
    hub_node = hub_states.frames[0].node
    wanted = [(b, h) for b, bl in enumerate(blades) for h in bl.hinges if h.kind in kinds]
    frames: dict[int, Any] = {}
    for _, h in wanted:
        for f in (h.prev, h.next):
            if f.node != hub_node:
                frames.setdefault(f.node, f)
    states = NodeStates.build(mbs, list(frames.values())) if frames else None
    column = {node: i for i, node in enumerate(frames)}

    def read(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        out = np.full((rotor.n_blades, len(rotor.hinges)), np.nan)
        by_node: dict[int, np.ndarray] = {}
        if states is not None:
            _, rots, _ = states.evaluate(q[None], v[None])
            by_node = {node: rots[:, i] for node, i in column.items()}
        if any(hub_node in (h.prev.node, h.next.node) for _, h in wanted):
            by_node[hub_node] = hub_states.evaluate(q[None], v[None])[1][:, 0]
        for b, h in wanted:
            rel = np.swapaxes(by_node[h.prev.node] @ h.rot_prev, -1, -2) @ (
                by_node[h.next.node] @ h.rot_next)
            out[b, h.spec_index] = chain.hinge_angle(h.kind, rel)[0]
        return out

    return read


def simulate_reference(
    rotor: RotorSpec,
    aero: AeroSpec,
    reference: ReferenceSpec,
    sim: SimulationSpec,
    load_case: LoadCase,
    progress: Progress = None,
    bodies_per_blade: int = 4,
    hinge_rates: dict[str, float] | None = None,
    layouts: Sequence[LayoutSpec] = (),
) -> ReferenceResult:
    """Run the Exudyn beam reference model.

    Parameters
    ----------
    rotor : RotorSpec
    aero : AeroSpec
    reference : ReferenceSpec
        ``nodes_per_blade`` beam nodes per blade, ``aero_gauss_points`` per element,
        generalized-alpha ``spectral_radius``.
    sim : SimulationSpec
        Time grid and the gravity and aerodynamic ramps.
    load_case : {"gravity", "aero"}
        ``gravity``: rotation and gravity; ``aero``: rotation, gravity and aerodynamics.
    progress : callable, optional
        Called as ``progress(k)`` after step ``k`` (1 ... n).
    bodies_per_blade : int
        ``N_b`` of the user model, for :attr:`ReferenceResult.body_lift`.
    hinge_rates : dict, optional
        Initial hinge rates (rad/s) by kind, e.g. ``{"flap": 0.01}`` (verification runs).
    layouts : sequence of LayoutSpec, optional
        Sensor layouts the mesh is adapted to (:func:`reference_mesh`): each strain or
        bending-moment station becomes an element midpoint and each accelerometer station
        a node. Without station sensors the mesh is ``nodes_per_blade`` uniform nodes.

    Returns
    -------
    ReferenceResult

    Notes
    -----
    The rotor turns at ``omega`` from ``t = 0`` with straight blades moving rigidly with
    the hub; gravity ``-g c1(t, gravity_ramp) e_z`` (and, for ``aero``, the strip loads
    times ``c1(t, aero_ramp)``) are the only excitation. The loads of step
    ``t_k -> t_{k+1}`` are computed once, in a pre-step user function, on the state
    extrapolated from ``t_k`` to ``t_{k+1}`` with the velocities and accelerations
    (second order in dt) and with the ramps at ``t_{k+1}``; the recorded lift, drag,
    thrust and inflow at ``t_{k+1}`` are those applied loads.
    """
    if load_case not in ("gravity", "aero"):
        raise ValueError(f"load_case must be 'gravity' or 'aero', not {load_case!r}")
    exudyn = chain.import_exudyn()
    ii = exudyn.itemInterface
    sc = exudyn.SystemContainer()
    mbs = sc.AddSystem()
    mesh = reference_mesh(rotor, reference, layouts)
    pitch_markers: list = []
    hub, blades, node_s = _build(mbs, rotor, reference, hinge_rates, mesh.node_s,
                                 pitch_markers)
    n_nodes = len(node_s)
    section_sensors = _add_section_sensors(mbs, blades)

    gravity_loads = []
    for bl in blades:
        for beam in bl.beams:
            m = mbs.AddMarker(ii.MarkerBodyMass(bodyNumber=beam))
            gravity_loads.append(mbs.AddLoad(ii.LoadMassProportional(markerNumber=m,
                                                                     loadVector=[0.0, 0.0, 0.0])))
    aero_loads = []
    if load_case == "aero":
        for bl in blades:
            row = []
            for f in bl.nodes:
                m = mbs.AddMarker(ii.MarkerNodePosition(nodeNumber=f.node))
                row.append(mbs.AddLoad(ii.LoadForceVector(markerNumber=m,
                                                          loadVector=[0.0, 0.0, 0.0])))
            aero_loads.append(row)

    chord_fn = lambda s: rotor.blade.at("chord", s)  # noqa: E731
    stations = gauss_stations(node_s, reference.aero_gauss_points, node_s, chord_fn)
    body_st = segment_stations(reference.aero_gauss_points, bodies_per_blade,
                               rotor.blade.length, node_s, chord_fn)
    # Bodies spanning whole elements see the very stations the loads use.
    same_stations = body_st.s.shape == stations.s.shape and np.allclose(body_st.s, stations.s)

    mbs.Assemble()
    hub_states = NodeStates.build(mbs, [hub], "Rxyz")
    blade_states = [NodeStates.build(mbs, bl.nodes + [h.next for h in bl.hinges
                                                      if h.next.node != bl.nodes[0].node])
                    for bl in blades]
    beam_states = NodeStates.build(mbs, [f for bl in blades for f in bl.nodes])

    n = sim.n_steps
    n_st = len(stations.s)
    lift = np.zeros((n + 1, rotor.n_blades, n_st))
    drag = np.zeros_like(lift)
    body_lift = np.zeros((n + 1, rotor.n_blades, bodies_per_blade))
    thrust = np.zeros(n + 1)
    lam_hist = np.zeros(n + 1)
    inflow_hist = np.zeros((n + 1, 3))
    coef_hist = np.zeros((n + 1, 3))
    state: dict[str, Any] = {"lambda": 0.0, "field": InflowField()}
    forward_flight = is_forward_flight(rotor, aero)

    def aero_step(k: int, q: np.ndarray, v: np.ndarray) -> AeroState:
        pos, rot, vel = beam_states.evaluate(q, v)
        pos = pos.reshape(rotor.n_blades, n_nodes, 3)
        rot = rot.reshape(rotor.n_blades, n_nodes, 3, 3)
        vel = vel.reshape(rotor.n_blades, n_nodes, 3)
        scale = float(c1_ramp(k * sim.dt, sim.aero_ramp))
        v_st, r_st = interpolate_stations(stations, vel, rot)
        p_st = interpolate_positions(stations, pos)
        if forward_flight:
            st = evaluate_aero_forward(rotor, aero, stations, p_st, v_st, r_st, scale,
                                       state["field"], sim.dt)
            fld = st.field
            assert fld is not None and st.next_field is not None
            state["field"] = st.next_field
            inflow_hist[k] = (fld.lam0, fld.lam_c, fld.lam_s)
            coef_hist[k] = st.coefficients
        else:
            st = evaluate_aero(rotor, aero, stations, v_st, r_st, scale, state["lambda"],
                               sim.dt)
            inflow_hist[k, 0] = st.lambda_i
            coef_hist[k] = hub_coefficients(rotor, p_st, st.force)
        state["lambda"] = st.lambda_i
        if same_stations:
            diag = st
        else:
            vb, rb = interpolate_stations(body_st, vel, rot)
            if forward_flight:
                assert st.field is not None
                diag = evaluate_aero_forward(rotor, aero, body_st,
                                             interpolate_positions(body_st, pos), vb, rb,
                                             scale, st.field, sim.dt, solve_inflow=False)
            else:
                diag = evaluate_aero(rotor, aero, body_st, vb, rb, scale, st.lambda_i, sim.dt,
                                     solve_inflow=False, lambda_fixed=st.lambda_i)
        lift[k] = st.lift / stations.dr
        drag[k] = st.drag / stations.dr
        body_lift[k] = per_segment_sum(diag.lift, reference.aero_gauss_points)
        thrust[k] = st.thrust
        lam_hist[k] = st.lambda_i
        return st

    def aero_forces(k: int, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return consistent_nodal_forces(stations, aero_step(k, q, v).force, n_nodes)

    control = pitch_control(
        rotor, aero, sim, pitch_markers, _hinge_reader(mbs, rotor, blades, hub_states, ("flap",)),
        thrust, lambda: float(state["lambda"]))

    q_hist, v_hist, a_hist, wall = solve_with_step_loads(
        mbs, _settings(exudyn, reference, sim), rotor, sim, gravity_loads, aero_loads,
        aero_forces, progress, "reference model", control,
    )

    time = np.arange(n + 1) * sim.dt
    pos, rot, vel = beam_states.evaluate(q_hist, v_hist)
    shape = (n + 1, rotor.n_blades, n_nodes)
    pos, vel, rot = pos.reshape(shape + (3,)), vel.reshape(shape + (3,)), rot.reshape(shape + (3, 3))
    acc = beam_states.acceleration(a_hist).reshape(shape + (3,))
    gravity = np.zeros((n + 1, 3))
    if rotor.shaft_tilt == 0.0:
        gravity[:, 2] = -rotor.gravity * c1_ramp(time, sim.gravity_ramp)
    else:
        gravity[:] = [gravity_vector(rotor, t, sim.gravity_ramp) for t in time]
    axial_strain, curvature, section_moment = _section_history(mbs, section_sensors, time)
    psi = rotor.omega * time[:, None] + 2.0 * np.pi * np.arange(rotor.n_blades) / rotor.n_blades
    controls, pitch = applied_controls(rotor, control, n)
    hinge = _hinge_angles(rotor, blades, hub_states, blade_states, q_hist, v_hist, pitch)
    return ReferenceResult(
        time=time,
        load_case=load_case,
        node_s=node_s,
        node_radius=rotor.root_radius + node_s,
        azimuth=psi,
        position=pos,
        velocity=vel,
        acceleration=acc,
        gravity=gravity,
        position_rotating=to_rotating(pos, psi),
        velocity_rotating=to_rotating(vel, psi),
        rotation=rot,
        gauge_s=mesh.gauge_s,
        element_s=mesh.element_s,
        axial_strain=axial_strain,
        curvature=curvature,
        section_moment=section_moment,
        hinge_kinds=tuple(h.kind for h in rotor.hinges),
        hinge_angles=hinge,
        station_s=stations.s,
        station_radius=rotor.root_radius + stations.s,
        station_dr=stations.dr,
        lift_per_length=lift,
        drag_per_length=drag,
        lift_per_length_mean=last_revolution_mean(time, lift, rotor.omega),
        drag_per_length_mean=last_revolution_mean(time, drag, rotor.omega),
        bodies_per_blade=bodies_per_blade,
        body_lift=body_lift,
        thrust=thrust,
        lambda_i=lam_hist,
        wall_time=wall,
        controls=controls,
        pitch=pitch,
        inflow_states=inflow_hist,
        hub_coefficients=coef_hist,
        trim=control.trim if control is not None and rotor.trim is not None else None,
    )



@dataclass(frozen=True)
class StaticSections:
    """Static equilibrium of the beam blades (:func:`solve_static_sections`).

    Attributes
    ----------
    node_s : ndarray, shape (n_nodes,), m
    position : ndarray, shape (n_b, n_nodes, 3), m
        Node positions, fixed frame.
    rotation : ndarray, shape (n_b, n_nodes, 3, 3)
        Section frames.
    element_s : ndarray, shape (n_nodes - 1,), m
    axial_strain : ndarray, shape (n_b, n_nodes - 1)
    curvature : ndarray, shape (n_b, n_nodes - 1, 3), 1/m
    section_moment : ndarray, shape (n_b, n_nodes - 1, 3), N m
        As in :class:`ReferenceResult`.
    """

    node_s: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    element_s: np.ndarray
    axial_strain: np.ndarray
    curvature: np.ndarray
    section_moment: np.ndarray


def solve_static_sections(
    rotor: RotorSpec,
    reference: ReferenceSpec,
    layouts: Sequence[LayoutSpec] = (),
    tip_force: np.ndarray | None = None,
    gravity: bool = True,
) -> StaticSections:
    """Static equilibrium of the non-rotating beam blades and their section resultants.

    An oracle check of the beam setup and of the gauges: with a clamped root and
    ``omega = 0``, a cantilever under gravity or a tip force.

    Parameters
    ----------
    rotor : RotorSpec
        ``omega`` must be 0.
    reference : ReferenceSpec
    layouts : sequence of LayoutSpec, optional
        The mesh is adapted to their station sensors (:func:`reference_mesh`).
    tip_force : ndarray, shape (3,), N, optional
        A dead force on every blade's tip node, fixed frame.
    gravity : bool
        Apply full gravity ``-g e_z``.

    Returns
    -------
    StaticSections
    """
    if rotor.omega != 0.0:
        raise ValueError("the static reference solution needs omega = 0")
    exudyn = chain.import_exudyn()
    ii = exudyn.itemInterface
    mbs = exudyn.SystemContainer().AddSystem()
    mesh = reference_mesh(rotor, reference, layouts)
    hub, blades, node_s = _build(mbs, rotor, reference, None, mesh.node_s)
    for bl in blades:
        if gravity:
            for beam in bl.beams:
                m = mbs.AddMarker(ii.MarkerBodyMass(bodyNumber=beam))
                mbs.AddLoad(ii.LoadMassProportional(markerNumber=m,
                                                    loadVector=[0.0, 0.0, -rotor.gravity]))
        if tip_force is not None:
            m = mbs.AddMarker(ii.MarkerNodePosition(nodeNumber=bl.nodes[-1].node))
            mbs.AddLoad(ii.LoadForceVector(markerNumber=m,
                                           loadVector=[float(f) for f in tip_force]))
    mbs.Assemble()
    s = exudyn.SimulationSettings()
    s.solution.file.write = False
    s.staticSolver.verboseMode = 0
    s.staticSolver.newton.relativeTolerance = 1e-7  # 1e-10 stagnates with EA ~ 1e9 N
    s.linearSolver.solverType = exudyn.LinearSolverType.EigenSparse
    if mbs.SolveStatic(s) is False:
        raise RuntimeError("Exudyn's static solver failed on the reference model")
    states = NodeStates.build(mbs, [f for bl in blades for f in bl.nodes])
    q = np.asarray(mbs.systemData.GetODE2Coordinates())
    pos, rot, _ = states.evaluate(q, np.zeros_like(q))
    values = [np.array([[mbs.GetObjectOutputBody(beam, getattr(exudyn.OutputVariableType, name),
                                                 localPosition=[0.0, 0.0, 0.0])
                         for beam in bl.beams] for bl in blades]) for name in _SECTION_OUTPUTS]
    n_b = rotor.n_blades
    return StaticSections(
        node_s=node_s,
        position=pos.reshape(n_b, len(node_s), 3),
        rotation=rot.reshape(n_b, len(node_s), 3, 3),
        element_s=mesh.element_s,
        axial_strain=values[0][..., 0],
        curvature=values[1],
        section_moment=values[2],
    )


def solve_static_reference(rotor: RotorSpec, reference: ReferenceSpec) -> np.ndarray:
    """Static equilibrium of the non-rotating beam blades under full gravity.

    An oracle check of the beam setup (section mapping, mass, clamping): with a clamped
    root and ``omega = 0`` the tip deflection is the cantilever's ``w L^4 / (8 EI)``.

    Parameters
    ----------
    rotor : RotorSpec
        ``omega`` must be 0.
    reference : ReferenceSpec

    Returns
    -------
    ndarray, shape (n_blades, nodes_per_blade, 3), m
        Node positions, fixed frame.
    """
    return solve_static_sections(rotor, reference).position
