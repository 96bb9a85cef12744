"""Free-spinning hub variant: the hub azimuth becomes a coordinate (verification only).

The hub gets a rotational inertia ``J_h`` and a free revolute joint about ``z``; its
azimuth ``psi`` and speed ``Omega`` join the unknowns and couple all blades through their
root elements:

.. math:: \\dot\\psi - \\Omega = 0, \\qquad J_h \\dot\\Omega - \\sum_b Q_{\\psi,b} = 0.

The blade residuals are those of :func:`rotorid.multibody.system.blade_residual` with
``psi_b = psi + 2 pi b / N`` and the hub speed ``Omega``; the coupling derivatives come
from :func:`rotorid.multibody.system.root_hub_coupling`. The global Newton matrix is
bordered block-diagonal and solved densely (plain BDF, full Newton): this path exists to
verify energy and angular-momentum conservation, not for speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotorid.multibody.integrator import BDF_COEFFICIENTS, ConvergenceError
from rotorid.multibody.kinematics import mechanical_energy, shaft_angular_momentum
from rotorid.multibody.system import (
    UserModel,
    blade_residual,
    blade_state_slices,
    mass_diagonal,
    root_hub_coupling,
)

__all__ = ["FreeHubResult", "free_hub_residual", "simulate_free_hub"]


@dataclass(frozen=True)
class FreeHubResult:
    """Time histories of the free-hub run.

    Attributes
    ----------
    time : ndarray, shape (n+1,), s
    Z : ndarray, shape (n+1, n_state + 2)
        Blade states followed by the hub azimuth (rad) and speed (rad/s).
    energy : ndarray, shape (n+1,), J
        Kinetic + elastic + gravitational energy of blades and hub.
    angular_momentum : ndarray, shape (n+1,), kg m^2/s
        About the shaft, blades and hub.
    """

    time: np.ndarray
    Z: np.ndarray
    energy: np.ndarray
    angular_momentum: np.ndarray


def free_hub_residual(model: UserModel, Z: np.ndarray, Zdot: np.ndarray, hub_inertia: float,
                      g_eff: float, want_jac: bool = True):
    """Residual (n_state + 2,) and ``dr/dZ`` at fixed ``Zdot`` of the free-hub system.

    Also returns the total elastic energy (J).
    """
    nb, n = model.n_blades, model.n_blade_state
    nt = nb * n + 2
    r = np.zeros(nt)
    J = np.zeros((nt, nt))
    ip, iw = nb * n, nb * n + 1
    psi, om = Z[ip], Z[iw]
    N = model.n_bodies
    elastic = 0.0
    for b, sl in enumerate(blade_state_slices(model)):
        zb = np.ascontiguousarray(Z[sl])
        psib = psi + 2.0 * np.pi * b / nb
        rb, Jb, _, diag = blade_residual(
            zb, np.ascontiguousarray(Zdot[sl]), psib, om, g_eff, model.n_hinges,
            model.bodies.mass, model.bodies.inertia, model.c_inner, model.c_outer,
            model.stiffness, model.spec.structural_damping, model.chain.params,
            model.chain.damping, np.zeros(N), model.c_ac, np.zeros((N, 3)),
            np.zeros((N, 3, 3)), np.zeros(3), False, want_jac,
        )
        elastic += diag[1]
        r[sl] = rb
        r[iw] -= diag[0]
        if want_jac:
            dr_dpsi, dr_dom, _, dq_dz, dq_dpsi, dq_dom = root_hub_coupling(
                zb, psib, om, model.n_hinges, N, model.c_inner[0].copy(), model.stiffness[0],
                model.spec.structural_damping, model.chain.params,
            )
            J[sl, sl] = Jb
            J[sl, ip] = dr_dpsi
            J[sl, iw] = dr_dom
            J[iw, sl] = -dq_dz
            J[iw, ip] -= dq_dpsi
            J[iw, iw] -= dq_dom
    r[ip] = Zdot[ip] - om
    r[iw] += hub_inertia * Zdot[iw]
    J[ip, iw] = -1.0
    return r, J, elastic


def _mass_diagonal(model: UserModel, hub_inertia: float) -> np.ndarray:
    return np.concatenate([np.tile(mass_diagonal(model), model.n_blades), [1.0, hub_inertia]])


def simulate_free_hub(model: UserModel, time: np.ndarray, z0: np.ndarray, hub_inertia: float,
                      omega0: float, order: int = 1, g: float = 0.0) -> FreeHubResult:
    """Integrate the rotor with a free hub (plain BDF, full Newton, first step BDF1).

    Parameters
    ----------
    model : UserModel
        ``rotor.omega`` is not used: the hub speed is a state (plain BDF only).
    time : ndarray, shape (n+1,), s
    z0 : ndarray, shape (n_state,)
        Initial blade states, consistent with hub azimuth 0 and speed ``omega0``.
    hub_inertia : float, kg m^2
    omega0 : float, rad/s
    order : {1, 2}
    g : float, m/s^2
        Constant gravity (0 for the conservation tests).
    """
    E = _mass_diagonal(model, hub_inertia)
    Zs = np.empty((time.size, z0.size + 2))
    Zs[0] = np.concatenate([z0, [0.0, omega0]])
    energy = np.zeros(time.size)
    mom = np.zeros(time.size)
    for k in range(time.size):
        if k > 0:
            h = time[k] - time[k - 1]
            o = 2 if (order == 2 and k > 1) else 1
            a = BDF_COEFFICIENTS[o]
            hist = a[1] * Zs[k - 1] + (a[2] * Zs[k - 2] if o == 2 else 0.0)
            Z = 2.0 * Zs[k - 1] - Zs[k - 2] if k > 1 else Zs[k - 1].copy()
            for _ in range(30):
                r, J, _ = free_hub_residual(model, Z, (a[0] * Z + hist) / h, hub_inertia, g)
                J[np.diag_indices_from(J)] += (a[0] / h) * E
                dz = np.linalg.solve(J, -r)
                Z += dz
                if np.max(np.abs(dz) / (1.0 + np.abs(Z))) <= model.spec.newton_tolerance:
                    break
            else:
                raise ConvergenceError(f"free-hub Newton did not converge at t = {time[k]}")
            Zs[k] = Z
        Z = Zs[k]
        _, _, elastic = free_hub_residual(model, Z, np.zeros_like(Z), hub_inertia, g, False)
        e = elastic + 0.5 * hub_inertia * Z[-1] ** 2
        hz = hub_inertia * Z[-1]
        for sl in blade_state_slices(model):
            ke, pe = mechanical_energy(model, Z[sl], g)
            e += ke + pe
            hz += shaft_angular_momentum(model, Z[sl])
        energy[k] = e
        mom[k] = hz
    return FreeHubResult(time=time.copy(), Z=Zs, energy=energy, angular_momentum=mom)
