"""Flip every byte of a small artefact, one at a time: is each damage detected?

Plain script, prints counts; no assertions. Run with::

    .venv/bin/python bench/bench_flip_every_byte.py            # every byte (~64 000 reads)
    .venv/bin/python bench/bench_flip_every_byte.py --stride 7  # every 7th byte

The artefact holds a small uncompressed dataset, a gzip-compressed one, strings, a scalar
and JSON attributes (64 kB). For each flipped copy it calls ``read_datasets`` and
``read_provenance``: "refused" if they raise :class:`rotorid.artefacts.ArtefactError`,
"same" if they return exactly what was written, "WRONG" otherwise (should be 0). With
``--raw-h5py`` it reads the copies with plain h5py instead (no seal check), which shows
why the seal is checked before HDF5 parses a file: run it in a subprocess, HDF5 may crash.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import Counter
from pathlib import Path

import h5py
import numpy as np

from rotorid import artefacts
from rotorid.artefacts import ArtefactError


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stride", type=int, default=1)
    ap.add_argument("--raw-h5py", action="store_true")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="rotorid-flip-"))
    src, copy = tmp / "estimate_t3.h5", tmp / "flipped.h5"
    artefacts.write_artefact(
        src, stage="estimate", schema_version=2, config_hash="k", inputs={},
        datasets={"time": (np.arange(5.0), "s"),
                  "big": (np.random.default_rng(0).normal(size=(600, 10)), "m"),
                  "names": (np.array(["a", "bb"]), "-"), "g": {"x": (np.array([1.5, 2.5]), "m")},
                  "sc": (np.float64(3.0), "-")},
        attrs={"layout": "t"}, config_sections={"flight": {"rotor_speed_rpm": 60.0}},
        wall_seconds=0.5)
    orig = artefacts.read_datasets(src, "estimate", 2)
    prov0 = artefacts.read_provenance(src, "estimate", 2)
    raw = src.read_bytes()
    counts: Counter[str] = Counter()
    t0 = time.perf_counter()
    for off in range(0, len(raw), args.stride):
        b = bytearray(raw)
        b[off] ^= 0xFF
        copy.write_bytes(b)
        if args.raw_h5py:
            print(off, flush=True, end=" ")
            try:
                with h5py.File(copy) as fh:
                    fh.visititems(lambda n, o: o[()] if isinstance(o, h5py.Dataset) else None)
                counts["read"] += 1
            except Exception:  # noqa: BLE001 - any refusal counts
                counts["refused by h5py"] += 1
            continue
        try:
            d = artefacts.read_datasets(copy, "estimate", 2)
            same = (d.keys() == orig.keys() and all(np.array_equal(d[k], orig[k]) for k in d)
                    and artefacts.read_provenance(copy, "estimate", 2) == prov0)
            counts["same" if same else "WRONG"] += 1
        except ArtefactError:
            counts["refused"] += 1
    wall = time.perf_counter() - t0
    print(f"\n{len(raw)} bytes, {sum(counts.values())} flips in {wall:.0f} s: {dict(counts)}")


if __name__ == "__main__":
    main()
