"""Beam mesh of a reference blade, adapted to its strain gauges and accelerometers.

Exudyn's two-node ``ObjectBeamGeometricallyExact`` has one strain, curvature and section
moment per element (the element-midpoint value) and no acceleration output between its
nodes' own. So that every gauge reads the beam's own section resultant at its exact
station, the reference mesh is built around the sensors:

* every **gauge station** (strain or bending moment) ``g`` is the midpoint of a short
  *gauge element* ``[g - d, g + d]``, ``d = min(GAUGE_HALF_LENGTH * h, ...)`` (``h`` the
  base element length ``L / (nodes_per_blade - 1)``), shrunk so that it stays on the blade
  and clear of the other stations;
* every **accelerometer station** is a node, unless it coincides with a gauge station
  (then it is that gauge element's midpoint, where the accelerometer reads the element's
  linear interpolation of its two nodes' accelerations, the beam's own kinematics) or
  crowds another node (the same interpolation);
* no element is shorter than ``MIN_GAUGE_LENGTH L / 2``: a gauge element ends exactly at
  a neighbouring point closer than that;
* the gaps between these points are split into equal elements no longer than ``h``.

Without station sensors this is the uniform mesh of ``nodes_per_blade`` nodes. See
``docs/sensors.md`` (why, and the accuracy check against the uniform mesh).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from rotorid.spec import LayoutSpec

__all__ = ["GAUGE_HALF_LENGTH", "BladeMesh", "StationError", "blade_mesh", "sensor_stations"]

#: Half-length of a gauge element, as a fraction of the base element length ``h``. A
#: two-node element carries the mean of its two nodal moments, which differs from the
#: midpoint moment by ``q l^2 / 8`` under a distributed load ``q`` (N/m) on an element of
#: length ``l``: 0.22 m on the paper blade gives 0.7 N m under its own weight, 2.4e-4 of
#: the root moment, against 2 % for its 1.75 m base elements (docs/sensors.md).
GAUGE_HALF_LENGTH = 1.0 / 16.0

#: A gauge element shorter than this fraction of the blade length (or than half its default
#: length on a fine base mesh) is refused: a station at the very root or tip, or two
#: stations closer than that. No element is shorter than half that.
MIN_GAUGE_LENGTH = 2e-3

#: Two stations closer than this fraction of the blade length are the same station.
_SAME = 1e-9


class StationError(ValueError):
    """A sensor station the beam mesh cannot resolve; ``span`` is its span position, m."""

    def __init__(self, span: float, message: str):
        self.span = span
        super().__init__(message)


@dataclass(frozen=True)
class BladeMesh:
    """Node positions of one reference blade and where its sensors sit.

    Attributes
    ----------
    node_s : ndarray, shape (n_nodes,), m
        Node positions along the span from the blade root, increasing, ``0 ... L``.
    gauge_s : ndarray, shape (n_g,), m
        Gauge stations (strain and bending moment), each the midpoint of one element.
    gauge_element : ndarray of int, shape (n_g,)
        The element (between nodes ``k`` and ``k + 1``) whose midpoint is each gauge station.
    accelerometer_s : ndarray, shape (n_a,), m
        Accelerometer stations (nodes, or gauge-element midpoints).
    """

    node_s: np.ndarray
    gauge_s: np.ndarray
    gauge_element: np.ndarray
    accelerometer_s: np.ndarray

    @property
    def element_s(self) -> np.ndarray:
        """Element midpoints, shape (n_nodes - 1,), m."""
        return 0.5 * (self.node_s[:-1] + self.node_s[1:])


def sensor_stations(layouts: Iterable[LayoutSpec], root_radius: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Span positions of the gauge and accelerometer stations of the given layouts.

    Parameters
    ----------
    layouts : iterable of LayoutSpec
    root_radius : float, m
        Radius of the blade root (``s = radius - root_radius``).

    Returns
    -------
    gauge_s, accelerometer_s : ndarray, m
        Sorted, without duplicates (flap and lag gauges at one radius share a station).
    """
    gauges: list[float] = []
    accels: list[float] = []
    for layout in layouts:
        for sensor in layout.sensors:
            if sensor.is_kinematic:
                continue
            assert sensor.radius is not None  # station sensors carry their radius
            s = sensor.radius - root_radius
            (accels if sensor.quantity == "acceleration" else gauges).append(s)
    return np.unique(gauges), np.unique(accels)


def _merge(values: np.ndarray, tol: float) -> np.ndarray:
    out: list[float] = []
    for v in np.sort(values):
        if not out or v - out[-1] > tol:
            out.append(float(v))
    return np.array(out)


def _too_close(radius: float, min_len: float) -> str:
    return (f"a strain or bending-moment station at radius {radius:.6g} m is too close to the "
            f"blade root, the tip or another station: the beam reference reads section loads "
            f"at element midpoints and needs an element of at least "
            f"{min_len:.3g} m centred on it, clear of its neighbours")


def blade_mesh(length: float, nodes_per_blade: int, gauge_s=(), accelerometer_s=(),
               root_radius: float = 0.0) -> BladeMesh:
    """The reference mesh of one blade (see the module docstring).

    Parameters
    ----------
    length : float, m
        Blade length ``L``.
    nodes_per_blade : int
        Nodes of the base uniform mesh (``ReferenceSpec.nodes_per_blade``).
    gauge_s, accelerometer_s : array_like, m
        Sensor stations along the span, in ``[0, L]``.
    root_radius : float, m
        Only to name radii in error messages.

    Returns
    -------
    BladeMesh

    Raises
    ------
    StationError
        A gauge station off the blade, at its very root or tip, or two gauge stations too
        close to be resolved by separate elements (less than ``MIN_GAUGE_LENGTH L``).
    """
    h = length / (nodes_per_blade - 1)
    tol = _SAME * length
    gauges = _merge(np.asarray(gauge_s, dtype=float), tol)
    accels = _merge(np.asarray(accelerometer_s, dtype=float), tol)
    for kind, values in (("gauge", gauges), ("accelerometer", accels)):
        bad = values[(values < -tol) | (values > length + tol)]
        if bad.size:
            raise StationError(float(bad[0]), f"a {kind} at radius {root_radius + bad[0]:.6g} m "
                               f"is off the blade (root {root_radius:.6g} m, tip "
                               f"{root_radius + length:.6g} m)")
    accels = np.clip(accels, 0.0, length)
    # No element shorter than min_gap: a gauge element ends exactly at a neighbouring point
    # closer than that, and an accelerometer crowded by other points is not made a node (it
    # then reads the element's interpolated acceleration, the beam's own kinematics).
    min_len = min(MIN_GAUGE_LENGTH * length, GAUGE_HALF_LENGTH * h)  # fine base meshes
    min_gap = 0.5 * min_len
    node_accels: list[float] = []
    for a in accels:
        if a <= tol or a >= length - tol or np.any(np.abs(gauges - a) <= tol):
            continue  # the root or tip node, or a gauge element's midpoint
        if min(a, length - a, *(abs(a - b) for b in node_accels)) >= min_gap:
            node_accels.append(float(a))
    # an accelerometer that would squeeze a gauge element below min_len sits inside it
    node_accels = [a for a in node_accels if np.all(np.abs(gauges - a) >= 0.5 * min_len)]
    ends: list[float] = []
    for i, g in enumerate(gauges):
        # where the gauge element may end: the root or tip, an accelerometer node, or half
        # way to another gauge (the two elements then share that node)
        stops = [g, length - g, *(abs(a - g) for a in node_accels),
                 *(0.5 * abs(o - g) for o in np.delete(gauges, i))]
        d = min(GAUGE_HALF_LENGTH * h, min(stops))
        if min(stops) < d + min_gap:
            d = min(stops)
        if 2.0 * d < min_len:
            raise StationError(float(g), _too_close(root_radius + g, min_len))
        ends += [g - d, g + d]
    node_accels = [a for a in node_accels
                   if all(abs(a - e) <= tol or abs(a - e) >= min_gap for e in ends)]
    points = _merge(np.array([0.0, length, *ends, *node_accels]), tol)
    short = np.nonzero(np.diff(points) < min_gap)[0]
    if short.size and gauges.size:
        # two stations whose gauge elements leave a sliver between them
        where = 0.5 * (points[short[0]] + points[short[0] + 1])
        g = float(gauges[np.argmin(np.abs(gauges - where))])
        raise StationError(g, _too_close(root_radius + g, min_len))
    nodes = [points[:1]]
    for p, q in zip(points[:-1], points[1:], strict=True):
        m = max(1, int(np.ceil((q - p) / h - 1e-9)))
        nodes.append(np.linspace(p, q, m + 1)[1:])
    node_s = np.concatenate(nodes)
    mid = 0.5 * (node_s[:-1] + node_s[1:])
    element = np.array([int(np.argmin(np.abs(mid - g))) for g in gauges], dtype=int)
    if gauges.size:
        assert np.allclose(mid[element], gauges, rtol=0.0, atol=1e-9 * length)
    return BladeMesh(node_s, gauges, element, accels)
