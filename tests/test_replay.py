"""Replay to a real UDP listener: byte-exact order, timing at 1x and 10x, a live vehicle, .tlog."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav
from test_log_data import PARAMS, make_flight_log

from fomav.cli import main as cli
from fomav.replay.player import param_from_wire, param_to_wire

REPO = Path(__file__).resolve().parent.parent
PY = sys.executable


def _listener() -> tuple[socket.socket, int]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.2)
    return s, s.getsockname()[1]


def _replay(log: Path, port: int, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", "fomav", "replay", str(log), "--to",
                             f"udp:127.0.0.1:{port}", *extra],
                            cwd=REPO, stdin=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _receive(sock: socket.socket, proc: subprocess.Popen, limit_s: float
             ) -> list[tuple[float, bytes, tuple]]:
    out = []
    end = time.monotonic() + limit_s
    while time.monotonic() < end:
        try:
            data, addr = sock.recvfrom(4096)
        except TimeoutError:
            if proc.poll() is not None:
                break
            continue
        out.append((time.monotonic(), data, addr))
    return out


@pytest.mark.sitl
@pytest.mark.realtime
@pytest.mark.parametrize(("speed", "seconds"), [(1.0, 2.0), (10.0, 10.0)])
def test_replay_byte_exact_in_order_with_scaled_timing(tmp_path: Path, speed: float,
                                                       seconds: float) -> None:
    made = make_flight_log(tmp_path / "f.mcap", seconds=seconds, rate_hz=50.0, gcs_rate_hz=10.0)
    sock, port = _listener()
    proc = _replay(made.path, port, "--speed", str(speed))
    got = _receive(sock, proc, seconds / speed + 15)
    assert proc.wait(timeout=10) == 0, proc.stderr.read()
    sock.close()
    frames = [d for _, d, _ in got]
    assert frames == [f for _, f in made.gcs_frames]  # byte-exact, same order, nothing added
    # a pymavlink listener decodes them all
    parser = mav.MAVLink(None)
    names = [parser.decode(bytearray(f)).get_type() for f in frames]
    assert names.count("HEARTBEAT") == int(seconds)
    # timing: arrival offsets against log offsets / speed, within 5 % of the whole span
    t0_wall, t0_log = got[0][0], made.gcs_frames[0][0]
    span = (made.gcs_frames[-1][0] - t0_log) / 1e9 / speed
    errors = [abs((w - t0_wall) - (t - t0_log) / 1e9 / speed)
              for (w, _, _), (t, _) in zip(got, made.gcs_frames, strict=True)]
    assert max(errors) <= 0.05 * span, (max(errors), span)
    assert (got[-1][0] - t0_wall) == pytest.approx(span, rel=0.05)


@pytest.mark.sitl
@pytest.mark.realtime
def test_replay_says_what_where_and_how_far(tmp_path: Path) -> None:
    """Before the first datagram: what, from where, to where; then progress; HOST:PORT works."""
    made = make_flight_log(tmp_path / "f.mcap", seconds=3.0, rate_hz=50.0, gcs_rate_hz=10.0)
    sock, port = _listener()
    proc = subprocess.Popen([PY, "-m", "fomav", "replay", str(made.path), "--to",
                             f"127.0.0.1:{port}", "--progress", "1"], cwd=REPO,
                            stdin=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    first = proc.stderr.readline() + proc.stderr.readline()
    got = _receive(sock, proc, 20)
    assert proc.wait(timeout=10) == 0
    sock.close()
    assert len(got) == len(made.gcs_frames)  # without udp: it is still UDP to that port
    lines = (first + proc.stderr.read()).splitlines()
    assert lines[0] == f"fomav replay: reading {made.path}"
    assert lines[1].startswith(f"fomav replay: {len(made.gcs_frames)} frames of the 'gcs' link")
    assert f"to udp:127.0.0.1:{port} at 1x" in lines[1]
    progress = [ln for ln in lines if ln.startswith("fomav replay: log ")]
    assert len(progress) >= 2 and all("frames sent, 1x" in ln for ln in progress)
    positions = [float(ln.split()[3]) for ln in progress]
    assert positions == sorted(positions) and positions[0] < positions[-1]
    assert lines[-1].startswith(f"replayed {len(made.gcs_frames)} frames")


@pytest.mark.sitl
@pytest.mark.realtime
def test_replayed_vehicle_is_live_heartbeat_and_params(tmp_path: Path) -> None:
    made = make_flight_log(tmp_path / "f.mcap", seconds=3.0, rate_hz=50.0, gcs_rate_hz=10.0)
    sock, port = _listener()
    proc = _replay(made.path, port, "--speed", "0.1")  # logged heartbeats 10 s apart
    try:
        parser = mav.MAVLink(None)
        heartbeats: list[float] = []
        params: dict[str, mav.MAVLink_param_value_message] = {}
        gcs = mav.MAVLink(None, srcSystem=255, srcComponent=190)
        vehicle = None
        end = time.monotonic() + 15.0
        asked = False
        # until three heartbeats (two gaps) and every parameter have come
        while time.monotonic() < end and (len(heartbeats) < 3 or set(params) != set(PARAMS)):
            try:
                data, vehicle = sock.recvfrom(4096)
            except TimeoutError:
                continue
            for m in parser.parse_buffer(data) or []:
                if m.get_type() == "HEARTBEAT":
                    heartbeats.append(time.monotonic())
                elif m.get_type() == "PARAM_VALUE":
                    params[m.param_id] = m
            if not asked and vehicle is not None:
                sock.sendto(gcs.param_request_list_encode(1, 1).pack(gcs), vehicle)
                sock.sendto(gcs.param_request_read_encode(1, 1, b"SYS_AUTOSTART", -1).pack(gcs),
                            vehicle)
                asked = True
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        sock.close()
    assert len(heartbeats) >= 3  # ~1.5 s apart although the log's are 10 s apart at 0.1x
    assert max(b - a for a, b in zip(heartbeats, heartbeats[1:], strict=False)) < 2.5
    assert set(params) == set(PARAMS)
    for name, (value, typ) in PARAMS.items():
        p = params[name]
        assert p.param_type == typ and p.param_count == len(PARAMS)
        assert param_from_wire(p.param_value, typ) == pytest.approx(value)
    assert params["SYS_AUTOSTART"].param_value != 10016.0  # PX4 byte-wise int encoding


def test_param_wire_encoding_roundtrips() -> None:
    for value, typ in ((10016, mav.MAV_PARAM_TYPE_INT32), (-3, mav.MAV_PARAM_TYPE_INT8),
                       (200, mav.MAV_PARAM_TYPE_UINT8), (2.5, mav.MAV_PARAM_TYPE_REAL32)):
        assert param_from_wire(param_to_wire(value, typ), typ) == value


@pytest.mark.sitl
def test_start_and_loop(tmp_path: Path) -> None:
    made = make_flight_log(tmp_path / "f.mcap", seconds=2.0, rate_hz=50.0, gcs_rate_hz=10.0)
    sock, port = _listener()
    proc = _replay(made.path, port, "--speed", "10", "--start", "1.0", "--loop")
    after = [f for t, f in made.gcs_frames if t >= 1_000_000_000]
    everything = [f for _, f in made.gcs_frames]
    frames: list[bytes] = []
    end = time.monotonic() + 20  # 1 s left at 10x = 0.1 s, then loops of 0.2 s
    while len(frames) < len(after) + len(everything) and time.monotonic() < end:
        try:
            frames.append(sock.recv(4096))
        except TimeoutError:
            continue
    proc.terminate()
    proc.wait(timeout=10)
    sock.close()
    assert frames[: len(after)] == after
    assert frames[len(after): len(after) + len(everything)] == everything


def test_tlog_reads_back_with_pymavlink(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    made = make_flight_log(tmp_path / "f.mcap", seconds=2.0, rate_hz=50.0, gcs_rate_hz=10.0)
    out = tmp_path / "flight.tlog"
    assert cli(["replay", str(made.path), "--tlog", str(out)]) == 0
    conn = mavutil.mavlink_connection(str(out))
    msgs = []
    while (m := conn.recv_match()) is not None:
        msgs.append(m)
    assert [bytes(m.get_msgbuf()) for m in msgs] == [f for _, f in made.gcs_frames]
    stamps = [m._timestamp for m in msgs]
    assert stamps == sorted(stamps)
    assert stamps[-1] - stamps[0] == pytest.approx(
        (made.gcs_frames[-1][0] - made.gcs_frames[0][0]) / 1e9, abs=1e-5)
    assert stamps[0] > 1.6e9  # the run's wall-clock start, so tools show a real date


def test_link_sim_fallback(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from fomav.log import FlightLog
    from mavshared.codec import Encoder

    enc = Encoder(1, 25)
    path = tmp_path / "sim_only.mcap"
    with FlightLog(path) as log:
        for k in range(10):
            log.mavlink("sim", "out", k * 10_000_000, enc.heartbeat(2, 12, 0, 0, 3))
    assert cli(["replay", str(path), "--tlog", str(tmp_path / "a.tlog")]) == 2
    assert "--link sim" in capsys.readouterr().err
    assert cli(["replay", str(path), "--link", "sim", "--tlog", str(tmp_path / "a.tlog")]) == 0


@pytest.mark.parametrize("args", [["--speed", "100"], ["--speed", "0.01"], ["--start", "99"],
                                  ["--to", "udp:127.0.0.1:99999"], ["--to", "nowhere"]])
def test_bad_replay_options(tmp_path: Path, args: list[str],
                            capsys: pytest.CaptureFixture) -> None:
    made = make_flight_log(tmp_path / "f.mcap", seconds=0.5, rate_hz=50.0)
    assert cli(["replay", str(made.path), *args]) == 2
    err = capsys.readouterr().err
    if args[0] == "--start":  # known once the log is read; what it reads was said first
        reading, _, err = err.partition("\n")
        assert reading == f"fomav replay: reading {made.path}"
    assert err.startswith("fomav: error: ") and err.count("\n") == 1


def test_terminal_keys_parse_bursts() -> None:
    from fomav.replay.terminal import parse_keys

    assert parse_keys("\x1b[C\x1b[C x\x1b[Dq") == ["seek:5.0", "seek:5.0", "pause", "seek:-5.0",
                                                    "quit"]


@pytest.mark.sitl
@pytest.mark.realtime
def test_interactive_pause_seek_quit_on_a_pty(tmp_path: Path) -> None:
    import os
    import pty

    made = make_flight_log(tmp_path / "f.mcap", seconds=30.0, rate_hz=20.0, gcs_rate_hz=5.0)
    master, slave = pty.openpty()
    proc = subprocess.Popen([PY, "-m", "fomav", "replay", str(made.path), "--to",
                             "udp:127.0.0.1:9"], cwd=REPO, stdin=slave, stderr=slave,
                            stdout=subprocess.DEVNULL)
    os.close(slave)
    screen = b""

    def read_for(seconds: float) -> None:
        nonlocal screen
        import select

        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if select.select([master], [], [], 0.05)[0]:
                try:
                    screen += os.read(master, 4096)
                except OSError:
                    return

    try:
        read_for(4.0)
        assert b"playing" in screen
        os.write(master, b" ")
        read_for(0.5)
        os.write(master, b"\x1b[C\x1b[C")
        read_for(0.5)
        tail = screen.decode(errors="replace").split("\r")[-1]
        assert "paused" in tail
        clock = float(tail.split("log clock")[1].split("s")[0])
        assert 10.0 <= clock <= 18.0  # a few seconds played, then +10 s of seeks
        os.write(master, b"q")
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
