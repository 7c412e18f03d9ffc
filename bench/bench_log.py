"""What the flight log costs, measured side by side against a baseline commit.

``python -m bench log`` (``BENCH_BASELINE=REV``, default :data:`BASELINE`):

1. **The flight** (the issue's figure): ``fomav sitl`` on the nominal scenario,
   with its log and with ``--no-log``, the working tree and the baseline, all
   four interleaved in rounds (order alternating): command wall time, the
   log/no-log ratio of each tree.
2. **The writer's CPU**: a real lockstep flight's FC-to-writer byte stream is
   captured once (a real pair, what the FC hands its writer tee'd to a file), then fed to each
   tree's writer (``LogRecorder``) in fresh processes, alternating: CPU µs per
   500 Hz step (all threads) and file bytes per step.
3. **The FC's side**: CPU µs per step of ``FcLog`` (tap and ``step``) on the FC's
   thread, beside the FC's controller update.
4. **foxglove-sdk** (when installed): its MCAP writer against fomav's
   (``fomav.log.mcapio``), per message and on a whole real log's messages.

The machine is shared: ratios measured in one run matter, absolute µs do not.
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from fomav.control.base import VehicleState
from mavshared.codec import Decoder, Encoder

REPO = Path(__file__).resolve().parents[1]
NOMINAL = REPO / "scenarios" / "paper-nominal.yaml"
BASELINE = "2f9d6c9"  # the baseline commit
FLIGHT_S = 12.0  # simulated seconds of the measured flights
ROUNDS = 5


# --- 1. the flight, log against no log, two trees ------------------------------------------

def _flight(root: Path, log: Path | None, cwd: Path) -> float:
    """Wall seconds of one ``fomav sitl`` lockstep flight of ``root``'s code."""
    scenario = root / NOMINAL.relative_to(REPO)
    argv = [sys.executable, "-m", "fomav", "sitl", "--scenario", str(scenario),
            "--duration", repr(FLIGHT_S), "--sim-bind", "127.0.0.1:0"]  # 4560 may be taken
    argv += ["--log", str(log)] if log is not None else ["--no-log"]
    env = dict(os.environ, PYTHONPATH=str(root))
    for attempt in range(3):  # a loaded machine can stall a flight until the sim gives up
        t0 = time.perf_counter()
        p = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode == 0:
            return wall
        print(f"  (a flight of {root.name} failed, attempt {attempt + 1}: "
              f"{p.stderr.strip().splitlines()[-1][:120]})", flush=True)
    raise RuntimeError(f"fomav sitl failed three times ({root})")


def bench_flight(trees: dict[str, Path], tmp: Path,
                 rounds: int = ROUNDS) -> dict[tuple[str, str], list[float]]:
    """Wall s per (tree, 'log' | 'no log'), all interleaved, order alternating per round."""
    cases = [(t, v) for t in trees for v in ("log", "no log")]
    out: dict[tuple[str, str], list[float]] = {c: [] for c in cases}
    for r in range(rounds):
        for tree, variant in (cases if r % 2 == 0 else cases[::-1]):
            log = tmp / f"{tree}.mcap" if variant == "log" else None
            out[tree, variant].append(_flight(trees[tree], log, tmp))
    return out


# --- 2. the writer's CPU on a captured stream -----------------------------------------------

_CAPTURE = r'''
import sys
import fomav.fc.logpipe as lp
out = open(sys.argv.pop(1), "wb")
write = lp.RingSink.write
def tee(self, data):
    out.write(bytes(data))
    return write(self, data)
lp.RingSink.write = tee
from fomav.cli import main
code = main(sys.argv[1:])
out.close()
sys.exit(code)
'''

_REPLAY = r'''
import sys, time
from pathlib import Path
try:
    from fomav.fc.logtopics import LogRecorder, WriterSpec
    spec = WriterSpec(sys.argv[2], {}, ["bench"], (47.397742, 8.545594, 488.0), None, {})
    old = False
except ImportError:  # before the split of fomav/fc/flightlog.py
    from fomav.fc.flightlog import LogRecorder
    spec = {"path": sys.argv[2], "metadata": {}, "command_line": ["bench"],
            "home": (47.397742, 8.545594, 488.0), "nominal": None, "writer": {}}
    old = True
data = Path(sys.argv[1]).read_bytes()
if old:  # its events were [level, text]: drop the speaker's name (not timed)
    import struct, orjson
    hdr, out, off = struct.Struct("<BIQ"), bytearray(), 0
    while off + hdr.size <= len(data):
        kind, n, t = hdr.unpack_from(data, off)
        payload = data[off + hdr.size:off + hdr.size + n]
        if kind == 4:
            payload = orjson.dumps(orjson.loads(payload)[:2])
        out += hdr.pack(kind, len(payload), t) + payload
        off += hdr.size + n
    data = bytes(out)
c0 = time.process_time()
rec = LogRecorder.from_spec(spec)
buf = bytearray()
for i in range(0, len(data), 4096):  # in 4 KiB pieces
    buf += data[i:i + 4096]
    del buf[:rec.feed(buf)]
rec.close()
print(time.process_time() - c0, Path(sys.argv[2]).stat().st_size)
'''


def capture_stream(tmp: Path) -> tuple[Path, int]:
    """The FC-to-writer bytes of one real lockstep flight (GCS and offboard links on, as
    ``fomav sitl`` runs by default), and its number of steps."""
    from fomav.scenario.sitl_runner import Pair, PairConfig

    stream = tmp / "stream.bin"

    class CapturePair(Pair):
        def fc_argv(self, sim_port: int) -> list[str]:
            argv = super().fc_argv(sim_port)
            i = argv.index("-m")
            argv[i:i + 2] = ["-c", _CAPTURE, str(stream)]
            return argv

    pair = CapturePair(PairConfig(
        scenario=NOMINAL, duration=FLIGHT_S, echo=False, log=tmp / "captured.mcap",
        fc_extra=["--quiet", "--gcs", "127.0.0.1:14550", "--offboard", "127.0.0.1:14540"]))
    with pair:  # starts it
        for child in pair.children():
            child.proc.wait()
    return stream, round(FLIGHT_S * 500)


def bench_writer(trees: dict[str, Path], stream: Path, steps: int, tmp: Path,
                 rounds: int = ROUNDS) -> dict[str, tuple[list[float], int]]:
    """Writer CPU µs per step (every round) and file bytes per step, per tree."""
    out: dict[str, tuple[list[float], int]] = {t: ([], 0) for t in trees}
    names = list(trees)
    for r in range(rounds):
        for tree in (names if r % 2 == 0 else names[::-1]):
            env = dict(os.environ, PYTHONPATH=str(trees[tree]))
            res = subprocess.run([sys.executable, "-c", _REPLAY, str(stream),
                                  str(tmp / f"replay-{tree}.mcap")], env=env, cwd=tmp,
                                 check=True, capture_output=True, text=True).stdout.split()
            out[tree][0].append(float(res[0]) / steps * 1e6)
            out[tree] = (out[tree][0], int(res[1]) // steps)
    return out


# --- 3. the FC's side -------------------------------------------------------------------------

def _sim_datagram(enc: Encoder, k: int) -> bytes:
    """HIL_SENSOR + HIL_STATE_QUATERNION + ODOMETRY in one datagram, as the sim sends them."""
    t = k * 2000
    out = enc.hil_sensor(t, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, 0.2, 0.0, 0.4,
                         1013.0, 0.0, -10.0, 25.0, 0x1FFF, 0)
    out += enc.hil_state_quaternion(t, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 473977420,
                                    85455940, 489000, 0, 0, 0, 0, 0, 0, 0, -1000)
    out += enc.odometry(t, 1, 1, 0.0, 0.0, -1.0, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0,
                        0.0, 0.0, 0.0, [float("nan")] * 21, [float("nan")] * 21, 0, 0, 0)
    return out


def bench_fclog(tmp: Path, steps: int = 3000, rounds: int = 3) -> dict[str, float]:
    """CPU µs per step on the FC's thread: its logging (``FcLog``: tap and ``step``, the
    writer a process) beside the FC's controller update; a real
    :class:`FlightController` (no sim), 3-frame sim datagrams. ``time.thread_time``:
    this thread's CPU only, so other load (and the writer) does not count."""
    from fomav.fc.flightlog import FcLog
    from fomav.fc.logmeta import fc_metadata
    from fomav.fc.process import FcOptions, FlightController
    from fomav.scenario.schema import load_scenario

    sc = load_scenario(NOMINAL)
    enc, dec = Encoder(1, 25), Decoder()
    grams = [_sim_datagram(enc, k) for k in range(200)]
    msgs = [dec.feed(g) for g in grams]
    names = ("ControlStack.update", "FcLog (tap + step)")
    best = dict.fromkeys(names, math.inf)
    state = VehicleState(0.0, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                         (0.01, 0.02, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    for r in range(rounds):
        fc = FlightController(FcOptions(scenario=sc, quiet=True))
        ref = fc.program.reference(0.0)
        t0 = time.thread_time()
        for _ in range(steps):
            motors, cmd = fc.stack.update(state, ref)
        best[names[0]] = min(best[names[0]], (time.thread_time() - t0) / steps * 1e6)
        act = fc.link.encoder.hil_actuator_controls(0, [0.5] * 4 + [0.0] * 12, 129, 1)
        flog = FcLog.open(tmp / f"fc{r}.mcap", fc_metadata(fc.opts, fc.airframe, fc.rate, fc.home),
                          home=fc.home, nominal=None, sim_link=fc.link, gcs=fc.gcs)
        tap = fc.link.tap
        assert tap is not None
        t0 = time.thread_time()
        for k in range(steps):
            tap("in", grams[k % 200], msgs[k % 200])
            tap("out", act, None)
            flog.step(k * 2000, True, state, ref, cmd, motors, 100.0)
        best[names[1]] = min(best[names[1]], (time.thread_time() - t0) / steps * 1e6)
        flog.close(0)
        fc.link.close()
        fc.gcs.close()
    return best


# --- 4. foxglove-sdk's MCAP writer against fomav's ------------------------------------------------

def _real_messages(path: Path) -> list[tuple[str, str, bytes, int, bytes]]:
    """(topic, schema name, schema data, log time, data) of every message of a log."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(ch.topic, sc.name, sc.data, m.log_time, m.data)
                for sc, ch, m in make_reader(f).iter_messages(log_time_order=False)]


def _write_fomav(msgs: list, path: Path) -> None:
    from fomav.log.mcapio import McapWriter

    w = McapWriter(path, library="fomav bench", compression_level=1)
    cids: dict[str, int] = {}
    for topic, sname, sdata, t, data in msgs:
        cid = cids.get(topic)
        if cid is None:
            cid = cids[topic] = w.add_channel(topic, "json", w.add_schema(sname, "jsonschema",
                                                                            sdata))
        w.add_message(cid, t, data)
    w.close()


def _write_sdk(msgs: list, path: Path) -> None:
    import foxglove
    from foxglove.mcap import MCAPWriteOptions

    ctx = foxglove.Context()
    w = foxglove.open_mcap(path, allow_overwrite=True, context=ctx, writer_options=MCAPWriteOptions(
        chunk_size=256 * 1024, compression_level=1, compression_threads=0))
    chans: dict[str, Any] = {}
    for topic, sname, sdata, t, data in msgs:
        ch = chans.get(topic)
        if ch is None:
            ch = chans[topic] = foxglove.Channel(topic, message_encoding="json", context=ctx,
                                                 schema=foxglove.Schema(name=sname,
                                                                        encoding="jsonschema",
                                                                        data=sdata))
        ch.log(data, log_time=t)
    w.close()


def _pose_messages(n: int) -> None:
    """The issue's probe: one ``foxglove.PoseInFrame`` per call, typed (protobuf) through the
    SDK, against orjson + fomav's writer (JSON, as the log writes it)."""
    import foxglove
    import orjson
    from foxglove.channels import PoseInFrameChannel
    from foxglove.messages import Pose, PoseInFrame, Quaternion, Timestamp, Vector3

    from fomav.log.mcapio import McapWriter

    with tempfile.TemporaryDirectory() as d:
        ctx = foxglove.Context()
        w = foxglove.open_mcap(Path(d) / "sdk.mcap", context=ctx)
        ch = PoseInFrameChannel("/pose", context=ctx)
        c0 = time.process_time()
        for k in range(n):
            t = k * 2_000_000
            ch.log(PoseInFrame(timestamp=Timestamp(sec=t // 10**9, nsec=t % 10**9),
                               frame_id="world", pose=Pose(
                                   position=Vector3(x=0.1, y=0.2, z=1.0),
                                   orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))),
                   log_time=t)
        w.close()
        sdk = (time.process_time() - c0) / n * 1e6
        fw = McapWriter(Path(d) / "fomav.mcap", library="fomav bench", compression_level=1)
        cid = fw.add_channel("/pose", "json", fw.add_schema("foxglove.PoseInFrame",
                                                              "jsonschema", b"{}"))
        c0 = time.process_time()
        for k in range(n):
            t = k * 2_000_000
            fw.add_message(cid, t, orjson.dumps({
                "timestamp": {"sec": t // 10**9, "nsec": t % 10**9}, "frame_id": "world",
                "pose": {"position": {"x": 0.1, "y": 0.2, "z": 1.0},
                         "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}))
        fw.close()
        ours = (time.process_time() - c0) / n * 1e6
    print(f"  one PoseInFrame: SDK typed (protobuf) {sdk:5.2f} µs, orjson + fomav writer "
          f"(JSON) {ours:5.2f} µs (CPU, all threads)", flush=True)


def bench_sdk(log: Path, tmp: Path, rounds: int = 3) -> None:
    """Whole log: every message of a real flight log written again by each writer."""
    try:
        import foxglove  # noqa: F401
    except ImportError:
        print("  foxglove-sdk not installed (pip install foxglove-sdk): skipped")
        return
    _pose_messages(20000)
    msgs = _real_messages(log)
    best = {"fomav McapWriter": math.inf, "foxglove-sdk MCAPWriter": math.inf}
    size = {}
    for _ in range(rounds):
        for name, fn in (("fomav McapWriter", _write_fomav),
                         ("foxglove-sdk MCAPWriter", _write_sdk)):
            path = tmp / f"{name.split()[0]}.mcap"
            c0 = time.process_time()
            fn(msgs, path)
            best[name] = min(best[name], (time.process_time() - c0) / len(msgs) * 1e6)
            size[name] = path.stat().st_size
    for name, us in best.items():
        print(f"  {name:24s} {us:5.2f} µs per message ({len(msgs)} messages of a real "
              f"log, already encoded), file {size[name] / 1e6:.2f} MB", flush=True)


# --- main -------------------------------------------------------------------------------------

def _export_baseline(rev: str, tmp: Path) -> Path:
    from bench.bench_inprocess import _export

    return _export(rev, tmp / "baseline")


def main() -> None:
    rev = os.environ.get("BENCH_BASELINE", BASELINE)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        trees = {"baseline": _export_baseline(rev, tmp), "work": REPO}
        print(f"the pair's lockstep flight ({FLIGHT_S:g} s of paper-nominal, fomav sitl), "
              f"log vs --no-log, {rev} vs the working tree, {ROUNDS} rounds interleaved "
              "(command wall s, medians):", flush=True)
        res = bench_flight(trees, tmp)
        for tree in trees:
            log, nolog = res[tree, "log"], res[tree, "no log"]
            ratios = [a / b for a, b in zip(log, nolog, strict=True)]
            print(f"  {tree:8s} log {statistics.median(log):5.2f} s  no log "
                  f"{statistics.median(nolog):5.2f} s  ratio of medians "
                  f"{statistics.median(log) / statistics.median(nolog):.3f}  per round "
                  f"{[round(x, 2) for x in ratios]}", flush=True)
        print("the writer on a captured real stream (CPU µs per 500 Hz step, all threads; "
              f"{ROUNDS} rounds alternating):", flush=True)
        stream, steps = capture_stream(tmp)
        for tree, (us, size) in bench_writer(trees, stream, steps, tmp).items():
            print(f"  {tree:8s} {statistics.median(us):6.1f} µs/step "
                  f"{[round(x, 1) for x in us]}  {size} B/step on disk", flush=True)
        print("the FC's thread, CPU µs per step (best of 3, 3000 steps):", flush=True)
        for name, us in bench_fclog(tmp).items():
            print(f"  {name:24s} {us:6.1f}", flush=True)
        print("foxglove-sdk against fomav's MCAP writer (CPU, best of 3):", flush=True)
        bench_sdk(tmp / "captured.mcap", tmp)


if __name__ == "__main__":
    main()
