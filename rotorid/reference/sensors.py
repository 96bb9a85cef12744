"""Virtual sensors on the reference model (seed Section 5.2, Tables 2-3; issue 12).

Kinematic sensors: the user model's sensor on body ``elem_i`` measures the body centre,
a point on the blade axis at span ``s = (i - 1/2) L / N_b``. The reference's true signal
is its beam kinematics interpolated to that point.

Station sensors (``docs/sensors.md``), at a radial station ``r = root_radius + s``:

* ``strain``: the surface strain of a gauge at ``gauge_offset`` ``e`` from the neutral
  axis, on the section's ``+z`` face (upper surface) for ``flap`` and on its ``+y`` side
  (towards the leading edge) for ``lag``:
  ``eps = eps_xx + z_g kappa_y - y_g kappa_z`` with ``(y_g, z_g) = (0, e)`` or ``(e, 0)``;
* ``bending_moment``: ``flap`` positive when it bends the tip up (``-M_y``), ``lag``
  positive when it bends the tip towards the leading edge (``+M_z``), as the hinge angles;
* ``acceleration``: the specific force ``R_s^T (a - g)`` along the section's own axes
  (spanwise x, chordwise y, normal z), ``a`` the integrator's acceleration, ``g`` the
  (ramped) gravity applied in the model.

Strain and moment are the beam's own element-midpoint resultants (the mesh puts a gauge
element's midpoint on every gauge station, :mod:`rotorid.reference.mesh`). Every
measurement adds white Gaussian noise of ``NoiseSpec.std(quantity)``.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from rotorid.reference.aero_loads import locate
from rotorid.reference.frames import interpolate_rotation
from rotorid.spec import LayoutSpec, NoiseSpec, SensorSpec

__all__ = ["body_centre_span", "interpolate_along_span", "sample_sensors", "gauge_strain",
           "flap_lag_moment", "specific_force", "station_signal"]

_AXIS = {"x": 0, "y": 1, "z": 2}
_LOCAL_AXIS = {"spanwise": 0, "chordwise": 1, "normal": 2}


def body_centre_span(bodies_per_blade: int, length: float) -> np.ndarray:
    """Spanwise positions ``(i - 1/2) L / N_b`` of the user-model body centres, m."""
    return (np.arange(bodies_per_blade) + 0.5) * length / bodies_per_blade


def interpolate_along_span(values: np.ndarray, node_s: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Linear interpolation of nodal vectors along the span.

    Parameters
    ----------
    values : ndarray, shape (n_t, n_b, n_nodes, 3)
    node_s : ndarray, shape (n_nodes,), m
    s : ndarray, shape (m,), m

    Returns
    -------
    ndarray, shape (n_t, n_b, m, 3)

    Notes
    -----
    The beam axis between two nodes is interpolated linearly, as in Exudyn's
    two-node geometrically exact beam (and as the aerodynamic stations).
    """
    elem, xi = locate(s, node_s)
    return values[:, :, elem] * (1.0 - xi)[:, None] + values[:, :, elem + 1] * xi[:, None]


def gauge_strain(axial_strain: np.ndarray, curvature: np.ndarray, direction: str,
                 offset: float) -> np.ndarray:
    """Surface strain of a flap or lag gauge.

    Parameters
    ----------
    axial_strain : ndarray, shape (...,)
        ``eps_xx`` of the section.
    curvature : ndarray, shape (..., 3), 1/m
        ``[kappa_x, kappa_y, kappa_z]`` (Exudyn's ``CurvatureLocal``: ``kappa_y = -w''``,
        ``kappa_z = v''`` for the deflections w along z and v along y).
    direction : {"flap", "lag"}
    offset : float, m
        Gauge distance ``e`` from the neutral axis.

    Returns
    -------
    ndarray, shape (...,)
        Strain (tension positive) of the gauge at ``z_g = +e`` (flap, upper surface) or
        ``y_g = +e`` (lag, leading-edge side).

    Notes
    -----
    .. math:: \\varepsilon = \\varepsilon_{xx} + z_g \\kappa_y - y_g \\kappa_z

    A tip bent up (positive flap moment) compresses the upper surface: the flap strain is
    then ``eps_xx - e M_flap / EI_yy``; likewise ``eps_xx - e M_lag / EI_zz`` for lag.
    """
    if direction == "flap":
        return axial_strain + offset * curvature[..., 1]
    if direction == "lag":
        return axial_strain - offset * curvature[..., 2]
    raise ValueError(f"a strain gauge measures flap or lag bending, not {direction!r}")


def flap_lag_moment(section_moment: np.ndarray, direction: str) -> np.ndarray:
    """Flap or lag bending moment from Exudyn's ``TorqueLocal`` ``[M_x, M_y, M_z]`` (N m).

    Flap: ``-M_y``, positive when it bends the tip up (the moment of the outboard loads
    about the section's ``-y`` axis, the flap hinge's axis). Lag: ``+M_z``, positive when
    it bends the tip towards the leading edge (about ``+z``, the lag hinge's axis).
    """
    if direction == "flap":
        return -section_moment[..., 1]
    if direction == "lag":
        return np.array(section_moment[..., 2])
    raise ValueError(f"a bending moment is flap or lag, not {direction!r}")


def specific_force(acceleration: np.ndarray, gravity: np.ndarray,
                   rotation: np.ndarray) -> np.ndarray:
    """What an accelerometer measures: ``f = R_s^T (a - g)`` in the section axes.

    Parameters
    ----------
    acceleration : ndarray, shape (..., 3), m/s^2
        Absolute acceleration of the sensor point, fixed frame.
    gravity : ndarray, shape (..., 3), m/s^2
        Gravitational acceleration, fixed frame (``(0, 0, -g)``).
    rotation : ndarray, shape (..., 3, 3)
        Section frame (columns spanwise, chordwise, normal in fixed components).

    Returns
    -------
    ndarray, shape (..., 3), m/s^2
        ``[spanwise, chordwise, normal]``: a level blade at rest reads ``(0, 0, +g)``, a
        point turning rigidly at radius ``r`` reads ``-Omega^2 r`` spanwise.
    """
    return np.einsum("...ji,...j->...i", rotation, acceleration - gravity)


def station_signal(result, sensor: SensorSpec) -> np.ndarray:
    """True signal of a strain, bending-moment or acceleration sensor on every blade.

    Parameters
    ----------
    result : ReferenceResult
        Needs ``node_s``, ``node_radius``, ``element_s``, ``axial_strain``, ``curvature``,
        ``section_moment``, ``acceleration``, ``gravity`` and ``rotation``.
    sensor : SensorSpec
        A station sensor (``radius`` set).

    Returns
    -------
    ndarray, shape (n + 1, n_b)
        In the quantity's SI unit (strain, N m, m/s^2).

    Raises
    ------
    ValueError
        A strain or moment station that is no element midpoint of the reference mesh (the
        reference was run for other layouts).
    """
    if sensor.radius is None:
        raise ValueError(f"a {sensor.quantity} sensor needs its radial station")
    node_s = np.asarray(result.node_s)
    root = float(result.node_radius[0] - node_s[0])
    length = float(node_s[-1])
    s = sensor.radius - root
    if sensor.quantity == "acceleration":
        elem, xi = locate(np.array([s]), node_s)
        e, x = int(elem[0]), float(xi[0])
        # the beam axis and its accelerations are linear between the nodes (exact at a node)
        acc = (1.0 - x) * result.acceleration[:, :, e] + x * result.acceleration[:, :, e + 1]
        rot = interpolate_rotation(result.rotation[:, :, e], result.rotation[:, :, e + 1],
                                   np.array([x]))[..., 0, :, :]
        f = specific_force(acc, np.asarray(result.gravity)[:, None, :], rot)
        return f[..., _LOCAL_AXIS[sensor.direction]]
    mids = np.asarray(result.element_s)
    k = int(np.argmin(np.abs(mids - s)))
    if abs(mids[k] - s) > 1e-9 * length:
        raise ValueError(
            f"the reference has no element centred on the {sensor.quantity} station at radius "
            f"{sensor.radius:.6g} m (its mesh was built for other sensor layouts): rerun "
            "`rotorid simulate-reference` with this layout in the config")
    if sensor.quantity == "strain":
        if sensor.gauge_offset is None:
            raise ValueError(f"the strain gauge at radius {sensor.radius:.6g} m has no "
                             "gauge_offset (distance from the neutral axis, m)")
        return gauge_strain(result.axial_strain[:, :, k], result.curvature[:, :, k],
                            sensor.direction, sensor.gauge_offset)
    if sensor.quantity == "bending_moment":
        return flap_lag_moment(result.section_moment[:, :, k], sensor.direction)
    raise ValueError(f"no reference signal for a {sensor.quantity} sensor at a station")


def sample_sensors(
    result,
    layouts: Iterable[LayoutSpec],
    bodies_per_blade: int,
    noise: NoiseSpec,
    rng: np.random.Generator,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """True and noisy sensor signals of every channel of the given layouts.

    Parameters
    ----------
    result : ReferenceResult
        Needs ``node_s``, ``position``/``velocity`` (fixed frame) and their
        ``*_rotating`` counterparts, shape (n + 1, n_b, n_nodes, 3); for station sensors
        also the fields :func:`station_signal` reads.
    layouts : iterable of LayoutSpec
        Every sensor is replicated on every blade; a channel appearing in several layouts
        is sampled once.
    bodies_per_blade : int
        ``N_b`` of the user model (defines the body centres).
    noise : NoiseSpec
        ``std(quantity)`` of the additive white noise, in the quantity's SI unit.
    rng : numpy.random.Generator
        Source of the noise (seeded by the caller, normally with ``noise.seed``).

    Returns
    -------
    dict
        ``SensorSpec.channel_name(blade) -> (true, measured)``, each shape (n + 1,), in the
        channel's SI unit (``SensorSpec.units``), in layout, sensor, blade order. The noise
        of the position and velocity channels is drawn first, in that order, and then
        that of the station channels, so that adding strain, moment or acceleration
        sensors leaves the kinematic channels' noise of a given seed unchanged.
    """
    layouts = list(layouts)
    node_s = np.asarray(result.node_s)
    length = float(node_s[-1])
    centres = body_centre_span(bodies_per_blade, length)
    cache: dict[tuple[str, str], np.ndarray] = {}

    def field(quantity: str, frame: str) -> np.ndarray:
        key = (quantity, frame)
        if key not in cache:
            name = quantity + ("_rotating" if frame == "rotating" else "")
            cache[key] = interpolate_along_span(getattr(result, name), node_s, centres)
        return cache[key]

    n_blades = result.position.shape[1]
    true: dict[str, tuple[SensorSpec, np.ndarray]] = {}
    for layout in layouts:
        for sensor in layout.sensors:
            if sensor.channel_name(0) in true:
                continue
            if sensor.is_kinematic:
                if not 0 <= sensor.body_index < bodies_per_blade:
                    raise ValueError(f"sensor on {sensor.body!r} but the user model has "
                                     f"{bodies_per_blade} bodies per blade")
                values = field(sensor.quantity, sensor.frame)[
                    :, :, sensor.body_index, _AXIS[sensor.direction]]
            else:
                values = station_signal(result, sensor)
            for b in range(n_blades):
                true[sensor.channel_name(b)] = (sensor, np.array(values[:, b]))
    noisy: dict[str, np.ndarray] = {}
    for kinematic in (True, False):
        for name, (sensor, signal) in true.items():
            if sensor.is_kinematic == kinematic:
                noisy[name] = signal + rng.normal(0.0, noise.std(sensor.quantity),
                                                  size=signal.shape)
    return {name: (signal, noisy[name]) for name, (_, signal) in true.items()}
