"""Independent pieces of a run on the machine's cores, in worker processes.

``rotorid run`` has work that does not depend on itself: the reference's gravity and
aerodynamic load cases, and the estimate + lift reconstruction of each sensor layout.
:func:`process_pool` runs such pieces in real processes (Exudyn and the numba kernels
hold the GIL for long stretches, so threads would not help), started with ``spawn`` so
that no lock or thread state of the parent (numba's, Exudyn's, h5py's) is inherited.

Workers ignore SIGINT: Ctrl-C reaches the parent, whose stage stops at its own safe point
(:mod:`rotorid.interrupt`) and whose ``with`` block terminates the workers, so no worker
outlives its run or half-writes an artefact (each stage writes atomically anyway). A
worker's exception is raised in the parent by ``Future.result()``.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any

__all__ = ["MIN_STEPS", "worth_processes", "usable_cores", "resolve_jobs", "process_pool", "portable", "unwrap", "render_figure"]


#: Steps below which a piece of work (a load case, a layout's estimate) costs less than
#: starting a worker process for it (~2 s: the interpreter, the imports, numba's cache).
MIN_STEPS = 4000


def worth_processes(jobs: int | None, n_steps: int, pieces: int) -> int:
    """Worker processes for ``pieces`` independent pieces of ``n_steps`` time steps each:
    ``min(jobs, pieces)``, or 1 (this process) below :data:`MIN_STEPS` steps."""
    if n_steps < MIN_STEPS:
        return 1
    return max(1, min(resolve_jobs(jobs), pieces))


def usable_cores() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def resolve_jobs(jobs: int | None) -> int:
    """Worker processes for ``jobs`` (None: the usable cores); at least 1."""
    return max(1, usable_cores() if jobs is None else int(jobs))


def _worker_init(threads: int) -> None:
    from rotorid.progress import NO_BARS_ENV

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    # the parallelism is the workers': the filter's per-blade threads share the cores
    os.environ["ROTORID_THREADS"] = str(threads)
    os.environ[NO_BARS_ENV] = "1"


def portable(fn: Callable[..., Any], *args: Any) -> tuple[bool, Any]:
    """``(True, fn(*args))``, or ``(False, exception)`` with an exception that survives the
    trip to the parent (pickled and back); one that does not becomes a RuntimeError with
    its message, so the parent still prints it and exits non-zero."""
    try:
        return True, fn(*args)
    except Exception as err:  # noqa: BLE001 - re-raised in the parent
        try:
            pickle.loads(pickle.dumps(err))
        except Exception:  # noqa: BLE001
            err = RuntimeError(f"{type(err).__name__}: {err}")
        return False, err


def unwrap(outcome: tuple[bool, Any]) -> Any:
    """The value of :func:`portable`'s ``outcome``, or its exception raised here."""
    ok, value = outcome
    if not ok:
        raise value
    return value


@contextmanager
def process_pool(workers: int, threads_per_worker: int = 1) -> Iterator[Any]:
    """A pool of ``workers`` spawned processes, its workers ended on leaving the block.

    Parameters
    ----------
    workers : int
        Number of worker processes (>= 1).
    threads_per_worker : int
        ``ROTORID_THREADS`` in each worker (the filter's per-blade threads).

    Yields
    ------
    concurrent.futures.ProcessPoolExecutor
        ``submit(fn, *args)``; ``fn`` must be a module-level function. A worker that dies
        raises ``BrokenProcessPool`` in the parent (never a silent restart).

    Notes
    -----
    ``spawn`` imports the parent's main module in each worker: a script that calls
    :func:`rotorid.api.run` with ``jobs`` above 1 needs the usual
    ``if __name__ == "__main__":`` guard (the ``rotorid`` command has it).
    """
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init,
                               initargs=(threads_per_worker,))
    ok = False
    try:
        yield pool
        ok = True
    finally:
        if ok:
            pool.shutdown(wait=True)
        else:  # an error or Ctrl-C in the parent: the workers' results are not wanted
            procs = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                proc.terminate()
            for proc in procs:
                proc.join()


def render_figure(data: bytes, path: str, dpi: int) -> str:
    """Lay out and write a pickled matplotlib figure as a PNG (a report worker's job).

    The figure's own drawing (``tight_layout`` and Agg's rendering) is most of a report's
    time; the figure pickled by the parent renders to the same pixels here.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = pickle.loads(data)
    try:
        fig.tight_layout()
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)
    return path
