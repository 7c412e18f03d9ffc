"""The live view (``--foxglove``): foxglove-sdk's WebSocket server in the log writer process.

Real parts: real SITL pairs over UDP, the real server, a real WebSocket client
speaking Foxglove's protocol (``tests/foxclient.py`` on ``websockets``) and raw
TCP sockets for what no well-behaved client sends; the MCAP file read back by
the ``mcap`` package. What is checked:

* the advertised channels are the log's (topic, schema name, schema, encodings),
  and what a subscriber receives is byte for byte the log's messages, on the log's
  clock; ``--no-log`` still serves; ``fomav replay --foxglove`` serves the log;
* a client that vanishes mid-flight, and one that subscribes to everything and
  never reads, leave the lockstep flight bit-identical to a flight without any;
* hostile traffic (wrong subprotocol, not HTTP, bad frames, garbage, unknown
  channels, a subscribe flood) is answered or dropped as the protocol says,
  counted, and the flight goes on, bit-identical;
* every count of what clients did (``LiveServer.counts``, the log's ``live``
  metadata, the exit line) is asserted to its exact value; a duplicate flood with
  the SDK's Python logger at DEBUG hangs nothing (its own process); the relay reads
  subscribes across fragments and TCP segments as the SDK does, and turns away
  connections over its limit;
* a port in use is one line and exit 2 with nothing left running or written;
* the shipped layout is its source's output and names only real topics and fields.
"""

from __future__ import annotations

import base64
import json
import logging
import os
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from foxclient import SUBPROTOCOL, FoxgloveClient
from mcap.reader import make_reader

from fomav.errors import UserError
from fomav.log import FlightLog
from fomav.log.live import COUNT_KEYS, LiveServer
from fomav.scenario.sitl_runner import Pair, PairConfig

REPO = Path(__file__).resolve().parents[1]
NOMINAL = REPO / "scenarios" / "paper-nominal.yaml"
PY = sys.executable
FLIGHT_S = 4.0
WATCHED = ("/pose/estimated", "/fc/control", "/mavlink/sim/in/raw")  # raw: LiveWriter.add_raw


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def mcap_messages(path: Path) -> tuple[dict[str, list[tuple[int, bytes]]], dict, dict]:
    """Messages by topic, channels by topic (with their schema) and metadata, read back."""
    msgs: dict[str, list[tuple[int, bytes]]] = {}
    channels: dict[str, tuple] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, ch, m in reader.iter_messages(log_time_order=False):
            msgs.setdefault(ch.topic, []).append((m.log_time, bytes(m.data)))
            channels[ch.topic] = (ch.message_encoding, schema.name, schema.encoding,
                                  bytes(schema.data))
        meta = {r.name: r.metadata for r in reader.iter_metadata()}
    return msgs, channels, meta


def live_counts(meta: dict) -> dict[str, int]:
    """The log's ``live`` metadata: what the live view's clients did, as numbers."""
    return {k: int(v) for k, v in meta["live"].items() if k != "url"}


def only(counts: dict[str, int], **expected: int) -> None:
    """``counts`` are ``expected`` and every other count is 0."""
    assert counts == dict.fromkeys(COUNT_KEYS, 0) | expected, counts


def procs_with(marker: str) -> list[int]:
    """PIDs whose command line contains ``marker`` (a /proc scan)."""
    pids = []
    for entry in os.listdir("/proc"):
        try:
            if entry.isdigit() and marker in Path(f"/proc/{entry}/cmdline").read_text():
                pids.append(int(entry))
        except OSError:
            continue
    return pids


def sitl(*args: str, cwd: Path = REPO) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", "fomav", "sitl", "--sim-bind", "127.0.0.1:0",
                             "--no-gcs", "--no-offboard", *args], cwd=cwd, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


# --- in process: the tee, and live-only building nothing nobody asked for --------------------

def test_a_taken_port_is_a_user_error_naming_the_option() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(UserError, match=rf"^--foxglove 127\.0\.0\.1:{port}: address "
                                            "already in use$"):
            LiveServer("127.0.0.1", port)


def test_live_only_builds_what_a_client_subscribes_to_and_sends_it() -> None:
    server = LiveServer("127.0.0.1", 0)
    log = FlightLog(None, live=server)
    try:
        log.record("/fc/state", 1_000_000, {"a": 1.0}, "fomav.VehicleState")  # makes it
        assert not log.wants("/fc/state", 20_000_000)  # nobody subscribes: not built
        client = FoxgloveClient(server.url)
        assert client.pump_until(lambda c: "/fc/state" in c.by_topic, 10)
        ch = client.by_topic["/fc/state"]
        assert (ch["encoding"], ch["schemaName"], ch["schemaEncoding"]) == \
            ("json", "fomav.VehicleState", "jsonschema")
        client.subscribe(["/fc/state"])
        end = time.monotonic() + 10
        while not log.wants("/fc/state", 20_000_000):
            assert time.monotonic() < end, "the subscription never reached the server"
            client.pump(0.02)
        log.record("/fc/state", 20_000_000, {"a": 2.0}, "fomav.VehicleState")
        assert client.pump_until(lambda c: c.got.messages["/fc/state"], 10)
        assert client.got.messages["/fc/state"] == [(20_000_000, b'{"a":2.0}')]
        assert client.got.times == [20_000_000]  # the log's clock, before its message
        client.close()
    finally:
        log.close()


def test_a_client_that_stops_reading_is_dropped_and_costs_the_writer_nothing() -> None:
    """The SDK's bounded queue: a subscriber that never reads is disconnected with an error
    status once its queue is full; a reading one goes on getting everything; no log call
    waits for either (each well under the 5 ms a GIL hand-off can take). A reader that
    cannot keep up with the rate is dropped the same way (so the rate here is bounded)."""
    server = LiveServer("127.0.0.1", 0)
    log = FlightLog(None, live=server)
    body = {f"k{i}": 0.123456789 for i in range(60)}  # ~1.2 KB, as /fc/control
    try:
        log.record("/fc/state", 1_000_000, body, "fomav.VehicleState")
        stalled, reading = FoxgloveClient(server.url), FoxgloveClient(server.url)
        for c in (stalled, reading):
            assert c.pump_until(lambda c: "/fc/state" in c.by_topic, 10)
            c.subscribe(["/fc/state"])
        end = time.monotonic() + 10
        while not log.wants("/fc/state", 20_000_000) or server.counts["subscriptions"] < 2:
            assert time.monotonic() < end, "the subscriptions never reached the server"
            reading.pump(0.02)
        worst, n = 0.0, 10_000  # ~12 MB: past the stalled one's socket buffers and queue
        done = lambda c: len(c.got.messages["/fc/state"]) >= n  # noqa: E731
        reader = threading.Thread(target=reading.pump_until, args=(done, 60), daemon=True)
        reader.start()  # a fair viewer reads all the time
        for k in range(n):
            t0 = time.perf_counter()
            log.record("/fc/state", 20_000_000 + k * 10_000_000, body, "fomav.VehicleState")
            worst = max(worst, time.perf_counter() - t0)
            if k % 10 == 9:
                time.sleep(0.002)  # ~5 kHz: 10x /fc/control's rate, for a reader in Python
        reader.join(60)
        assert done(reading) and not reading.closed
        stalled.pump(5)  # what the kernel buffered, then the SDK's goodbye
        assert stalled.closed and len(stalled.got.messages["/fc/state"]) < n
        assert "message backlog on the server is full" in stalled.got.status[-1]["message"]
        assert worst < 0.05, worst
        reading.close()
    finally:
        log.close()
    # both connected and subscribed; the SDK shut the stalled one down (its queue full)
    only(server.counts, connections=2, clients=2, subscriptions=2, subscribe_requests=2,
         unsubscriptions=2, slow_dropped=1)


# --- a flight watched live -------------------------------------------------------------------

@pytest.fixture(scope="module")
def watched(tmp_path_factory: pytest.TempPathFactory):
    """A lockstep flight with its log, watched by a client subscribed to the pose and
    ``/fc/control`` from as early as it could."""
    path = tmp_path_factory.mktemp("live") / "run.mcap"
    port = free_tcp_port()
    p = sitl("--scenario", str(NOMINAL), "--duration", str(FLIGHT_S), "--log", str(path),
             "--foxglove", f"127.0.0.1:{port}")
    try:
        client = FoxgloveClient.wait_for(f"ws://127.0.0.1:{port}", timeout=60)
        idle = FoxgloveClient(f"ws://127.0.0.1:{port}")  # connected, never subscribes
        reader = threading.Thread(target=idle.pump, args=(120,), daemon=True)
        reader.start()
        assert client.pump_until(lambda c: set(WATCHED) <= set(c.by_topic), 60)
        client.subscribe(list(WATCHED))
        client.pump(120)  # until the server goes away with the flight
        out, err = p.communicate(timeout=60)
        reader.join(30)
    finally:
        p.kill()
    assert p.returncode == 0, err[-2000:]
    return path, client, out, mcap_messages(path), idle


@pytest.mark.sitl
def test_advertised_channels_are_the_logs(watched) -> None:
    _, client, out, (msgs, channels, _), _ = watched
    assert client.ws.subprotocol == SUBPROTOCOL
    assert client.server_info["name"] == "fomav" and "time" in client.server_info["capabilities"]
    advertised = {t: (c["encoding"], c["schemaName"], c["schemaEncoding"], c["schema"].encode())
                  for t, c in client.by_topic.items()}
    assert set(advertised) == set(channels)  # every topic of the file, no other
    assert advertised == channels
    assert "fc: live view ws://127.0.0.1:" in out


@pytest.mark.sitl
def test_a_subscriber_receives_the_logs_messages_on_the_logs_clock(watched) -> None:
    path, client, out, (msgs, _, meta), _ = watched
    for topic in WATCHED:
        got, logged = client.got.messages[topic], msgs[topic]
        assert got, topic
        assert set(got) <= set(logged), topic  # byte for byte, at the same log times
        times = [t for t, _ in got]
        assert times == sorted(times)
        suffix = [m for m in logged if m[0] >= times[0]]  # from its subscription on
        assert len(got) >= 0.5 * len(suffix), (topic, len(got), len(suffix))
    control = json.loads(client.got.messages["/fc/control"][-1][1])
    assert {"e_x", "sigma_x", "U1_x", "thrust"} <= set(control)
    assert client.got.times == sorted(client.got.times)
    assert client.got.times[-1] == msgs["/fc/control"][-1][0]
    n = len(WATCHED)
    only(live_counts(meta), connections=2, clients=2, subscriptions=n, subscribe_requests=n,
         unsubscriptions=n)
    assert f": 2 connections, 2 clients, {n} subscriptions of {n} asked for\n" in out
    frame = base64.b64decode(json.loads(client.got.messages["/mavlink/sim/in/raw"][0][1])["frame"])
    assert frame[0] == 0xFD  # a whole MAVLink 2 frame, as the file holds it


@pytest.mark.sitl
def test_no_data_without_a_subscription_and_no_clock_without_any(watched) -> None:
    """A client that subscribes to nothing gets the channels and no data; the clock (the
    protocol's, server-wide) goes out only from the first message a subscriber got on."""
    _, client, _, _, idle = watched
    assert idle.closed and set(idle.by_topic) == set(client.by_topic)
    assert not idle.got.messages
    first = min(got[0][0] for got in client.got.messages.values())
    assert client.got.times[0] == first and idle.got.times == client.got.times


@pytest.mark.sitl
def test_no_log_still_serves_and_writes_nothing(tmp_path: Path) -> None:
    port = free_tcp_port()
    p = sitl("--scenario", str(NOMINAL), "--duration", "3", "--no-log", "--foxglove",
             f"127.0.0.1:{port}", cwd=tmp_path)
    try:
        client = FoxgloveClient.wait_for(f"ws://127.0.0.1:{port}", timeout=60)
        assert client.pump_until(lambda c: "/fc/control" in c.by_topic, 60)
        client.subscribe(["/fc/control", "/tf"])
        client.pump(120)
        out, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 0, err[-2000:]
    got = client.got.messages["/fc/control"]
    assert len(got) > 100 and len(client.got.messages["/tf"]) > 10
    assert {"e_z", "sigma_z"} <= set(json.loads(got[-1][1]))
    assert got[-1][0] == round(3.0 * 500 - 1) * 2_000_000  # to the flight's last step
    assert list(tmp_path.iterdir()) == [] and "flight log" not in out


@pytest.mark.sitl
def test_replay_serves_every_topic_of_the_log(watched) -> None:
    path, _, _, (msgs, channels, _), _ = watched
    port = free_tcp_port()
    p = subprocess.Popen([PY, "-m", "fomav", "replay", str(path), "--link", "sim", "--speed",
                          "10", "--to", f"udp:127.0.0.1:{free_tcp_port()}", "--foxglove",
                          f"127.0.0.1:{port}"], cwd=REPO, text=True, stdin=subprocess.DEVNULL,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        client = FoxgloveClient.wait_for(f"ws://127.0.0.1:{port}", timeout=60)
        assert client.pump_until(lambda c: set(channels) <= set(c.by_topic), 30)
        client.subscribe(["/fc/control", "/pose/truth"])
        client.pump(60)
        _, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 0, err
    for topic in ("/fc/control", "/pose/truth"):
        got = client.got.messages[topic]
        assert len(got) > 20 and set(got) <= set(msgs[topic]), topic
    assert "replay: live view ws://127.0.0.1:" in err


# --- the flight is the flight: vanished, stalled and hostile clients -------------------------

LIVE_SPEED = 2.0  # a live flight's lockstep pace: clients connect while it flies


def fly(tmp: Path, tag: str, scenario: Path, live: bool, visitor=None) -> tuple[dict, list]:
    """A lockstep pair flying ``scenario`` with records (and ``--foxglove`` when ``live``);
    ``visitor(url, done)`` runs in a thread meanwhile. Returns the records' arrays (all
    but their metadata) and the FC's stdout lines. A live flight is paced to at most
    ``LIVE_SPEED`` times real time (unpaced, 6 s flew in under a second, over before a
    viewer had subscribed); the clean one is not, so each comparison with it also holds
    the paced flight to the unpaced one."""
    port = free_tcp_port()
    cfg = PairConfig(scenario=scenario, sim_record=tmp / f"{tag}-sim.npz",
                     fc_record=tmp / f"{tag}-fc.npz", echo=False, sim_bind="127.0.0.1:0",
                     log=tmp / f"{tag}.mcap", speed=LIVE_SPEED if live else None,
                     fc_extra=["--foxglove", f"127.0.0.1:{port}"] if live else [])
    pair = Pair(cfg)
    done = threading.Event()
    errors: list[BaseException] = []

    def visit() -> None:
        try:
            visitor(f"ws://127.0.0.1:{port}", done)
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            errors.append(exc)

    th = threading.Thread(target=visit, daemon=True) if visitor else None
    try:
        pair.start()
        if th:
            th.start()
        assert pair.wait(180)
    finally:
        done.set()
        pair.stop()
    if th:
        th.join(30)
    assert not errors, errors
    assert [ch.proc.returncode for ch in pair.children()] == [0, 0], pair.fc.err_lines[-5:]
    arrays = {}
    for side in ("sim", "fc"):
        with np.load(tmp / f"{tag}-{side}.npz", allow_pickle=False) as z:
            arrays |= {f"{side}/{k}": z[k] for k in z.files
                       if k not in ("meta_json", "step_us")}  # the run's timing
    return arrays, pair.fc.lines


@pytest.fixture(scope="module")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The nominal scenario, 6 s (the vehicle's path made absolute)."""
    tree = yaml.safe_load(NOMINAL.read_text())
    tree["duration"] = 6.0
    tree["vehicle"] = str((NOMINAL.parent / tree["vehicle"]).resolve())
    path = tmp_path_factory.mktemp("scen") / "six.yaml"
    path.write_text(yaml.safe_dump(tree))
    return path


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory, scenario: Path) -> dict:
    return fly(tmp_path_factory.mktemp("clean"), "clean", scenario, live=False)[0]


def assert_same_flight(a: dict, b: dict) -> None:
    """Bit for bit: every array of both records (dtype, shape, bytes)."""
    assert a.keys() == b.keys()
    different = [k for k in a if (a[k].dtype, a[k].shape, a[k].tobytes())
                 != (b[k].dtype, b[k].shape, b[k].tobytes())]
    assert not different, different


@pytest.mark.sitl
def test_vanished_and_stalled_clients_leave_the_flight_unchanged(tmp_path, scenario,
                                                                 clean) -> None:
    seen: dict[str, int] = {}

    def visitor(url: str, done: threading.Event) -> None:
        stalled = FoxgloveClient.wait_for(url, timeout=60)  # subscribes, then never reads
        vanishing = FoxgloveClient.wait_for(url, timeout=60)
        for c in (stalled, vanishing):
            assert c.pump_until(lambda c: "/fc/control" in c.by_topic, 60)
            c.pump(0.2)  # the rest of the channels advertised by now
            c.subscribe(sorted(c.by_topic))
        seen["subscribed"] = len(stalled.subs) + len(vanishing.subs)
        assert vanishing.pump_until(lambda c: len(c.got.messages["/fc/control"]) >= 300, 60)
        seen["before_vanishing"] = len(vanishing.got.messages["/fc/control"])
        vanishing.vanish()  # no close handshake: a killed viewer
        done.wait(120)
        stalled.vanish()

    live, lines = fly(tmp_path, "live", scenario, live=True, visitor=visitor)
    assert seen["before_vanishing"] >= 300
    assert_same_flight(clean, live)
    n = seen["subscribed"]
    # the vanished one: a reset, no close; the stalled one never read its close at the end
    counts = live_counts(mcap_messages(tmp_path / "live.mcap")[2])
    only(counts, connections=2, clients=2, subscriptions=n, subscribe_requests=n,
         unsubscriptions=n, vanished=1, stalled_at_exit=1)
    report = next(x for x in lines if "live view ws://" in x and "subscriptions" in x)
    assert report.endswith(f": 2 connections, 2 clients, {n} subscriptions of {n} asked for; "
                           "dropped or answered: 1 vanished, 1 stalled at exit"), report


def _handshake(port: int, protocol: str | None) -> tuple[socket.socket, bytes]:
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall((f"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
               f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
               "Sec-WebSocket-Version: 13\r\n"
               + (f"Sec-WebSocket-Protocol: {protocol}\r\n" if protocol else "")
               + "\r\n").encode())
    return s, s.recv(4096)


def _frame(opcode: int, payload: bytes, masked: bool = True, rsv: int = 0,
           fin: bool = True) -> bytes:
    """One WebSocket frame as a client sends it (RFC 6455: masked) or, to test, not."""
    n = len(payload)
    head = bytes([(0x80 if fin else 0) | rsv | opcode])
    m = 0x80 if masked else 0
    head += bytes([m | n]) if n < 126 else bytes([m | 126]) + struct.pack(">H", n)
    if not masked:
        return head + payload
    key = os.urandom(4)
    return head + key + bytes(b ^ key[i % 4] for i, b in enumerate(payload))


def _closed_by_server(s: socket.socket) -> bool:
    """Whether the server ends the connection (FIN or RST) within 5 s."""
    s.settimeout(5)
    try:
        while s.recv(65536):
            pass
    except ConnectionResetError:
        return True
    except TimeoutError:
        return False
    return True


@pytest.mark.sitl
def test_hostile_traffic_is_answered_counted_and_the_flight_goes_on(tmp_path, scenario,
                                                                    clean) -> None:
    seen: dict[str, object] = {}

    def visitor(url: str, done: threading.Event) -> None:
        port = int(url.rsplit(":", 1)[1])
        watcher = FoxgloveClient.wait_for(url, timeout=60)
        assert watcher.pump_until(lambda c: "/fc/control" in c.by_topic, 60)
        # handshakes the protocol refuses: HTTP 400, connection closed
        for protocol in ("foxglove.websocket.v1", None, "garbage"):
            s, reply = _handshake(port, protocol)
            assert reply.startswith(b"HTTP/1.1 400"), (protocol, reply[:40])
            s.close()
        with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
            s.sendall(b"\x16\x03\x01\x00\xff not HTTP at all\r\n\r\n")
            assert _closed_by_server(s), "not HTTP"
        # frames RFC 6455 forbids: the server closes the connection
        huge = bytes([0x82, 0xFF]) + struct.pack(">Q", 1 << 62) + b"mask"  # 4 EiB announced
        for bad in (_frame(1, b'{"op":"subscribe"}', masked=False), _frame(1, b"{}", rsv=0x40),
                    _frame(1, b"\xff\xfe\xfd"), huge):
            s, reply = _handshake(port, SUBPROTOCOL)
            assert reply.startswith(b"HTTP/1.1 101")
            s.sendall(bad)
            assert _closed_by_server(s), bad[:12]
            s.close()
        # well-framed but wrong: answered with an error status, the connection kept
        flood = FoxgloveClient(url)
        flood.pump(0.2)
        flood.ws.send(b"\x99garbage")  # unknown binary opcode
        flood.ws.send("not json")
        flood.send({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 999_999}]})
        cid = flood.by_topic["/fc/control"]["id"]
        flood.send({"op": "subscribe", "subscriptions": [{"channelId": cid}]})  # no id
        flood.subs[10] = "/fc/control"  # the first subscription is real: data comes
        for i in range(2000):  # a subscribe flood: all the same channel
            flood.send({"op": "subscribe", "subscriptions": [{"id": 10 + i, "channelId": cid}]})
            if i % 100 == 99:  # read the answers (a flooder that never reads is dropped
                flood.pump(0.01)  # when its backlog is full: the SDK's bounded queue)
        assert flood.pump_until(lambda c: len(c.got.status) >= 2003, 60), len(flood.got.status)
        seen["status"] = [m["message"] for m in flood.got.status[:4]]
        seen["levels"] = {m["level"] for m in flood.got.status}
        # and a fair client still gets its data afterwards
        watcher.subscribe(["/fc/control"])
        assert watcher.pump_until(lambda c: len(c.got.messages["/fc/control"]) >= 50, 60)
        seen["served_after"] = len(watcher.got.messages["/fc/control"])
        # its close can wait 10 s: websockets stops reading at 16 unread frames (its
        # max_queue), and data flows to the flooder; the watcher reads on meanwhile
        threading.Thread(target=flood.close, daemon=True).start()
        while not done.is_set():  # a fair viewer reads to the end
            watcher.pump(0.1)
        watcher.close()

    live, lines = fly(tmp_path, "hostile", scenario, live=True, visitor=visitor)
    assert seen["served_after"] >= 50
    status = seen["status"]
    assert "Unknown binary opcode" in status[0] and "Invalid message" in status[1]
    assert "Unknown channel ID: 999999" in status[2] and "missing field `id`" in status[3]
    assert seen["levels"] == {1, 2}  # errors for the garbage, warnings for the duplicates
    assert_same_flight(clean, live)
    counts = live_counts(mcap_messages(tmp_path / "hostile.mcap")[2])
    # 10 connections: the watcher, 3 handshakes refused, 1 not HTTP, 4 bad frames, the
    # flooder; 6 of them clients (past the handshake). Asked for: 1 unknown channel, 2000 of
    # /fc/control by the flooder (1 taken, 1999 duplicates), 1 by the watcher.
    only(counts, connections=10, clients=6, subscriptions=2, unsubscriptions=2,
         subscribe_requests=2002, refused=4, bad_frames=4, invalid=3, unknown_channel=1,
         duplicate_subscribes=1999)
    report = next(x for x in lines if "live view ws://" in x and "subscriptions" in x)
    assert report.endswith(": 10 connections, 6 clients, 2 subscriptions of 2002 asked for; "
                           "dropped or answered: 4 refused, 3 invalid, 1 unknown channel, "
                           "1999 duplicate subscribes, 4 bad frames"), report


# --- the relay: what it counts, and why it is there -----------------------------------------

def flood_while_messages_flow() -> None:
    """A client floods duplicate subscribes while messages flow to it, with the SDK's Python
    logger at DEBUG (which once hung the writer: the SDK's debug records are made under the
    client's lock); prints what happened as JSON. Run in its own process by the test below,
    so that a hang cannot take pytest with it."""
    server = LiveServer("127.0.0.1", 0)
    below_info: list[str] = []

    class Seen(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            if record.levelno < logging.INFO:
                below_info.append(record.getMessage())

    sdk = logging.getLogger("foxglove")
    sdk.setLevel(logging.DEBUG)  # after LiveServer: before the SDK's first debug record
    sdk.addHandler(Seen(logging.DEBUG))
    log = FlightLog(None, live=server)
    body = {f"k{i}": 0.123456789 for i in range(60)}
    log.record("/fc/state", 1_000_000, body, "fomav.VehicleState")
    client = FoxgloveClient(server.url)
    assert client.pump_until(lambda c: "/fc/state" in c.by_topic, 10)
    client.subscribe(["/fc/state"])
    while not log.wants("/fc/state", 20_000_000):
        client.pump(0.02)
    stop, fed = threading.Event(), [0]

    def feed() -> None:
        while not stop.is_set():
            fed[0] += 1
            log.record("/fc/state", 20_000_000 + fed[0] * 10_000_000, body, "fomav.VehicleState")
            time.sleep(0.0005)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    cid = client.by_topic["/fc/state"]["id"]
    for i in range(2000):
        client.send({"op": "subscribe", "subscriptions": [{"id": 2 + i, "channelId": cid}]})
        if i % 100 == 99:
            client.pump(0.01)
    client.pump_until(lambda c: len(c.got.status) >= 2000, 30)
    before = fed[0]
    client.pump(0.5)
    stop.set()
    feeder.join(10)
    client.pump(0.2)  # what came since: a full queue would hold the close handshake 10 s
    client.close()
    log.close()
    print(json.dumps({"fed_after_flood": fed[0] - before, "status": len(client.got.status),
                      "below_info": len(below_info), "counts": server.counts}))


def test_a_duplicate_flood_neither_hangs_the_writer_nor_goes_uncounted() -> None:
    p = subprocess.run([PY, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
                        "import test_live; test_live.flood_while_messages_flow()",
                        str(REPO / "tests")], capture_output=True, text=True, cwd=REPO,
                       timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    got = json.loads(p.stdout.strip().splitlines()[-1])
    assert got["fed_after_flood"] > 50 and got["below_info"] == 0, got  # no record below INFO
    assert got["status"] == 2000, got  # one warning for each duplicate
    only(got["counts"], connections=1, clients=1, subscriptions=1, unsubscriptions=1,
         subscribe_requests=2001, duplicate_subscribes=2000)


def test_a_subscribe_in_fragments_and_single_bytes_is_read_as_the_sdk_reads_it() -> None:
    """The relay reads frames across TCP segments and a text message across fragments
    (RFC 6455 5.4), with pings between, and JSON as the SDK does (escapes decoded, a key
    twice invalid); what it counts as asked for, the SDK took."""
    server = LiveServer("127.0.0.1", 0)
    try:
        cid = server.channel("/a", "json", "x", "jsonschema", b"{}").base.id()
        s, reply = _handshake(server.port, SUBPROTOCOL)
        assert reply.startswith(b"HTTP/1.1 101")
        text = json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": cid}]})
        frames = (_frame(1, text[:9].encode(), fin=False) + _frame(9, b"ping")
                  + _frame(0, text[9:20].encode(), fin=False) + _frame(0, text[20:].encode())
                  + _frame(2, bytes(300)))  # a binary message (the SDK: an unknown opcode)
        for i in range(len(frames)):
            s.sendall(frames[i:i + 1])
        other = server.channel("/b", "json", "x", "jsonschema", b"{}").base.id()
        for text in ('{"op":"\\u0073ubscribe","subscriptions":[{"id":8,"channelId":%d}]}',
                     '{"op":"subscribe","subscriptions":[{"id":9,"id":9,"channelId":%d}]}',
                     '{"op":"subscribe","op":"subscribe","subscriptions":[{"id":10,'
                     '"channelId":%d}]}'):
            s.sendall(_frame(1, (text % other).encode()))  # taken; twice "duplicate field"
        end = time.monotonic() + 10
        while server.counts["subscriptions"] < 2 or server.counts["invalid"] < 3:
            assert time.monotonic() < end, "the subscriptions never reached the SDK"
            time.sleep(0.01)
        s.sendall(_frame(8, b""))
        assert _closed_by_server(s)
        s.close()
    finally:
        server.stop()
    only(server.counts, connections=1, clients=1, subscriptions=2, unsubscriptions=2,
         subscribe_requests=2, invalid=3)


def test_connections_over_the_limit_are_closed_at_once_and_counted(monkeypatch) -> None:
    import fomav.log.liverelay as relay

    monkeypatch.setattr(relay, "MAX_CONNECTIONS", 2)
    server = LiveServer("127.0.0.1", 0)
    try:
        clients = [FoxgloveClient(server.url) for _ in range(2)]
        try:  # the third: reset at once (connect() may see it already)
            with socket.create_connection(("127.0.0.1", server.port), timeout=5) as s:
                assert _closed_by_server(s)
        except ConnectionResetError:
            pass
        clients[0].close()
        late = FoxgloveClient.wait_for(server.url, timeout=10)  # room again
        for c in (clients[1], late):
            c.close()
    finally:
        server.stop()
    only(server.counts, connections=3, clients=3, over_limit=1)


# --- bad input -------------------------------------------------------------------------------

@pytest.mark.sitl
def test_a_port_in_use_is_one_line_exit_2_and_nothing_left(tmp_path: Path) -> None:
    log = tmp_path / "x.mcap"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        p = sitl("--scenario", str(NOMINAL), "--duration", "1", "--log", str(log),
                 "--record-dir", str(tmp_path / "rec"), "--foxglove", f"127.0.0.1:{port}")
        out, err = p.communicate(timeout=120)
        fc = subprocess.run([PY, "-m", "fomav", "fc", "--no-log", "--foxglove",
                             f"127.0.0.1:{port}"], capture_output=True, text=True, cwd=REPO,
                            timeout=60)
    line = f"fomav: error: --foxglove 127.0.0.1:{port}: address already in use"
    assert p.returncode == 2 and err.strip().splitlines() == [line], err
    assert "pair up" not in out and not log.exists()
    assert not (tmp_path / "rec" / "fc.npz").exists() and not procs_with(str(tmp_path / "rec"))
    if (tmp_path / "rec" / "sim.npz").exists():  # the sim, stopped, saves what it flew: nothing
        with np.load(tmp_path / "rec" / "sim.npz") as z:
            assert z["t"].shape == (0,)
    assert fc.returncode == 2 and fc.stderr.strip() == line, fc.stderr
    bad = subprocess.run([PY, "-m", "fomav", "sitl", "--foxglove", "127.0.0.1:99999"],
                         capture_output=True, text=True, cwd=REPO, timeout=60)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines() == [
        "fomav: error: --foxglove '127.0.0.1:99999': expected HOST:PORT with an integer "
        "port 0..65535"], bad.stderr


def test_the_default_address_is_loopback_on_foxgloves_port() -> None:
    """``--foxglove`` alone on fc, sitl and replay: 127.0.0.1:8765; and a server bound
    there listens on the loopback interface only, the SDK behind its relay too (the
    kernel's socket table says)."""
    from fomav.cli import build_parser
    from fomav.commands.fc import live_address

    for argv in (["fc", "--foxglove"], ["sitl", "--foxglove"],
                 ["replay", "x.mcap", "--foxglove"]):
        assert live_address(build_parser(argv[0]).parse_args(argv)) == ("127.0.0.1", 8765)
        assert live_address(build_parser(argv[0]).parse_args(argv[:-1])) is None
    host, _ = live_address(build_parser("fc").parse_args(["fc", "--foxglove"]))
    server = LiveServer(host, 0)
    try:
        listening: dict[int, set[str]] = {server.port: set(), server.sdk_port: set()}
        for table in ("/proc/net/tcp", "/proc/net/tcp6"):
            for row in Path(table).read_text().splitlines()[1:]:
                local, state = row.split()[1], row.split()[3]
                address, port = local.rsplit(":", 1)
                if state == "0A" and int(port, 16) in listening:  # LISTEN
                    listening[int(port, 16)].add(address)
        # 127.0.0.1, and no IPv6 or 0.0.0.0
        assert list(listening.values()) == [{"0100007F"}] * 2, listening
    finally:
        server.stop()


@pytest.mark.sitl
def test_replay_with_a_port_in_use_is_one_line_exit_2(watched) -> None:
    path = watched[0]
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        p = subprocess.run([PY, "-m", "fomav", "replay", str(path), "--link", "sim", "--to",
                            f"udp:127.0.0.1:{free_tcp_port()}", "--foxglove",
                            f"127.0.0.1:{port}"], capture_output=True, text=True, cwd=REPO,
                           stdin=subprocess.DEVNULL, timeout=60)
    assert p.returncode == 2, p.stderr
    assert p.stderr.strip().splitlines() == [
        f"fomav: error: --foxglove 127.0.0.1:{port}: address already in use"], p.stderr
    assert not p.stdout


# --- the layout ------------------------------------------------------------------------------

def _layout_refs(node: object, topics: set[str], paths: set[str]) -> None:
    """Topics (3D settings, log panel) and message paths (plots) a layout names."""
    if isinstance(node, dict):
        for k, v in node.items():
            if k in ("topics",) and isinstance(v, dict):
                topics.update(v)
            elif k == "topicToRender":
                topics.add(v)
            elif k == "value" and isinstance(v, str) and v.startswith("/"):
                paths.add(v)
            _layout_refs(v, topics, paths)
    elif isinstance(node, list):
        for v in node:
            _layout_refs(v, topics, paths)


def test_the_shipped_layout_is_its_sources_output() -> None:
    from fomav.log.layout import layout_json

    assert (REPO / "docs" / "foxglove-layout.json").read_text() == layout_json()


@pytest.mark.sitl
def test_the_layout_names_real_topics_and_fields_of_the_log_and_the_live_view(watched) -> None:
    _, client, _, (msgs, _, _), _ = watched
    layout = json.loads((REPO / "docs" / "foxglove-layout.json").read_text())
    topics: set[str] = set()
    paths: set[str] = set()
    _layout_refs(layout, topics, paths)
    assert {"/pose/estimated", "/pose/truth", "/events"} <= topics
    assert {"/fc/control.e_x", "/fc/control.sigma_psi", "/fc/control.thrust"} <= paths
    panels = json.dumps(layout)
    assert all(f'"panelType": "{t}"' in panels for t in ("ThreeDee", "Plot", "Log"))
    control = json.loads(msgs["/fc/control"][-1][1])
    for path in paths:
        topic, field = path.split(".", 1)
        topics.add(topic)
        assert field in control, path
    assert topics <= set(msgs) and topics <= set(client.by_topic), topics - set(msgs)
