"""Filter throughput: our AKF predict + update vs FilterPy's linear KF at rotor sizes.

Plain script, prints a table; no assertions. Run with
``.venv/bin/python bench/bench_filter.py`` (optionally ``OPENBLAS_NUM_THREADS=1``, which
is faster for these small matrices than a threaded BLAS on a busy machine).

The rotor case: per blade 60-120 states, 5 measurements, 2 unknown inputs, 2 blades
filtered as independent blocks; target 5000 rotor steps/s (dt = 1 ms, 5x real time).
"""

from __future__ import annotations

import os
import time

import numpy as np
from filterpy.kalman import KalmanFilter
from rich.console import Console
from rich.table import Table

from rotorid.estimation import FilterState, LinearModel, predict, run_filter, update

N_Y, N_P = 5, 2


def random_stable_model(n_x: int, rng: np.random.Generator) -> LinearModel:
    A = rng.standard_normal((n_x, n_x))
    A *= 0.98 / np.abs(np.linalg.eigvals(A)).max()
    return LinearModel(A, rng.standard_normal((n_x, N_P)), rng.standard_normal((N_Y, n_x)))


def time_ours(model: LinearModel, n_steps: int, rng: np.random.Generator) -> float:
    n_a = model.n_x + N_P
    st = FilterState(np.zeros(model.n_x), np.zeros(N_P), np.eye(n_a))
    Q, R = np.full(n_a, 1e-4), np.full(N_Y, 1e-2)
    ys = rng.standard_normal((n_steps, N_Y))
    t0 = time.perf_counter()
    for k in range(n_steps):
        st = predict(st, model, Q, k)
        st, _ = update(st, ys[k], model, R, k + 1)
    return (time.perf_counter() - t0) / n_steps


def time_driver(
    model: LinearModel, n_steps: int, rng: np.random.Generator, blas_threads: int | None = 1
) -> float:
    n_a = model.n_x + N_P
    ys = rng.standard_normal((n_steps, N_Y))
    t0 = time.perf_counter()
    run_filter(
        model,
        ys,
        np.zeros(model.n_x),
        np.zeros(N_P),
        np.eye(n_a),
        np.full(n_a, 1e-4),
        np.full(N_Y, 1e-2),
        dt=1e-3,
        blas_threads=blas_threads,
    )
    return (time.perf_counter() - t0) / n_steps


def time_filterpy(model: LinearModel, n_steps: int, rng: np.random.Generator) -> float:
    n_x, n_a = model.n_x, model.n_x + N_P
    kf = KalmanFilter(dim_x=n_a, dim_z=N_Y)
    kf.F = np.block([[model.A, model.B], [np.zeros((N_P, n_x)), np.eye(N_P)]])
    kf.H = np.hstack([model.C, model.D])
    kf.Q = np.eye(n_a) * 1e-4
    kf.R = np.eye(N_Y) * 1e-2
    ys = rng.standard_normal((n_steps, N_Y, 1))
    t0 = time.perf_counter()
    for k in range(n_steps):
        kf.predict()
        kf.update(ys[k])
    return (time.perf_counter() - t0) / n_steps


def main() -> None:
    rng = np.random.default_rng(0)
    env = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    table = Table(
        title=f"AKF step cost per block (n_y={N_Y}, n_p={N_P}; OPENBLAS_NUM_THREADS={env})"
    )
    for col in (
        "n_x",
        "ours predict+update",
        "FilterPy predict+update",
        "ours run_filter, BLAS 1 thread",
        "ours run_filter, BLAS default",
        "rotor steps/s (2 blocks, 1 thread)",
    ):
        table.add_column(col, justify="right")
    for n_x in (60, 120):
        model = random_stable_model(n_x, rng)
        n_steps = 3000 if n_x == 60 else 1500
        time_ours(model, 200, rng)  # warm-up (numba kernels)
        t_ours = min(time_ours(model, n_steps, rng) for _ in range(3))
        t_fp = min(time_filterpy(model, n_steps // 3, rng) for _ in range(3))
        t_drv = min(time_driver(model, n_steps, rng) for _ in range(3))
        t_drv_mt = min(time_driver(model, n_steps // 3, rng, None) for _ in range(2))
        table.add_row(
            str(n_x),
            f"{t_ours * 1e6:.0f} us",
            f"{t_fp * 1e6:.0f} us",
            f"{t_drv * 1e6:.0f} us",
            f"{t_drv_mt * 1e6:.0f} us",
            f"{1 / (2 * t_drv):.0f}",
        )
    Console(width=140).print(table)


if __name__ == "__main__":
    main()
