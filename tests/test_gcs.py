"""The GCS link over a real SITL pair (lockstep): identity, parameters, commands, intervals,
FTP, a command flood, and signing. pymavlink plays the ground station."""

from __future__ import annotations

import math
import struct
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav
from test_gcs_support import command, connect, sitl, wait

from fomav.commander.modes import Mode
from fomav.params.store import wire_to_int

pytestmark = pytest.mark.gcs

NAN = math.nan


@pytest.fixture(scope="module")
def gcs():
    with sitl() as s:
        m = connect(s.gcs_port)
        wait(m, "HEARTBEAT", 20)
        yield s, m
        m.close()


def test_heartbeat_identity_and_telemetry(gcs) -> None:
    _, m = gcs
    hb = wait(m, "HEARTBEAT")
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.type == mav.MAV_TYPE_QUADROTOR and hb.autopilot == mav.MAV_AUTOPILOT_PX4
    assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == Mode.READY.custom_mode and hb.system_status == mav.MAV_STATE_STANDBY
    assert hb.get_header().mlen > 0 and m.WIRE_PROTOCOL_VERSION == "2.0"
    for kind in ("SYS_STATUS", "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED",
                 "GLOBAL_POSITION_INT", "GPS_RAW_INT", "HOME_POSITION", "EXTENDED_SYS_STATE",
                 "VFR_HUD", "BATTERY_STATUS", "ATTITUDE_TARGET"):
        wait(m, kind, 15)
    ess = wait(m, "EXTENDED_SYS_STATE")
    assert ess.landed_state == mav.MAV_LANDED_STATE_ON_GROUND
    pos = wait(m, "GLOBAL_POSITION_INT")
    assert abs(pos.lat * 1e-7 - 47.397742) < 1e-5 and abs(pos.relative_alt) < 300  # mm
    st = wait(m, "SYS_STATUS", cond=lambda s: s.onboard_control_sensors_health
              & mav.MAV_SYS_STATUS_PREARM_CHECK)
    assert st.onboard_control_sensors_present & mav.MAV_SYS_STATUS_SENSOR_GPS


def test_parameter_protocol(gcs) -> None:
    _, m = gcs
    m.mav.param_request_list_send(1, 1)
    seen: dict[int, object] = {}
    first = wait(m, "PARAM_VALUE")
    count = first.param_count
    seen[first.param_index] = first
    end = time.monotonic() + 30
    while len(seen) < count and time.monotonic() < end:
        p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if p is not None:
            assert p.param_count == count
            seen[p.param_index] = p
    assert sorted(seen) == list(range(count)) and count > 150
    by_name = {p.param_id: p for p in seen.values()}
    sa = by_name["SYS_AUTOSTART"]
    assert sa.param_type == mav.MAV_PARAM_TYPE_INT32 and wire_to_int(sa.param_value) == 10016
    assert by_name["MIS_TAKEOFF_ALT"].param_type == mav.MAV_PARAM_TYPE_REAL32
    m.mav.param_request_read_send(1, 1, b"FOR_Z_K1", -1)
    p = wait(m, "PARAM_VALUE", cond=lambda p: p.param_id == "FOR_Z_K1")
    m.mav.param_request_read_send(1, 1, b"", p.param_index)
    assert wait(m, "PARAM_VALUE", cond=lambda q: q.param_index == p.param_index).param_id \
        == "FOR_Z_K1"
    m.mav.param_set_send(1, 1, b"FOR_Z_K1", 2.25, mav.MAV_PARAM_TYPE_REAL32)
    echo = wait(m, "PARAM_VALUE", cond=lambda q: q.param_id == "FOR_Z_K1")
    assert echo.param_value == 2.25 and echo.param_type == mav.MAV_PARAM_TYPE_REAL32
    m.mav.param_set_send(1, 1, b"FOR_Z_K1", 1e9, mav.MAV_PARAM_TYPE_REAL32)  # out of range
    echo = wait(m, "PARAM_VALUE", cond=lambda q: q.param_id == "FOR_Z_K1")
    assert echo.param_value == 2.25  # rejected: the stored value comes back
    wait(m, "STATUSTEXT", cond=lambda s: "out of range" in s.text)


def test_command_results(gcs) -> None:
    _, m = gcs
    cm = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert command(m, mav.MAV_CMD_DO_SET_SERVO, 1, 1500) == mav.MAV_RESULT_UNSUPPORTED
    assert command(m, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN) == \
        mav.MAV_RESULT_TEMPORARILY_REJECTED  # disarmed
    assert command(m, mav.MAV_CMD_DO_SET_MODE, cm, 99, 0) == mav.MAV_RESULT_DENIED
    assert command(m, mav.MAV_CMD_DO_SET_MODE, cm, NAN, NAN) == mav.MAV_RESULT_DENIED
    assert command(m, mav.MAV_CMD_COMPONENT_ARM_DISARM, 3) == mav.MAV_RESULT_DENIED
    m.mav.command_int_send(1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                           mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, NAN, 0, 0, 5000.0)
    assert wait(m, "COMMAND_ACK", cond=lambda a: a.command == mav.MAV_CMD_NAV_TAKEOFF).result \
        == mav.MAV_RESULT_TEMPORARILY_REJECTED  # disarmed; 5 km up is no reason (PX4)
    assert command(m, mav.MAV_CMD_DO_SET_MODE, cm, 3, 0) == mav.MAV_RESULT_ACCEPTED
    wait(m, "HEARTBEAT", cond=lambda h: h.custom_mode == Mode.POSCTL.custom_mode)
    assert command(m, mav.MAV_CMD_DO_SET_MODE, cm, 4, 1) == mav.MAV_RESULT_ACCEPTED


def _attitude_interval(m, n: int = 12) -> float:
    times = []
    m.recv_match(type="ATTITUDE", blocking=True, timeout=2)
    while len(times) < n:
        a = wait(m, "ATTITUDE")
        times.append(a.time_boot_ms)
    d = sorted(b - a for a, b in zip(times, times[1:], strict=False))
    return d[len(d) // 2] * 1e-3


def test_message_interval_and_request_message(gcs) -> None:
    _, m = gcs
    assert abs(_attitude_interval(m) - 0.05) < 0.003  # PX4-like default: 20 Hz
    assert command(m, mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE,
                   200_000) == mav.MAV_RESULT_ACCEPTED
    assert abs(_attitude_interval(m, 6) - 0.2) < 0.003
    assert command(m, mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 0) == \
        mav.MAV_RESULT_ACCEPTED
    assert command(m, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 60000, 1000) == mav.MAV_RESULT_DENIED
    assert command(m, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == \
        mav.MAV_RESULT_ACCEPTED
    av = wait(m, "AUTOPILOT_VERSION")
    for cap in ("MAVLINK2", "PARAM_FLOAT", "PARAM_ENCODE_BYTEWISE", "MISSION_INT",
                "COMMAND_INT", "SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED"):
        assert av.capabilities & getattr(mav, f"MAV_PROTOCOL_CAPABILITY_{cap}"), cap
    assert not av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_FTP
    assert command(m, mav.MAV_CMD_REQUEST_MESSAGE, 9999) == mav.MAV_RESULT_DENIED


def test_ftp_is_answered_with_a_nak(gcs) -> None:
    _, m = gcs
    path = b"@PARAM/param.pck"
    payload = struct.pack("<HBBBBBBI", 7, 0, 4, len(path), 0, 0, 0, 0) + path
    m.mav.file_transfer_protocol_send(0, 1, 1, list(payload.ljust(251, b"\0")))
    r = wait(m, "FILE_TRANSFER_PROTOCOL")
    seq, _session, opcode, size, req = struct.unpack_from("<HBBBB", bytes(r.payload))
    assert opcode == 129 and req == 4 and seq == 8 and size == 1
    assert bytes(r.payload)[12] == 10  # FileNotFound


def _rtf(m, seconds: float) -> float:
    """Simulated seconds per wall second, from ATTITUDE stamps."""
    a0, w0 = wait(m, "ATTITUDE").time_boot_ms, time.monotonic()
    last = a0
    while time.monotonic() - w0 < seconds:
        a = m.recv_match(type="ATTITUDE", blocking=True, timeout=0.2)
        if a is not None:
            last = a.time_boot_ms
    return (last - a0) * 1e-3 / (time.monotonic() - w0)


def test_a_command_flood_is_served_without_stalling_the_loop(gcs) -> None:
    _, m = gcs
    before = _rtf(m, 1.0)
    n, acks = 3000, 0
    a0, w0 = wait(m, "ATTITUDE").time_boot_ms, time.monotonic()
    for k in range(n):
        m.mav.command_long_send(1, 1, mav.MAV_CMD_DO_SET_SERVO, 0, 1, 1500, 0, 0, 0, 0, 0)
        if k % 100 == 0:  # drain what came back so far
            while (a := m.recv_match(type="COMMAND_ACK", blocking=False)) is not None:
                acks += 1
    end = time.monotonic() + 2
    last = None
    while time.monotonic() < end:
        a = m.recv_match(type=["COMMAND_ACK", "ATTITUDE"], blocking=True, timeout=0.2)
        if a is not None and a.get_type() == "COMMAND_ACK":
            acks += 1
        elif a is not None:
            last = a
    during = (last.time_boot_ms - a0) * 1e-3 / (time.monotonic() - w0)
    # what the kernel buffer held was answered; the loop kept its pace
    assert acks >= 200, acks
    assert during > 0.3 * before, (during, before)
    assert command(m, mav.MAV_CMD_DO_SET_SERVO, 1, 1500, timeout=2) == \
        mav.MAV_RESULT_UNSUPPORTED


def test_signing_rejects_unsigned_and_accepts_signed(tmp_path) -> None:
    key_file = tmp_path / "key"
    key_file.write_text("fomav test passphrase\n")
    import hashlib

    key = hashlib.sha256(b"fomav test passphrase").digest()
    with sitl(fc_extra=["--signing-key", str(key_file)]) as s:
        m = connect(s.gcs_port)
        hb = wait(m, "HEARTBEAT", 20)
        assert hb.get_msgbuf()[2] & 0x01  # incompat flag: the autopilot signs what it sends
        m.mav.command_long_send(1, 1, mav.MAV_CMD_DO_SET_SERVO, 0, 1, 1500, 0, 0, 0, 0, 0)
        assert m.recv_match(type="COMMAND_ACK", blocking=True, timeout=3) is None
        m.setup_signing(key, sign_outgoing=True)
        assert command(m, mav.MAV_CMD_DO_SET_SERVO, 1, 1500) == mav.MAV_RESULT_UNSUPPORTED
        m.close()


_HOVER = """
name: gcs-internals
duration: 3
mode: lockstep
vehicle: {vehicle}
initial_state: {{position: [0.1, 0, 1]}}
reference: {{type: hover, position: [0, 0, 1]}}
controller: {{name: {controller}}}
"""


@pytest.mark.parametrize("controller", ["foritsm", "pid"])
def test_controller_internals_reach_the_gcs_as_recorded(tmp_path, controller) -> None:
    """FMV_NVF_RATE's DEBUG_VECT and NAMED_VALUE_FLOAT carry the step's internals, the
    same values the FC's record holds for that step: from the values the built-in
    sliding-mode controllers hand over (their dicts stay empty) and from PID's dict."""
    from support import free_port

    from fomav.fc.record import load_record
    from fomav.scenario.sitl_runner import Pair, PairConfig
    from sim.vehicle import DEFAULT_VEHICLE

    scn = tmp_path / "hover.yaml"
    scn.write_text(_HOVER.format(vehicle=DEFAULT_VEHICLE, controller=controller))
    g = free_port()
    pair = Pair(PairConfig(scenario=scn, echo=False, start_timeout=30.0, speed=2.0,
                           fc_record=tmp_path / "fc.npz", fc_extra=["--gcs", f"127.0.0.1:{g}"]))
    m = connect(g)
    vects: dict[str, list] = {}
    floats: dict[str, list] = {}
    pair.start()
    try:
        while not pair.wait(0):
            msg = m.recv_match(type=["DEBUG_VECT", "NAMED_VALUE_FLOAT"], blocking=True,
                               timeout=0.1)
            if msg is None:
                continue
            if msg.get_type() == "DEBUG_VECT":
                vects.setdefault(msg.name, []).append((msg.time_usec, (msg.x, msg.y, msg.z)))
            else:
                floats.setdefault(msg.name, []).append((msg.time_boot_ms, msg.value))
    finally:
        pair.stop()
        m.close()
    series, internals, _ = load_record(tmp_path / "fc.npz")
    stamps = np.asarray(series["time_usec"])
    names = {"e_pos": ("e_x", "e_y", "e_z"), "sigma_att": ("sigma_phi", "sigma_theta",
                                                             "sigma_psi")}
    if controller == "pid":
        names = {"e_pos": ("e_x", "e_y", "e_z")}
        assert "sigma_att" not in vects
    for vect, keys in names.items():
        got = vects[vect]
        assert len(got) >= 10, vect  # 5 Hz over 3 s
        for usec, xyz in got:  # the message's time: the step's, rounded down to the µs
            i = int(np.argmin(np.abs(stamps - usec)))
            assert abs(stamps[i] - usec) <= 1
            want = tuple(np.float32(internals[k][i]) for k in keys)
            assert tuple(np.float32(v) for v in xyz) == want, (vect, usec)
    assert len(floats["sat_thr"]) >= 10 and len(floats["thrust"]) >= 10
