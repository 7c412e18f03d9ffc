"""MAVProxy, headless and driven through stdin/stdout, flies the real SITL pair in real time.

Heartbeat and vehicle detected, every parameter received (MAVProxy tries MAVLink FTP
first; the NAK sends it to the parameter protocol), a parameter set and read back, a mode
change, arm, ``takeoff 2`` (climbs to MIS_TAKEOFF_ALT, as on PX4), land (and the
auto-disarm after it); and a GPS failure injected as PX4 SITL users do it from MAVProxy.
Bounded; everything is stopped.

Two MAVProxy facts shape the commands: its ``mode NAME`` fails for PX4 autopilots
(``mavutil.set_mode_px4`` is handed the ``px4_map`` tuple: "required argument is not a
float"), so the mode change goes through ``long DO_SET_MODE``; and ``takeoff N`` sends N as
NAV_TAKEOFF's param7, which PX4 (and fomav) read as altitude AMSL: home is 488 m, so
``takeoff 2`` is below the minimum, home + MIS_TAKEOFF_ALT, and PX4 climbs to that minimum
saying "Using minimum takeoff altitude: 2.50 m". The climb is watched on the offboard link
(the autopilot sends its telemetry there too) with pymavlink.
"""

from __future__ import annotations

import os
import queue
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink
from test_gcs_support import connect, sitl, wait, wait_prearm

from fomav.control import controller_class, resolve_gains
from fomav.log import open_log
from fomav.params.table import build_store, builtin_trees

MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or \
    shutil.which("mavproxy.py")
pytestmark = [pytest.mark.gcs, pytest.mark.realtime, pytest.mark.two_at_once,
              pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed")]


class Proxy:
    """mavproxy.py with a line queue on its stdout."""

    def __init__(self, port: int, cwd: Path):
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        env.pop("DISPLAY", None)
        self.p = subprocess.Popen([MAVPROXY, f"--master=udpin:127.0.0.1:{port}", "--no-state"],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True, cwd=cwd, env=env)
        self.q: queue.Queue[str] = queue.Queue()
        self.lines: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.p.stdout:  # type: ignore[union-attr]
            self.q.put(line)

    def send(self, cmd: str) -> None:
        self.p.stdin.write(cmd + "\n")  # type: ignore[union-attr]
        self.p.stdin.flush()  # type: ignore[union-attr]

    def expect(self, pattern: str, timeout: float = 20.0) -> re.Match:
        rx = re.compile(pattern)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self.q.get(timeout=0.1)
            except queue.Empty:
                continue
            self.lines.append(line)
            m = rx.search(line)
            if m:
                return m
        raise AssertionError(f"no {pattern!r} in MAVProxy's output:\n" +
                             "".join(self.lines[-40:]))

    def close(self) -> None:
        try:
            self.p.stdin.close()  # type: ignore[union-attr]
            self.p.wait(5)
        except (subprocess.TimeoutExpired, OSError, BrokenPipeError):
            self.p.kill()
            self.p.wait(5)


def _climb(m, timeout: float = 30.0) -> list[float]:
    """Heights above home (LOCAL_POSITION_NED) from the climb until 2 s after it stopped."""
    heights: list[float] = []
    end = time.monotonic() + timeout
    settled = None
    while time.monotonic() < end:
        heights.append(-wait(m, "LOCAL_POSITION_NED").z)
        if settled is None and heights[-1] > 2.4:
            settled = time.monotonic() + 2.0
        if settled is not None and time.monotonic() > settled:
            return heights
    raise AssertionError(f"no climb to 2.5 m: {heights[-5:]}")


def _param_set(mp: Proxy, name: str, value: float) -> None:
    """``param set``, then ``param show`` until the echo (PARAM_VALUE) has updated
    MAVProxy's table."""
    mp.send(f"param set {name} {value}")
    end = time.monotonic() + 10.0
    while True:
        mp.send(f"param show {name}")
        got = float(mp.expect(rf"{name}\s+([-\d.e]+)\s*$").group(1))
        if abs(got - value) < 1e-6 or time.monotonic() > end:
            break
        time.sleep(0.1)
    assert abs(got - value) < 1e-6, (name, got)


def test_mavproxy_flies_the_sitl_pair(tmp_path) -> None:
    tree = resolve_gains(controller_class("foritsm"), None)
    n_params = len(build_store(builtin_trees("foritsm", tree), 250.0))
    with sitl(realtime=True, rate=250) as s:
        mp = Proxy(s.gcs_port, tmp_path)
        watch = connect(s.offboard_port)
        try:
            mp.expect(r"Detected vehicle 1:1 on link 0")
            got = int(mp.expect(r"Received (\d+) parameters", 30).group(1))
            assert got == n_params
            _param_set(mp, "FOR_X_K1", 0.75)
            mp.send("long DO_SET_MODE 1 3 0")  # POSCTL
            mp.expect(r"DO_SET_MODE: ACCEPTED")
            mp.expect(r"POSCTL>")
            mp.send("arm throttle")
            mp.expect(r"COMPONENT_ARM_DISARM: ACCEPTED")
            mp.expect(r"ARMED")
            mp.send("takeoff 2")  # 2 m AMSL: below home + MIS_TAKEOFF_ALT (2.5 m)
            mp.expect(r"NAV_TAKEOFF: ACCEPTED")
            mp.expect(r"Using minimum takeoff altitude: 2\.50 m")
            mp.expect(r"Mode TAKEOFF")
            heights = _climb(watch)
            assert abs(heights[-1] - 2.5) < 0.15 and max(heights) < 2.8, heights[-5:]
            mp.expect(r"Mode LOITER", 30)  # takeoff done: hold, as PX4
            mp.send("long NAV_LAND")
            mp.expect(r"NAV_LAND: ACCEPTED")
            mp.expect(r"Mode LAND")
            mp.expect(r"Landing detected", 40)
            mp.expect(r"DISARMED", 20)
        finally:
            mp.close()
            watch.close()


def test_mavproxy_injects_a_gps_failure_as_on_px4_sitl(tmp_path) -> None:
    """PX4 SITL's MAVProxy usage: ``param set SYS_FAILURE_EN 1``, then
    ``long INJECT_FAILURE unit type instance`` (MAV_CMD_INJECT_FAILURE; MAVProxy has no
    failure command of its own). GPS off in hover: the position-loss failsafe descends and
    the vehicle disarms by itself; GPS ok is accepted after it."""
    log = tmp_path / "flight.mcap"
    with sitl(realtime=True, rate=250, log=log) as s:
        mp = Proxy(s.gcs_port, tmp_path)
        watch = connect(s.offboard_port)
        try:
            mp.expect(r"Detected vehicle 1:1 on link 0")
            mp.expect(r"Received \d+ parameters", 30)
            mp.send("long INJECT_FAILURE 4 1 0")  # GPS off while disabled (PX4's default)
            mp.expect(r"INJECT_FAILURE: DENIED")
            _param_set(mp, "SYS_FAILURE_EN", 1)
            mp.send("long INJECT_FAILURE 4 3 0")  # GPS garbage: not in the catalogue
            mp.expect(r"INJECT_FAILURE: UNSUPPORTED")
            mp.send("long DO_SET_MODE 1 4 3")  # Hold
            mp.expect(r"DO_SET_MODE: ACCEPTED")
            wait_prearm(watch)
            mp.send("arm throttle")
            mp.expect(r"ARMED")
            mp.send("long NAV_TAKEOFF 0 0 0 nan nan nan nan")
            mp.expect(r"NAV_TAKEOFF: ACCEPTED")
            mp.expect(r"Mode LOITER", 30)  # at MIS_TAKEOFF_ALT, holding
            mp.send("long INJECT_FAILURE 4 1 0")
            mp.expect(r"INJECT_FAILURE: ACCEPTED")
            mp.expect(r"GNSS data fusion stopped", 5)
            mp.expect(r"Failsafe activated: Autopilot disengaged, switching to Descend", 10)
            mp.expect(r"Mode LAND")
            mp.expect(r"Landing detected", 40)
            mp.expect(r"DISARMED", 20)
            mp.send("long INJECT_FAILURE 4 0 0")  # GPS ok
            mp.expect(r"INJECT_FAILURE: ACCEPTED")
            wait(watch, "SYS_STATUS", 10, lambda st: st.onboard_control_sensors_health
                 & mavlink.MAV_SYS_STATUS_SENSOR_GPS)  # the position is back (disarmed: silent)
            t0 = wait(watch, "ATTITUDE", 5).time_boot_ms  # the global position, stopped
            wait(watch, "GLOBAL_POSITION_INT", 20, lambda m: m.time_boot_ms > t0)  # while invalid
        finally:
            mp.close()
            watch.close()
    events = [(o["name"], o["message"]) for _, _, o in open_log(log).decoded(["/events"])]
    assert [m for n, m in events if n == "fc" and m.startswith("CMD_INJECT")] == [
        "CMD_INJECT_FAILURE, gps off (instance all): sent to the simulator",
        "CMD_INJECT_FAILURE, gps ok (instance all): sent to the simulator"]
    assert sum(n == "sim" and "ACCEPTED" in m for n, m in events) == 2
    assert ("commander", "Global position invalid: no aiding for EKF2_NOAID_TOUT") in events
    assert ("commander", "Disarmed by landing") in events
