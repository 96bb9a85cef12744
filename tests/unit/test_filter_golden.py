"""The kinematic (seed table2/table3) filter is unchanged by the feasible-sensor
generalisation: estimates equal the golden ones made before it to 1e-9
(tests/data/make_filter_golden.py)."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.estimation.rotor_filter import run_rotor_filter
from tests.data.make_filter_golden import OUT, golden_measurements, golden_problem


@pytest.mark.parametrize("corotating", [False, True], ids=["plain", "corot"])
@pytest.mark.parametrize("layout", ["table2", "table3"])
def test_kinematic_layouts_match_golden(layout, corotating):
    gold = np.load(OUT)
    tag = f"{layout}_{'corot' if corotating else 'plain'}"
    pb = golden_problem(corotating)
    ys = golden_measurements(pb, layout)
    est = run_rotor_filter(pb, pb.layout(layout), ys)
    # 1e-9 relative to each quantity's scale (the filter is deterministic; the margin
    # covers BLAS summation order only)
    for key, val in (("x", est.x[::20]), ("p", est.p[::20]), ("P_diag", est.P_diag[::20]),
                     ("y_post", est.y_post[::20])):
        ref = gold[f"{tag}_{key}"]
        np.testing.assert_allclose(val, ref, rtol=1e-9, atol=1e-9 * np.nanmax(np.abs(ref)),
                                   err_msg=key)
