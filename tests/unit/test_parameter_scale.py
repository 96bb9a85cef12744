"""user_model.parameter_scale: the user's model error, never the reference's."""

from __future__ import annotations

import numpy as np
import pytest

from rotorid.config import ConfigError, parse_config, section_hash, to_problem
from rotorid.multibody.system import build_user_model


def _problems(data: dict) -> list[tuple[str, str, str]]:
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    return exc.value.problems


def test_scale_reaches_the_user_model_only(paper_dict):
    """Element stiffness is linear in EI (seed eq. 6: compliances add), body mass linear in
    the mass per length: a 1.1 x EIyy and 0.9 x mass user model has exactly those factors,
    while the problem's rotor (what the reference is built from) keeps the config's."""
    base = to_problem(parse_config(paper_dict))
    paper_dict["user_model"]["parameter_scale"] = {"EIyy": 1.1, "mass": 0.9,
                                                   "hinge_damping": 2.0}
    pb = to_problem(parse_config(paper_dict))
    np.testing.assert_array_equal(pb.rotor.blade.EIyy, base.rotor.blade.EIyy)
    assert pb.rotor.blade.mass == base.rotor.blade.mass
    um0 = build_user_model(base.rotor, base.user_model)
    um1 = build_user_model(pb.rotor, pb.user_model)
    # columns: axial, shear y, shear z, torsion, bending about y (flap), about z (lag)
    np.testing.assert_allclose(um1.stiffness[:, 4], 1.1 * um0.stiffness[:, 4], rtol=1e-14)
    np.testing.assert_array_equal(um1.stiffness[:, [0, 1, 2, 3, 5]],
                                  um0.stiffness[:, [0, 1, 2, 3, 5]])
    np.testing.assert_allclose(um1.bodies.mass, 0.9 * um0.bodies.mass, rtol=1e-14)
    np.testing.assert_allclose(um1.chain.damping, 2.0 * um0.chain.damping, rtol=1e-14)


def test_lift_slope_scale_and_cache_keys(paper_dict):
    """The lift slope factor is the user's aerodynamics; the stages that read the user's
    model (user model, estimate, lift) get new cache keys, the reference keeps its own."""
    from rotorid.spec import user_aero

    base_cfg = parse_config(paper_dict)
    paper_dict["user_model"]["parameter_scale"] = {"lift_slope": 0.95}
    cfg = parse_config(paper_dict)
    pb = to_problem(cfg)
    assert user_aero(pb.aero, pb.user_model.parameter_scale).lift_slope == pytest.approx(
        0.95 * pb.aero.lift_slope, rel=1e-15)
    assert pb.aero.lift_slope == to_problem(base_cfg).aero.lift_slope
    for stage in ("simulate-user-model", "reconstruct-lift"):
        assert section_hash(cfg, stage) != section_hash(base_cfg, stage), stage
    assert section_hash(cfg, "estimate", layout="table2") != section_hash(
        base_cfg, "estimate", layout="table2")
    assert section_hash(cfg, "simulate-reference") == section_hash(base_cfg,
                                                                   "simulate-reference")


def test_identity_scale_is_no_scale(paper_dict):
    paper_dict["user_model"]["parameter_scale"] = {"EIyy": 1.0}
    assert to_problem(parse_config(paper_dict)).user_model.parameter_scale == ()


@pytest.mark.parametrize(("value", "field"), [
    ({"EIxx": 1.1}, "user_model.parameter_scale.EIxx"),
    ({"EIyy": 0.0}, "user_model.parameter_scale.EIyy"),
    ({"mass": -1.0}, "user_model.parameter_scale.mass"),
    ({"GJ": "1.1"}, "user_model.parameter_scale.GJ"),
])
def test_bad_scale_names_the_field(paper_dict, value, field):
    paper_dict["user_model"]["parameter_scale"] = value
    assert field in [loc for loc, _, _ in _problems(paper_dict)]
