"""Touchdown through the real SITL pair (lockstep), a pymavlink GCS landing with NAV_LAND, for
each built-in controller: the land detector's stages (docs/gcs.md, "Land detector") keep
the attitude target within the tilt of the final descent, the z reference at the ground,
and the vehicle disarms by itself with PX4's words.

What is measured comes from the FC's own per-step record (``fomav fc --record``), with
the simulator's truth for the moment of touchdown.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav
from test_gcs_support import arm_and_take_off, command, connect, sitl, wait

from fomav.commander.modes import Mode
from fomav.fc.record import load_record


def _fly_and_land(controller: str, record) -> list[str]:
    """Take off to 1.5 m, hold 1 s, land; the STATUSTEXTs until the vehicle disarmed."""
    texts: list[str] = []
    landed_states: list[int] = []
    with sitl(fc_extra=["--controller", controller], fc_record=record) as s:
        m = connect(s.gcs_port)
        arm_and_take_off(m, 1.5)
        wait(m, "HEARTBEAT", 60, lambda h: h.custom_mode == Mode.LOITER.custom_mode)
        end = wait(m, "ATTITUDE").time_boot_ms + 1000  # hold 1 s (simulated)
        wait(m, "ATTITUDE", 30, lambda a: a.time_boot_ms >= end)
        assert command(m, mav.MAV_CMD_NAV_LAND) == mav.MAV_RESULT_ACCEPTED
        while True:
            msg = wait(m, ["STATUSTEXT", "EXTENDED_SYS_STATE", "HEARTBEAT"], 120)
            kind = msg.get_type()
            if kind == "STATUSTEXT":
                texts.append(msg.text)
            elif kind == "EXTENDED_SYS_STATE":
                if not landed_states or landed_states[-1] != msg.landed_state:
                    landed_states.append(msg.landed_state)
            elif not msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and \
                    any("Landing detected" in x for x in texts):
                break
        m.close()
    assert landed_states[-2:] == [mav.MAV_LANDED_STATE_LANDING, mav.MAV_LANDED_STATE_ON_GROUND]
    return texts


@pytest.mark.parametrize("controller", ["foritsm", "feng2014", "pid"])
def test_no_attitude_spike_at_touchdown(controller: str, tmp_path) -> None:
    record = tmp_path / "fc.npz"
    texts = _fly_and_land(controller, record)
    assert "Landing detected" in texts and "Disarmed by landing" in texts
    s, _, _ = load_record(record)
    t, armed = s["t"], s["armed"] > 0.5
    tilt = np.degrees(np.hypot(s["att_target"][:, 0], s["att_target"][:, 1]))
    ground = s["truth_pos"][0, 2]  # resting on the simulator's ground before takeoff
    height = s["truth_pos"][:, 2] - ground
    k_land = int(np.argmax(s["ref_vel"][:, 2] < -1e-3))  # the descent begins
    k_touch = k_land + int(np.argmax(height[k_land:] <= 1e-3))  # the ground stops it
    k_disarm = int(np.flatnonzero(armed)[-1])
    assert k_land < k_touch < k_disarm
    descent, touchdown = slice(k_land, k_touch), slice(k_touch, k_disarm + 1)
    descent_tilt, touchdown_tilt = np.nanmax(tilt[descent]), np.nanmax(tilt[touchdown])
    print(f"{controller}: touchdown at {t[k_touch]:.3f} s, disarmed {t[k_disarm]:.3f} s; "
          f"attitude target tilt: final descent max {descent_tilt:.2f} deg, from touchdown "
          f"max {touchdown_tilt:.2f} deg; |torque| max {np.abs(s['torque'][descent]).max():.3f}"
          f" / {np.abs(s['torque'][touchdown]).max():.3f} N m; motors max "
          f"{s['motor_cmd'][descent].max():.2f} / {s['motor_cmd'][touchdown].max():.2f}; "
          f"z reference min {np.min(s['ref_pos'][touchdown, 2] - ground):.3f} m")
    assert touchdown_tilt <= descent_tilt
    assert np.min(s["ref_pos"][touchdown, 2] - ground) > -0.15  # not on down below the ground
    assert np.abs(s["torque"][touchdown]).max() <= 1.5 * np.abs(s["torque"][descent]).max()
    assert s["motor_cmd"][touchdown].max() <= s["motor_cmd"][descent].max() + 0.05
    assert t[k_disarm] - t[k_touch] < 2.0 + 2.0  # landed within 2 s, then COM_DISARM_LAND
    assert math.isfinite(descent_tilt)
