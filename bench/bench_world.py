"""Cost of the world's per-physics-step hook, ``DisturbanceSet.apply`` (sim/disturbances.py).

Side by side in one run: the paper's scenario-2 list (12 sinusoid entries),
the same plus a Dryden turbulence field, plus a band-limited noise entry, plus
vehicle changes (payload drop, motor at 70 %), and the plant step itself for
scale; and the sensor-fault hook on HIL_SENSOR fields. Times are over a
moving clock (1 ms steps), so the stochastic processes make their chunks as a
run does.
"""

from __future__ import annotations

import time

from sim.disturbances import parse_disturbances
from sim.faults import SensorFaults, parse_faults
from sim.model import Quadrotor
from sim.rotors import hover_command
from sim.vehicle import load_vehicle

P = load_vehicle()


def _paper2() -> list[dict]:
    def pair(axis, start, end, a, w, b, v):
        return {"type": "sinusoids", "axis": axis, "start": start, "end": end,
                "terms": [{"amp": a, "freq": w}, {"amp": b, "freq": v, "fn": "cos"}]}

    return [pair("x", 0, "pi", 1, 4, 1, 4), pair("x", "pi", 80, 1.3, 4, 1.3, 4),
            pair("y", 0, "5/7*pi", 1, 5, 1, 5), pair("y", "5/7*pi", 80, 1.1, 5, 1.4, 5),
            pair("z", 0, "2*pi", 1, 5, 1, 5), pair("z", "2*pi", 80, 2, 4, 2, 5),
            pair("phi", 0, "2*pi", 1.3, 5, 1.3, 5), pair("phi", "2*pi", "8*pi", 4, 5, 4, 5),
            pair("theta", 0, "2*pi", 1.3, 5, 1.3, 5), pair("theta", "2*pi", "8*pi", 4, 5, 4, 5),
            pair("psi", 0, "2*pi", 1, 4, 1, 5), pair("psi", "2*pi", "8*pi", 5, 4, 5, 5)]


def per_step_us(entries: list[dict], n: int = 20_000, repeats: int = 3) -> float:
    """Best µs per ``apply`` over ``repeats`` runs of ``n`` 1 ms steps (fresh set each run)."""
    best = float("inf")
    for _ in range(repeats):
        ds = parse_disturbances(entries, "bench", P, seed=1)
        quad = Quadrotor(P)
        apply = ds.apply
        t0 = time.perf_counter()
        for k in range(n):
            apply(quad, k * 1e-3)
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    return best


def main() -> None:
    paper = _paper2()
    dryden = [{"type": "dryden", "intensity": "moderate", "altitude": 5, "from": 270}]
    noise = [{"type": "noise", "axis": "z", "sigma": 0.3, "bandwidth": 5}]
    events = [{"type": "payload_drop", "start": 5, "mass": 0.1},
              {"type": "motor", "start": 8, "motor": 0, "efficiency": 0.7}]
    rows = [("paper scenario 2 (12 entries)", paper),
            ("+ dryden", paper + dryden),
            ("+ dryden + noise", paper + dryden + noise),
            ("+ dryden + noise + payload/motor", paper + dryden + noise + events),
            ("dryden alone", dryden)]
    base = None
    for name, entries in rows:
        us = per_step_us(entries)
        base = base or us
        print(f"DisturbanceSet.apply, {name:34s} {us:6.2f} µs/step  ({us / base:4.2f}x)")
    quad = Quadrotor(P)
    u = [hover_command(P)] * 4
    t0 = time.perf_counter()
    for _ in range(20_000):
        quad.step(1e-3, u, (0.0,) * 6)
    print(f"Quadrotor.step (for scale)                          "
          f"{(time.perf_counter() - t0) / 20_000 * 1e6:6.2f} µs/step")
    sf = SensorFaults(parse_faults([{"type": "bias", "sensor": "gyro", "value": 0.1},
                                    {"type": "gps_loss", "start": 100}], "bench"), 0, None, 488.0)
    fields = (0, 0.0, 0.0, -9.8, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4, 955.0, 0.0, 500.0, 11.0, 8191, 0)
    t0 = time.perf_counter()
    for k in range(20_000):
        sf.hil_sensor(fields, k * 2e-3)
    print(f"SensorFaults.hil_sensor, gyro bias active             "
          f"{(time.perf_counter() - t0) / 20_000 * 1e6:6.2f} µs/frame")
