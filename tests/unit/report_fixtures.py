"""Synthetic artefacts for the report tests, written exactly as docs/artefacts.md lays out.

A tiny two-bladed rotor at 60 rpm over three revolutions. The kinematics are those of a
rigid, coned blade (vertical displacement linear in the radius, from a flap hinge) with a
1/rev oscillation, so that

* linear interpolation along the span is exact (the reference nodes and the user-model
  body centres lie on the same straight line), and
* the mean over the last revolution of every oscillating signal is its steady value
  (the step divides the period, so the trapezoidal mean of a harmonic is zero).

Each estimate, user-model and lift field is the reference scaled by a known factor
(:class:`Knobs`; a layout without knobs is exact), so every metric has a closed-form
answer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rotorid.artefacts import write_artefact
from rotorid.report.inputs import SCHEMA_VERSIONS

OMEGA = 2.0 * np.pi  # rad/s (60 rpm)
DT = 0.01  # s, divides the 1 s period
N_REV = 3
N_BL, N_N, N_B, N_ST, N_S = 2, 5, 4, 8, 12
ROOT, RADIUS, HINGE = 0.432, 7.42, 0.289  # m


@dataclass(frozen=True)
class Knobs:
    """Known deviations of each synthetic field from the reference."""

    slope: dict[str, float] = field(
        default_factory=lambda: {"gravity": -0.004, "aero": 0.012}
    )  # m/m, steady coning slope of the reference
    user_model_scale: dict[str, float] = field(
        default_factory=lambda: {"gravity": 1.05, "aero": 0.90}
    )
    estimate_scale: dict[str, float] = field(
        default_factory=lambda: {"table2": 1.03, "table3": 0.99}
    )  # on the vertical displacement
    velocity_y_scale: dict[str, float] = field(
        default_factory=lambda: {"table2": 1.04, "table3": 1.002}
    )
    # per input body (elem3, elem4)
    input_scale: dict[str, tuple[float, float]] = field(
        default_factory=lambda: {"table2": (1.10, 0.95), "table3": (0.98, 1.01)}
    )
    lift_scale: dict[str, float] = field(default_factory=lambda: {"table2": 1.08, "table3": 1.01})
    # band half-width 2 sigma as a fraction of |lift| on even stations; odd stations sigma=0
    lift_std_rel: float = 0.05
    thrust: tuple[float, float] = (5200.0, 4900.0)  # N, reference and user model
    lambda_i: tuple[float, float] = (0.045, 0.043)
    steps_per_second: dict[str, float] = field(
        default_factory=lambda: {"table2": 850.0, "table3": 800.0}
    )
    realtime_factor: dict[str, float] = field(
        default_factory=lambda: {"table2": 8.5, "table3": 8.0}
    )
    wall_seconds: float = 1.5


def time_grid() -> np.ndarray:
    """Time grid, s."""
    return np.arange(int(round(N_REV * 2 * np.pi / OMEGA / DT)) + 1) * DT


def node_radius() -> np.ndarray:
    return np.linspace(ROOT, RADIUS, N_N)


def body_radius() -> np.ndarray:
    return ROOT + (np.arange(N_B) + 0.5) * (RADIUS - ROOT) / N_B


def station_radius() -> np.ndarray:
    """Gauss-like aero stations strictly inside the blade (root and tip excluded)."""
    return np.linspace(ROOT + 0.3, RADIUS - 0.2, N_ST)


def lift_station_radius() -> np.ndarray:
    """Reconstruction stations from the root to the tip (first and last out of range)."""
    return np.linspace(ROOT, RADIUS, N_S)


def azimuth(t: np.ndarray) -> np.ndarray:
    """Shape (n_t, n_bl), rad."""
    return OMEGA * t[:, None] + 2 * np.pi * np.arange(N_BL)[None, :] / N_BL


def kinematics(t: np.ndarray, r: np.ndarray, slope: float, vy_scale: float = 1.0, z_scale=1.0):
    """Rigid coned blade with a 1/rev flapping oscillation.

    Returns position and velocity, fixed frame, shape (n_t, n_bl, n_r, 3).
    """
    psi = azimuth(t)[..., None]  # (n_t, n_bl, 1)
    osc = 1.0 + 0.2 * np.sin(psi)
    dosc = 0.2 * OMEGA * np.cos(psi)
    z0 = z_scale * slope * (r - HINGE)
    pos = np.stack(
        [r * np.cos(psi), r * np.sin(psi), z0 * osc], axis=-1
    )
    vel = np.stack(
        [-OMEGA * r * np.sin(psi), vy_scale * OMEGA * r * np.cos(psi), z0 * dosc], axis=-1
    )
    return pos, vel


def reference_lift(r: np.ndarray) -> np.ndarray:
    """Steady lift per unit span, linear in r, N/m."""
    return 60.0 * (r - 0.2)


def reference_body_lift() -> np.ndarray:
    """Steady body lift, shape (n_b,), N (lift_per_length integrated over each body)."""
    edges = ROOT + np.arange(N_B + 1) * (RADIUS - ROOT) / N_B
    return 30.0 * ((edges[1:] - 0.2) ** 2 - (edges[:-1] - 0.2) ** 2)


def _osc_t(t: np.ndarray, mean: float, amp: float) -> np.ndarray:
    return mean * (1.0 + amp * np.sin(2.0 * OMEGA * t))


#: Station sensors (strain, bending moment, acceleration) of a ``station_layouts`` layout.
STATION_SENSORS = ("r2.5/strain/flap/local", "r5/bending_moment/lag/local",
                   "r6.8/acceleration/normal/local", "r4.2/strain/lag/local")
STATION_UNITS = {"strain": "1", "bending_moment": "N m", "acceleration": "m/s2"}
#: Flap and lag hinge angles of the synthetic rotor, rad (constant coning and lag).
HINGE_ANGLES = {"lag": -0.02, "flap": 0.03}
#: Band of the synthetic inputs (fraction of the body lift) and hinge angles (rad).
P_INPUT_STD_REL, HINGE_STD = 0.035, 2e-4


def UM_FLAP(psi: np.ndarray) -> np.ndarray:  # noqa: N802
    """The user model's flap angle: coning 0.031 rad, beta1c = -0.004, beta1s = 0.002 rad."""
    return 0.031 - 0.004 * np.cos(psi) + 0.002 * np.sin(psi)


def _station_signals(t: np.ndarray) -> tuple[list[str], np.ndarray, list[str]]:
    """Synthetic strain (-), moment (N m) and specific-force (m/s2) channels per blade."""
    names, cols, units = [], [], []
    scale = {"strain": 2e-4, "bending_moment": 800.0, "acceleration": 40.0}
    for b in range(N_BL):
        for k, sensor in enumerate(STATION_SENSORS):
            q = sensor.split("/")[1]
            names.append(f"blade{b}/{sensor}")
            units.append(STATION_UNITS[q])
            cols.append(scale[q] * (1.0 + 0.1 * np.sin(OMEGA * t + np.pi * b + k)))
    return names, np.stack(cols, axis=1), units


def write_workdir(workdir: Path, knobs: Knobs | None = None, layouts=("table2", "table3"),
                  station_layouts: tuple[str, ...] = (), warnings: dict | None = None,
                  forward: dict[str, tuple[float, float, float]] | None = None) -> Knobs:
    """Write the six synthetic artefacts into ``workdir``; return the knobs used.

    ``station_layouts``: layouts whose channels are strain, bending-moment and acceleration
    sensors at radial stations (:data:`STATION_SENSORS`) instead of body-centre kinematics.
    ``warnings``: ``{layout: list of str}`` recorded as the estimate's ``extra.warnings``.
    ``forward``: ``{layout: (a0, a1, a2)}``: that layout's lift is a forward-flight one
    (``forward/`` group), ``L(r) (a0 + a1 0.1 sin psi + a2 0.05 cos 2 psi)`` against the
    reference's ``L(r) (1 + 0.1 sin psi + 0.05 cos 2 psi)`` (so the 0, 1 and 2/rev amplitude
    errors are ``100 (a_h - 1)`` %).
    """
    k = knobs or Knobs()
    workdir = Path(workdir)
    t = time_grid()
    n_t = t.size
    rn, rb, rs = node_radius(), body_radius(), station_radius()
    sv = SCHEMA_VERSIONS

    ref: dict = {"time": (t, "s")}
    for case in ("gravity", "aero"):
        pos, vel = kinematics(t, rn, k.slope[case])
        z_steady = np.broadcast_to(k.slope[case] * (rn - HINGE), (N_BL, N_N)).copy()
        _, vb = kinematics(t, rb, k.slope[case])
        pb, _ = kinematics(t, rb, k.slope[case])
        ref[case] = {
            "nodes": {
                "span": (rn - ROOT, "m"),
                "radius": (rn, "m"),
                "position_fixed": (pos, "m"),
                "velocity_fixed": (vel, "m/s"),
                "position_rotating": (pos, "m"),
                "velocity_rotating": (vel, "m/s"),
            },
            "hinge_angles": (np.broadcast_to([HINGE_ANGLES["lag"], HINGE_ANGLES["flap"]],
                                             (n_t, N_BL, 2)).copy(), "rad"),
            "hinge_names": (np.array(["lag", "flap"]), "-"),
            "steady": {"displacement_z": (z_steady, "m")},
            "bodies": {"radius": (rb, "m"), "displacement_z": (pb[..., 2], "m")},
        }
    psi = azimuth(t)[..., None]
    shape_2 = 0.05 * np.cos(2.0 * psi) if forward else 0.0
    lift_t = reference_lift(rs)[None, None, :] * (1.0 + 0.1 * np.sin(psi) + shape_2)
    ref["aero"].update(
        {
            "stations": {"radius": (rs, "m"), "span": (rs - ROOT, "m")},
            "lift": (lift_t, "N/m"),
            "drag": (0.05 * lift_t, "N/m"),
            "body_lift": (reference_body_lift()[None, None, :] * (1.0 + 0.1 * np.sin(psi)), "N"),
            "thrust": (_osc_t(t, k.thrust[0], 0.02), "N"),
            "lambda_i": (_osc_t(t, k.lambda_i[0], 0.01), "-"),
        }
    )
    ref["aero"]["steady"]["lift"] = (np.tile(reference_lift(rs), (N_BL, 1)), "N/m")
    names = [f"blade{b}/elem{e}/{q}/z/fixed" for b in range(N_BL) for e in (3, 4)
             for q in ("position", "velocity")]
    true = np.zeros((n_t, len(names)))
    for j, name in enumerate(names):
        b, e, q = int(name[5]), int(name.split("/")[1][4:]), name.split("/")[2]
        pos, vel = kinematics(t, rb, k.slope["aero"])
        true[:, j] = (pos if q == "position" else vel)[:, b, e - 1, 2]
    rng = np.random.default_rng(7)
    measured = true + 1e-4 * rng.standard_normal(true.shape)
    ref["sensors"] = {
        "names": (np.array(names), "-"),
        "true": (true, "m or m/s"),
        "measured": (measured, "m or m/s"),
        "units": (np.array(["m" if "/position/" in n else "m/s" for n in names]), "-"),
    }
    ref_path = write_artefact(
        workdir / "reference.h5", stage="simulate-reference",
        schema_version=sv["simulate-reference"], config_hash="c" * 64, inputs={},
        datasets=ref, attrs={"noise_seed": 7}, wall_seconds=k.wall_seconds,
    )

    um: dict = {"time": (t, "s")}
    for case in ("gravity", "aero"):
        s = k.user_model_scale[case]
        pos, vel = kinematics(t, rb, k.slope[case], z_scale=s)
        um[case] = {
            "q": (np.zeros((n_t, 6)), "mixed"),
            "v": (np.zeros((n_t, 6)), "mixed"),
            "bodies": {
                "radius": (rb, "m"),
                "position_fixed": (pos, "m"),
                "velocity_fixed": (vel, "m/s"),
            },
            "hub_torque": (np.full(n_t, 100.0), "N m"),
            "steady": {
                "displacement_z": (np.tile(s * k.slope[case] * (rb - HINGE), (N_BL, 1)), "m")
            },
        }
    um["aero"]["thrust"] = (_osc_t(t, k.thrust[1], 0.02), "N")
    um["aero"]["lambda_i"] = (_osc_t(t, k.lambda_i[1], 0.01), "-")
    um["aero"]["hinge_angles"] = (np.stack([np.full((n_t, N_BL), HINGE_ANGLES["lag"]),
                                            UM_FLAP(azimuth(t))], axis=-1), "rad")
    um["aero"]["hinge_names"] = (np.array(["lag", "flap"]), "-")
    um_path = write_artefact(
        workdir / "user_model.h5", stage="simulate-user-model",
        schema_version=sv["simulate-user-model"], config_hash="d" * 64, inputs={},
        datasets=um, wall_seconds=2 * k.wall_seconds,
    )

    st_names, st_true, st_units = _station_signals(t)
    for lay in layouts:
        pos, vel = kinematics(t, rb, k.slope["aero"], k.velocity_y_scale.get(lay, 1.0),
                              z_scale=k.estimate_scale.get(lay, 1.0))
        if lay in station_layouts:
            ch_names, ch_units = st_names, st_units
            ch_meas = st_true * (1.0 + 1e-3 * rng.standard_normal(st_true.shape))
            ch_est = st_true
        else:
            ch_names = names
            ch_units = ["m" if "/position/" in n else "m/s" for n in names]
            ch_meas, ch_est = measured, true * 1.001
        x = np.zeros((n_t, N_BL, 8))
        x[..., 0], x[..., 1] = 1.01 * HINGE_ANGLES["lag"], 0.99 * HINGE_ANGLES["flap"]
        s3, s4 = k.input_scale.get(lay, (1.0, 1.0))
        body = reference_body_lift()
        p = np.stack([s3 * body[2], s4 * body[3]])[None, None, :] * (1.0 + 0.1 * np.sin(psi))
        est = {
            "time": (t, "s"),
            "x": (x, "mixed"),
            "state_names": (np.array(["lag_angle", "flap_angle"]
                                     + [f"elem1.{c}" for c in "xyz"]
                                     + ["lag_rate", "flap_rate", "elem1.vx", "p.elem3",
                                        "p.elem4"]), "-"),
            "p": (p, "N"),
            "input_bodies": (np.array(["elem3", "elem4"]), "-"),
            "P_diag": (np.ones((n_t, N_BL, 10)), "mixed"),
            "P_input": (np.ones((n_t, N_BL, 2, 2)), "N^2"),
            "channels": {
                "names": (np.array(ch_names), "-"),
                "units": (np.array(ch_units), "-"),
                "measured": (ch_meas, "per channel"),
                "predicted": (ch_est, "per channel"),
                "estimated": (ch_est, "per channel"),
            },
            "innovations": (ch_meas - ch_est, "per channel"),
            "nis": (nis_series(t, len(ch_names)), "-"),
            "bodies": {
                "radius": (rb, "m"),
                "position_fixed": (pos, "m"),
                "velocity_fixed": (vel, "m/s"),
                "position_rotating": (pos, "m"),
                "velocity_rotating": (vel, "m/s"),
                "velocity_cov_rotating": (np.zeros((n_t, N_BL, 2 * N_B, 2 * N_B)), "m^2/s^2"),
            },
        }
        est_path = write_artefact(
            workdir / f"estimate_{lay}.h5", stage="estimate", schema_version=sv["estimate"],
            config_hash="e" * 64, inputs={"reference": ref_path, "user_model": um_path},
            datasets=est,
            attrs={"wall_seconds_filter": 0.3, "steps_per_second": k.steps_per_second.get(lay, 1000.0),
                   "realtime_factor": k.realtime_factor.get(lay, 10.0), "nis_mean": 1.0,
                   **({} if warnings is None or lay not in warnings
                      else {"warnings": list(warnings[lay])})},
            wall_seconds=k.wall_seconds,
        )
        rl = lift_station_radius()
        lift_s = k.lift_scale.get(lay, 1.0) * reference_lift(rl)
        std = np.where(np.arange(N_S) % 2 == 0, k.lift_std_rel * np.abs(lift_s) / 2.0, 0.0)
        lift_series = np.broadcast_to(lift_s, (n_t, N_BL, N_S)).copy()
        fwd_group = {}
        if forward and lay in forward:
            a0, a1, a2 = forward[lay]
            lift_series = reference_lift(rl)[None, None, :] * (
                a0 + a1 * 0.1 * np.sin(psi) + a2 * 0.05 * np.cos(2.0 * psi))
            fwd_group = {"forward": {"inflow": (np.full((n_t, 3), 0.01), "1")}}
        lft = {
            "time": (t, "s"),
            "stations": {"radius": (rl, "m")},
            "lift": (lift_series, "N/m"),
            "lift_std": (np.broadcast_to(std, (n_t, N_BL, N_S)).copy(), "N/m"),
            "steady": {
                "lift": (np.tile(lift_s, (N_BL, 1)), "N/m"),
                "lift_std": (np.tile(std, (N_BL, 1)), "N/m"),
            },
            "thrust": (np.full(n_t, k.thrust[0]), "N"),
            "lambda_i": (np.full(n_t, k.lambda_i[0]), "-"),
            "direct": {
                "input_bodies": (np.array(["elem3", "elem4"]), "-"),
                "p": (p, "N"),
                "steady_p": (p[0], "N"),
                # input band: P_INPUT_STD_REL of the reference body lift (issue 15)
                "p_std": (P_INPUT_STD_REL * body[None, None, 2:]
                          * (1.0 + 0.1 * np.sin(psi)), "N"),
            },
            "hinge": (np.array(["lag", "flap"]), "-"),
            "band": {
                "hinge_angles": (x[..., :2], "rad"),
                "hinge_angles_std": (np.full((n_t, N_BL, 2), HINGE_STD), "rad"),
            },
            **fwd_group,
        }
        write_artefact(
            workdir / f"lift_{lay}.h5", stage="reconstruct-lift",
            schema_version=sv["reconstruct-lift"], config_hash="f" * 64,
            inputs={"estimate": est_path}, datasets=lft, attrs={"aero_ramp": 0.0},
            wall_seconds=k.wall_seconds / 3,
        )
    return k


def nis_series(t: np.ndarray, dof: int) -> np.ndarray:
    """NIS with row 0 NaN (as the filter writes it), then a known pattern: every fourth
    step 0 (below any chi-square lower bound), the others ``dof`` (inside): 75 % inside."""
    nis = np.full(t.size, float(dof))
    nis[::4] = 0.0
    nis[0] = np.nan
    return nis


CONFIG_YAML = "flight:\n  rotor_speed_rpm: 60.0\n  collective_deg: 3.0\nreport:\n  dpi: 60\n"
