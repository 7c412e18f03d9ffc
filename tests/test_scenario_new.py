"""The six user scenarios fly through the real SITL pair and their fault shows in the flight.

Each test flies the shipped file (shortened where the event comes early enough)
and checks the effect of its disturbance or fault against the same flight
without it, or against a window before it: a fault that is not applied fails
the test. Measured values are in docs/runner.md; these are not the scenarios'
pass/fail criteria (those are for users), so a failing criterion (the GPS loss
and the aggressive figure-eight do fail theirs, as measured) does not fail here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from fomav.scenario.inprocess import run_in_process
from fomav.scenario.metrics import compute_metrics
from fomav.scenario.schema import load_scenario
from fomav.scenario.sitl_runner import run_sitl

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def scenario(name: str):
    return load_scenario(SCENARIOS / f"{name}.yaml")


def variant(tmp_path: Path, name: str, **changes):
    """The shipped file with top-level keys replaced (vehicle path made absolute)."""
    tree = yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())
    tree["vehicle"] = str(SCENARIOS / tree.get("vehicle", "vehicles/paper-quad.yaml"))
    tree.update(changes)
    path = tmp_path / f"{name}-variant.yaml"
    path.write_text(yaml.safe_dump(tree))
    return load_scenario(path)


def window(r, t0: float, t1: float) -> np.ndarray:
    return (r.t >= t0) & (r.t < t1)


@pytest.mark.sitl
def test_wind_gust_pushes_the_vehicle_off_its_track(tmp_path):
    """The 4 m/s gust from the north (8-12 s) acts through the drag and costs tracking."""
    windy = run_sitl(scenario("wind-dryden-gusts"), duration=11)
    tree = yaml.safe_load((SCENARIOS / "wind-dryden-gusts.yaml").read_text())
    turbulence = run_sitl(variant(tmp_path, "wind-dryden-gusts",
                                  disturbances=tree["disturbances"][:1]), duration=11)
    gust = window(windy, 9.5, 11)
    drag = 0.15 / 0.486  # ϑ/m of the file's vehicle_overrides
    # D_x holds the wind's drag ϑ/m w_x; same seed, same turbulence: the difference is
    # the gust at full strength, blowing south (w_x = -4 m/s)
    push = windy.disturbance[gust, 0] - turbulence.disturbance[gust, 0]
    assert push == pytest.approx(np.full(push.shape, -4.0 * drag), abs=1e-9)
    assert np.std(turbulence.disturbance[:, 0]) > 0.05  # turbulence is there too
    assert windy.diverged_at is None
    err = {k: np.linalg.norm(r.pos - r.ref_pos, axis=1)[window(r, 8.5, 11)].mean()
           for k, r in (("windy", windy), ("turbulence", turbulence))}
    assert err["windy"] > 1.5 * err["turbulence"]


@pytest.mark.sitl
def test_payload_drop_lowers_the_thrust_by_its_weight():
    r = run_sitl(scenario("payload-drop"), duration=13)
    before = r.thrust[window(r, 7, 9.9)].mean()
    after = r.thrust[window(r, 12, 13)].mean()
    assert before - after == pytest.approx(0.1 * 9.8, abs=0.25)  # 0.1 kg left the vehicle
    assert before == pytest.approx(0.586 * 9.8, rel=0.05)  # overrides: the loaded mass flew


@pytest.mark.sitl
def test_weak_motor_is_compensated_by_its_own_command():
    """Motor 1 (index 0) at 70 %: its command rises above the opposite motor's after 5 s."""
    r = run_sitl(scenario("motor-70pct"), duration=7.5)
    diff = r.motor_cmd[:, 0] - r.motor_cmd[:, 2]  # front vs back, same spin direction
    assert abs(diff[window(r, 3, 4.9)].mean()) < 0.02
    assert diff[window(r, 6, 7.5)].mean() > 0.05
    assert r.diverged_at is None


@pytest.mark.sitl
def test_gps_loss_lets_the_estimate_drift_until_the_fix_returns():
    r = run_sitl(scenario("gps-loss-5s"), duration=17)
    est = np.column_stack([r.internals[f"est_{a}"] for a in "xyz"])
    e = np.linalg.norm(est[:, :2] - r.pos[:, :2], axis=1)
    assert e[window(r, 8, 10)].max() < 0.2  # GPS on: a good estimate
    assert e[window(r, 14, 15)].max() > 0.5  # 4-5 s without a fix: drifting
    # ... on the gyro's attitude: ~1.1 m after 5 s (a tilt corrected with the stale
    # kinematic acceleration had it ~12 m off, docs/fc.md "GPS loss")
    assert e[window(r, 14, 15)].max() < 3.0
    assert e[window(r, 16, 17)].max() < 0.5 * e[window(r, 14, 15)].max()  # fix is back


@pytest.mark.sitl
@pytest.mark.realtime
def test_link_faults_in_real_time_cost_sensor_frames(tmp_path):
    """Real time with 30 % loss both ways: the FC controls on fewer distinct sensor steps."""
    faults = [{"type": "latency", "link": "sim", "direction": "both", "delay": 0.01,
               "jitter": 0.005}, {"type": "loss", "link": "sim", "direction": "both",
                                  "probability": 0.3}]
    s = variant(tmp_path, "link-loss-latency-realtime", link_faults=faults, duration=3)
    r = run_sitl(s)
    assert r.meta["transport"] == "sitl-realtime" and r.meta["speed"] == 1.0
    seen = len(r) / (r.meta["duration"] * s.rates.control)
    assert 0.3 < seen < 0.85  # lost sensor frames are never controlled on
    assert r.diverged_at is None and np.all(np.isfinite(r.pos))


@pytest.mark.sitl
def test_aggressive_figure_eight_flies_near_the_limits():
    r = run_sitl(scenario("figure8-aggressive"), duration=6)
    m = compute_metrics(r)
    assert r.diverged_at is None
    assert m.position_max < 2.5
    tilt = np.degrees(np.max(np.abs(r.euler[:, :2])))
    assert tilt > 15  # it is aggressive: the vehicle banks hard


def test_takeoff_and_land_in_process():
    s = scenario("takeoff-land")
    r = run_in_process(s)
    m = compute_metrics(r)
    assert r.pos[0, 2] == 0.0 and r.pos[:, 2].max() == pytest.approx(1.5, abs=0.1)
    assert m.landed_at is not None and m.landed_at < s.duration
    assert m.landing_xy == pytest.approx((0.0, 0.0), abs=0.1)
