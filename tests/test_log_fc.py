"""The flight controller's MCAP log, written by real SITL pairs (real processes, real UDP).

* a normal ``fomav sitl`` run: topics, counts against the rates, Foxglove and fomav
  schemas, metadata, ``fomav log plot``, ``fomav replay --link sim`` to a listener;
* ``kill -9`` of the FC mid-flight (its writer builds the file), of the FC and its
  writer together (the spooled records: ``fomav log info`` and ``recover``), and of the sim
  (the FC detects the loss, exits 3, and the log is finalised);
* the FC-side hooks (other links, parameters, events) in process and through the
  writer process give the same log; bad ``--log`` paths are one line and exit 2.
"""

from __future__ import annotations

import base64
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader
from pymavlink.dialects.v20 import common as mav

from fomav.errors import UserError
from fomav.fc.logrecords import HDR
from fomav.fc.logspool import read_spec
from fomav.log import open_log
from fomav.log.schemas import FOMAV_SCHEMAS, foxglove_schema
from fomav.log.tools import info
from fomav.log.topics import spool_path
from fomav.scenario.sitl_runner import Pair, PairConfig

pytestmark = pytest.mark.sitl

REPO = Path(__file__).resolve().parents[1]
NOMINAL = REPO / "scenarios" / "paper-nominal.yaml"
PY = sys.executable
RATE = 500
DURATION = 2.0
STEPS = round(DURATION * RATE)


def _cli(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "fomav", *args], capture_output=True, text=True,
                          cwd=REPO, timeout=timeout)


def _messages(path: Path) -> dict[str, list[tuple[int, dict]]]:
    """Every message by topic, through the real ``mcap`` reader (summary-seeking)."""
    out: dict[str, list[tuple[int, dict]]] = {}
    with open(path, "rb") as f:
        for _, ch, msg in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(ch.topic, []).append((msg.log_time, json.loads(msg.data)))
    return out


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str, dict]:
    path = tmp_path_factory.mktemp("fclog") / "run.mcap"
    p = _cli("sitl", "--scenario", str(NOMINAL), "--duration", str(DURATION),
             "--sim-bind", "127.0.0.1:0", "--no-gcs", "--no-offboard", "--log", str(path))
    assert p.returncode == 0, p.stderr[-2000:]
    return path, p.stdout, _messages(path)


# --- a normal run -------------------------------------------------------------------------

def test_sitl_prints_the_log_path_and_the_log_is_complete(flight) -> None:
    path, stdout, _ = flight
    assert f"fomav sitl: flight log {path}" in stdout
    d = info(path)
    assert d["complete"] is True
    assert d["end_s"] == pytest.approx((STEPS - 1) / RATE)


def test_topics_and_counts_follow_the_rates(flight) -> None:
    _, _, msgs = flight
    n = {t: len(v) for t, v in msgs.items()}
    assert {"/fc/control", "/fc/state", "/fc/reference", "/fc/motors", "/fc/timing",
            "/fc/params", "/sim/truth", "/pose/estimated", "/pose/truth", "/tf", "/tf/truth",
            "/gps", "/events", "/mavlink/sim/in/raw", "/mavlink/sim/out/raw",
            "/mavlink/sim/in/HIL_SENSOR", "/mavlink/sim/out/HIL_ACTUATOR_CONTROLS"} <= set(n)
    assert n["/fc/control"] == STEPS  # every step
    # every frame both ways: the sim sends HIL_SENSOR + HIL_STATE_QUATERNION + ODOMETRY
    # per step (+ GPS at 10 Hz, heartbeats); the FC one HIL_ACTUATOR_CONTROLS per step
    assert n["/mavlink/sim/in/raw"] >= 3 * STEPS + 20
    outs = [mav.MAVLink(None).decode(bytearray(base64.b64decode(o["frame"])))
            for _, o in msgs["/mavlink/sim/out/raw"]]
    acts = [(t, m) for (t, _), m in zip(msgs["/mavlink/sim/out/raw"], outs, strict=True)
            if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
    assert len(acts) == STEPS
    assert all(t == m.time_usec * 1000 for t, m in acts)  # log time = sim clock
    for topic, hz in (("/fc/state", 100), ("/fc/reference", 100), ("/fc/motors", 100),
                      ("/fc/timing", 100), ("/sim/truth", 100), ("/pose/estimated", 50),
                      ("/pose/truth", 50), ("/tf", 50), ("/tf/truth", 50), ("/gps", 10),
                      ("/mavlink/sim/in/HIL_SENSOR", 50)):
        assert abs(n[topic] - DURATION * hz) <= 1, (topic, n[topic])


def test_messages_validate_against_their_schemas(flight) -> None:
    _, _, msgs = flight
    kinds = {"/pose/estimated": "PoseInFrame", "/pose/truth": "PoseInFrame",
             "/tf": "FrameTransform", "/tf/truth": "FrameTransform", "/gps": "LocationFix",
             "/events": "Log"}
    for topic, kind in kinds.items():
        schema = foxglove_schema(kind)
        for _, obj in msgs[topic]:
            jsonschema.validate(obj, schema)
    fomav = {"/fc/control": "fomav.Control", "/fc/state": "fomav.VehicleState",
             "/fc/reference": "fomav.Reference", "/fc/motors": "fomav.Motors",
             "/fc/timing": "fomav.LoopTiming", "/fc/params": "fomav.ParamChange",
             "/sim/truth": "fomav.Truth"}
    for topic, name in fomav.items():
        for _, obj in msgs[topic][::7]:
            jsonschema.validate(obj, FOMAV_SCHEMAS[name])
    ctl = msgs["/fc/control"][-1][1]
    assert {"e_x", "S_x", "sigma_x", "U0_x", "U1_x", "mix_sat_rp"} <= set(ctl)
    motors = msgs["/fc/motors"][-1][1]
    assert len(motors["commands"]) == 4 and len(motors["saturated"]) == 4


def test_estimate_beside_truth_and_gps(flight) -> None:
    _, _, msgs = flight
    est = {t: o["pose"]["position"] for t, o in msgs["/pose/estimated"]}
    tru = {t: o["pose"]["position"] for t, o in msgs["/pose/truth"]}
    common = sorted(set(est) & set(tru))
    assert len(common) > 80
    errs = [max(abs(est[t][a] - tru[t][a]) for a in "xyz") for t in common[10:]]
    assert max(errs) < 1.5 and sum(errs) / len(errs) < 0.5  # estimator vs truth, metres
    # the truth moves: the helix starts climbing within two seconds
    assert tru[common[-1]]["z"] != pytest.approx(tru[common[0]]["z"], abs=1e-3)
    fix = msgs["/gps"][-1][1]
    assert fix["latitude"] == pytest.approx(47.397742, abs=1e-3)
    assert fix["longitude"] == pytest.approx(8.545594, abs=1e-3)


def test_metadata_events_and_params(flight) -> None:
    path, _, msgs = flight
    log = open_log(path)
    meta = log.metadata
    assert meta["scenario"]["text"] == NOMINAL.read_text()
    assert meta["scenario"]["name"] == "paper-nominal"
    assert "mass" in meta["vehicle"] and meta["vehicle"]["text"]
    assert meta["gains"]["controller"] == "foritsm" and "axes.x.kappa1" in meta["gains"]
    assert meta["fomav"]["command_line"].startswith("fomav fc ")
    assert meta["summary"]["exit_code"] == "0" and meta["summary"]["stop"] == "duration"
    texts = [o["message"] for _, o in msgs["/events"]]
    assert "sim link up" in texts and "armed" in texts
    assert any(t.startswith("stopped (duration)") for t in texts)
    names = {o["name"] for _, o in msgs["/fc/params"]}
    assert len(names) == len(msgs["/fc/params"]) > 50  # every parameter once, at start
    assert "MIS_TAKEOFF_ALT" in names and "FOR_X_K1" in names


def test_log_plot_makes_figures(flight, tmp_path: Path) -> None:
    path, _, _ = flight
    p = _cli("log", "plot", str(path), "--out", str(tmp_path / "fig"))
    assert p.returncode == 0, p.stderr
    pngs = {f.name for f in (tmp_path / "fig").glob("*.png")}
    assert {"position.png", "attitude.png", "errors.png", "path3d.png", "controls.png"} <= pngs
    assert all((tmp_path / "fig" / n).stat().st_size > 10_000 for n in pngs)


@pytest.mark.realtime  # 5000 datagrams/s paced by the wall clock, and the span timed
def test_replay_of_the_sim_link_to_a_listener(flight) -> None:
    path, _, msgs = flight
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    # 5000 datagrams/s at 10x: a loaded test machine must not drop them in our buffer
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(5.0)
    port = sock.getsockname()[1]
    proc = subprocess.Popen([PY, "-m", "fomav", "replay", str(path), "--link", "sim",
                             "--speed", "10", "--to", f"udp:127.0.0.1:{port}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)
    parser = mav.MAVLink(None)
    got = []
    try:
        while len(got) < len(msgs["/mavlink/sim/out/raw"]):
            data = sock.recv(65535)
            got.append((time.monotonic(), parser.decode(bytearray(data))))
    finally:
        proc.wait(30)
        sock.close()
    acts = [m.time_usec for _, m in got if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
    assert acts == sorted(acts) and len(acts) == STEPS
    span = got[-1][0] - got[0][0]
    assert span == pytest.approx(DURATION / 10, rel=0.5)  # 2 s of log at 10x


# --- crashes ------------------------------------------------------------------------------

# "fc: progress t=1.500" or later: 750 steps of the flight are logged
FLOWN = re.compile(r"^fc: progress t=(1\.[5-9]|[2-9]\.|[1-9][0-9]+\.)")


def _spooled_until(spool: Path) -> int | None:
    """The log time (ns) of the last complete record of ``spool``, None if none."""
    last = None
    with open(spool, "rb") as f:
        read_spec(f, os.fspath(spool))
        while True:
            head = f.read(HDR.size)
            if len(head) < HDR.size:
                return last
            _, length, t_ns = HDR.unpack(head)
            if len(f.read(length)) < length:
                return last
            last = t_ns


def _logged_s(log: Path) -> float:
    """How far the lockstep flight's records spooled beside the log reach (s of sim time;
    0 before the first)."""
    try:
        t_ns = _spooled_until(spool_path(log))
    except Exception:  # noqa: BLE001 - not there yet, or its header still being written
        return 0.0
    return 0.0 if t_ns is None else t_ns * 1e-9


def _start_long_pair(tmp_path: Path) -> tuple[Pair, Path]:
    """A 120 s flight with its log, returned once it has flown 1.5 s and its writer has
    spooled the first second to disk (it starts after the FC)."""
    log = tmp_path / "crash.mcap"
    pair = Pair(PairConfig(scenario=NOMINAL, duration=120.0, echo=False, log=log,
                           sim_extra=["--loss-timeout", "1"],
                           fc_extra=["--quiet", "--progress", "0.25"]))
    pair.start()
    assert pair.fc is not None
    end = time.monotonic() + 60
    flying = pair.fc.wait_line(FLOWN, end) is not None
    while flying and time.monotonic() < end:
        if _logged_s(log) >= 1.0:
            return pair, log
        time.sleep(0.05)
    pair.stop()
    raise AssertionError(f"not 1.5 s flown and 1 s logged within 60 s (flying: {flying})")


def _sim_progress(pair: Pair) -> float:
    """The sim time reached (the sim prints its stats line at exit)."""
    assert pair.sim is not None
    pair.sim.proc.wait(20)
    pair.sim.join_output()
    line = next(x for x in pair.sim.err_lines if x.startswith("sim: stats "))
    return json.loads(line.removeprefix("sim: stats "))["sim_time"]


def _children(pid: int) -> list[int]:
    with open(f"/proc/{pid}/task/{pid}/children") as f:
        return [int(x) for x in f.read().split()]


def _wait_spooled(log: Path, timeout: float = 30.0) -> None:
    """Wait until the writer has spooled what the FC put in their ring: the FC stopped,
    the spool no longer grows over several of the writer's looks (logpipe.POLL_S)."""
    from fomav.fc.logpipe import POLL_S

    spool = Path(f"{log}.records")
    end = time.monotonic() + timeout
    last, same = -1, 0
    while same < 4:
        assert time.monotonic() < end, "the writer kept spooling"
        time.sleep(2 * POLL_S)
        size = spool.stat().st_size
        same = same + 1 if size == last else 0
        last = size


def _wait_complete(path: Path, timeout: float = 20.0) -> dict:
    end = time.monotonic() + timeout
    while True:
        try:
            d = info(path)
        except UserError:  # not built yet (its records are in the spool)
            assert time.monotonic() < end, f"{path} not built within {timeout:g} s"
        else:
            if d["complete"] or time.monotonic() > end:
                return d
        time.sleep(0.1)


def test_kill_9_fc_mid_flight_writer_finishes_the_log(tmp_path: Path) -> None:
    pair, log = _start_long_pair(tmp_path)
    try:
        assert pair.fc is not None
        os.kill(pair.fc.proc.pid, signal.SIGKILL)
        progress = _sim_progress(pair)
        d = _wait_complete(log)
    finally:
        pair.stop()
    assert progress > 1.0
    assert d["complete"] is True
    lost = progress - d["end_s"]
    print(f"kill -9 fc: sim at {progress:.3f} s, log ends at {d['end_s']:.3f} s")
    assert 0.0 <= lost < 1.0  # at most ~1 s of flight lost
    with open(log, "rb") as f:  # the real reader seeks with the summary
        r = make_reader(f)
        assert r.get_summary().statistics.message_count == d["messages"]
        # the cut may fall after a step's frames and before its record: the last step is
        # the last /fc/control, not necessarily the log's end
        tail = list(r.iter_messages(topics=["/fc/control"],
                                    starting_at=int((d["end_s"] - 0.2) * 1e9)))
        last_ns = tail[-1][2].log_time
        assert d["end_s"] * 1e9 - last_ns <= 2_000_000 * 10  # within the last batch of steps
        late = list(r.iter_messages(topics=["/fc/control"], starting_at=last_ns - 100_000_000))
        assert len(late) == 51  # 0.1 s of 500 Hz steps, found by seeking


def test_kill_9_fc_and_writer_leaves_the_records_and_recover_builds_the_log(
        tmp_path: Path) -> None:
    pair, log = _start_long_pair(tmp_path)
    try:
        assert pair.fc is not None
        fc_pid = pair.fc.proc.pid
        writers = _children(fc_pid)
        assert len(writers) == 1  # the forked log writer
        # freeze the FC, let the writer spool what the ring holds, then kill both, so what
        # is lost is what the FC still held (at most 10 steps)
        os.kill(fc_pid, signal.SIGSTOP)
        _wait_spooled(log)
        os.kill(writers[0], signal.SIGKILL)
        os.kill(fc_pid, signal.SIGKILL)
        progress = _sim_progress(pair)
    finally:
        pair.stop()
    assert log.stat().st_size == 0  # a lockstep log is built after the flight
    p = _cli("log", "info", str(log))
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{log}.records" in lines[0] and "recover" in lines[0], p.stderr
    assert pair.wait_log(5.0) is not None  # the runner's wait says the same
    fixed = tmp_path / "fixed.mcap"
    p = _cli("log", "recover", str(log), str(fixed))
    assert p.returncode == 0, p.stderr
    assert "from the flight's records" in p.stdout
    d = info(fixed)
    assert f"built {d['messages']} messages on {len(d['topics'])} topics" in p.stdout
    print(f"kill -9 fc + writer: sim at {progress:.3f} s, recovered log ends at "
          f"{d['end_s']:.3f} s")
    assert d["complete"] and d["messages"] > 1000
    assert 0.0 <= progress - d["end_s"] < 0.1  # what the FC held: 10 steps, 20 ms
    with open(fixed, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        assert summary.statistics.message_count == d["messages"]
        assert len(summary.chunk_indexes) >= 1
        mid = int(d["end_s"] / 2 * 1e9)
        seek = list(r.iter_messages(topics=["/fc/control"], starting_at=mid,
                                    ending_before=mid + 10_000_000))
        assert len(seek) == 5  # 10 ms of 500 Hz steps, found by seeking
        assert {m.name for m in r.iter_metadata()} >= {"fomav", "scenario", "gains"}


def test_a_log_its_writer_cannot_build_is_one_line_and_its_records_are_kept(
        tmp_path: Path) -> None:
    """The log's path turned into a folder mid-flight: the writer cannot build the file
    after the flight; waiting for it says so in one line, and recover builds it."""
    log = tmp_path / "f.mcap"
    pair = Pair(PairConfig(scenario=NOMINAL, duration=1.0, echo=False, log=log,
                           fc_extra=["--quiet"]))
    pair.start()
    try:
        log.unlink()  # the writer's lock stays on the file it opened
        log.mkdir()
        assert pair.wait(60)
    finally:
        pair.stop(wait_log=False)
    end = time.monotonic() + 30  # the lock was on the file replaced: wait for the failure
    while not Path(f"{log}.error").exists() and time.monotonic() < end:
        time.sleep(0.05)
    why = pair.wait_log(30.0)
    assert why is not None and "log writer failed" in why and "IsADirectoryError" in why, why
    assert f"{log}.records" in why and "recover" in why
    fixed = tmp_path / "fixed.mcap"
    p = _cli("log", "recover", f"{log}.records", str(fixed))
    assert p.returncode == 0, p.stderr
    d = info(fixed)
    assert d["complete"] and abs(d["end_s"] - 1.0) < 0.01


def test_kill_9_sim_fc_exits_3_and_finalises_the_log(tmp_path: Path) -> None:
    pair, log = _start_long_pair(tmp_path)
    try:
        assert pair.sim is not None and pair.fc is not None
        os.kill(pair.sim.proc.pid, signal.SIGKILL)
        code = pair.fc.proc.wait(20)
    finally:
        pair.stop()
    assert code == 3  # sim lost
    d = info(log)
    assert d["complete"] is True
    assert d["metadata"]["summary"]["exit_code"] == "3"
    texts = [o["message"] for _, _, o in open_log(log).decoded(["/events"])]
    assert any(t.startswith("sim lost") and "failsafe" in t for t in texts)
    assert any(t.startswith("stopped (exit 3)") for t in texts)


# --- hooks, modes, bad input --------------------------------------------------------------

def _hooked_log(path: Path, process: bool) -> None:
    """A FlightController without a sim, driven through every FcLog hook."""
    from fomav.control.base import VehicleState
    from fomav.fc.flightlog import FcLog
    from fomav.fc.logmeta import fc_metadata
    from fomav.fc.process import FcOptions, FlightController
    from fomav.scenario.schema import load_scenario
    from mavshared.codec import SIM_COMPID, SIM_SYSID, Encoder

    fc = FlightController(FcOptions(scenario=load_scenario(NOMINAL), quiet=True))
    flog = fc.flog = FcLog.open(path, fc_metadata(fc.opts, fc.airframe, fc.rate, fc.home),
                                 home=fc.home, nominal=None, sim_link=fc.link, gcs=fc.gcs,
                                 process=process)
    sim = Encoder(SIM_SYSID, SIM_COMPID)
    gcs = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    state = VehicleState(0.0, (0.0, 0.0, 1.0))
    ref = fc.program.reference(0.0)
    for k in range(30):
        t = k * 2000
        gram = sim.hil_sensor(t, 0.0, 0.0, -9.8, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4, 950.0, 0.0,
                              489.0, 15.0, 0x1FFF, 0)
        gram += sim.hil_state_quaternion(t, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 473977420,
                                         85455940, 489000, 0, 0, 0, 0, 0, 0, 0, -1000)
        fc.link.tap("in", gram, fc.link.decoder.feed(gram))
        motors, cmd = fc.stack.update(state, ref)
        fc.link.send(fc.link.encoder.hil_actuator_controls(t, motors + [0.0] * 12, 129, 1))
        hb = mav.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3)
        flog.mavlink("gcs", "out", hb.pack(gcs))
        if k == 10:
            flog.param(None, "MIS_TAKEOFF_ALT", 3.5, 9)
            fc.say("something happened")
        flog.step(t, k >= 5, state, ref, cmd if k >= 5 else None, motors, 50.0)
    flog.close(0, {"steps": 30})
    fc.link.close()
    fc.gcs.close()


def _same_messages(a: Path, b: Path) -> dict[str, list[tuple[int, dict]]]:
    """Assert the two logs hold the same messages (but wall-clock ones); ``a``'s."""
    ma, mb = _messages(a), _messages(b)
    assert set(ma) == set(mb)
    for topic in ma:
        if topic in ("/fc/timing", "/mavlink/sim/out/raw", "/mavlink/sim/out/HEARTBEAT"):
            continue  # wall-clock periods; the FC's own heartbeat depends on timing
        assert ma[topic] == mb[topic], topic
    return ma


def test_hooks_in_process_and_through_the_writer_give_the_same_log(tmp_path: Path) -> None:
    a, b = tmp_path / "direct.mcap", tmp_path / "process.mcap"
    _hooked_log(a, process=False)
    _hooked_log(b, process=True)
    ma = _same_messages(a, b)
    assert len(ma["/mavlink/gcs/out/raw"]) == 30
    assert len(ma["/fc/control"]) == 25  # no command while disarmed
    changes = [o for _, o in ma["/fc/params"] if o["name"] == "MIS_TAKEOFF_ALT"]
    assert changes[-1]["value"] == 3.5 and len(changes) == 2  # at start, then the change
    texts = [o["message"] for _, o in ma["/events"]]
    assert texts == ["armed", "something happened"]  # armed at step 5, said at step 10


def test_metadata_made_by_the_writer_and_the_start_time_is_the_fcs(tmp_path: Path) -> None:
    """A lockstep log's metadata may be left to the writer process (the FC's start-up does
    not wait for them), and ``fomav.start_unix_ns`` is when the FC opened the log, not
    when the writer built the file after the flight."""
    from types import SimpleNamespace

    from fomav.fc.flightlog import FcLog
    from fomav.fc.logspool import wait_built
    from fomav.fc.sources import Home

    path = tmp_path / "f.mcap"
    t0 = time.time_ns()
    flog = FcLog.open(path, lambda: {"probe": {"pid": os.getpid()}},
                      home=Home(47.397742, 8.545594, 488.0), nominal=None,
                      sim_link=SimpleNamespace(tap=None), detach=True)
    t1 = time.time_ns()
    time.sleep(0.3)
    flog.close(0, {})
    assert wait_built(path, 30.0) is None
    meta = open_log(path).metadata
    assert int(meta["probe"]["pid"]) != os.getpid()  # made in the writer, after the fork
    assert t0 <= int(meta["fomav"]["start_unix_ns"]) <= t1


def test_a_spool_past_its_limit_is_built_and_the_rest_goes_live(tmp_path: Path,
                                                                 monkeypatch) -> None:
    """The lockstep writer spools at most logspool.LIMIT bytes, then builds the file from
    them and goes on as the records come (the forked writer inherits the patched limit)."""
    from fomav.fc import logspool

    a, b = tmp_path / "direct.mcap", tmp_path / "limited.mcap"
    _hooked_log(a, process=False)
    monkeypatch.setattr(logspool, "LIMIT", 4096)  # past it within the first steps
    _hooked_log(b, process=True)
    assert not spool_path(b).exists()
    _same_messages(a, b)


@pytest.mark.parametrize("bad", ["dir", "/proc/no/such/x.mcap"])
def test_bad_log_path_is_one_line_and_exit_2(tmp_path: Path, bad: str) -> None:
    target = str(tmp_path) if bad == "dir" else bad
    p = _cli("fc", "--sim", "127.0.0.1:9", "--wait-sim", "1", "--log", target, timeout=30)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "--log" in lines[0] and "Traceback" not in p.stderr


def test_run_sitl_keeps_the_log_in_its_result(tmp_path: Path) -> None:
    from fomav.scenario.schema import load_scenario
    from fomav.scenario.sitl_runner import run_sitl

    log = tmp_path / "scenario.mcap"
    result = run_sitl(load_scenario(NOMINAL), duration=0.5, log=log)
    assert result.meta["log"] == str(log)
    d = info(log)
    assert d["complete"] and d["metadata"]["scenario"]["name"] == "paper-nominal"
    assert {t["topic"]: t["count"] for t in d["topics"]}["/fc/control"] == 250


# --- the ground-station link ----------------------------------------------------------------

def test_gcs_link_traffic_is_logged_both_ways_and_replays(tmp_path: Path) -> None:
    """A GCS asks for the parameter list during a lockstep flight: what it sent and what
    the autopilot answered are in the log, and ``fomav replay`` (GCS link by default)
    re-sends the autopilot's frames byte for byte."""
    from pymavlink import mavutil

    gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
    port = gcs.port.getsockname()[1]
    path = tmp_path / "gcs.mcap"
    p = subprocess.Popen(
        [PY, "-m", "fomav", "sitl", "--scenario", str(NOMINAL), "--duration", "6",
         "--speed", "2",  # lockstep paced: the GCS asks while it flies (unpaced: < 1 s)
         "--sim-bind", "127.0.0.1:0", "--gcs", f"127.0.0.1:{port}", "--no-offboard",
         "--log", str(path)], cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        assert gcs.wait_heartbeat(timeout=30) is not None
        gcs.mav.param_request_list_send(1, 1)
        got = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=10)
        assert got is not None
        assert p.wait(timeout=120) == 0, p.stderr.read().decode()[-2000:]  # type: ignore[union-attr]
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        gcs.close()
    msgs = _messages(path)
    assert msgs["/mavlink/gcs/in/PARAM_REQUEST_LIST"]
    assert msgs["/mavlink/gcs/out/HEARTBEAT"] and msgs["/mavlink/gcs/out/PARAM_VALUE"]
    raw_out = [base64.b64decode(m["frame"]) for _, m in msgs["/mavlink/gcs/out/raw"]]
    assert raw_out

    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(5.0)
    rp = subprocess.Popen([PY, "-m", "fomav", "replay", str(path), "--speed", "50", "--to",
                           f"udp:127.0.0.1:{listener.getsockname()[1]}"], cwd=REPO,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        first = [listener.recv(65535) for _ in range(5)]
    finally:
        rp.kill()
        rp.wait()
        listener.close()
    logged = b"".join(raw_out)
    assert all(d in logged for d in first)


def test_a_detached_spooled_log_is_built_at_the_nice_value_asked(tmp_path: Path) -> None:
    """``build_nice`` (``fomav fc --log-build-nice``: the scenario runner's flights before
    its last) reaches the writer: the spool's header carries it, and the writer builds the
    file at it once the FC is done (its nice read from /proc while it builds)."""
    from types import SimpleNamespace

    from fomav.control.base import Reference, VehicleState
    from fomav.fc.flightlog import FcLog
    from fomav.fc.logspool import wait_built
    from fomav.fc.sources import Home

    path = tmp_path / "f.mcap"
    before = set(_children(os.getpid()))
    flog = FcLog.open(path, {}, home=Home(47.397742, 8.545594, 488.0), nominal=None,
                      sim_link=SimpleNamespace(tap=None), detach=True, build_nice=7)
    (writer,) = set(_children(os.getpid())) - before  # forked by FcLog.open
    state, ref = VehicleState(0.0, (0.0, 0.0, 1.0)), Reference((0.0, 0.0, 1.0))
    hb = mav.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(mav.MAVLink(None, 1, 1))
    for k in range(40_000):  # enough records for a build of a second or so
        flog.mavlink("gcs", "out", hb)
        flog.step(k * 2000, False, state, ref, None, [0.0] * 4, 50.0)
    with open(spool_path(path), "rb") as f:  # begun by the writer while the records came
        assert read_spec(f, "spool").build_nice == 7
    stat = Path(f"/proc/{writer}/stat")
    start = os.getpriority(os.PRIO_PROCESS, writer)
    flog.close(0, {"steps": 40_000})
    seen, end = set(), time.monotonic() + 60.0
    while 7 not in seen and time.monotonic() < end:
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            break  # reaped
        if fields[0] in "ZX":
            break  # exited: the file is built
        seen.add(int(fields[16]))
        time.sleep(0.002)
    assert wait_built(path, 60.0) is None
    assert start != 7 and 7 in seen, (start, seen)


def test_the_pair_asks_for_the_log_build_nice_only_when_it_is_not_0(tmp_path: Path) -> None:
    sim = ("127.0.0.1", 4560)
    argv = Pair(PairConfig(log=tmp_path / "a.mcap", log_build_nice=10)).fc_argv(sim)
    assert argv[argv.index("--log-build-nice") + 1] == "10"
    assert "--log-build-nice" not in Pair(PairConfig(log=tmp_path / "b.mcap")).fc_argv(sim)
