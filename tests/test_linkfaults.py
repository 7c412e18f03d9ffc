"""Sim-link faults (sim/linkfaults.py): decisions, then loss and latency on a real sim process."""

from __future__ import annotations

import time

import numpy as np
import pytest
import yaml
from test_sim_process import Controller, SimProcess, controller, start_sim  # noqa: F401

from sim.errors import SimConfigError
from sim.linkfaults import LinkFaultModel, parse_link_faults
from sim.world import load_world


def _model(entries, seed=0):
    return LinkFaultModel(parse_link_faults(entries, "l.yaml"), seed)


def test_decisions_loss_burst_latency_duplicate_and_seed():
    n = 20_000
    m = _model([{"type": "loss", "link": "sim", "probability": 0.1, "start": 1, "end": 2}])
    assert all(m.decide("out", 0.5) == [0.0] for _ in range(100))  # outside the window
    lost = sum(not m.decide("out", 1.5) for _ in range(n))
    assert abs(lost / n - 0.1) < 4 * (0.1 * 0.9 / n) ** 0.5
    assert m.decide("in", 1.5) == [0.0]  # direction out only
    b = _model([{"type": "burst", "link": "sim", "probability": 0.01, "length": 8}])
    fate = [not b.decide("out", 0.0) for _ in range(n)]
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, fate, 0])))[::2]
    assert 6.0 < runs.mean() < 10.0  # geometric, mean 8 (≈ 160 bursts)
    lat = _model([{"type": "latency", "link": "sim", "direction": "both", "delay": 0.02,
                   "jitter": 0.01}])
    delays = np.array([lat.decide("in", 0.0)[0] for _ in range(2000)])
    assert delays.min() >= 0.02 and delays.max() <= 0.03 and abs(delays.mean() - 0.025) < 1e-3
    dup = _model([{"type": "duplicate", "link": "sim", "probability": 0.5, "gap": 0.004}])
    copies = [dup.decide("out", 0.0) for _ in range(2000)]
    assert {len(c) for c in copies} == {1, 2} and all(c[-1] == 0.004 for c in copies if len(c) > 1)
    again = [_model([{"type": "loss", "link": "sim", "probability": 0.5}], seed=s)
             for s in (1, 1, 2)]
    runs3 = [[bool(x.decide("out", 0.0)) for _ in range(200)] for x in again]
    assert runs3[0] == runs3[1] != runs3[2]


def test_gcs_entries_are_validated_and_passed_on(tmp_path):
    scn = tmp_path / "s.yaml"
    scn.write_text(yaml.safe_dump({"link_faults": [
        {"type": "loss", "link": "gcs", "probability": 0.2, "direction": "both"},
        {"type": "latency", "link": "sim", "delay": 0.01}]}))
    w = load_world(scn)
    assert [f.kind for f in w.gcs_link_faults] == ["loss"]
    assert [f.kind for f in w.link_faults] == ["latency"]
    assert w.sitl_only == ["link_faults"]


@pytest.mark.parametrize(("entry", "message"), [
    ({"type": "loss", "probability": 0.1}, "link_faults[0].link: missing (expected one of sim"),
    ({"type": "loss", "link": "radio", "probability": 0.1}, "link: must be one of sim, gcs"),
    ({"type": "loss", "link": "sim", "probability": 1.5}, "probability: must be in [0, 1]"),
    ({"type": "loss", "link": "sim", "probability": 0.1, "direction": "up"},
     "direction: must be one of out, in, both"),
    ({"type": "latency", "link": "sim"}, "link_faults[0].delay: missing"),
    ({"type": "latency", "link": "sim", "delay": -0.1}, "delay: must be >= 0 s"),
    ({"type": "burst", "link": "sim", "probability": 0.1, "length": 0.5}, "length: must be >= 1"),
    ({"type": "reorder", "link": "sim", "probability": 0.1, "gap": 0}, "gap: must be > 0 s"),
    ({"type": "jam", "link": "sim"}, "link_faults[0].type: must be one of loss, burst"),
    ({"type": "loss", "link": "sim", "probability": 0.1, "delay": 1}, "delay: unknown key"),
])
def test_bad_link_fault_entries(tmp_path, entry, message):
    scn = tmp_path / "bad.yaml"
    scn.write_text(yaml.safe_dump({"link_faults": [entry]}))
    with pytest.raises(SimConfigError) as err:
        load_world(scn)
    text = str(err.value)
    assert text.startswith(f"{scn}: link_faults[0]") and message in text and "\n" not in text


# --- lockstep on a real process: counted in sensor steps, deterministic --------------------------

def _cmd(stamp_us: int) -> float:
    """A command that names the sensor frame it answers."""
    return 0.55 + ((stamp_us // 2000) % 50) * 1e-3


def _lockstep_run(start_sim, controller, tmp_path, faults, name):  # noqa: F811
    scn = tmp_path / f"{name}.yaml"
    scn.write_text(yaml.safe_dump({"seed": 11, "link_faults": faults}))
    rec = tmp_path / f"{name}.npz"
    sim = start_sim("--scenario", str(scn), "--duration", "1.0", "--ideal-sensors",
                    "--record", str(rec))
    c = controller(sim.port)
    c.hello()
    c.fly(lambda s, _l: [_cmd(s.time_usec)] * 4, sim=sim)
    assert sim.wait() == 0
    r = np.load(rec)
    stamps = sorted({m.time_usec for m in c.of_type("HIL_SENSOR")})
    return r["motor_cmd"][:, 0], stamps, sim.stats()


@pytest.mark.sitl
def test_lockstep_latency_delays_the_loop_by_whole_steps(start_sim, controller,  # noqa: F811
                                                         tmp_path):
    """10 ms at 500 Hz = 5 steps: inside the window the command applied at step k answers
    the frame of t_{k-5}; the first 5 steps hold the last command; then it catches up."""
    faults = [{"type": "latency", "link": "sim", "delay": 0.01, "start": 0.2, "end": 0.6}]
    applied, stamps, stats = _lockstep_run(start_sim, controller, tmp_path, faults, "lat")
    assert len(applied) == 500
    cmd = np.array([np.float32(_cmd(2000 * k)) for k in range(500)])
    k = np.arange(500)
    normal = (k < 100) | (k >= 300)
    assert np.array_equal(applied[normal], cmd[normal])
    assert np.all(applied[100:105] == cmd[99])  # nothing delivered yet: held
    assert np.array_equal(applied[105:300], cmd[100:295])  # the frame of t_{k-5}
    assert stamps == [2000 * k for k in range(500)]  # every frame arrives, late or not
    assert stats["link_faults"]["out_delayed"] == 200


@pytest.mark.sitl
def test_lockstep_loss_and_inbound_latency_are_deterministic(start_sim, controller,  # noqa: F811
                                                             tmp_path):
    faults = [{"type": "loss", "link": "sim", "probability": 0.3, "start": 0.1, "end": 0.9},
              {"type": "latency", "link": "sim", "direction": "in", "delay": 0.004,
               "start": 0.1, "end": 0.9}]
    a, stamps, stats = _lockstep_run(start_sim, controller, tmp_path, faults, "a")
    b, stamps_b, _ = _lockstep_run(start_sim, controller, tmp_path, faults, "b")
    assert np.array_equal(a, b) and stamps == stamps_b  # same seed, same flight
    window = range(50, 450)
    missing = [k for k in window if 2000 * k not in set(stamps)]
    rate = len(missing) / len(window)
    print(f"\nlockstep loss: {rate:.3f} of 400 frames (p = 0.3)")
    assert abs(rate - 0.3) < 4 * (0.3 * 0.7 / 400) ** 0.5
    assert stats["link_faults"]["out_lost"] == len(missing)
    # The answer to frame j is applied 2 steps later (4 ms); a lost frame gets no answer.
    cmd = {k: np.float32(_cmd(2000 * k)) for k in range(500)}
    got = set(stamps)
    for k in range(60, 440):
        answered = [i for i in range(k + 1) if 2000 * i in got and
                    (i + (2 if 50 <= i < 450 else 0)) <= k]
        assert a[k] == cmd[max(answered)], k


# --- real time on a real process: wall-clock latency and loss ------------------------------------

@pytest.mark.sitl
@pytest.mark.realtime
def test_realtime_latency_and_loss_measured_over_udp(start_sim, controller, tmp_path):  # noqa: F811
    scn = tmp_path / "rt.yaml"
    scn.write_text(yaml.safe_dump({"seed": 5, "link_faults": [
        {"type": "latency", "link": "sim", "delay": 0.03, "jitter": 0.01, "start": 0.6,
         "end": 1.4},
        {"type": "loss", "link": "sim", "probability": 0.25, "start": 0.6, "end": 1.4},
        {"type": "loss", "link": "sim", "direction": "in", "probability": 0.5, "start": 0.6,
         "end": 1.4}]}))
    sim = start_sim("--scenario", str(scn), "--duration", "2.0", "--realtime", "--rate", "250",
                    "--ideal-sensors")
    c = controller(sim.port)
    c.hello()
    arrivals: dict[int, float] = {}
    end = time.monotonic() + 10.0
    while sim.proc.poll() is None and time.monotonic() < end:
        for m in c.recv(0.2):
            if m.get_type() == "HIL_SENSOR" and m.time_usec not in arrivals:
                arrivals[m.time_usec] = time.monotonic()
                c.answer(m.time_usec, [0.58] * 4, flags=0)
    assert sim.wait() == 0
    stats = sim.stats()
    t = np.array(sorted(arrivals)) / 1e6
    offset = np.array([arrivals[k] for k in sorted(arrivals)]) - t  # wall minus sim time
    base = np.median(offset[(t > 0.1) & (t < 0.55)])
    inside = offset[(t >= 0.62) & (t < 1.38)] - base
    after = offset[t > 1.5] - base
    expected = round(0.76 * 250)
    rate = 1.0 - inside.size / expected
    print(f"\nreal time: added delay median {np.median(inside) * 1e3:.1f} ms "
          f"(p10 {np.percentile(inside, 10) * 1e3:.1f}, p90 {np.percentile(inside, 90) * 1e3:.1f};"
          f" 30-40 ms asked), loss {rate:.3f} (0.25 asked), after the window "
          f"{np.median(after) * 1e3:.1f} ms")
    assert 0.029 < np.median(inside) < 0.042
    assert np.percentile(inside, 10) > 0.027 and np.percentile(inside, 90) < 0.055
    assert abs(np.median(after)) < 0.005
    assert abs(rate - 0.25) < 4 * (0.25 * 0.75 / expected) ** 0.5
    lf = stats["link_faults"]
    assert lf["out_lost"] > 0 and lf["out_delayed"] > 0
    # Inbound: half of the answers sent inside the window never reach the simulator.
    answered_inside = inside.size
    assert 0.3 < lf["in_lost"] / answered_inside < 0.7, (lf, answered_inside)
    assert stats["missing"] > 0.3 * answered_inside


# --- the whole SITL pair in lockstep: the flight controller reaches its last step -------------

PAIR_SCENARIO = """
name: faulty-link
duration: 2
seed: 2
vehicle: {vehicle}
initial_state: {{position: [0, 0, 1]}}
reference: {{type: hover, position: [0, 0, 1]}}
controller: {{name: pid}}
disturbances:
  - {{type: dryden, intensity: light, altitude: 5, from: 270}}
  - {{type: motor, motor: 0, efficiency: 0.85, start: 1.0}}
sensors:
  faults:
    - {{type: gps_loss, start: 0.8, end: 1.3}}
link_faults:
  - {{type: latency, link: sim, delay: 0.01, start: 0.5, end: 1.5}}
  - {{type: loss, link: sim, probability: 0.1, start: 0.5}}
  - {{type: loss, link: sim, direction: in, probability: 0.05, start: 0.5}}
  - {{type: loss, link: gcs, probability: 0.1}}
"""


@pytest.mark.sitl
def test_sitl_pair_flies_a_faulty_link_in_lockstep_to_the_end(tmp_path):
    from fomav.scenario.schema import load_scenario
    from fomav.scenario.sitl_runner import run_sitl
    from sim.vehicle import DEFAULT_VEHICLE

    path = tmp_path / "faulty.yaml"
    path.write_text(PAIR_SCENARIO.format(vehicle=DEFAULT_VEHICLE))
    r = run_sitl(load_scenario(path), timeout=120)
    fc = r.meta["fc"]
    print(f"\npair: {len(r)} joined steps, FC steps {fc['steps']}, stop {fc['stop']}, "
          f"max |z - 1| {np.abs(r.pos[:, 2] - 1).max():.3f} m")
    assert fc["stop"] == "duration" and r.diverged_at is None
    assert r.t[-1] == pytest.approx(2.0 - 0.002, abs=0.011)  # the last steps are covered
    lost = 750 * 0.1  # frames after 0.5 s
    assert 1000 - 4 * lost < fc["steps"] < 1000 - lost / 4
    assert np.abs(r.pos[:, 2] - 1.0).max() < 0.5
