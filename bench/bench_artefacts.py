"""Cost of the artefact integrity checks on a work directory (paper size by default).

Plain script, prints a table; no assertions. Run with::

    .venv/bin/rotorid run --config configs/paper.yaml      # once, makes data/runs/paper
    .venv/bin/python bench/bench_artefacts.py data/runs/paper

Per artefact: its size; the seal check (SHA-256 of every byte, done before HDF5 opens the
file, by every read and every up-to-date check); ``read_provenance`` (seal + attributes)
and ``read_datasets`` of everything (seal + all values decompressed); and what
Fletcher-32 on every chunk costs, by rewriting the file's datasets with and without it.
Median of 3 (files in the page cache: the steady state of a rerun).
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
from rich.console import Console
from rich.table import Table

from rotorid import artefacts

STAGES = {"reference.h5": "simulate-reference", "user_model.h5": "simulate-user-model",
          "estimate_": "estimate", "lift_": "reconstruct-lift"}


def _median(fn, n: int = 3) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _rewrite(src: Path, dst: Path, fletcher: bool) -> None:
    with h5py.File(src) as fh, h5py.File(dst, "w") as out:
        def copy(name, obj):
            if isinstance(obj, h5py.Dataset):
                arr = obj[()]
                if isinstance(arr, np.ndarray) and arr.dtype.kind != "O" and arr.size:
                    opts = artefacts._dataset_options(arr)
                    if not fletcher:
                        opts.pop("fletcher32", None)
                    out.create_dataset(name, data=arr, **opts)
                else:
                    out.create_dataset(name, data=arr)
        fh.visititems(copy)


def main(workdir: Path) -> None:
    table = Table(title=f"artefact integrity checks, {workdir}", title_justify="left")
    for col in ("artefact", "MB", "seal check s", "read_provenance s", "read all s",
                "write +F32 s", "write -F32 s", "F32 bytes %"):
        table.add_column(col, justify="right" if col != "artefact" else "left")
    total = {"seal": 0.0, "size": 0.0}
    for path in sorted(workdir.glob("*.h5")):
        stage = next(v for k, v in STAGES.items() if path.name.startswith(k))
        schema = artefacts.read_provenance(path, stage).schema_version
        seal = _median(lambda: artefacts._verify_seal(path, "x"))  # noqa: B023
        prov = _median(lambda: artefacts.read_provenance(path, stage, schema))  # noqa: B023
        read = _median(lambda: artefacts.read_datasets(path, stage, schema), n=1)  # noqa: B023
        with tempfile.TemporaryDirectory(dir=workdir) as tmp:
            a, b = Path(tmp) / "f.h5", Path(tmp) / "n.h5"
            w_f = _median(lambda: _rewrite(path, a, True), n=1)  # noqa: B023
            w_n = _median(lambda: _rewrite(path, b, False), n=1)  # noqa: B023
            extra = 100.0 * (a.stat().st_size / b.stat().st_size - 1.0)
        mb = path.stat().st_size / 1e6
        total["seal"] += seal
        total["size"] += mb
        table.add_row(path.name, f"{mb:.1f}", f"{seal:.3f}", f"{prov:.3f}", f"{read:.2f}",
                      f"{w_f:.2f}", f"{w_n:.2f}", f"{extra:+.2f}")
    table.add_row("all", f"{total['size']:.1f}", f"{total['seal']:.3f}", "", "", "", "", "")
    Console(width=130).print(table)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "data/runs/paper"))
