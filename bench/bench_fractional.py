"""Per-step cost of the fractional operators, early (t = 1 s) and late (t = 600 s).

The SOE history makes the cost independent of run length; this prints the cost at
t = 1 s and t = 600 s (1 kHz) for 12-channel banks and their ratio (target <= 1.2),
plus the 6-channel and scalar (channels=1) costs, and the cost of the optional
starting corrections (``corrections=m``) side by side with the plain operator, in
the table range (t = 1 s) and on the power tail (t = 600 s), and their one-off build.
Timings are the minimum over blocks of steps (the machine is shared: quote ratios,
not absolute microseconds).
"""

from __future__ import annotations

import copy
import time

import numpy as np

from fomav.fractional import CaputoDerivative, FractionalFilter, FractionalIntegral, operators

DT = 1e-3
BLOCK = 1000
REPEATS = 7


def _makers(channels: int) -> dict:
    orders = np.linspace(0.3, 0.9, channels) if channels > 1 else 0.6
    ts = np.linspace(0.5, 5.0, channels) if channels > 1 else 2.0
    return {
        "CaputoDerivative l1-2": lambda: CaputoDerivative(orders, DT, channels),
        "CaputoDerivative l1": lambda: CaputoDerivative(orders, DT, channels, scheme="l1"),
        "FractionalIntegral": lambda: FractionalIntegral(orders, DT, channels),
        "FractionalFilter": lambda: FractionalFilter(orders, ts, DT, channels),
    }


def _inputs(channels: int, n: int, start: int) -> list:
    t = (start + np.arange(n)) * DT
    if channels == 1:
        return [float(v) for v in np.sin(3.0 * t)]
    phase = np.arange(channels)
    return list(np.sin(3.0 * t[:, None] + phase))


def _advance(op, channels: int, n_steps: int) -> None:
    done = op.steps
    while n_steps > 0:
        k = min(n_steps, 20000)
        for x in _inputs(channels, k, done):
            op.step(x)
        done += k
        n_steps -= k


def _block_us(op, xs: list) -> float:
    step = op.step
    t0 = time.perf_counter()
    for x in xs:
        step(x)
    return (time.perf_counter() - t0) / len(xs) * 1e6


def _cost_us(op, channels: int) -> float:
    """Minimum over REPEATS blocks of the mean per-step time, in microseconds."""
    return min(_block_us(op, _inputs(channels, BLOCK, op.steps)) for _ in range(REPEATS))


def _early_late_us(early, late, channels: int) -> tuple[float, float]:
    """Interleaved blocks (early, late, early, ...) so machine load hits both alike;
    the early operator is restored from a snapshot so each block starts at t = 1 s."""
    snap = copy.deepcopy(early)
    e_best = l_best = float("inf")
    for _ in range(REPEATS):
        op = copy.deepcopy(snap)
        e_best = min(e_best, _block_us(op, _inputs(channels, BLOCK, op.steps)))
        l_best = min(l_best, _block_us(late, _inputs(channels, BLOCK, late.steps)))
    return e_best, l_best


def _corrections() -> None:
    """Plain vs corrected 12-channel banks: blocks of all variants interleaved (so machine
    load hits them alike), at t = 1 s (table range) and t = 600 s (power tail)."""
    orders = np.linspace(0.3, 0.9, 12)
    makers = {
        "CaputoDerivative l1-2": lambda m: CaputoDerivative(orders, DT, 12, corrections=m),
        "FractionalIntegral": lambda m: FractionalIntegral(orders, DT, 12, corrections=m,
                                                           exponent=1.0 - orders),
    }
    build_ms, ops = {}, {}
    for name, make in makers.items():
        for m in (0, 1, 2):
            operators._start_table.cache_clear()
            t0 = time.perf_counter()
            make(m)
            build_ms[name, m] = (time.perf_counter() - t0) * 1e3
            for start in (1000, 600_000):
                op = make(m)
                _advance(op, 12, start)
                ops[name, m, start] = op
    best = dict.fromkeys(ops, float("inf"))
    for _ in range(2 * REPEATS):
        for key, op in ops.items():
            best[key] = min(best[key], _block_us(op, _inputs(12, BLOCK, op.steps)))
    print(f"\nstarting corrections, 12 channels: {'m':>2s} {'t=1s us':>8s} {'x plain':>8s} "
          f"{'t=600s us':>10s} {'x plain':>8s} {'build ms':>9s}")
    for name in makers:
        for m in (0, 1, 2):
            e, late = best[name, m, 1000], best[name, m, 600_000]
            print(f"{name:24s} {m:2d} {e:8.2f} {e / best[name, 0, 1000]:8.2f} {late:10.2f} "
                  f"{late / best[name, 0, 600_000]:8.2f} {build_ms[name, m]:9.1f}")


def main() -> None:
    print(f"dt = {DT} s; cost = min over {REPEATS} blocks of {BLOCK} steps")
    print(f"{'operator':24s} {'ch':>3s} {'K':>4s} {'t=1s us':>9s} {'t=600s us':>10s} {'ratio':>6s}")
    for name, make in _makers(12).items():
        op, late_op = make(), make()
        _advance(op, 12, 1000)
        _advance(late_op, 12, 600_000)
        early, late = _early_late_us(op, late_op, 12)
        ratio = late / early
        flag = "ok" if ratio <= 1.2 else "OVER 1.2"
        print(f"{name:24s} {12:3d} {op.n_exp:4d} {early:9.2f} {late:10.2f} {ratio:6.2f} {flag}")
    for channels in (6, 1):
        for name, make in _makers(channels).items():
            op = make()
            _advance(op, channels, 1000)
            print(f"{name:24s} {channels:3d} {op.n_exp:4d} {_cost_us(op, channels):9.2f}")
    _corrections()


if __name__ == "__main__":
    main()
