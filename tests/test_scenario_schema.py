"""Scenario schema: the paper files load, references are consistent, bad input is one line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fomav.errors import UserError
from fomav.scenario.reference import REFERENCE_TYPES, parse_reference
from fomav.scenario.schema import load_scenario
from fomav.scenario.validate import Ctx
from mavshared.expr import ExpressionError, evaluate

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


def assert_one_line_error(tmp_path, text: str, needles: list[str]) -> None:
    """Loading ``text`` fails with one line that holds every needle."""
    with pytest.raises(UserError) as info:
        load_scenario(write(tmp_path, text))
    message = str(info.value)
    assert "\n" not in message
    for needle in needles:
        assert needle in message, message


@pytest.mark.parametrize("text,needles", BAD, ids=[n[-1] for _, n in BAD])
def test_bad_input_is_one_line_naming_file_and_key(tmp_path, text, needles):
    assert_one_line_error(tmp_path, text, needles)


def test_missing_file(tmp_path):
    with pytest.raises(UserError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.yaml")


# --- the runner's schema growth (issue 6) -------------------------------------------------

NEW_SCENARIOS = ("wind-dryden-gusts", "payload-drop", "motor-70pct", "gps-loss-5s",
                 "link-loss-latency-realtime", "figure8-aggressive", "mission-survey",
                 "takeoff-land")


@pytest.mark.parametrize("name", PAPER + NEW_SCENARIOS)
def test_every_shipped_scenario_validates_on_both_sides(name):
    from fomav.scenario.simcheck import check_sim_side

    s = load_scenario(SCENARIOS / f"{name}.yaml")
    world = check_sim_side(s)
    assert s.name == name and world.params.mass > 0
    assert (s.mission is None) != (s.reference is None)


def test_new_sections_parse(tmp_path):
    from fomav.mission import plan
    from fomav.scenario.simcheck import check_sim_side

    text = """\
name: t
duration: 20
mode: realtime
speed: 2.5
vehicle_overrides: {mass: 0.6, inertia: {Jzz: 0.008}}
mission:
  - {type: takeoff, altitude: 2}
  - {type: waypoint, position: [1, 2, 2.5], hold: 1.5, yaw: 0.3}
  - {type: loiter_time, position: [1, 0, 2], time: 4}
  - {type: land, position: [0, 0]}
  - {type: rtl}
link_faults:
  - {type: loss, link: sim, probability: 0.1}
criteria:
  rms: {x: 0.2}
  max_error: {psi: 0.3}
  max_thrust_rms: 10
  stays_airborne: {min_altitude: 0.5, start: 5, end: 10}
  lands_within: {time: 20, distance: 0.5}
sweep: {seeds: 3, grid: {controller: [pid, foritsm], "link_faults[0].probability": [0, 0.2]}}
"""
    s = load_scenario(write(tmp_path, text))
    assert s.realtime and s.speed == 2.5 and s.ground is True and s.reference is None
    assert [i.command for i in s.mission] == [plan.TAKEOFF, plan.WAYPOINT, plan.LOITER_TIME,
                                              plan.LAND, plan.RTL]
    wp = s.mission[1]
    assert (wp.x, wp.y, wp.z, wp.param1, wp.yaw, wp.seq) == (1.0, 2.0, 2.5, 1.5, 0.3, 1)
    assert s.mission[0].z == 2.0 and s.mission[3].x == 0.0 and s.mission[3].z is None
    assert s.criteria.per_axis == {"rms": {"x": 0.2}, "max_error": {"psi": 0.3}}
    assert s.criteria.stays_airborne.end == 10 and s.criteria.lands_within.distance == 0.5
    assert s.sweep.seeds == 3 and s.sweep.grid["controller"] == ["pid", "foritsm"]
    world = check_sim_side(s)
    assert world.params.mass == 0.6 and world.params.Jzz == 0.008
    assert world.params.Jxx == pytest.approx(3.8278e-3)  # merged key by key


SIM_BAD = [
    # errors found by the simulator's loader, reported in the loader's format with lines
    (MINIMAL + "disturbances:\n  - {type: hurricane, axis: x}\n",
     ["s.yaml:5", "key 'disturbances[0].type'", "dryden", "wind_gust"]),
    (MINIMAL + "disturbances:\n  - {type: step, axis: x, value: 1, start: 3, end: 1}\n",
     ["s.yaml:5", "disturbances[0].end", "greater than start"]),
    (MINIMAL + "disturbances:\n  - {type: dryden, intensity: stormy}\n",
     ["disturbances[0].intensity", "moderate"]),
    (MINIMAL + "vehicle_overrides: {mas: 0.6}\n",
     ["s.yaml:4", "vehicle_overrides.mas", "unknown vehicle key"]),
    (MINIMAL + "vehicle_overrides: {mass: -1}\n", ["vehicle_overrides.mass", "> 0"]),
    (MINIMAL + "link_faults:\n  - {type: loss, link: radio, probability: 0.1}\n",
     ["link_faults[0].link", "gcs"]),
    (MINIMAL + "sensors:\n  faults:\n    - {type: gps_loss, start: 2, end: 8}\n"
     "    - {type: dropout, sensor: gps, start: 5, end: 9}\n",
     ["s.yaml:7", "sensors.faults[1]", "overlaps sensors.faults[0]", "gps"]),
]


@pytest.mark.parametrize("text,needles", SIM_BAD, ids=[n[1] for _, n in SIM_BAD])
def test_sim_side_errors_are_one_line_with_line_numbers(tmp_path, text, needles):
    from fomav.scenario.simcheck import check_sim_side

    with pytest.raises(UserError) as info:
        check_sim_side(load_scenario(write(tmp_path, text)))
    message = str(info.value)
    assert "\n" not in message
    for needle in needles:
        assert needle in message, message


def test_separate_output_replacing_faults_are_fine(tmp_path):
    from fomav.scenario.simcheck import check_sim_side

    text = (MINIMAL + "sensors:\n  faults:\n    - {type: gps_loss, start: 2, end: 5}\n"
            "    - {type: dropout, sensor: gps, start: 5, end: 9}\n"
            "    - {type: stuck, sensor: baro, start: 3, end: 9}\n"
            "    - {type: noise, sensor: gps, sigma: 1, start: 0, end: 9}\n")
    check_sim_side(load_scenario(write(tmp_path, text)))  # touching windows, other sensors


def test_speed_in_lockstep_is_a_pace_and_unset_by_default(tmp_path):
    assert load_scenario(write(tmp_path, MINIMAL)).speed is None
    s = load_scenario(write(tmp_path, MINIMAL + "speed: 2\n"))
    assert not s.realtime and s.speed == 2.0


NEW_BAD = [
    (MINIMAL.replace("reference: {type: hover, position: [0, 0, 1]}\n", ""),
     ["exactly one of 'reference'", "'mission'"]),
    (MINIMAL + "mission: [{type: rtl}]\n", ["exactly one of"]),
    (MINIMAL + "mode: turbo\n", ["s.yaml:4", "mode", "lockstep, realtime"]),
    (MINIMAL + "mode: realtime\nspeed: 0\n", ["'speed'", "> 0"]),
    (MINIMAL + "vehicle_overrides: [mass]\n", ["vehicle_overrides", "mapping"]),
    (MINIMAL + "ground: maybe\n", ["'ground'", "true or false"]),
    (MINIMAL.replace("reference: {type: hover, position: [0, 0, 1]}",
                     "mission: [{type: waypoint, position: [1, 1]}]"),
     ["mission[0].position", "3 numbers"]),
    (MINIMAL.replace("reference: {type: hover, position: [0, 0, 1]}",
                     "mission: [{type: jump}]"), ["mission[0].type", "takeoff"]),
    (MINIMAL.replace("reference: {type: hover, position: [0, 0, 1]}",
                     "mission: [{type: waypoint, position: [1, 1, 0]}]"),
     ["mission[0].position[2]", "altitude"]),
    (MINIMAL.replace("reference: {type: hover, position: [0, 0, 1]}",
                     "mission: [{type: rtl}]\nground: false"), ["'ground'", "landed"]),
    (MINIMAL + "criteria: {stays_airborne: {start: 5, end: 2}}\n",
     ["criteria.stays_airborne.end", "greater than start"]),
    (MINIMAL + "criteria: {lands_within: {distance: 1}}\n",
     ["criteria.lands_within", "missing required key 'time'"]),
    (MINIMAL + "criteria: {rms: {w: 1}}\n", ["criteria.rms.w", "unknown key"]),
    (MINIMAL + "sweep: {grid: {controller: pid}}\n", ["sweep.grid.controller", "list"]),
    (MINIMAL + "sweep: {grid: {seed: [1, 2]}}\n", ["sweep.grid.seed", "cannot be swept"]),
    (MINIMAL + "sweep: {grid: {'a[x]': [1]}}\n", ["sweep.grid.a[x]", "key path"]),
    (MINIMAL + "sweep: {seeds: 0}\n", ["sweep.seeds", ">= 1"]),
    (MINIMAL.replace("type: hover, position: [0, 0, 1]",
                     "type: waypoints, points: [{t: 0, position: [0, 0, 1]}]"),
     ["reference.points", "at least 2"]),
    (MINIMAL.replace("type: hover, position: [0, 0, 1]",
                     "type: waypoints, points: [{t: 1, position: [0, 0, 1]}, "
                     "{t: 1, position: [1, 0, 1]}]"), ["reference.points[1].t", "increase"]),
    (MINIMAL.replace("type: hover, position: [0, 0, 1]",
                     "type: waypoints, points: [{position: [0, 0, 1]}, {position: [1, 0, 1]}]"),
     ["reference", "speed"]),
    (MINIMAL.replace("type: hover, position: [0, 0, 1]", "type: takeoff_land, altitude: 0"),
     ["reference.altitude", ">= 0.2"]),
]


@pytest.mark.parametrize("text,needles", NEW_BAD, ids=[n[0] for _, n in NEW_BAD])
def test_new_sections_bad_input_is_one_line(tmp_path, text, needles):
    assert_one_line_error(tmp_path, text, needles)


def test_waypoints_pass_through_points_at_their_times_and_rest_at_the_ends():
    spec = {"type": "waypoints", "points": [
        {"t": 1, "position": [0, 0, 1], "yaw": 3.0}, {"t": 3, "position": [2, 0, 1.5]},
        {"t": 6, "position": [2, 2, 1], "yaw": -3.0}]}
    ref = parse_reference(Ctx("x.yaml"), spec)
    for t, p in ((1, (0, 0, 1)), (3, (2, 0, 1.5)), (6, (2, 2, 1))):
        assert ref.sample(t).pos == pytest.approx(p, abs=1e-12)
    for t in (0.0, 1.0, 6.0, 9.0):  # at rest before, at the ends and after
        assert ref.sample(t).vel == pytest.approx((0, 0, 0), abs=1e-12)
    assert ref.sample(2.0).vel[0] > 0.5  # moving between points, not stopping at them
    assert ref.sample(3.0).vel[1] > 0.1
    # yaw 3.0 -> -3.0 the short way (+0.28 rad through pi), never through 0
    yaws = [ref.sample(t).yaw for t in np.linspace(1, 6, 200)]
    assert min(abs(y) for y in yaws) > 2.9
    speed = parse_reference(Ctx("x.yaml"), {"type": "waypoints", "speed": 1.0, "points": [
        {"position": [0, 0, 1]}, {"position": [3, 0, 1]}, {"position": [3, 4, 1]}]})
    assert speed.times == (0.0, 3.0, 7.0)  # chord length / speed


def test_takeoff_land_climbs_holds_and_returns_to_the_ground():
    ref = parse_reference(Ctx("x.yaml"), {"type": "takeoff_land", "position": [1, 2],
                                          "altitude": 1.5, "start": 2, "hold": 3,
                                          "speed": 0.5})
    assert ref.sample(0.0).pos == (1.0, 2.0, 0.0) and ref.sample(1.99).pos[2] == 0.0
    top = ref.up.t_end
    assert ref.sample(top + 1.0).pos == (1.0, 2.0, 1.5)
    assert max(abs(ref.sample(t).vel[2]) for t in np.linspace(2, top, 300)) <= 0.5 + 1e-9
    assert ref.sample(ref.landing_time + 5).pos == pytest.approx((1.0, 2.0, 0.0), abs=1e-12)
    assert ref.landing_time == pytest.approx(top + 3 + (top - 2))  # same leg down


def test_runner_doc_examples_load_on_both_sides(tmp_path):
    """Every YAML example of the runner's sections of docs/scenarios.md validates."""
    import re

    import yaml

    from fomav.scenario.simcheck import check_sim_side

    doc = (ROOT / "docs" / "scenarios.md").read_text()
    runner = doc[:doc.index("## Disturbance entries")] + doc[doc.index("## Criteria"):]
    blocks = re.findall(r"```yaml\n(.*?)```", runner, re.S)
    assert len(blocks) >= 10
    for i, block in enumerate(blocks):
        part = yaml.safe_load(block)
        tree = {"name": f"ex{i}", "duration": 5, "reference": {"type": "hover"}}
        tree.update(part)
        if "mission" in part:
            del tree["reference"]
        path = write(tmp_path, yaml.safe_dump(tree), f"ex{i}.yaml")
        check_sim_side(load_scenario(path))
