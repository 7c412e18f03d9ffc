"""The flight-controller process (``fomav fc``) against a minimal simulator in the test.

Real processes and real UDP sockets: the test binds a socket as the simulator,
speaks the lockstep protocol with the shared codec, and checks what the FC
answers, how it reports bad input, a lost simulator and bad addresses.
"""

from __future__ import annotations

import math
import random
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from fomav.fc.clock import RealtimeClock
from fomav.fc.record import load_record
from mavshared import codec
from mavshared import frames as fr

pytestmark = pytest.mark.sitl

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "scenarios" / "paper-nominal.yaml"
G = 9.8


def start_fc(sim_port: int, *extra: str) -> subprocess.Popen:
    """``fomav fc`` without its flight log (tests/test_log_fc.py tests that)."""
    argv = [sys.executable, "-m", "fomav", "fc", "--sim", f"127.0.0.1:{sim_port}", "--no-log",
            *extra]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=REPO)


class FakeSim:
    """A socket speaking the sim's side of the lockstep protocol."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(5.0)
        self.port = self.sock.getsockname()[1]
        self.enc = codec.Encoder(codec.SIM_SYSID, codec.SIM_COMPID)
        self.dec = codec.Decoder()
        self.peer: tuple[str, int] | None = None

    def recv_until(self, msgid: int, timeout: float = 5.0):
        end = time.monotonic() + timeout
        while (left := end - time.monotonic()) > 0:
            self.sock.settimeout(left)  # the bound is the caller's, not the socket's 5 s
            try:
                data, addr = self.sock.recvfrom(65535)
            except TimeoutError:
                break
            self.peer = addr
            for m in self.dec.feed(data):
                if m.msgid == msgid:
                    return m
        raise AssertionError(f"no message {msgid} within {timeout} s")

    def sensor_frame(self, k: int, period_us: int = 2000) -> bytes:
        """Level hover at (0, 0, 1): HIL_SENSOR + truth + (every 50th) GPS."""
        t = k * period_us
        out = self.enc.hil_sensor(t, 0.0, 0.0, -G, 0.0, 0.0, 0.0, 0.21, 0.01, 0.43,
                                  950.0, 0.0, 489.0, 15.0, 0x1FFF)
        q = fr.euler_to_quat(0.0, 0.0, 0.0)
        out += self.enc.hil_state_quaternion(t, q, 0.0, 0.0, 0.0, 473977420, 85455940,
                                             489000, 0, 0, 0, 0, 0, 0, 0, -1000)
        if k % 50 == 0:
            out += self.enc.hil_gps(t, 3, 473977420, 85455940, 489000, 30, 40, 0, 0, 0, 0,
                                    0, 10)
        return out

    def step(self, k: int):
        self.sock.sendto(self.sensor_frame(k), self.peer)
        while True:
            m = self.recv_until(codec.MSG_HIL_ACTUATOR_CONTROLS)
            if m.time_usec == k * 2000:
                return m

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def fake_sim():
    sim = FakeSim()
    procs: list[subprocess.Popen] = []
    yield sim, procs
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.communicate(timeout=5)
    sim.close()


def test_heartbeat_identity_and_lockstep_answers_when_flying_a_scenario(fake_sim, tmp_path):
    sim, procs = fake_sim
    rec = tmp_path / "fc.npz"
    fc = start_fc(sim.port, "--scenario", str(SCENARIO), "--duration", "0.2", "--truth",
                  "--record", str(rec), "--home", "47.397742,8.545594,488")
    procs.append(fc)
    hb = sim.recv_until(codec.MSG_HEARTBEAT, timeout=20)
    assert (hb.sysid, hb.compid) == (1, mav.MAV_COMP_ID_AUTOPILOT1)
    assert hb.type == mav.MAV_TYPE_QUADROTOR and hb.autopilot == mav.MAV_AUTOPILOT_PX4
    assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.custom_mode >> 16 & 0xFF == 6  # PX4 main mode OFFBOARD
    for k in range(100):  # 0.2 s at 500 Hz: steps 0..99, then the FC stops by itself
        m = sim.step(k)
        assert m.flags & codec.LOCKSTEP_FLAG
        assert m.mode & codec.ARMED_FLAG
        assert all(0.0 <= u <= 1.0 for u in m.controls[:4])
        assert m.controls[4:] == (0.0,) * 12
    out, err = fc.communicate(timeout=10)
    assert fc.returncode == 0, err
    assert "fc: sim link up" in out
    series, internals, meta = load_record(rec)
    assert list(series["time_usec"]) == [k * 2000 for k in range(100)]
    assert np.allclose(series["truth_pos"][:, 2], 1.0, atol=1e-3)  # alt 489 m over home 488
    assert np.isfinite(series["motor_cmd"]).all() and internals


def test_without_a_scenario_the_vehicle_waits_disarmed(fake_sim):
    sim, procs = fake_sim
    fc = start_fc(sim.port)
    procs.append(fc)
    hb = sim.recv_until(codec.MSG_HEARTBEAT, timeout=20)
    assert not hb.base_mode & codec.ARMED_FLAG
    assert hb.system_status == mav.MAV_STATE_STANDBY
    for k in range(20):
        m = sim.step(k)
        assert not m.mode & codec.ARMED_FLAG and m.controls == (0.0,) * 16
    fc.send_signal(2)
    out, err = fc.communicate(timeout=10)
    assert fc.returncode == 0 and "stopped (SIGINT)" in out, (out, err)


def test_bad_input_is_counted_and_dropped_and_the_flight_goes_on(fake_sim):
    sim, procs = fake_sim
    fc = start_fc(sim.port)
    procs.append(fc)
    sim.recv_until(codec.MSG_HEARTBEAT, timeout=20)
    rng = random.Random(3)
    good = sim.sensor_frame(0)
    foreign = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    bad = [
        bytes(rng.randrange(256) for _ in range(40)),  # garbage
        good[:20],  # truncated
        good[:-1] + bytes([good[-1] ^ 0xFF]),  # bad CRC
        _mavlink1_heartbeat(),
        codec.Encoder(7, 1).heartbeat(2, 12, 0, 0, 3),  # other system id
    ]
    for k in range(30):
        for d in bad:
            sim.sock.sendto(d, sim.peer)
        foreign.sendto(sim.sensor_frame(10_000 + k), sim.peer)  # valid, wrong sender
        m = sim.step(k)
        assert m.time_usec == k * 2000
    foreign.close()
    fc.send_signal(15)
    out, err = fc.communicate(timeout=10)
    assert fc.returncode == 0, err
    line = next(x for x in out.splitlines() if x.startswith("fc: stopped"))
    for key in ("bad_crc", "truncated", "garbage_bytes", "mavlink1", "foreign_sysid",
                "foreign_addr"):
        assert f"'{key}'" in line, line
    assert "30 control steps" in line


def _mavlink1_heartbeat() -> bytes:
    from pymavlink.dialects.v10 import common as mav1

    return mav1.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(mav1.MAVLink(None, 1, 1))


def test_sim_lost_goes_to_failsafe_then_exits_nonzero(fake_sim):
    sim, procs = fake_sim
    fc = start_fc(sim.port, "--scenario", str(SCENARIO), "--truth", "--sim-timeout", "0.5",
                  "--lost-exit", "0.5")
    procs.append(fc)
    sim.recv_until(codec.MSG_HEARTBEAT, timeout=20)
    for k in range(10):
        assert sim.step(k).mode & codec.ARMED_FLAG
    t0 = time.monotonic()
    m = sim.recv_until(codec.MSG_HIL_ACTUATOR_CONTROLS, timeout=5)  # the failsafe frame
    assert not m.mode & codec.ARMED_FLAG and m.controls == (0.0,) * 16
    out, err = fc.communicate(timeout=10)
    assert fc.returncode == 3
    assert time.monotonic() - t0 < 5.0
    assert "fc: sim lost" in err and "failsafe: motors off" in err


def test_no_simulator_exits_within_the_bound():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))  # a port nobody answers on
    port = s.getsockname()[1]
    t0 = time.monotonic()
    p = start_fc(port, "--wait-sim", "1")
    out, err = p.communicate(timeout=20)
    s.close()
    assert p.returncode == 4 and "no sensor data from the simulator" in err
    assert time.monotonic() - t0 < 15


@pytest.mark.parametrize("bind,expect", [("in-use", "address already in use"),
                                         ("127.0.0.1:notaport", "integer port"),
                                         ("nosuchhost.invalid:5000", "unknown host")])
def test_bad_bind_is_one_line_and_exit_2(bind, expect):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    if bind == "in-use":
        bind = f"127.0.0.1:{s.getsockname()[1]}"
    p = start_fc(4560, "--bind", bind, "--wait-sim", "1")
    out, err = p.communicate(timeout=20)
    s.close()
    assert p.returncode == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and expect in lines[0] and "Traceback" not in err


@pytest.mark.parametrize("nice", ["20", "-1"])
def test_a_log_build_nice_out_of_range_is_one_line_and_exit_2(nice):
    p = start_fc(4560, "--log-build-nice", nice, "--wait-sim", "1")
    out, err = p.communicate(timeout=20)
    lines = err.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and "--log-build-nice" in lines[0]


def test_bad_scenario_file_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nduration: -1\n")
    p = start_fc(4560, "--scenario", str(bad))
    out, err = p.communicate(timeout=20)
    assert p.returncode == 2 and len(err.strip().splitlines()) == 1 and "bad.yaml" in err


def test_realtime_clock_schedules_from_the_start_and_counts_misses():
    now = [100.0]
    clock = RealtimeClock(0.002, spin_s=0.0, now=lambda: now[0])

    def block(seconds: float) -> None:
        now[0] += seconds

    releases = []
    for k in range(10):
        clock.wait(block)
        releases.append(now[0])
        now[0] += 0.0005 if k != 4 else 0.0031  # step 4 overruns past release 5
        clock.done()
    # No drift: every step starts on the grid t0 + k T except the one right after the
    # overrun, which starts late; the ones after it are back on the grid.
    for k, r in enumerate(releases):
        if k != 5:
            assert math.isclose(r, 100.0 + 0.002 * k, abs_tol=1e-12), k
    assert math.isclose(clock.lateness[5], 0.0011, abs_tol=1e-12)
    assert clock.misses == 1 and clock.summary()["steps"] == 10


def test_realtime_clock_align_delays_the_schedule_onto_a_phase():
    now = [10.0]
    clock = RealtimeClock(0.002, spin_s=0.0, now=lambda: now[0])
    assert clock.release() == 10.0
    shift = clock.align(3.0005)  # any time on the wanted grid, past or future
    assert math.isclose(shift, 0.0005, abs_tol=1e-12)
    assert math.isclose(clock.release(), 10.0005, abs_tol=1e-12)
    assert math.isclose(clock.release(7), 10.0145, abs_tol=1e-12)
    assert clock.align(clock.release(3)) < 1e-9  # already on it: nothing moves
    assert clock.align(clock.release(3) - 1e-15) < 1e-9  # not a whole period for rounding


SO_TIMESTAMP = getattr(socket, "SO_TIMESTAMP", 29)  # Linux's value; Python does not name it


def _arrival(ancillary: list) -> float:
    """A datagram's arrival (wall clock, s) from its SO_TIMESTAMP ``struct timeval``."""
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMP:
            sec, usec = struct.unpack("ll", data[:struct.calcsize("ll")])
            return sec + usec * 1e-6
    raise AssertionError("the kernel stamped no arrival time")


@pytest.mark.realtime
def test_realtime_fc_phases_its_clock_after_the_sims_frames(fake_sim):
    """The fake sim sends level-hover frames every 2 ms on its own clock; once phased,
    the FC answers each frame about a quarter period after it (plus its step), always
    before the next frame, whatever phase the two clocks started with."""
    sim, procs = fake_sim
    fc = start_fc(sim.port, "--scenario", str(SCENARIO), "--truth", "--realtime",
                  "--duration", "1.0", "--rt-priority", "0")
    procs.append(fc)
    sim.recv_until(codec.MSG_HEARTBEAT, timeout=20)
    # each answer's arrival as the kernel stamped it: a test process descheduled for a
    # while (other load on the 2 cores) reads its socket late, but the FC answered on time
    sim.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMP, 1)
    sim.sock.setblocking(False)
    sent: dict[int, float] = {}
    delays: list[float] = []
    t0 = time.perf_counter()
    for k in range(500):
        release = t0 + k * 0.002
        while time.perf_counter() < release:
            try:
                data, ancillary, _, _ = sim.sock.recvmsg(65535, 64)
            except BlockingIOError:
                continue
            now = _arrival(ancillary)
            for m in sim.dec.feed(data):
                if m.msgid == codec.MSG_HIL_ACTUATOR_CONTROLS and m.time_usec in sent \
                        and k > 100:  # phased after 60 frames
                    delays.append(now - sent[m.time_usec])
        sent[k * 2000] = time.time()
        sim.sock.sendto(sim.sensor_frame(k), sim.peer)
    sim.sock.setblocking(True)
    out, _ = fc.communicate(timeout=20)
    assert "real-time clock phased 0.25 period" in out
    median = float(np.median(delays))
    # measured 0.82-0.84 ms (T/4 = 0.5 ms plus the step); unphased this FC answered 1.6-1.7 ms
    # after each frame, racing the next one at 2 ms
    assert 0.0004 < median < 0.0013, median


def test_record_has_the_documented_series(fake_sim, tmp_path):
    sim, procs = fake_sim
    rec = tmp_path / "r.npz"
    fc = start_fc(sim.port, "--scenario", str(SCENARIO), "--duration", "0.1", "--record",
                  str(rec), "--home", "47.397742,8.545594,488")
    procs.append(fc)
    sim.recv_until(codec.MSG_HEARTBEAT, timeout=20)
    for k in range(50):
        sim.step(k)
    fc.communicate(timeout=10)
    series, internals, meta = load_record(rec)
    for name in ("t", "ref_pos", "est_pos", "est_euler", "truth_pos", "thrust", "torque",
                 "motor_cmd", "step_us"):
        assert name in series and len(series[name]) == 50
    assert meta["summary"]["steps"] == 50 and "link" in meta["summary"]
    # estimator at a level hover: attitude within a degree, height from GPS + baro
    assert np.abs(series["est_euler"][-1, :2]).max() < math.radians(1.0)
    assert abs(series["est_pos"][-1, 2] - 1.0) < 0.2


def test_a_resent_step_fuses_its_gps_fix_once(fake_sim, tmp_path):
    """The sim re-sends a step's frames when an answer is late (its watchdog); the FC drops
    the repeated sensor frame and the repeated GPS fix, so a late answer cannot change the
    flight (a repeated fix used to be fused twice)."""
    sim, procs = fake_sim
    rec = tmp_path / "fc.npz"
    fc = start_fc(sim.port, "--scenario", str(SCENARIO), "--duration", "0.4",
                  "--record", str(rec), "--home", "47.397742,8.545594,488")
    procs.append(fc)
    sim.recv_until(codec.MSG_HEARTBEAT, timeout=20)
    for k in range(200):
        if k % 50 == 0 and k:  # the step's datagram arrives twice, as after a re-send
            sim.sock.sendto(sim.sensor_frame(k), sim.peer)
        m = sim.step(k)
        assert m.time_usec == k * 2000
    out, err = fc.communicate(timeout=10)
    assert fc.returncode == 0, err
    summary = load_record(rec)[2]["summary"]
    assert summary["gps"] == 4 and summary["stale_gps"] == 3
    assert summary["stale_sensor"] == 3


def test_the_record_of_internals_taken_as_values_is_the_dicts():
    """``FcRecorder.add`` with the internals as (names, values) (the FC's path for the
    built-in controllers) records what it records from the command's dict, also across a
    change of controller (a new run of rows with other names)."""
    from array import array

    from fomav.control import load_controller
    from fomav.control.airframe import load_airframe
    from fomav.control.base import Reference, VehicleState
    from fomav.control.stack import ControlStack
    from fomav.fc.record import FcRecorder

    af, dt = load_airframe(), 0.002
    by_dict, by_values = FcRecorder(), FcRecorder()
    for name in ("foritsm", "feng2014"):
        now = ControlStack(load_controller(name, af, dt), af, dt)
        taken = ControlStack(load_controller(name, af, dt), af, dt)
        names = taken.internal_names()
        vals = array("d", bytes(8 * len(names)))
        for k in range(50):
            t = k * dt

            def state(t: float = t) -> VehicleState:
                return VehicleState(t=t, pos=(0.2 * math.sin(t), 0.1, 0.9), vel=(0.1, 0.0, 0.0),
                                    euler=(0.01, 0.0, 0.05 * t), euler_rate=(0.0, 0.01, 0.05))
            ref = Reference(pos=(0.0, 0.0, 1.0))
            m1, c1 = now.update(state(), ref)
            m2, c2 = taken.update(state(), ref, True)
            taken.take_internals(vals, 0)
            s = state()
            by_dict.add(k, True, ref, s, None, c1, m1, 10.0, 0.0)
            by_values.add(k, True, ref, s, None, c2, m2, 10.0, 0.0, names, vals)
    a, b = by_dict.internals, by_values.internals
    assert list(a) == list(b) and len(a) > 60
    assert all(a[n].tobytes() == b[n].tobytes() for n in a)
    assert {k: v.tobytes() for k, v in by_dict.arrays().items()} == \
        {k: v.tobytes() for k, v in by_values.arrays().items()}
