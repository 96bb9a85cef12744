"""How much a varying rotor speed matters, and that the record's azimuth fixes it.

Run: ``python bench/varying_speed.py``. Simulates the filter's own user model (smoke
rotor, ``configs/smoke.yaml``, table3, inputs 30 N and 60 N held, 1000 jittered samples of
0.7-1.3 ms from t = 5 s) turned by a hub whose speed swings by 4 % over half a second,
adds the configured noise, and filters it twice: with the record's azimuth and speed
(``TimeBase`` from the record, as ``--measurements`` with an ``azimuth`` column does) and
with the config's constant speed. Prints the worst error of the estimated in-plane
velocity of elem4 after the first 200 samples (the lift reconstruction's input), the mean
NIS (expected: 10 measurements) and the late mean of the inputs' sum (true: 90 N). The
same setup is ``tests/unit/test_filter_timebase.py``'s first test (bounds only).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rotorid.config import load_problem  # noqa: E402
from rotorid.estimation.rotor_filter import TimeBase, run_rotor_filter  # noqa: E402
from rotorid.multibody.kinematics import hub_matrix  # noqa: E402
from rotorid.multibody.system import build_user_model  # noqa: E402
from tests.unit.test_filter_timebase import _simulate, _varying_timebase  # noqa: E402


def main() -> None:
    p = load_problem(Path(__file__).resolve().parents[1] / "configs" / "smoke.yaml")
    pb = dataclasses.replace(p, simulation=dataclasses.replace(
        p.simulation, gravity_ramp=0.02, aero_ramp=0.02))
    um = build_user_model(pb.rotor, pb.user_model, pb.filter.unknown_inputs,
                          corotating=pb.user_model.corotating_bdf)
    tb = _varying_timebase(pb, 1001)
    x_true, ys = _simulate(pb, "table3", tb)
    T = tb.time - tb.time[0]
    runs = {
        "record azimuth + speed": tb,
        "config constant speed": TimeBase(tb.time, tb.psi[0] + pb.rotor.omega * T,
                                          np.full(T.size, pb.rotor.omega)),
    }
    ov = um.n_q + um.v_index(3)
    v_true = np.array([[hub_matrix(tb.psi[k] + np.pi * b).T @ x_true[k, b, ov:ov + 3]
                        for b in range(2)] for k in range(T.size)])
    print(f"{'hub':<24} {'max |dv_i2| m/s':>16} {'NIS mean':>9} {'sum p N':>8}")
    for name, base in runs.items():
        e = run_rotor_filter(pb, pb.layout("table3"), ys, timebase=base)
        err = np.abs(e.velocity_rotating[200:, :, 3, 1] - v_true[200:, :, 1]).max()
        print(f"{name:<24} {err:16.4f} {np.nanmean(e.nis[1:]):9.1f} "
              f"{e.p[-300:].sum(axis=-1).mean():8.1f}")


if __name__ == "__main__":
    main()
