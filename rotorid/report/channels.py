"""What a channel name says: blade, location, quantity, direction, frame and unit.

A channel is named ``blade{b}/{location}/{quantity}/{direction}/{frame}``
(:meth:`rotorid.spec.SensorSpec.channel_name`), with ``location`` a body centre ``elemK``
(position, velocity) or a radial station ``r<radius in m>`` (strain, bending moment,
acceleration). The report parses names strictly: a name that does not follow this pattern
is kept as an *unrecognised* channel (shown under its raw name, its unit taken from the
artefact's ``channels/units`` when present), never guessed at.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

from rotorid.spec import KINEMATIC_QUANTITIES, QUANTITY_UNITS, STATION_QUANTITIES

_DIRECTIONS = {
    "position": ("x", "y", "z"),
    "velocity": ("x", "y", "z"),
    "strain": ("flap", "lag"),
    "bending_moment": ("flap", "lag"),
    "acceleration": ("spanwise", "chordwise", "normal"),
}
_FRAMES = {"position": ("fixed", "rotating"), "velocity": ("fixed", "rotating")}
_NAME = re.compile(
    r"^blade(?P<blade>\d+)/(?P<location>[^/]+)/(?P<quantity>[a-z_]+)/(?P<direction>[a-z]+)"
    r"/(?P<frame>[a-z]+)$"
)
_BODY = re.compile(r"^elem(?P<k>[1-9]\d*)$")
_RADIUS = re.compile(r"^r(?P<r>[0-9]+(\.[0-9]*)?([eE][-+]?[0-9]+)?)$")

#: Order in which quantities are grouped on the figures.
QUANTITY_ORDER = ("position", "velocity", "strain", "bending_moment", "acceleration")
#: Readable name of each quantity.
QUANTITY_LABELS = {
    "position": "position",
    "velocity": "velocity",
    "strain": "strain",
    "bending_moment": "bending moment",
    "acceleration": "specific force (accelerometer)",
}


@dataclass(frozen=True)
class Channel:
    """One measured channel, as its name describes it.

    Attributes
    ----------
    name : str
        The channel name as stored.
    blade : int or None
        0-based blade index (None if the name has no ``blade<b>/`` prefix).
    quantity : str
        ``position``, ``velocity``, ``strain``, ``bending_moment``, ``acceleration``, or
        ``unrecognised``.
    body : str or None
        ``elemK`` of a kinematic sensor.
    radius : float or None, m
        Radial station of a strain, moment or acceleration sensor.
    direction, frame : str
        As in the name (``""`` for an unrecognised channel).
    unit : str
        UDUNITS string (``1`` for strain); from the artefact when given, else the quantity's.
    """

    name: str
    blade: int | None
    quantity: str
    body: str | None
    radius: float | None
    direction: str
    frame: str
    unit: str

    @property
    def recognised(self) -> bool:
        """True when the name follows the channel pattern."""
        return self.quantity != "unrecognised"

    @property
    def body_index(self) -> int | None:
        """0-based body index of a kinematic sensor, else None."""
        if self.body is None:
            return None
        return int(self.body.removeprefix("elem")) - 1

    @property
    def sensor(self) -> str:
        """The channel name without its blade: the same sensor on every blade."""
        if self.blade is None:
            return self.name
        return self.name.split("/", 1)[1]

    @property
    def location_label(self) -> str:
        """``elem3`` or ``r = 2.5 m``."""
        if self.body is not None:
            return self.body
        if self.radius is not None:
            return f"r = {self.radius:.4g} m"
        return self.name

    @property
    def label(self) -> str:
        """Readable label without the blade, e.g. ``elem3 position z (fixed frame)``."""
        if not self.recognised:
            return self.sensor
        frame = {"fixed": "fixed frame", "rotating": "hub-rotating frame",
                 "local": "local section axes"}[self.frame]
        return f"{self.location_label} {QUANTITY_LABELS[self.quantity]} {self.direction} ({frame})"


def parse_channel(name: str, unit: str | None = None) -> Channel:
    """Parse one channel name (see the module docstring); never raises.

    Parameters
    ----------
    name : str
    unit : str, optional
        The artefact's unit of this channel (``channels/units``); default: the quantity's.
    """
    m = _NAME.match(name)
    blade_m = re.match(r"^blade(\d+)/", name)
    unknown = Channel(name, int(blade_m.group(1)) if blade_m else None, "unrecognised",
                      None, None, "", "", unit or "?")
    if m is None:
        return unknown
    q, loc, d, f = m["quantity"], m["location"], m["direction"], m["frame"]
    if q not in _DIRECTIONS or d not in _DIRECTIONS[q]:
        return unknown
    body: str | None = None
    radius: float | None = None
    if q in KINEMATIC_QUANTITIES:
        if _BODY.match(loc) is None or f not in _FRAMES[q]:
            return unknown
        body = loc
    else:
        assert q in STATION_QUANTITIES
        rm = _RADIUS.match(loc)
        if rm is None or f != "local":
            return unknown
        radius = float(rm["r"])
        if not math.isfinite(radius):
            return unknown
    return Channel(name, int(m["blade"]), q, body, radius, d, f, unit or QUANTITY_UNITS[q])


def parse_channels(names: Sequence[str], units: Sequence[str] | None = None
                   ) -> tuple[Channel, ...]:
    """:func:`parse_channel` of every name (with its unit when ``units`` is given)."""
    if units is not None and len(units) != len(names):
        units = None
    return tuple(parse_channel(str(n), None if units is None else str(units[i]))
                 for i, n in enumerate(names))


def sensors_by_quantity(channels: Sequence[Channel]) -> list[tuple[str, list[int]]]:
    """Channels grouped by sensor (one entry per sensor, every blade), ordered by quantity.

    Returns
    -------
    list of (sensor, indices)
        ``sensor`` is :attr:`Channel.sensor`; ``indices`` the channel indices of that sensor
        on every blade, blade order. Sensors appear grouped by quantity
        (:data:`QUANTITY_ORDER`, unrecognised last), in their first-appearance order inside
        a group.
    """
    groups: dict[str, list[int]] = {}
    for i, ch in enumerate(channels):
        groups.setdefault(ch.sensor, []).append(i)
    rank = {q: k for k, q in enumerate(QUANTITY_ORDER)}
    first = {s: idx[0] for s, idx in groups.items()}
    return sorted(groups.items(), key=lambda kv: (
        rank.get(channels[kv[1][0]].quantity, len(rank)), first[kv[0]]))
