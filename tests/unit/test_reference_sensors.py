"""Virtual sensors on the reference kinematics (no Exudyn needed)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from rotorid.reference.sensors import body_centre_span, sample_sensors
from rotorid.spec import LayoutSpec, NoiseSpec, SensorSpec

N_T, N_B, L = 20001, 2, 7.0
NODE_S = np.linspace(0.0, L, 5)


def _fake_result():
    """Fields linear along the span, so linear interpolation is exact."""
    t = np.linspace(0.0, 1.0, N_T)[:, None, None, None]
    s = NODE_S[None, None, :, None]
    b = np.arange(N_B)[None, :, None, None]
    comp = np.arange(3)[None, None, None, :]

    def lin(k):
        return k * (1.0 + t) * s + 0.1 * b + 0.01 * comp

    return SimpleNamespace(node_s=NODE_S, position=lin(1.0), velocity=lin(2.0),
                           position_rotating=lin(3.0), velocity_rotating=lin(4.0))


LAYOUT = LayoutSpec("t", (
    SensorSpec("elem3", "position", "z"),
    SensorSpec("elem4", "velocity", "z"),
    SensorSpec("elem4", "position", "y", "rotating"),
))
NOISE = NoiseSpec(position_std=1e-3, velocity_std=1e-2, seed=7)


def test_true_signal_at_body_centre_in_the_right_frame():
    res = _fake_result()
    out = sample_sensors(res, [LAYOUT], 4, NOISE, np.random.default_rng(0))
    assert set(out) == {s.channel_name(b) for s in LAYOUT.sensors for b in range(N_B)}
    t = np.linspace(0.0, 1.0, N_T)
    sc = body_centre_span(4, L)
    np.testing.assert_allclose(sc, [0.875, 2.625, 4.375, 6.125])
    true, _ = out["blade1/elem3/position/z/fixed"]
    np.testing.assert_allclose(true, 1.0 * (1 + t) * sc[2] + 0.1 + 0.02, rtol=1e-13)
    true, _ = out["blade0/elem4/velocity/z/fixed"]
    np.testing.assert_allclose(true, 2.0 * (1 + t) * sc[3] + 0.02, rtol=1e-13)
    true, _ = out["blade0/elem4/position/y/rotating"]
    np.testing.assert_allclose(true, 3.0 * (1 + t) * sc[3] + 0.01, rtol=1e-13)


def test_noise_statistics():
    out = sample_sensors(_fake_result(), [LAYOUT], 4, NOISE, np.random.default_rng(1))
    for name, (true, meas) in out.items():
        std = NOISE.velocity_std if "/velocity/" in name else NOISE.position_std
        e = meas - true
        # 20001 samples: the sample std has a relative standard error 1/sqrt(2n) = 0.5%,
        # the mean a standard error std/sqrt(n) = 0.007 std; 5 sigma bounds.
        np.testing.assert_allclose(e.std(), std, rtol=0.025, atol=0.0)
        assert abs(e.mean()) < 5.0 * std / np.sqrt(N_T)


def test_noise_is_seeded_and_channels_independent():
    res = _fake_result()
    a = sample_sensors(res, [LAYOUT], 4, NOISE, np.random.default_rng(NOISE.seed))
    b = sample_sensors(res, [LAYOUT], 4, NOISE, np.random.default_rng(NOISE.seed))
    c = sample_sensors(res, [LAYOUT], 4, NOISE, np.random.default_rng(NOISE.seed + 1))
    for name in a:
        np.testing.assert_array_equal(a[name][1], b[name][1])
        assert not np.array_equal(a[name][1], c[name][1])
    e0 = a["blade0/elem3/position/z/fixed"][1] - a["blade0/elem3/position/z/fixed"][0]
    e1 = a["blade1/elem3/position/z/fixed"][1] - a["blade1/elem3/position/z/fixed"][0]
    assert abs(np.corrcoef(e0, e1)[0, 1]) < 5.0 / np.sqrt(N_T)


def test_channel_shared_by_two_layouts_is_sampled_once():
    res = _fake_result()
    other = LayoutSpec("u", LAYOUT.sensors[:1])
    out = sample_sensors(res, [LAYOUT, other], 4, NOISE, np.random.default_rng(0))
    ref = sample_sensors(res, [LAYOUT], 4, NOISE, np.random.default_rng(0))
    assert out.keys() == ref.keys()
    for name in out:
        np.testing.assert_array_equal(out[name][1], ref[name][1])


def test_sensor_on_missing_body_is_rejected():
    bad = LayoutSpec("bad", (SensorSpec("elem5", "position", "z"),))
    with pytest.raises(ValueError, match="elem5"):
        sample_sensors(_fake_result(), [bad], 4, NOISE, np.random.default_rng(0))


# --- station sensors (strain, bending moment, acceleration) -------------------------------

ROOT = 0.5


def _station_result(n_t=2001):
    """A fake reference with the fields station sensors read: a 7 m blade at azimuth 0
    whose sections are pitched by 0.1 rad, nodes at the body-centre mesh plus 3.5 m."""
    from rotorid.reference.frames import rot_x

    res = _fake_result()
    t = np.linspace(0.0, 1.0, n_t)
    node_s = np.array([0.0, 1.75, 3.4, 3.6, 5.25, 7.0])
    elem_s = 0.5 * (node_s[:-1] + node_s[1:])
    n_n, n_e = node_s.size, elem_s.size
    rot = np.broadcast_to(rot_x(0.1), (n_t, N_B, n_n, 3, 3)).copy()
    acc = np.zeros((n_t, N_B, n_n, 3))
    acc[..., 0] = -(ROOT + node_s) * (1.0 + t[:, None, None])  # radial, growing in time
    acc[..., 2] = 0.3 * t[:, None, None]
    grav = np.zeros((n_t, 3))
    grav[:, 2] = -9.81
    curv = np.zeros((n_t, N_B, n_e, 3))
    curv[..., 1] = -1e-3 * elem_s * (1.0 + t[:, None, None])
    curv[..., 2] = 2e-4 * (1.0 + np.arange(N_B))[None, :, None]
    moment = curv * np.array([1.0, 4e5, 1.6e6])
    for name, value in (("node_s", node_s), ("node_radius", ROOT + node_s), ("rotation", rot),
                        ("acceleration", acc), ("gravity", grav), ("element_s", elem_s),
                        ("axial_strain", np.full((n_t, N_B, n_e), 2e-5)), ("curvature", curv),
                        ("section_moment", moment)):
        setattr(res, name, value)
    res.position = res.position[:n_t, :, [0, 1, 1, 2, 3, 4]]  # one node more, same time base
    for k in ("velocity", "position_rotating", "velocity_rotating"):
        setattr(res, k, getattr(res, k)[:n_t, :, [0, 1, 1, 2, 3, 4]])
    return res, t


def _st(quantity, direction, s, offset=None):
    return SensorSpec(None, quantity, direction, "local", radius=ROOT + s, gauge_offset=offset)


def test_station_signals_follow_the_sign_conventions():
    res, t = _station_result()
    lay = LayoutSpec("s", (_st("strain", "flap", 3.5, 0.05), _st("strain", "lag", 3.5, 0.1),
                           _st("bending_moment", "flap", 3.5), _st("bending_moment", "lag", 3.5),
                           _st("acceleration", "spanwise", 1.75),
                           _st("acceleration", "normal", 1.75),
                           _st("acceleration", "chordwise", 2.575)))
    out = sample_sensors(res, [lay], 4, NOISE, np.random.default_rng(0))
    kappa_y = -1e-3 * 3.5 * (1.0 + t)
    for b in range(N_B):
        kappa_z = 2e-4 * (1.0 + b)
        # upper-surface flap gauge: eps_xx + e kappa_y; leading-edge lag gauge: eps_xx - e kappa_z
        np.testing.assert_allclose(out[f"blade{b}/r4/strain/flap/local"][0],
                                   2e-5 + 0.05 * kappa_y, rtol=1e-12)
        np.testing.assert_allclose(out[f"blade{b}/r4/strain/lag/local"][0],
                                   2e-5 - 0.1 * kappa_z, rtol=1e-12)
        # flap moment -M_y (tip up positive), lag moment +M_z (tip forward positive)
        np.testing.assert_allclose(out[f"blade{b}/r4/bending_moment/flap/local"][0],
                                   -4e5 * kappa_y, rtol=1e-12)
        np.testing.assert_allclose(out[f"blade{b}/r4/bending_moment/lag/local"][0],
                                   1.6e6 * kappa_z, rtol=1e-12)
        # accelerometer at a node: R^T (a - g) in the pitched section axes
        c, s = np.cos(0.1), np.sin(0.1)
        a_z = 0.3 * t + 9.81
        np.testing.assert_allclose(out[f"blade{b}/r2.25/acceleration/spanwise/local"][0],
                                   -(ROOT + 1.75) * (1.0 + t), rtol=1e-12)
        np.testing.assert_allclose(out[f"blade{b}/r2.25/acceleration/normal/local"][0],
                                   c * a_z, rtol=1e-12)
        # between nodes: the linear interpolation of the nodal accelerations
        np.testing.assert_allclose(out[f"blade{b}/r3.075/acceleration/chordwise/local"][0],
                                   s * a_z, rtol=1e-12)


def test_station_noise_uses_the_quantity_std():
    res, _ = _station_result(20001)
    noise = NoiseSpec(position_std=1e-3, velocity_std=1e-2, seed=7, strain_std=3e-6,
                      moment_std=20.0, acceleration_std=0.7)
    lay = LayoutSpec("s", (_st("strain", "flap", 3.5, 0.05), _st("bending_moment", "lag", 3.5),
                           _st("acceleration", "normal", 1.75)))
    out = sample_sensors(res, [lay], 4, noise, np.random.default_rng(2))
    for name, (true, meas) in out.items():
        quantity = name.split("/")[2]
        # 20001 samples: relative standard error of the sample std 0.5 %, 5 sigma
        np.testing.assert_allclose((meas - true).std(), noise.std(quantity), rtol=0.025, atol=0.0)


def test_kinematic_noise_is_bit_identical_when_station_sensors_are_added():
    res, _ = _station_result()
    kin = LayoutSpec("k", LAYOUT.sensors)
    mixed = LayoutSpec("m", (_st("strain", "flap", 3.5, 0.05), *LAYOUT.sensors,
                             _st("acceleration", "normal", 1.75)))
    rng = np.random.default_rng(NOISE.seed)
    alone = sample_sensors(res, [kin], 4, NOISE, np.random.default_rng(NOISE.seed))
    both = sample_sensors(res, [mixed], 4, NOISE, np.random.default_rng(NOISE.seed))
    # today's rule, written out: one draw per channel in layout, sensor, blade order
    for s in LAYOUT.sensors:
        std = NOISE.position_std if s.quantity == "position" else NOISE.velocity_std
        for b in range(N_B):
            name = s.channel_name(b)
            expected = alone[name][0] + rng.normal(0.0, std, size=alone[name][0].shape)
            np.testing.assert_array_equal(alone[name][1], expected)
            np.testing.assert_array_equal(both[name][1], alone[name][1])
    assert list(both)[:2] == ["blade0/r4/strain/flap/local", "blade1/r4/strain/flap/local"]


def test_gauge_off_the_element_midpoints_is_rejected():
    res, _ = _station_result()
    lay = LayoutSpec("s", (_st("strain", "flap", 3.0, 0.05),))
    with pytest.raises(ValueError, match=r"no element centred on the strain station at radius 3\.5"):
        sample_sensors(res, [lay], 4, NOISE, np.random.default_rng(0))


# --- the reference mesh -----------------------------------------------------------------


def test_mesh_without_station_sensors_is_the_uniform_one():
    from rotorid.reference.mesh import blade_mesh

    for n in (2, 5, 9, 17):
        mesh = blade_mesh(6.988, n)
        np.testing.assert_array_equal(mesh.node_s, np.linspace(0.0, 6.988, n))


def test_mesh_puts_gauges_at_element_midpoints_and_accelerometers_on_nodes():
    from rotorid.reference.mesh import GAUGE_HALF_LENGTH, blade_mesh

    L, n = 7.0, 5
    h = L / (n - 1)
    gauges = [0.05, 1.4, 2.8, 2.9, 4.2, 5.6, 6.9]
    accels = [2.8, 3.5, 4.25, 7.0]
    mesh = blade_mesh(L, n, gauges, accels)
    mid = mesh.element_s
    np.testing.assert_allclose(mid[mesh.gauge_element], gauges, rtol=0.0, atol=1e-12)
    lengths = np.diff(mesh.node_s)
    assert np.all(lengths[mesh.gauge_element] <= 2.0 * GAUGE_HALF_LENGTH * h + 1e-12)
    assert np.all(lengths <= h + 1e-12) and np.all(lengths > 0.0)
    assert mesh.node_s[0] == 0.0 and mesh.node_s[-1] == L
    for a in (3.5, 4.25, 7.0):  # not at a gauge: a node
        assert np.min(np.abs(mesh.node_s - a)) < 1e-12
    # at a gauge station (2.8): the gauge element's midpoint, no node there
    assert np.min(np.abs(mesh.node_s - 2.8)) > 0.01


@pytest.mark.parametrize(("gauges", "accels", "match"), [
    ([0.0], [], "radius 0.4 m is too close to the blade root"),
    ([7.0], [], "radius 7.4 m is too close"),
    ([3.0, 3.001], [], "radius 3.4 m is too close"),
    ([7.5], [], "off the blade"),
])
def test_mesh_rejects_unresolvable_stations(gauges, accels, match):
    from rotorid.reference.mesh import blade_mesh

    with pytest.raises(ValueError, match=match):
        blade_mesh(7.0, 5, gauges, accels, root_radius=0.4)


@pytest.mark.parametrize(("radius", "reason"), [
    (0.432, "too close to the blade root"),  # a gauge at the very pitch bearing
    (7.42, "too close to the blade root, the tip"),
])
def test_config_rejects_a_gauge_the_reference_cannot_resolve(paper_dict, radius, reason):
    from rotorid.config import ConfigError, parse_config

    paper_dict["sensors"]["layouts"]["gauges"] = [
        {"quantity": "strain", "direction": "flap", "radius": 2.0},
        {"quantity": "bending_moment", "direction": "lag", "radius": radius},
    ]
    with pytest.raises(ConfigError) as exc:
        parse_config(paper_dict)
    problems = {loc: (value, why) for loc, value, why in exc.value.problems}
    assert "sensors.layouts.gauges.1.radius" in problems, problems
    assert reason in problems["sensors.layouts.gauges.1.radius"][1]
    # 2 cm outboard of the bearing is a valid root gauge
    paper_dict["sensors"]["layouts"]["gauges"][1]["radius"] = 0.452
    parse_config(paper_dict)


def test_centrifugal_stretch_is_the_bar_closed_form():
    # Linear bar elements with consistent loads are exact at the nodes in 1D:
    # u(s) = m Omega^2 / (2 EA) [R^2 s - ((r0 + s)^3 - r0^3) / 3], R = r0 + L.
    from rotorid.reference.exudyn_model import centrifugal_stretch

    r0, L, m, ea, omega = 0.432, 6.988, 11.84, 5.69e8, 2.0 * np.pi
    node_s = np.array([0.0, 0.3, 1.7, 1.9, 4.0, 6.0, L])
    u = centrifugal_stretch(node_s, np.full(6, m), np.full(6, ea), r0, omega)
    R = r0 + L
    exact = m * omega**2 / (2.0 * ea) * (R**2 * node_s - ((r0 + node_s) ** 3 - r0**3) / 3.0)
    np.testing.assert_allclose(u, exact, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize(("gauges", "accels"), [
    ([0.1095], []),                 # a gauge element that would end 1 mm short of the root
    ([2.0, 2.2195], []),            # two gauges whose default elements leave a 1 mm gap
    ([3.0], [3.1099]),              # an accelerometer 1 mm outside a gauge element
    ([], [1e-6, 6.9999, 3.0, 3.0001]),  # accelerometers crowding the root, the tip, each other
    ([1.0, 1.11], [1.2]),
    ([3.0], [3.002]),               # an accelerometer next to a gauge: inside its element
])
def test_mesh_has_no_sliver_elements(gauges, accels):
    from rotorid.reference.mesh import MIN_GAUGE_LENGTH, blade_mesh

    L = 7.0
    mesh = blade_mesh(L, 5, gauges, accels)
    assert np.diff(mesh.node_s).min() >= 0.5 * MIN_GAUGE_LENGTH * L - 1e-12
    np.testing.assert_allclose(mesh.element_s[mesh.gauge_element], gauges, rtol=0.0, atol=1e-12)


def test_fine_base_mesh_still_takes_gauges():
    from rotorid.reference.mesh import blade_mesh

    mesh = blade_mesh(7.0, 65, [1.0, 3.5], [5.0])
    np.testing.assert_allclose(mesh.element_s[mesh.gauge_element], [1.0, 3.5], atol=1e-12)
    assert np.diff(mesh.node_s).max() <= 7.0 / 64 + 1e-12
