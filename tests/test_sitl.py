"""The SITL pair end to end: real ``python -m sim`` and ``fomav fc`` processes over UDP.

Fidelity against the in-process loop, estimator against truth, bad input
thrown at the FC's socket during a lockstep flight, and ``fomav sitl``'s
process life cycle (no orphans, exit codes, port in use).
"""

from __future__ import annotations

import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from support import free_port

from fomav.fc.record import load_record
from fomav.scenario.inprocess import run_in_process
from fomav.scenario.report import summarize
from fomav.scenario.schema import load_scenario
from fomav.scenario.sitl_runner import Pair, PairConfig, merge_records, run_sitl
from mavshared import codec

pytestmark = pytest.mark.sitl

REPO = Path(__file__).resolve().parents[1]
NOMINAL = REPO / "scenarios" / "paper-nominal.yaml"


def short_scenario(tmp_path: Path, duration: float, name: str = "short.yaml") -> Path:
    """The nominal paper scenario with a shorter duration (vehicle path made absolute)."""
    tree = yaml.safe_load(NOMINAL.read_text())
    tree["duration"] = duration
    tree["vehicle"] = str((NOMINAL.parent / tree["vehicle"]).resolve())
    path = tmp_path / name
    path.write_text(yaml.safe_dump(tree))
    return path


def flat_metrics(summary: dict) -> dict[str, float]:
    out: dict[str, float] = {}

    def walk(d: dict, prefix: str) -> None:
        for k, v in d.items():
            if isinstance(v, dict):
                walk(v, prefix + k + ".")
            elif isinstance(v, int | float) and not isinstance(v, bool):
                out[prefix + k] = float(v)

    walk(summary["metrics"], "")
    return out


def rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(a), 1e-12)


TRACKING = ("ise.x", "ise.y", "ise.z", "iae.x", "iae.y", "iae.z", "itae.x", "itae.y",
            "itae.z", "position_rms", "position_max", "ise.psi", "iae.psi")


def test_truth_lockstep_flies_the_in_process_trajectory(tmp_path):
    """--ideal-sensors --truth: the one difference left is float32 on the wire."""
    sc = load_scenario(short_scenario(tmp_path, 4.0))
    a = run_in_process(sc)
    b = run_sitl(sc, truth=True, ideal_sensors=True)
    assert len(a) == len(b) == 2000
    assert np.allclose(a.t, b.t, rtol=0, atol=1e-12)  # k·dt vs time_usec·1e-6
    # the trajectories: float32 rounding (~1e-7 relative) is all that separates them
    assert np.abs(a.pos - b.pos).max() < 1e-5
    assert np.abs(a.euler - b.euler).max() < 1e-5
    ma, mb = flat_metrics(summarize(a, sc)), flat_metrics(summarize(b, sc))
    for key in TRACKING:
        assert rel(ma[key], mb[key]) < 1e-6, (key, ma[key], mb[key])
    # control-effort and σ maxima see the float32 rounding through sign()/sig^μ: bounded
    for key, va in ma.items():
        if key in mb and "duration" not in key:
            assert rel(va, mb[key]) < 1e-4, (key, va, mb[key])


def test_estimator_flight_within_twice_the_truth_flight(tmp_path):
    """Sensors with noise and the estimator on: position RMS within 2x of the truth run.

    7 s: the ratio is 1.61-1.66 for any horizon from 4 to 10 s (measured), and 4 s after
    the 3 s of settling are enough for the centimetre bounds."""
    sc = load_scenario(short_scenario(tmp_path, 7.0))
    truth = run_sitl(sc, truth=True)
    est = run_sitl(sc)
    rt = flat_metrics(summarize(truth, sc))["position_rms"]
    re = flat_metrics(summarize(est, sc))["position_rms"]
    assert re < 2.0 * rt, (re, rt)
    # The FC's own estimation errors (vs the truth frames), whole flight: they include
    # the start, where the first GPS fix alone sets the position.
    fc = est.meta["fc"]
    assert fc["est_pos_rms"] < 0.15 and fc["est_pos_max"] < 0.8, fc
    assert fc["est_att_rms"] < np.radians(1.0) and fc["est_vel_rms"] < 0.1, fc
    # Once the filter has a few seconds of fixes (baro datum averaged): centimetres.
    e = np.stack([est.internals[f"est_{a}"] for a in "xyz"], axis=1) - est.pos
    after = est.t >= 3.0
    assert np.sqrt((e[after] ** 2).sum(axis=1).mean()) < 0.06
    assert np.abs(e[after]).max() < 0.2


def _fuzz_datagrams(n: int, seed: int) -> list[bytes]:
    """Random and mutated datagrams: garbage, truncated, bad CRC, MAVLink 1, unknown ids,
    other sysids, valid frames (which must be dropped: wrong sender)."""
    rng = random.Random(seed)
    enc = codec.Encoder(codec.SIM_SYSID, codec.SIM_COMPID)
    other = codec.Encoder(9, 1)
    good = enc.hil_sensor(123456, 0.0, 0.0, -9.8, 0, 0, 0, 0.2, 0, 0.4, 950, 0, 489, 15,
                          0x1FFF)
    from pymavlink.dialects.v10 import common as mav1

    v1_heartbeat = mav1.MAVLink_heartbeat_message(6, 8, 0, 0, 3, 3).pack(
        mav1.MAVLink(None, 1, 1))
    out = []
    for i in range(n):
        kind = i % 7
        if kind == 0:
            d = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 120)))
        elif kind == 1:
            d = good[: rng.randrange(1, len(good))]
        elif kind == 2:
            b = bytearray(good)
            b[rng.randrange(10, len(b))] ^= 1 << rng.randrange(8)
            d = bytes(b)
        elif kind == 3:
            d = v1_heartbeat
        elif kind == 4:
            b = bytearray(good)
            b[7:10] = (54321).to_bytes(3, "little")  # unknown message id
            d = bytes(b)
        elif kind == 5:
            d = other.heartbeat(2, 12, 0, 0, 3)
        else:
            d = good  # valid, but not from the simulator's address
        out.append(d)
    return out


def test_fuzzing_the_fc_socket_leaves_the_flight_unchanged(tmp_path):
    scen = short_scenario(tmp_path, 4.0)
    sc = load_scenario(scen)
    datagrams = _fuzz_datagrams(10_000, 11)  # made before the flight, not during it

    def fly(tag: str, fuzz: bool):
        port = free_port()
        cfg = PairConfig(scenario=scen, duration=4.0, ideal_sensors=False,
                         sim_record=tmp_path / f"{tag}-sim.npz",
                         fc_record=tmp_path / f"{tag}-fc.npz", fc_bind=f"127.0.0.1:{port}",
                         echo=False, fc_extra=["--quiet"])
        pair = Pair(cfg)
        sent = [0]
        try:
            pair.start()
            if fuzz:
                def throw() -> None:
                    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                    for d in datagrams:
                        s.sendto(d, ("127.0.0.1", port))
                        sent[0] += 1
                        if sent[0] % 100 == 0:
                            # A flood (~50k/s), paced so that the FC's socket buffer holds
                            # it even when the loaded machine descheduled the FC a while:
                            # the kernel must not drop what the test means to count.
                            time.sleep(0.002)
                    s.close()
                th = threading.Thread(target=throw)
                th.start()
                th.join(60)
            assert pair.wait(120)
        finally:
            pair.stop()
        assert [ch.proc.returncode for ch in pair.children()] == [0, 0]
        return merge_records(cfg.sim_record, cfg.fc_record, sc, 1.0, False, False), sent[0]

    clean, _ = fly("clean", False)
    fuzzed, sent = fly("fuzz", True)
    assert sent == 10_000
    link = fuzzed.meta["fc"]["link"]
    assert link["datagrams"] >= 10_000 + len(fuzzed)
    for key in ("garbage_bytes", "truncated", "bad_crc", "mavlink1", "unknown_id",
                "foreign_sysid", "foreign_addr"):
        assert link[key] > 0, (key, link)
    assert np.array_equal(clean.pos, fuzzed.pos) and np.array_equal(clean.motor_cmd,
                                                                    fuzzed.motor_cmd)
    assert flat_metrics(summarize(clean, sc)) == flat_metrics(summarize(fuzzed, sc))


def _procs_with(marker: str) -> list[int]:
    """PIDs whose command line contains ``marker`` (a /proc scan, no psutil)."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            cmd = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if marker in cmd:
            pids.append(int(entry))
    return pids


def _sitl(*args: str, **kw) -> subprocess.Popen:
    kw.setdefault("cwd", REPO)
    return subprocess.Popen([sys.executable, "-m", "fomav", "sitl", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def test_a_child_that_has_exited_is_read_to_its_last_line() -> None:
    """A flight shorter than its start-up check (real time at 4x, one core) ended before
    the runner had read the FC's ready line: the pair failed to start with "fc exited with
    code 0". Here the child's ready line comes after 20,000 others and the child has
    exited when it is looked for (before the fix: missed in 25 of 30 on one core)."""
    from fomav.scenario.sitl_runner import Child

    code = "import sys; sys.stdout.write('x\\n' * 20000); print('ready')"
    for _ in range(10):
        child = Child("x", [sys.executable, "-c", code], 0, False)
        child.proc.wait(30)
        assert child.wait_line("ready", time.monotonic() + 10) == "ready"
        assert child.wait_line("never", time.monotonic() + 10) is None  # at once, not at 10 s


def _file_clock(tmp_path: Path, name: str, mode: str, speed: float, duration: float) -> Path:
    path = short_scenario(tmp_path, duration, name)
    path.write_text(yaml.safe_dump({**yaml.safe_load(path.read_text()), "mode": mode,
                                    "speed": speed}))
    return path


def test_fomav_sitl_flies_the_files_mode_and_speed_unless_told_otherwise(tmp_path):
    """``mode: realtime`` in the file: real time (its ``speed``); ``--lockstep`` overrides."""
    rt = _file_clock(tmp_path, "rt.yaml", "realtime", 4.0, 1.0)
    common = ("--sim-bind", "127.0.0.1:0", "--no-log", "--no-gcs", "--no-offboard")
    for extra, clock in (((), "real time at 500 Hz"), (("--lockstep",), "lockstep at 500 Hz")):
        p = _sitl("--scenario", str(rt), *common, *extra)
        out, err = p.communicate(timeout=60)
        assert p.returncode == 0, (out, err)
        assert f"{clock}, estimator, scenario" in out, out


def test_a_lockstep_files_speed_paces_fomav_sitl(tmp_path):
    """``speed: 1`` with ``mode: lockstep``: at most real time (PX4_SIM_SPEED_FACTOR); the
    same file unpaced (``--speed 100``) flies its 2 s in a fraction of that."""
    ls = _file_clock(tmp_path, "ls.yaml", "lockstep", 1.0, 2.0)
    common = ("--sim-bind", "127.0.0.1:0", "--no-log", "--no-gcs", "--no-offboard")
    walls = []
    for extra in ((), ("--speed", "100")):
        t0 = time.monotonic()
        p = _sitl("--scenario", str(ls), *common, *extra)
        out, err = p.communicate(timeout=60)
        walls.append(time.monotonic() - t0)
        assert p.returncode == 0 and "lockstep at 500 Hz" in out, (out, err)
    assert walls[0] >= 0.95 * 2.0 > walls[1], walls


@pytest.mark.realtime
def test_fomav_sitl_duration_starts_and_stops_both(tmp_path):
    marker = str(tmp_path / "rec")
    p = _sitl("--duration", "3", "--sim-bind", "127.0.0.1:0", "--record-dir", marker,
              "--log", str(tmp_path / "f.mcap"))
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0, (out, err)
    assert "sim: ready on" in out and "fc: sim link up" in out
    assert "in real time" in out  # no --scenario: landed at home, real time
    assert _procs_with(marker) == []
    series, _, meta = load_record(Path(marker) / "fc.npz")
    assert meta["realtime"] and abs(series["t"][-1] - 2.998) < 1e-9


def test_lockstep_with_a_speed_is_paced_and_flies_the_same_flight(tmp_path):
    """``speed`` in lockstep (PX4's lockstep with a speed factor): at most that many times
    real time, and the very same flight, since the sensor timestamps are still the clock."""
    scenario = load_scenario(short_scenario(tmp_path, 1.5))
    fast = run_sitl(scenario)
    paced = run_sitl(scenario, speed=2.0)
    assert paced.meta["wall_time"] >= 1.5 / 2.0, paced.meta["wall_time"]
    for name in ("t", "pos", "euler", "thrust", "torque", "motor_cmd"):
        assert np.array_equal(getattr(fast, name), getattr(paced, name)), name


def test_lockstep_estimator_record_has_the_truth_of_every_step(tmp_path):
    """The truth frame of a step comes after the step ran (sent after its sensors);
    the FC's record fills the row in at the next step, the last one at the end."""
    rec = tmp_path / "rec"
    p = _sitl("--scenario", str(short_scenario(tmp_path, 1.5)), "--sim-bind", "127.0.0.1:0",
              "--record-dir", str(rec), "--no-log")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0, (out, err)
    fc, _, meta = load_record(rec / "fc.npz")
    assert not meta["truth"] and len(fc["t"]) == 750
    with np.load(rec / "sim.npz") as z:
        sim_t, sim_state = z["t"], z["state"]
    rows = np.searchsorted(sim_t, fc["t"] - 1e-9)
    assert np.allclose(sim_t[rows], fc["t"], atol=1e-9)
    truth = np.hstack([fc["truth_pos"], fc["truth_vel"]])
    assert np.isfinite(truth).all() and np.isfinite(fc["truth_euler"]).all()
    # ODOMETRY carries float32: ~1e-7 relative
    assert np.abs(truth - sim_state[rows, :6]).max() < 1e-5


@pytest.mark.realtime
def test_realtime_priority_and_busy_wait_are_what_the_summary_says(tmp_path):
    """FIFO as asked where permitted (CI runs as root), and --rt-busy-wait at normal
    priority (a FIFO task that never sleeps is throttled); both fly their seconds."""
    import os

    fifo = os.geteuid() == 0
    for extra, want in ((["--rt-priority", "10"], "SCHED_FIFO 10" if fifo else "normal"),
                        (["--rt-priority", "10", "--rt-busy-wait"], "normal priority")):
        rec = tmp_path / want.replace(" ", "_")
        p = _sitl("--duration", "1", "--sim-bind", "127.0.0.1:0", "--record-dir", str(rec),
                  "--no-log", *extra)
        out, err = p.communicate(timeout=60)
        assert p.returncode == 0, (out, err)
        series, _, meta = load_record(rec / "fc.npz")
        assert meta["summary"]["clock"]["scheduling"].startswith(want)
        assert meta["summary"]["clock"]["steps"] >= 499 and abs(series["t"][-1] - 0.998) < 1e-9


@pytest.mark.realtime
def test_make_sitl_ctrl_c_is_a_clean_stop_and_the_stats_go_beside_the_log(tmp_path):
    """Without --scenario (what `make sitl` runs) Ctrl-C is the normal end: exit 0, so make
    says nothing; the sim's stats JSON is not shown but written beside the flight log."""
    log = tmp_path / "f.mcap"
    marker = str(tmp_path / "rec")
    p = _sitl("--sim-bind", "127.0.0.1:0", "--record-dir", marker, "--log", str(log),
              "--no-gcs", "--no-offboard")
    _wait_for_line(p, "pair up")
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 0, (out, err)
    assert "fomav sitl: stopped (SIGINT)" in out and "sim: stats" not in err + out
    stats_file = tmp_path / "f.sim-stats.json"
    assert f"fomav sitl: flight log {log} (simulator stats: {stats_file})" in out
    import json

    stats = json.loads(stats_file.read_text())
    assert stats["steps"] > 100 and stats["exit_code"] == 0
    assert _procs_with(marker) == []


@pytest.mark.realtime
def test_fomav_sitl_ctrl_c_and_a_killed_parent_leave_nothing_running(tmp_path):
    scen = short_scenario(tmp_path, 60.0)
    marker = str(tmp_path / "a")
    p = _sitl("--scenario", str(scen), "--realtime", "--sim-bind", "127.0.0.1:0",
              "--record-dir", marker, "--log", str(tmp_path / "a.mcap"))
    _wait_for_line(p, "pair up")
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 130 and _procs_with(marker) == []
    marker = str(tmp_path / "b")
    p = _sitl("--scenario", str(scen), "--realtime", "--sim-bind", "127.0.0.1:0",
              "--record-dir", marker, "--log", str(tmp_path / "b.mcap"))
    _wait_for_line(p, "pair up")
    # fomav sitl, sim, fc, and the fc's forked MCAP writer (docs/log.md)
    assert len(_procs_with(marker)) == 4
    p.kill()  # no chance to clean up: the children's PDEATHSIG must
    p.communicate(timeout=10)
    end = time.monotonic() + 10
    while _procs_with(marker) and time.monotonic() < end:
        time.sleep(0.1)
    assert _procs_with(marker) == []


def _wait_for_line(p: subprocess.Popen, text: str, timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    for line in p.stdout:  # type: ignore[union-attr]
        if text in line:
            return
        if time.monotonic() > end:
            break
    p.kill()
    raise AssertionError(f"no line {text!r}")


def test_fomav_sitl_port_in_use_is_one_line_and_exit_2(tmp_path):
    """... and the log named for the flight that did not start is not left in logs/."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    marker = str(tmp_path / "x")
    t0 = time.monotonic()
    p = _sitl("--scenario", str(NOMINAL), "--sim-bind", f"127.0.0.1:{port}", "--record-dir",
              marker, cwd=tmp_path)
    out, err = p.communicate(timeout=30)
    s.close()
    assert p.returncode == 2
    assert list(tmp_path.glob("logs/*")) == [] and "fomav sitl: flight log" not in out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "in use" in lines[0] and "Traceback" not in err
    assert lines[0].startswith("fomav: error: --sim-bind: cannot bind UDP")  # the option given
    assert f"held by pid {os.getpid()} (" in lines[0]
    assert lines[0].endswith("give --sim-bind 127.0.0.1:0 for any free port")
    assert time.monotonic() - t0 < 15 and _procs_with(marker) == []


def test_default_log_names_are_taken_when_given(tmp_path):
    """Two pairs started in the same second get two logs: each name is created when given."""
    from fomav.fc.logmeta import default_log_path

    names = [default_log_path(directory=tmp_path / "logs") for _ in range(3)]
    assert len(set(names)) == 3 and all(p.exists() and p.stat().st_size == 0 for p in names)


def test_fomav_sitl_fc_port_in_use_names_fc_bind(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        marker = str(tmp_path / "x")
        p = _sitl("--scenario", str(NOMINAL), "--sim-bind", "127.0.0.1:0", "--fc-bind",
                  f"127.0.0.1:{port}", "--record-dir", marker)
        out, err = p.communicate(timeout=30)
    assert p.returncode == 2
    (line,) = err.strip().splitlines()
    assert line.startswith(f"fomav: error: --fc-bind 127.0.0.1:{port}: address already in use; "
                           f"held by pid {os.getpid()} (")
    assert line.endswith("); stop it, or give --fc-bind 127.0.0.1:0 for any free port")
    assert _procs_with(marker) == []


def test_scenario_run_goes_through_the_pair(tmp_path):
    """1 s of the nominal scenario through the pair: the FC flew every step of it, and the
    nominal's attitude criterion, meant for the whole flight, fails on the initial 0.35 m
    error. Started in flight (estimator converged) the position RMS is the in-process
    run's (0.2065 against 0.2106 m); from a cold estimator it was over 0.25 m."""
    import json

    scen = short_scenario(tmp_path, 1.0)
    p = subprocess.run([sys.executable, "-m", "fomav", "scenario", "run", str(scen),
                        "--json", "--no-progress", "--no-plots", "--out", str(tmp_path / "run")],
                       capture_output=True, text=True, cwd=REPO, timeout=120)
    summary = json.loads(p.stdout)
    assert p.returncode == 1, p.stderr  # criteria failed, the run itself ran to its end
    assert "criteria failed: max_attitude_error" in p.stderr
    assert summary["transport"] == "sitl-lockstep" and summary["passed"] is False
    fc = summary["run"]["fc"]
    assert fc["steps"] == 500 and fc["stop"] == "duration" and fc["stale_sensor"] == 0
    m = summary["metrics"]
    assert m["duration_flown"] == pytest.approx(1.0, abs=0.002) and not m["diverged"]
    assert m["position_max"] == pytest.approx(0.2 * np.sqrt(3), abs=1e-3)  # the start
    assert 0.18 < m["position_rms"] < 0.23  # converging from it (in process: 0.2106)
    assert summary["run"]["fc"]["est_pos_max"] < 0.1  # in flight from the start
    verdict = {c["name"]: c["passed"] for c in summary["criteria"]}
    assert verdict == {"no_divergence": True, "max_position_rms": True,
                       "max_position_error": True, "max_attitude_error": False}


@pytest.mark.parametrize("rate", [250, 1000])
def test_other_rates_fly(tmp_path, rate):
    tree = yaml.safe_load(short_scenario(tmp_path, 1.0).read_text())
    tree["rates"] = {"physics": 1000, "control": rate}
    path = tmp_path / f"r{rate}.yaml"
    path.write_text(yaml.safe_dump(tree))
    sc = load_scenario(path)
    r = run_sitl(sc, truth=True, ideal_sensors=True)
    assert len(r) == rate and np.isfinite(r.pos).all() and r.diverged_at is None
