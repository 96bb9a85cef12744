"""``filter.update_form`` (issue 20): the compiled loop's full steps update in the
optimal gain's symmetric form ``P - U^T U`` by default; the Joseph form stays available.
Both are checked against each other on the whole filter (kinematic and dense sensor rows,
with dummy rows) and the shared NIS of the whitened innovations against a dense oracle."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rotorid.config import load_problem
from rotorid.estimation import _rotor_kernels as rk
from rotorid.estimation.rotor_filter import run_rotor_filter
from tests.conftest import ROOT


def _problem(corotating: bool, dummies: bool):
    pb = load_problem(ROOT / "configs" / "paper_corotating.yaml")
    sim = dataclasses.replace(pb.simulation, duration=0.08, gravity_ramp=0.04, aero_ramp=0.04)
    um = dataclasses.replace(pb.user_model, corotating_bdf=corotating)
    f = dataclasses.replace(pb.filter, dummy_measurements=dummies)
    return dataclasses.replace(pb, simulation=sim, user_model=um, filter=f)


def _run(pb, layout, ys, form):
    p2 = dataclasses.replace(pb, filter=dataclasses.replace(pb.filter, update_form=form))
    return run_rotor_filter(p2, p2.layout(layout), ys)


@pytest.mark.parametrize(("layout", "corotating", "dummies"),
                         [("table3", True, False), ("gauges_accel", False, True)],
                         ids=["table3-corot", "gauges_accel-plain-dummies"])
def test_symmetric_update_form_equals_joseph_on_the_whole_filter(layout, corotating, dummies):
    """The two forms of the same (optimal-gain) update give the same estimates and
    covariances to round-off accumulated over the run: 1e-8 of each quantity's scale
    (measured 2e-10 on 8 s of the paper case, docs/performance.md), and they are not the
    same computation (the option reaches the loop)."""
    from tests.unit.test_rotor_filter import _synthetic_measurements

    pb = _problem(corotating, dummies)
    ys = _synthetic_measurements(pb, layout)
    jos = _run(pb, layout, ys, "joseph")
    sym = _run(pb, layout, ys, "symmetric")
    differs = False
    for key in ("x", "p", "P_diag", "P_input", "velocity_cov_rotating", "nis"):
        a, b = getattr(jos, key), getattr(sym, key)
        np.testing.assert_allclose(b, a, rtol=1e-8, atol=1e-8 * np.nanmax(np.abs(a)),
                                   err_msg=key)
        differs |= not np.array_equal(a, b, equal_nan=True)
    assert differs


def test_nis_of_whitened_innovations_counts_the_real_rows_only():
    """Both update kernels' NIS is ``nu_r^T S_rr^-1 nu_r`` over the first ``n_real`` rows
    (the dummy rows after them excluded), NaN with none (dense oracle)."""
    rng = np.random.default_rng(11)
    n_a, m, n_real = 30, 5, 3
    A = rng.standard_normal((n_a, n_a))
    P = A @ A.T + np.eye(n_a)
    hi = np.zeros((m, n_a), np.int64)
    hv = np.zeros((m, n_a))
    cnt = np.full(m, 4)
    H = np.zeros((m, n_a))
    for i in range(m):
        hi[i, :4] = np.sort(rng.choice(n_a, 4, replace=False))
        hv[i, :4] = rng.standard_normal(4)
        H[i, hi[i, :4]] = hv[i, :4]
    r = rng.uniform(0.1, 1.0, m)
    nu = rng.standard_normal(m)
    S = H @ P @ H.T + np.diag(r)
    want = nu[:n_real] @ np.linalg.solve(S[:n_real, :n_real], nu[:n_real])
    for kernel in (rk.joseph_update_sparse, rk.symmetric_update_sparse):
        L, Kt = np.zeros((m, m)), np.zeros((m, n_a))
        nis = kernel(P, hi, hv, cnt, nu, r, n_real, L, Kt)[2]
        assert nis == pytest.approx(want, rel=1e-12)
        assert np.isnan(kernel(P, hi, hv, cnt, nu, r, 0, L, Kt)[2])
