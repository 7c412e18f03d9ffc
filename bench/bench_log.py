"""What logging costs the lockstep loop: per step, and side by side in a real UDP lockstep.

Two measurements, each alternating variants in blocks so drift and other
load hit all of them alike:

1. In process: the cost of one control step's worth of logging (3 MAVLink
   frames raw + decoded, estimator, reference, controller with 20 internals,
   motors, timing, truth, two poses, a transform) for several writer settings.
2. Lockstep over real UDP with a stand-in simulator process (a float RK4 of
   a 12-state rigid body, HIL_SENSOR + HIL_STATE_QUATERNION out, waits for
   HIL_ACTUATOR_CONTROLS): mean step time without and with the FC-side logging.

The issue's budget: logging adds at most 10 % to a lockstep step.
"""

from __future__ import annotations

import math
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fomav.control.base import Command, Reference, VehicleState
from fomav.log import FlightLog
from mavshared.codec import Decoder, Encoder

STEP_NS = 2_000_000  # 500 Hz
INTERNALS = [f"{k}_{c}" for k in ("e", "S", "sigma", "U0", "U1") for c in "xyzp"]


def _frames(enc: Encoder, k: int) -> tuple[bytes, bytes, bytes]:
    t = k * 2000
    sensor = enc.hil_sensor(t, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, 0.2, 0.0, 0.4,
                            1013.0, 0.0, -10.0, 25.0, 0x1FFF, 0)
    state = enc.hil_state_quaternion(t, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 473977000,
                                     85455000, 488000, 0, 0, 0, 0, 0, 0, 0, -1000)
    act = enc.hil_actuator_controls(t, [0.5] * 4 + [0.0] * 12, 129, 1)
    return sensor, state, act


def log_step(log: FlightLog, t_ns: int, frames: tuple[bytes, bytes, bytes],
             msgs: tuple | None = None) -> None:
    """Everything the flight controller logs in one 500 Hz step (records it would
    decimate are not built: ``log.wants``)."""
    sensor, state, act = frames
    m = msgs or (None, None, None)
    log.mavlink("sim", "in", t_ns, sensor, m[0])
    log.mavlink("sim", "in", t_ns, state, m[1])
    log.mavlink("sim", "out", t_ns, act, m[2])
    log.control_step(t_ns, STATE, REF, CMD)
    v3 = (0.1, 0.2, 1.0)
    if log.wants("/fc/motors", t_ns):
        log.record("/fc/motors", t_ns, {"commands": (0.5, 0.5, 0.5, 0.5),
                                        "saturated": (False,) * 4}, "fomav.Motors")
    if log.wants("/fc/timing", t_ns):
        log.record("/fc/timing", t_ns, {"period": 0.002, "jitter": 1e-6, "compute": 1e-4,
                                        "deadline_misses": 0}, "fomav.LoopTiming")
    if log.wants("/sim/truth", t_ns):
        log.record("/sim/truth", t_ns, {"pos": v3, "vel": v3, "euler": v3, "rates": v3},
                   "fomav.Truth")
    q = (1.0, 0.0, 0.0, 0.0)
    if log.wants("/pose/truth", t_ns):
        log.pose("/pose/estimated", t_ns, "world", v3, q)
        log.pose("/pose/truth", t_ns, "world", v3, q)
        log.transform(t_ns, "world", "base_link", v3, q)


STATE = VehicleState(0.0, (0.1, 0.2, 1.0), (0.0, 0.0, 0.1), (0.0, 0.0, 0.0),
                     (0.01, 0.02, 0.3), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
REF = Reference((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0, 0.0)
CMD = Command(4.76, (0.001, 0.002, 0.0), (0.01, 0.02, 0.3),
              {name: 0.01 * i for i, name in enumerate(INTERNALS)})

VARIANTS = {
    "FlightLog defaults (DEFAULT_RATES)": (FlightLog, {}),
    "FlightLog defaults, compression inline": (FlightLog, {"background": False}),
    "FlightLog everything at 500 Hz (rates={})": (FlightLog, {"rates": {}}),
    "FlightLog defaults, decoded MAVLink off": (FlightLog, {"decode_mavlink": False}),
}
LOCKSTEP_VARIANTS = {
    "no log": None,
    "FlightLog defaults": (FlightLog, {}),
    "FlightLog rates={}": (FlightLog, {"rates": {}}),
}


def bench_in_process(tmp: Path, steps: int = 5000,
                     rounds: int = 3) -> dict[str, tuple[float, int]]:
    """µs of logging per control step and file bytes per step, per variant (best of rounds)."""
    enc = Encoder()
    dec = Decoder()
    frames = [_frames(enc, k) for k in range(200)]
    msgs = [tuple(dec.feed(f)[0] for f in fr) for fr in frames]
    best = {name: (math.inf, 0) for name in VARIANTS}
    for r in range(rounds):
        for i, (name, (cls, kw)) in enumerate(VARIANTS.items()):
            path = tmp / f"b{r}_{i}.mcap"
            with cls(path, **kw) as log:
                t0 = time.perf_counter()
                for k in range(steps):
                    log_step(log, k * STEP_NS, frames[k % 200], msgs[k % 200])
                dt = time.perf_counter() - t0
            best[name] = (min(best[name][0], dt / steps * 1e6), path.stat().st_size // steps)
    return best


# --- lockstep over UDP with a stand-in simulator ------------------------------------------

def _rk4_step(x: list[float], u: list[float], h: float) -> list[float]:
    """Stand-in 12-state rigid body (the cost, not the physics, matters here)."""
    def f(s: list[float]) -> list[float]:
        return [s[3], s[4], s[5], -0.1 * s[3] + u[0], -0.1 * s[4] + u[1], -0.1 * s[5] + u[2] - 9.81,
                s[9], s[10], s[11], -0.2 * s[9] + u[3], -0.2 * s[10] + u[0], -0.2 * s[11] + u[1]]
    k1 = f(x)
    k2 = f([a + 0.5 * h * b for a, b in zip(x, k1, strict=True)])
    k3 = f([a + 0.5 * h * b for a, b in zip(x, k2, strict=True)])
    k4 = f([a + h * b for a, b in zip(x, k3, strict=True)])
    return [a + h / 6 * (b + 2 * c + 2 * d + e)
            for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)]


def sim_main(port: int) -> None:
    """The stand-in simulator: lockstep, 2 physics steps of 1 ms per sensor frame."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    print("ready", flush=True)  # _start_sim waits for this line
    enc, dec = Encoder(1, 25), Decoder()
    x = [0.0] * 12
    u = [0.0, 0.0, 9.81, 0.0]
    data, peer = sock.recvfrom(2048)  # the controller says hello
    k = 0
    while True:
        sensor, state, _ = _frames(enc, k)
        sock.sendto(sensor, peer)
        sock.sendto(state, peer)
        data, peer = sock.recvfrom(2048)
        if data == b"stop":
            return
        for m in dec.feed(data):
            u = [m.controls[0], m.controls[1], 9.81 + m.controls[2], m.controls[3]]
        x = _rk4_step(_rk4_step(x, u, 0.001), u, 0.001)
        k += 1


def _controller_standin(msgs: list, k: int) -> list[float]:
    """Float math of roughly a FORITSM step's size (four channels, fractional sums)."""
    acc = sum(float(m.time_usec) for m in msgs)
    out = []
    for c in range(4):
        e = 0.01 * math.sin(k * 1e-3 + c) + acc * 1e-6
        s = e
        for j in range(40):  # a short memory sum
            s += 0.98**j * e
        out.append(math.copysign(abs(s) ** 0.8, s) * 0.01)
    return out + [0.0] * 12


def lockstep(port: int, steps: int, log: FlightLog | None) -> float:
    """Mean µs per lockstep step against the running stand-in sim."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect(("127.0.0.1", port))
    enc, dec = Encoder(), Decoder()
    sock.send(b"hello")
    t0 = time.perf_counter()
    for k in range(steps):
        f1 = sock.recv(2048)
        f2 = sock.recv(2048)
        m1, m2 = dec.feed(f1)[0], dec.feed(f2)[0]
        controls = _controller_standin([m1, m2], k)
        act = enc.hil_actuator_controls(m1.time_usec, controls, 129, 1)
        sock.send(act)
        if log is not None:
            log_step(log, m1.time_usec * 1000, (f1, f2, act), (m1, m2, None))
    dt = time.perf_counter() - t0
    sock.recv(2048)
    sock.recv(2048)
    sock.send(b"stop")
    sock.close()
    return dt / steps * 1e6


def _start_sim(port: int) -> subprocess.Popen:
    root = Path(__file__).resolve().parent.parent
    code = f"from bench.bench_log import sim_main; sim_main({port})"
    p = subprocess.Popen([sys.executable, "-c", code], cwd=root, stdout=subprocess.PIPE,
                         text=True)
    p.stdout.readline()  # type: ignore[union-attr] - bound and listening
    return p


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def bench_lockstep(tmp: Path, steps: int = 3000, rounds: int = 5,
                   one_core: bool = False) -> dict[str, list[float]]:
    """Alternate no-log / log blocks; each block a fresh sim process.

    ``one_core``: both processes on CPU 0 (the configuration ARCHITECTURE.md
    measured fastest); the writer thread then shares that core too.
    """
    out: dict[str, list[float]] = {name: [] for name in LOCKSTEP_VARIANTS}
    saved = os.sched_getaffinity(0)
    if one_core:
        os.sched_setaffinity(0, {min(saved)})
    try:
        for r in range(rounds):
            for name in out:
                port = _free_port()
                sim = _start_sim(port)  # inherits the affinity
                try:
                    variant = LOCKSTEP_VARIANTS[name]
                    if variant is None:
                        out[name].append(lockstep(port, steps, None))
                    else:
                        cls, kw = variant
                        with cls(tmp / f"l{r}.mcap", **kw) as log:
                            out[name].append(lockstep(port, steps, log))
                finally:
                    try:
                        sim.wait(timeout=10)
                    except subprocess.TimeoutExpired:
                        sim.kill()
    finally:
        os.sched_setaffinity(0, saved)
    return out


# --- the real flight controller: FcLog in process, and the real SITL pair -----------------

REPO = Path(__file__).resolve().parents[1]
NOMINAL = REPO / "scenarios" / "paper-nominal.yaml"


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
    """CPU µs per step on the FC's thread: its logging (``FcLog``: tap + ``step``), with
    the writer process (the default) and in this process, beside the FC's controller
    update; a real :class:`FlightController` (no sim), 3-frame sim datagrams.

    ``time.thread_time``: this thread's CPU time only, so other load on the machine
    (and, in process, the writer's compression thread) does not count."""
    from fomav.fc.flightlog import FcLog
    from fomav.fc.logmeta import fc_metadata
    from fomav.fc.process import FcOptions, FlightController
    from fomav.scenario.schema import load_scenario

    sc = load_scenario(NOMINAL)
    enc, dec = Encoder(1, 25), Decoder()
    grams = [_sim_datagram(enc, k) for k in range(200)]
    msgs = [dec.feed(g) for g in grams]
    names = ("ControlStack.update", "FcLog, writer process", "FcLog, in process")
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
        meta = fc_metadata(fc.opts, fc.airframe, fc.rate, fc.home)
        for name, process in ((names[1], True), (names[2], False)):
            flog = FcLog.open(tmp / f"fc{r}.mcap", meta, home=fc.home, nominal=None,
                              sim_link=fc.link, gcs=fc.gcs, process=process)
            tap = fc.link.tap
            assert tap is not None
            t0 = time.thread_time()
            for k in range(steps):
                tap("in", grams[k % 200], msgs[k % 200])
                tap("out", act, None)
                flog.step(k * 2000, True, state, ref, cmd, motors, 100.0)
            best[name] = min(best[name], (time.thread_time() - t0) / steps * 1e6)
            flog.close(0)
        fc.link.close()
        fc.gcs.close()
    return best


def _pair_run(tmp: Path, duration: float, log: Path | None) -> dict[str, float]:
    """One lockstep flight of the real pair: wall µs per step (the FC's own count) and the
    CPU seconds of each process (``wait4`` rusage: counts only their own work, so the
    other sessions' load on this machine does not enter)."""
    from fomav.fc.record import load_record
    from fomav.scenario.sitl_runner import Pair, PairConfig

    rec = tmp / "fc.npz"
    pair = Pair(PairConfig(scenario=NOMINAL, duration=duration, echo=False, fc_record=rec,
                           fc_extra=["--quiet"], log=log))
    cpu: dict[str, float] = {}
    try:
        pair.start()
        for ch in pair.children():
            _, _, ru = os.wait4(ch.proc.pid, 0)  # reaps it; Popen then reports 0
            cpu[ch.name] = ru.ru_utime + ru.ru_stime
    finally:
        pair.stop()
    series, _, meta = load_record(rec)
    steps = len(series["t"])
    return {"step_us": meta["summary"]["wall_time"] / steps * 1e6, "steps": steps, **cpu}


def _pair_run_retry(tmp: Path, duration: float, log: Path | None) -> dict[str, float]:
    """:func:`_pair_run`, once more if the pair did not come up (a loaded machine)."""
    from fomav.scenario.sitl_runner import PairError

    try:
        return _pair_run(tmp, duration, log)
    except PairError as exc:
        print(f"  (pair did not start: {exc}; retrying)", flush=True)
        return _pair_run(tmp, duration, log)


def bench_pair(tmp: Path, durations: tuple[float, float] = (2.0, 6.0),
               rounds: int = 5) -> dict[str, dict[str, list[float]]]:
    """The real SITL pair in lockstep (one core each, the default), no log vs the default log,
    in interleaved rounds (order alternating) so drift and other load hit both alike.

    Per round and variant two flights (``durations``): the CPU time per step of each
    process is the difference of the two over the difference in steps (start-up
    cancels); the wall step is the longer flight's."""
    out: dict[str, dict[str, list[float]]] = {
        name: {"step_us": [], "fc_cpu_us": [], "sim_cpu_us": []}
        for name in ("no log", "log (defaults)")}
    for r in range(rounds):
        names = list(out) if r % 2 == 0 else list(reversed(out))
        for name in names:
            log = tmp / f"pair{r}.mcap" if name != "no log" else None
            a, b = (_pair_run_retry(tmp, d, log) for d in durations)
            n = b["steps"] - a["steps"]
            out[name]["step_us"].append(b["step_us"])
            out[name]["fc_cpu_us"].append((b["fc"] - a["fc"]) / n * 1e6)
            out[name]["sim_cpu_us"].append((b["sim"] - a["sim"]) / n * 1e6)
    return out


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        print("the real SITL pair, lockstep 500 Hz, paper-nominal, one core each (the "
              "pair's default; µs per step; medians of 5 interleaved rounds):", flush=True)
        res = bench_pair(tmp)
        med = {name: {k: statistics.median(v) for k, v in d.items()} for name, d in res.items()}
        base = med["no log"]
        for name, d in res.items():
            m = med[name]
            print(f"  {name:16s} wall {m['step_us']:6.1f} {[round(v) for v in d['step_us']]}  "
                  f"CPU fc {m['fc_cpu_us']:6.1f} {[round(v) for v in d['fc_cpu_us']]}  "
                  f"sim {m['sim_cpu_us']:6.1f}", flush=True)
        m = med["log (defaults)"]
        cpu_step = base["fc_cpu_us"] + base["sim_cpu_us"]
        print(f"  overhead: wall {100 * (m['step_us'] / base['step_us'] - 1):+.1f} % of the "
              f"step; FC CPU +{m['fc_cpu_us'] - base['fc_cpu_us']:.1f} µs/step = "
              f"{100 * (m['fc_cpu_us'] - base['fc_cpu_us']) / cpu_step:+.1f} % of the pair's "
              f"CPU per step ({cpu_step:.0f} µs)", flush=True)
        print("the FC's logging in process beside its controller (best of 3, 3000 steps):")
        for name, us in bench_fclog(tmp).items():
            print(f"  {name:24s} {us:6.1f} µs/step", flush=True)
        print("logging cost per 500 Hz control step, in process (best of 3, 5000 steps):")
        for name, (us, size) in bench_in_process(tmp).items():
            print(f"  {name:46s} {us:6.1f} µs/step  {size:5d} B/step "
                  f"({size * 500 * 60 / 1e6:.1f} MB per minute at 500 Hz)")
        for one_core in (False, True):
            where = "both on one core" if one_core else "free placement"
            print(f"lockstep over UDP with a stand-in sim process, {where} "
                  "(µs/step, 3000 steps, 5 rounds interleaved):")
            res = bench_lockstep(tmp, one_core=one_core)
            base = statistics.median(res["no log"])
            for name, vals in res.items():
                med = statistics.median(vals)
                print(f"  {name:26s} median {med:6.1f}  all {[round(v) for v in vals]}  "
                      f"ratio {med / base:5.3f}")


if __name__ == "__main__":
    main()
