"""Hot-message codec against pymavlink, side by side: pack + parse µs per message.

Also the simulator's per-step work without sockets (sensor fields, framing, two
RK4 substeps) so the lockstep step cost can be split into its parts.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mav

from mavshared import codec

SENSOR = (123456789, 0.01, -0.02, -9.8, 0.001, 0.002, 0.003, 0.21, 0.01, 0.43,
          963.2, 0.0, 488.0, 11.0, 0x1FFF, 0)
TRUTH = (123456789, (0.99, 0.01, 0.02, 0.1), 0.001, 0.002, 0.003, 473977420, 85455940,
         488000, 12, -3, 1, 13, 13, 1, -2, -1000)
GPS = (123456789, 3, 473977420, 85455940, 488000, 30, 40, 13, 12, -3, 1, 27000, 10, 0, 0)
ACT = (123456789, [0.57, 0.58, 0.56, 0.57] + [0.0] * 12, 128, 1)
HB = (2, 12, 129, 0, 4)

CASES = {
    "HIL_SENSOR": (SENSOR, "hil_sensor"),
    "HIL_STATE_QUATERNION": (TRUTH, "hil_state_quaternion"),
    "HIL_GPS": (GPS, "hil_gps"),
    "HIL_ACTUATOR_CONTROLS": (ACT, "hil_actuator_controls"),
    "HEARTBEAT": (HB, "heartbeat"),
}


def per_call_us(fn: Callable[[], object], n: int) -> float:
    """Best of 5 runs of ``n`` calls, µs per call (best: the machine is shared)."""
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e6


def bench_message(name: str, args: tuple, method: str, n: int) -> tuple[float, ...]:
    enc = codec.Encoder(1, 25)
    dec = codec.Decoder()
    ours_pack = getattr(enc, method)
    frame = ours_pack(*args)
    m = mav.MAVLink(None, srcSystem=1, srcComponent=25)
    encode = getattr(m, f"{method}_encode")
    assert encode(*args).pack(m) == frame  # same bytes (seq 0 both)
    parser = mav.MAVLink(None)

    def pymav_pack() -> bytes:
        return encode(*args).pack(m)

    return (
        per_call_us(lambda: ours_pack(*args), n),
        per_call_us(pymav_pack, n),
        per_call_us(lambda: dec.feed(frame), n),
        per_call_us(lambda: parser.parse_buffer(frame), n),
    )


def bench_sim_step(n: int) -> tuple[float, float]:
    """µs per step of the simulator's own work: frames for t_k, then RK4 to t_k+1."""
    from sim.rotors import hover_command
    from sim.server import ServerOptions, SimServer
    from sim.world import load_world

    world = load_world()
    srv = SimServer(world, ServerOptions(bind=("127.0.0.1", 0)))
    motors = [hover_command(world.params)] * 4
    try:
        t0 = time.perf_counter()
        for k in range(n):
            srv._frames(k)
        t1 = time.perf_counter()
        for k in range(n):
            srv._advance(k, motors)
        t2 = time.perf_counter()
    finally:
        srv.close()
    return (t1 - t0) / n * 1e6, (t2 - t1) / n * 1e6


def main() -> None:
    n = 5000
    print(f"{'message':24s} {'pack µs':>17s} {'parse µs':>17s} {'pack+parse':>12s}")
    print(f"{'':24s} {'codec':>8s} {'pymav':>8s} {'codec':>8s} {'pymav':>8s} {'ratio':>12s}")
    for name, (args, method) in CASES.items():
        cp, pp, cd, pd = bench_message(name, args, method, n)
        print(f"{name:24s} {cp:8.2f} {pp:8.2f} {cd:8.2f} {pd:8.2f} "
              f"{(pp + pd) / (cp + cd):10.1f}x")
    frames_us, physics_us = bench_sim_step(4000)
    print(f"sim step without sockets at 500/1000 Hz: frames (sensors, truth, GPS 1 in 50) "
          f"{frames_us:.1f} µs, physics (2 RK4 substeps + record off) {physics_us:.1f} µs")


if __name__ == "__main__":
    main()
