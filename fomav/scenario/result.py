"""The record of one flight, whatever flew it (in-process loop or SITL pair).

Metrics, plots and reports take a :class:`RunResult` only, so both transports
are scored by the same code. One row per control step ``k`` at ``t_k``: the
state the controller saw, the reference, and the command it produced (held
until ``t_{k+1}``). Paper frame (NWU, z up), SI, rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# Column layout of a recorded row, in RunRecorder.add's order: (series name, width).
ROW_LAYOUT = (
    ("t", 1), ("pos", 3), ("vel", 3), ("euler", 3), ("euler_rate", 3), ("ref_pos", 3),
    ("ref_vel", 3), ("ref_yaw", 1), ("att_target", 3), ("thrust", 1), ("torque", 3),
    ("motor_cmd", 4), ("disturbance", 6),
)


@dataclass
class RunResult:
    """Time series of a flight (numpy arrays, one row per control step) plus metadata.

    ``diverged_at`` is the time the run was stopped because the vehicle was lost
    (non-finite state, runaway error or flipped); the series end there.
    """

    t: np.ndarray  # (N,) s
    pos: np.ndarray  # (N, 3) true position
    vel: np.ndarray  # (N, 3)
    euler: np.ndarray  # (N, 3) φ, θ, ψ
    euler_rate: np.ndarray  # (N, 3)
    ref_pos: np.ndarray  # (N, 3)
    ref_vel: np.ndarray  # (N, 3)
    ref_yaw: np.ndarray  # (N,) ψ_d
    att_target: np.ndarray  # (N, 3) outer loop's (φ_d, θ_d, ψ_d)
    thrust: np.ndarray  # (N,) N, as commanded by the controller
    torque: np.ndarray  # (N, 3) N m, as commanded
    motor_cmd: np.ndarray  # (N, 4) in 0..1
    disturbance: np.ndarray  # (N, 6) D_x D_y D_z D_φ D_θ D_ψ applied at t_k
    internals: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    diverged_at: float | None = None

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return float(self.t[1] - self.t[0]) if len(self) > 1 else float("nan")


class RunRecorder:
    """Collects rows as plain tuples during a run (cheap), builds the arrays once at the end."""

    def __init__(self) -> None:
        self.rows: list[tuple] = []
        self.internal_rows: list[tuple[float, ...]] = []
        self.internal_names: list[str] | None = None

    def add(self, t: float, pos, vel, euler, euler_rate, ref, att_target, thrust: float,
            torque, motor_cmd, disturbance, internals: dict[str, float]) -> None:
        """Record control step ``t``; tuples of floats, ``ref`` a control Reference.

        ``internals`` keeps the names of the first step; a step whose names differ
        is looked up by name (missing ones are NaN, new ones dropped).
        """
        self.rows.append((t, *pos, *vel, *euler, *euler_rate, *ref.pos, *ref.vel, ref.yaw,
                          *att_target, thrust, *torque, *motor_cmd, *disturbance))
        names = self.internal_names
        if names is None:
            names = self.internal_names = list(internals)
        if list(internals) == names:
            self.internal_rows.append(tuple(internals.values()))
        else:
            self.internal_rows.append(tuple(internals.get(n, math.nan) for n in names))

    def build(self, meta: dict[str, Any], diverged_at: float | None = None) -> RunResult:
        """The :class:`RunResult` of the recorded rows."""
        width = sum(n for _, n in ROW_LAYOUT)
        n = min(len(self.rows), len(self.internal_rows))  # an interrupted add() keeps neither
        del self.rows[n:], self.internal_rows[n:]
        a = np.asarray(self.rows, dtype=float).reshape(-1, width)
        series: dict[str, np.ndarray] = {}
        col = 0
        for name, n in ROW_LAYOUT:
            series[name] = a[:, col].copy() if n == 1 else a[:, col:col + n].copy()
            col += n
        internals: dict[str, np.ndarray] = {}
        if self.internal_names:
            table = np.asarray(self.internal_rows, dtype=float)
            internals = {n: table[:, i].copy() for i, n in enumerate(self.internal_names)}
        return RunResult(**series, internals=internals, meta=meta, diverged_at=diverged_at)
