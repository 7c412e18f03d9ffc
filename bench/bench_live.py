"""What the live view (``--foxglove``) costs, with a subscribed client and without.

``python -m bench live``, all variants interleaved in rounds (order alternating):

1. **The tee, per message** (in process): ``McapWriter.add_message`` alone, behind
   ``LiveWriter`` with no subscriber, and with a client (another process) subscribed;
   CPU of this process, all threads (the SDK's send threads too).
2. **The writer on a captured real stream**: one lockstep flight's FC-to-writer
   bytes fed to ``LogRecorder`` in fresh processes: no live view; live, no client;
   live with a client subscribed to the layout's topics; live only (``--no-log``)
   without and with that client. CPU µs per 500 Hz step, all threads, and of them the
   live view relay's thread (fomav.log.liverelay).
3. **The flight, lockstep**: ``fomav sitl`` (the pair) with its log and no
   ``--foxglove``, with ``--foxglove`` and no client, with a client subscribed to
   the layout's topics (another process, reading), and with a client subscribed to
   every topic that never reads (a stalled viewer); CPU µs per step of each
   process (the FC, its writer with its threads, the sim) from
   ``/proc/PID/task/*/schedstat`` between two progress lines of the FC (start-up
   and exit left out), and the window's wall µs per step (context only).
4. **The flight, real time**: the same four, 10 s at speed 1: deadline misses,
   jitter p99, and CPU µs per step of each process.

Each flight variant's FC CPU and wall time per step is also given as a ratio to
the flight without ``--foxglove`` of the same round (median of the rounds): the
control loop's cost of the live view. CPU time, not wall time, is the figure on
this shared, loaded machine.
"""

from __future__ import annotations

import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
NOMINAL = REPO / "scenarios" / "paper-nominal.yaml"
LAYOUT_TOPICS = ("/pose/estimated", "/pose/truth", "/tf", "/tf/truth", "/fc/control",
                 "/events")  # what Foxglove subscribes to with docs/foxglove-layout.json
ROUNDS = int(os.environ.get("BENCH_ROUNDS", 5))
RT_ROUNDS = int(os.environ.get("BENCH_RT_ROUNDS", 3))
PARTS = os.environ.get("BENCH_LIVE_PARTS", "tee,writer,lockstep,realtime").split(",")

# A client process: connect, subscribe to argv topics (or all with '*') when advertised,
# read until the server closes (or, with 'stall' first, never read again); print how many
# messages it got.
_CLIENT = r'''
import sys, time
sys.path.insert(0, sys.argv[1])
from foxclient import FoxgloveClient
url, topics = sys.argv[2], sys.argv[3:]
stall = topics[:1] == ["stall"]
topics = topics[1:] if stall else topics
c = FoxgloveClient.wait_for(url, timeout=120)
want = (lambda c: "/fc/control" in c.by_topic) if topics == ["*"] else \
       (lambda c: set(topics) <= set(c.by_topic))
c.pump_until(want, 120)
c.pump(0.2)
c.subscribe(sorted(c.by_topic) if topics == ["*"] else topics)
print("subscribed", flush=True)
if stall:  # websockets stops reading the socket once its queue is full: TCP backs up
    time.sleep(600)
c.pump(600)
print(sum(len(v) for v in c.got.messages.values()), flush=True)
'''


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _client(port: int, topics: tuple[str, ...]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", _CLIENT, str(REPO / "tests"),
                             f"ws://127.0.0.1:{port}", *topics], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)


# --- 1. the tee, per message ------------------------------------------------------------------

def bench_tee(tmp: Path, n: int = 50_000, rounds: int = 3) -> dict[str, float]:
    """CPU ns per ``add_message`` of a 1.5 KB message (a ``/fc/control``'s size)."""
    from fomav.log.live import LiveServer, LiveWriter
    from fomav.log.mcapio import McapWriter

    data = b'{"thrust":14.2,' + b'"k_x":0.123456789012,' * 70 + b'"z":0}'
    best = {"McapWriter alone": 1e18, "LiveWriter, no subscriber": 1e18,
            "LiveWriter, a client subscribed": 1e18}
    for r in range(rounds):
        for name in (list(best) if r % 2 == 0 else list(best)[::-1]):
            mcap = McapWriter(tmp / "tee.mcap", library="fomav bench", compression_level=1)
            server = client = None
            w = mcap
            if name != "McapWriter alone":
                server = LiveServer("127.0.0.1", 0)
                w = LiveWriter(server, mcap)
            cid = w.add_channel("/fc/control", "json", w.add_schema("fomav.Control",
                                                                  "jsonschema", b"{}"))
            if name.endswith("subscribed"):
                client = _client(server.port, ("/fc/control",))
                assert client.stdout.readline().startswith("subscribed")
                while not w.wanted(cid) or not w._live[cid][0]():
                    time.sleep(0.01)
            c0 = time.process_time()
            for k in range(n):
                w.add_message(cid, k * 2_000_000, data)
            best[name] = min(best[name], (time.process_time() - c0) / n * 1e9)
            w.close()
            if client is not None:
                client.wait(30)
    return best


# --- 2. the writer on a captured stream ---------------------------------------------------------

_FEED = r'''
import sys, time
from pathlib import Path
from fomav.fc.logtopics import LogRecorder, WriterSpec
stream, path, live, client = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4] == "1"
head_only = len(sys.argv) > 5  # callgrind: the same run without the measured part
spec = WriterSpec(None if path == "-" else path, {}, ["bench"], (47.397742, 8.545594, 488.0),
                  None, {}, None if live == "-" else ("127.0.0.1", int(live)))
data = Path(stream).read_bytes()
rec = LogRecorder.from_spec(spec)
buf = bytearray()
head = len(data) // 10  # channels made (and advertised) here; measured from here on
def feed(a, b):
    global buf
    for i in range(a, b, 4096):
        buf += data[i:min(i + 4096, b)]
        del buf[:rec.feed(buf)]
feed(0, head)
if client:
    w = rec.log._w
    end = time.monotonic() + 60
    while not any(has() for has, _ in w._live.values()) and time.monotonic() < end:
        time.sleep(0.01)
    time.sleep(0.3)  # the rest of its subscriptions
print("ready", flush=True)
relay = rec.live._relay._thread.native_id if rec.live is not None else None
def thread_s(tid):  # CPU s of one thread of this process (schedstat: ns)
    return int(open(f"/proc/self/task/{tid}/schedstat").read().split()[0]) / 1e9
r0 = thread_s(relay) if relay else 0.0
c0 = time.process_time()
if not head_only:
    feed(head, len(data))
cpu = time.process_time() - c0
relay_cpu = thread_s(relay) - r0 if relay else 0.0
rec.close()
print(cpu, relay_cpu, 0.9)
'''

WRITER_CASES = {  # name -> (file, live, client)
    "log, no --foxglove": (True, False, False),
    "log + live, no client": (True, True, False),
    "log + live, layout client": (True, True, True),
    "live only, no client": (False, True, False),
    "live only, layout client": (False, True, True),
}


def bench_writer(stream: Path, steps: int, tmp: Path,
                 rounds: int = ROUNDS) -> dict[str, list[tuple[float, float]]]:
    """Per case and round: the writer's CPU µs per step (all threads) and its relay
    thread's (fomav.log.liverelay)."""
    out: dict[str, list[tuple[float, float]]] = {c: [] for c in WRITER_CASES}
    names = list(WRITER_CASES)
    for r in range(rounds):
        for name in (names if r % 2 == 0 else names[::-1]):
            file, live, client = WRITER_CASES[name]
            port = _free_port()
            p = subprocess.Popen(
                [sys.executable, "-c", _FEED, str(stream),
                 str(tmp / "feed.mcap") if file else "-", str(port) if live else "-",
                 "1" if client else "0"], stdout=subprocess.PIPE, text=True, cwd=REPO)
            cl = _client(port, LAYOUT_TOPICS) if client else None
            lines = p.communicate(timeout=300)[0].split()
            if cl is not None:
                cl.wait(30)
            cpu, relay, share = (float(x) for x in lines[-3:])
            out[name].append((cpu / (steps * share) * 1e6, relay / (steps * share) * 1e6))
    return out


def bench_writer_instructions(stream: Path, steps: int, tmp: Path,
                              cases: tuple[str, ...]) -> dict[str, float]:
    """Writer instructions per step (callgrind): the full feed minus the same run stopped
    after the head, so start-up, the head and the exit cancel."""
    out = {}
    for name in cases:
        file, live, client = WRITER_CASES[name]
        total = []
        for head_only in (False, True):
            port = _free_port()
            out_file = tmp / f"cg-{len(total)}.out"
            argv = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out_file}",
                    sys.executable, "-c", _FEED, str(stream),
                    str(tmp / "feed.mcap") if file else "-", str(port) if live else "-",
                    "1" if client else "0"] + (["head"] if head_only else [])
            p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True, cwd=REPO)
            cl = _client(port, LAYOUT_TOPICS) if client else None
            _, err = p.communicate(timeout=1800)
            if cl is not None:
                cl.wait(60)
            m = re.search(r"Collected : (\d+)", err)
            total.append(int(m.group(1)) if m else 0)
        out[name] = (total[0] - total[1]) / (steps * 0.9)
    return out


# --- 3, 4. flights -----------------------------------------------------------------------------

def _cpu_ns(pid: int) -> int:
    """CPU ns of every thread of ``pid`` so far (schedstat: ns resolution)."""
    total = 0
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            total += int(Path(f"/proc/{pid}/task/{tid}/schedstat").read_text().split()[0])
        except (OSError, ValueError, IndexError):
            pass
    return total


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


PROGRESS = re.compile(r"^fc: progress t=([0-9.]+)")
MISSES = re.compile(r"real-time clock: (\d+) deadline misses in (\d+) steps, jitter p99 (\d+)")


def _wait_progress(pair, t: float, timeout: float = 300.0) -> float:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for line in reversed(pair.fc.lines):
            m = PROGRESS.match(line)
            if m and float(m.group(1)) >= t:
                return float(m.group(1))
        if pair.fc.proc.poll() is not None:
            break
        time.sleep(0.002)
    raise RuntimeError(f"no progress t={t} from the FC: {pair.fc.err_lines[-3:]}")


def fly(variant: str, realtime: bool, duration: float, tmp: Path) -> dict[str, float]:
    """One flight; CPU µs per step of fc / writer / sim over the window [1 s, duration-1 s]
    of sim time, the window's wall µs per step, and (real time) misses and jitter."""
    from fomav.scenario.sitl_runner import Pair, PairConfig

    port = _free_port()
    extra = ["--progress", "0.25"]
    if variant != "no --foxglove":
        extra += ["--foxglove", f"127.0.0.1:{port}"]
    pair = Pair(PairConfig(scenario=NOMINAL, duration=duration, realtime=realtime,
                           log=tmp / "flight.mcap", echo=False, fc_extra=extra))
    client = (_client(port, LAYOUT_TOPICS) if variant == "layout client" else
              _client(port, ("stall", "*")) if variant == "stalled client" else None)
    try:
        pair.start()
        if client is not None:
            assert client.stdout.readline().startswith("subscribed")
        t_a = _wait_progress(pair, 1.0)
        procs = {"fc": pair.fc.proc.pid, "writer": _children(pair.fc.proc.pid)[0],
                 "sim": pair.sim.proc.pid}
        a = {k: _cpu_ns(p) for k, p in procs.items()}
        w_a = time.perf_counter()
        t_b = _wait_progress(pair, duration - 1.0)
        b = {k: _cpu_ns(p) for k, p in procs.items()}
        w_b = time.perf_counter()
        assert pair.wait(300)
    finally:
        pair.stop()
        if client is not None:
            client.kill()
            client.wait()
    steps = (t_b - t_a) * 500
    out = {k: (b[k] - a[k]) / steps / 1e3 for k in procs}
    out["wall"] = (w_b - w_a) / steps * 1e6
    for line in pair.fc.lines:
        m = MISSES.search(line)
        if m:
            out["misses"], out["rt_steps"], out["p99"] = (float(g) for g in m.groups())
    return out


FLIGHT_VARIANTS = ("no --foxglove", "no client", "layout client", "stalled client")


def bench_flights(tmp: Path, realtime: bool, rounds: int,
                  duration: float) -> dict[str, list[dict[str, float]]]:
    out: dict[str, list[dict[str, float]]] = {v: [] for v in FLIGHT_VARIANTS}
    for r in range(rounds):
        for v in (FLIGHT_VARIANTS if r % 2 == 0 else FLIGHT_VARIANTS[::-1]):
            out[v].append(fly(v, realtime, duration, tmp))
    return out


def _median(rows: list[dict[str, float]], key: str) -> float:
    return statistics.median(r[key] for r in rows if key in r)


def ratios(res: dict[str, list[dict[str, float]]], key: str) -> dict[str, list[float]]:
    """Each variant's ``key`` over the no-``--foxglove`` flight's of the same round."""
    base = res[FLIGHT_VARIANTS[0]]
    return {v: [r[key] / b[key] for r, b in zip(rows, base, strict=True)]
            for v, rows in res.items() if v != FLIGHT_VARIANTS[0]}


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if "tee" in PARTS:
            print("the tee, CPU ns per add_message of 1.5 KB (best of 3, all threads):",
                  flush=True)
            for name, ns in bench_tee(tmp).items():
                print(f"  {name:34s} {ns:7.0f}", flush=True)
        if "writer" in PARTS:
            writer_report(tmp)
        for realtime, rounds, duration in ((False, ROUNDS, 12.0), (True, RT_ROUNDS, 10.0)):
            if ("realtime" if realtime else "lockstep") in PARTS:
                flights_report(tmp, realtime, rounds, duration)


def writer_report(tmp: Path) -> None:
    from bench.bench_log import capture_stream

    print(f"the writer on a captured real stream (CPU µs per 500 Hz step, all threads, "
          f"{ROUNDS} rounds alternating, medians):", flush=True)
    stream, steps = capture_stream(tmp)
    for name, rows in bench_writer(stream, steps, tmp).items():
        us, relay = [r[0] for r in rows], [r[1] for r in rows]
        print(f"  {name:28s} {statistics.median(us):6.1f}  {[round(x, 1) for x in us]}"
              f"  of which the relay thread {statistics.median(relay):4.1f}", flush=True)
    if os.environ.get("BENCH_CALLGRIND"):
        print("the writer's instructions per step (callgrind, 90 % of the stream; the "
              "client outside valgrind):", flush=True)
        for name, n in bench_writer_instructions(stream, steps, tmp,
                                                 tuple(WRITER_CASES)).items():
            print(f"  {name:28s} {n / 1e3:7.1f} k", flush=True)


def flights_report(tmp: Path, realtime: bool, rounds: int, duration: float) -> None:
    mode = "real time (speed 1)" if realtime else "lockstep"
    print(f"the pair, {mode}, {duration:g} s of paper-nominal, {rounds} rounds "
          "interleaved; CPU µs per step (medians; per round in brackets):", flush=True)
    res = bench_flights(tmp, realtime, rounds, duration)
    for v, rows in res.items():
        cells = "  ".join(f"{k} {_median(rows, k):6.1f} {[round(r[k], 1) for r in rows]}"
                          for k in ("fc", "writer", "sim"))
        line = f"  {v:14s} {cells}  wall {_median(rows, 'wall'):6.1f}"
        if realtime:
            line += (f"  misses {[int(r.get('misses', -1)) for r in rows]} of "
                     f"{int(_median(rows, 'rt_steps'))} steps, jitter p99 "
                     f"{[int(r.get('p99', -1)) for r in rows]} µs")
        print(line, flush=True)
    for key, what in (("fc", "FC CPU"), ("wall", "wall")):
        for v, rs in ratios(res, key).items():
            print(f"  {what} per step, {v} / no --foxglove: {statistics.median(rs):.3f} "
                  f"{[round(x, 3) for x in rs]}", flush=True)


if __name__ == "__main__":
    main()
