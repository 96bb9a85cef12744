"""Strain, bending moment and acceleration of the Exudyn reference against closed forms."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rotorid.config import load_problem, repo_root
from rotorid.reference.sensors import (
    flap_lag_moment,
    gauge_strain,
    interpolate_along_span,
    sample_sensors,
    specific_force,
    station_signal,
)
from rotorid.spec import LayoutSpec, NoiseSpec, ReferenceSpec, SensorSpec, SimulationSpec

pytestmark = pytest.mark.exudyn
pytest.importorskip("exudyn")

from rotorid.reference.exudyn_model import (  # noqa: E402
    simulate_reference,
    solve_static_sections,
)
from rotorid.reference.mesh import GAUGE_HALF_LENGTH  # noqa: E402


@pytest.fixture(scope="module")
def paper():
    return load_problem(repo_root() / "configs" / "paper.yaml")


def _uniform(blade, **values):
    return dataclasses.replace(blade, **{k: np.full_like(blade.EA, v) for k, v in values.items()})


def _cantilever(paper, **scale):
    """One non-rotating clamped blade at zero pitch, uniform, EIzz = 4 EIyy."""
    blade = paper.rotor.blade
    props = {k: float(getattr(blade, k)[0]) for k in
             ("mass_per_length", "EA", "GAy", "GAz", "GJ", "EIyy", "chord")}
    props["EIzz"] = 4.0 * props["EIyy"]
    for k, f in scale.items():
        props[k] *= f
    blade = _uniform(blade, **props)
    return dataclasses.replace(paper.rotor, n_blades=1, hinges=(), omega=0.0, collective=0.0,
                               blade=blade)


def _gauges(rotor, spans, quantity, direction, offset=None):
    return tuple(SensorSpec(None, quantity, direction, "local", radius=rotor.root_radius + s,
                            gauge_offset=offset) for s in spans)


def test_static_cantilever_root_strain_and_moment_under_tip_loads(paper):
    rotor = _cantilever(paper)
    L, e = rotor.blade.length, 0.05
    spans = (0.02, 0.5 * L, 0.9 * L)  # 0.02 m: a gauge at the root
    sensors = (_gauges(rotor, spans, "strain", "flap", e) + _gauges(rotor, spans, "strain", "lag", e)
               + _gauges(rotor, spans, "bending_moment", "flap")
               + _gauges(rotor, spans, "bending_moment", "lag"))
    layout = LayoutSpec("g", sensors)
    eiyy, eizz = float(rotor.blade.EIyy[0]), float(rotor.blade.EIzz[0])
    F = 50.0  # N: tip deflection L / 600, linear regime
    for force, direction, ei in (([0.0, 0.0, F], "flap", eiyy), ([0.0, F, 0.0], "lag", eizz)):
        st = solve_static_sections(rotor, paper.reference, [layout], np.array(force), False)
        k = [int(np.argmin(np.abs(st.element_s - s))) for s in spans]
        np.testing.assert_allclose(st.element_s[k], spans, rtol=0.0, atol=1e-12)
        moment = flap_lag_moment(st.section_moment[0, k], direction)
        strain = gauge_strain(st.axial_strain[0, k], st.curvature[0, k], direction, e)
        # An upward (leading) tip force bends the tip up (forward): positive flap (lag)
        # moment M = F (L - s), which compresses the upper surface (leading-edge side):
        # eps = -e M / EI. 1e-3: Euler-Bernoulli oracle; shear and the geometric
        # nonlinearity of a deflection of L / 600 are far smaller, and a two-node element's
        # moment is exact at its midpoint for a linear moment.
        expected = F * (L - np.array(spans))
        np.testing.assert_allclose(moment, expected, rtol=1e-3, atol=0.0)
        np.testing.assert_allclose(strain, -e * expected / ei, rtol=1e-3, atol=1e-12)
        other = "lag" if direction == "flap" else "flap"
        assert np.all(np.abs(flap_lag_moment(st.section_moment[0, k], other)) < 1e-6 * F * L)


def test_static_moment_equals_the_moment_of_the_outboard_weight(paper):
    # Gravity on the clamped blade: the moment at s is that of the outboard weight,
    # -w (L - s)^2 / 2 (tip bent down: negative flap moment). A two-node element carries
    # the mean of its nodal moments, off the midpoint value by w l^2 / 8 for an element of
    # length l: the gauge elements (l = h / 8) are within that bound, the base elements
    # (l = h) of the uniform mesh are not.
    rotor = _cantilever(paper)
    L = rotor.blade.length
    w = float(rotor.blade.mass_per_length[0]) * rotor.gravity
    spans = (0.1 * L, 0.35 * L, 0.6 * L, 0.85 * L)
    layout = LayoutSpec("g", _gauges(rotor, spans, "bending_moment", "flap"))
    st = solve_static_sections(rotor, paper.reference, [layout])
    k = [int(np.argmin(np.abs(st.element_s - s))) for s in spans]
    moment = flap_lag_moment(st.section_moment[0, k], "flap")
    expected = -w * (L - np.array(spans)) ** 2 / 2.0
    h = L / (paper.reference.nodes_per_blade - 1)
    bound = w * (2.0 * GAUGE_HALF_LENGTH * h) ** 2 / 8.0
    # 1e-3 relative on top of the element bound: geometric nonlinearity of the L/80 droop
    np.testing.assert_allclose(moment, expected, rtol=1e-3, atol=1.05 * bound)
    base = solve_static_sections(rotor, paper.reference)
    m_base = flap_lag_moment(base.section_moment[0], "flap")
    assert np.all(np.abs(m_base + w * (L - base.element_s) ** 2 / 2.0) > 5.0 * bound)


def test_rigidly_spinning_blade_reads_minus_omega_squared_r_and_plus_g(paper):
    # A clamped, very stiff blade turning at Omega under gravity: every point moves on its
    # circle, a = -Omega^2 r e_r, so the specific force f = R^T (a - g) reads -Omega^2 r
    # spanwise, 0 chordwise and +g along the normal (level blade). Spectral radius 0
    # annihilates the stiff blade's axial start-up transient (about 2.5 kHz) within a few
    # steps; gravity ramps in over 0.1 s, slowly for its 66 Hz first bending mode.
    rotor = _cantilever(paper, EA=1e3, GAy=1e3, GAz=1e3, GJ=1e3, EIyy=1e3)
    rotor = dataclasses.replace(rotor, omega=paper.rotor.omega)
    R0, L = rotor.root_radius, rotor.blade.length
    spans = np.array([0.0, 0.3 * L, 0.55 * L, 0.8 * L, L])
    accels = tuple(SensorSpec(None, "acceleration", d, "local", radius=R0 + s)
                   for s in spans for d in ("spanwise", "chordwise", "normal"))
    # a gauge at 0.55 L too: that accelerometer sits inside a gauge element, between nodes
    gauge = SensorSpec(None, "strain", "flap", "local", radius=R0 + 0.55 * L, gauge_offset=0.05)
    layout = LayoutSpec("a", (*accels, gauge))
    sim = SimulationSpec(dt=1e-3, duration=0.25, gravity_ramp=0.1, aero_ramp=0.0)
    ref = ReferenceSpec(spectral_radius=0.0)
    res = simulate_reference(rotor, paper.aero, ref, sim, "gravity", layouts=[layout])
    assert not np.any(np.isclose(res.node_s, 0.55 * L, rtol=0.0, atol=1e-6))
    out = sample_sensors(res, [layout], 4, NoiseSpec(1e-3, 1e-3, 0), np.random.default_rng(0))
    late = res.time > 0.1
    omega, g = rotor.omega, rotor.gravity
    for s in spans:
        name = f"blade0/r{R0 + s:.6g}/acceleration/{{}}/local"
        span, chord, normal = (out[name.format(d)][0][late]
                               for d in ("spanwise", "chordwise", "normal"))
        # 2e-3 of Omega^2 R: the remaining elastic stretch and droop of the stiff blade
        # (1e-5 of r) and the integrator's 1e-3 residual start-up oscillation
        tol = 2e-3 * omega**2 * rotor.radius
        np.testing.assert_allclose(span, -omega**2 * (R0 + s), rtol=0.0, atol=tol)
        np.testing.assert_allclose(chord, 0.0, rtol=0.0, atol=tol)
        np.testing.assert_allclose(normal, g, rtol=0.0, atol=2e-2 * g)


def test_specific_force_is_rotated_acceleration_minus_gravity():
    rng = np.random.default_rng(4)
    a, g = rng.normal(size=(5, 3)), np.array([0.0, 0.0, -9.81])
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rot = np.broadcast_to(q, (5, 3, 3))
    np.testing.assert_allclose(specific_force(a, g, rot), (a - g) @ q, rtol=1e-14, atol=1e-14)
    # a level blade at rest reads +g along its normal
    np.testing.assert_allclose(specific_force(np.zeros(3), g, np.eye(3)), [0.0, 0.0, 9.81])


def test_moment_equals_the_moment_of_the_outboard_loads_on_a_turning_blade(paper):
    # D'Alembert: at every instant the section moment at s balances the moment about the
    # station of the outboard blade's gravity and inertial forces m (g - a), integrated
    # from the reference's own nodal positions and accelerations (the centrifugal part
    # dominates: this checks the accelerations as much as the moments). Flap, lag and
    # gravity are all in play during and after the 0.5 s ramp. The axial force balances
    # the same loads along the span.
    rotor = dataclasses.replace(paper.rotor, n_blades=1)
    R0, L = rotor.root_radius, rotor.blade.length
    spans = np.array([0.25 * L, 0.6 * L])
    layout = LayoutSpec("m", tuple(SensorSpec(None, "bending_moment", d, "local", radius=R0 + s)
                                   for s in spans for d in ("flap", "lag")))
    sim = SimulationSpec(dt=1e-3, duration=1.0, gravity_ramp=0.5, aero_ramp=0.5)
    res = simulate_reference(rotor, paper.aero, paper.reference, sim, "gravity",
                             layouts=[layout])
    x, wq = np.polynomial.legendre.leggauss(4)
    k_t = np.searchsorted(res.time, [0.6, 0.8, 1.0])
    for s in spans:
        pieces = np.unique(np.concatenate([[s], res.node_s[res.node_s > s]]))
        a_, b_ = pieces[:-1, None], pieces[1:, None]
        q_s = (0.5 * (a_ + b_) + 0.5 * (b_ - a_) * x).ravel()
        q_w = (0.5 * (b_ - a_) * wq).ravel()
        m = rotor.blade.at("mass_per_length", q_s)
        for k in k_t:
            p = interpolate_along_span(res.position[k:k + 1], res.node_s, q_s)[0, 0]
            acc = interpolate_along_span(res.acceleration[k:k + 1], res.node_s, q_s)[0, 0]
            p_g = interpolate_along_span(res.position[k:k + 1], res.node_s, np.array([s]))[0, 0]
            f = (m * q_w)[:, None] * (res.gravity[k] - acc)
            m_ext = np.cross(p - p_g, f).sum(axis=0)
            e = int(np.argmin(np.abs(res.element_s - s)))
            rot = res.rotation[k, 0, e]  # close to the section frame at s (short element)
            flap = flap_lag_moment(res.section_moment[k, 0, e], "flap")
            lag = flap_lag_moment(res.section_moment[k, 0, e], "lag")
            # 1 N m (0.3 % of the 320 N m peak): the gauge element's mean-of-nodes moment
            # (w l^2 / 8 = 0.7 N m) and the sections' rotary inertia, left out above
            np.testing.assert_allclose([flap, lag], [-m_ext @ rot[:, 1], m_ext @ rot[:, 2]],
                                       rtol=0.0, atol=1.0)
            # the gauges' axial strain: EA eps_xx is the outboard (mostly centrifugal)
            # tension, which the axial start-up vibration makes vary by 7 % here; 3e-4:
            # 1 N of 12 kN between the consistent mass and this quadrature
            n_ext = f.sum(axis=0) @ rot[:, 0]
            np.testing.assert_allclose(res.axial_strain[k, 0, e] * rotor.blade.at("EA", s),
                                       n_ext, rtol=3e-4, atol=0.0)


def test_first_acceleration_sample_is_the_consistent_initial_one(paper):
    # Gravity switched on at t = 0 on the unstressed, non-rotating cantilever: at that
    # instant nothing holds the blade up yet, so away from the clamp it falls freely and a
    # normal accelerometer reads f = a - g = 0, not the +g a zero placeholder would give.
    # The consistent mass couples each node to its neighbours, so the clamp's influence
    # decays by about (2 - sqrt 3) = 0.27 per element: 27 % of g at the first free node,
    # 2 % at 0.75 L and 1 % at the tip of the 5-node blade.
    rotor = _cantilever(paper)
    L, R0 = rotor.blade.length, rotor.root_radius
    layout = LayoutSpec("a", tuple(SensorSpec(None, "acceleration", "normal", "local",
                                              radius=R0 + f * L) for f in (0.75, 1.0)))
    sim = SimulationSpec(dt=1e-3, duration=0.01, gravity_ramp=0.0, aero_ramp=0.0)
    res = simulate_reference(rotor, paper.aero, paper.reference, sim, "gravity",
                             layouts=[layout])
    out = sample_sensors(res, [layout], 4, NoiseSpec(1e-3, 1e-3, 0), np.random.default_rng(0))
    for f in (0.75, 1.0):
        normal = out[f"blade0/r{R0 + f * L:.6g}/acceleration/normal/local"][0]
        np.testing.assert_allclose(normal[0], 0.0, rtol=0.0, atol=0.03 * rotor.gravity)
    np.testing.assert_allclose(res.gravity[0], [0.0, 0.0, -rotor.gravity], rtol=0.0, atol=0.0)


def test_node_accelerations_are_exudyns_own_sensor_output(paper):
    # The reference reads the integrator's ODE2 accelerations each step; they must be what
    # Exudyn's SensorNode(Acceleration) reports for the same nodes at every grid time.
    import exudyn

    from rotorid.reference.exudyn_model import NodeStates, _build, _settings
    from rotorid.reference.solve import solve_with_step_loads

    rotor = dataclasses.replace(paper.rotor, n_blades=1)
    sim = SimulationSpec(dt=1e-3, duration=0.05, gravity_ramp=0.02, aero_ramp=0.02)
    mbs = exudyn.SystemContainer().AddSystem()
    ii = exudyn.itemInterface
    _, blades, _ = _build(mbs, rotor, paper.reference, None)
    loads = [mbs.AddLoad(ii.LoadMassProportional(
        markerNumber=mbs.AddMarker(ii.MarkerBodyMass(bodyNumber=beam)), loadVector=[0.0] * 3))
        for beam in blades[0].beams]
    sensors = [mbs.AddSensor(ii.SensorNode(nodeNumber=f.node, storeInternal=True,
                                           outputVariableType=exudyn.OutputVariableType.Acceleration))
               for f in blades[0].nodes]
    mbs.Assemble()
    states = NodeStates.build(mbs, blades[0].nodes)
    _, _, a_hist, _ = solve_with_step_loads(mbs, _settings(exudyn, paper.reference, sim), rotor,
                                            sim, loads, [], None, None, "test")
    mine = states.acceleration(a_hist)
    for i, sensor in enumerate(sensors):
        d = np.asarray(mbs.GetSensorStoredData(sensor))
        np.testing.assert_allclose(d[:, 0], sim.time, rtol=0.0, atol=1e-12)
        np.testing.assert_array_equal(mine[:, i], d[:, 1:])
    assert np.abs(mine[1:, -1, :2]).max() > 100.0  # the tip is pulled inwards: not all zeros


def test_prestressed_start_has_no_spin_up_vibration(paper):
    # Straight and unstressed at t = 0, the turning blade rings axially at about 250 Hz
    # (tip spanwise specific force +-125 m/s2 in the first 0.2 s); started in its own
    # centrifugal equilibrium it does not, and its gauges read the steady tension at once.
    from rotorid.reference.exudyn_model import centrifugal_stretch

    rotor = dataclasses.replace(paper.rotor, n_blades=1, gravity=0.0)  # pure spin
    R0, L = rotor.root_radius, rotor.blade.length
    layout = LayoutSpec("a", (SensorSpec(None, "acceleration", "spanwise", "local",
                                         radius=rotor.radius),))
    sim = SimulationSpec(dt=1e-3, duration=0.2, gravity_ramp=0.2, aero_ramp=0.2)
    spread = {}
    for pre in (False, True):
        ref = dataclasses.replace(paper.reference, prestressed_start=pre)
        res = simulate_reference(rotor, paper.aero, ref, sim, "gravity", layouts=[layout])
        f = station_signal(res, layout.sensors[0])[:, 0]
        spread[pre] = f[res.time > 0.05].std()
    assert spread[False] > 50.0
    # 0.05 m/s2, a tenth of the default accelerometer noise
    assert spread[True] < 0.05
    # the tip node sits stretched on its circle: -Omega^2 (R + u_tip)
    m = rotor.blade.at("mass_per_length", res.element_s)
    ea = rotor.blade.at("EA", res.element_s)
    u = centrifugal_stretch(res.node_s, m, ea, R0, rotor.omega)
    np.testing.assert_allclose(f[res.time > 0.05], -rotor.omega**2 * (R0 + L + u[-1]),
                               rtol=0.0, atol=0.05)
    # element strains at t = 0 are the static ones, (u_{e+1} - u_e) / l_e
    np.testing.assert_allclose(res.axial_strain[0, 0], np.diff(u) / np.diff(res.node_s),
                               rtol=1e-6, atol=0.0)
