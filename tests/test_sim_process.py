"""The simulator as a real process on real UDP sockets, with the test as its controller.

Every test starts ``python -m sim`` (or ``fomav sim``) as a subprocess on a
free port, talks MAVLink to it with the codec, and always kills it at the end.
"""

from __future__ import annotations

import json
import os
import random
import select
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from mavshared import codec
from sim.rotors import hover_command
from sim.vehicle import load_vehicle

pytestmark = pytest.mark.sitl

ROOT = Path(__file__).resolve().parents[1]
HOVER = hover_command(load_vehicle())
ARMED = codec.ARMED_FLAG


class SimProcess:
    """``python -m sim`` on a free port; ``port`` is read from its ready line."""

    def __init__(self, *args: str, cmd: list[str] | None = None) -> None:
        base = cmd or [sys.executable, "-m", "sim"]
        self.proc = subprocess.Popen(
            [*base, "--bind", "127.0.0.1:0", *args], cwd=ROOT, text=True,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        line = self._readline(10.0)
        assert line.startswith("sim: ready on 127.0.0.1:"), (line, self.stderr_text())
        self.port = int(line.rsplit(":", 1)[1])
        self._stderr = ""

    def _readline(self, timeout: float) -> str:
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        return self.proc.stdout.readline().strip() if ready else ""

    def wait(self, timeout: float = 10.0) -> int:
        return self.proc.wait(timeout)

    def stderr_text(self) -> str:
        if self.proc.poll() is None:
            return ""
        self._stderr = getattr(self, "_stderr", "") or self.proc.stderr.read()
        return self._stderr

    def stats(self) -> dict:
        for line in self.stderr_text().splitlines():
            if line.startswith("sim: stats "):
                return json.loads(line.removeprefix("sim: stats "))
        raise AssertionError(f"no stats line in {self.stderr_text()!r}")

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5)
        for f in (self.proc.stdout, self.proc.stderr):
            f.close()


@pytest.fixture
def start_sim() -> Iterator[Callable[..., SimProcess]]:
    procs: list[SimProcess] = []

    def start(*args: str, **kw) -> SimProcess:
        p = SimProcess(*args, **kw)
        procs.append(p)
        return p

    try:
        yield start
    finally:
        for p in procs:
            p.kill()


class Controller:
    """A minimal flight controller: answers each HIL_SENSOR with a command."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sim = ("127.0.0.1", port)
        self.enc = codec.Encoder(1, 1)
        self.dec = codec.Decoder()
        self.msgs: list = []

    def hello(self) -> None:
        self.sock.sendto(self.enc.heartbeat(2, 12, 0, 0, 3), self.sim)

    def recv(self, timeout: float = 5.0) -> list:
        self.sock.settimeout(timeout)
        try:
            data, _ = self.sock.recvfrom(65536)
        except TimeoutError:
            return []
        out = self.dec.feed(data)
        self.msgs.extend(out)
        return out

    def next_sensor(self, timeout: float = 5.0):
        """The next HIL_SENSOR within ``timeout`` s (other messages are kept), or None."""
        end = time.monotonic() + timeout
        while (left := end - time.monotonic()) > 0:
            for m in self.recv(left):
                if m.get_type() == "HIL_SENSOR":
                    return m
        return None

    def answer(self, time_usec: int, controls: list[float], mode: int = ARMED,
               flags: int = codec.LOCKSTEP_FLAG) -> None:
        self.sock.sendto(self.enc.hil_actuator_controls(time_usec, controls, mode, flags),
                         self.sim)

    def fly(self, command: Callable[[object, dict], list[float]], steps: int | None = None,
            mode: int = ARMED, after: Callable[[int], None] | None = None,
            sim: SimProcess | None = None) -> int:
        """Answer sensor frames until ``steps``, or the sim exits or is silent for 5 s.

        Returns the steps flown: a frame the sim re-sent is answered again, not counted."""
        n = 0
        last = -1  # time_usec of the last sensor frame answered
        latest: dict = {}
        silent_since = time.monotonic()
        while steps is None or n < steps:
            msgs = self.recv(0.1)
            if not msgs:
                if (sim is not None and sim.proc.poll() is not None) or (
                        time.monotonic() - silent_since > 5.0):
                    break
                continue
            silent_since = time.monotonic()
            for m in msgs:
                latest[m.get_type()] = m
            sensor = next((m for m in msgs if m.get_type() == "HIL_SENSOR"), None)
            if sensor is None:
                continue
            self.answer(sensor.time_usec, command(sensor, latest), mode)
            if sensor.time_usec == last:  # re-sent: our answer was late (a busy machine)
                continue
            last = sensor.time_usec
            n += 1
            if after:
                after(n)
        return n

    def of_type(self, name: str) -> list:
        return [m for m in self.msgs if m.get_type() == name]

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def controller() -> Iterator[Callable[[int], Controller]]:
    made: list[Controller] = []

    def make(port: int) -> Controller:
        c = Controller(port)
        made.append(c)
        return c

    try:
        yield make
    finally:
        for c in made:
            c.close()


def hover(_s, _l) -> list[float]:
    return [HOVER] * 4


# --- lockstep flight -----------------------------------------------------------------------

def test_hover_reads_minus_g_and_every_answer_advances_one_step(start_sim, controller,
                                                                tmp_path) -> None:
    rec = tmp_path / "hover.npz"
    sim = start_sim("--duration", "0.5", "--ideal-sensors", "--record", str(rec))
    c = controller(sim.port)
    c.hello()
    assert c.fly(hover, sim=sim) == 250
    assert sim.wait() == 0
    sensors = c.of_type("HIL_SENSOR")
    assert [m.time_usec for m in sensors] == [2000 * k for k in range(250)]
    assert all(m.sysid == 1 and m.compid == codec.SIM_COMPID for m in sensors)
    for m in sensors:
        assert (m.xacc, m.yacc) == pytest.approx((0.0, 0.0), abs=1e-4)
        assert m.zacc == pytest.approx(-9.8, abs=1e-3)
        assert m.fields_updated == 0x1FFF and m.id == 0
    gps = c.of_type("HIL_GPS")
    assert [m.time_usec for m in gps] == [0, 100_000, 200_000, 300_000, 400_000]
    assert all(m.fix_type == 3 and abs(m.alt - 488_000) <= 1 for m in gps)
    truth = c.of_type("HIL_STATE_QUATERNION")
    assert len(truth) == 250 and truth[0].attitude_quaternion == (1.0, 0.0, 0.0, 0.0)
    assert c.of_type("HEARTBEAT")[0].compid == codec.SIM_COMPID
    stats = sim.stats()
    assert stats["steps"] == 250 and stats["answered"] == 250 and stats["exit_code"] == 0
    r = np.load(rec)
    assert r["t"] == pytest.approx(np.arange(250) * 0.002)
    assert np.all(r["motor_cmd"] == np.float32(HOVER))  # as sent: float32 on the wire
    assert r["final_t"] == pytest.approx(0.5)
    assert abs(r["final_state"][2]) < 1e-3  # hovering: z stays put


def test_no_new_frame_until_the_matching_answer(start_sim, controller) -> None:
    sim = start_sim("--duration", "0.1", "--ideal-sensors", "--resend-timeout", "5")
    c = controller(sim.port)
    c.hello()
    assert c.next_sensor().time_usec == 0
    c.answer(2000, [HOVER] * 4)  # answers a frame not sent yet: ignored
    c.answer(0, [HOVER] * 4, flags=0)  # not flagged lockstep: ignored
    assert c.next_sensor(0.3) is None  # the sim waits: no frame, no re-send within its timeout
    c.answer(0, [HOVER] * 4)
    assert c.next_sensor().time_usec == 2000
    c.answer(2000, [HOVER] * 4)
    c.fly(hover, sim=sim)
    assert sim.wait() == 0
    stats = sim.stats()
    assert stats["stale_actuator"] == 1 and stats["not_lockstep"] == 1
    assert stats["resends"] == 0


@pytest.mark.parametrize("rate,period", [(250, 4000), (1000, 1000)])
def test_other_rates(start_sim, controller, rate, period) -> None:
    sim = start_sim("--duration", "0.2", "--rate", str(rate), "--ideal-sensors")
    c = controller(sim.port)
    c.hello()
    assert c.fly(hover, sim=sim) == round(0.2 * rate)
    assert sim.wait() == 0
    times = [m.time_usec for m in c.of_type("HIL_SENSOR")]
    assert np.all(np.diff(times) == period)


def test_climb_raises_gps_altitude_and_lowers_pressure(start_sim, controller) -> None:
    sim = start_sim("--duration", "1.5", "--ideal-sensors")
    c = controller(sim.port)
    c.hello()
    c.fly(lambda s, l: [min(1.0, HOVER * 1.15)] * 4, sim=sim)
    assert sim.wait() == 0
    alts = [m.alt for m in c.of_type("HIL_GPS")]
    assert len(alts) == 15 and alts[-1] > alts[0] + 500  # > 0.5 m up, in mm
    assert all(b >= a for a, b in zip(alts, alts[1:], strict=False))
    sensors = c.of_type("HIL_SENSOR")
    assert sensors[-1].abs_pressure < sensors[0].abs_pressure
    assert sensors[-1].pressure_alt > sensors[0].pressure_alt + 0.5
    assert c.of_type("HIL_GPS")[-1].vd < 0 and c.of_type("HIL_STATE_QUATERNION")[-1].vz < 0


def test_disarmed_commands_are_not_applied(start_sim, controller, tmp_path) -> None:
    rec = tmp_path / "drop.npz"
    sim = start_sim("--duration", "0.3", "--ideal-sensors", "--record", str(rec), "--no-ground")
    c = controller(sim.port)
    c.hello()
    c.fly(hover, mode=0, sim=sim)  # not armed
    assert sim.wait() == 0
    r = np.load(rec)
    assert np.all(r["motor_cmd"] == 0.0)
    assert r["final_state"][2] < -0.2  # falling: ≈ -g t²/2 = -0.44 m less the rotors spinning down


# --- watchdog, peers, bad options ------------------------------------------------------------

def test_watchdog_resends_then_reports_controller_lost(start_sim, controller) -> None:
    sim = start_sim("--resend-timeout", "0.1", "--loss-timeout", "0.8", "--ideal-sensors")
    c = controller(sim.port)
    c.hello()
    assert c.fly(hover, steps=10) == 10
    t0 = time.monotonic()
    resent = []
    while sim.proc.poll() is None and time.monotonic() - t0 < 5:
        resent += [m.time_usec for m in c.recv(0.5) if m.get_type() == "HIL_SENSOR"]
    assert sim.wait() == 3
    assert time.monotonic() - t0 < 3.0  # 0.8 s bound plus process exit
    assert len(resent) >= 4 and set(resent) == {20000}  # the same frame, re-sent
    err = sim.stderr_text()
    assert "sim: error: controller lost" in err and "Traceback" not in err
    assert sim.stats()["resends"] >= 4


def test_free_run_on_loss_keeps_flying_to_the_duration(start_sim, controller, tmp_path) -> None:
    rec = tmp_path / "free.npz"
    sim = start_sim("--loss-timeout", "0.3", "--resend-timeout", "0.1", "--on-loss", "free-run",
                    "--duration", "0.4", "--ideal-sensors", "--record", str(rec))
    c = controller(sim.port)
    c.hello()
    assert c.fly(hover, steps=10) == 10
    assert sim.wait() == 0  # 0.38 s of sim time in real time after the loss
    assert "controller lost; free-running" in sim.stderr_text()
    r = np.load(rec)
    assert len(r["t"]) == 200 and r["final_t"] == pytest.approx(0.4)
    assert np.all(r["motor_cmd"][10:] == np.float32(HOVER))  # the last command, held


def test_peer_that_never_appears_exits_nonzero_within_bound(start_sim) -> None:
    t0 = time.monotonic()
    sim = start_sim("--wait-peer", "0.5")
    assert sim.wait() == 4
    assert time.monotonic() - t0 < 5.0
    lines = [ln for ln in sim.stderr_text().splitlines() if not ln.startswith("sim: stats")]
    assert lines == ["sim: error: no controller answered within --wait-peer 0.5 s"]


def test_target_option_sends_without_waiting_for_a_datagram(start_sim, controller) -> None:
    c = controller(0)
    port = c.sock.getsockname()[1]
    sim = start_sim("--target", f"127.0.0.1:{port}", "--duration", "0.05", "--ideal-sensors")
    c.sim = ("127.0.0.1", sim.port)
    assert c.fly(hover, sim=sim) == 25  # no hello: the sim spoke first
    assert sim.wait() == 0


def one_line_error(proc: subprocess.CompletedProcess) -> str:
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


def run_cli(*args: str, cmd: list[str] | None = None) -> subprocess.CompletedProcess:
    base = cmd or [sys.executable, "-m", "sim"]
    return subprocess.run([*base, *args], cwd=ROOT, capture_output=True, text=True, timeout=30)


def test_port_in_use_is_one_line_and_exit_2() -> None:
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    try:
        port = busy.getsockname()[1]
        p = run_cli("--bind", f"127.0.0.1:{port}")
        assert p.returncode == 2
        line = one_line_error(p)
        assert line.startswith(f"sim: error: --bind: cannot bind UDP 127.0.0.1:{port}: "
                               "Address already in use; held by pid ")
        # the way out: what holds it (this test's own process) and a free port
        assert f"pid {os.getpid()} (" in line
        assert line.endswith("stop it, or give --bind 127.0.0.1:0 for any free port")
        q = run_cli("sim", "--bind", f"127.0.0.1:{port}",
                    cmd=[sys.executable, "-m", "fomav"])
        assert q.returncode == 2 and one_line_error(q).startswith("fomav: error: --bind:")
    finally:
        busy.close()


@pytest.mark.parametrize(
    "args,needle",
    [
        (("--rate", "300"), "--rate: must divide 1000000"),
        (("--rate", "0"), "--rate: must divide 1000000"),
        (("--physics-rate", "0"), "--physics-rate: must be >= 1000"),
        (("--rate", "500", "--physics-rate", "1100"), "--physics-rate: must be >= 1000 and a"),
        (("--rate", "500", "--physics-rate", "500"), "--physics-rate: must be >= 1000 and a"),
        (("--bind", "nohost"), "argument --bind: expected HOST:PORT"),
        (("--bind", "no.such.host.invalid:4560"), "--bind: bad address"),
        (("--scenario", "missing.yaml"), "missing.yaml: scenario file not found"),
        (("--speed", "0"), "--speed: must be > 0"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(args, needle) -> None:
    p = run_cli(*args)
    assert p.returncode == 2 and needle in one_line_error(p)


def test_bad_scenario_sensor_key_via_fomav_sim(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nsensors:\n  gyro: {noise: -1}\n")
    p = run_cli("sim", "--scenario", str(bad), cmd=[sys.executable, "-m", "fomav"])
    assert p.returncode == 2
    assert one_line_error(p) == f"fomav: error: {bad}: sensors.gyro.noise: must be >= 0, got -1"


def test_sigterm_stops_cleanly_and_writes_the_record(start_sim, controller, tmp_path) -> None:
    rec = tmp_path / "term.npz"
    sim = start_sim("--ideal-sensors", "--record", str(rec))
    c = controller(sim.port)
    c.hello()
    c.fly(hover, steps=100)
    sim.proc.send_signal(signal.SIGTERM)
    assert sim.wait() == 0
    assert len(np.load(rec)["t"]) == 100
    assert sim.stats()["steps"] == 100


# --- real time -------------------------------------------------------------------------------

@pytest.mark.realtime
def test_realtime_is_paced_by_the_wall_clock(start_sim, controller) -> None:
    sim = start_sim("--realtime", "--speed", "2", "--duration", "0.6", "--ideal-sensors")
    c = controller(sim.port)
    c.hello()
    t0 = time.monotonic()
    n = 0
    while sim.proc.poll() is None and time.monotonic() - t0 < 10:
        for m in c.recv(0.5):
            if m.get_type() == "HIL_SENSOR":
                c.answer(m.time_usec, [HOVER] * 4, flags=0)
                n += 1
    wall = time.monotonic() - t0
    assert sim.wait() == 0
    assert n == 300
    assert wall >= 0.6 / 2 * 0.95  # not faster than the wall clock times speed
    stats = sim.stats()
    # most steps that gave the controller time had a fresh answer (a loaded machine may
    # miss a few 1 ms deadlines); a host that wakes the sim itself late starves the steps
    # after, which the sim counts apart
    assert stats["steps"] == 300 and 0 <= stats["starved"] <= stats["missing"]
    assert stats["missing"] - stats["starved"] < 150


@pytest.mark.realtime
def test_steps_after_the_sim_was_stopped_count_as_starved(start_sim, controller) -> None:
    """The sim held 0.15 s (SIGSTOP) releases the 75 steps it owes back to back, while the
    controller stays silent 40 ms more: none of them can have a fresh answer, and the sim
    counts them starved (its own lateness), not as answers the controller missed."""
    sim = start_sim("--realtime", "--duration", "1.0", "--ideal-sensors")
    c = controller(sim.port)
    c.hello()
    t0 = time.monotonic()
    held = False
    while sim.proc.poll() is None and time.monotonic() - t0 < 10:
        for m in c.recv(0.5):
            if m.get_type() == "HIL_SENSOR":
                c.answer(m.time_usec, [HOVER] * 4, flags=0)
                if not held and m.time_usec >= 300_000:
                    held = True
                    os.kill(sim.proc.pid, signal.SIGSTOP)
                    time.sleep(0.15)
                    os.kill(sim.proc.pid, signal.SIGCONT)
                    time.sleep(0.04)  # the catch-up takes a few ms
    assert held and sim.wait() == 0
    stats = sim.stats()
    assert stats["steps"] == 500 and stats["late"] >= 50  # 75 periods of 2 ms owed
    assert 50 <= stats["starved"] <= stats["missing"]


# --- bad input during a flight -------------------------------------------------------------------

def altitude_hold(s, latest) -> list[float]:
    """Uses what it receives (baro, gyro, GPS), so a changed input would change the flight."""
    gps = latest.get("HIL_GPS")
    vz = gps.vd * 0.01 if gps else 0.0
    u = HOVER * (1.0 + 0.2 * (489.0 - s.pressure_alt) + 0.1 * vz) - 0.01 * s.xgyro
    return [min(max(u, 0.0), 1.0)] * 4


def attack_datagrams(rng: random.Random, seq: list[int]) -> list[bytes]:
    """Garbage, truncated, bad CRC, MAVLink 1, unknown ids, other sysids, floods."""
    good = codec.Encoder(1, 1)
    other = codec.Encoder(7, 1)
    frame = good.hil_actuator_controls(seq[0], [1.0] * 4, ARMED, 1)
    m1 = mav.MAVLink(None, 1, 1)
    out = []
    kind = seq[1] % 10
    seq[1] += 1
    if kind == 0:
        out.append(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200))))
    elif kind == 1:
        out.append(frame[: rng.randrange(1, len(frame))])
    elif kind == 2:
        bad = bytearray(frame)
        bad[rng.randrange(10, len(bad))] ^= 1 << rng.randrange(8)
        out.append(bytes(bad))
    elif kind == 3:
        out.append(mav.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(m1, force_mavlink1=True))
    elif kind == 4:
        unk = bytearray(frame)
        unk[7:10] = (0x34, 0x12, 0xFF)
        out.append(bytes(unk))
    elif kind == 5:  # another system commanding full throttle
        out.append(other.hil_actuator_controls(seq[0], [1.0] * 4, ARMED, 1))
    elif kind == 6:  # a flood of valid frames in one datagram, from a foreign address
        out.append(b"".join(good.heartbeat(6, 8, 0, 0, 0) for _ in range(20)))
    elif kind == 7:  # a valid, well-timed command from the wrong address
        out.append(frame)
    elif kind == 8:
        out.append(b"\xfd" * rng.randrange(1, 64))
    else:
        out.append(bytes([0xFE, 0x05]) + bytes(rng.randrange(256) for _ in range(30)))
    return out


def fly_recorded(start_sim, controller, rec: Path, attack: bool) -> dict:
    sim = start_sim("--duration", "2.0", "--seed", "11", "--record", str(rec))
    c = controller(sim.port)
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rng = random.Random(99)
    state = [0, 0]  # time_usec of the last sensor frame, attack counter
    sent = [0]

    def strike(n: int) -> None:
        if not attack:
            return
        for _ in range(10):  # 10 per step x 1000 steps = 10,000 datagrams
            for d in attack_datagrams(rng, state):
                attacker.sendto(d, c.sim)
                sent[0] += 1
        # from the controller's own address too: garbage, and a stale command
        c.sock.sendto(bytes(rng.randrange(256) for _ in range(40)), c.sim)
        c.answer(max(0, state[0] - 2000), [1.0] * 4)

    def command(s, latest):
        state[0] = s.time_usec
        return altitude_hold(s, latest)

    try:
        c.hello()
        assert c.fly(command, after=strike, sim=sim) == 1000
        assert sim.wait() == 0
    finally:
        attacker.close()
    stats = sim.stats()
    stats["attack_sent"] = sent[0]
    return stats


def test_random_and_mutated_datagrams_do_not_change_the_flight(start_sim, controller,
                                                               tmp_path) -> None:
    clean = fly_recorded(start_sim, controller, tmp_path / "clean.npz", attack=False)
    hit = fly_recorded(start_sim, controller, tmp_path / "hit.npz", attack=True)
    a, b = np.load(tmp_path / "clean.npz"), np.load(tmp_path / "hit.npz")
    for key in ("t", "state", "rotor_speeds", "disturbance", "motor_cmd", "final_state"):
        assert np.array_equal(a[key], b[key]), key
    assert a["final_state"][2] == pytest.approx(1.0, abs=0.5)  # it did fly (to ≈ 1 m)
    assert hit["attack_sent"] == 10_000
    cs = hit["codec"]
    for counter in ("bad_crc", "truncated", "garbage_bytes", "mavlink1", "unknown_id",
                    "foreign_sysid"):
        assert cs[counter] > 0, counter
    assert hit["foreign_addr"] > 0 and hit["stale_actuator"] >= 999
    assert clean["codec"]["bad_crc"] == 0 and clean["foreign_addr"] == 0
    assert hit["steps"] == clean["steps"] == 1000


def test_fomav_sim_dispatches_to_the_simulator(start_sim, controller) -> None:
    sim = start_sim("--duration", "0.02", "--ideal-sensors",
                    cmd=[sys.executable, "-m", "fomav", "sim"])
    c = controller(sim.port)
    c.hello()
    assert c.fly(hover, sim=sim) == 10
    assert sim.wait() == 0

