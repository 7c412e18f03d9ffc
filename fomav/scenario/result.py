"""The record of one flight, whatever flew it (in-process loop or SITL pair).

Metrics, plots and reports take a :class:`RunResult` only, so both transports
are scored by the same code. One row per control step ``k`` at ``t_k``: the
state the controller saw, the reference, and the command it produced (held
until ``t_{k+1}``). Paper frame (NWU, z up), SI, rad. The recorder is part of
the per-step core (mavshared.compiled).
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import cython
import numpy as np

if cython.compiled:  # the internals' walk in C (borrowed references; the interpreter
    # walks items()), and the stack's take_internals a C call
    from cython.cimports.cpython.dict import PyDict_Next
    from cython.cimports.cpython.object import PyObject
    from cython.cimports.fomav.control.stack import ControlStack
else:
    from fomav.control.stack import ControlStack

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


@cython.final
@cython.cclass
class RunRecorder:
    """Collects rows during a run (cheap), builds the arrays once at the end.

    Rows go straight into flat ``array('d')`` buffers (C doubles, the same
    values ``np.asarray(..., dtype=float)`` would hold), grown by blocks and
    written in place: no per-row tuple stays alive for the garbage collector to
    walk, and :meth:`build` is a reshape instead of a conversion of 80,000 tuples.
    """

    # declared for the compiled callers in result.pxd (internal_names public to Python)
    internal_names: object  # list[str] or None
    _data: object  # array('d'): ROW_LAYOUT columns, row after row (capacity _cap rows)
    _internal: object  # array('d'): internal_names columns, row after row
    # Views of the two buffers, taken again by _grow only (one per row cost ~7k instructions)
    _data_view: cython.double[::1]
    _internal_view: cython.double[::1]
    _rows: cython.Py_ssize_t  # complete rows
    _cap: cython.Py_ssize_t
    _iw: cython.Py_ssize_t  # len(internal_names)
    _first: cython.Py_ssize_t  # rows the first growth makes room for

    def __init__(self, rows: int = 1024) -> None:
        """``rows``: how many rows to make room for at the first one (a run knows its
        length: one allocation instead of growing by copies); it grows beyond."""
        self._data = array("d")
        self._internal = array("d")
        self.internal_names = None
        self._rows = self._cap = self._iw = 0
        self._first = max(int(rows), 1)

    def __len__(self) -> int:
        """Rows recorded (an interrupted :meth:`add` does not count)."""
        return self._rows

    @cython.ccall
    def add(self, t: cython.double, pos: Sequence[float], vel: Sequence[float],
            euler: Sequence[float], euler_rate: Sequence[float], ref: Any,
            att_target: Sequence[float], thrust: cython.double, torque: Sequence[float],
            motor_cmd: Sequence[float], disturbance: Sequence[float],
            internals: Mapping[str, float]) -> None:
        """Record control step ``t``; sequences of floats, ``ref`` a control Reference.

        ``internals`` keeps the names of the first step; a step whose names differ
        is looked up by name (missing ones are NaN, new ones dropped).
        """
        names = self.internal_names
        if names is None:
            self._name_internals(list(internals))
            names = self.internal_names
        n: cython.Py_ssize_t = self._row(t, pos, vel, euler, euler_rate, ref, att_target, thrust,
                                         torque, motor_cmd, disturbance)
        table: cython.double[::1] = self._internal_view
        k: cython.Py_ssize_t = n * self._iw
        try:
            if type(internals) is not dict or not _put_in_order(table, k, internals, names):
                _put(table, k, [internals.get(name, math.nan) for name in names])
        except TypeError:  # not a number (None reads as NaN, as np.asarray(dtype=float) did)
            for name in names:
                v = internals.get(name, math.nan)
                table[k] = math.nan if v is None else float(v)
                k += 1
        self._rows = n + 1  # counted once both parts are in

    @cython.ccall
    def add_taken(self, t: cython.double, pos: Sequence[float], vel: Sequence[float],
                  euler: Sequence[float], euler_rate: Sequence[float], ref: Any,
                  att_target: Sequence[float], thrust: cython.double, torque: Sequence[float],
                  motor_cmd: Sequence[float], disturbance: Sequence[float],
                  stack: ControlStack) -> None:
        """:meth:`add`, the internals taken from ``stack`` (``ControlStack.take_internals``
        after its ``update(defer=True)``) straight into the table: no dict in between."""
        if self.internal_names is None:
            self._name_internals(list(stack.internal_names()))
        n: cython.Py_ssize_t = self._row(t, pos, vel, euler, euler_rate, ref, att_target, thrust,
                                         torque, motor_cmd, disturbance)
        iw: cython.Py_ssize_t = self._iw
        k: cython.Py_ssize_t = n * iw
        if stack.take_internals(self._internal_view, k) != k + iw:  # past the table: IndexError
            raise ValueError(f"the stack's internals are not the {iw} of its first step")
        self._rows = n + 1  # counted once both parts are in

    @cython.cfunc
    def _name_internals(self, names: list) -> cython.void:
        """The internals' names, from the first row (their table's width)."""
        if self._rows:
            raise ValueError("the internals' names come with the first row")
        self.internal_names = names
        self._iw = len(names)

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def _row(self, t: cython.double, pos: Sequence[float], vel: Sequence[float],
             euler: Sequence[float], euler_rate: Sequence[float], ref: Any,
             att_target: Sequence[float], thrust: cython.double, torque: Sequence[float],
             motor_cmd: Sequence[float], disturbance: Sequence[float]) -> cython.Py_ssize_t:
        """The row's series at the next free row (room made for it); that row's index."""
        rp, rv = ref.pos, ref.vel
        parts = (pos, vel, euler, euler_rate, rp, rv, att_target, torque, motor_cmd,
                 disturbance)
        width: cython.Py_ssize_t = 3
        for part in parts:
            width += len(part)
        if width != _WIDTH:
            raise ValueError(f"a row takes {_WIDTH} values (ROW_LAYOUT), got {width}")
        n: cython.Py_ssize_t = self._rows
        if n == self._cap:
            self._grow()
        data: cython.double[::1] = self._data_view
        k: cython.Py_ssize_t = n * _WIDTH  # in ROW_LAYOUT's order
        data[k] = t
        k = _put(data, k + 1, pos)
        k = _put(data, k, vel)
        k = _put(data, k, euler)
        k = _put(data, k, euler_rate)
        k = _put(data, k, rp)
        k = _put(data, k, rv)
        data[k] = ref.yaw
        k = _put(data, k + 1, att_target)
        data[k] = thrust
        k = _put(data, k + 1, torque)
        k = _put(data, k, motor_cmd)
        _put(data, k, disturbance)
        return n

    @cython.cfunc
    def _grow(self) -> cython.void:
        """Room for as many rows again as there are (at first, for the rows asked for)."""
        more: cython.Py_ssize_t = self._cap if self._cap else self._first
        self._data_view = self._internal_view = None  # an array with a view cannot grow
        self._data.frombytes(bytes(8 * more * _WIDTH))
        self._internal.frombytes(bytes(8 * more * self._iw))
        self._data_view, self._internal_view = self._data, self._internal
        self._cap += more

    def build(self, meta: dict[str, Any], diverged_at: float | None = None) -> RunResult:
        """The :class:`RunResult` of the recorded rows."""
        names = self.internal_names or []
        n = self._rows
        a = np.frombuffer(self._data, dtype=float)[:n * _WIDTH].reshape(n, _WIDTH)
        series: dict[str, np.ndarray] = {}
        col = 0
        for name, w in ROW_LAYOUT:
            series[name] = a[:, col].copy() if w == 1 else a[:, col:col + w].copy()
            col += w
        internals: dict[str, np.ndarray] = {}
        if names:
            table = np.frombuffer(self._internal, dtype=float)[:n * len(names)]
            table = table.reshape(n, len(names))
            internals = {name: table[:, i].copy() for i, name in enumerate(names)}
        return RunResult(**series, internals=internals, meta=meta, diverged_at=diverged_at)


_WIDTH: cython.Py_ssize_t = sum(w for _, w in ROW_LAYOUT)


@cython.cfunc
@cython.boundscheck(False)
@cython.wraparound(False)
def _put_in_order(data: cython.double[::1], k: cython.Py_ssize_t, internals: dict,
                  names: list) -> cython.bint:
    """``internals``' values from ``data[k]`` on if its keys are ``names`` in order, in one
    pass over its items (no list of its keys each row); False at the first other key.
    A controller's literal names are the first row's objects: identity decides first."""
    n: cython.Py_ssize_t = len(names)
    if len(internals) != n:
        return False
    i: cython.Py_ssize_t = 0
    if cython.compiled:
        pos: cython.Py_ssize_t = 0
        key: cython.pointer(PyObject) = cython.NULL
        v: cython.pointer(PyObject) = cython.NULL
        while PyDict_Next(internals, cython.address(pos), cython.address(key),
                          cython.address(v)):
            name = names[i]
            if key != cython.cast(cython.pointer(PyObject), name) \
                    and cython.cast(object, key) != name:
                return False
            data[k + i] = cython.cast(object, v)
            i += 1
        return True
    for key, v in internals.items():
        if key is not names[i] and key != names[i]:
            return False
        data[k + i] = v
        i += 1
    return True


@cython.cfunc
@cython.boundscheck(False)
@cython.wraparound(False)
def _put(data: cython.double[::1], k: cython.Py_ssize_t, values: Sequence[float]
         ) -> cython.Py_ssize_t:
    """``data[k:k + len(values)] = values``; returns the next free index."""
    for v in values:
        data[k] = v
        k += 1
    return k
