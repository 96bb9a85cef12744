"""One variant on a worker: the existing pipeline (:func:`rotorid.api.run`) in its own
work directory, and the record of what happened (``variant.json``).

:func:`run_variant` is what the Dask workers execute (it is also the serial engine's
loop body): it runs every stage through :func:`rotorid.api.run`, the same code as
``rotorid run``, reads the report's ``metrics.json`` and writes ``variant.json``
atomically. A variant that fails (an invalid combination found by a stage, a diverging
filter, a Newton failure, any other error) returns and records its error; it never
raises, so the study goes on. A worker that dies mid-variant leaves no ``variant.json``:
the scheduler runs the variant again elsewhere (its stages' caches keep what finished).
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

#: The record a variant leaves in its work directory.
RECORD = "variant.json"
#: Version of the record's layout (a record of another version is rerun).
RECORD_VERSION = 1

#: Environment every worker gets: one thread per process for BLAS, OpenMP and numba
#: (the parallelism is the variants'; nested threads would oversubscribe the cores).
SINGLE_THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
    "ROTORID_THREADS": "1",
}

#: Dask settings of the LocalCluster's workers: no statistical profiler sampling every
#: thread's stack every 10 ms (a variant is one long task). On a cluster of your own:
#: ``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False dask worker ...``.
WORKER_DASK_CONFIG = {"distributed.worker.profile.enabled": False}


@contextmanager
def single_threaded() -> Iterator[None]:
    """One thread for BLAS/OpenMP (threadpoolctl) and the filter's blade threads
    (``ROTORID_THREADS``) for the block; the environment is restored after it."""
    from threadpoolctl import threadpool_limits

    before = os.environ.get("ROTORID_THREADS")
    os.environ["ROTORID_THREADS"] = "1"
    try:
        with threadpool_limits(1):
            yield
    finally:
        if before is None:
            os.environ.pop("ROTORID_THREADS", None)
        else:
            os.environ["ROTORID_THREADS"] = before


def numba_compilations() -> int:
    """Kernels numba compiled in this process so far (its on-disk cache's misses).

    Counted over the numba dispatchers of the loaded ``rotorid`` modules: a load from
    the on-disk cache is a hit and does not count.
    """
    try:
        from numba.core.registry import CPUDispatcher
    except ImportError:  # pragma: no cover - numba is a dependency
        return 0
    seen: set[int] = set()
    misses = 0
    for name, mod in list(sys.modules.items()):
        if not name.startswith("rotorid") or mod is None:
            continue
        for obj in list(vars(mod).values()):
            if isinstance(obj, CPUDispatcher) and id(obj) not in seen:
                seen.add(id(obj))
                misses += sum(obj.stats.cache_misses.values())
    return misses


def read_record(workdir: str | Path) -> dict[str, Any] | None:
    """The ``variant.json`` of a work directory, or None if absent/unreadable/outdated."""
    p = Path(workdir) / RECORD
    try:
        rec = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("record_version") != RECORD_VERSION:
        return None
    return rec


def _write_record(workdir: Path, record: dict[str, Any]) -> None:
    tmp = workdir / f".{RECORD}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    os.replace(tmp, workdir / RECORD)


#: Variants this process has run (the first one also loads the code and the kernels).
_RUN_HERE = [0]


def run_shared_reference(config: dict[str, Any], workdir: str) -> str | None:
    """Simulate the reference of a group of variants once, in ``workdir``.

    Variants whose config sections read by ``simulate-reference``
    (:data:`rotorid.config.STAGE_READS`) are equal have the same reference: the engine
    runs it once here and every variant of the group links it into its own work directory
    (:func:`link_reference`), where the stage's cache finds it up to date.

    Returns
    -------
    str or None
        The path of ``reference.h5``, or None if the simulation failed (each variant then
        runs its own reference, and records its own error).
    """
    from rotorid import api
    from rotorid.stages.reference import OUTPUT

    wd = Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    try:
        with single_threaded():
            api.run(config, wd, stages=["simulate-reference"], quiet=True)
    except Exception:  # noqa: BLE001 - the variants rerun it and record their errors
        return None
    ref = wd / OUTPUT
    return str(ref) if ref.is_file() else None


def link_reference(shared: str | Path, workdir: Path) -> bool:
    """Put the shared ``reference.h5`` into a variant's work directory (hard link, or a
    copy across file systems), unless the directory already holds one.

    The reference stage replaces its artefact atomically (a new file), so a variant that
    reruns it never writes into the shared file.

    Returns
    -------
    bool
        True if the shared reference was linked or copied.
    """
    import shutil

    from rotorid.stages.reference import OUTPUT

    dest = workdir / OUTPUT
    if dest.exists() or not Path(shared).is_file():
        return False
    tmp = workdir / f".{OUTPUT}.{os.getpid()}.link"
    tmp.unlink(missing_ok=True)
    try:
        os.link(shared, tmp)
    except OSError:
        shutil.copyfile(shared, tmp)
    os.replace(tmp, dest)
    return True


def run_variant(config: dict[str, Any], workdir: str, layouts: list[str],
                values: dict[str, Any], digest: str,
                shared_reference: str | None = None) -> dict[str, Any]:
    """Run every stage of one variant in ``workdir``; write and return its record.

    Parameters
    ----------
    config : dict
        The variant's validated config as JSON data (validated again here: a worker on
        another machine trusts nothing it is sent).
    workdir : str
        The variant's work directory (shared file system on a multi-machine cluster).
    layouts : list of str
        Layouts to estimate.
    values : dict
        The varied ``{dotted path: value}`` (stored in the record).
    digest : str
        The config's digest (:func:`rotorid.study.spec.config_digest`).
    shared_reference : str, optional
        ``reference.h5`` of the variant's group (:func:`run_shared_reference`), linked
        into ``workdir`` before the stages run (the cache then reuses it).

    Returns
    -------
    dict
        ``status`` ("ok" or "failed"), ``error`` (None or ``"Type: message"``),
        ``metrics`` (``metrics.json``, empty on failure), ``wall_seconds``,
        ``cpu_seconds`` (this process's CPU time, all threads), ``started``
        and ``finished`` (epoch seconds),
        ``numba_compilations`` (kernels compiled during the variant, not loaded from the
        cache), ``worker`` (host and PID), ``process_variant`` (1 for the first variant
        this process ran: it also paid for the imports and the kernels' cache load),
        ``values``, ``digest``, ``layouts``, ``reference_shared`` (True if the
        reference came from the group's shared run).
    """
    from rotorid import api

    wd = Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    _RUN_HERE[0] += 1
    (wd / "error.txt").unlink(missing_ok=True)  # of an earlier failed attempt
    compiled0 = numba_compilations()
    started = time.time()
    t0, cpu0 = time.perf_counter(), time.process_time()
    status, error, metrics = "ok", None, {}
    shared = bool(shared_reference) and link_reference(shared_reference, wd)
    try:
        with single_threaded():
            out = api.run(config, wd, layouts=layouts, quiet=True)
        metrics = out["report"].metrics
    except Exception as exc:  # noqa: BLE001 - any failure is the variant's result
        status = "failed"
        error = f"{type(exc).__name__}: {exc}"
        tb = traceback.format_exc(limit=8)
        (wd / "error.txt").write_text(tb, encoding="utf-8")
    record = {
        "record_version": RECORD_VERSION,
        "status": status,
        "error": error,
        "metrics": metrics,
        "wall_seconds": time.perf_counter() - t0,
        "cpu_seconds": time.process_time() - cpu0,
        "started": started,
        "finished": time.time(),
        "numba_compilations": numba_compilations() - compiled0,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "process_variant": _RUN_HERE[0],
        "values": values,
        "digest": digest,
        "layouts": list(layouts),
        "reference_shared": shared,
    }
    _write_record(wd, record)
    return record


def warm_up(config: dict[str, Any], workdir: str) -> dict[str, float]:
    """Compile (or load from numba's on-disk cache) every kernel the pipeline calls.

    Runs every stage but the report on ``config`` cut to a few time steps, in ``workdir``
    (a scratch folder). The kernels are specialised on the same types as in the real
    runs, so later variants in this process neither compile nor load anything.

    Returns
    -------
    dict
        ``seconds`` (wall time) and ``compilations`` (kernels compiled, not loaded).
    """
    from rotorid import api

    tiny = json.loads(json.dumps(config))
    sim = tiny["simulation"]
    sim.update({"duration": 4 * sim["dt"], "gravity_ramp": sim["dt"], "aero_ramp": sim["dt"]})
    c0, t0 = numba_compilations(), time.perf_counter()
    with single_threaded():
        api.run(tiny, workdir, stages=api.STAGES[:-1], quiet=True, force=True)
    return {"seconds": time.perf_counter() - t0, "compilations": numba_compilations() - c0}
