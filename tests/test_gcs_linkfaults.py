"""GCS-link faults (``link: gcs``): the shared engine (mavshared/linkfaults.py) applied by the
FC's GCS endpoint, over real UDP: the endpoint alone, then a real SITL pair with a pymavlink GCS."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav
from support import free_port
from test_gcs_support import command, connect, wait

from fomav.gcs.link import MavEndpoint
from fomav.scenario.sitl_runner import Pair, PairConfig
from mavshared.linkfaults import LinkFaultModel, parse_link_faults
from sim.vehicle import DEFAULT_VEHICLE


def _model(entries, seed=0, link="gcs"):
    return LinkFaultModel(parse_link_faults(entries, "s.yaml"), seed, link)


# --- the shared engine ------------------------------------------------------------------

@pytest.mark.parametrize(("entry", "message"), [
    ({"type": "loss", "link": "gcs", "probability": 1.5}, "[0].probability: must be in [0, 1]"),
    ({"type": "loss", "link": "gcs", "probability": "0.1"}, "probability: must be a number"),
    ({"type": "latency", "link": "gcs"}, "[0].delay: missing (expected a number)"),
    ({"type": "loss", "link": "gcs", "probability": 0.1, "start": 2, "end": 1},
     "end: must be greater than start (got end=1, start=2)"),
    ({"type": "jam", "link": "gcs"}, "[0].type: must be one of loss, burst"),
    ({"type": "loss", "link": "gcs", "probability": 0.1, "gap": 1}, "gap: unknown key"),
    ("loss", "link_faults[0]: expected a mapping with a 'type'"),
])
def test_entries_are_checked_with_key_paths(entry, message):
    with pytest.raises(ValueError) as err:
        parse_link_faults([entry], "s.yaml")
    text = str(err.value)
    assert text.startswith("s.yaml: link_faults[0]") and message in text and "\n" not in text


def test_the_gcs_stream_is_seeded_and_apart_from_the_sim_stream():
    entries = [{"type": "loss", "link": "gcs", "probability": 0.5},
               {"type": "loss", "link": "sim", "probability": 0.5}]
    runs = [[bool(m.decide("out", 0.0)) for _ in range(300)]
            for m in (_model(entries, 4), _model(entries, 4), _model(entries, 5),
                      _model(entries, 4, "sim"))]
    assert runs[0] == runs[1] != runs[2]
    assert runs[0] != runs[3]  # the sim link's decisions are their own stream
    assert len(_model(entries, link="gcs")) == 1 and len(_model(entries, link="sim")) == 1


# --- the endpoint over real UDP ---------------------------------------------------------

@pytest.mark.realtime
def test_endpoint_loses_and_delays_both_directions_over_udp():
    """30 % loss and 50 ms latency both ways inside [1, 2) s of the FC's clock, none outside."""
    model = _model([{"type": "loss", "link": "gcs", "direction": "both", "probability": 0.3,
                     "start": 1, "end": 2},
                    {"type": "latency", "link": "gcs", "direction": "both", "delay": 0.05,
                     "start": 1, "end": 2}], seed=7)
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.setblocking(False)
    sim_t = [0.5]
    ep = MavEndpoint("gcs", ("127.0.0.1", 0), gcs.getsockname(), faults=model,
                     clock=lambda: sim_t[0])
    enc = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    sent_out: dict[int, float] = {}
    sent_in: dict[int, float] = {}
    got_out: dict[int, float] = {}
    got_in: dict[int, float] = {}
    parser = mav.MAVLink(None)
    parser.robust_parsing = True

    def pump() -> None:
        now = time.monotonic()
        for m, _ in ep.poll(100, now):
            got_in.setdefault(m.custom_mode, now)
        while True:
            try:
                data = gcs.recv(512)
            except BlockingIOError:
                break
            for m in parser.parse_buffer(data) or []:
                got_out.setdefault(m.custom_mode, time.monotonic())

    def exchange(i: int, t: float) -> None:
        sim_t[0] = t
        sent_out[i] = time.monotonic()
        ep.send(mav.MAVLink_heartbeat_message(2, 12, 0, i, 0, 3))
        sent_in[i] = time.monotonic()
        gcs.sendto(mav.MAVLink_heartbeat_message(6, 8, 0, i, 0, 3).pack(enc), ep.address)
        pump()
        time.sleep(0.0007)

    n = 1000
    for i in range(n):
        exchange(i, 1.0 + i / n)  # inside the window
    for i in range(n, n + 200):
        exchange(i, 2.5)  # after it
    end = time.monotonic() + 0.2
    while time.monotonic() < end:
        pump()
        time.sleep(0.001)
    try:
        for got, sent, d in ((got_out, sent_out, "out"), (got_in, sent_in, "in")):
            inside = [i for i in range(n) if i in got]
            loss = 1.0 - len(inside) / n
            delay = np.array([got[i] - sent[i] for i in inside])
            after = np.array([got[i] - sent[i] for i in range(n, n + 200) if i in got])
            print(f"\n{d}: loss {loss:.3f} (0.3 asked), delay median {np.median(delay) * 1e3:.1f}"
                  f" ms p90 {np.percentile(delay, 90) * 1e3:.1f} ms (50 asked), after the "
                  f"window {len(after)}/200 in, median {np.median(after) * 1e3:.2f} ms")
            assert abs(loss - 0.3) < 4 * (0.3 * 0.7 / n) ** 0.5
            assert model.counts[f"{d}_lost"] == n - len(inside)
            assert delay.min() >= 0.05 and np.median(delay) < 0.06
            assert len(after) == 200 and np.median(after) < 0.005
    finally:
        ep.close()
        gcs.close()


# --- a real SITL pair with a pymavlink GCS ----------------------------------------------

SCENARIO = """
name: gcs-faulty
duration: {duration}
seed: 3
mode: {mode}
vehicle: {vehicle}
initial_state: {{position: [0, 0, 1]}}
reference: {{type: hover, position: [0, 0, 1]}}
controller: {{name: pid}}
"""
FAULTS = """link_faults:
  - {type: loss, link: gcs, direction: both, probability: 0.3, start: 3, end: 7}
  - {type: latency, link: gcs, direction: both, delay: 0.05, start: 3, end: 7}
"""


def _scenario(tmp_path, name, mode, duration, faults=True):
    path = tmp_path / f"{name}.yaml"
    path.write_text(SCENARIO.format(duration=duration, mode=mode, vehicle=DEFAULT_VEHICLE)
                    + (FAULTS if faults else ""))
    return path


def _pair(tmp_path, scn, name, realtime, gcs_port):
    cfg = PairConfig(scenario=scn, realtime=realtime, echo=False, start_timeout=30.0,
                     sim_record=tmp_path / f"{name}-sim.npz",
                     fc_record=tmp_path / f"{name}-fc.npz",
                     fc_extra=["--gcs", f"127.0.0.1:{gcs_port}"])
    return Pair(cfg)


def _fc_meta(path):
    with np.load(path) as z:
        return json.loads(str(z["meta_json"]))


class _Gcs:
    """A pymavlink ground station: timestamps what arrives, one command in flight at a time."""

    TIMEOUT = 0.25  # s without COMMAND_ACK: the command or its ack was lost
    GAP = 0.02  # s between an outcome and the next command

    def __init__(self, m):
        self.m = m
        self.t = 0.0  # the FC's sim time, from the newest stamp seen
        self.stamps: dict[str, list[tuple[float, float]]] = {"ATTITUDE": [],
                                                             "ATTITUDE_QUATERNION": []}
        self.heartbeats: list[float] = []  # the FC time when each arrived
        self.acks: list[tuple[float, float | None]] = []  # (FC time when sent, latency | None)
        self.late = 0
        self._pending: tuple[float, float] | None = None
        self._next = 0.0

    def run(self, pair, limit: float) -> None:
        end = time.monotonic() + limit
        while not pair.wait(0) and time.monotonic() < end:
            self.step()

    def step(self) -> None:
        now = time.monotonic()
        if self._pending is None and now >= self._next:
            self.m.mav.command_long_send(1, 1, mav.MAV_CMD_DO_SET_SERVO, 0, 1, 1500, 0, 0, 0, 0,
                                         0)
            self._pending = (self.t, now)
        elif self._pending is not None and now - self._pending[1] > self.TIMEOUT:
            self.acks.append((self._pending[0], None))
            self._pending = None
            self._next = now + self.GAP
        msg = self.m.recv_match(blocking=True, timeout=0.005)
        if msg is None:
            return
        now = time.monotonic()
        kind = msg.get_type()
        if kind in self.stamps:
            self.t = max(self.t, msg.time_boot_ms * 1e-3)
            self.stamps[kind].append((msg.time_boot_ms * 1e-3, now))
        elif kind == "HEARTBEAT":
            self.heartbeats.append(self.t)
        elif kind == "COMMAND_ACK" and msg.command == mav.MAV_CMD_DO_SET_SERVO:
            if self._pending is None:
                self.late += 1
            else:
                self.acks.append((self._pending[0], now - self._pending[1]))
                self._pending = None
                self._next = now + self.GAP


@pytest.mark.gcs
@pytest.mark.realtime
def test_gcs_sees_the_losses_and_the_latency_in_real_time(tmp_path):
    """Real time, 8 s hover; 30 % loss and 50 ms latency both ways on the GCS link in [3, 7)."""
    g = free_port()
    pair = _pair(tmp_path, _scenario(tmp_path, "rt", "realtime", 8), "rt", True, g)
    m = connect(g)
    pair.start()
    try:
        wait(m, "HEARTBEAT", 20)
        for msgid in (mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION):
            assert command(m, mav.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 10_000) == \
                mav.MAV_RESULT_ACCEPTED  # 100 Hz each, before the window
        gcs = _Gcs(m)
        gcs.run(pair, 40.0)
        assert pair.wait(15.0)
    finally:
        pair.stop()
        m.close()
    assert [ch.proc.returncode for ch in pair.children()] == [0, 0]

    # Telemetry: each message is one datagram, stamped with the FC time it was sent at.
    # Counted before the window from 1 s, or from when this GCS began to listen (its two
    # commands answered) if that was later: what came before it cannot be counted.
    listening = min(rows[0][0] for rows in gcs.stamps.values()) + 0.02
    start = max(1.0, listening)
    assert start <= 2.0, f"the GCS listened only from {listening:.2f} s (FC time)"
    n_in = n_before = 0
    offsets_before, offsets_in = [], []
    for rows in gcs.stamps.values():
        t = np.array([r[0] for r in rows])
        wall = np.array([r[1] for r in rows])
        before, inside = (t >= start) & (t < 3.0), (t >= 3.0) & (t < 7.0)
        n_before += int(before.sum())
        n_in += int(inside.sum())
        offsets_before += list((wall - t)[before])
        offsets_in += list((wall - t)[inside])
    expected_in = 2 * 100 * 4.0
    rate_before = n_before / (2 * 100 * (3.0 - start))
    loss = 1.0 - n_in / expected_in
    added = np.median(offsets_in) - np.median(offsets_before)
    hb_before = sum(1 for t in gcs.heartbeats if 1.0 <= t < 3.0)
    hb_in = sum(1 for t in gcs.heartbeats if 3.05 <= t < 7.05)
    ok_base = [d for t, d in gcs.acks if (t < 2.8 or t > 7.3) and d is not None]
    base = [d for t, d in gcs.acks if t < 2.8 or t > 7.3]
    inside_acks = [d for t, d in gcs.acks if 3.1 <= t < 6.8]
    ok_in = [d for d in inside_acks if d is not None]
    print(f"\nGCS: telemetry before (from {start:.2f} s) {rate_before:.3f} of 200 Hz, inside "
          f"loss {loss:.3f} (0.3 asked), added delay {added * 1e3:.1f} ms (50 asked); heartbeats "
          f"{hb_before}/2 before, {hb_in}/4 inside; acks {len(ok_base)}/{len(base)} outside, "
          f"latency median {np.median(ok_base) * 1e3:.1f} ms; inside {len(ok_in)}/"
          f"{len(inside_acks)} (0.49 expected), latency median {np.median(ok_in) * 1e3:.1f} ms "
          f"(100 asked: 50 each way), late acks {gcs.late}")
    assert rate_before > 0.97
    assert abs(loss - 0.3) < 4 * (0.3 * 0.7 / expected_in) ** 0.5 + 0.02
    assert 0.045 < added < 0.06
    assert len(ok_base) == len(base) > 10 and np.median(ok_base) < 0.03
    # Which way they were lost, should this fail: only commands go in, so the FC's in_lost
    # are commands, and its count of commands handled against the number sent.
    meta = _fc_meta(tmp_path / "rt-fc.npz")
    lf = meta["summary"]["gcs"]["gcs_link_faults"]
    sent = 2 + len(gcs.acks) + (gcs._pending is not None)
    why = (f"commands sent {sent}, handled by the FC {meta['summary']['gcs']['gcs']['commands']}"
           f", lost inbound {lf['in_lost']}; FC link stats {meta['summary']['gcs']['links']}")
    print(f"FC: {why}")
    assert len(inside_acks) >= 10 and 0.15 < len(ok_in) / len(inside_acks) < 0.85, why
    assert 0.099 < np.median(ok_in) < 0.13 and min(ok_in) >= 0.1
    assert gcs.late == 0

    # The FC counted the same faults; the flight itself is undisturbed.
    assert meta["summary"]["stop"] == "duration"
    assert lf["out_lost"] > 0.2 * n_in and lf["in_lost"] > 0 and lf["out_delayed"] > n_in
    with np.load(tmp_path / "rt-sim.npz") as z:
        z_err = np.abs(z["state"][:, 2] - 1.0)
    print(f"hover: max |z - 1| {z_err.max():.3f} m")
    assert z_err.max() < 0.2


@pytest.mark.gcs
def test_flight_is_bit_identical_with_and_without_gcs_faults_in_lockstep(tmp_path):
    """Lockstep, a GCS commanding throughout: the faults act (counted), the flight is the same."""
    states, counts = [], []
    for name, faults in (("faulty", True), ("clean", False)):
        g = free_port()
        scn = _scenario(tmp_path, name, "lockstep", 10, faults)
        pair = _pair(tmp_path, scn, name, False, g)
        m = connect(g)
        pair.start()
        try:
            gcs = _Gcs(m)
            gcs.run(pair, 60.0)
            assert pair.wait(15.0)
        finally:
            pair.stop()
            m.close()
        assert [ch.proc.returncode for ch in pair.children()] == [0, 0]
        with np.load(tmp_path / f"{name}-sim.npz") as z:
            states.append((z["state"].copy(), z["motor_cmd"].copy()))
        counts.append(_fc_meta(tmp_path / f"{name}-fc.npz")["summary"]["gcs"])
        print(f"\n{name}: {len(gcs.acks)} commands, {sum(d is not None for _, d in gcs.acks)} "
              f"acked; FC counters {counts[-1].get('gcs_link_faults')}")
    assert counts[0]["gcs_link_faults"]["out_lost"] > 0 and "gcs_link_faults" not in counts[1]
    assert counts[0]["gcs"]["commands"] > 0
    assert np.array_equal(states[0][0], states[1][0])
    assert np.array_equal(states[0][1], states[1][1])


@pytest.mark.sitl
def test_fc_reports_a_bad_gcs_entry_in_one_line(tmp_path):
    scn = _scenario(tmp_path, "bad", "lockstep", 1, faults=False)
    scn.write_text(scn.read_text() + "link_faults:\n"
                   "  - {type: latency, link: sim, delay: '1/50*pi'}\n"
                   "  - {type: loss, link: gcs, probability: 2}\n")
    r = subprocess.run([sys.executable, "-m", "fomav", "fc", "--scenario", str(scn), "--no-log",
                        "--wait-sim", "1"], capture_output=True, text=True, timeout=60)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and "link_faults[1].probability: must be in [0, 1] (got 2)" in lines[0]
