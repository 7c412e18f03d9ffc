"""The MCAP flight log: format, schemas, decimation, chunking, tools, bad input, kill -9."""

from __future__ import annotations

import base64
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader
from pymavlink.dialects.v20 import common as mav
from test_log_data import PARAMS, make_flight_log

from fomav.cli import main as cli
from fomav.log import FlightLog, open_log
from fomav.log.schemas import FOMAV_SCHEMAS, foxglove_schema
from fomav.log.tools import info
from mavshared.codec import Encoder

REPO = Path(__file__).resolve().parent.parent
PY = sys.executable


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory):
    return make_flight_log(tmp_path_factory.mktemp("log") / "flight.mcap", seconds=2.0)


def test_real_mcap_reader_seeks_with_summary_and_indexes(flight) -> None:
    with open(flight.path, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {c.id: c.topic for c in summary.channels.values()}
        counts = {topics[cid]: n for cid, n in summary.statistics.channel_message_counts.items()}
        assert counts["/mavlink/gcs/out/raw"] == len(flight.gcs_frames)
        assert counts["/mavlink/sim/in/raw"] == len(flight.sim_in)
        assert counts["/fc/control"] == flight.steps  # not decimated by default
        assert len(summary.chunk_indexes) >= 1
        assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)
        assert {m.name for m in r.iter_metadata()} >= {"fomav", "scenario", "vehicle"}
        got = [(msg.log_time, base64.b64decode(json.loads(msg.data)["frame"]))
               for _, _, msg in r.iter_messages(topics=["/mavlink/gcs/out/raw"])]
    assert got == flight.gcs_frames  # byte-exact, in order


def _chunks(path: Path) -> list:
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    with open(path, "rb") as f:
        return [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]


def test_chunk_records_read_as_mcaps_own_reader_reads_them(flight, tmp_path: Path) -> None:
    from mcap.stream_reader import breakup_chunk
    from mcap.writer import CompressionType, Writer

    from fomav.log.mcapio import chunk_records

    other = tmp_path / "mcap-writer.mcap"  # every kind of chunk record, lz4 or none
    for compression in (CompressionType.NONE, CompressionType.LZ4):
        with open(other, "wb") as f:
            w = Writer(f, compression=compression)
            w.start(profile="", library="mcap")
            sid = w.register_schema("s", "jsonschema", b"{}")
            cid = w.register_channel("/a", "json", sid, {"k": "v"})
            for i in range(50):
                w.add_message(cid, i, b"{}" * i, i + 1, sequence=i)
            w.finish()
        chunks = _chunks(other)
        assert [c.compression for c in chunks] == [{"NONE": "", "LZ4": "lz4"}[compression.name]]
        assert chunk_records(chunks[0]) == breakup_chunk(chunks[0], validate_crc=True)
    chunks = _chunks(flight.path)
    assert len(chunks) >= 2
    for chunk in chunks:
        assert chunk_records(chunk) == breakup_chunk(chunk, validate_crc=True)


def test_a_chunk_cut_inside_a_record_or_with_a_bad_crc_reads_nothing(flight) -> None:
    import dataclasses
    import zlib

    import zstandard
    from mcap.stream_reader import CRCValidationError

    from fomav.log.mcapio import chunk_records

    chunk = _chunks(flight.path)[0]
    data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    for cut in (len(data) - 1, len(data) - 30, 5):
        plain = dataclasses.replace(chunk, compression="", data=data[:cut], uncompressed_size=cut,
                                    uncompressed_crc=zlib.crc32(data[:cut]))
        with pytest.raises(ValueError, match="cut by the chunk's end|past the chunk's end"):
            chunk_records(plain)
    bad = dataclasses.replace(chunk, uncompressed_crc=chunk.uncompressed_crc ^ 1)
    with pytest.raises(CRCValidationError):
        chunk_records(bad)


def test_a_finished_log_opens_from_its_summary_as_the_scan_opens_it(flight) -> None:
    from fomav.log.reader import _from_summary, _scanned

    summary, scan = _from_summary(flight.path), _scanned(flight.path)
    assert summary is not None and summary.complete
    assert summary == scan  # library, every metadata record, complete
    assert set(summary.metadata) >= {"fomav", "scenario", "vehicle"}


def test_a_corrupt_chunk_of_a_finished_log_is_said_by_info(flight, tmp_path: Path) -> None:
    chunks = _chunks(flight.path)  # a byte of the second chunk flipped: the first reads
    raw = bytearray(flight.path.read_bytes())
    at = raw.index(chunks[1].data[:64]) + 32
    raw[at] ^= 0xFF
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(raw))
    d = info(bad)
    assert not d["complete"] and "corrupt record" in d["stop_reason"]
    assert 0 < d["messages"] < info(flight.path)["messages"]
    # some topics: only the chunks that hold them are read (/events: the first and last)
    log, clean = open_log(bad), open_log(flight.path)
    events = [(m.t_ns, m.data) for m in log.messages(["/events"])]
    assert events and events == [(m.t_ns, m.data) for m in clean.messages(["/events"])]
    assert log.complete
    control = list(log.messages(["/fc/control"]))
    assert not log.complete and "corrupt record" in log.stop_reason
    assert 0 < len(control) < len(list(clean.messages(["/fc/control"])))


def test_some_topics_of_a_finished_log_read_as_the_scan_reads_them(flight) -> None:
    from fomav.log.reader import _from_summary, _scanned

    indexed, scanned = _from_summary(flight.path), _scanned(flight.path)
    topics = sorted({m.topic for m in scanned.messages()})
    assert len(topics) > 10
    for wanted in ([t] for t in topics):
        got = [(m.topic, m.t_ns, m.data, m.schema) for m in indexed.messages(wanted)]
        assert got and got == [(m.topic, m.t_ns, m.data, m.schema)
                               for m in scanned.messages(wanted)], wanted
    pair = ["/events", "/fc/control"]
    assert [m.t_ns for m in indexed.messages(pair)] == [m.t_ns for m in scanned.messages(pair)]


@pytest.mark.parametrize("indexes", ["none", "chunks only"])
def test_a_finished_log_without_message_indexes_reads_its_topics_by_the_scan(
        tmp_path: Path, indexes: str) -> None:
    from mcap.writer import IndexType, Writer

    path = tmp_path / f"{indexes}.mcap"
    kinds = IndexType.CHUNK if indexes == "chunks only" else IndexType.NONE
    with open(path, "wb") as f:
        w = Writer(f, index_types=kinds, chunk_size=200)
        w.start(profile="", library="fomav 0.1.0")
        sid = w.register_schema("s", "jsonschema", b"{}")
        a, b = (w.register_channel(t, "json", sid) for t in ("/a", "/b"))
        for i in range(40):
            w.add_message(a if i % 4 else b, i, b'{"i": %d}' % i, i)
        w.finish()
    log = open_log(path)
    assert log.complete
    assert [m.t_ns for m in log.messages(["/b"])] == list(range(0, 40, 4))


def test_decoded_mavlink_matches_pymavlink_and_its_schema(flight) -> None:
    parser = mav.MAVLink(None)
    log = open_log(flight.path)
    raws = [m for m in log.decoded(["/mavlink/gcs/out/raw"])]
    decoded: dict[tuple[str, int], dict] = {}  # (name, log time): message
    schemas: dict[str, dict] = {}
    with open(flight.path, "rb") as f:
        r = make_reader(f)
        for schema, channel, msg in r.iter_messages():
            name = channel.topic.rsplit("/", 1)[-1]
            if channel.topic.startswith("/mavlink/gcs/out/") and name != "raw":
                decoded[name, msg.log_time] = json.loads(msg.data)
                schemas[name] = json.loads(schema.data)
    checked = {}
    for _, t_ns, obj in raws:
        ref = parser.decode(bytearray(base64.b64decode(obj["frame"])))
        got = decoded.get((ref.get_type(), t_ns))
        assert got is not None, (ref.get_type(), t_ns)  # the GCS link is not decimated
        checked[ref.get_type()] = checked.get(ref.get_type(), 0) + 1
        assert got["_sysid"] == 1 and got["_compid"] == 1
        for field in ref.get_fieldnames():
            assert got[field] == pytest.approx(getattr(ref, field)), field
        jsonschema.validate(got, schemas[ref.get_type()])
    assert checked.keys() == {"ATTITUDE", "HEARTBEAT", "LOCAL_POSITION_NED"}
    assert schemas["ATTITUDE"]["properties"]["roll"]["description"].endswith("[rad]")
    assert schemas["HEARTBEAT"]["properties"]["type"]["maximum"] == 255


def test_bad_values_fail_generated_schema() -> None:
    from fomav.log.schemas import mavlink_schema

    s = mavlink_schema(mav.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS)
    good = {"_sysid": 1, "_compid": 1, "time_usec": 1, "controls": [0.0] * 16, "mode": 1,
            "flags": 1}
    jsonschema.validate(good, s)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**good, "controls": [0.0] * 15}, s)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**good, "mode": 256}, s)


def test_foxglove_and_fomav_messages_validate_against_published_schemas(flight) -> None:
    checked = set()
    with open(flight.path, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages():
            if schema.name.startswith(("foxglove.", "fomav.")):
                assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
                published = (foxglove_schema(schema.name.split(".", 1)[1])
                             if schema.name.startswith("foxglove.") else FOMAV_SCHEMAS[schema.name])
                assert json.loads(schema.data) == published
                jsonschema.Draft7Validator(published).validate(json.loads(msg.data))
                checked.add(schema.name)
    assert {"foxglove.PoseInFrame", "foxglove.LocationFix", "foxglove.Log", "fomav.Control",
            "fomav.VehicleState", "fomav.Reference", "fomav.ParamChange"} <= checked
    with pytest.raises(jsonschema.ValidationError):  # the published schema is not a rubber stamp
        jsonschema.validate({"timestamp": {"sec": 0, "nsec": 0}, "frame_id": "world",
                             "pose": {"position": {"x": 0, "y": 0}}},
                            foxglove_schema("PoseInFrame"))


def test_transform_validates(tmp_path: Path) -> None:
    with FlightLog(tmp_path / "t.mcap") as log:
        log.transform(5, "world", "base_link", (1.0, 2.0, 3.0), (1.0, 0.0, 0.0, 0.0))
    (_, _, obj), = open_log(tmp_path / "t.mcap").decoded(["/tf"])
    jsonschema.validate(obj, foxglove_schema("FrameTransform"))
    assert obj["rotation"] == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def test_decimation_keeps_raw_and_limits_rates(tmp_path: Path) -> None:
    enc = Encoder(1, 25)
    with FlightLog(tmp_path / "d.mcap", rates={"/fc/x": 10.0, "/mavlink/sim/*": 20.0}) as log:
        for k in range(500):  # 1 s at 500 Hz
            t = k * 2_000_000
            log.record("/fc/x", t, {"v": k})
            log.record("/fc/y", t, {"v": k})
            log.mavlink("sim", "in", t, enc.heartbeat(2, 12, 0, 0, 3))
    counts = {t["topic"]: t["count"] for t in info(tmp_path / "d.mcap")["topics"]}
    assert counts["/fc/x"] == 10
    assert counts["/fc/y"] == 500
    assert counts["/mavlink/sim/in/HEARTBEAT"] == 20
    assert counts["/mavlink/sim/in/raw"] == 500


def test_bad_frames_are_counted_not_raised(tmp_path: Path) -> None:
    with FlightLog(tmp_path / "b.mcap") as log:
        log.mavlink("sim", "in", 0, b"\x00garbage")
        log.mavlink("sim", "in", 0, b"")
        assert log.stats["bad_frames"] == 2


def test_a_frame_given_as_any_bytes_like_value_is_logged_the_same(tmp_path: Path) -> None:
    """``FlightLog.mavlink`` takes a frame as bytes, bytearray or memoryview (a tap's
    buffer): its raw message is the same bytes each way."""
    frame = Encoder(1, 25).heartbeat(2, 12, 0, 0, 3)
    with FlightLog(tmp_path / "k.mcap", rates={}) as log:
        for k, kind in enumerate((bytes, bytearray, memoryview)):
            log.mavlink("sim", "in", k, kind(frame))
    with open(tmp_path / "k.mcap", "rb") as f:
        raw = [m.data for _, c, m in make_reader(f).iter_messages()
               if c.topic == "/mavlink/sim/in/raw"]
    assert raw == [b'{"frame":"' + base64.b64encode(frame) + b'"}'] * 3


def test_frames_of_messages_the_dialect_lacks_are_kept_raw(tmp_path: Path) -> None:
    """PROTOCOL_VERSION (300) is not in pymavlink's common dialect: raw, not 'bad'."""
    from pymavlink.dialects.v20 import common as mav

    from fomav.gcs.telemetry import ProtocolVersionMessage

    m = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = bytes(ProtocolVersionMessage(200, 100, 200, bytes(8), bytes(8)).pack(m))
    assert frame[7] | frame[8] << 8 == 300
    with FlightLog(tmp_path / "p.mcap") as log:
        log.mavlink("gcs", "out", 0, frame)
        assert log.stats["bad_frames"] == 0 and log.stats["unknown_id"] == 1
    counts = {t["topic"]: t["count"] for t in info(tmp_path / "p.mcap")["topics"]}
    assert counts["/mavlink/gcs/out/raw"] == 1


def test_chunks_close_by_log_time(tmp_path: Path) -> None:
    with FlightLog(tmp_path / "c.mcap", flush_interval=0.1, rates={}) as log:
        for k in range(1000):  # 2 s at 500 Hz, small messages: size never closes a chunk
            log.record("/fc/x", k * 2_000_000, {"v": k})
    with open(tmp_path / "c.mcap", "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) >= 18
    assert max(c.message_end_time - c.message_start_time for c in chunks) <= 100_000_000


def test_info_folds_gains_and_shows_bursts_as_count_and_span(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """~90 gains do not push the topic table off the screen; a parameter download is a burst."""
    gains = {"controller": "foritsm", **{f"axes.{a}.k{i}": "1.5" for a in "xyz" for i in range(30)}}
    with FlightLog(tmp_path / "b.mcap", metadata={"gains": gains}, rates={}) as log:
        for k in range(200):  # 2 s at 100 Hz
            log.record("/fc/x", k * 10_000_000, {"v": k})
        for burst in range(3):  # three downloads of 60 values, 1 ms apart, 0.9 s between
            for i in range(60):
                log.record("/fc/burst", burst * 900_000_000 + i * 1_000_000, {"v": i})
    assert cli(["log", "info", str(tmp_path / "b.mcap")]) == 0
    out = capsys.readouterr().out
    assert "axes.x.k0" not in out and "controller: foritsm" in out
    assert "    ... 90 more values (axes.*; --full shows them)" in out
    rows = {ln.split()[0]: ln.split() for ln in out.splitlines() if ln.startswith("  /fc/")}
    assert rows["/fc/x"][1:4] == ["200", "100.00", "1.990"]
    assert rows["/fc/burst"][1:4] == ["180", "burst", "1.859"]  # not 96 Hz
    assert cli(["log", "info", str(tmp_path / "b.mcap"), "--full"]) == 0
    assert "    axes.z.k29: 1.5" in capsys.readouterr().out
    assert cli(["log", "info", str(tmp_path / "b.mcap"), "--json"]) == 0
    burst = next(t for t in json.loads(capsys.readouterr().out)["topics"]
                 if t["topic"] == "/fc/burst")
    assert burst["bursty"] and burst["span_s"] == pytest.approx(1.859)


def test_flatten_names_each_leaf_in_order_and_empty_containers_add_no_column() -> None:
    from fomav.log.tools import flatten

    assert flatten(3) == {"value": 3} and flatten([]) == {} and flatten({}) == {}
    got = flatten({"pose": {"position": {"x": 1, "y": 2}}, "torque": [0.5, [1, {"k": None}]],
                   "empty": {}, "none": [], "": 7, "t": "s"})
    assert list(got.items()) == [("pose.position.x", 1), ("pose.position.y", 2),
                                 ("torque[0]", 0.5), ("torque[1][0]", 1),
                                 ("torque[1][1].k", None), ("value", 7), ("t", "s")]
    assert flatten([{"a": 1}], "p") == {"p[0].a": 1}


def test_export_lists_the_topics_of_a_finished_log_from_its_statistics(flight) -> None:
    from fomav.log.reader import _from_summary, _scanned

    topics = _from_summary(flight.path).topics()
    assert topics == _scanned(flight.path).topics() and "/fc/control" in topics


def test_info_export_plot_cli(flight, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert cli(["log", "info", str(flight.path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["complete"] and d["duration_s"] == pytest.approx(2.0, abs=0.02)
    assert d["metadata"]["scenario"]["name"] == "synthetic"
    assert d["metadata"]["fomav"]["command_line"] == "fomav test"
    ctrl = next(t for t in d["topics"] if t["topic"] == "/fc/control")
    assert ctrl["rate_hz"] == pytest.approx(100.0, rel=0.01) and ctrl["gaps"] == 0
    assert cli(["log", "info", str(flight.path)]) == 0
    assert "/mavlink/gcs/out/raw" in capsys.readouterr().out

    assert cli(["log", "export", str(flight.path), "--csv", "--topic", "/fc/control",
                "--out", str(tmp_path / "csv")]) == 0
    lines = (tmp_path / "csv" / "fc_control.csv").read_text().splitlines()
    assert lines[0].split(",")[:3] == ["t", "thrust", "torque[0]"] and "S_x" in lines[0]
    assert len(lines) == flight.steps + 1
    assert cli(["log", "export", str(flight.path), "--json", "--topic", "/fc/params",
                "--out", str(tmp_path / "js")]) == 0
    rows = [json.loads(x) for x in (tmp_path / "js" / "fc_params.jsonl").read_text().split("\n")
            if x]
    assert {r["data"]["name"]: r["data"]["value"] for r in rows} == {
        k: v for k, (v, _) in PARAMS.items()}

    capsys.readouterr()
    assert cli(["log", "plot", str(flight.path), "--out", str(tmp_path / "png")]) == 0
    names = {Path(p).name for p in capsys.readouterr().out.split()}
    assert names == {"position.png", "attitude.png", "errors.png", "path3d.png", "controls.png"}
    for n in names:
        assert (tmp_path / "png" / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_export_unknown_topic_names_it(flight, tmp_path: Path,
                                       capsys: pytest.CaptureFixture) -> None:
    assert cli(["log", "export", str(flight.path), "--csv", "--topic", "/nope",
                "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "/nope" in err and err.count("\n") == 1


# --- bad input: one line, exit 2, from every command -----------------------------------

def _bad_files(tmp: Path) -> dict[str, Path]:
    good = make_flight_log(tmp / "good.mcap", seconds=0.3)
    files = {"missing": tmp / "missing.mcap", "empty": tmp / "empty.mcap",
             "not_mcap": tmp / "text.mcap", "foreign": tmp / "foreign.mcap",
             "truncated": tmp / "cut.mcap"}
    files["empty"].write_bytes(b"")
    files["not_mcap"].write_text("hello, this is not a log\n")
    from mcap.writer import Writer
    with open(files["foreign"], "wb") as f:
        w = Writer(f)
        w.start(profile="ros1", library="someone-else")
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        w.add_message(cid, 1, b"{}", 1)
        w.finish()
    files["truncated"].write_bytes(good.path.read_bytes()[:300])  # inside the first chunk
    return files


BAD_KINDS = ("missing", "empty", "not_mcap", "foreign", "truncated")
COMMANDS = {
    "info": lambda p, tmp: ["log", "info", str(p)],
    "export": lambda p, tmp: ["log", "export", str(p), "--csv", "--out", str(tmp / "o")],
    "plot": lambda p, tmp: ["log", "plot", str(p), "--out", str(tmp / "o")],
    "recover": lambda p, tmp: ["log", "recover", str(p), str(tmp / "rec.mcap")],
    "replay": lambda p, tmp: ["replay", str(p), "--to", "udp:127.0.0.1:9"],
    "tlog": lambda p, tmp: ["replay", str(p), "--tlog", str(tmp / "x.tlog")],
}


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return _bad_files(tmp_path_factory.mktemp("bad"))


@pytest.mark.parametrize("kind", BAD_KINDS)
@pytest.mark.parametrize("command", list(COMMANDS))
def test_bad_input_one_line_exit_2(kind: str, command: str, bad_files, tmp_path: Path,
                                   capsys: pytest.CaptureFixture) -> None:
    path = bad_files[kind]
    assert cli(COMMANDS[command](path, tmp_path)) == 2
    err = capsys.readouterr().err
    assert err.startswith("fomav: error: ") and err.count("\n") == 1, err
    assert str(path) in err
    assert "Traceback" not in err


@pytest.mark.sitl
def test_bad_input_from_a_real_process(bad_files) -> None:
    p = subprocess.run([PY, "-m", "fomav", "log", "info", str(bad_files["foreign"])],
                       capture_output=True, text=True, timeout=60, cwd=REPO)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "not by fomav" in p.stderr


# --- crash safety: kill -9 a real writer ----------------------------------------------

WRITER = """
import sys, time
sys.path.insert(0, {tests!r})
from fomav.log import FlightLog
from mavshared.codec import Encoder
enc = Encoder(1, 25)
with FlightLog({path!r}, flush_interval=0.05) as log:
    k = 0
    while True:
        t = k * 2_000_000
        log.mavlink("sim", "in", t, enc.hil_sensor(t // 1000, 0.0, 0.0, -9.8, 0.0, 0.0, 0.0,
                    0.2, 0.0, 0.4, 1013.0, 0.0, 1.0, 20.0, 0x1FFF, 0))
        log.record("/fc/control", t, {{"thrust": 4.7, "torque": [0.0, 0.0, 0.0],
                   "attitude_target": [0.0, 0.0, 0.0], "e_x": k * 1e-3}}, "fomav.Control")
        k += 1
        if k % 100 == 0:
            time.sleep(0.002)
"""


def _chunks_on_disk(path: Path) -> int:
    from fomav.log.mcapio import ScanResult, scan_records

    if not path.exists() or path.stat().st_size < 100:
        return 0
    from mcap.records import Message
    with open(path, "rb") as f:
        return sum(1 for r in scan_records(f, ScanResult()) if isinstance(r, Message))


@pytest.mark.sitl
def test_kill_9_then_info_and_recover(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "crash.mcap"
    code = WRITER.format(tests=str(Path(__file__).parent), path=str(path))
    proc = subprocess.Popen([PY, "-c", code], cwd=REPO)
    try:
        deadline = time.monotonic() + 30
        while _chunks_on_disk(path) < 2000 and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    readable = _chunks_on_disk(path)
    assert readable >= 2000

    assert cli(["log", "info", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert not d["complete"] and "truncated" in d["stop_reason"]
    assert d["messages"] == readable

    out = tmp_path / "recovered.mcap"
    assert cli(["log", "recover", str(path), str(out)]) == 0
    with open(out, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        assert summary.statistics.message_count == readable
        msgs = [(c.topic, m.log_time, m.data) for _, c, m in r.iter_messages()]
    assert len(msgs) == readable
    controls = [json.loads(d) for t, _, d in msgs if t == "/fc/control"]
    assert [c["e_x"] for c in controls] == pytest.approx([k * 1e-3 for k in range(len(controls))])
    assert open_log(out).complete
