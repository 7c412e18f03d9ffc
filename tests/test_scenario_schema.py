"""Scenario schema: the paper files load, references are consistent, bad input is one line."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from fomav.errors import UserError
from fomav.scenario.expr import ExpressionError, evaluate
from fomav.scenario.reference import REFERENCE_TYPES, parse_reference
from fomav.scenario.schema import load_scenario
from fomav.scenario.validate import Ctx

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
PAPER = ("paper-nominal", "paper-increasing-amplitude", "paper-increasing-frequency")

MINIMAL = """\
name: t
duration: 2
reference: {type: hover, position: [0, 0, 1]}
"""


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    vehicles = tmp_path / "vehicles"
    if not vehicles.exists():
        vehicles.mkdir()
        (vehicles / "paper-quad.yaml").write_text(
            (SCENARIOS / "vehicles" / "paper-quad.yaml").read_text())
    return path


@pytest.mark.parametrize("name", PAPER)
def test_paper_scenarios_load(name):
    s = load_scenario(SCENARIOS / f"{name}.yaml")
    assert s.name == name
    assert s.rates.physics == 1000 and s.rates.control == 500 and s.rates.substeps == 2
    assert s.vehicle == (SCENARIOS / "vehicles" / "paper-quad.yaml").resolve()
    expected = {"paper-nominal": 8 * math.pi, "paper-increasing-amplitude": 80.0,
                "paper-increasing-frequency": 8 * math.pi}[name]
    assert s.duration == pytest.approx(expected, rel=1e-15)
    assert len(s.disturbances) == (0 if name == "paper-nominal" else 12)
    axes = [d["axis"] for d in s.disturbances]
    if axes:  # every axis gets its two windows (eq. 102's second D_phi is D_psi)
        assert sorted(axes) == sorted(["x", "y", "z", "phi", "theta", "psi"] * 2)


def test_defaults_and_expressions(tmp_path):
    s = load_scenario(write(tmp_path, MINIMAL.replace("duration: 2", "duration: 5/7*pi")))
    assert s.duration == pytest.approx(5 / 7 * math.pi)
    assert (s.home.lat, s.home.lon, s.home.alt) == (47.397742, 8.545594, 488.0)
    assert s.seed == 0 and s.controller.name == "foritsm" and s.disturbances == []
    assert s.initial_state.position == (0.0, 0.0, 0.0)
    assert evaluate("2*(pi - 1)/ 4") == pytest.approx((math.pi - 1) / 2)
    for bad in ("__import__('os')", "pi()", "1/0", "x", "2**2000**2"):
        with pytest.raises(ExpressionError):
            evaluate(bad)


def test_gains_path_or_inline(tmp_path):
    s = load_scenario(write(tmp_path, MINIMAL + "controller: {name: pid, gains: g.yaml}\n"))
    assert s.controller.name == "pid" and s.controller.gains_file == (tmp_path / "g.yaml")
    s = load_scenario(write(tmp_path, MINIMAL + "controller: {gains: {outer: {k: 2}}}\n"))
    assert s.controller.gains_overrides == {"outer": {"k": 2}}


@pytest.mark.parametrize("kind", sorted(REFERENCE_TYPES))
def test_reference_derivatives_are_consistent(kind):
    """vel/acc (and yaw rate/acc) match central differences of pos (and yaw)."""
    specs = {
        "hover": {"type": "hover", "position": [1, 2, 3], "yaw": 0.3},
        "step": {"type": "step", "steps": [{"t": 10, "position": [0, 1, 1]}]},
        "helix": {"type": "helix", "radius": 1.5, "omega": 0.7, "climb": 0.2, "phase": 0.3,
                  "yaw": {"amplitude": 0.5, "omega": 0.5, "offset": 0.1}},
        "figure8": {"type": "figure8", "a": 2, "b": 1, "omega": 0.8,
                    "yaw": {"amplitude": 0.4, "omega": 1.0}},
        "waypoints": {"type": "waypoints", "points": [
            {"t": 0, "position": [0, 0, 1], "yaw": 0.5}, {"t": 1.5, "position": [1, 0.5, 1.2]},
            {"t": 5, "position": [2, 2, 1], "yaw": -0.5}, {"t": 9, "position": [0, 1, 2]}]},
        "takeoff_land": {"type": "takeoff_land", "start": 0.1, "altitude": 1.0, "hold": 1.0},
    }
    ref = parse_reference(Ctx("x.yaml"), specs[kind])
    h = 1e-4
    for t in (0.3, 2.0, 7.7):
        a, m, b = ref.sample(t - h), ref.sample(t), ref.sample(t + h)
        for i in range(3):
            assert (b.pos[i] - a.pos[i]) / (2 * h) == pytest.approx(m.vel[i], abs=1e-6)
            assert (b.vel[i] - a.vel[i]) / (2 * h) == pytest.approx(m.acc[i], abs=1e-6)
        assert (b.yaw - a.yaw) / (2 * h) == pytest.approx(m.yaw_rate, abs=1e-6)
        assert (b.yaw_rate - a.yaw_rate) / (2 * h) == pytest.approx(m.yaw_acc, abs=1e-6)


def test_paper_helix_values():
    s = load_scenario(SCENARIOS / "paper-nominal.yaml")
    r0 = s.reference.sample(0.0)
    assert r0.pos == pytest.approx((1.0, 0.0, 1.0)) and r0.vel == pytest.approx((0, 0.5, 0.1))
    r = s.reference.sample(math.pi)  # a quarter turn: (0, 1), yaw 0.5 sin(π/2)
    assert r.pos == pytest.approx((0.0, 1.0, 1.0 + 0.1 * math.pi), abs=1e-12)
    assert r.yaw == pytest.approx(0.5)


def test_step_reference_holds_and_switches():
    ref = parse_reference(Ctx("x.yaml"), {"type": "step", "position": [0, 0, 1],
                                          "steps": [{"t": 1, "position": [1, 0, 1]},
                                                    {"t": 2, "yaw": 0.5}]})
    assert ref.sample(0.99).pos == (0.0, 0.0, 1.0)
    assert ref.sample(1.0).pos == (1.0, 0.0, 1.0)
    assert ref.sample(5.0).pos == (1.0, 0.0, 1.0) and ref.sample(5.0).yaw == 0.5


BAD = [
    # (file text, substrings the one-line message must contain)
    ("name: [unclosed\n", ["s.yaml:2", "not valid YAML"]),  # yaml marks the stream end
    ("- a\n- b\n", ["s.yaml", "must be a mapping"]),
    (MINIMAL + "bogus: 1\n", ["s.yaml:4", "'bogus'", "unknown key"]),
    (MINIMAL + "rates: {physics: 1000, control: 300}\n", ["s.yaml:4", "rates.control",
                                                           "must divide"]),
    (MINIMAL + "rates: {physics: fast}\n", ["rates.physics", "must be an integer"]),
    (MINIMAL.replace("duration: 2", "duration: -1"), ["s.yaml:2", "duration", "> 0"]),
    (MINIMAL.replace("duration: 2", "duration: soon"), ["duration", "expression"]),
    (MINIMAL.replace("duration: 2\n", ""), ["missing required key 'duration'"]),
    (MINIMAL.replace("hover", "spiral"), ["s.yaml:3", "reference.type", "helix"]),
    (MINIMAL.replace("[0, 0, 1]", "[0, 1]"), ["reference.position", "3 numbers"]),
    (MINIMAL + "initial_state: {euler: [0, 2.0, 0]}\n", ["initial_state.euler[1]", "<= 1.5"]),
    (MINIMAL + "initial_state:\n  velocty: [0, 0, 0]\n", ["s.yaml:5", "initial_state.velocty"]),
    (MINIMAL + "home: {lat: 123}\n", ["home.lat", "<= 90"]),
    (MINIMAL + "seed: 1.5\n", ["seed", "integer"]),
    (MINIMAL + "disturbances: {axis: x}\n", ["disturbances", "must be a list"]),
    (MINIMAL + "disturbances:\n  - 3\n", ["s.yaml:5", "disturbances[0]", "'type'"]),
    (MINIMAL + "criteria: {ise: {q: 1}}\n", ["criteria.ise.q", "unknown key"]),
    (MINIMAL + "criteria: {max_position_rms: 0}\n", ["criteria.max_position_rms", "> 0"]),
    (MINIMAL + "controller: {name: pid, gains: 3}\n", ["controller.gains", "gains file"]),
    (MINIMAL + "vehicle: nowhere.yaml\n", ["s.yaml:4", "vehicle", "not found"]),
    (MINIMAL + "name: again\n", ["s.yaml:4", "'name'", "appears twice"]),
    (MINIMAL.replace("type: hover,", "type: step, steps: [{t: 2}, {t: 1}],"),
     ["reference.steps[1].t", "increase"]),
]


@pytest.mark.parametrize("text,needles", BAD, ids=[n[-1] for _, n in BAD])
def test_bad_input_is_one_line_naming_file_and_key(tmp_path, text, needles):
    with pytest.raises(UserError) as info:
        load_scenario(write(tmp_path, text))
    message = str(info.value)
    assert "\n" not in message
    for needle in needles:
        assert needle in message, message


def test_missing_file(tmp_path):
    with pytest.raises(UserError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.yaml")
