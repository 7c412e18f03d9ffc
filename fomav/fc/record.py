"""The FC-side record of a flight (``fomav fc --record PATH.npz``).

One row per control step: sensor time, reference, the state the controller
was given, ground truth when the sim sent it, the command, the motor
commands, the controller's internals and loop timing. Rows are written in
place into one flat ``array('d')``, grown by blocks, and so are the internals
(cheap, and invisible to the cyclic GC: row tuples and lists of floats made
every collection walk each float, 0.25-0.8 ms per young collection and 7-10 ms
per generation-1 collection in the real-time loop); numpy arrays are built
once at exit. Part of the per-step core (mavshared.compiled).

The internals are kept as runs of rows with the same names (a controller's
names change only when it changes: armed, ground hold), each run one flat
block of values; :attr:`FcRecorder.internals` makes the per-name series of
them (NaN where a name was absent), in the order the names first came.
"""

from __future__ import annotations

import json
from array import array
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cython
import numpy as np

from fomav.control.base import Command, Reference, VehicleState

NAN3 = (float("nan"),) * 3
_NO_INTERNALS: dict[str, float] = {}
# (series name, width), in row order
COLUMNS = (
    ("time_usec", 1), ("t", 1), ("armed", 1),
    ("ref_pos", 3), ("ref_vel", 3), ("ref_acc", 3), ("ref_yaw", 1), ("ref_yaw_rate", 1),
    ("est_pos", 3), ("est_vel", 3), ("est_acc", 3), ("est_euler", 3), ("est_euler_rate", 3),
    ("truth_pos", 3), ("truth_vel", 3), ("truth_euler", 3),
    ("thrust", 1), ("torque", 3), ("att_target", 3), ("motor_cmd", 4),
    ("step_us", 1), ("lateness_us", 1),
)

_WIDTH: cython.Py_ssize_t = sum(w for _, w in COLUMNS)
_TRUTH_AT: cython.Py_ssize_t = sum(w for _, w in COLUMNS[: [n for n, _ in COLUMNS].index(
    "truth_pos")])
# Rows of room added when the record is full: a fixed block, not a doubling. Doubling
# wrote and copied megabytes in one step at 2048 and 4096 rows (4.1 s and 8.2 s at
# 500 Hz: ~1 ms late, a deadline miss in real time); a block of 256 rows is ~0.2 MB,
# and the array's realloc of a large buffer remaps pages instead of copying them.
_GROW_ROWS = 256


@cython.final
@cython.cclass
class FcRecorder:
    """Collects rows; :meth:`save` writes the ``.npz``."""

    n = cython.declare(cython.Py_ssize_t, visibility="readonly")  # rows recorded
    _data: object  # array('d'): COLUMNS, row after row (room for more rows at its end)
    _rows: cython.double[::1]  # a view of _data, taken again when it grows
    # runs of rows with the same internals' names, in order: [names, first row, array('d')
    # of their values row after row (room for more at its end)]
    _blocks: list
    _keys: tuple  # names of the last block
    _first: cython.Py_ssize_t  # its first row
    _values: object  # its values
    _vals: cython.double[::1]  # a view of them

    def __init__(self) -> None:
        self.n = 0
        self._data = array("d")
        self._rows = self._data
        self._blocks = []
        self._new_block((), 0)

    @cython.cfunc
    def _new_block(self, keys: tuple, first: cython.Py_ssize_t) -> cython.void:
        self._keys, self._first = keys, first
        self._values = array("d")
        self._vals = self._values
        self._blocks.append([keys, first, self._values])

    @cython.boundscheck(False)
    @cython.wraparound(False)
    def add(self, time_usec: int, armed: bool, ref: Reference, s: VehicleState,
            truth: tuple[Any, Any, Any] | None, cmd: Command | None, motors: Sequence[float],
            step_us: float, lateness_us: float, names: tuple | None = None,
            values: Any = None) -> None:
        """One row; ``names`` and ``values``: the command's internals taken as values
        (``ControlStack.take_internals``) instead of its dict, the same row."""
        tp, tv, te = truth if truth is not None else (NAN3, NAN3, NAN3)
        if cmd is None:
            thrust, torque, att, internals = 0.0, (0.0, 0.0, 0.0), NAN3, _NO_INTERNALS
        else:
            thrust, torque, att, internals = cmd.thrust, cmd.torque, cmd.attitude_target, \
                cmd.internals
        n: cython.Py_ssize_t = self.n
        if (n + 1) * _WIDTH > len(self._rows):
            self._rows = None  # a viewed array cannot grow
            _grow(self._data, _WIDTH)
            self._rows = self._data
        data: cython.double[::1] = self._rows
        k: cython.Py_ssize_t = n * _WIDTH
        data[k] = time_usec
        data[k + 1] = s.t
        data[k + 2] = 1.0 if armed else 0.0
        k = _put(data, k + 3, ref.pos, 3)
        k = _put(data, k, ref.vel, 3)
        k = _put(data, k, ref.acc, 3)
        data[k] = ref.yaw
        data[k + 1] = ref.yaw_rate
        k = _put(data, k + 2, s.pos, 3)
        k = _put(data, k, s.vel, 3)
        k = _put(data, k, s.acc, 3)
        k = _put(data, k, s.euler, 3)
        k = _put(data, k, s.euler_rate, 3)
        k = _put(data, k, tp, 3)
        k = _put(data, k, tv, 3)
        k = _put(data, k, te, 3)
        data[k] = thrust
        k = _put(data, k + 1, torque, 3)
        k = _put(data, k, att, 3)
        k = _put(data, k, motors, 4)
        data[k] = step_us
        data[k + 1] = lateness_us
        self.n = n + 1
        if names is not None and cmd is not None:
            self._add_values(names, values, n)
            return
        if not isinstance(internals, dict):
            internals = dict(internals)
        self._add_internals(internals, n)

    @cython.cfunc
    @cython.wraparound(False)  # bounds checked: fewer values than names raise
    def _add_values(self, names: tuple, values: cython.double[::1], row: cython.Py_ssize_t
                    ) -> cython.void:
        """:meth:`_add_internals` of internals taken as values (the same tuple of names
        step after step: compared by identity first)."""
        if names is not self._keys and names != self._keys:
            self._new_block(names, row)
        vals: cython.double[::1] = self._room(row)
        w: cython.Py_ssize_t = len(names)
        k: cython.Py_ssize_t = (row - self._first) * w
        i: cython.Py_ssize_t
        for i in range(w):
            vals[k + i] = values[i]

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def _add_internals(self, internals: dict, row: cython.Py_ssize_t) -> cython.void:
        """The internals of row ``row``: into the last block if they have its names, else
        into a new block."""
        if not same_keys(internals, self._keys):
            self._new_block(tuple(internals), row)
        vals: cython.double[::1] = self._room(row)
        k: cython.Py_ssize_t = (row - self._first) * len(self._keys)
        for v in internals.values():
            vals[k] = v
            k += 1

    @cython.cfunc
    def _room(self, row: cython.Py_ssize_t) -> cython.double[::1]:
        """The last block's values, with room for row ``row``."""
        w: cython.Py_ssize_t = len(self._keys)
        if (row - self._first + 1) * w > len(self._vals):
            self._vals = None  # a viewed array cannot grow
            _grow(self._values, w)
            self._vals = self._values
        return self._vals

    def set_truth(self, row: int, pos: Any, vel: Any, euler: Any) -> None:
        """Fill the truth of row ``row`` (added before its truth frame came)."""
        if not 0 <= row < self.n:
            raise IndexError(f"row {row} of {self.n}")
        k: cython.Py_ssize_t = row * _WIDTH + _TRUTH_AT
        k = _put(self._rows, k, pos, 3)
        k = _put(self._rows, k, vel, 3)
        _put(self._rows, k, euler, 3)

    @property
    def internals(self) -> dict[str, array]:
        """name -> one value per row (NaN where the step had no such internal)."""
        n = self.n
        out: dict[str, array] = {}
        blocks = self._blocks
        for b, (keys, first, values) in enumerate(blocks):
            end = blocks[b + 1][1] if b + 1 < len(blocks) else n
            w = len(keys)
            for j, name in enumerate(keys):
                series = out.get(name)
                if series is None:
                    series = out[name] = array("d", NAN3[:1]) * n
                series[first:end] = values[j:(end - first) * w:w]
        return out

    def arrays(self) -> dict[str, np.ndarray]:
        a = np.frombuffer(self._data, dtype=float)[: self.n * _WIDTH].reshape(-1, _WIDTH).copy()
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


def _grow(buf: array, width: cython.Py_ssize_t) -> None:
    """Room in ``buf`` for :data:`_GROW_ROWS` rows of ``width`` more."""
    buf.frombytes(bytes(8 * width * _GROW_ROWS))


@cython.cfunc
@cython.boundscheck(False)
@cython.wraparound(False)
def _put(data: cython.double[::1], k: cython.Py_ssize_t, values: Sequence[float],
         width: cython.Py_ssize_t) -> cython.Py_ssize_t:
    """``data[k:k + width] = values`` (exactly ``width`` of them); the next free index."""
    if len(values) != width:
        raise ValueError(f"a record column takes {width} values, got {len(values)}")
    i: cython.Py_ssize_t
    for i in range(width):
        data[k + i] = values[i]
    return k + width


@cython.ccall
def same_keys(internals: dict, keys: tuple) -> cython.bint:
    """The internals have exactly ``keys``, in that order (the same strings, as a
    controller's literal names are; equal ones count too): their values line up with
    the last step's (the record's blocks)."""
    if len(internals) != len(keys):
        return False
    i: cython.Py_ssize_t = 0
    for name in internals:
        k = keys[i]
        if name is not k and name != k:
            return False
        i += 1
    return True


def load_record(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray],
                                           dict[str, Any]]:
    """Read an FC record: (series, internals, meta)."""
    with np.load(path, allow_pickle=False) as z:
        series = {k: z[k] for k in z.files if not k.startswith("internal/") and k != "meta_json"}
        internals = {k.removeprefix("internal/"): z[k] for k in z.files
                     if k.startswith("internal/")}
        meta = json.loads(str(z["meta_json"])) if "meta_json" in z.files else {}
    return series, internals, meta
