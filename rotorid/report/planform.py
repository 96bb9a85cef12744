"""A drawing of a sensor layout on the blade planform (seen from above, leading edge up).

The blade runs from the root cut-out (the pitch bearing) to the tip along the radius from
the hub centre; the root hinges sit on the axis inboard of it; the user model's bodies
``elem1`` ... ``elemN`` are marked by their boundaries. Each sensor of the layout is drawn
where it measures: kinematic sensors (position, velocity) at their body centre, strain
gauges, moment bridges and accelerometers at their radial station. The marker says the
quantity; the label says the direction and frame, with an arrow glyph for the direction
on the drawing: ``→`` along the span (x at zero azimuth, spanwise), ``↑`` along the chord
towards the leading edge (y, chordwise, lag bending), ``⊙`` out of the rotor plane (z,
normal, flap bending).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml

from rotorid.report.channels import QUANTITY_LABELS, QUANTITY_ORDER, Channel
from rotorid.report.style import ReportStyle, plt, save

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Marker and colour of each quantity on the drawing.
QUANTITY_MARKERS = {
    "position": ("s", "tab:blue"),
    "velocity": ("^", "tab:orange"),
    "strain": ("D", "tab:green"),
    "bending_moment": ("P", "tab:purple"),
    "acceleration": ("*", "tab:brown"),
    "unrecognised": ("x", "0.4"),
}
_GLYPH = {"x": "→", "spanwise": "→", "y": "↑", "chordwise": "↑", "lag": "↑",
          "z": "⊙", "normal": "⊙", "flap": "⊙"}


@dataclass(frozen=True)
class Planform:
    """Blade geometry for the layout drawing.

    Attributes
    ----------
    root_radius : float, m
        Blade root (pitch bearing) from the hub centre.
    radius : float, m
        Tip radius.
    chord : float or None, m
        Representative chord (None: unknown, drawn at 7 % of the radius and said so).
    hinges : tuple of (str, float)
        ``(kind, offset from the hub centre, m)`` from the hub outwards.
    body_radius : ndarray, shape (n_b,), m
        Centres of the user model's bodies ``elem1`` ... ``elemN`` (the report takes them
        from the estimate artefact, ``bodies/radius``).
    """

    root_radius: float
    radius: float
    chord: float | None
    hinges: tuple[tuple[str, float], ...]
    body_radius: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def body_edges(self) -> np.ndarray:
        """Body boundaries, shape (n_b + 1,), m: midpoints between centres, root, tip."""
        r = np.asarray(self.body_radius, dtype=float)
        mid = 0.5 * (r[1:] + r[:-1])
        return np.concatenate([[self.root_radius], mid, [self.radius]])


def planform_from_rotor(rotor) -> Planform:
    """From a validated :class:`rotorid.spec.RotorSpec` (what the report stage passes);
    the chord drawn is the blade's mean chord."""
    return Planform(
        root_radius=float(rotor.root_radius), radius=float(rotor.radius),
        chord=float(np.mean(rotor.blade.chord)),
        hinges=tuple((h.kind, float(h.offset)) for h in rotor.hinges),
    )


def planform_from_artefacts(config_yaml: str, body_radius: np.ndarray,
                            station_radius: np.ndarray | None) -> Planform:
    """Best effort without a validated config: the span from the reconstruction stations
    (root cut-out to tip) or the body centres, chord and hinges from the config text when
    it has them."""
    r_b = np.asarray(body_radius, dtype=float)
    if station_radius is not None and len(station_radius) > 1:
        root, tip = float(np.min(station_radius)), float(np.max(station_radius))
    else:
        half = 0.5 * float(np.min(np.diff(r_b))) if r_b.size > 1 else 0.1 * float(r_b[0])
        root, tip = float(r_b[0] - half), float(r_b[-1] + half)
    chord: float | None = None
    hinges: list[tuple[str, float]] = []
    try:
        cfg = yaml.safe_load(config_yaml) or {}
        c = (cfg.get("blade") or {}).get("chord")
        chord = float(c) if isinstance(c, int | float) and c > 0 else None
        for h in (cfg.get("rotor") or {}).get("hinges") or []:
            if isinstance(h, dict) and isinstance(h.get("offset"), int | float):
                hinges.append((str(h.get("kind", "hinge")), float(h["offset"])))
    except (yaml.YAMLError, AttributeError, TypeError):
        pass
    return Planform(root, tip, chord, tuple(hinges), r_b)


def _sensor_radius(ch: Channel, pf: Planform) -> float | None:
    if ch.radius is not None:
        return ch.radius
    k = ch.body_index
    if k is not None and 0 <= k < len(pf.body_radius):
        return float(pf.body_radius[k])
    return None


def layout_sensors(channels: Sequence[Channel]) -> tuple[list[Channel], dict[str, list[int]]]:
    """One channel per sensor (its first) and the blades each sensor is on, by
    :attr:`Channel.sensor`."""
    first: dict[str, Channel] = {}
    blades: dict[str, list[int]] = {}
    for ch in channels:
        first.setdefault(ch.sensor, ch)
        if ch.blade is not None and ch.blade not in blades.setdefault(ch.sensor, []):
            blades[ch.sensor].append(ch.blade)
    return list(first.values()), blades


def draw_sensor_layout(pf: Planform, channels: Sequence[Channel], title: str,
                       style: ReportStyle, out_dir: Path, name: str) -> Path:
    """:func:`sensor_layout_figure` of every channel, saved as ``out_dir/name``."""
    return save(sensor_layout_figure(pf, channels, title), out_dir, name, style)


def sensor_layout_figure(pf: Planform, channels: Sequence[Channel], title: str) -> Figure:
    """Draw the sensors of ``channels`` (every blade's) once each on the planform; a
    sensor that is not on every blade the channels cover says which blades it is on.

    A sensor whose location is not on the blade (a body the model does not have, a radius
    outside it, an unrecognised name) is listed under the drawing instead. Each sensor's
    marker is a line with one point at ``(radius, chord offset)``, labelled by its
    quantity's name on its first appearance.
    """
    sensors, on_blades = layout_sensors(channels)
    all_blades = sorted({b for bl in on_blades.values() for b in bl})
    chord = pf.chord if pf.chord is not None else 0.07 * pf.radius
    half = 0.5 * chord
    per_place: dict[float, int] = {}
    for ch in sensors:
        r = _sensor_radius(ch, pf)
        if r is not None:
            per_place[round(r, 9)] = per_place.get(round(r, 9), 0) + 1
    y_max = max(9.0, 4.6 + 1.0 * (max(per_place.values(), default=1) + 1))
    fig, ax = plt.subplots(figsize=(10, 3.6 * y_max / 9.0))
    # Blade outline and body boundaries.
    ax.fill([pf.root_radius, pf.radius, pf.radius, pf.root_radius],
            [-half, -half, half, half], color="0.93", ec="0.3", lw=1.0, zorder=1)
    ax.plot([0.0, pf.root_radius], [0.0, 0.0], "-", color="0.3", lw=2.0, zorder=1)
    for e in pf.body_edges[1:-1]:
        ax.plot([e, e], [-half, half], ":", color="0.5", lw=0.8, zorder=1)
    for i, rc in enumerate(pf.body_radius):
        ax.text(rc, -half * 0.95, f"elem{i + 1}", ha="center", va="bottom", fontsize=6,
                color="0.35", zorder=2)
    ax.plot([0.0], [0.0], "o", color="0.2", ms=7, zorder=3)
    ax.text(0.0, -half * 1.2, "hub\ncentre", ha="center", va="top", fontsize=7)
    for _kind, off in pf.hinges:
        ax.plot([off], [0.0], "o", mfc="white", mec="0.2", ms=5, zorder=3)
    if pf.hinges:
        ax.text(0.01, 0.02, "root hinges (open circles): "
                + ", ".join(f"{k} at {o:.3g} m" for k, o in pf.hinges),
                transform=ax.transAxes, fontsize=7, ha="left", va="bottom", color="0.3")
    # Sensors grouped by location; one label block per location, above and below in turn.
    groups: dict[float, list[Channel]] = {}
    off_blade = []
    for ch in sensors:
        r = _sensor_radius(ch, pf)
        if r is None or not (pf.root_radius - 1e-9 <= r <= pf.radius + 1e-9):
            off_blade.append(ch)
        else:
            groups.setdefault(round(r, 9), []).append(ch)
    seen: set[str] = set()
    for n, (r, chs) in enumerate(sorted(groups.items())):
        m = len(chs)
        lines = [chs[0].location_label]
        for i, ch in enumerate(chs):
            marker, color = QUANTITY_MARKERS.get(ch.quantity, QUANTITY_MARKERS["unrecognised"])
            y = 0.0 if m == 1 else half * 0.8 * (i / (m - 1) - 0.5) * 2 * min(1.0, 0.25 * m)
            lab = QUANTITY_LABELS.get(ch.quantity, "unrecognised")
            ax.plot([r], [y], marker, color=color, ms=8, mec="black", mew=0.5, zorder=4,
                    label=None if lab in seen else lab)
            seen.add(lab)
            only = on_blades.get(ch.sensor, all_blades)
            where = ("" if only == all_blades else
                     " [blade" + ("s " if len(only) > 1 else " ") + ", ".join(map(str, only)) + "]")
            if ch.recognised:
                lines.append(f"{_GLYPH.get(ch.direction, '')} {ch.quantity.replace('_', ' ')} "
                             f"{ch.direction} ({ch.frame}){where}")
            else:
                lines.append(ch.sensor + where)
        up = n % 2 == 0
        ty = (1.6 + 2.2 * ((n // 2) % 2)) * half * (1 if up else -1)
        ax.annotate("\n".join(lines), xy=(r, half if up else -half), xytext=(r, ty),
                    ha="center", va="bottom" if up else "top", fontsize=7,
                    arrowprops={"arrowstyle": "-", "color": "0.3", "lw": 0.7}, zorder=5)
    ax.set_xlim(-0.03 * pf.radius, 1.04 * pf.radius)
    ax.set_ylim(-y_max * half, y_max * half)
    ax.set_yticks([-half, half])
    ax.set_yticklabels(["TE", "LE"], fontsize=7)
    ax.set_ylabel("chord (exaggerated)", fontsize=7)
    ax.set_xlabel("radius from the hub centre r [m]")
    note = "" if pf.chord is not None else " (chord unknown: drawn at 7 % R)"
    ax.set_title(title + note, fontsize=10)
    ax.grid(True, axis="x", alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    order = sorted(range(len(labels)), key=lambda i: next(
        (k for k, q in enumerate(QUANTITY_ORDER) if QUANTITY_LABELS[q] == labels[i]), 99))
    if handles:
        ax.legend([handles[i] for i in order], [labels[i] for i in order], fontsize=7,
                  loc="upper left", bbox_to_anchor=(1.01, 1.0), title="quantity",
                  title_fontsize=7)
    if off_blade:
        fig.text(0.01, 0.01, "not on the blade drawing: "
                 + ", ".join(ch.sensor for ch in off_blade), fontsize=7, color="tab:red")
    return fig
