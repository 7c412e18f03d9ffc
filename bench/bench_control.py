"""µs per control step: FORITSM, Feng 2014, PID, the mixer and the whole ControlStack.

Each controller runs on a recorded, realistic state sequence (a helix flown by
the stack on the paper's model), so branches and operator memories are those
of flight. Measured side by side in one process; the machine is shared, so
read the ratios, not the absolute numbers.
"""

from __future__ import annotations

import math
import time

from fomav.control import load_controller
from fomav.control.airframe import load_airframe
from fomav.control.base import Reference, VehicleState
from fomav.control.mixer import Mixer
from fomav.control.stack import ControlStack

DT = 0.002
STEPS = 5000


def _helix(t: float) -> Reference:
    w = 0.5
    return Reference(pos=(math.cos(w * t) - 1, math.sin(w * t), 0.2 * t),
                     vel=(-w * math.sin(w * t), w * math.cos(w * t), 0.2),
                     acc=(-w * w * math.cos(w * t), -w * w * math.sin(w * t), 0.0),
                     yaw=0.2 * t, yaw_rate=0.2)


def _record() -> tuple[list[VehicleState], list[Reference]]:
    """States from a closed-loop flight (orchestration: benches may import sim)."""
    from mavshared.frames import body_to_world, euler_to_matrix
    from sim.model import Quadrotor
    from sim.vehicle import load_vehicle

    af, vp = load_airframe(), load_vehicle()
    stack = ControlStack(load_controller("foritsm", af, DT), af, DT)
    q = Quadrotor(vp)
    states, refs = [], []
    for k in range(STEPS):
        f = body_to_world(euler_to_matrix(*q.euler), q.specific_force_body())
        st = VehicleState(t=k * DT, pos=q.pos, vel=q.vel, acc=(f[0], f[1], f[2] - vp.g),
                          euler=q.euler, euler_rate=q.euler_rate)
        ref = _helix(k * DT)
        motors, _ = stack.update(st, ref)
        states.append(st)
        refs.append(ref)
        q.step(0.001, motors, (0.0,) * 6)
        q.step(0.001, motors, (0.0,) * 6)
    return states, refs


def _time(fn, args: list[tuple]) -> float:
    """µs per call over one pass."""
    t0 = time.perf_counter()
    for a in args:
        fn(*a)
    return (time.perf_counter() - t0) / len(args) * 1e6


def main() -> None:
    af = load_airframe()
    states, refs = _record()
    pairs = list(zip(states, refs, strict=True))
    mixer = Mixer(af)
    sat_cmd = [(af.thrust_max, (0.5, -0.5, 0.3))] * 200  # every priority stage runs
    cmds = [(af.hover_thrust * (1 + 0.3 * math.sin(k * 0.01)),
             (0.05 * math.sin(k * 0.02), 0.05 * math.cos(k * 0.03), 0.01 * math.sin(k * 0.05)))
            for k in range(STEPS)]
    cases = {name: load_controller(name, af, DT).update for name in ("foritsm", "feng2014", "pid")}
    cases["mixer"] = mixer.mix
    cases["mixer saturated"] = mixer.mix
    cases["stack (foritsm)"] = ControlStack(load_controller("foritsm", af, DT), af, DT).update
    data = {k: pairs for k in cases}
    data["mixer"], data["mixer saturated"] = cmds, sat_cmd
    rows = dict.fromkeys(cases, math.inf)
    for _ in range(5):  # interleaved rounds, best of each: the machine is shared
        for name, fn in cases.items():
            rows[name] = min(rows[name], _time(fn, data[name]))
    base = rows["pid"]
    print(f"{'step':<18}{'µs':>8}{'x PID':>8}")
    for name, us in rows.items():
        print(f"{name:<18}{us:8.1f}{us / base:8.2f}")
    print(f"FORITSM target < 50 µs: {'met' if rows['foritsm'] < 50 else 'NOT met'}")
