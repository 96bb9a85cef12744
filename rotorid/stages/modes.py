"""Stage ``modes``: natural frequencies, damping and mode shapes of both models against rotor
speed (the fan or Campbell diagram, issue 17).

The user model is linearised about its steady rotating state by
:func:`rotorid.multibody.modes.user_model_modes`, the Exudyn reference by its own
rotating-frame linearisation :func:`rotorid.reference.modes.reference_modes`; this stage
only sweeps the speeds and writes ``modes.h5``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rotorid.modal import MODE_FAMILIES, Modes
from rotorid.stages.base import StageContext, StageOutcome, run_cached
from rotorid.stages.coords import coord

#: 1: first layout (issue 17). 2: the optional ``reference_converged`` group
#: (``modes.reference_nodes``); the reference linearised with aerodynamics too.
SCHEMA_VERSION = 2
OUTPUT = "modes.h5"
#: The models, in the artefact's ``model`` order.
MODELS = ("reference", "user_model")
#: The reference at ``modes.reference_nodes`` beam nodes (present when that is set).
CONVERGED = "reference_converged"
_COMPONENTS = ("flap", "lag", "torsion", "axial")


@dataclass(frozen=True)
class ModeSweep:
    """Modes of both models at each speed and at the config's rotor speed.

    Attributes
    ----------
    rpm : ndarray, shape (n_speeds,), rpm
    sweep : dict of str to list of Modes
        Per model (:data:`MODELS`, and :data:`CONVERGED` when asked for), the modes at
        each speed.
    operating : dict of str to Modes
        Per model, at ``flight.rotor_speed_rpm``.
    operating_rpm : float
    """

    rpm: np.ndarray
    sweep: dict[str, list[Modes]]
    operating: dict[str, Modes]
    operating_rpm: float


def speeds(config: Any, override: tuple[float, float, int] | None = None) -> np.ndarray:
    """Rotor speeds of the fan diagram, rpm (``modes`` section or ``--rpm-range``)."""
    if override is not None:
        lo, hi, n = override
    else:
        m = config.modes
        lo = m.rpm_min
        hi = m.rpm_max if m.rpm_max is not None else 2.0 * config.flight.rotor_speed_rpm
        n = m.n_speeds
    return np.linspace(float(lo), float(hi), int(n))


def parse_rpm_range(text: str) -> tuple[float, float, int]:
    """``"0:120:13"`` -> ``(0.0, 120.0, 13)``.

    Raises
    ------
    ValueError
        Naming the value and the expected form.
    """
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ValueError(f"--rpm-range {text!r}: expected START:STOP:COUNT in rpm, e.g. "
                         "0:120:13") from None
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo < 0 or hi < lo or hi > 2000:
        raise ValueError(f"--rpm-range {text!r}: need 0 <= START <= STOP <= 2000 rpm")
    if not 1 <= n <= 200:
        raise ValueError(f"--rpm-range {text!r}: COUNT must be 1 to 200, not {n}")
    return lo, hi, n


def sweep_modes(problem: Any, rpm: Sequence[float], *, n_modes: int, gravity: bool,
                aerodynamics: bool, operating_rpm: float,
                reference_nodes: int | None = None) -> ModeSweep:
    """Modes of both models at every speed ``rpm`` and at ``operating_rpm``; with
    ``reference_nodes``, also of the reference at that many beam nodes (:data:`CONVERGED`)."""
    from rotorid.multibody.modes import user_model_modes
    from rotorid.reference.modes import reference_modes
    from rotorid.spec import user_aero

    aero = problem.aero if aerodynamics else None

    def both(r: float) -> dict[str, Modes]:
        om = float(r) * 2.0 * np.pi / 60.0
        out = {
            "reference": reference_modes(problem.rotor, problem.reference, gravity=gravity,
                                         aero=aero if om > 0 else None, omega=om,
                                         n_modes=n_modes),
            "user_model": user_model_modes(problem.rotor, problem.user_model, gravity=gravity,
                                           aero=(user_aero(aero, problem.user_model.parameter_scale)
                                                 if om > 0 and aero is not None else None),
                                           omega=om,
                                           n_modes=n_modes),
        }
        if reference_nodes is not None:
            out[CONVERGED] = reference_modes(problem.rotor, problem.reference, gravity=gravity,
                                             aero=aero if om > 0 else None, omega=om,
                                             n_modes=n_modes, nodes_per_blade=reference_nodes)
        return out

    per = [both(r) for r in rpm]
    models = (*MODELS, CONVERGED) if reference_nodes is not None else MODELS
    return ModeSweep(
        rpm=np.asarray(rpm, dtype=float),
        sweep={m: [p[m] for p in per] for m in models},
        operating=both(operating_rpm),
        operating_rpm=float(operating_rpm),
    )


def _pad(rows: list[np.ndarray], n: int, fill: float | complex) -> np.ndarray:
    """Stack per-speed arrays of up to ``n`` modes, padded with ``fill``: (n_speeds, n, ...)."""
    out = np.full((len(rows), n) + rows[0].shape[1:], fill,
                  dtype=complex if isinstance(fill, complex) else float)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r[:n]
    return out


def _model_tree(modes: list[Modes], n: int) -> dict[str, Any]:
    sm = ("rpm", "mode")
    lam = _pad([m.eigenvalues for m in modes], n, np.nan + 0j)
    lab = np.full((len(modes), n), "", dtype=object)
    for i, m in enumerate(modes):
        lab[i, : len(m.labels)] = m.labels[:n]
    return {
        "natural_frequency": (_pad([m.natural_hz for m in modes], n, np.nan), "Hz", sm,
                              {"long_name": "undamped natural frequency |lambda| / 2 pi"}),
        "damped_frequency": (_pad([m.damped_hz for m in modes], n, np.nan), "Hz", sm,
                             {"long_name": "Im(lambda) / 2 pi (0: real root)"}),
        "per_rev": (_pad([m.per_rev for m in modes], n, np.nan), "1", sm,
                    {"long_name": "natural frequency over the rotor speed"}),
        "damping_ratio": (_pad([m.damping_ratio for m in modes], n, np.nan), "1", sm),
        "eigenvalue_real": (lam.real, "1/s", sm, {"long_name": "Re(lambda)"}),
        "eigenvalue_imag": (lam.imag, "1/s", sm, {"long_name": "Im(lambda)"}),
        "content": (_pad([m.content for m in modes], n, np.nan), "1", (*sm, "family"),
                    {"long_name": "kinetic-energy share of each mode family"}),
        "label": (lab.astype(str), None, sm, {"long_name": "mode name (flap1, lag1, ...)"}),
        "steady_residual": (np.array([m.residual for m in modes]), "N", ("rpm",),
                            {"long_name": "largest residual of the steady rotating state"}),
    }


def _operating_tree(m: Modes, model: str, n: int) -> dict[str, Any]:
    st = f"station_{model}"
    k = min(n, len(m.labels))
    om = ("operating_mode",)
    return {
        st: coord(st, m.span, "m", f"radius of the {model} mode-shape stations"),
        "natural_frequency": (m.natural_hz[:k], "Hz", om),
        "damping_ratio": (m.damping_ratio[:k], "1", om),
        "per_rev": (m.per_rev[:k], "1", om),
        "label": (np.array(m.labels[:k], dtype=str), None, om),
        "shape": (m.shapes[:k], "1", (*om, st, "component"),
                  {"long_name": "mode shape: flap, lag (m), torsion (rad), axial (m), "
                                "hub axes, largest entry 1"}),
    }




def modes_datasets(res: ModeSweep, n_modes: int) -> dict[str, Any]:
    """The dataset tree of ``modes.h5``."""
    n = n_modes
    models = [m for m in (*MODELS, CONVERGED) if m in res.sweep]
    n_op = max(len(res.operating[m].labels) for m in models)
    tree: dict[str, Any] = {
        "rpm": coord("rpm", res.rpm, "1/min", "rotor speed"),
        "rotor_speed": (res.rpm * 2.0 * np.pi / 60.0, "rad/s", ("rpm",)),
        "mode": coord("mode", np.arange(1, n + 1, dtype=np.int64), "1",
                      "mode number, by natural frequency"),
        "operating_mode": coord("operating_mode", np.arange(1, min(n, n_op) + 1,
                                                            dtype=np.int64), "1",
                                "mode number at the config's rotor speed"),
        "family": coord("family", np.array(MODE_FAMILIES), None, "mode family"),
        "component": coord("component", np.array(_COMPONENTS), None,
                           "mode-shape component"),
    }
    for m in models:
        tree[m] = _model_tree(res.sweep[m], n)
        tree[m]["operating"] = _operating_tree(res.operating[m], m, n)
    return tree


def read_operating(path: Any) -> dict[str, dict[str, np.ndarray]]:
    """The config-speed modes of both models from ``modes.h5`` (verified).

    Returns ``{model: {"label", "natural_frequency", "damping_ratio", "per_rev"}}``, with
    :data:`CONVERGED` when the file has it.
    """
    from rotorid.artefacts import read_datasets

    keys = ("label", "natural_frequency", "damping_ratio", "per_rev")
    d = read_datasets(path, "modes", SCHEMA_VERSION)
    models = [m for m in (*MODELS, CONVERGED) if f"{m}/operating/label" in d]
    missing = [m for m in MODELS if m not in models]
    if missing:
        from rotorid.artefacts import ArtefactError

        raise ArtefactError(f"{path}: group {missing[0]!r} missing; rerun `rotorid modes "
                            "--force`")
    return {m: {k: d[f"{m}/operating/{k}"] for k in keys} for m in models}


def converged_column(op: dict[str, dict[str, np.ndarray]],
                     rows: Sequence[tuple]) -> list[tuple[float, float]] | None:
    """For the rows of :func:`operating_table`, ``(converged reference Hz, configured
    reference's difference from it %)``; None without :data:`CONVERGED`."""
    if CONVERGED not in op:
        return None
    c = op[CONVERGED]
    hz = {str(lab): float(f) for lab, f in zip(c["label"], c["natural_frequency"],
                                                strict=True)}
    out = []
    for row in rows:
        fc = hz.get(row[0], float("nan"))
        out.append((fc, 100.0 * (row[1] / fc - 1.0)))
    return out


def operating_table(op: dict[str, dict[str, np.ndarray]], n: int = 6
                    ) -> list[tuple[str, float, float, float, float, float, float]]:
    """The first ``n`` oscillating modes of the reference, matched by name in the user
    model: ``(label, ref Hz, ref per rev, user-model Hz, user-model damping, diff %,
    ref damping)``."""
    ref, um = op["reference"], op["user_model"]
    um_hz = {str(lab): float(f) for lab, f in zip(um["label"], um["natural_frequency"],
                                                   strict=True)}
    um_z = {str(lab): float(z) for lab, z in zip(um["label"], um["damping_ratio"],
                                                  strict=True)}
    rows = []
    for lab, f, pr, z in zip(ref["label"], ref["natural_frequency"], ref["per_rev"],
                             ref["damping_ratio"], strict=True):
        lab = str(lab)
        if "_od" in lab:
            continue
        fu = um_hz.get(lab, float("nan"))
        rows.append((lab, float(f), float(pr), fu, um_z.get(lab, float("nan")),
                     100.0 * (fu / float(f) - 1.0), float(z)))
        if len(rows) == n:
            break
    return rows


def modes_stage(ctx: StageContext,
                rpm_range: tuple[float, float, int] | None = None) -> StageOutcome:
    """Sweep the speeds (``modes`` section, or ``rpm_range`` = (start, stop, count) rpm) and
    write ``modes.h5``."""
    cfg = ctx.config
    if cfg.modes.aerodynamics and cfg.flight.advance_ratio > 0:
        from rotorid.config import ConfigError

        # forward flight has periodic coefficients (Floquet analysis): not a hover
        # eigenproblem; refused rather than silently linearised as hover
        raise ConfigError(ctx.config_path, [(
            "modes.aerodynamics", "true",
            f"the modal analysis linearises about a steady (hover) state; with "
            f"flight.advance_ratio = {cfg.flight.advance_ratio:g} the aerodynamic "
            "coefficients are periodic: set modes.aerodynamics: false (structural modes in "
            "vacuum) or advance_ratio: 0")])
    rpm = speeds(cfg, rpm_range)

    def compute():
        pb = ctx.problem
        m = cfg.modes
        res = sweep_modes(pb, rpm, n_modes=m.n_modes, gravity=m.gravity,
                          aerodynamics=m.aerodynamics,
                          operating_rpm=cfg.flight.rotor_speed_rpm,
                          reference_nodes=m.reference_nodes)
        attrs = {"operating_rpm": res.operating_rpm, "gravity": m.gravity,
                 "aerodynamics": m.aerodynamics,
                 "user_model_bodies": pb.user_model.bodies_per_blade,
                 "reference_nodes": pb.reference.nodes_per_blade}
        if m.reference_nodes is not None:
            attrs["reference_converged_nodes"] = m.reference_nodes
        return modes_datasets(res, m.n_modes), attrs

    ctx_eff = ctx
    if rpm_range is not None:
        # the speeds are part of what the stage read: an override enters the cache key
        lo, hi, n = rpm_range
        new = cfg.modes.model_copy(update={"rpm_min": lo, "rpm_max": hi, "n_speeds": n})
        ctx_eff = StageContext(config=cfg.model_copy(update={"modes": new}),
                               config_path=ctx.config_path, workdir=ctx.workdir,
                               force=ctx.force, quiet=ctx.quiet)
    return run_cached(ctx_eff, stage="modes", schema_version=SCHEMA_VERSION,
                      output=ctx.path(OUTPUT), inputs={}, compute=compute)
