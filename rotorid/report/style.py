"""Figure appearance shared by every report figure: colours, blade markers, saving.

Blades are told apart by colour *and* marker everywhere (a grey-scale print or a
colour-blind reader still separates them): blade ``b`` gets the marker
``BLADE_MARKERS[b]`` and a shade of the source's colour (reference, estimate, user model).
"""

from __future__ import annotations

import pickle
import re
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

BLADE_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
BLADE_LINESTYLES = ("-", "--", "-.", ":")
LAYOUT_MARKERS = ("o", "s", "^", "D", "v", "P", "X")
_LAYOUT_CYCLE = ("tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive",
                 "tab:cyan")


@dataclass(frozen=True)
class ReportStyle:
    """Figure appearance (from the config's ``report`` section).

    Attributes
    ----------
    dpi : int
        Resolution, dots per inch.
    reference_color, estimate_color, user_model_color : str
        Matplotlib colours of the reference, the estimates and the open-loop user model.
    """

    dpi: int = 120
    reference_color: str = "black"
    estimate_color: str = "tab:red"
    user_model_color: str = "tab:blue"


#: The figures being written by worker processes (:func:`rendering_in_workers`).
_pending: list[list[Any]] = []


@contextmanager
def rendering_in_workers(workers: int) -> Iterator[None]:
    """Within the block :func:`save` hands each figure to one of ``workers`` processes
    (:func:`rotorid.parallel.render_figure`) and returns at once; the block ends when every
    figure is written (a worker's error is raised here). ``workers`` < 2: no-op.
    """
    if workers < 2:
        yield
        return
    from rotorid.parallel import process_pool

    with process_pool(workers) as pool:
        futures: list[Any] = []
        _pending.append([pool, futures])
        try:
            yield
        finally:
            _pending.pop()
        for f in futures:  # every PNG on disk before the report is assembled
            f.result()


def save(fig: Figure, out_dir: Path, name: str, style: ReportStyle) -> Path:
    """Write ``fig`` as ``out_dir/name`` (PNG at ``style.dpi``), close it, return the path.

    Inside :func:`rendering_in_workers` the figure is pickled and written by a worker
    process (the same pixels); a figure that cannot be pickled is written here.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / name
    if _pending:
        pool, futures = _pending[-1]
        try:
            data = pickle.dumps(fig)
        except Exception:  # noqa: BLE001 - e.g. a lambda formatter: draw it here
            data = None
        if data is not None:
            from rotorid.parallel import render_figure

            plt.close(fig)
            futures.append(pool.submit(render_figure, data, str(path), style.dpi))
            return path
    fig.tight_layout()
    fig.savefig(path, dpi=style.dpi)
    plt.close(fig)
    return path


def blade_color(color: str, blade: int) -> tuple[float, float, float]:
    """A shade of ``color`` for ``blade``: the colour itself for blade 0, then darker and
    lighter in turn (black turns to greys)."""
    rgb = mcolors.to_rgb(color)
    if blade == 0:
        return rgb
    f = min(0.3 * ((blade + 1) // 2), 0.6)
    if max(rgb) < 0.2:  # black and near-black: lighter greys
        g = min(0.35 + 0.2 * (blade - 1), 0.75)
        return (g, g, g)
    if blade % 2 == 1:
        return tuple(c * (1 - f) for c in rgb)  # type: ignore[return-value]
    return tuple(c + (1 - c) * f for c in rgb)  # type: ignore[return-value]


def blade_style(color: str, blade: int, n_points: int | None = None) -> dict:
    """Line keyword arguments of ``blade``: its shade of ``color``, marker and line style
    (blade 0: a larger hollow marker, so that coinciding blades both show).

    ``n_points``: length of the line, to place about a dozen markers on it.
    """
    kw: dict = {"color": blade_color(color, blade),
                "marker": BLADE_MARKERS[blade % len(BLADE_MARKERS)],
                "ls": BLADE_LINESTYLES[blade % len(BLADE_LINESTYLES)], "ms": 4}
    if blade == 0:  # hollow and larger: where the blades coincide (hover) both stay visible
        kw.update(ms=7, mfc="none")
    if n_points is not None and n_points > 24:
        kw["markevery"] = (blade * max(n_points // 48, 1) % max(n_points // 12, 1),
                           max(n_points // 12, 1))
    return kw


def layout_color(style: ReportStyle, i: int) -> str:
    """The estimate colour for the first layout, then a fixed cycle (skipping it)."""
    if i == 0:
        return style.estimate_color
    cycle = [c for c in _LAYOUT_CYCLE if c != style.estimate_color]
    return cycle[(i - 1) % len(cycle)]


def layout_marker(i: int) -> str:
    """Marker of the ``i``-th layout."""
    return LAYOUT_MARKERS[i % len(LAYOUT_MARKERS)]


def file_slugs(layouts: Iterable[str]) -> dict[str, str]:
    """A file-name-safe, unique slug per layout name (``[A-Za-z0-9_.-]``, others -> ``_``)."""
    out: dict[str, str] = {}
    used: set[str] = set()
    for lay in layouts:
        base = re.sub(r"[^A-Za-z0-9_.-]", "_", lay).strip(".") or "layout"
        slug, k = base, 2
        while slug.lower() in used:
            slug, k = f"{base}_{k}", k + 1
        used.add(slug.lower())
        out[lay] = slug
    return out
