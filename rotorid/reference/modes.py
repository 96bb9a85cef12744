"""Modes of the Exudyn beam reference about its steady rotating state (issue 17).

Exudyn's own eigenvalue helpers (``mbs.ComputeLinearizedSystem``,
``mbs.ComputeODE2Eigenvalues``) linearise the equations at one instant, ``M dq'' + D dq' +
K dq = 0`` in the ODE2 coordinates, projected into the null space of the constraint
Jacobian. For a rotor in steady rotation that is not enough: the absolute coordinates of
the blade nodes turn with the hub, so the linearised coefficients are periodic, and the
instantaneous ``K`` lacks the spin softening and ``D`` the Coriolis coupling. Here the
rotating-frame problem is solved instead, from the same Exudyn evaluations
(``MainSolverImplicitSecondOrder``: ``ComputeODE2RHS``, ``ComputeJacobianODE2RHS``,
``ComputeMassMatrix``, ``ComputeJacobianAE`` on the state we set), never through the
user model's code.

Let ``G(alpha)`` rotate the total node coordinates about the shaft (positions rotate,
Euler parameters are left-multiplied by the shaft quaternion; both linear) and ``K_G``
its generator. Exudyn's ODE2 equations ``M(q) q'' + C_q^T lambda = f(q, q')`` are
frame-indifferent, so with ``q(t) = G(Omega t) w(t)`` they become at ``t = 0``

.. math:: M(w) (\\ddot w + 2 \\Omega K_G \\dot w + \\Omega^2 K_G^2 w)
          - f(w, \\dot w + \\Omega K_G w) + C_q(w)^T \\lambda = 0,

autonomous in ``w``. The steady rotating state ``w_0`` (centrifugal stretch, droop under
gravity) and its multipliers ``lambda_0`` solve it with ``w' = w'' = 0`` (Newton below);
linearising about it gives

.. math:: M_r = M_0, \\quad C_r = D_0 + 2 \\Omega M_0 K_G, \\quad
          K_r = K_0 + \\Omega D_0 K_G + \\Omega^2 M_0 K_G^2
          + \\partial_w (M(w) a_0) + \\partial_w (C_q(w)^T \\lambda_0),

``K_0 = -df/dq``, ``D_0 = -df/dq'`` (Exudyn's Jacobians at ``(w_0, Omega K_G w_0)``),
``a_0 = Omega^2 K_G^2 w_0``; the last two terms (the state dependence of the rotational
mass and the geometric stiffness of the constraint forces, e.g. the centrifugal pull
through a hinge point offset from the root node) are central differences of Exudyn's
mass matrix and constraint Jacobian. The hub is prescribed (its coordinates are held),
and the constraints are eliminated with the SVD null space of ``[C_q; hub]``, as Exudyn's
``ComputeODE2Eigenvalues`` does. The damped eigenproblem is then solved by the same
companion pencil as the user model's (:mod:`rotorid.modal`, engine-neutral arithmetic).

Notes: Exudyn's ``ObjectBeamGeometricallyExact`` (1.13.6) has no velocity-dependent
section terms (its ODE2 right-hand side does not change when the node velocities are
zeroed), so the section gyroscopic (``i Omega^2``) effects are absent from the reference's
dynamics and hence from its modes; they are below 1e-4 of the bending and torsion
stiffness of the paper blade.

Aerodynamics (option ``aero``, hover): the reference's own strip loads
(:mod:`rotorid.reference.aero_loads`: Gauss stations on the beam axis, consistent nodal
forces) join ``f``, at the uniform inflow solved from the steady thrust of all blades
(momentum theory, seed eq. 18) and held in the perturbation (quasi-steady, no dynamic
inflow), as in the user model's linearisation. Their Jacobians ``-dF/dq``, ``-dF/dq'``
are central differences of the nodal forces (the loads are numpy outside Exudyn) and add
to ``K_0``, ``D_0``; the rotating-frame terms above then carry them (``Omega D_0 K_G``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from rotorid.modal import Modes, real_shapes, solve_quadratic_modes, summarise_modes
from rotorid.reference import chain
from rotorid.reference.aero_loads import (
    consistent_nodal_forces,
    evaluate_aero,
    gauss_stations,
    interpolate_stations,
    is_forward_flight,
)
from rotorid.reference.exudyn_model import NodeStates, _build
from rotorid.reference.frames import euler_parameters_to_matrix
from rotorid.spec import AeroSpec, ReferenceSpec, RotorSpec

__all__ = ["reference_modes"]

#: Modified-Newton iterations of the steady state between refreshes of its Jacobian.
_JACOBIAN_REFRESH = 8
#: Largest Newton step (m, or 1 for Euler parameters) taken with a frozen Jacobian.
_FREEZE_STEP = 1e-4

class _Evaluator:
    """Exudyn evaluations at a state we set (Current configuration)."""

    def __init__(self, mbs, exudyn):
        self.mbs, self.exu = mbs, exudyn
        s = exudyn.SimulationSettings()
        s.solution.file.write = False
        s.timeIntegration.verboseMode = 0
        s.timeIntegration.endTime = 1.0
        s.timeIntegration.numberOfSteps = 1
        self.solver = exudyn.MainSolverImplicitSecondOrder()
        self.solver.InitializeSolver(mbs, s)
        self.n2 = self.solver.GetODE2size()
        self.n1 = self.solver.GetODE1size()
        self.nae = self.solver.GetAEsize()
        self.cur = exudyn.ConfigurationType.Current
        n = self.n2 + self.n1 + self.nae
        self._zero = np.zeros((n, n))

    def set(self, q, v, lam=None):
        sd = self.mbs.systemData
        sd.SetODE2Coordinates(list(map(float, q)), self.cur)
        sd.SetODE2Coordinates_t(list(map(float, v)), self.cur)
        if lam is not None:
            sd.SetAECoordinates(list(map(float, lam)), self.cur)

    def rhs(self):
        self.solver.ComputeODE2RHS(self.mbs)
        return np.array(self.solver.GetSystemResidual())[: self.n2]

    def mass(self):
        self.solver.ComputeMassMatrix(self.mbs)
        return np.array(self.solver.GetSystemMassMatrix())[: self.n2, : self.n2]

    def jacobians(self):
        """``K_0 = -df/dq`` and ``D_0 = -df/dq'``."""
        self.solver.ComputeJacobianODE2RHS(self.mbs, -1.0, 0.0, 0.0)
        K = np.array(self.solver.GetSystemJacobian())[: self.n2, : self.n2]
        self.solver.ComputeJacobianODE2RHS(self.mbs, 0.0, -1.0, 0.0)
        D = np.array(self.solver.GetSystemJacobian())[: self.n2, : self.n2]
        return K, D

    def constraint_jacobian(self):
        """``C_q^T``, shape (n2, nae), and the position-level constraint values."""
        # ComputeJacobianAE adds into the stored system Jacobian: clear it first
        self.solver.SetSystemJacobian(self._zero)
        self.solver.ComputeJacobianAE(self.mbs, 1.0, 0.0, 0.0, False)
        J = np.array(self.solver.GetSystemJacobian())
        self.solver.ComputeAlgebraicEquations(self.mbs, False)
        g = np.array(self.solver.GetSystemResidual())[self.n2 + self.n1 :]
        return J[: self.n2, self.n2 + self.n1 :], g


def _generator(index_ep: np.ndarray, n2: int) -> np.ndarray:
    """``K_G`` on the total ODE2 coordinates of the EP nodes (rows ``index_ep``)."""
    K = np.zeros((n2, n2))
    for idx in index_ep:
        x, y = idx[0], idx[1]
        K[x, y], K[y, x] = -1.0, 1.0
        p0, p1, p2, p3 = idx[3], idx[4], idx[5], idx[6]
        # d/dalpha of q_z(alpha) (x) p at 0: (0, 0, 0, 1/2) (x) p
        K[p0, p3], K[p1, p2], K[p2, p1], K[p3, p0] = -0.5, -0.5, 0.5, 0.5
    return K


class _BladeAero:
    """Strip loads of one reference blade as ODE2 forces, and their Jacobians."""

    def __init__(self, mbs, rotor: RotorSpec, n_blades: int, aero: AeroSpec,
                 reference: ReferenceSpec, blade, node_s: np.ndarray, n2: int):
        self.rotor, self.aero, self.n_blades, self.n2 = rotor, aero, n_blades, n2
        self.states = NodeStates.build(mbs, blade.nodes)
        self.stations = gauss_stations(node_s, reference.aero_gauss_points, node_s,
                                       lambda s: rotor.blade.at("chord", s))
        self.n_nodes = len(node_s)

    def _kinematics(self, q: np.ndarray, v: np.ndarray):
        _, rot, vel = self.states.evaluate(q, v)
        return interpolate_stations(self.stations, vel[None], rot[None])

    def forces(self, q: np.ndarray, v: np.ndarray, lambda_i: float) -> np.ndarray:
        """Nodal aerodynamic forces on the ODE2 coordinates, shape (n2,), N."""
        v_st, r_st = self._kinematics(q, v)
        st = evaluate_aero(self.rotor, self.aero, self.stations, v_st, r_st, 1.0, lambda_i,
                           0.0, solve_inflow=False, lambda_fixed=lambda_i)
        out = np.zeros(self.n2)
        out[self.states.index[:, :3]] = consistent_nodal_forces(self.stations, st.force,
                                                                self.n_nodes)[0]
        return out

    def inflow(self, q: np.ndarray, v: np.ndarray, lambda_guess: float) -> float:
        """Uniform inflow of the rotor whose blades all move as this one (hover)."""
        v_st, r_st = self._kinematics(q, v)
        # the other blades are this one turned about the shaft: the same vertical force
        nb = self.n_blades
        st = evaluate_aero(self.rotor, self.aero, self.stations, np.repeat(v_st, nb, axis=0),
                           np.repeat(r_st, nb, axis=0), 1.0, lambda_guess, 0.0)
        assert st.inflow is not None
        return float(st.inflow.lambda_i)

    def jacobians(self, q: np.ndarray, v: np.ndarray, lambda_i: float, columns: np.ndarray,
                  h_q: float = 1e-7, h_v: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """``(dF/dq, dF/dq')``, shape (n2, n2) each, by central differences.

        A station between nodes ``e`` and ``e + 1`` sees only those two nodes and loads
        only them, so the forces on node ``k`` depend on nodes ``k - 1 ... k + 1``: nodes
        three apart are perturbed together (a colouring of the banded Jacobian), 3 x 7
        perturbations whatever the mesh. ``columns``: the coordinates that move.
        """
        Fq, Fv = np.zeros((self.n2, self.n2)), np.zeros((self.n2, self.n2))
        idx = self.states.index                          # (n_nodes, 7)
        moving = set(int(j) for j in columns)
        n = self.n_nodes
        for colour in range(3):
            for c in range(idx.shape[1]):
                nodes = [k for k in range(colour, n, 3) if int(idx[k, c]) in moving]
                if not nodes:
                    continue
                cols = idx[nodes, c]
                for x, J, h in ((q, Fq, h_q), (v, Fv, h_v)):
                    xp, xm = x.copy(), x.copy()
                    xp[cols] += h
                    xm[cols] -= h
                    args_p = (xp, v) if x is q else (q, xp)
                    args_m = (xm, v) if x is q else (q, xm)
                    d = (self.forces(*args_p, lambda_i) - self.forces(*args_m, lambda_i)) / (
                        2.0 * h)
                    for k, j in zip(nodes, cols, strict=True):
                        rows = idx[max(k - 1, 0): k + 2, :3].ravel()
                        J[rows, j] = d[rows]
        return Fq, Fv


def reference_modes(rotor: RotorSpec, reference: ReferenceSpec, *, gravity: bool = False,
                    aero: AeroSpec | None = None, omega: float | None = None,
                    n_modes: int | None = None, nodes_per_blade: int | None = None,
                    newton_tolerance: float = 1e-9, max_iterations: int = 60,
                    inflow_iterations: int = 30) -> Modes:
    """Modes of one reference blade (Exudyn beams) about its steady rotating state.

    Parameters
    ----------
    rotor : RotorSpec
    reference : ReferenceSpec
        ``nodes_per_blade`` uniform beam nodes (the station-adapted mesh of the sensors is
        not used: modes do not depend on the sensors).
    gravity : bool
        Include gravity (full ``g``) in the steady state.
    aero : AeroSpec, optional
        Include the quasi-steady strip aerodynamics (hover only) at the steady uniform
        inflow, held in the perturbation (module notes).
    omega : float, rad/s, optional
        Rotor speed (default ``rotor.omega``).
    n_modes : int, optional
    nodes_per_blade : int, optional
        Override ``reference.nodes_per_blade`` (convergence studies).
    newton_tolerance : float
        On the largest coordinate update, m or 1 (Euler parameters).
    max_iterations : int
        Newton iterations per solve.
    inflow_iterations : int
        Outer iterations of the steady inflow (with ``aero``).

    Returns
    -------
    rotorid.modal.Modes
        ``span`` are the beam nodes, ``residual`` the steady state's (N).

    Raises
    ------
    RuntimeError
        When the steady state (or, with ``aero``, its inflow) does not converge.
    ValueError
        With ``aero`` in forward flight (periodic coefficients: not an eigenproblem).
    """
    exudyn = chain.import_exudyn()
    ii = exudyn.itemInterface
    if omega is not None:
        rotor = replace(rotor, omega=float(omega))
    if aero is not None and is_forward_flight(rotor, aero):
        raise ValueError("reference_modes: aerodynamics in forward flight give periodic "
                         "coefficients (Floquet analysis), not a hover eigenproblem")
    if aero is not None and rotor.omega <= 0.0:
        aero = None  # no rotation, no strip loads (the momentum inflow is undefined)
    n_blades = rotor.n_blades
    rotor = replace(rotor, n_blades=1)
    n_nodes = nodes_per_blade or reference.nodes_per_blade
    reference = replace(reference, prestressed_start=True)
    mbs = exudyn.SystemContainer().AddSystem()
    node_s = np.linspace(0.0, rotor.blade.length, n_nodes)
    hub, blades, node_s = _build(mbs, rotor, reference, None, node_s)
    if gravity:
        for beam in blades[0].beams:
            m = mbs.AddMarker(ii.MarkerBodyMass(bodyNumber=beam))
            mbs.AddLoad(ii.LoadMassProportional(markerNumber=m,
                                                loadVector=[0.0, 0.0, -rotor.gravity]))
    mbs.Assemble()
    ev = _Evaluator(mbs, exudyn)
    n2 = ev.n2
    # ODE2 indices of the EP nodes (beam nodes and hinge links) and of the hub (Rxyz)
    frames = list(blades[0].nodes) + [h.next for h in blades[0].hinges
                                      if h.next.node != blades[0].nodes[0].node]
    index_ep = np.array([mbs.GetNodeODE2Index(f.node) + np.arange(7) for f in frames])
    hub_idx = mbs.GetNodeODE2Index(hub.node) + np.arange(6)
    ref_q = np.zeros(n2)
    for f, idx in zip(frames, index_ep, strict=True):
        ref_q[idx] = mbs.GetNodeParameter(f.node, "referenceCoordinates")
    KG = _generator(index_ep, n2)
    omega_ = rotor.omega
    q = np.array(mbs.systemData.GetODE2Coordinates())
    v_hub = np.array(mbs.systemData.GetODE2Coordinates_t())[hub_idx]
    # held: the hub's six coordinates
    hold = np.zeros((6, n2))
    hold[np.arange(6), hub_idx] = 1.0
    lam = np.zeros(ev.nae)
    blade_aero = (_BladeAero(mbs, rotor, n_blades, aero, reference, blades[0], node_s, n2)
                  if aero is not None else None)
    inflow = {"lambda": 0.0}

    def state(qc):
        tot = ref_q + qc
        v = omega_ * (KG @ tot)
        v[hub_idx] = v_hub
        a = omega_**2 * (KG @ (KG @ tot))
        return tot, v, a

    def residual(qc, lm):
        _, v, a = state(qc)
        ev.set(qc, v, lm)
        M = ev.mass()
        CqT, g = ev.constraint_jacobian()
        f = ev.rhs()
        if blade_aero is not None:
            f = f + blade_aero.forces(qc, v, inflow["lambda"])
        return M @ a - f + CqT @ lm, g, M, CqT

    moving = np.setdiff1d(np.arange(n2), hub_idx)

    def rotating_matrices(qc, lm):
        """``(R, g, C_q^T, M_r, C_r, K_r)`` at ``(qc, lm)``."""
        R, g, M0, CqT = residual(qc, lm)
        K0, D0 = ev.jacobians()
        _, v0, a0 = state(qc)
        if blade_aero is not None:
            Fq, Fv = blade_aero.jacobians(qc, v0, inflow["lambda"], moving)
            K0, D0 = K0 - Fq, D0 - Fv
        # state dependence of M(w) a_0 and of C_q(w)^T lambda_0: central differences
        dMa = np.zeros((n2, n2))
        dCl = np.zeros((n2, n2))
        h = 1e-7
        for j in moving:
            cols = []
            for sgn in (1.0, -1.0):
                qp = qc.copy()
                qp[j] += sgn * h
                ev.set(qp, v0, lm)
                Cp, _ = ev.constraint_jacobian()
                cols.append((ev.mass() @ a0, Cp @ lm))
            dMa[:, j] = (cols[0][0] - cols[1][0]) / (2 * h)
            dCl[:, j] = (cols[0][1] - cols[1][1]) / (2 * h)
        ev.set(qc, v0, lm)
        Cr = D0 + 2.0 * omega_ * M0 @ KG
        Kr = K0 + omega_ * D0 @ KG + omega_**2 * M0 @ KG @ KG + dMa + dCl
        return R, g, CqT, M0, Cr, Kr

    def null_space(CqT):
        """Null space of ``[C_q; hub]`` by SVD (as Exudyn's ``ComputeODE2Eigenvalues``)."""
        _, sv, vt = np.linalg.svd(np.vstack([CqT.T, hold]))
        rank = int(np.sum(sv > 1e-10 * sv[0]))
        return vt[rank:].T

    def newton(q, lam, jacobian=None):
        """Newton on the null-space projection of the rotating-frame residual; the
        multipliers follow from the constraint directions, C_q^T lambda = -(M a - f).

        The stiffness ``K_r`` (finite differences of Exudyn's mass matrix, constraint
        Jacobian and the strip loads: the costly part) is frozen over
        ``_JACOBIAN_REFRESH`` iterations (modified Newton); returns it with the state."""
        Kr, step, frozen = jacobian, np.inf, 0
        for _ in range(max_iterations):
            # full Newton while far (the articulated blade's coning and lag move the
            # Jacobian), frozen once the steps are small
            if Kr is None or step > _FREEZE_STEP or frozen == _JACOBIAN_REFRESH:
                frozen = 0
                R, g, CqT, Mr, Cr, Kr = rotating_matrices(q, lam)
            else:
                frozen += 1
                R, g, _, CqT = residual(q, lam)
            N = null_space(CqT)
            R_free = R - CqT @ lam
            lam = np.linalg.lstsq(CqT, -R_free, rcond=None)[0]
            R = R_free + CqT @ lam
            residual_norm = float(np.max(np.abs(N.T @ R)))
            dq = -N @ np.linalg.solve(N.T @ Kr @ N, N.T @ R)
            step = float(np.max(np.abs(dq)))
            if step <= newton_tolerance:
                return q, lam, residual_norm, Kr
            q = q + dq
            # back onto the constraints (the Euler-parameter norms; the joints are linear
            # in the updates to first order): normalise each node's parameters
            for idx in index_ep:
                p = ref_q[idx[3:]] + q[idx[3:]]
                q[idx[3:]] = p / np.linalg.norm(p) - ref_q[idx[3:]]
        raise RuntimeError(f"the reference's steady rotating state did not converge in "
                           f"{max_iterations} Newton iterations (omega = {omega_:.4g} rad/s)")

    q, lam, residual_norm, Kr = newton(q, lam)
    if blade_aero is not None:
        # the steady inflow: a fixed point of the momentum balance on the steady thrust
        for _ in range(inflow_iterations):
            _, v0, _ = state(q)
            new = blade_aero.inflow(q, v0, inflow["lambda"])
            done = abs(new - inflow["lambda"]) <= max(aero.inflow_tolerance, 1e-12)
            inflow["lambda"] = new
            q, lam, residual_norm, Kr = newton(q, lam, Kr)
            if done:
                break
        else:
            raise RuntimeError("the steady inflow of the reference did not converge in "
                               f"{inflow_iterations} iterations")
    R, g, CqT, Mr, Cr, Kr = rotating_matrices(q, lam)
    N = null_space(CqT)
    lam_m, Xr = solve_quadratic_modes(N.T @ Mr @ N, N.T @ Cr @ N, N.T @ Kr @ N)
    if n_modes is not None:
        lam_m, Xr = lam_m[:n_modes], Xr[:, :n_modes]
    X = N @ Xr
    content, shapes = _content(blades[0], index_ep, ref_q + q, Mr, X, rotor, node_s)
    return summarise_modes(lam_m, content, omega_, rotor.root_radius + node_s, shapes,
                           residual_norm)


def _content(blade, index_ep, q_tot, M, X, rotor: RotorSpec, node_s):
    """Kinetic-energy shares and nodal shapes of the modes ``X`` (ODE2 coordinates)."""
    n_nodes = len(blade.nodes)
    idx = index_ep[:n_nodes]
    n_m = X.shape[1]
    energy = np.zeros((n_m, 4))
    # translations by hub direction, with the consistent mass of those components
    for fam, comp in ((0, 2), (1, 1), (3, 0)):
        sel = idx[:, comp]
        d = X[sel]
        energy[:, fam] += np.real(np.einsum("im,ij,jm->m", d.conj(), M[np.ix_(sel, sel)], d))
    # rotations: global small rotation 2 E(p) dp, section inertia over the tributary span
    trib = np.zeros(n_nodes)
    dl = np.diff(node_s)
    trib[:-1] += 0.5 * dl
    trib[1:] += 0.5 * dl
    shapes = np.zeros((n_m, n_nodes, 4), dtype=complex)
    for k in range(n_nodes):
        p = q_tot[idx[k, 3:]]
        p = p / np.linalg.norm(p)
        p0, p1, p2, p3 = p
        E = np.array([[-p1, p0, -p3, p2], [-p2, p3, p0, -p1], [-p3, -p2, p1, p0]])
        dphi = 2.0 * E @ X[idx[k, 3:]]
        R = euler_parameters_to_matrix(p)
        s = node_s[k]
        J = np.diag([rotor.blade.at(n, s) for n in ("inertia_x", "inertia_y", "inertia_z")])
        Jh = np.diag(R @ J @ R.T) * trib[k]
        energy[:, 2] += Jh[0] * np.abs(dphi[0]) ** 2
        energy[:, 0] += Jh[1] * np.abs(dphi[1]) ** 2
        energy[:, 1] += Jh[2] * np.abs(dphi[2]) ** 2
        dx = X[idx[k, :3]]
        shapes[:, k] = np.stack([dx[2], dx[1], dphi[0], dx[0]], axis=-1)
    content = energy / np.maximum(energy.sum(axis=1, keepdims=True), 1e-300)
    return content, real_shapes(shapes)
