"""Building a lockstep flight's log from its spool (``fomav.fc.logspool.build``): the
build's shortcuts give the file the generic path gives.

The spool of a real 1 s SITL flight is kept (its log's path turned into a folder, so the
writer cannot build it), then built twice: as the writer does after a flight, and
through the generic path (``FlightLog.wants`` asked for every topic at every step), the
records fed in small pieces as a pipe brings them to a writer that builds as they come.
Every message, read back with the real ``mcap`` reader, is the same: topic, schema, log
time, publish time, data bytes.
"""

from __future__ import annotations

import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from fomav.fc import logrecords as R
from fomav.fc import logspool
from fomav.fc.logtopics import LogRecorder
from fomav.log import FlightLog
from fomav.log.topics import spool_path
from fomav.scenario.sitl_runner import Pair, PairConfig
from mavshared.compiled import ENV_PURE

pytestmark = pytest.mark.sitl

NOMINAL = Path(__file__).resolve().parents[1] / "scenarios" / "paper-nominal.yaml"


def _spool_of_a_real_flight(tmp_path: Path) -> Path:
    """The records of a 1 s lockstep flight, left as its writer spooled them."""
    log = tmp_path / "flight.mcap"
    pair = Pair(PairConfig(scenario=NOMINAL, duration=1.0, echo=False, log=log,
                           fc_extra=["--quiet"]))
    pair.start()
    try:
        log.unlink()  # the writer cannot build the file: its records stay in the spool
        log.mkdir()
        assert pair.wait(60)
    finally:
        pair.stop(wait_log=False)
    assert pair.wait_log(30.0) is not None
    spool = spool_path(log)
    end = time.monotonic() + 10
    while not spool.exists() and time.monotonic() < end:
        time.sleep(0.05)
    return spool


def _messages(path: Path) -> list[tuple]:
    with open(path, "rb") as f:
        return [(ch.topic, ch.message_encoding, s.name, s.encoding, s.data, m.log_time,
                 m.publish_time, m.data)
                for s, ch, m in make_reader(f).iter_messages(log_time_order=False)]


def _generic_build(spool: Path, out: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The same records through the generic path, fed 4 KiB at a time."""
    monkeypatch.setattr(FlightLog, "next_due", lambda self, topics: 0)
    with open(spool, "rb") as f:
        spec = logspool.read_spec(f, str(spool))
        spec.path = str(out)
        rec = LogRecorder.from_spec(spec)
        rest = logspool.feed(lambda: f.read(4096), rec)
    rec.close()
    assert rest == b""
    monkeypatch.undo()


def test_the_build_of_a_real_spool_is_the_generic_path_message_for_message(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spool = _spool_of_a_real_flight(tmp_path)
    built, generic = tmp_path / "built.mcap", tmp_path / "generic.mcap"
    assert logspool.build(spool, built) == b""
    _generic_build(spool, generic, monkeypatch)
    a, b = _messages(built), _messages(generic)
    topics = {m[0] for m in a}
    assert {"/fc/control", "/fc/state", "/sim/truth", "/pose/truth", "/tf", "/gps",
            "/mavlink/sim/in/raw", "/mavlink/sim/in/HIL_SENSOR"} <= topics
    assert sum(m[0] == "/fc/control" for m in a) >= 400  # ~1 s of 500 Hz steps
    key = lambda m: (m[0], m[5])  # noqa: E731 - chunking may order topics differently
    assert sorted(a, key=key) == sorted(b, key=key)


def _record_offsets(data: bytes) -> list[int]:
    """Where each record of a spool begins (after its header: MAGIC, length, spec)."""
    off = len(logspool.MAGIC)
    off += 4 + int.from_bytes(data[off:off + 4], "little")
    starts = []
    while off + R.HDR.size <= len(data):
        starts.append(off)
        off += R.HDR.size + R.HDR.unpack_from(data, off)[1]
    return starts


def _recover(spool: Path, out: Path, pure: bool = False) -> subprocess.CompletedProcess:
    env = dict(os.environ, **{ENV_PURE: "1"}) if pure else None
    return subprocess.run([sys.executable, "-m", "fomav", "log", "recover", str(spool),
                           str(out)], capture_output=True, text=True, timeout=120, env=env)


def test_compiled_and_plain_chunks_hold_the_same_records(tmp_path: Path) -> None:
    """``fomav.log.chunk`` (message records and raw frames' JSON written in place) gives
    the records the interpreter's ``struct`` and ``+=`` give: a real flight's spool built
    by `fomav log recover`, compiled and as plain Python, holds the same messages in the
    same order (the record bytes: channel, sequence, times, data)."""
    spool = _spool_of_a_real_flight(tmp_path)
    a, b = tmp_path / "compiled.mcap", tmp_path / "plain.mcap"
    for out, pure in ((a, False), (b, True)):
        p = _recover(spool, out, pure)
        assert p.returncode == 0, p.stderr
    ma, mb = _records(a), _records(b)
    assert len(ma) > 1000 and sum(m[0] == "/mavlink/sim/in/raw" for m in ma) > 400
    assert ma == mb


def _records(path: Path) -> list[tuple]:
    """Every message record's fields, in file order."""
    with open(path, "rb") as f:
        return [(ch.topic, m.channel_id, m.sequence, m.log_time, m.publish_time, m.data)
                for _, ch, m in make_reader(f).iter_messages(log_time_order=False)]


def test_a_corrupt_spool_is_one_line_and_the_log_keeps_what_reads(tmp_path: Path) -> None:
    """A record of an unknown kind (a corrupt spool): `fomav log recover` exits 2 with one
    line naming its byte, and the log holds every message of the records before it; 200
    random byte flips: one line too, never a traceback, a complete log."""
    spool = _spool_of_a_real_flight(tmp_path)
    data = spool.read_bytes()
    good = tmp_path / "good.mcap"
    assert logspool.build(spool, good) == b""
    at = _record_offsets(data)[len(_record_offsets(data)) // 2]
    bad = tmp_path / "kind.records"
    bad.write_bytes(data[:at] + bytes([250]) + data[at + 1:])
    p = _recover(bad, tmp_path / "kind.mcap")
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    (line,) = p.stderr.splitlines()
    assert f"the record at byte {at} does not read (unknown record kind 250)" in line
    partial, full = _messages(tmp_path / "kind.mcap"), _messages(good)
    assert 0 < len(partial) < len(full)
    key = lambda m: (m[0], m[5], m[7])  # noqa: E731
    assert set(map(key, partial)) <= set(map(key, full))

    flipped = bytearray(data)
    rng = random.Random(1)
    for _ in range(200):
        flipped[rng.randrange(at // 4, len(data))] = rng.randrange(256)
    bad.write_bytes(bytes(flipped))
    p = _recover(bad, tmp_path / "flipped.mcap")
    assert p.returncode in (0, 2) and "Traceback" not in p.stderr, p.stderr
    assert len(p.stderr.splitlines()) == (p.returncode == 2)
    with open(tmp_path / "flipped.mcap", "rb") as f:
        assert make_reader(f).get_summary() is not None  # finished: summary and footer
