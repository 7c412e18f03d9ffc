"""The FC-side record of a flight (``fomav fc --record PATH.npz``).

One row per control step: sensor time, reference, the state the controller
was given, ground truth when the sim sent it, the command, the motor
commands, the controller's internals and loop timing. Rows go into one flat
``array('d')`` during the run, and so do the internals (cheap, and invisible
to the cyclic GC: row tuples and lists of floats made every collection walk
each float, 0.25-0.8 ms per young collection and 7-10 ms per generation-1
collection in the real-time loop); numpy arrays are built once at exit.
"""

from __future__ import annotations

import json
from array import array
from pathlib import Path
from typing import Any

import numpy as np

from fomav.control.base import Command, Reference, VehicleState

NAN3 = (float("nan"),) * 3
# (series name, width), in row order
COLUMNS = (
    ("time_usec", 1), ("t", 1), ("armed", 1),
    ("ref_pos", 3), ("ref_vel", 3), ("ref_acc", 3), ("ref_yaw", 1), ("ref_yaw_rate", 1),
    ("est_pos", 3), ("est_vel", 3), ("est_acc", 3), ("est_euler", 3), ("est_euler_rate", 3),
    ("truth_pos", 3), ("truth_vel", 3), ("truth_euler", 3),
    ("thrust", 1), ("torque", 3), ("att_target", 3), ("motor_cmd", 4),
    ("step_us", 1), ("lateness_us", 1),
)

_WIDTH = sum(w for _, w in COLUMNS)
_TRUTH_AT = sum(w for _, w in COLUMNS[: [n for n, _ in COLUMNS].index("truth_pos")])


class FcRecorder:
    """Collects rows; :meth:`save` writes the ``.npz``."""

    def __init__(self) -> None:
        self.rows = array("d")  # row after row, COLUMNS order
        self.n = 0
        self.internals: dict[str, array] = {}  # name -> one value per row (NaN: absent)

    def add(self, time_usec: int, armed: bool, ref: Reference, s: VehicleState,
            truth: tuple[Any, Any, Any] | None, cmd: Command | None, motors: list[float],
            step_us: float, lateness_us: float) -> None:
        tp, tv, te = truth if truth is not None else (NAN3, NAN3, NAN3)
        if cmd is None:
            thrust, torque, att, internals = 0.0, (0.0, 0.0, 0.0), NAN3, {}
        else:
            thrust, torque, att, internals = cmd.thrust, cmd.torque, cmd.attitude_target, \
                cmd.internals
        self.rows.extend((time_usec, s.t, float(armed), *ref.pos, *ref.vel, *ref.acc, ref.yaw,
                          ref.yaw_rate, *s.pos, *s.vel, *s.acc, *s.euler, *s.euler_rate,
                          *tp, *tv, *te, thrust, *torque, *att, *motors, step_us, lateness_us))
        n = self.n
        self.n = n + 1
        for name, value in internals.items():
            series = self.internals.get(name)
            if series is None:
                series = self.internals[name] = array("d", NAN3[:1]) * n
            series.append(value)
        for series in self.internals.values():
            if len(series) < n + 1:
                series.append(float("nan"))

    def set_truth(self, row: int, pos: Any, vel: Any, euler: Any) -> None:
        """Fill the truth of row ``row`` (added before its truth frame came)."""
        i = row * _WIDTH + _TRUTH_AT
        self.rows[i:i + 9] = array("d", (*pos, *vel, *euler))

    def arrays(self) -> dict[str, np.ndarray]:
        a = np.array(self.rows, dtype=float).reshape(-1, _WIDTH)
        out: dict[str, np.ndarray] = {}
        col = 0
        for name, w in COLUMNS:
            out[name] = a[:, col] if w == 1 else a[:, col:col + w]
            col += w
        out["time_usec"] = out["time_usec"].astype(np.int64)
        return out

    def save(self, path: str | Path, meta: dict[str, Any]) -> None:
        """Write the record; internals as ``internal/NAME``, ``meta`` as JSON."""
        series = self.arrays()
        for name, values in self.internals.items():
            series[f"internal/{name}"] = np.asarray(values, dtype=float)
        series["meta_json"] = np.asarray(json.dumps(meta, default=str))
        target = Path(path)
        tmp = target.with_name(target.name + ".tmp.npz")
        np.savez(tmp, **series)
        tmp.replace(target)


def load_record(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray],
                                           dict[str, Any]]:
    """Read an FC record: (series, internals, meta)."""
    with np.load(path, allow_pickle=False) as z:
        series = {k: z[k] for k in z.files if not k.startswith("internal/") and k != "meta_json"}
        internals = {k.removeprefix("internal/"): z[k] for k in z.files
                     if k.startswith("internal/")}
        meta = json.loads(str(z["meta_json"])) if "meta_json" in z.files else {}
    return series, internals, meta
