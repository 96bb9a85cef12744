"""Config validation: every bad input names its field, value and reason."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rotorid.config import (
    ConfigError,
    load_config,
    parse_config,
    section_hash,
    to_problem,
)
from tests.conftest import ROOT


def _problems(data: dict) -> list[tuple[str, str, str]]:
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    return exc.value.problems


def test_paper_config_is_table1():
    """The shipped paper config carries the seed's Table 1 and flight condition."""
    p = to_problem(load_config(ROOT / "configs" / "paper.yaml"))
    r = p.rotor
    assert r.n_blades == 2
    assert math.isclose(r.radius, 7.420)
    assert math.isclose(r.blade.length, 6.988)
    assert math.isclose(r.blade.mass, 82.76, rel_tol=1e-12)
    assert math.isclose(r.root_radius, 0.432, abs_tol=1e-12)
    assert [(h.kind, h.offset, h.damping) for h in r.hinges] == [
        ("lag", 0.269, 7.5e3),
        ("flap", 0.289, 7.5e3),
        ("pitch", 0.432, 0.0),
    ]
    assert math.isclose(r.omega, 2 * math.pi)  # 60 rpm
    assert math.isclose(r.collective, math.radians(3.0))
    np.testing.assert_allclose(r.blade.EA, 5.69e8)
    np.testing.assert_allclose(r.blade.GJ, 8.4e5)
    t2 = [(s.body, s.quantity, s.direction) for s in p.layout("table2").sensors]
    assert sorted(t2) == sorted(
        [("elem3", "position", "z"), ("elem4", "position", "z"),
         ("elem3", "velocity", "z"), ("elem4", "velocity", "z")]
    )
    t3 = [(s.body, s.quantity, s.direction) for s in p.layout("table3").sensors]
    assert sorted(t3) == sorted(t2 + [("elem4", "position", "y")])
    assert p.filter.unknown_inputs == ("elem3", "elem4")
    assert p.filter.initial_hinge_angles == ()


def test_initial_hinge_angles_become_radians(paper_dict):
    paper_dict["filter"]["initial_hinge_angles_deg"] = {"flap": -1.5, "lag": 2.0}
    p = to_problem(parse_config(paper_dict))
    assert dict(p.filter.initial_hinge_angles) == pytest.approx(
        {"flap": math.radians(-1.5), "lag": math.radians(2.0)})


@pytest.mark.parametrize(
    ("mutate", "field", "reason_part"),
    [
        (lambda d: d["blade"].__setitem__("mass", "heavy"), "blade.mass", "number"),
        (lambda d: d["blade"].__setitem__("EA", -1.0), "blade.EA", "greater than 0"),
        (lambda d: d["blade"].__setitem__("colour", "red"), "blade.colour", "unknown key"),
        (lambda d: d["simulation"].__setitem__("dt", 0.0), "simulation.dt", "greater than 0"),
        (lambda d: d["simulation"].__setitem__("duration", 1.0), "simulation.duration", "ramp"),
        (lambda d: d["user_model"].__setitem__("bodies_per_blade", 1),
         "user_model.bodies_per_blade", "greater than or equal to 2"),
        (lambda d: d["rotor"]["hinges"][0].__setitem__("offset", 0.3), "rotor.hinges",
         "strictly increase"),
        (lambda d: d["rotor"]["hinges"][2].__setitem__("offset", 0.5), "rotor.hinges",
         "outboard of the blade root"),
        (lambda d: d["sensors"]["layouts"]["table2"][1].__setitem__("body", "elem7"),
         "sensors.layouts.table2.1.body", "no such body"),
        (lambda d: d["sensors"]["layouts"]["table3"][0].__setitem__("direction", "w"),
         "sensors.layouts.table3.0.direction", "'x', 'y', 'z'"),
        (lambda d: d["sensors"]["layouts"]["table3"][0].__setitem__("quantity", "strain"),
         "sensors.layouts.table3.0.body", "sits at a radius"),
        (lambda d: d["filter"].__setitem__("unknown_inputs", ["elem3", "elem5"]),
         "filter.unknown_inputs.1", "no such body"),
        (lambda d: d["aero"].__setitem__("lift_model", "polar"), "aero", "polar_file"),
        (lambda d: d["filter"].__setitem__("initial_hinge_angles_deg", {"pitch": 1.0}),
         "filter.initial_hinge_angles_deg.pitch.[key]", "'lag' or 'flap'"),
        (lambda d: (d["rotor"]["hinges"].pop(0),
                    d["filter"].__setitem__("initial_hinge_angles_deg", {"lag": 1.0})),
         "filter.initial_hinge_angles_deg.lag", "no free lag hinge"),
        (lambda d: d["filter"].__setitem__("initial_hinge_angles_deg", {"flap": 95.0}),
         "filter.initial_hinge_angles_deg.flap", "between -90 and 90"),
        (lambda d: d["filter"].__setitem__("gain", "constant"), "filter.gain",
         "'steady' or 'full'"),
        (lambda d: d["filter"].__setitem__("steady_tolerance", 1.5),
         "filter.steady_tolerance", "less than or equal to 1"),
    ],
)
def test_invalid_field_is_named(paper_dict, mutate, field, reason_part):
    mutate(paper_dict)
    problems = _problems(paper_dict)
    locs = [p[0] for p in problems]
    assert field in locs, problems
    reason = next(r for loc, _v, r in problems if loc == field)
    assert reason_part in reason


def test_several_errors_reported_together(paper_dict):
    paper_dict["blade"]["mass"] = -3
    paper_dict["noise"]["seed"] = "x"
    locs = {p[0] for p in _problems(paper_dict)}
    assert {"blade.mass", "noise.seed"} <= locs


def test_malformed_yaml_names_line(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("rotor:\n  n_blades: 2\n  radius: [7.42\n")
    with pytest.raises(ConfigError) as exc:
        load_config(p)
    (loc, where, reason), = exc.value.problems
    assert loc == "<yaml>"
    assert "line" in where
    assert "malformed YAML" in reason


def test_section_hash_only_sees_read_sections(paper_dict):
    base = parse_config(paper_dict)
    paper_dict["report"]["dpi"] = 300
    changed_report = parse_config(paper_dict)
    assert section_hash(base, "simulate-user-model") == section_hash(
        changed_report, "simulate-user-model"
    )
    assert section_hash(base, "report") != section_hash(changed_report, "report")
    paper_dict["blade"]["EA"] = 1e9
    changed_blade = parse_config(paper_dict)
    assert section_hash(base, "simulate-user-model") != section_hash(
        changed_blade, "simulate-user-model"
    )
    # The estimate stage reads only its own layout.
    paper_dict["sensors"]["layouts"]["table3"][0]["frame"] = "rotating"
    changed_t3 = parse_config(paper_dict)
    assert section_hash(changed_blade, "estimate", layout="table2") == section_hash(
        changed_t3, "estimate", layout="table2"
    )
    assert section_hash(changed_blade, "estimate", layout="table3") != section_hash(
        changed_t3, "estimate", layout="table3"
    )


def test_tabulated_distribution_keeps_total_mass(paper_dict):
    paper_dict["blade"]["distribution"] = {
        "span": [0.0, 3.0, 6.988],
        "mass_per_length": [20.0, 12.0, 6.0],
    }
    b = to_problem(parse_config(paper_dict)).rotor.blade
    assert math.isclose(b.mass, 82.76, rel_tol=1e-12)
    assert b.at("mass_per_length", 3.0) > b.at("mass_per_length", 6.0)


def test_distribution_must_end_at_blade_length(paper_dict):
    paper_dict["blade"]["distribution"] = {"span": [0.0, 5.0], "EA": [1e8, 1e8]}
    locs = [p[0] for p in _problems(paper_dict)]
    assert "blade" in locs


def test_dummy_measurements_per_layout(paper_dict):
    """filter.dummy_measurements: true/false for every layout or a list of layout names;
    an unknown name is refused naming the field and the known layouts."""
    p = to_problem(parse_config(paper_dict))
    assert p.filter.dummy_for("accel") and not p.filter.dummy_for("table3")
    paper_dict["filter"]["dummy_measurements"] = True
    assert to_problem(parse_config(paper_dict)).filter.dummy_for("table3")
    paper_dict["filter"]["dummy_measurements"] = ["table3", "acel"]
    probs = _problems(paper_dict)
    assert any(f == "filter.dummy_measurements.1" and "acel" in v and "accel" in r
               for f, v, r in probs), probs
