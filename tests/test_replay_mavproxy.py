"""MAVProxy, headless through stdin/stdout, sees a replayed flight as a live vehicle.

The log comes from a real lockstep ``fomav sitl`` run with a pymavlink ground station
on the GCS link (so the autopilot streams telemetry to it and the log holds that
stream); ``fomav replay --loop`` sends it to MAVProxy. Through MAVProxy's output: the
vehicle is detected (PX4 autopilot, the logged mode and arming state), every parameter
in the log is received (MAVProxy tries MAVLink FTP first: replay NAKs it as the live
autopilot does) and ``param show`` gives the logged value, and the position and
attitude it shows are logged ones. Also: replay's FTP NAK, against a pymavlink client.
"""

from __future__ import annotations

import socket
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import orjson
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav
from test_log_data import make_flight_log
from test_mavproxy import MAVPROXY, Proxy

from fomav.log import open_log

pytestmark = pytest.mark.gcs

REPO = Path(__file__).resolve().parents[1]
NOMINAL = REPO / "scenarios" / "paper-nominal.yaml"
PY = sys.executable
GAIN = "FOR_X_K1"
needs_mavproxy = pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed")


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _replay(log: Path, port: int, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", "fomav", "replay", str(log), "--to",
                             f"udp:127.0.0.1:{port}", *extra], cwd=REPO,
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def _stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        p.terminate()
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)


@pytest.fixture(scope="module")
def gcs_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """6 s of the nominal scenario in lockstep, a pymavlink GCS heartbeating on the GCS link."""
    path = tmp_path_factory.mktemp("replay_mavproxy") / "gcs.mcap"
    gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
    port = gcs.port.getsockname()[1]
    p = subprocess.Popen([PY, "-m", "fomav", "sitl", "--scenario", str(NOMINAL), "--duration",
                          "6", "--sim-bind", "127.0.0.1:0", "--gcs", f"127.0.0.1:{port}",
                          "--no-offboard", "--log", str(path)], cwd=REPO,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        assert gcs.wait_heartbeat(timeout=30) is not None
        end = time.monotonic() + 60
        while p.poll() is None and time.monotonic() < end:
            gcs.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            while gcs.recv_match(blocking=True, timeout=0.05) is not None:
                pass
        assert p.wait(timeout=10) == 0, p.stderr.read().decode()[-2000:]  # type: ignore[union-attr]
    finally:
        _stop(p)
        gcs.close()
    return path


def _logged(path: Path, topic: str) -> list[dict]:
    return [orjson.loads(m.data) for m in open_log(path).messages([topic])]


@pytest.fixture
def proxy_on_replay(gcs_log: Path, tmp_path: Path) -> Iterator[Proxy]:
    """MAVProxy listening on a UDP port, ``fomav replay --loop`` sending the log to it."""
    port = _free_udp_port()
    mp = Proxy(port, tmp_path)
    rp = None
    try:
        mp.expect(r"Waiting for heartbeat", 20)
        rp = _replay(gcs_log, port, "--loop")
        yield mp
    finally:
        if rp is not None:
            _stop(rp)
        mp.close()


def _fields(line: str) -> dict[str, float]:
    """``NAME {a : 1, b : 2.5}`` as printed by MAVProxy's ``status NAME`` -> {a: 1, b: 2.5}."""
    body = line[line.index("{") + 1: line.rindex("}")]
    return {k.strip(): float(v) for k, v in (kv.split(":") for kv in body.split(","))}


@needs_mavproxy
def test_mavproxy_sees_the_replayed_vehicle_and_its_parameters(gcs_log: Path,
                                                                proxy_on_replay: Proxy) -> None:
    mp = proxy_on_replay
    params = _logged(gcs_log, "/fc/params")
    n_params = len({p["name"] for p in params})
    gain = {p["value"] for p in params if p["name"] == GAIN}
    assert len(gain) == 1  # never changed in flight: the replay's answer is this value
    hb_log = _logged(gcs_log, "/mavlink/gcs/out/HEARTBEAT")[-1]
    hb_msg = mav.MAVLink_heartbeat_message(hb_log["type"], hb_log["autopilot"],
                                           hb_log["base_mode"], hb_log["custom_mode"],
                                           hb_log["system_status"], hb_log["mavlink_version"])
    mode = mavutil.mode_string_v10(hb_msg)
    armed = bool(hb_log["base_mode"] & mav.MAV_MODE_FLAG_SAFETY_ARMED)

    mp.expect(r"Detected vehicle 1:1 on link 0", 20)
    got = int(mp.expect(r"Received (\d+) parameters", 30).group(1))
    assert got == n_params, got
    seen = "".join(mp.lines)
    assert f"Mode {mode}" in seen and f"{mode}>" in seen, seen[-2000:]
    assert ("ARMED" in seen) == armed
    assert "FTP: request timed out" not in seen  # NAK'd, not left to time out

    mp.send(f"param show {GAIN}")
    shown = float(mp.expect(rf"{GAIN}\s+([-\d.e]+)\s*$").group(1))
    assert shown == pytest.approx(gain.pop(), rel=1e-6)

    mp.send("status HEARTBEAT")
    hb = _fields(mp.expect(r"\d+: HEARTBEAT \{.*\}").group(0))
    assert hb["autopilot"] == mav.MAV_AUTOPILOT_PX4 and hb["type"] == mav.MAV_TYPE_QUADROTOR
    assert hb["custom_mode"] == hb_log["custom_mode"]

    # position and attitude: what MAVProxy shows is a logged message (byte-exact replay)
    mp.send("status GLOBAL_POSITION_INT")
    pos = _fields(mp.expect(r"\d+: GLOBAL_POSITION_INT \{.*\}").group(0))
    logged_pos = {(m["lat"], m["lon"], m["alt"], m["relative_alt"])
                  for m in _logged(gcs_log, "/mavlink/gcs/out/GLOBAL_POSITION_INT")}
    assert (pos["lat"], pos["lon"], pos["alt"], pos["relative_alt"]) in logged_pos
    assert pos["relative_alt"] > 500  # in flight: above home (mm)
    mp.send("status ATTITUDE")
    att = _fields(mp.expect(r"\d+: ATTITUDE \{.*\}").group(0))
    logged_att = _logged(gcs_log, "/mavlink/gcs/out/ATTITUDE")
    assert any(all(abs(att[k] - m[k]) < 1e-9 for k in ("roll", "pitch", "yaw"))
               for m in logged_att), att


def _ftp_request(gcs: mav.MAVLink, seq: int, opcode: int, data: bytes = b"") -> bytes:
    head = struct.pack("<HBBBBBBI", seq, 0, opcode, len(data), 0, 0, 0, 0)
    payload = (head + data).ljust(251, b"\0")
    return gcs.file_transfer_protocol_encode(0, 1, 1, list(payload)).pack(gcs)


def test_replay_naks_ftp_like_the_live_autopilot(tmp_path: Path) -> None:
    """OpenFileRO -> NAK FileNotFound, an unknown opcode -> NAK UnknownCommand, Reset -> ACK."""
    made = make_flight_log(tmp_path / "f.mcap", seconds=3.0, rate_hz=50.0, gcs_rate_hz=10.0)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    proc = _replay(made.path, sock.getsockname()[1], "--loop")
    gcs = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    parser = mav.MAVLink(None)
    answers: dict[int, bytes] = {}
    try:
        vehicle = None
        end = time.monotonic() + 10
        while time.monotonic() < end and len(answers) < 3:
            try:
                data, addr = sock.recvfrom(4096)
            except TimeoutError:
                continue
            if vehicle is None:
                vehicle = addr
                for seq, op in ((10, 4), (20, 200), (30, 2)):  # OpenFileRO, ?, ResetSessions
                    sock.sendto(_ftp_request(gcs, seq, op, b"@PARAM/param.pck"), vehicle)
            for m in parser.parse_buffer(data) or []:
                if m.get_type() == "FILE_TRANSFER_PROTOCOL":
                    payload = bytes(m.payload)
                    answers[struct.unpack_from("<H", payload)[0]] = payload
    finally:
        _stop(proc)
        sock.close()
    assert set(answers) == {11, 21, 31}, answers.keys()  # seq + 1
    assert answers[11][3] == 129 and answers[11][4] == 1 and answers[11][12] == 10
    assert answers[21][3] == 129 and answers[21][12] == 7
    assert answers[31][3] == 128 and answers[31][4] == 0
