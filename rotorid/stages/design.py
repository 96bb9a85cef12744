"""Stage ``design-sensors``: choose K sensors, verify them on Dask, write the layouts.

Reads a design file (:mod:`rotorid.study.design`), linearises the filter's model about its
steady hover state (:func:`rotorid.estimation.sensor_design.steady_hover_linearisation`),
chooses each size ``k`` greedily with a swap pass
(:func:`rotorid.estimation.sensor_design.greedy_design`; the sizes are designed in
increasing order, each search starting from the previous size's layout), scores the
compared base-config layouts with the same criterion where they are steady, then runs the
Monte Carlo check through the study engine (:func:`rotorid.study.run_study`). Writes, in
the design folder:

- ``layouts.yaml``: the designed ``sensors.layouts`` (paste into a config);
- ``design.json``: the candidates, the steady state, every size's layout, criterion,
  input standard deviations and search history, the compared layouts' criteria, and the
  Monte Carlo summary per layout (median and quartiles of the lift errors);
- ``verify.yaml`` and ``verify/``: the check as a study file of its own (``rotorid study
  --study verify.yaml`` reruns it) and its ``study.csv``, ``study.h5``, figures.

Files are written atomically (temporary file, then rename).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rotorid.config import parse_config, to_problem
from rotorid.progress import progress_bar
from rotorid.study.design import CANDIDATES, DesignConfig, layout_name, load_design, verify_study

LAYOUTS = "layouts.yaml"
RESULT = "design.json"
VERIFY_STUDY = "verify.yaml"
VERIFY_DIR = "verify"
#: Metrics summarised per layout from the Monte Carlo check (docs/metrics.md).
VERIFY_METRICS = ("lift_reconstructed_rel_error_pct", "lift_direct_rel_error_pct",
                  "nis_mean")


@dataclass(frozen=True)
class DesignOutcome:
    """What ``rotorid design-sensors`` prints: the JSON result and the files written."""

    result: dict[str, Any]
    paths: dict[str, Path]


class _PlainDumper(yaml.SafeDumper):
    """YAML without anchors and aliases (a layout repeated in full, as a user writes it)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def _yaml(data: Any) -> str:
    return yaml.dump(data, Dumper=_PlainDumper, sort_keys=False, default_flow_style=None)


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _sensor_specs(base, entries: list[dict[str, Any]]):
    data = base.model_dump(mode="json")
    data["sensors"]["layouts"][CANDIDATES] = entries
    return to_problem(parse_config(data, "candidates")).layout(CANDIDATES).sensors


def _compare_scores(design: DesignConfig, pb, inputs, criterion):
    """The criterion of each compared base-config layout (None where periodic)."""
    from rotorid.estimation.sensor_design import (
        _rotation_invariant,
        score_subset,
        steady_hover_linearisation,
    )

    out: dict[str, Any] = {}
    for name in (design.verify.compare if design.verify else []):
        sensors = pb.layout(name).sensors
        if not all(_rotation_invariant(s) for s in sensors):
            out[name] = {"criterion": None, "note": "fixed-frame x/y sensors: periodic, "
                                                    "no steady criterion"}
            continue
        lin = steady_hover_linearisation(pb, sensors, inputs)
        sc = score_subset(lin.system, range(len(sensors)), criterion)
        out[name] = {"criterion": sc.value, "detectable": sc.detectable,
                     "input_std_N": sc.input_std.tolist()}
    return out


def _summary(study, records, layouts: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for lay in layouts:
        row: dict[str, Any] = {}
        for m in VERIFY_METRICS:
            vals = np.array([float((r.get("metrics") or {}).get(m, {}).get(lay, math.nan))
                             for r in records if r["status"] == "ok"])
            vals = vals[np.isfinite(vals)]
            if vals.size:
                q25, med, q75 = np.percentile(vals, [25, 50, 75])
                row[m] = {"median": float(med), "q25": float(q25), "q75": float(q75),
                          "n": int(vals.size)}
        out[lay] = row
    out["_failed"] = sum(r["status"] != "ok" for r in records)
    return out


def design_sensors(design_file: Path, folder: Path, *, verify: bool = True,
                   workers: int | None = None, scheduler: str | None = None,
                   quiet: bool = False) -> DesignOutcome:
    """Run the design (see the module docstring).

    Raises
    ------
    DesignError
        An invalid design file (before anything runs or is written).
    """
    from rotorid.estimation.sensor_design import greedy_design, steady_hover_linearisation

    design, base_path, base, entries = load_design(design_file)
    pb = to_problem(base)
    sensors = _sensor_specs(base, entries)
    t0, c0 = time.perf_counter(), time.process_time()
    inputs = None if design.inputs_N is None else np.asarray(design.inputs_N, dtype=float)
    lin = steady_hover_linearisation(pb, sensors, inputs)
    sys = lin.system
    n_c = sys.n_candidates
    ks = sorted(design.k)
    # greedy adds from the previous size, plus one swap pass per size
    total, prev = 0, 0
    for k in ks:
        total += sum(n_c - j for j in range(prev, k)) + (1 + k * (n_c - k) if design.swap else 0)
        prev = k
    designs: dict[int, Any] = {}
    with progress_bar("candidate evaluations", total, quiet) as adv:
        done = [0]

        def tick() -> None:
            done[0] += 1
            adv(done[0])

        start: tuple[int, ...] = ()
        for k in ks:
            d = greedy_design(sys, k, criterion=design.criterion, swap=design.swap,
                              start=start, on_evaluation=tick)
            designs[k] = d
            start = d.subset
    search_s, search_cpu = time.perf_counter() - t0, time.process_time() - c0
    layouts = {layout_name(k): [entries[i] for i in designs[k].subset] for k in ks}
    result: dict[str, Any] = {
        "design_file": str(design_file),
        "base_config": str(base_path),
        "criterion": design.criterion,
        "criterion_units": ("ln(N^2) summed over the inputs" if design.criterion == "logdet"
                            else "N^2"),
        "swap": design.swap,
        "n_candidates": n_c,
        "candidates": [sys.names[i] for i in range(n_c)],
        "steady_state": {"inputs_N": lin.p.tolist(), "residual": lin.residual,
                         "azimuth_rad": lin.psi, "n_states": int(sys.F.shape[0])},
        "search_wall_seconds": search_s,
        "search_cpu_seconds": search_cpu,
        "designs": {
            layout_name(k): {
                "k": k, "criterion": d.score.value, "detectable": d.score.detectable,
                "input_std_N": d.score.input_std.tolist(), "evaluations": d.evaluations,
                "sensors": [sys.names[i] for i in d.subset],
                "history": [{"action": h.action, "criterion": h.score.value,
                             "detectable": h.score.detectable} for h in d.history],
            } for k, d in designs.items()},
        "compare": _compare_scores(design, pb, lin.p, design.criterion),
    }
    folder.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    head = (f"# rotorid design-sensors {design_file.name}: criterion {design.criterion} of "
            "the inputs' steady covariance\n# paste under a config's sensors.layouts\n")
    for k in ks:
        head += (f"#   {layout_name(k)}: {design.criterion} = {designs[k].score.value:.6g}"
                 f"{'' if designs[k].score.detectable else ' (undetectable)'}\n")
    _write_atomic(folder / LAYOUTS, head + _yaml({"sensors": {"layouts": layouts}}))
    paths["layouts"] = folder / LAYOUTS
    if verify and design.verify is not None:
        from rotorid.study import run_study

        study_path = folder / VERIFY_STUDY
        study = verify_study(design, base_path, base, layouts, study_path)
        _write_atomic(study_path, "# the Monte Carlo check of rotorid design-sensors "
                      f"{design_file.name} (rotorid study --study {VERIFY_STUDY})\n"
                      + _yaml(study.spec.model_dump(mode="json", exclude_none=True)))
        rep, spaths = run_study(study, folder / VERIFY_DIR, scheduler=scheduler,
                                workers=workers, quiet=quiet)
        result["verify"] = {"draws": design.verify.draws, "engine": rep.engine,
                            "wall_seconds": rep.wall_seconds,
                            "layouts": _summary(study, rep.records, study.layouts)}
        paths.update({"verify_study": study_path, "verify_csv": spaths["csv"],
                      "verify_h5": spaths["h5"]})
    _write_atomic(folder / RESULT, json.dumps(result, indent=1) + "\n")
    paths["result"] = folder / RESULT
    return DesignOutcome(result, paths)
