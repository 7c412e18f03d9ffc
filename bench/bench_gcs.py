"""Cost of the ground-station side per control step, and real-time deadline misses.

1. In process, side by side: one control step (ControlStack.update, FORITSM) against the
   GCS service of the same step (bounded receive + dispatch + telemetry on the simulated
   clock), idle and under a command flood (16 COMMAND_LONGs arriving every step, twice
   the default ``FMV_GCS_MAXDG`` of 8), with a client socket on the other end.
2. Over the real pair in real time (500 Hz, 12 s): the FC clock's deadline misses and
   start jitter (from its record), without a client and with a client flooding 2000
   commands/s, interleaved twice.
"""

from __future__ import annotations

import os
import shutil
import socket
import statistics
import threading
import time

from pymavlink.dialects.v20 import common as mav


def _percentile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


def in_process(steps: int = 5000) -> None:
    from fomav.control import load_controller
    from fomav.control.airframe import load_airframe
    from fomav.control.base import Reference, VehicleState
    from fomav.control.stack import ControlStack
    from fomav.gcs.attach import FcGcs
    from fomav.gcs.cli import GcsOptions

    dt = 1.0 / 500
    af = load_airframe()
    ctrl = load_controller("foritsm", af, dt)
    stack = ControlStack(ctrl, af, dt)
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.setblocking(False)
    g = FcGcs(GcsOptions(gcs=sink.getsockname(), offboard=None), ctrl, "foritsm", None, af,
              dt, (47.397742, 8.545594, 488.0))
    link = g.links[0]
    client = mav.MAVLink(None, 255, 190)
    frame = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_DO_SET_SERVO, 0, 1, 1500, 0, 0,
                                             0, 0, 0).pack(client)
    ref = Reference(pos=(0.0, 0.0, 1.0))
    h = g.health
    h.estimator_ready = h.sensors_ok = h.gps_ok = True
    results = {}
    for label, flood in (("idle", 0), ("flood", 16)):
        ctl, srv = [], []
        for k in range(steps):
            t = k * dt
            for _ in range(flood):
                sink.sendto(frame, link.address)
            st = VehicleState(t=t, pos=(0.0, 0.0, 0.98))
            w0 = time.perf_counter()
            r, _ = g.before(t, st, stack, 4.7)
            _, cmd = stack.update(st, ref)
            w1 = time.perf_counter()
            g.after(t, st, cmd, 0.1, 3)
            w2 = time.perf_counter()
            ctl.append((w1 - w0) * 1e6)
            srv.append((w2 - w1) * 1e6)
            while True:
                try:
                    sink.recvfrom(65535)
                except BlockingIOError:
                    break
        results[label] = (ctl, srv)
        print(f"{label:5s}: control step median {statistics.median(ctl):6.1f} us, "
              f"GCS service median {statistics.median(srv):6.1f} us, "
              f"p99 {_percentile(srv, 0.99):6.1f} us, "
              f"ratio GCS/control {statistics.median(srv) / statistics.median(ctl):.2f}")
    acks = g.server.counters["unsupported"]
    print(f"flood: {acks} commands answered in {steps} steps "
          f"({acks / steps:.1f} per step, limit {g.params.value('FMV_GCS_MAXDG')})")
    g.close()
    sink.close()


def _realtime_run(flood_hz: float, seconds: float = 12.0) -> dict[str, float]:
    """The FC clock's summary (misses, jitter percentiles) of one real-time run."""
    import tempfile
    from pathlib import Path

    from fomav.fc.record import load_record
    from fomav.scenario.sitl_runner import Pair, PairConfig

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.setblocking(False)
    tmp = Path(tempfile.mkdtemp(prefix="bench-gcs-"))
    pair = Pair(PairConfig(scenario=None, realtime=True, echo=False, duration=seconds,
                           fc_record=tmp / "fc.npz", fc_extra=["--gcs", f"127.0.0.1:{port}"]))
    pair.start()
    stop = threading.Event()

    def flood() -> None:
        client = mav.MAVLink(None, 255, 190)
        frame = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_DO_SET_SERVO, 0, 1, 1500,
                                                 0, 0, 0, 0, 0).pack(client)
        peer = None
        period = 1.0 / flood_hz
        nxt = time.perf_counter()
        while not stop.is_set():
            try:
                _, peer = s.recvfrom(65535)
            except BlockingIOError:
                pass
            if peer is not None:
                s.sendto(frame, peer)
            nxt += period
            time.sleep(max(0.0, nxt - time.perf_counter()))

    th = threading.Thread(target=flood, daemon=True) if flood_hz > 0 else None
    if th:
        th.start()
    pair.wait(seconds + 20)
    stop.set()
    pair.stop()
    s.close()
    try:
        return load_record(tmp / "fc.npz")[2]["summary"]["clock"]
    except (OSError, KeyError):
        return {}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def realtime(rounds: int = 2) -> None:
    """Idle and flooded runs, interleaved, ``rounds`` times (a shared machine varies)."""
    for _ in range(rounds):
        for label, hz in (("no client", 0.0), ("flood 2000/s", 2000.0)):
            c = _realtime_run(hz)
            if not c:
                print(f"real time, {label:12s}: no FC record")
                continue
            print(f"real time, {label:12s}: {int(c['misses'])} deadline misses in "
                  f"{int(c['steps'])} steps ({100 * c['miss_ratio']:.2f} %), start jitter "
                  f"p50 {c['jitter_p50_us']:.0f} us, p99 {c['jitter_p99_us']:.0f} us, "
                  f"p99.9 {c['jitter_p999_us']:.0f} us")
    print(f"load average: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")


def main() -> None:
    in_process()
    realtime()


if __name__ == "__main__":
    main()
