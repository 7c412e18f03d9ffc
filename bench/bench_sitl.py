"""The SITL pair's cost, side by side in one run (docs/sitl.md quotes it).

1. The bare floor: a UDP round trip between two Python processes on loopback
   (blocking sockets; on two cores and pinned to one core).
2. The lockstep step (sim + controller + all messages) and the real-time
   factor on the nominal scenario at 250, 500 and 1000 Hz (one core each with
   bounded spins, the default), at 500 Hz also both on one core and without
   the FC's spin, and with the flight log; the whole nominal scenario from the
   pair's start to its end.
3. Real time at 500 Hz: the FC clock's deadline misses and start jitter (without and
   with the flight log, SCHED_FIFO and normal priority, twice, interleaved),
   and the clock's waiting policy alone
   (block then spin, never block, only block) on a stand-in step, interleaved.
4. Where the step goes: the live step built up stage by stage, from the pair's own
   messaging floor (a fixed HIL_SENSOR answered with hover: no sensor models, physics,
   estimator or controller) to the whole pair; a live lockstep flight with the FC in
   this process and its parts timed (the sim a child); then the per-step parts timed
   in process on a recorded flight, each the mean of the fastest 90 % of its samples.
"""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[1]
NOMINAL = REPO / "scenarios" / "paper-nominal.yaml"

ECHO = """
import os, socket, sys
cpu, spin = int(sys.argv[1]), sys.argv[2] == "spin"
if cpu >= 0:
    os.sched_setaffinity(0, {cpu})
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
s.setblocking(not spin)
print(s.getsockname()[1], flush=True)
while True:
    try:
        d, a = s.recvfrom(2048)
    except BlockingIOError:
        continue
    if d == b"quit":
        break
    s.sendto(d, a)
"""


def bare_round_trip(n: int = 5000, one_core: bool = False, spin: bool = False) -> float:
    """µs per UDP round trip with a Python echo process.

    Blocking on both sides (``one_core``: both pinned to one core, else floating), or
    ``spin``: both spinning on non-blocking sockets, one core each — the floor of the
    pair's own placement (its bounded spins).
    """
    cpus = sorted(os.sched_getaffinity(0))
    echo_cpu = cpus[-1] if one_core else (cpus[0] if spin else -1)
    p = subprocess.Popen([sys.executable, "-c", ECHO, str(echo_cpu),
                          "spin" if spin else "block"], stdout=subprocess.PIPE, text=True)
    port = int(p.stdout.readline())  # type: ignore[union-attr]
    old = os.sched_getaffinity(0)
    if one_core or spin:
        os.sched_setaffinity(0, {cpus[-1]})
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setblocking(not spin)
    payload = bytes(150)  # about one HIL_SENSOR + truth datagram

    def once() -> None:
        s.sendto(payload, ("127.0.0.1", port))
        while True:
            try:
                s.recvfrom(2048)
                return
            except BlockingIOError:
                pass

    try:
        for _ in range(200):
            once()
        t0 = time.perf_counter()
        for _ in range(n):
            once()
        return (time.perf_counter() - t0) / n * 1e6
    finally:
        s.sendto(b"quit", ("127.0.0.1", port))
        p.wait(5)
        os.sched_setaffinity(0, old)


def _scenario(tmp: Path, rate: int, duration: float) -> Path:
    tree = yaml.safe_load(NOMINAL.read_text())
    tree["duration"] = duration
    tree["rates"] = {"physics": max(1000, rate), "control": rate}
    tree["vehicle"] = str((NOMINAL.parent / tree["vehicle"]).resolve())
    path = tmp / f"bench-{rate}.yaml"
    path.write_text(yaml.safe_dump(tree))
    return path


def lockstep(rate: int, duration: float, one_core: bool | None, tmp: Path,
             fc_spin_us: float | None = None, log: bool = False) -> dict[str, float]:
    """Step cost (µs) and real-time factor of a lockstep flight of the pair.

    ``one_core``: None the default placement (one core each, bounded spins: FC
    300 µs, sim 200 µs), True both on one core without spinning, False one core
    each; ``fc_spin_us`` overrides the FC's spin; ``log``: with the MCAP flight log
    (``fomav sitl``'s default). ``wall_s``: the pair from its start to its end,
    process start-up included.
    """
    from fomav.fc.record import load_record
    from fomav.scenario.sitl_runner import Pair, PairConfig

    scen = _scenario(tmp, rate, duration)
    extra = ["--quiet"] + ([] if fc_spin_us is None else ["--spin-us", repr(fc_spin_us)])
    cfg = PairConfig(scenario=scen, duration=duration, echo=False, one_core=one_core,
                     fc_record=tmp / "fc.npz", fc_extra=extra,
                     log=tmp / "lockstep.mcap" if log else None)
    pair = Pair(cfg)
    t0 = time.perf_counter()
    try:
        pair.start()
        pair.wait(600)
    finally:
        pair.stop()
    end_to_end = time.perf_counter() - t0
    series, _, meta = load_record(tmp / "fc.npz")
    s = meta["summary"]
    steps = len(series["t"])
    # wall time of the flight itself, from the first to the last control step
    wall = s["wall_time"]
    return {"step_us": wall / steps * 1e6, "rtf": steps / rate / wall,
            "fc_compute_us": float(series["step_us"].mean()), "wall_s": end_to_end,
            "rtf_end_to_end": steps / rate / end_to_end}


def realtime(seconds: float, tmp: Path, log: bool = False, rt_priority: int = 10,
             busy: bool = False) -> dict[str, float]:
    """The FC clock's statistics over a real-time flight at 500 Hz (``fomav sitl``
    defaults: GCS and offboard links on, SCHED_FIFO 10 when permitted; the MCAP
    flight log only with ``log``; ``rt_priority`` 0: normal priority)."""
    from fomav.fc.record import load_record

    scen = _scenario(tmp, 500, seconds)
    rec = tmp / "rt"
    log_args = ["--log", str(tmp / "rt.mcap")] if log else ["--no-log"]
    p = subprocess.run([sys.executable, "-m", "fomav", "sitl", "--scenario", str(scen),
                        "--realtime", "--sim-bind", "127.0.0.1:0", "--record-dir", str(rec),
                        "--gcs-bind", "127.0.0.1:0", "--offboard-bind", "127.0.0.1:0",
                        "--rt-priority", str(rt_priority), *log_args,
                        *(["--rt-busy-wait"] if busy else [])],
                       capture_output=True, text=True, timeout=seconds * 3 + 60)
    if p.returncode != 0:
        print(p.stderr)
    _, _, meta = load_record(rec / "fc.npz")
    clock = dict(meta["summary"]["clock"])
    for line in p.stderr.splitlines():  # the sim's steps without a fresh actuator frame
        if line.startswith("sim: stats "):
            clock["sim_missing"] = json.loads(line[len("sim: stats "):]).get("missing")
    return clock


def clock_policies(seconds: float = 4.0, rounds: int = 2) -> dict[str, dict[str, float]]:
    """The FC's RealtimeClock at 500 Hz on a stand-in step (one FORITSM stack update),
    for three waiting policies, interleaved: block until ``spin`` before the release
    and spin the rest (the FC's default 0.7 ms), spin the whole period (never
    block), block only."""
    from fomav.control import load_controller
    from fomav.control.airframe import load_airframe
    from fomav.control.base import Reference, VehicleState
    from fomav.control.stack import ControlStack
    from fomav.fc.clock import RealtimeClock

    af = load_airframe()
    stack = ControlStack(load_controller("foritsm", af, 0.002), af, 0.002)
    policies = {"block, spin last 0.7 ms": 0.0007, "never block": 1.0, "block only": 0.0}
    out: dict[str, dict[str, float]] = {}
    for _ in range(rounds):
        for name, spin in policies.items():
            clock = RealtimeClock(0.002, spin)
            for k in range(int(seconds * 500)):
                clock.wait(time.sleep)
                stack.update(VehicleState(t=k * 0.002, pos=(0.01, 0.0, 0.0)), Reference())
                clock.done()
            c = clock.summary()
            best = out.get(name)
            if best is None or c["miss_ratio"] < best["miss_ratio"]:
                out[name] = c
    return out


def _fast_mean_us(samples: list[float]) -> float:
    """Mean of the fastest 90 % (µs): drops the samples a shared machine preempted."""
    samples.sort()
    keep = samples[: max(1, int(0.9 * len(samples)))]
    return sum(keep) / len(keep) * 1e6


def parts(n: int = 2000) -> dict[str, float]:
    """µs per step of each part, timed in process on a recorded flight."""
    from bench.bench_control import _record
    from fomav.control import build_controller
    from fomav.control.airframe import load_airframe
    from fomav.control.stack import ControlStack
    from fomav.fc.record import FcRecorder
    from fomav.fc.sources import EstimatedSource, Home
    from fomav.scenario.schema import load_scenario
    from mavshared import codec
    from sim.model import Quadrotor
    from sim.sensors import DEFAULT_SENSORS, Sensors, snapshot
    from sim.sensors import Home as SimHome
    from sim.vehicle import load_vehicle

    sc = load_scenario(NOMINAL)
    af = load_airframe(sc.vehicle)
    params = load_vehicle(sc.vehicle)
    quad = Quadrotor(params, (0.8, 0.2, 0.8))
    sensors = Sensors(DEFAULT_SENSORS, SimHome(), 500, 0, params.g)
    enc, dec = codec.Encoder(1, 25), codec.Decoder()
    fc_enc = codec.Encoder(1, 1)
    stack = ControlStack(build_controller(sc, af, 0.002, None, None), af, 0.002)
    src = EstimatedSource(af.g, Home(47.397742, 8.545594, 488.0), 0.002)
    states, refs = _record()  # a flown helix: the controller's branches as in flight
    rec = FcRecorder()
    hover = [0.5] * 4
    out: dict[str, float] = {}
    clock = time.perf_counter

    def timed(name, fn):
        samples = []
        for k in range(n):
            t0 = clock()
            fn(k)
            samples.append(clock() - t0)
        out[name] = _fast_mean_us(samples)

    def frames(k):
        t = k * 2000
        snap = snapshot(quad)
        d = enc.hil_sensor(*sensors.hil_sensor_fields(k, t, snap))
        d += enc.hil_state_quaternion(*sensors.truth_fields(t, snap))
        d += enc.odometry(*sensors.odometry_fields(t, snap))
        return d

    datagram = frames(0)
    timed("sim: sensor+truth frames", frames)
    timed("sim: 2 RK4 plant steps (1 kHz)", lambda k: (quad.step(0.001, hover, (0.0,) * 6),
                                                       quad.step(0.001, hover, (0.0,) * 6)))
    msgs = dec.feed(datagram)
    timed("fc: decode datagram", lambda k: dec.feed(datagram))
    timed("fc: estimator update", lambda k: src.sensor(msgs[0]._replace(time_usec=k * 2000)))
    results = []
    timed("fc: ControlStack.update (controller+mixer)",
          lambda k: results.append(stack.update(states[k], refs[k])))
    timed("fc: encode HIL_ACTUATOR_CONTROLS",
          lambda k: fc_enc.hil_actuator_controls(k, (0.5,) * 4 + (0.0,) * 12, 129, 1))
    timed("fc: record row (--record)",
          lambda k: rec.add(k * 2000, True, refs[k], states[k], None, results[k][1],
                            results[k][0], 30.0, 0.0))
    return out


# The sim child for decomposition(): stage by stage, what it leaves out of its step.
_STAGED_SIM = """
import os, sys
os.sched_setaffinity(0, {int(sys.argv[1])})
stage = int(sys.argv[2])
import sim.server as ss
from sim.sensors import ALL_BITS
if stage < 2:  # no physics (a subclass: the compiled model's type is immutable)
    class _Still(ss.Quadrotor):
        def step(self, dt, motors, d):
            pass
    ss.Quadrotor = _Still
if stage < 1:  # no sensor models: one fixed HIL_SENSOR, stamped and encoded each step
    ss.snapshot = lambda model: None
    ss.SimServer._sensor_frames = lambda self, k, snap: self.enc.hil_sensor(
        k * self.period_us, 0.0, 0.0, -9.81, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4, 955.0, 0.0,
        488.0, 15.0, ALL_BITS, 0)
from sim.cli import main
sys.exit(main(sys.argv[3:]))
"""

STAGES = (
    "messages only (sim: a fixed HIL_SENSOR; FC: decode, answer hover)",
    "+ the sim's sensor models and truth datagram",
    "+ the sim's physics (2 RK4 steps)",
    "+ the FC's estimator",
    "+ the FC's commander, FORITSM and mixer (the pair)",
)


def _stage_fc(fc: Any, stage: int) -> list[float]:
    """Leave out of ``fc`` what :data:`STAGES` ``stage`` does not have; returns the list
    the sensor frames' arrival times go into."""
    arrivals: list[float] = []
    on_sensor, clk = fc._on_sensor, time.perf_counter

    def timed_sensor(m: object) -> None:
        arrivals.append(clk())
        on_sensor(m)

    fc._on_sensor = timed_sensor
    if stage < 3:
        fc._consume_sensor = lambda m: None
    if stage < 4:
        hover = list(fc._hover)
        fc._control = lambda time_usec, lateness_us=0.0: fc._actuators(time_usec, hover, True)
    return arrivals


def decomposition(seconds: float = 4.0) -> list[tuple[str, float]]:
    """The live lockstep step built up stage by stage (:data:`STAGES`), 500 Hz, the
    pair's placement (one core each, its bounded spins): p50 µs between the sensor
    frames the FC receives. The first stage is the pair's own messaging floor: the
    loop, a HIL_SENSOR encoded and decoded, a HIL_ACTUATOR_CONTROLS encoded and
    decoded, two sends, two spinning receives, and nothing else.
    """
    import numpy as np

    from fomav.fc.process import FcOptions, FlightController
    from fomav.scenario.schema import load_scenario
    from fomav.scenario.sitl_runner import FC_SPIN_US, _sim_endpoint

    cpus = sorted(os.sched_getaffinity(0))
    old = os.sched_getaffinity(0)
    out = []
    for stage, name in enumerate(STAGES):
        host, port = _sim_endpoint("127.0.0.1:0")
        sim = subprocess.Popen(
            [sys.executable, "-c", _STAGED_SIM, str(cpus[0]), str(stage), "--bind",
             f"{host}:{port}", "--quiet", "--scenario", str(NOMINAL), "--duration",
             repr(seconds), *(["--no-truth"] if stage == 0 else [])], cwd=REPO)
        os.sched_setaffinity(0, {cpus[-1]})
        try:
            fc = FlightController(FcOptions(sim=(host, port), scenario=load_scenario(NOMINAL),
                                            quiet=True, spin_us=FC_SPIN_US, duration=seconds))
            arrivals = _stage_fc(fc, stage)
            fc.run()
        except BaseException:
            sim.kill()  # the bench's own error, not a wait for a sim nobody answers
            raise
        finally:
            os.sched_setaffinity(0, old)
            sim.wait(30)
        out.append((name, float(np.median(np.diff(arrivals[50:]))) * 1e6))
    return out


def timeline(seconds: float = 8.0) -> dict[str, tuple[float, float]]:
    """Where a live lockstep step goes, 500 Hz, the default placement: the sim a child
    process on one core, the FC in this process on the other with its parts timed.

    Returns ``{part: (p50 µs, mean µs)}``: the FC from the sensor datagram to the
    control step, the step to the actuator send, the post-send work (FORITSM's
    memory update, record), the FC's wait, and the sim's turnaround (send to the
    next sensor datagram: integration, sensors, two loopback hops).
    """
    import numpy as np

    from fomav.fc.process import FcOptions, FlightController
    from fomav.scenario.schema import load_scenario
    from fomav.scenario.sitl_runner import FC_SPIN_US, _sim_endpoint

    cpus = sorted(os.sched_getaffinity(0))
    host, port = _sim_endpoint("127.0.0.1:0")
    sim = subprocess.Popen([sys.executable, "-m", "sim", "--bind", f"{host}:{port}", "--quiet",
                            "--scenario", str(NOMINAL), "--duration", repr(seconds)],
                           preexec_fn=lambda: os.sched_setaffinity(0, {cpus[0]}))
    old = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {cpus[-1]})
    try:
        fc = FlightController(FcOptions(sim=(host, port), scenario=load_scenario(NOMINAL),
                                        quiet=True, spin_us=FC_SPIN_US, duration=seconds))
        clk = time.perf_counter
        t: dict[str, list[float]] = {"recv": [], "start": [], "sent": [], "end": []}
        receive, actuators, control = fc.link.receive, fc._actuators, fc._control

        def timed_receive(timeout: float) -> list:
            out = receive(timeout)
            if out:
                t["recv"].append(clk())
            return out

        def timed_actuators(*a: object) -> None:
            actuators(*a)
            t["sent"].append(clk())

        def timed_control(*a: object, **k: object) -> None:
            t["start"].append(clk())
            control(*a, **k)
            t["end"].append(clk())

        fc.link.receive, fc._actuators, fc._control = (  # type: ignore[method-assign]
            timed_receive, timed_actuators, timed_control)
        fc.run()
    finally:
        os.sched_setaffinity(0, old)
        sim.wait(30)
    r, c0, s, e = (np.array(t[k]) for k in ("recv", "start", "sent", "end"))
    n = min(len(c0), len(s), len(e)) - 1
    rk = r[np.searchsorted(r, c0[:n]) - 1]  # the datagram each step started from
    parts = {"FC: sensor datagram -> control step (dispatch, estimator)": c0[:n] - rk,
             "FC: control step -> actuators sent (commander, FORITSM, mixer)": s[:n] - c0[:n],
             "FC: after the send (FORITSM memory, telemetry, record)": e[:n] - s[:n],
             "FC: waiting for the sim": rk[1:] - e[: n - 1],
             "sim: actuators sent -> next sensors in (physics, sensors, 2 hops)":
                 rk[1:] - s[: n - 1],
             "the lockstep step": np.diff(rk)}
    return {k: (float(np.median(v)) * 1e6, float(np.mean(v)) * 1e6) for k, v in parts.items()}


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="bench-sitl-") as d:
        tmp = Path(d)
        floor2 = bare_round_trip(one_core=False)
        floor1 = bare_round_trip(one_core=True)
        spin = bare_round_trip(20000, spin=True)
        print(f"bare UDP round trip, 2 Python processes: two cores {floor2:7.1f} us, "
              f"one core {floor1:7.1f} us (blocking); one core each, spinning {spin:5.1f} us")
        rows = []
        for rate in (250, 500, 1000):
            rows.append((rate, "one core each, spins", lockstep(rate, 8.0, None, tmp)))
        rows.append((500, "both on one core", lockstep(500, 8.0, True, tmp)))
        rows.append((500, "one core each, no FC spin", lockstep(500, 8.0, False, tmp, 0.0)))
        rows.append((500, "one core each, flight log", lockstep(500, 8.0, None, tmp, log=True)))
        floor = min(floor1, floor2, spin)
        print("lockstep, nominal scenario 8 s, estimator on (pair defaults):")
        for rate, where, r in rows:
            print(f"  {rate:5d} Hz {where:26s}: step {r['step_us']:6.1f} us "
                  f"({r['step_us'] / floor:4.1f}x the bare round trip), FC compute "
                  f"{r['fc_compute_us']:6.1f} us, {r['rtf']:5.1f}x real time stepping, "
                  f"{r['rtf_end_to_end']:5.1f}x with start-up ({r['wall_s']:.2f} s)")
        for _ in range(2):
            r = lockstep(500, 8 * math.pi, None, tmp)  # the whole paper-nominal.yaml
            print(f"  nominal scenario, whole 25.1 s at 500 Hz: pair {r['wall_s']:.2f} s from "
                  f"start to end = {r['rtf_end_to_end']:.1f}x real time ({r['rtf']:.1f}x "
                  f"stepping, step {r['step_us']:.0f} us)")
        for _ in range(2):  # interleaved: a shared machine's load moves between runs
            for log, prio, busy in ((False, 10, False), (True, 10, False), (True, 0, False),
                                    (True, 10, True)):
                c = realtime(10.0, tmp, log, prio, busy)
                print(f"real time 500 Hz, 10 s, {'flight log' if log else 'no log    '}, "
                      f"{c.get('scheduling', '?')[:15]:15s}{', busy-wait' if busy else '':11s}: "
                      f"{int(c['misses'])} deadline misses in {int(c['steps'])} periods "
                      f"({100 * c['miss_ratio']:.2f} %), start jitter p50 "
                      f"{c['jitter_p50_us']:.0f} us, p99 {c['jitter_p99_us']:.0f} us, "
                      f"p99.9 {c['jitter_p999_us']:.0f} us, sim steps without a fresh "
                      f"answer {c.get('sim_missing')}")
        print("real-time clock alone, 500 Hz, stand-in step, waiting policies interleaved:")
        for name, c in clock_policies().items():
            print(f"  {name:24s}: misses {100 * c['miss_ratio']:5.2f} %, start jitter "
                  f"p50 {c['jitter_p50_us']:5.0f} us, p99 {c['jitter_p99_us']:6.0f} us, "
                  f"p99.9 {c['jitter_p999_us']:6.0f} us")
        print("the live lockstep step built up stage by stage, 500 Hz (p50 µs, x the "
              "spinning round trip):")
        for name, us in decomposition():
            print(f"  {name:68s} {us:6.1f} ({us / spin:4.1f}x)")
        print("where a live lockstep step goes, 500 Hz (µs, p50 / mean):")
        for name, (p50, mean) in timeline().items():
            print(f"  {name:68s} {p50:6.1f} / {mean:6.1f}")
        print("where a 500 Hz step goes (in process, µs, mean of the fastest 90 %):")
        for name, us in parts().items():
            print(f"  {name:45s} {us:7.1f}")
        print(f"load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
