"""Running a study's variants: serially, on a Dask ``LocalCluster``, or on a cluster.

The engine is Dask's (``dask.distributed``), not a home-made pool:

- default: a :class:`distributed.LocalCluster` of worker *processes*, one thread each,
  as many as the machine's cores (:data:`rotorid.study.variant.SINGLE_THREAD_ENV` keeps
  BLAS, OpenMP and numba at one thread per worker);
- ``scheduler="tcp://host:8786"``: an existing cluster (``dask scheduler`` and
  ``dask worker`` on other machines, or dask-jobqueue on SLURM/PBS), whose workers see
  the study folder at the same path (a shared file system) and have rotorid installed;
- ``workers=0``: in this process, one variant after the other (the reference for the
  bit-for-bit tests and the benchmark's baseline).

Each variant is one task (:func:`rotorid.study.variant.run_variant`) keyed by its config
digest. A worker that dies takes its running task with it; the scheduler reruns the task
on another worker (``distributed.scheduler.allowed-failures`` times, 3 by default, before
the variant is recorded as failed with ``KilledWorker``). A variant whose pipeline fails
returns its error, which is recorded; the study goes on.

Share the reference: variants whose config sections read by ``simulate-reference`` are
equal (a study of the filter's tuning, the layouts' estimates, ``user_model.
parameter_scale``) have the same reference simulation. It runs once per group, as its own
task in ``references/<key>/`` (:func:`rotorid.study.variant.run_shared_reference`), and
the group's variant tasks depend on it and hard-link its ``reference.h5`` into their
work directories, where the stage's cache finds it up to date.

Compile once: numba keeps compiled kernels in its on-disk cache (``__pycache__`` next to
the code, or ``NUMBA_CACHE_DIR``), which every process of the machine reads. When the
cache is cold the client compiles every kernel once (:func:`rotorid.study.variant.warm_up`
on a few time steps) *before* the workers start, so N workers never compile the same
kernels N times; each worker process then loads them from the cache on its first variant
(measured in ``docs/studies.md``). Every record counts the kernels compiled during its
variant (``numba_compilations``, 0 with a warm cache).
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rotorid.study.spec import Study, Variant
from rotorid.study.variant import (
    RECORD_VERSION,
    SINGLE_THREAD_ENV,
    WORKER_DASK_CONFIG,
    read_record,
    run_shared_reference,
    run_variant,
    warm_up,
)

#: Folder of the variants' work directories inside the study folder.
VARIANTS_DIR = "variants"
#: Folder of the references shared by groups of variants inside the study folder.
REFERENCES_DIR = "references"


@dataclass(frozen=True)
class EngineReport:
    """How the variants ran.

    Attributes
    ----------
    records : list of dict
        One record per variant, in study order (:func:`rotorid.study.variant.run_variant`).
    ran, skipped : int
        Variants run now / found finished from an earlier run.
    engine : str
        ``serial``, ``local:<n workers>`` or the scheduler's address.
    n_workers : int
    wall_seconds : float
        Wall time of the variants' execution (cluster start-up included), s.
    startup_seconds : float
        Time to start (or connect to) the cluster, s.
    compile_seconds : float
        The client's compile-once warm-up (0 when the numba cache was warm), s.
    """

    records: list[dict[str, Any]]
    ran: int
    skipped: int
    engine: str
    n_workers: int
    wall_seconds: float
    startup_seconds: float
    compile_seconds: float


def variant_dir(folder: Path, variant: Variant) -> Path:
    """The variant's work directory."""
    return folder / VARIANTS_DIR / variant.name


def finished(folder: Path, variant: Variant, layouts: list[str]) -> dict[str, Any] | None:
    """The record of a variant finished by an earlier run (status ok, same config digest
    and layouts), or None: a failed variant is run again, as ``make`` reruns a target."""
    rec = read_record(variant_dir(folder, variant))
    if rec is None or rec.get("status") != "ok" or rec.get("digest") != variant.digest:
        return None
    if sorted(rec.get("layouts", [])) != sorted(layouts):
        return None
    return rec


def _lost(variant: Variant, layouts: list[str], exc: BaseException) -> dict[str, Any]:
    """The record of a variant whose task never returned (its workers died)."""
    return {"record_version": RECORD_VERSION, "status": "failed",
            "error": f"{type(exc).__name__}: {exc}", "metrics": {}, "wall_seconds": float("nan"),
            "numba_compilations": 0, "worker": "", "values": variant.values,
            "digest": variant.digest, "layouts": layouts}


def _payload(study: Study, folder: Path, v: Variant) -> tuple[Any, ...]:
    return (v.config.model_dump(mode="json"), str(variant_dir(folder, v)), study.layouts,
            v.values, v.digest)


def reference_groups(variants: list[Variant]) -> dict[str, list[Variant]]:
    """Variants that share their reference, keyed by the reference stage's cache key.

    Two variants share it when every config section ``simulate-reference`` reads
    (:data:`rotorid.config.STAGE_READS`: rotor, blade, flight, aero, reference model,
    simulation, sensors, noise, ...) is equal, e.g. a study over filter tuning or
    ``user_model.parameter_scale``. Only groups of two or more are returned.
    """
    from rotorid.config import section_hash

    groups: dict[str, list[Variant]] = {}
    for v in variants:
        groups.setdefault(section_hash(v.config, "simulate-reference"), []).append(v)
    return {k: g for k, g in groups.items() if len(g) > 1}


def _needs_reference(folder: Path, v: Variant) -> bool:
    from rotorid.stages.reference import OUTPUT

    return not (variant_dir(folder, v) / OUTPUT).exists()


def shared_reference_dir(folder: Path, key: str) -> Path:
    """Work directory of the reference shared by the variants of cache key ``key``."""
    return folder / REFERENCES_DIR / key[:16]


def kernels_cached() -> bool:
    """Whether numba's on-disk cache already holds the pipeline's kernels."""
    from rotorid.cli import _kernels_cached

    return _kernels_cached()


def compile_once(study: Study) -> float:
    """Compile every kernel into numba's on-disk cache unless it is there; seconds spent."""
    if kernels_cached():
        return 0.0
    with tempfile.TemporaryDirectory(prefix="rotorid-warmup-") as tmp:
        return warm_up(study.variants[0].config.model_dump(mode="json"), tmp)["seconds"]


def usable_cores() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


@contextmanager
def _client(scheduler: str | None, workers: int) -> Iterator[tuple[Any, str, int]]:
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler, timeout="30s") as client:
            n = len(client.scheduler_info(n_workers=-1)["workers"])
            yield client, scheduler, n
        return
    n = workers or usable_cores()
    # pre-spawn-environ: set before the worker's interpreter starts (BLAS reads it at import).
    # The nannies pass this process's Dask config on to their workers.
    with dask.config.set({"distributed.nanny.pre-spawn-environ": SINGLE_THREAD_ENV,
                          **WORKER_DASK_CONFIG}), \
            LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                         dashboard_address=None, scheduler_kwargs={"dashboard": False},
                         env=SINGLE_THREAD_ENV,
                         silence_logs=40) as cluster, Client(cluster) as client:
        yield client, f"local:{n}", n


def run_variants(
    study: Study,
    folder: Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    on_progress: Callable[[int, int, int], None] | None = None,
) -> EngineReport:
    """Run every unfinished variant of ``study`` under ``folder``.

    Parameters
    ----------
    study : Study
    folder : Path
        The study folder (``variants/<name>/`` are made inside).
    scheduler : str, optional
        Address of a running Dask scheduler; default: a new LocalCluster.
    workers : int, optional
        LocalCluster workers (default: the machine's cores); 0 runs in this process.
    on_progress : callable, optional
        ``on_progress(done, running, failed)`` as variants start and finish.

    Returns
    -------
    EngineReport
    """
    folder.mkdir(parents=True, exist_ok=True)
    lays = study.layouts
    records: dict[int, dict[str, Any]] = {}
    todo: list[Variant] = []
    for v in study.variants:
        rec = finished(folder, v, lays)
        if rec is not None:
            records[v.index] = rec
        else:
            todo.append(v)
    skipped = len(records)
    progress = on_progress or (lambda done, running, failed: None)
    n_failed = 0
    progress(skipped, 0, 0)
    t0 = time.perf_counter()
    compile_s = startup = 0.0
    engine, n_workers = "serial", 1
    # one reference per group of variants that share it (the others link it)
    groups = reference_groups([v for v in todo if _needs_reference(folder, v)])
    group_of = {v.index: key for key, g in groups.items() for v in g}
    if todo and workers == 0 and scheduler is None:
        shared: dict[str, str | None] = {}
        for v in todo:
            progress(len(records), 1, n_failed)
            key = group_of.get(v.index)
            if key is not None and key not in shared:
                shared[key] = run_shared_reference(
                    v.config.model_dump(mode="json"), str(shared_reference_dir(folder, key)))
            records[v.index] = rec = run_variant(*_payload(study, folder, v),
                                                 shared.get(key) if key else None)
            n_failed += rec["status"] != "ok"
        progress(len(records), 0, n_failed)
    elif todo:
        compile_s = compile_once(study) if scheduler is None else 0.0
        t1 = time.perf_counter()
        with _client(scheduler, workers or 0) as (client, engine, n_workers):
            startup = time.perf_counter() - t1
            refs = {key: client.submit(run_shared_reference,
                                       g[0].config.model_dump(mode="json"),
                                       str(shared_reference_dir(folder, key)),
                                       key=f"rotorid-reference-{key[:16]}", pure=False)
                    for key, g in groups.items()}
            futures = {client.submit(run_variant, *_payload(study, folder, v),
                                     refs.get(group_of.get(v.index, "")),
                                     key=f"rotorid-variant-{v.name}", pure=False): v
                       for v in todo}
            pending = dict(futures)
            while pending:
                for fut in [f for f in pending if f.done()]:
                    v = pending.pop(fut)
                    try:
                        rec = fut.result()
                    except Exception as exc:  # noqa: BLE001 - KilledWorker, lost data
                        rec = _lost(v, lays, exc)
                    records[v.index] = rec
                    n_failed += rec["status"] != "ok"
                running = sum(len(keys) for keys in client.processing().values())
                progress(len(records), running, n_failed)
                if pending:
                    time.sleep(0.2)
    ordered = [records[v.index] for v in study.variants]
    return EngineReport(ordered, len(todo), skipped, engine, n_workers,
                        time.perf_counter() - t0, startup, compile_s)
