"""Position validity and PX4's position-loss failsafe: the estimator's dead-reckoning bound,
the commander's check and Descend (alone, no processes), a scenario's ``params:`` through
the lockstep pair.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mav
from test_gcs_support import ready_commander

from fomav.commander.modes import LANDING, ON_GROUND, Mode
from fomav.control.base import VehicleState
from fomav.estimator.position import PositionFilter
from fomav.estimator.validity import NavStatus, nav_status
from fomav.log import open_log

ROOT = Path(__file__).resolve().parents[1]
NAN = math.nan
LOST = NavStatus(xy_valid=False, gps_fused=False, gps_fix=None, eph=1.5, epv=0.04)
GOOD = NavStatus()


# --- the estimator's bound --------------------------------------------------------------

def test_horizontal_validity_is_bounded_by_ekf2_noaid_tout_to_the_microsecond() -> None:
    pf = PositionFilter()
    pf.reset((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    fix = 9_900_000

    def at(now: int, **kw) -> NavStatus:
        args = {"ready": True, "position": pf, "fix_usec": fix, "gps_usec": now - 100_000,
                "gps_fix": 0, "now_usec": now, "noaid_us": 5_000_000} | kw
        return nav_status(**args)

    assert at(14_900_000).xy_valid and not at(14_900_001).xy_valid
    assert not at(10_251_000).gps_fused and at(10_250_000).gps_fused  # GPS_STALE 0.35 s
    assert not at(1_000, ready=False).xy_valid  # before the first fix
    assert not at(1_000, fix_usec=None).xy_valid
    assert at(12_000_000).gps_fix == 0 and at(12_000_000, gps_usec=10_000_000).gps_fix is None
    assert at(12_000_000).eph == pytest.approx(math.sqrt(50.0))  # P00 = 25 per axis at reset


# --- the commander's check and Descend ---------------------------------------------------------

def _hovering(alt: float = 2.0):
    """A commander armed and holding at ``alt`` (LOITER), t = 10 s."""
    c = ready_commander()
    assert c.command(0.0, mav.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0]) == \
        mav.MAV_RESULT_ACCEPTED
    c.command(0.0, mav.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, NAN, NAN, NAN, NAN])
    for k in range(1, 101):
        t = 0.1 * k
        c.update(t, VehicleState(t=t, pos=(0.0, 0.0, alt)))
        c.reference(t)
    assert c.mode == Mode.LOITER and c.armed
    c.events.clear()
    return c


def _step(c, t: float, nav: NavStatus, pos=(0.5, -0.3, 2.0), vel=(0.2, 0.1, 0.0)):
    c.health.nav = nav
    c.update(t, VehicleState(t=t, pos=pos, vel=vel))
    return c.reference(t)


def _texts(c) -> list[str]:
    return [text for _, text in c.events]


def test_loss_then_descend_after_com_pos_fs_delay_level_and_not_undone() -> None:
    c = _hovering()
    _step(c, 10.0, LOST)
    assert c.position_loss.invalid and c.mode == Mode.LOITER  # invalid at once
    assert "GNSS data fusion stopped" in _texts(c)
    assert [text for _, text in c.notes] == [  # for the flight log, not the link
        "Global position invalid: no aiding for EKF2_NOAID_TOUT"]
    _step(c, 10.98, LOST)
    assert c.mode == Mode.LOITER  # COM_POS_FS_DELAY (1 s) not reached
    ref = _step(c, 11.0, LOST)
    assert c.mode == Mode.LAND and c.landed == LANDING
    assert "Failsafe activated: Autopilot disengaged, switching to Descend" in _texts(c)
    ref = _step(c, 12.0, LOST, pos=(0.9, -0.1, 1.9), vel=(0.3, 0.2, -0.4))
    assert ref.pos[:2] == (0.9, -0.1) and ref.vel[:2] == (0.3, 0.2)  # no horizontal control
    assert ref.acc[:2] == (0.0, 0.0) and ref.vel[2] < -0.4  # sinking toward MPC_LAND_SPEED
    assert c.command(12.0, mav.MAV_CMD_DO_SET_MODE, [1, 4, 3, 0, 0, 0, 0]) == \
        mav.MAV_RESULT_TEMPORARILY_REJECTED  # Hold needs a position
    assert "Switching to AUTO_LOITER is currently not available" in _texts(c)
    assert "No valid global position estimate" in _texts(c)
    _step(c, 12.1, GOOD, pos=(1.2, 0.0, 1.8))  # the fix is back: probation first
    assert c.position_loss.invalid
    ref = _step(c, 13.2, GOOD, pos=(1.3, 0.0, 1.7))
    assert not c.position_loss.invalid and c.mode == Mode.LAND  # not undone by itself
    assert c.notes[-1][1] == "Global position valid again (checks passed for 1 s)"
    assert ref.pos[:2] == (1.3, 0.0)  # the descent goes on from here, under control
    ref = _step(c, 14.0, GOOD, pos=(1.4, 0.1, 1.5))
    assert ref.pos[:2] == (1.3, 0.0)
    assert sum("Failsafe activated" in text for text in _texts(c)) == 1
    assert c.command(14.0, mav.MAV_CMD_DO_SET_MODE, [1, 4, 3, 0, 0, 0, 0]) == \
        mav.MAV_RESULT_ACCEPTED  # now the user may take over


def test_a_short_loss_is_no_failsafe_and_com_pos_fs_delay_switches_it_off() -> None:
    c = _hovering()
    _step(c, 10.0, LOST)
    _step(c, 10.4, LOST)
    _step(c, 10.5, GOOD)  # failed 0.5 s only; the 1 s probation after it does not count
    _step(c, 11.3, GOOD)
    assert c.position_loss.invalid and c.mode == Mode.LOITER
    _step(c, 11.5, GOOD)
    assert not c.position_loss.invalid and c.mode == Mode.LOITER
    c.p.set("COM_POS_FS_DELAY", 100)  # a study switches the failsafe off
    for k in range(60):
        _step(c, 12.0 + k, LOST)
    assert c.mode == Mode.LOITER and c.position_loss.invalid
    assert not any("Failsafe" in text for text in _texts(c))


def test_com_pos_fs_eph_with_pxs_hysteresis() -> None:
    c = _hovering()
    _step(c, 10.0, NavStatus(eph=12.4))  # valid: fails at 2.5 COM_POS_FS_EPH (12.5 m)
    assert not c.position_loss.invalid
    _step(c, 10.1, NavStatus(eph=12.6))
    assert c.position_loss.invalid
    assert c.notes[-1][1] == "Global position invalid: eph 12.6 m >= 12.5 m (COM_POS_FS_EPH)"
    _step(c, 10.2, NavStatus(eph=5.1))  # invalid: must pass COM_POS_FS_EPH itself
    _step(c, 11.5, NavStatus(eph=5.1))
    assert c.position_loss.invalid
    _step(c, 11.6, NavStatus(eph=4.9))
    _step(c, 12.7, NavStatus(eph=4.9))
    assert not c.position_loss.invalid
    c.p.set("COM_POS_FS_EPH", -1)  # off
    _step(c, 13.0, NavStatus(eph=1e4))
    assert not c.position_loss.invalid


def test_on_the_ground_no_failsafe_but_no_arming_or_takeoff() -> None:
    c = ready_commander()
    c.health.nav = LOST
    c.update(0.1, VehicleState(t=0.1))
    c.update(5.0, VehicleState(t=5.0))
    assert c.position_loss.invalid and c.landed == ON_GROUND
    assert c.command(5.0, mav.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0]) == \
        mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert "Preflight Fail: No valid global position estimate" in _texts(c)
    assert c.command(5.0, mav.MAV_CMD_DO_SET_MODE, [1, 4, 2, 0, 0, 0, 0]) == \
        mav.MAV_RESULT_TEMPORARILY_REJECTED  # Takeoff
    assert not any("Failsafe" in text for text in _texts(c))


def test_offboard_attitude_flies_without_a_position() -> None:
    c = _hovering()
    for k in range(5):
        c.offboard_attitude(10.0 + 0.01 * k, (0.0, 0.0, 0.0), None, 4.7)
    assert c.command(10.05, mav.MAV_CMD_DO_SET_MODE, [1, 6, 0, 0, 0, 0, 0]) == \
        mav.MAV_RESULT_ACCEPTED
    for k in range(30):
        t = 10.1 + 0.1 * k
        c.offboard_attitude(t, (0.0, 0.0, 0.0), None, 4.7)
        _step(c, t, LOST)
    assert c.position_loss.invalid and c.mode == Mode.OFFBOARD


# --- a scenario's params: through the pair -------------------------------------------------

def _run(path: Path, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fomav", "scenario", "run", str(path), "--no-plots",
         "--out", str(out / "run"), "--log", str(out / "flight.mcap")],
        cwd=ROOT, capture_output=True, text=True, timeout=600)


@pytest.mark.sitl
def test_shipped_failsafe_scenario_descends_and_params_switch_it_off(tmp_path) -> None:
    """scenarios/gps-loss-failsafe.yaml: GPS lost 10-20 s in a mission; with PX4's defaults
    Descend at 15.9 s and landed by 25 s; ``params: {COM_POS_FS_DELAY: 100}`` flies the
    mission on dead reckoning and lands at home."""
    src = ROOT / "scenarios" / "gps-loss-failsafe.yaml"
    r = _run(src, tmp_path / "on")
    assert r.returncode == 0, r.stderr[-2000:]
    events = [(t * 1e-9, o["message"]) for _, t, o in
              open_log(tmp_path / "on" / "flight.mcap").decoded(["/events"])]
    fs = [t for t, m in events if "switching to Descend" in m]
    assert len(fs) == 1 and fs[0] == pytest.approx(15.9, abs=0.01)
    lost = [t for t, m in events if m.startswith("Global position invalid: no aiding")]
    assert len(lost) == 1 and fs[0] - lost[0] == pytest.approx(1.0, abs=0.01)
    assert any(m == "Disarmed by landing" for _, m in events)
    off = tmp_path / "off.yaml"
    text = src.read_text().replace("duration: 35", "duration: 40").replace(
        "lands_within: {time: 25}", "lands_within: {time: 40, distance: 0.3, at: [0, 0]}")
    text = text.replace("vehicle: vehicles/", f"vehicle: {ROOT}/scenarios/vehicles/")
    off.write_text(text.replace("criteria:", "params: {COM_POS_FS_DELAY: 100}\ncriteria:", 1))
    r = _run(off, tmp_path / "off")
    assert r.returncode == 0, r.stderr[-2000:]
    log = open_log(tmp_path / "off" / "flight.mcap")
    said = [o["message"] for _, _, o in log.decoded(["/events"])]
    assert not any("Failsafe" in m for m in said)
    params = [o for _, t, o in log.decoded(["/fc/params"]) if o.get("name") ==
              "COM_POS_FS_DELAY"]
    assert params[-1]["value"] == 100  # set before the first step


@pytest.mark.sitl
def test_gps_loss_5s_is_at_the_edge_of_ekf2_noaid_tout_and_no_failsafe(tmp_path) -> None:
    """scenarios/gps-loss-5s.yaml: the last fix before the outage is at 9.9 s, the next at
    15.0 s: the position is invalid for its last 0.1 s only, the check fails that long (not
    COM_POS_FS_DELAY), the helix flies on."""
    short = tmp_path / "g.yaml"
    text = (ROOT / "scenarios" / "gps-loss-5s.yaml").read_text()
    short.write_text(text.replace("duration: 25", "duration: 17").replace(
        "vehicle: vehicles/", f"vehicle: {ROOT}/scenarios/vehicles/"))
    r = _run(short, tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    events = [(t * 1e-9, o["message"]) for _, t, o in
              open_log(tmp_path / "flight.mcap").decoded(["/events"])]
    lost = [t for t, m in events if m.startswith("Global position invalid")]
    back = [t for t, m in events if m.startswith("Global position valid again")]
    assert lost == [pytest.approx(14.902, abs=0.003)]  # 5 s after the fix of 9.9 s
    assert back == [pytest.approx(16.0, abs=0.01)]  # fix at 15.0 s, then the 1 s probation
    assert not any("Failsafe" in m for _, m in events)


def test_params_in_process_are_one_warning_line(tmp_path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("name: x\nduration: 0.2\nreference: {type: hover, position: [0, 0, 1]}\n"
                    "params: {COM_POS_FS_DELAY: 100}\n"
                    f"vehicle: {ROOT}/scenarios/vehicles/paper-quad.yaml\n")
    r = subprocess.run([sys.executable, "-m", "fomav", "scenario", "run", str(path),
                        "--in-process", "--no-plots", "--out", str(tmp_path / "run")],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    warn = [line for line in r.stderr.splitlines() if "warning" in line]
    assert warn == [f"fomav: warning: {path}: params act only in the SITL pair; the "
                    "in-process loop ignores them"]


@pytest.mark.parametrize(("entry", "needle"), [
    ("NOPE: 1", "key 'params.NOPE': unknown parameter"),
    ("COM_POS_FS_DELAY: 0", "key 'params.COM_POS_FS_DELAY': 0 is out of range [1, 100]"),
    ("EKF2_NOAID_TOUT: 1.5", "key 'params.EKF2_NOAID_TOUT': 1.5 is not an integer"),
    ("FOR_X_K1: 2", "key 'params.FOR_X_K1': a controller gain: set it in controller.gains"),
    ("SYS_FAILURE_EN: yes", "key 'params.SYS_FAILURE_EN': must be a number"),
])
def test_bad_params_are_one_line_with_file_line_key_and_exit_2(tmp_path, entry, needle) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("name: x\nduration: 1\nreference: {type: hover, position: [0, 0, 1]}\n"
                    f"params:\n  COM_POS_FS_EPH: 3\n  {entry}\n")
    r = _run(path, tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{path}:6: {needle}" in lines[0], r.stderr
