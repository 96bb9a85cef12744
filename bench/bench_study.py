"""A Monte Carlo study on Dask: serial against a LocalCluster, and what scheduling costs.

Plain script: prints figures, asserts nothing. Run
``.venv/bin/python bench/bench_study.py [--variants 32] [--workers 2] [--layouts table2]``.

The study: ``--variants`` random noise seeds on the smoke config (``configs/smoke.yaml``,
3 s at dt = 1 ms; ``--layouts`` to estimate, default table2), run twice in fresh folders:
serially in this process (``--workers 0``), then on a LocalCluster of ``--workers``
single-thread worker processes. Both runs execute the same variants (same config
digests): the results are compared bit for bit (timings aside).

Printed: wall times and the speed-up (with and without the cluster's start-up); the
per-variant compute (``wall_seconds`` of each record: the pipeline inside the worker), its
first-on-a-worker part (imports and the kernels' cache load, paid once per process); the
scheduling overhead per variant, as the gap between one variant's end and the next one's
start on the same worker, and as the idle worker time of the whole run (tail included),
both against the mean compute; and the data each variant writes. With ``--compile`` it
also measures numba's compile-once behaviour in two fresh processes sharing a fresh
``NUMBA_CACHE_DIR`` (the first compiles, the second loads).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from rotorid.study import load_study
from rotorid.study.engine import run_variants

ROOT = Path(__file__).resolve().parent.parent
TIMING = ("stage_seconds", "filter_steps_per_second", "filter_realtime_factor")


def _study(folder: Path, n: int, layouts: list[str]) -> Path:
    p = folder / "mc.yaml"
    p.write_text(yaml.safe_dump({
        "base": str(ROOT / "configs" / "smoke.yaml"), "layouts": layouts,
        "random": {"draws": n, "seed": 2026, "fields": {"noise.seed": {"integers": [0, 2**31]}}},
    }))
    return p


def _gaps(records: list[dict]) -> list[float]:
    by_worker: dict[str, list[dict]] = {}
    for r in records:
        by_worker.setdefault(r["worker"], []).append(r)
    gaps = []
    for rs in by_worker.values():
        rs.sort(key=lambda r: r["started"])
        gaps += [b["started"] - a["finished"] for a, b in zip(rs, rs[1:], strict=False)]
    return gaps


def _folder_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def _compile_once() -> None:
    code = ("import json, tempfile, time\n"
            "t0 = time.perf_counter()\n"
            "from rotorid.config import load_config\n"
            "from rotorid.study.variant import warm_up\n"
            f"cfg = load_config({str(ROOT / 'configs' / 'smoke.yaml')!r}).model_dump(mode='json')\n"
            "t1 = time.perf_counter()\n"
            "with tempfile.TemporaryDirectory() as d:\n"
            "    r = warm_up(cfg, d)\n"
            "print(json.dumps({'import_s': t1 - t0, **r}))\n")
    with tempfile.TemporaryDirectory(prefix="bench-numba-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("cold cache (compiles)", "warm cache (another process loads)"):
            out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                 text=True, check=True).stdout.strip().splitlines()[-1]
            r = json.loads(out)
            print(f"  {label}: warm-up {r['seconds']:.1f} s, {r['compilations']} kernels "
                  f"compiled (imports {r['import_s']:.1f} s)")


def _extrapolate(cpu: float, wall: float, gap: float, first_extra: float, startup: float,
                 data: float, n: int = 10_000, cores: int = 100) -> None:
    """On paper: ``n`` variants on ``cores`` single-thread workers, from the measured
    per-variant cost (CPU time: a quiet core runs a variant in about its CPU time), the
    scheduling gap per variant, the first-variant extra per worker and the data per
    variant."""
    waves = -(-n // cores)
    t = waves * (cpu + gap) + max(first_extra, 0.0) + startup
    print(f"extrapolation, {n} variants on a {cores}-core cluster (on paper):")
    print(f"  per-variant cost: {cpu:.2f} s CPU, serial ({wall:.2f} s wall per variant on a "
          "worker at this machine's load), "
          f"scheduling gap {gap * 1e3:.1f} ms = {100 * gap / max(cpu, 1e-9):.2f} % of it")
    print(f"  wall time ~ {waves} waves x ({cpu:.2f} + {gap:.3f}) s + first-variant extra "
          f"{max(first_extra, 0.0):.1f} s + start-up {startup:.1f} s = {t / 60:.1f} min "
          f"(speed-up ~ {n * cpu / t:.0f} over one core)")
    print(f"  data: {data / 2**20:.2f} MiB per variant -> {n * data / 2**30:.1f} GiB on the "
          f"shared file system, {n * data / 2**20 / t:.1f} MiB/s while it runs; the scheduler "
          f"holds {n} small tasks (the results it gathers are the metrics, kB each)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--variants", type=int, default=32)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--layouts", nargs="+", default=["table2"])
    ap.add_argument("--compile", action="store_true", help="also measure compile-once")
    ap.add_argument("--keep", type=Path, help="keep the study folders here")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} "
          "(a shared machine disturbs the timings)")
    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-study-"))
    tmp.mkdir(parents=True, exist_ok=True)
    study = load_study(_study(tmp, args.variants, args.layouts))
    runs = {}
    loads = []
    for label, workers in (("serial", 0), (f"LocalCluster {args.workers}", args.workers)):
        loads.append(os.getloadavg()[0])
        t0 = time.perf_counter()
        rep = run_variants(study, tmp / label.replace(" ", "_"), workers=workers)
        runs[label] = (time.perf_counter() - t0, rep)
        bad = [r["error"] for r in rep.records if r["status"] != "ok"]
        if bad:
            print(f"{label}: {len(bad)} failed: {bad[:2]}")
    (t_s, serial), (t_p, par) = runs.values()
    n = args.variants
    same = all(
        {k: v for k, v in a["metrics"].items() if k not in TIMING}
        == {k: v for k, v in b["metrics"].items() if k not in TIMING}
        for a, b in zip(serial.records, par.records, strict=True))
    c_s = [r["wall_seconds"] for r in serial.records]
    c_p = [r["wall_seconds"] for r in par.records]
    first = [r["wall_seconds"] for r in par.records if r.get("process_variant") == 1]
    later = [r["wall_seconds"] for r in par.records if (r.get("process_variant") or 0) > 1]
    exec_p = t_p - par.startup_seconds - par.compile_seconds
    gaps = _gaps(par.records)
    idle = (par.n_workers * exec_p - sum(c_p)) / n
    mean_c = statistics.mean(later or c_p)
    data = _folder_bytes(tmp / "serial" / "variants") / n
    print(f"study: {n} variants of smoke.yaml (layouts {', '.join(args.layouts)}), "
          f"results serial == parallel bit for bit: {same}")
    cpu_s = [r["cpu_seconds"] for r in serial.records]
    cpu_p = [r["cpu_seconds"] for r in par.records]
    print(f"load average at the start of each run: {loads[0]:.1f}, {loads[1]:.1f}; at the end "
          f"{os.getloadavg()[0]:.1f}")
    print(f"CPU per variant: serial {statistics.mean(cpu_s):.2f} s, on the workers "
          f"{statistics.mean(cpu_p):.2f} s (the same work: a wall-time difference is the "
          "machine's other load)")
    print(f"serial: {t_s:.1f} s ({t_s / n:.2f} s per variant; compute mean "
          f"{statistics.mean(c_s):.2f} s)")
    print(f"LocalCluster {par.n_workers} workers: {t_p:.1f} s, of which cluster start-up "
          f"{par.startup_seconds:.1f} s and compile-once {par.compile_seconds:.1f} s")
    print(f"speed-up: {t_s / t_p:.2f} (whole run), {t_s / exec_p:.2f} (after start-up)")
    first_mean = statistics.mean(first) if first else float("nan")
    print(f"per-variant compute on the workers: first on a worker {first_mean:.2f} s "
          f"(imports, kernel cache load), later {mean_c:.2f} s (median "
          f"{statistics.median(later or c_p):.2f} s)")
    if gaps:
        print(f"scheduling gap between variants on a worker: mean {statistics.mean(gaps) * 1e3:.1f}"
              f" ms, max {max(gaps) * 1e3:.1f} ms = {100 * statistics.mean(gaps) / mean_c:.2f} % "
              "of a variant's compute")
    print(f"idle worker time per variant (tail and start included): {idle:.2f} s = "
          f"{100 * idle / mean_c:.1f} % of a variant's compute")
    print(f"numba compilations during variants: serial {sum(r['numba_compilations'] for r in serial.records)}, "
          f"parallel {sum(r['numba_compilations'] for r in par.records)}")
    print(f"data per variant (work directory): {data / 2**20:.2f} MiB; study.h5 and CSV "
          "hold only the metrics")
    gap = statistics.mean(gaps) if gaps else 0.0
    # the serial run's CPU per variant: the workers' is inflated by the contention of
    # two single-thread processes on a shared machine (both printed above)
    _extrapolate(cpu=statistics.mean(cpu_s), wall=mean_c, gap=gap,
                 first_extra=(first_mean - mean_c) if first else 0.0,
                 startup=par.startup_seconds, data=data)
    if args.compile:
        print("compile once (fresh NUMBA_CACHE_DIR shared by two processes):")
        _compile_once()


if __name__ == "__main__":
    main()
