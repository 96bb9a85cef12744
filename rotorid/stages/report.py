"""Stage ``report``: figures, ``metrics.json`` and ``index.html`` from the artefacts.

The report is the one place where estimates meet the reference truth. It is cheap and
always rebuilt; it never reruns a solver. Before anything is read it checks the
provenance chain of the work directory (:func:`check_report_provenance`): every artefact
was made from this config's values of the sections its stage reads, each lift from the
estimate present and each estimate from the reference present. Layouts are reported in
the config's order (the first two play the seed's Table 2 and Table 3 figures), then any
other estimate present.
"""

from __future__ import annotations

import time
from pathlib import Path

from rotorid import artefacts
from rotorid.progress import markup
from rotorid.report.build import ReportResult, build_report
from rotorid.report.figures import ReportStyle
from rotorid.report.inputs import discover_layouts
from rotorid.report.planform import planform_from_rotor
from rotorid.stages import estimate, lift, modes, reference, user_model
from rotorid.stages.base import StageContext, check_sections

REPORT_DIR = "report"


def _layout_order(ctx: StageContext) -> list[str]:
    found = set(discover_layouts(ctx.workdir))
    ordered = [lay.name for lay in ctx.problem.layouts if lay.name in found]
    return ordered + sorted(found - set(ordered))


def check_report_provenance(ctx: StageContext, layouts: list[str] | None = None) -> None:
    """Refuse to report artefacts of another config, or a lift older than its estimate.

    Checks every artefact the report would read that is present (a missing one is the
    report's own error): its config sections against ``ctx.config`` for what its stage
    reads; ``lift_<layout>.h5`` made from the ``estimate_<layout>.h5`` present;
    ``estimate_<layout>.h5`` made from the ``reference.h5`` present (when it was made
    from one).

    Raises
    ------
    ProvenanceError
        One line naming the artefact, the differing fields or the stale link, and the
        command that brings it up to date.
    """
    wd = ctx.workdir
    lays = list(layouts) if layouts else list(discover_layouts(wd))
    known = set(ctx.config.sensors.layouts)
    for lay in lays:
        if lay not in known:
            raise artefacts.ProvenanceError(
                f"{estimate.estimate_output(ctx, lay).name}: layout {lay!r} is not in "
                f"{ctx.config_path} (it has {', '.join(sorted(known))}); remove "
                f"estimate_{lay}.h5 and lift_{lay}.h5 from {wd}, or report with the config "
                "that defines it"
            )
    fix = f"`rotorid run --config {ctx.config_path}` brings every stage up to date"
    files: list[tuple[Path, str, int, str | None]] = [
        (wd / reference.OUTPUT, "simulate-reference", reference.SCHEMA_VERSION, None),
        (wd / user_model.OUTPUT, "simulate-user-model", user_model.SCHEMA_VERSION, None),
        (wd / modes.OUTPUT, "modes", modes.SCHEMA_VERSION, None)]
    for lay in lays:
        files += [(estimate.estimate_output(ctx, lay), "estimate", estimate.SCHEMA_VERSION, lay),
                  (lift.lift_output(ctx, lay), "reconstruct-lift", lift.SCHEMA_VERSION, lay)]
    provs: dict[Path, artefacts.Provenance] = {}
    for path, stage, schema, of_layout in files:
        if not path.exists():
            continue
        prov = provs[path] = artefacts.read_provenance(path, stage, schema, layout=of_layout)
        check_sections(ctx, stage, path, prov, layout=of_layout,
                       remedy=f"{fix}, or report with the config {path.name} was made with")
    from_csv = [("measurements" in provs[p].input_hashes) for p in provs
                if provs[p].stage == "estimate"]
    if any(from_csv) and not all(from_csv):
        return  # mixed sources: the report itself refuses them, with the reason
    ref = wd / reference.OUTPUT
    for lay in lays:
        ep, lp = estimate.estimate_output(ctx, lay), lift.lift_output(ctx, lay)
        if lp in provs and ep.exists():
            if provs[lp].input_hashes.get("estimate") != artefacts.file_sha256(ep):
                raise artefacts.ProvenanceError(
                    f"{lp.name} was reconstructed from another {ep.name} than the one "
                    f"present (the estimate was rerun since); rerun `rotorid reconstruct-lift "
                    f"--layout {lay}` or {fix}"
                )
        made_from = provs[ep].input_hashes.get("reference") if ep in provs else None
        if made_from is not None and ref.exists() and made_from != artefacts.file_sha256(ref):
            raise artefacts.ProvenanceError(
                f"{ep.name} was estimated from another {ref.name} than the one present "
                f"(the reference was rerun since); rerun `rotorid estimate --layout {lay}` "
                f"or {fix}"
            )


def report_stage(ctx: StageContext, layouts: list[str] | None = None) -> ReportResult:
    """Build ``<workdir>/report/`` (atomically replacing the previous one).

    The provenance chain is checked first (:func:`check_report_provenance`).
    """
    from rotorid.parallel import worth_processes

    t0 = time.perf_counter()
    check_report_provenance(ctx, layouts)
    config_yaml = Path(ctx.config_path).read_text(encoding="utf-8")
    res = build_report(
        ctx.workdir,
        ctx.path(REPORT_DIR),
        config_yaml,
        ReportStyle(**ctx.config.report.model_dump(exclude={"figures"})),
        omega=ctx.problem.rotor.omega,
        layouts=layouts or _layout_order(ctx),
        planform=planform_from_rotor(ctx.problem.rotor),
        figures=ctx.config.report.figures,
        # the figures written on worker processes in a long run (rotorid.parallel)
        workers=worth_processes(ctx.jobs, ctx.problem.simulation.n_steps, 64),
    )
    ctx.say(markup("[green]✓[/] report: {} ({} figures) in {:.1f} s", res.index,
                   len(res.figures), time.perf_counter() - t0))
    return res
