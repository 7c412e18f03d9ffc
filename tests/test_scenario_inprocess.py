"""The in-process loop: real model, real control stack, short flights."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fomav.control.base import Command
from fomav.errors import UserError
from fomav.scenario.inprocess import run_in_process
from fomav.scenario.metrics import compute_metrics
from fomav.scenario.schema import load_scenario
from sim.disturbances import parse_disturbances

ROOT = Path(__file__).resolve().parents[1]
VEHICLE = ROOT / "scenarios" / "vehicles" / "paper-quad.yaml"


class FlipController:
    """A user controller (plugged in by import path) that rolls the vehicle over."""

    name = "flip"

    def __init__(self, airframe, gains, dt) -> None:
        self.thrust = airframe.hover_thrust

    def reset(self) -> None:
        pass

    def update(self, state, ref) -> Command:
        return Command(thrust=self.thrust, torque=(0.01, 0.0, 0.0),
                       internals={"sigma_fake": 1.0})


def scenario_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(f"vehicle: {VEHICLE}\n" + body)
    return path


HOVER = """\
name: hover
duration: 2
initial_state: {position: [0, 0, 1]}
reference: {type: hover, position: [0, 0, 1]}
"""


@pytest.mark.parametrize("control", [500, 1000])
def test_hover_holds_and_sensors_are_ideal(tmp_path, control):
    s = load_scenario(scenario_file(
        tmp_path, HOVER + f"rates: {{physics: 1000, control: {control}}}\n"))
    r = run_in_process(s, controller="pid")
    assert len(r) == 2 * control and r.dt == pytest.approx(1 / control)
    assert r.diverged_at is None
    assert np.all(np.isfinite(r.pos))
    assert np.max(np.abs(r.pos - [0, 0, 1])) < 1e-3  # starts at the reference, at hover
    assert r.meta["transport"] == "in-process" and r.meta["controller"] == "pid"
    # at hover the motor commands sit near the hover command and are identical
    assert np.ptp(r.motor_cmd[-1]) < 1e-6


def test_disturbances_are_applied_as_recorded(tmp_path):
    body = HOVER + """\
disturbances:
  - {type: step, axis: x, start: 0.5, end: 1.0, value: 2.0}
  - {type: sinusoids, axis: psi, start: 0, terms: [{amp: 1.0, freq: 5, fn: sin}]}
"""
    s = load_scenario(scenario_file(tmp_path, body))
    r = run_in_process(s, controller="pid")
    expected = parse_disturbances(s.disturbances, "x").sample(r.t)
    assert np.allclose(r.disturbance, expected)
    # a 2 m/s² push north for 0.5 s moves the vehicle north before the loop pulls it back
    assert r.pos[int(1.0 / r.dt), 0] > 0.05


def test_lost_vehicle_is_detected_and_scored(tmp_path):
    s = load_scenario(scenario_file(tmp_path, HOVER.replace("duration: 2", "duration: 10")))
    r = run_in_process(s, controller="test_scenario_inprocess:FlipController")
    assert r.diverged_at is not None and 1.0 < r.diverged_at < 5.0
    assert abs(r.euler[-1, 0]) > 1.0 and len(r) < 10 * 500
    m = compute_metrics(r)
    assert m.diverged and m.sigma_max_after_1s == 1.0


def test_bad_disturbance_is_one_line_user_error(tmp_path):
    body = HOVER + "disturbances:\n  - {type: sinusoids, axis: w, terms: []}\n"
    s = load_scenario(scenario_file(tmp_path, body))
    with pytest.raises(UserError) as info:
        run_in_process(s, controller="pid")
    assert "s.yaml" in str(info.value) and "disturbances[0]" in str(info.value)
    assert "\n" not in str(info.value)


def test_duration_override_and_reference_recorded(tmp_path):
    s = load_scenario(ROOT / "scenarios" / "paper-nominal.yaml")
    r = run_in_process(s, controller="pid", duration=0.5)
    assert r.t[-1] == pytest.approx(0.5 - r.dt)
    ref = s.reference.sample(0.25)
    k = int(round(0.25 / r.dt))
    assert r.ref_pos[k] == pytest.approx(ref.pos) and r.ref_yaw[k] == pytest.approx(ref.yaw)
    assert r.pos[0] == pytest.approx(s.initial_state.position)
    assert math.isfinite(r.meta["real_time_factor"])


class SilentController(FlipController):
    """No internals at all (a minimal user controller)."""

    def update(self, state, ref) -> Command:
        return Command(thrust=self.thrust, torque=(0.0, 0.0, 0.0))


def test_controller_without_internals(tmp_path):
    s = load_scenario(scenario_file(tmp_path, HOVER.replace("duration: 2", "duration: 0.2")))
    r = run_in_process(s, controller="test_scenario_inprocess:SilentController")
    assert r.diverged_at is None and compute_metrics(r).sigma_max_after_1s is None
    assert set(r.internals) <= {k for k in r.internals if k.startswith(("mix_", "omega_r"))}


def test_the_recorder_keeps_the_first_names_and_reads_none_as_nan():
    """Rows by the first step's internal names (missing -> NaN, new dropped, None -> NaN);
    a row of the wrong width is refused whole; more rows than one growth block."""
    from fomav.control.base import Reference
    from fomav.scenario.result import RunRecorder

    rec, ref = RunRecorder(), Reference(pos=(1.0, 2.0, 3.0), yaw=0.5)
    three, four, six = (0.0, 0.0, 0.0), (0.1, 0.2, 0.3, 0.4), (0.0,) * 6
    for k in range(3000):
        internals = {"a": float(k), "b": None} if k % 2 else {"b": 2.0, "c": 1.0}
        rec.add(k * 0.002, (k, 0.0, 1.0), three, three, three, ref, three, 5.0, three, four,
                six, {"a": 1.0, "b": 2.0} if k == 0 else internals)
    with pytest.raises(ValueError, match=r"a row takes 37 values \(ROW_LAYOUT\), got 39"):
        rec.add(6.0, three, three, three, three, ref, three, 5.0, three, (0.5,) * 6, six, {})
    r = rec.build({})
    assert len(rec) == len(r) == 3000 and r.pos[-1, 0] == 2999 and r.ref_yaw[7] == 0.5
    assert np.array_equal(r.motor_cmd[5], four) and r.thrust[9] == 5.0
    assert list(r.internals) == ["a", "b"] and r.internals["a"][3] == 3.0
    assert np.isnan(r.internals["a"][2]) and r.internals["b"][2] == 2.0
    assert np.isnan(r.internals["b"][3])
