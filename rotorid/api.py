"""The Python API: run stages and load their results without the command line.

``run`` calls the same stage functions as ``rotorid <stage>`` (one pipeline, two front
ends); ``load`` reads a work directory's artefacts as labelled data: one
:class:`xarray.DataTree` per artefact (named dimensions, coordinates and units, see
``docs/artefacts.md``), or plain numpy arrays with ``as_dict=True`` when xarray is not
installed. Example: ``docs/examples/load_results.py``.

>>> import rotorid
>>> rotorid.api.run("configs/smoke.yaml", "runs/smoke")          # doctest: +SKIP
>>> res = rotorid.load("runs/smoke")                              # doctest: +SKIP
>>> res.lifts["table3"]["steady/lift"].sel(station=5.0, method="nearest")  # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from rotorid.artefacts import ArtefactError, read_datasets, read_provenance, workdir_lock
from rotorid.config import Config, load_config, parse_config, resolve_config, to_problem

if TYPE_CHECKING:
    from rotorid.stages.base import StageContext

#: Stages in pipeline order, as the command line names them.
STAGES = ("simulate-reference", "simulate-user-model", "estimate", "reconstruct-lift", "modes",
          "report")

#: Where ``run`` writes a config given as an object rather than a file (the report embeds it).
CONFIG_FILE = "rotorid_config.yaml"


def run(
    config: str | Path | Config | Mapping[str, Any],
    workdir: str | Path,
    stages: Sequence[str] | None = None,
    layouts: Sequence[str] | None = None,
    *,
    force: bool = False,
    quiet: bool = True,
    measurements: str | Path | None = None,
    jobs: int | None = 1,
) -> dict[str, Any]:
    """Run pipeline stages from Python, with the command line's caching and checks.

    Parameters
    ----------
    config : path of a YAML config (or a shipped config's name, ``"paper"``), a validated
        :class:`rotorid.config.Config`, or a plain mapping (validated here). A config object is also written to
        ``<workdir>/rotorid_config.yaml`` (the report embeds the config file's text).
    workdir : work directory of the artefacts (created if missing).
    stages : any of :data:`STAGES`, run in pipeline order; default: all of them (what
        ``rotorid run`` does).
    layouts : sensor layouts for ``estimate`` and ``reconstruct-lift`` (and the report);
        default: every layout of the config.
    force : rerun stages even if their artefact is up to date.
    quiet : no progress bars or status lines.
    measurements : a measurement file for ``estimate`` instead of ``reference.h5``
        (``rotorid estimate --measurements``).
    jobs : worker processes for the independent parts (the reference's two load cases,
        the layouts' estimate and reconstruct-lift), ``None`` for the usable cores (what
        ``rotorid run`` does); 1 runs everything in this process. Above 1 a script needs
        the ``if __name__ == "__main__":`` guard (:mod:`rotorid.parallel`).

    Returns
    -------
    dict
        ``{"simulate-reference": StageOutcome, "estimate[table2]": StageOutcome, ...,
        "report": ReportResult}`` for the stages run, in order.

    Raises
    ------
    ValueError
        For an unknown stage name.
    rotorid.config.ConfigError, rotorid.artefacts.ArtefactError, KeyError
        As the command line (an invalid config, a missing or outdated input artefact, an
        unknown layout), before the failing stage writes anything;
        :class:`rotorid.artefacts.WorkdirBusy` if another rotorid holds the work
        directory for more than 10 s.
    """
    from rotorid.stages.base import StageContext

    wanted = list(STAGES if stages is None else stages)
    unknown = [s for s in wanted if s not in STAGES]
    if unknown:
        raise ValueError(f"unknown stage {unknown[0]!r}; stages are {', '.join(STAGES)}")
    workdir = Path(workdir)
    if isinstance(config, (str, Path)):
        cfg_path = resolve_config(config)  # a file, or a shipped config's name ("paper")
        cfg = load_config(cfg_path)
    else:
        cfg = config if isinstance(config, Config) else parse_config(dict(config), "<mapping>")
        workdir.mkdir(parents=True, exist_ok=True)
        cfg_path = workdir / CONFIG_FILE
        cfg_path.write_text(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False),
                            encoding="utf-8")
    to_problem(cfg)  # resolves referenced files (polar) before anything runs
    ctx = StageContext(config=cfg, config_path=cfg_path, workdir=workdir, force=force,
                       quiet=quiet, jobs=jobs)
    with workdir_lock(workdir):  # one writer per work directory, as the command line
        return run_stages(ctx, wanted, layouts, measurements)


def run_stages(
    ctx: StageContext,
    stages: Sequence[str] = STAGES,
    layouts: Sequence[str] | None = None,
    measurements: str | Path | None = None,
) -> dict[str, Any]:
    """Run ``stages`` (pipeline order) in a :class:`rotorid.stages.base.StageContext`.

    The one definition of the pipeline's order, shared by :func:`run` and ``rotorid run``;
    the arguments and the returned dict are :func:`run`'s.
    """
    from rotorid.stages.reference import simulate_reference_stage
    from rotorid.stages.report import report_stage
    from rotorid.stages.user_model import simulate_user_model_stage

    lays = list(layouts) if layouts is not None else [lay.name for lay in ctx.problem.layouts]
    for lay in lays:
        ctx.problem.layout(lay)  # KeyError naming the known layouts, before any stage runs
    own = Path(measurements) if measurements is not None else None
    out: dict[str, Any] = {}
    if "simulate-reference" in stages:
        out["simulate-reference"] = simulate_reference_stage(ctx)
    if "simulate-user-model" in stages:
        out["simulate-user-model"] = simulate_user_model_stage(ctx)
    chain = [s for s in ("estimate", "reconstruct-lift") if s in stages]
    if chain:
        out.update(_layout_stages(ctx, lays, chain, own))
    if "modes" in stages:
        from rotorid.stages.modes import modes_stage

        out["modes"] = modes_stage(ctx)
    if "report" in stages:
        out["report"] = report_stage(ctx, lays)
    return out


def layout_chain(ctx: StageContext, layout: str, chain: Sequence[str],
                 measurements: Path | None) -> dict[str, Any]:
    """``estimate`` then ``reconstruct-lift`` (those in ``chain``) of one layout.

    Module level: a worker process of :func:`_layout_stages` runs it.
    """
    from rotorid.stages.estimate import estimate_stage
    from rotorid.stages.lift import reconstruct_lift_stage

    out: dict[str, Any] = {}
    if "estimate" in chain:
        out[f"estimate[{layout}]"] = estimate_stage(ctx, layout, measurements)
    if "reconstruct-lift" in chain:
        out[f"reconstruct-lift[{layout}]"] = reconstruct_lift_stage(ctx, layout)
    return out


def _layout_stages(ctx: StageContext, lays: Sequence[str], chain: Sequence[str],
                   measurements: Path | None) -> dict[str, Any]:
    """The per-layout stages of every layout: layout by layout in this process, or, with
    ``ctx.jobs`` above 1 and several layouts, the layouts spread over worker processes
    (:func:`rotorid.parallel.worth_processes`; each layout's stages are independent of the others' and
    deterministic, so the artefacts are those of the serial run).

    The returned dict is in layout order either way. The first failing layout (in layout
    order) raises its error once the layouts already running have finished; the queued
    ones do not start (every stage writes atomically, so no artefact is half written).
    """
    from rotorid.parallel import portable, process_pool, resolve_jobs, unwrap, worth_processes

    workers = worth_processes(ctx.jobs, ctx.problem.simulation.n_steps, len(lays))
    if workers < 2:
        out: dict[str, Any] = {}
        for lay in lays:
            out.update(layout_chain(ctx, lay, chain, measurements))
        return out
    ctx.say(f"{' + '.join(chain)} of {len(lays)} layouts on {workers} worker processes")
    # one filter thread per blade in a worker when the cores outnumber the workers
    threads = max(1, resolve_jobs(ctx.jobs) // workers)
    out = {}
    with process_pool(workers, threads) as pool:
        futures = [pool.submit(portable, layout_chain, ctx, lay, chain, measurements)
                   for lay in lays]
        for future in futures:
            ok, value = future.result()
            if not ok:  # as the serial loop: no layout starts after a failed one
                pool.shutdown(wait=True, cancel_futures=True)
            out.update(unwrap((ok, value)))
    return out


@dataclass(frozen=True)
class Results:
    """The artefacts of one work directory, as labelled data.

    Each value is an :class:`xarray.DataTree` (one node per HDF5 group: ``tree["aero"]``,
    ``tree["aero/lift"]``; coordinates are inherited by the groups below), or with
    ``load(..., as_dict=True)`` a ``dict`` of slash paths to numpy arrays plus ``"attrs"``
    (the root attributes). ``None`` / empty where the artefact is absent (a measurement run
    has no reference).

    Attributes
    ----------
    workdir : Path
    reference : ``reference.h5`` (``rotorid simulate-reference``)
    user_model : ``user_model.h5`` (``rotorid simulate-user-model``)
    estimates : dict of layout to ``estimate_<layout>.h5``
    lifts : dict of layout to ``lift_<layout>.h5``
    """

    workdir: Path
    reference: Any = None
    user_model: Any = None
    estimates: dict[str, Any] = field(default_factory=dict)
    lifts: dict[str, Any] = field(default_factory=dict)

    @property
    def layouts(self) -> tuple[str, ...]:
        """Layouts with an estimate, sorted."""
        return tuple(sorted(self.estimates))


_XARRAY_MISSING = (
    "rotorid.load returns xarray data and needs xarray and h5netcdf: "
    "pip install 'rotorid[xarray]' (or pass as_dict=True for plain numpy arrays)"
)


def _open_tree(path: Path, lazy: bool) -> Any:
    try:
        import h5netcdf  # noqa: F401  (the engine xarray opens the artefacts with)
        import xarray as xr
    except ImportError as exc:
        raise ImportError(f"{_XARRAY_MISSING} ({exc})") from None
    if not hasattr(xr, "open_datatree"):
        raise ImportError(f"{_XARRAY_MISSING}; xarray {xr.__version__} has no open_datatree "
                          "(needs xarray >= 2024.10)")
    if lazy:
        return xr.open_datatree(path, engine="h5netcdf")
    with xr.open_datatree(path, engine="h5netcdf") as tree:
        return tree.load()


def _open_dict(path: Path, stage: str, schema: int, layout: str | None) -> dict[str, Any]:
    out: dict[str, Any] = dict(read_datasets(path, stage, schema, layout=layout))
    prov = read_provenance(path, stage, schema, layout)
    out["attrs"] = {"stage": prov.stage, "rotorid_version": prov.version,
                    "schema_version": prov.schema_version, "extra": prov.extra}
    return out


def load(workdir: str | Path, *, as_dict: bool = False, lazy: bool = False) -> Results:
    """Load every artefact of ``workdir`` as labelled data.

    Parameters
    ----------
    workdir : a work directory made by ``rotorid run`` or :func:`run`.
    as_dict : plain ``{slash/path: ndarray}`` dicts instead of xarray DataTrees (no
        optional dependency needed).
    lazy : keep the files open and read values only when used (for records longer than
        memory); close each tree with ``tree.close()`` when done. Default: everything is
        read into memory and the files are closed.

    Returns
    -------
    Results

    Raises
    ------
    ImportError
        If xarray or h5netcdf is missing (naming the extra to install), unless
        ``as_dict``.
    rotorid.artefacts.ArtefactError
        For an incomplete, foreign or outdated artefact (naming the file and the command
        that remakes it), or a work directory with no artefact at all.
    """
    from rotorid.stages.estimate import SCHEMA_VERSION as EST
    from rotorid.stages.lift import SCHEMA_VERSION as LIFT
    from rotorid.stages.reference import OUTPUT as REF_FILE
    from rotorid.stages.reference import SCHEMA_VERSION as REF
    from rotorid.stages.user_model import OUTPUT as UM_FILE
    from rotorid.stages.user_model import SCHEMA_VERSION as UM

    workdir = Path(workdir)

    def one(path: Path, stage: str, schema: int, layout: str | None = None) -> Any:
        if not path.exists():
            return None
        read_provenance(path, stage, schema, layout)  # complete, of this stage and schema
        return _open_dict(path, stage, schema, layout) if as_dict else _open_tree(path, lazy)

    def layouts(prefix: str) -> list[str]:
        return sorted(p.name.removeprefix(prefix).removesuffix(".h5")
                      for p in workdir.glob(f"{prefix}*.h5"))

    res = Results(
        workdir=workdir,
        reference=one(workdir / REF_FILE, "simulate-reference", REF),
        user_model=one(workdir / UM_FILE, "simulate-user-model", UM),
        estimates={lay: one(workdir / f"estimate_{lay}.h5", "estimate", EST, lay)
                   for lay in layouts("estimate_")},
        lifts={lay: one(workdir / f"lift_{lay}.h5", "reconstruct-lift", LIFT, lay)
               for lay in layouts("lift_")},
    )
    if res.reference is None and res.user_model is None and not res.estimates and not res.lifts:
        raise ArtefactError(f"{workdir}: no rotorid artefact (*.h5); make them with "
                            "`rotorid run` or rotorid.api.run")
    return res
