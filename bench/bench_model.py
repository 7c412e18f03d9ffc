"""Cost of one plant step (sim/model.py) and of what the loop calls beside it.

Prints µs per call (best of 5 repeats) and, side by side in the same run, the
ratio against a straightforward numpy RK4 of the same 16-state system (eq. 49
plus the motor lag as an ODE), the variant the architecture study measured.
Target: one plant step ~15-20 µs so that the in-process loop (controller
included) runs ≥ 15x real time at 1 kHz.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from sim.disturbances import parse_disturbances
from sim.model import Quadrotor
from sim.rotors import allocation_matrix, command_to_omega, hover_command
from sim.vehicle import VehicleParams, load_vehicle


def best_us(fn: Callable[[], object], n: int, repeats: int = 5) -> float:
    """Best mean µs per call over ``repeats`` runs of ``n`` calls (noisy shared machine)."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    return best


def numpy_rk4(p: VehicleParams) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """A plain numpy RK4 step of eq. (49) + lag (16 states), for comparison only."""
    m = allocation_matrix(p)
    spin = np.array([r.spin for r in p.rotors], dtype=float)
    j = np.array([p.Jxx, p.Jyy, p.Jzz])
    kr = np.array(p.drag_rot) / j
    kt = np.array(p.drag_xyz) / p.mass

    def rhs(s: np.ndarray, wc: np.ndarray, d: np.ndarray) -> np.ndarray:
        v, eta, deta, w = s[3:6], s[6:9], s[9:12], s[12:16]
        wrench = m @ (w * w)
        om = -spin @ w
        cf, ct, cs = np.cos(eta)
        sf, st, ss = np.sin(eta)
        r3 = np.array([cf * st * cs + sf * ss, cf * st * ss - sf * cs, cf * ct])
        acc = r3 * wrench[0] / p.mass - kt * v + d[:3]
        acc[2] -= p.g
        df, dt, dp = deta
        gyro = np.array([dt * dp * (p.Jyy - p.Jzz) - p.Irr * om * dt,
                         df * dp * (p.Jzz - p.Jxx) + p.Irr * om * df,
                         df * dt * (p.Jxx - p.Jyy)]) / j
        ang = gyro - kr * deta * np.abs(deta) + wrench[1:] / j + d[3:]
        return np.concatenate([v, acc, deta, ang, (wc - w) / p.time_constant])

    def step(s: np.ndarray, wc: np.ndarray, d: np.ndarray, h: float = 1e-3) -> np.ndarray:
        k1 = rhs(s, wc, d)
        k2 = rhs(s + 0.5 * h * k1, wc, d)
        k3 = rhs(s + 0.5 * h * k2, wc, d)
        k4 = rhs(s + h * k3, wc, d)
        return s + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    return step


def main() -> None:
    p = load_vehicle()
    n = 20000
    paper2 = [  # two windows per axis, two terms each: the shape of eqs. (101)-(102)
        {"type": "sinusoids", "axis": axis, "start": start, "end": end,
         "terms": [{"amp": 1.3, "freq": 5}, {"amp": 1.3, "freq": 5, "fn": "cos"}]}
        for axis in ("x", "y", "z", "phi", "theta", "psi")
        for start, end in ((0, "2*pi"), ("2*pi", "8*pi"))
    ]
    dist = parse_disturbances(paper2, "bench")
    q = Quadrotor(p, euler=(0.05, -0.03, 0.2), euler_rate=(0.1, -0.1, 0.05))
    u = [hover_command(p) + 0.01 * (i - 1.5) for i in range(4)]
    d = dist.value(1.0)

    model_us = best_us(lambda: q.step(1e-3, u, d), n)
    tick = [0.0]

    def dist_call() -> None:
        tick[0] = (tick[0] + 1e-3) % 25.0  # stay inside the windows [0, 8π)
        dist.value(tick[0])

    dist_us = best_us(dist_call, n)
    sensors_us = best_us(lambda: (q.specific_force_body(), q.body_rates(), q.accel()), n)

    np_step = numpy_rk4(p)
    s = np.array([*q.state, *q.rotor_speeds])
    wc = np.array([command_to_omega(v, p) for v in u])
    dn = np.array(d)
    numpy_us = best_us(lambda: np_step(s, wc, dn), n // 4)

    print(f"Quadrotor.step (RK4 1 ms, exact lag, plain floats)   {model_us:7.2f} µs/step")
    print(f"numpy 16-state RK4 (same equations)                  {numpy_us:7.2f} µs/step  "
          f"ratio {numpy_us / model_us:.1f}x slower")
    print(f"DisturbanceSet.value, 12 entries (6 active) x 2 terms {dist_us:7.2f} µs/call")
    print(f"specific_force_body + body_rates + accel             {sensors_us:7.2f} µs/call")
    total = model_us + dist_us
    print(f"plant + disturbances per 1 ms step: {total:.1f} µs -> "
          f"{1000.0 / total:.0f}x real time for the plant alone")


if __name__ == "__main__":
    main()
