"""Measurement equations of the feasible sensors on the user model (issue 12).

Strain gauges, bending-moment bridges and accelerometers at a radial station of the
finite-segment blade, with their exact Jacobians ``H = [C, D]`` w.r.t. the blade state
``z_b = [q, v, mu]`` and the unknown inputs ``p`` (seed eq. 1-4). Kinematic sensors
(position and velocity of a body centre, fixed or hub-rotating axes) are handled by the
same kernel so that the filter has one measurement function for every layout.

Bending moment at a station (design choice, ``docs/user_model.md``)
----------------------------------------------------------------------
The segment model carries its bending moments in the interface springs: at the root
element (``s = 0``) and between bodies ``i-1`` and ``i`` (``s = s_start[i]``) the moment
is ``M = K_r eps_r`` (equilibrium of the rigid bodies outboard of the interface, exact for
the model's loads). The free tip carries ``M = 0`` and ``dM/ds = 0`` (no shear at a free
end). Between interfaces the moment is interpolated by the parabola through the
station's body's two interfaces and the next one outboard (the tip counting with
``M = 0``), and on the outermost body by ``M = M_{N-1} ((L - s)/l)^2`` (the free-tip
conditions). A static cantilever under uniform load has ``M = w (L - s)^2 / 2``; the
interface moments of the segment model are exact there (midpoint rule on a linear
integrand), so the station moment is exact at every ``s`` (tested). Linear interpolation
would be wrong by a factor 2 at the middle of the outer segment. The moment is
position-level (no feed-through): only ``q`` enters ``H``.

Signs (the same as the Exudyn reference, ``docs/user_model.md``): ``bending_moment
flap`` is positive for tip-up bending (``-M_y`` of the beam's positive-face resultant),
``bending_moment lag`` positive for bending towards the leading edge (``+M_z``). A strain
gauge sits on the surface the moment compresses when positive (the upper surface,
``+z``, for flap; the leading edge side, ``+y``, for lag, at ``gauge_offset`` ``d`` from the
neutral axis) and also reads the axial strain: ``strain = N / EA(s) - d M / EI(s)``
(``docs/sensors.md``), with the axial force ``N = K_0 eps_t,x`` of the interface
springs interpolated like the moment but with a finite slope at the tip (the centrifugal
load). The elastic part of the spring only (the stiffness-proportional damping
``beta K eps_dot`` is not strain).

Accelerometers
--------------
Specific force in the body (section) axes at the point ``rho = (s - s_cm, 0, 0)`` of the
body containing the station: ``f = R^T (xdd + g e_z) + wdot x rho + w x (w x rho)``,
with ``xdd`` and ``wdot`` the accelerations of the DAE at the state, ``E vdot = -r_v(z,
vdot = 0, P)``: the dynamic rows of the residual are explicit in ``vdot`` (body rows
only; the massless hinge rows carry none), so ``xdd + g e_z = -r_x / m`` evaluated with
gravity off, ``wdot = -r_w / J``. ``H_x = df/dz`` uses the exact residual Jacobian
(:func:`rotorid.multibody.jacobian.blade_jacobian`), ``H_p = df/dP`` its input columns:
the direct feed-through ``D``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from rotorid.multibody._strain_kernels import inner_strain_grad
from rotorid.multibody.jacobian import blade_jacobian
from rotorid.multibody.joints import chain_pose_into
from rotorid.multibody.quaternion import rotation_matrix, rotation_matrix_derivatives
from rotorid.multibody.stepper import set_pitch_controls
from rotorid.multibody.system import UserModel, blade_residual_only
from rotorid.spec import SensorSpec

__all__ = [
    "KIND_KINEMATIC",
    "KIND_BENDING",
    "KIND_ACCEL",
    "KIND_ELASTIC_OFFSET",
    "dummy_table",
    "SensorTable",
    "sensor_table",
    "station_weights",
    "interface_moments",
    "blade_measure",
]

KIND_KINEMATIC = 0
KIND_BENDING = 1
KIND_ACCEL = 2
#: Pseudo-sensor of the dummy measurements: a body centre's offset along the
#: pitch-bearing frame's normal (z) axis, i.e. its elastic flap deflection from the rigid
#: hinged chord line (0 for an undeformed blade at any hinge angles).
KIND_ELASTIC_OFFSET = 3

_AXIS = {"x": 0, "y": 1, "z": 2}
_LOCAL_AXIS = {"spanwise": 0, "chordwise": 1, "normal": 2}


@dataclass(frozen=True)
class SensorTable:
    """The compiled measurement kernel's description of a layout (one blade).

    Attributes
    ----------
    kinds : ndarray of int, shape (n_s,)
        ``KIND_KINEMATIC``, ``KIND_BENDING`` (strain or moment) or ``KIND_ACCEL``.
    ints : ndarray of int, shape (n_s, 8)
        Kinematic: ``[state index of the measured vector, axis, rotating, position]``;
        bending: ``[interface i0, i1, i2, component, axial interfaces a0, a1, a2, 0]``
        (interface ``N`` = the tip, zero moment; component 0 flap, 1 lag); accel:
        ``[body, local axis, 0, ...]``.
    floats : ndarray, shape (n_s, 8)
        Bending: ``[w0, w1, w2, scale, wa0, wa1, wa2, 1/EA]``: ``y = scale sum_k w_k
        M_{i_k} + (1/EA) sum_k wa_k N_{a_k}`` (scale 1 and 1/EA = 0 for a moment,
        ``-d/EI`` for a strain: ``eps = eps_xx - d M / EI``); accel: ``[rho (m, spanwise
        offset from the body centre), 0, ...]``.
    """

    kinds: np.ndarray
    ints: np.ndarray
    floats: np.ndarray

    @property
    def has_accel(self) -> bool:
        return bool(np.any(self.kinds == KIND_ACCEL))

    @property
    def n_position_level(self) -> int:
        """Channels without feed-through that see displacements (positions, strains)."""
        kin_pos = (self.kinds == KIND_KINEMATIC) & (self.ints[:, 3] == 1)
        return int(np.sum(kin_pos | (self.kinds == KIND_BENDING)))


def station_weights(
    model: UserModel, s: float, zero_tip_slope: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Interfaces and weights of a section resultant at span ``s`` (m from the root).

    ``zero_tip_slope``: the resultant and its slope vanish at the free tip (bending
    moment: no shear there); False for the axial force, which vanishes at the tip with a
    finite slope (the centrifugal load), interpolated on the outer body by the parabola
    through the last two interfaces and the tip.

    Returns
    -------
    idx : ndarray of int, shape (3,)
        Interface indices (0: root element; ``i``: between bodies ``i-1`` and ``i``;
        ``N``: the free tip).
    w : ndarray, shape (3,)
        ``M(s) = sum_k w_k M_{idx_k}`` (see the module notes).
    """
    b = model.bodies
    N = b.n_bodies
    L = float(b.s_end[-1])
    if not -1e-12 <= s <= L + 1e-12:
        raise ValueError(f"span position {s} m outside the blade 0..{L} m")
    i = int(np.clip(np.searchsorted(b.s_end, s), 0, N - 1))
    nodes = np.append(b.s_start, L)  # interface positions, tip last
    if i == N - 1 and (zero_tip_slope or N == 1):
        l_last = L - float(b.s_start[-1])
        return np.array([N - 1, N, N]), np.array([((L - s) / l_last) ** 2, 0.0, 0.0])
    i = min(i, N - 2)
    idx = np.array([i, i + 1, i + 2])
    sk = nodes[idx]
    w = np.empty(3)
    for a in range(3):
        num, den = 1.0, 1.0
        for c in range(3):
            if c != a:
                num *= s - sk[c]
                den *= sk[a] - sk[c]
        w[a] = num / den
    return idx, w


def sensor_table(model: UserModel, sensors: tuple[SensorSpec, ...]) -> SensorTable:
    """Translate a layout into the kernel's :class:`SensorTable`.

    Raises
    ------
    ValueError
        Naming the sensor, for a station outside the blade or an unknown combination.
    """
    um = model
    nh, N = um.n_hinges, um.n_bodies
    root = um.rotor.root_radius
    L = float(um.bodies.s_end[-1])
    n_s = len(sensors)
    kinds = np.zeros(n_s, dtype=np.int64)
    ints = np.zeros((n_s, 8), dtype=np.int64)
    floats = np.zeros((n_s, 8))
    for j, sen in enumerate(sensors):
        name = sen.channel_name(0).removeprefix("blade0/")
        if sen.quantity in ("position", "velocity"):
            i = sen.body_index
            if not 0 <= i < N:
                raise ValueError(f"sensor {name}: body {sen.body} not in elem1..elem{N}")
            base = nh + 7 * i if sen.quantity == "position" else um.n_q + nh + 6 * i
            if sen.frame not in ("fixed", "rotating") or sen.direction not in _AXIS:
                raise ValueError(f"sensor {name}: {sen.quantity} needs direction x|y|z in "
                                 "frame fixed|rotating")
            kinds[j] = KIND_KINEMATIC
            ints[j, :4] = [base, _AXIS[sen.direction], int(sen.frame == "rotating"),
                       int(sen.quantity == "position")]
            continue
        if sen.radius is None:
            raise ValueError(f"sensor {name}: a {sen.quantity} sensor needs a radius")
        s = float(sen.radius) - root
        if not -1e-9 <= s <= L + 1e-9:
            raise ValueError(
                f"sensor {name}: radius {sen.radius} m outside the blade "
                f"({root} .. {root + L} m)")
        s = min(max(s, 0.0), L)
        if sen.quantity in ("strain", "bending_moment"):
            if sen.direction not in ("flap", "lag"):
                raise ValueError(f"sensor {name}: direction must be flap or lag")
            idx, w = station_weights(um, s)
            comp = 0 if sen.direction == "flap" else 1
            scale = 1.0
            kinds[j] = KIND_BENDING
            ints[j, :4] = [idx[0], idx[1], idx[2], comp]
            if sen.quantity == "strain":
                ei = um.rotor.blade.at("EIyy" if comp == 0 else "EIzz", s)
                if sen.gauge_offset is None:
                    raise ValueError(f"sensor {name}: strain needs a gauge_offset")
                scale = -float(sen.gauge_offset) / float(ei)
                # + the axial strain N / EA of the same gauge
                ia, wa = station_weights(um, s, zero_tip_slope=False)
                ints[j, 4:7] = ia
                floats[j, 4:7] = wa
                floats[j, 7] = 1.0 / float(um.rotor.blade.at("EA", s))
            floats[j, :4] = [w[0], w[1], w[2], scale]
        elif sen.quantity == "acceleration":
            if sen.direction not in _LOCAL_AXIS:
                raise ValueError(f"sensor {name}: direction must be spanwise, chordwise or "
                                 "normal")
            b = int(np.clip(np.searchsorted(um.bodies.s_end, s), 0, N - 1))
            kinds[j] = KIND_ACCEL
            ints[j, :2] = [b, _LOCAL_AXIS[sen.direction]]
            floats[j, 0] = s - float(um.bodies.s_cm[b])
        else:
            raise ValueError(f"sensor {name}: quantity {sen.quantity!r} is not supported by "
                             "the user model")
    return SensorTable(kinds, ints, floats)


def dummy_table(model: UserModel, bodies: tuple[int, ...]) -> SensorTable:
    """Pseudo-sensors of the dummy measurements: the elastic offsets of ``bodies``
    (0-based) normal to the hinged chord line (``KIND_ELASTIC_OFFSET``)."""
    n = len(bodies)
    ints = np.zeros((n, 8), dtype=np.int64)
    ints[:, 0] = bodies
    return SensorTable(np.full(n, KIND_ELASTIC_OFFSET, dtype=np.int64), ints,
                       np.zeros((n, 8)))


@njit(cache=True, nogil=True)
def interface_moments(z, psi, nh, c_in, c_out, kst, chain_par, M, dM):  # pragma: no cover
    """Bending moments of every interface spring and their gradients w.r.t. ``z``.

    Parameters
    ----------
    z : ndarray, shape (n,)
        Blade state.
    psi : float, rad
        Blade azimuth (the hub side of the root element).
    nh, c_in, c_out, kst, chain_par
        Model arrays (see :func:`rotorid.multibody.system.blade_residual`).
    M : ndarray, shape (N + 1, 3)
        Out: ``[flap, lag]`` moment (N m) and axial force (N, tension positive) of
        interface ``i`` (0: root element); row ``N`` (the tip) is zero.
    dM : ndarray, shape (N + 1, 3, n)
        Out: ``dM/dz``.

    Notes
    -----
    ``flap = -K_4 eps_r,y``, ``lag = K_5 eps_r,z`` with ``eps_r = 2 vec(conj(p_A) p_B)``
    (module notes for the signs), ``N = K_0 eps_t,x``.
    """
    N = c_in.shape[0]
    M[:, :] = 0.0
    dM[:, :, :] = 0.0
    s = np.zeros(6)
    G14 = np.zeros((6, 14))
    y = np.zeros(3)
    y[0] = psi
    for h in range(nh):
        y[1 + h] = z[h]
    pose = np.empty(7)
    jc = np.empty((7, 3))
    chain_pose_into(y, chain_par, pose, jc, np.empty((7, 3, 3)), np.empty(126), False)
    inner_strain_grad(pose, z[nh : nh + 7], np.zeros(3), c_in[0], s, G14)
    sign = (-1.0, 1.0, 1.0)
    rows = (4, 5, 0)
    for c in range(3):
        row = rows[c]
        f = sign[c] * kst[0, row]
        M[0, c] = f * s[row]
        for h in range(nh):
            acc = 0.0
            for a in range(7):
                acc += G14[row, a] * jc[a, 1 + h]
            dM[0, c, h] = f * acc
        for a in range(7):
            dM[0, c, nh + a] = f * G14[row, 7 + a]
    for j in range(1, N):
        oa = nh + 7 * (j - 1)
        G14[:, :] = 0.0
        inner_strain_grad(z[oa : oa + 7], z[oa + 7 : oa + 14], c_out[j - 1], c_in[j], s, G14)
        for c in range(3):
            row = rows[c]
            f = sign[c] * kst[j, row]
            M[j, c] = f * s[row]
            for a in range(14):
                dM[j, c, oa + a] = f * G14[row, a]


@njit(cache=True, nogil=True)
def blade_measure(z, P_body, psi, omega, nh, mass, inertia, c_in, c_out, kst, beta,
                  chain_par, hinge_damp, c_ac, input_bodies, kinds, ints, floats, y, H,
                  want_h):  # pragma: no cover
    """Sensor predictions ``y = h(z, p)`` of one blade and ``H = [dh/dz, dh/dp]``.

    Parameters
    ----------
    z : ndarray, shape (n,)
        Blade state at the measurement time.
    P_body : ndarray, shape (N,), N
        Input force per body (the inputs ``p`` scattered onto ``input_bodies``).
    psi : float, rad
        Blade azimuth at the measurement time; omega : rad/s (the root element's hub rate).
    nh ... c_ac
        Model arrays (see :func:`rotorid.multibody.system.blade_residual`).
    input_bodies : ndarray of int, shape (n_p,)
    kinds, ints, floats
        :class:`SensorTable` fields.
    y : ndarray, shape (n_s,)
        Out: predictions (m, m/s, -, N m, m/s^2 by channel).
    H : ndarray, shape (n_s, n + n_p)
        Out (if ``want_h``): ``[H_x, H_p]``, zeroed first.
    want_h : bool
    """
    n = z.shape[0]
    N = mass.shape[0]
    has_acc = False
    for i in range(kinds.shape[0]):
        if kinds[i] == 2:
            has_acc = True
    r = np.zeros(n if has_acc else 1)
    J = np.zeros((n, n) if has_acc and want_h else (1, 1))
    Jp = np.zeros((n, N) if has_acc and want_h else (1, 1))
    if has_acc:
        # residual at vdot = 0 with gravity off: -r_v = forces other than gravity
        blade_residual_only(z, np.zeros(n), psi, omega, 0.0, nh, mass, inertia, c_in, c_out,
                            kst, beta, chain_par, hinge_damp, P_body, c_ac,
                            np.zeros((N, 3)), np.zeros(3), False, r)
        if want_h:
            blade_jacobian(z, np.zeros(n), psi, omega, nh, mass, inertia, c_in, c_out, kst,
                           beta, chain_par, hinge_damp, P_body, c_ac, J, Jp)
    measure_with_dynamics(z, psi, nh, mass, inertia, c_in, c_out, kst, chain_par,
                          input_bodies, kinds, ints, floats, r, J, Jp, y, H, want_h)


@njit(cache=True, nogil=True)
def measure_with_dynamics(z, psi, nh, mass, inertia, c_in, c_out, kst, chain_par,
                          input_bodies, kinds, ints, floats, r, J, Jp, y, H,
                          want_h):  # pragma: no cover
    """:func:`blade_measure` with the dynamics supplied: ``r`` (n,) the residual at
    ``vdot = 0`` with gravity off (only its body dynamic rows are read), ``J`` (n, n)
    and ``Jp`` (n, N) its exact ``dr/dz`` and ``dr/dP`` (read only for accelerometers
    and ``want_h``).

    The compiled filter loop passes the Jacobian of its step and ``r = -E (zdot + g
    e_z)`` from the converged BDF rate (at a converged step the residual vanishes, so
    the DAE's acceleration is the BDF's, to the Newton tolerance): no extra model
    evaluation.
    """
    n = z.shape[0]
    N = mass.shape[0]
    n_s = kinds.shape[0]
    n_p = input_bodies.shape[0]
    if want_h:
        H[:, :] = 0.0
    has_bend = False
    has_off = False
    for i in range(n_s):
        if kinds[i] == 1:
            has_bend = True
        elif kinds[i] == 3:
            has_off = True
    pose = np.zeros(7)
    jc = np.zeros((7, 3))
    if has_off:
        yc = np.zeros(3)
        yc[0] = psi
        for h in range(nh):
            yc[1 + h] = z[h]
        chain_pose_into(yc, chain_par, pose, jc, np.empty((7, 3, 3)), np.empty(126), False)
    nb_ = N + 1 if has_bend else 1
    Mi = np.zeros((nb_, 3))
    dMi = np.zeros((nb_, 3, n if has_bend else 1))
    if has_bend:
        interface_moments(z, psi, nh, c_in, c_out, kst, chain_par, Mi, dMi)
    cps, sps = np.cos(psi), np.sin(psi)
    nq = nh + 7 * N
    for i in range(n_s):
        kd = kinds[i]
        if kd == 0:
            base, ax, rot = ints[i, 0], ints[i, 1], ints[i, 2]
            r0, r1, r2 = 0.0, 0.0, 0.0
            if rot == 1:
                # row ax of R_z(psi)^T
                if ax == 0:
                    r0, r1 = cps, sps
                elif ax == 1:
                    r0, r1 = -sps, cps
                else:
                    r2 = 1.0
            elif ax == 0:
                r0 = 1.0
            elif ax == 1:
                r1 = 1.0
            else:
                r2 = 1.0
            y[i] = (r0 * z[base] + r1 * z[base + 1]) + r2 * z[base + 2]
            if want_h:
                H[i, base] = r0
                H[i, base + 1] = r1
                H[i, base + 2] = r2
        elif kd == 1:
            comp = ints[i, 3]
            sc = floats[i, 3]
            acc = 0.0
            for a in range(3):
                w = floats[i, a]
                if w != 0.0:
                    acc += w * Mi[ints[i, a], comp]
                    if want_h:
                        for c in range(n):
                            H[i, c] += sc * w * dMi[ints[i, a], comp, c]
            acc *= sc
            ea_inv = floats[i, 7]
            if ea_inv != 0.0:
                for a in range(3):
                    w = floats[i, 4 + a]
                    if w != 0.0:
                        acc += ea_inv * w * Mi[ints[i, 4 + a], 2]
                        if want_h:
                            for c in range(n):
                                H[i, c] += ea_inv * w * dMi[ints[i, 4 + a], 2, c]
            y[i] = acc
        elif kd == 3:
            # elastic offset of body b along the pitch-bearing normal: R_pb[:, 2] . (x - x_pb)
            b = ints[i, 0]
            oq = nh + 7 * b
            Rpb = rotation_matrix(pose[3:])
            d0 = z[oq] - pose[0]
            d1 = z[oq + 1] - pose[1]
            d2 = z[oq + 2] - pose[2]
            y[i] = Rpb[0, 2] * d0 + Rpb[1, 2] * d1 + Rpb[2, 2] * d2
            if want_h:
                for a in range(3):
                    H[i, oq + a] = Rpb[a, 2]
                dRpb = rotation_matrix_derivatives(pose[3:])
                for h in range(nh):
                    acc = 0.0
                    for k in range(4):
                        dq = jc[3 + k, 1 + h]
                        acc += dq * (dRpb[k, 0, 2] * d0 + dRpb[k, 1, 2] * d1
                                     + dRpb[k, 2, 2] * d2)
                    for a in range(3):
                        acc -= Rpb[a, 2] * jc[a, 1 + h]
                    H[i, h] = acc
        else:
            b = ints[i, 0]
            ax = ints[i, 1]
            rho = floats[i, 0]
            oq = nh + 7 * b
            ov = nq + nh + 6 * b
            p = z[oq + 3 : oq + 7]
            R = rotation_matrix(p)
            w0, w1, w2 = z[ov + 3], z[ov + 4], z[ov + 5]
            u = np.empty(3)  # xdd + g e_z, fixed frame
            al = np.empty(3)  # wdot, body frame
            for a in range(3):
                u[a] = -r[ov + a] / mass[b]
                al[a] = -r[ov + 3 + a] / inertia[b, a]
            # f = R^T u + al x rho + w (w . rho) - rho |w|^2, rho = (rho, 0, 0)
            wr = w0 * rho
            ww = w0 * w0 + w1 * w1 + w2 * w2
            wv = np.empty(3)
            wv[0], wv[1], wv[2] = w0, w1, w2
            # (al x rho)_ax with rho along x: (0, al2 rho, -al1 rho)
            cross = 0.0
            if ax == 1:
                cross = al[2] * rho
            elif ax == 2:
                cross = -al[1] * rho
            cent = wv[ax] * wr - (rho * ww if ax == 0 else 0.0)
            y[i] = R[0, ax] * u[0] + R[1, ax] * u[1] + R[2, ax] * u[2] + cross + cent
            if want_h:
                dR = rotation_matrix_derivatives(p)
                for k in range(4):
                    H[i, oq + 3 + k] += dR[k, 0, ax] * u[0] + dR[k, 1, ax] * u[1] + dR[
                        k, 2, ax] * u[2]
                # R^T du + dal x rho, du = -J_x / m, dal = -J_w / J
                for c in range(n):
                    d = -(R[0, ax] * J[ov, c] + R[1, ax] * J[ov + 1, c]
                          + R[2, ax] * J[ov + 2, c]) / mass[b]
                    if ax == 1:
                        d -= J[ov + 5, c] / inertia[b, 2] * rho
                    elif ax == 2:
                        d += J[ov + 4, c] / inertia[b, 1] * rho
                    H[i, c] += d
                # centripetal term: d/dw_k [w_ax (w0 rho) - rho |w|^2 delta_ax0]
                for k in range(3):
                    d = (wr if k == ax else 0.0) + (wv[ax] * rho if k == 0 else 0.0)
                    if ax == 0:
                        d -= 2.0 * rho * wv[k]
                    H[i, ov + 3 + k] += d
                for jj in range(n_p):
                    bj = input_bodies[jj]
                    d = -(R[0, ax] * Jp[ov, bj] + R[1, ax] * Jp[ov + 1, bj]
                          + R[2, ax] * Jp[ov + 2, bj]) / mass[b]
                    if ax == 1:
                        d -= Jp[ov + 5, bj] / inertia[b, 2] * rho
                    elif ax == 2:
                        d += Jp[ov + 4, bj] / inertia[b, 1] * rho
                    H[i, n + jj] = d


@njit(cache=True, nogil=True)
def measure_series(X, Pin, psi, omega, nh, mass, inertia, c_in, c_out, kst, beta, chain_par,
                   hinge_damp, c_ac, input_bodies, kinds, ints, floats, out,
                   ctrl=None):  # pragma: no cover
    """:func:`blade_measure` (no Jacobians) over a record: ``out[k] = h(X[k], Pin[k])``.

    ``X`` (n_t, n) blade states, ``Pin`` (n_t, n_p) inputs, ``psi`` (n_t,) blade azimuths
    (rad), ``omega`` (n_t,) hub speeds (rad/s) at the samples, ``out`` (n_t, n_s).
    ``ctrl`` (n_t, 3), rad, optional: the pitch controls ``(theta_0, theta_1c,
    theta_1s)`` of each sample, written into ``chain_par`` (changed in place: pass a
    copy) before its measurement (forward flight); without it the chain's own.
    """
    N = mass.shape[0]
    n_s = kinds.shape[0]
    P_body = np.zeros(N)
    y = np.empty(n_s)
    H = np.zeros((1, 1))
    for k in range(X.shape[0]):
        if ctrl is not None:
            set_pitch_controls(chain_par, ctrl[k])
        for j in range(input_bodies.shape[0]):
            P_body[input_bodies[j]] = Pin[k, j]
        blade_measure(X[k], P_body, psi[k], omega[k], nh, mass, inertia, c_in, c_out, kst,
                      beta, chain_par, hinge_damp, c_ac, input_bodies, kinds, ints, floats,
                      y, H, False)
        out[k] = y
