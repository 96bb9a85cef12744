"""Virtual sensors on the reference model (seed Section 5.2, Tables 2-3).

The user model's sensor on body ``elem_i`` measures the body centre, a point on the
blade axis at span ``s = (i - 1/2) L / N_b``. The reference's true signal is its beam
kinematics interpolated to that point; the measurement adds white Gaussian noise.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from rotorid.reference.aero_loads import locate
from rotorid.spec import LayoutSpec, NoiseSpec

__all__ = ["body_centre_span", "interpolate_along_span", "sample_sensors"]

_AXIS = {"x": 0, "y": 1, "z": 2}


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
        ``*_rotating`` counterparts, shape (n + 1, n_b, n_nodes, 3).
    layouts : iterable of LayoutSpec
        Every sensor is replicated on every blade; a channel appearing in several layouts
        is sampled once.
    bodies_per_blade : int
        ``N_b`` of the user model (defines the body centres).
    noise : NoiseSpec
        ``position_std`` (m) and ``velocity_std`` (m/s) of the additive white noise.
    rng : numpy.random.Generator
        Source of the noise (seeded by the caller, normally with ``noise.seed``).

    Returns
    -------
    dict
        ``SensorSpec.channel_name(blade) -> (true, measured)``, each shape (n + 1,), in m
        or m/s. Channels are drawn in layout order, sensor order, blade order, so the
        same generator state gives the same noise.
    """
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
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for layout in layouts:
        for sensor in layout.sensors:
            if not 0 <= sensor.body_index < bodies_per_blade:
                raise ValueError(f"sensor on {sensor.body!r} but the user model has "
                                 f"{bodies_per_blade} bodies per blade")
            std = noise.position_std if sensor.quantity == "position" else noise.velocity_std
            values = field(sensor.quantity, sensor.frame)
            for b in range(n_blades):
                name = sensor.channel_name(b)
                if name in out:
                    continue
                true = np.array(values[:, b, sensor.body_index, _AXIS[sensor.direction]])
                out[name] = (true, true + rng.normal(0.0, std, size=true.shape))
    return out
