"""The flight controller's side of its MCAP log: what
:class:`~fomav.fc.process.FlightController` calls.

The FC does not build the log. It packs what each step saw into compact binary
records (:mod:`fomav.fc.logrecords`, ~13 k instructions a step) and hands batches to a
writer (:mod:`fomav.fc.logpipe`: a forked process on the other core), which
turns them into topics (:mod:`fomav.fc.logtopics`) of a
:class:`fomav.log.FlightLog`. ``docs/log.md`` describes the file.

* :meth:`FcLog.open` at the end of the FC's constructor: the metadata
  (:func:`fomav.fc.logmeta.fc_metadata`), the parameter table at start, taps on
  the sim link and on the GCS and offboard links, and the writer;
* :meth:`FcLog.step` once per control step, **after** HIL_ACTUATOR_CONTROLS
  went out (the sim integrates meanwhile): the frames seen since the last step
  and the step (state, reference, command with its internals, motors, timing),
  handed to the writer every :data:`FLUSH_STEPS` steps;
* :meth:`FcLog.say` for every line the FC prints (a ``foxglove.Log`` event);
* :meth:`FcLog.close` at exit: the run's summary as metadata; waits until the
  writer has finished the file (summary and indexes).

Log time is the sim clock, ``time_usec * 1000``. Crash window: ``kill -9`` of
the FC loses the records not yet handed over (at most :data:`FLUSH_STEPS`
steps, or what it holds while the writer lags: ``logpipe.BACKLOG_WAIT``); the
writer sees the FC's end of their pipe close, takes what the ring holds and finishes
the file. If the writer dies too, the file ends with its last complete chunk (a
lockstep spool: its last complete record) and ``fomav log recover`` mends it.

The per-step part (the taps, :meth:`FcLog.step` and the packing of frames) is part
of the per-step core (mavshared.compiled): records go straight into one buffer by
typed stores (a frame when its tap sees it, its time stamped at the next step), the
step's doubles from the objects' slots (:class:`fomav.control.fields.Fields`) and the
internals' dict (``PyDict_Next``) into an ``array('d')`` copied in with ``memcpy``; the interpreter
runs the same code with slice copies, ``getattr`` and ``items()``, to the same bytes
(``tests/test_flightlog_bytes.py``).
"""

from __future__ import annotations

import sys
from array import array
from collections.abc import Iterable, Mapping, Sequence
from functools import partial
from pathlib import Path
from time import perf_counter, time_ns
from typing import TYPE_CHECKING, Any

import cython
import orjson

from fomav.errors import UserError
from fomav.fc import logrecords as R
from fomav.fc.logmeta import command_line, default_log_path, summary_metadata
from fomav.fc.logpipe import Sink, open_sink
from fomav.fc.logspec import MetadataSource, WriterSpec

if cython.compiled:  # C copies into the buffer, a C walk of the internals (borrowed
    # references); the interpreter copies by slice assignment and walks items()
    from cython.cimports.cpython.dict import PyDict_Next
    from cython.cimports.cpython.object import PyObject
    from cython.cimports.cpython.tuple import PyTuple_GET_ITEM
    from cython.cimports.fomav.control.fields import Fields
    from cython.cimports.libc.string import memcpy
else:
    from fomav.control.fields import Fields

if TYPE_CHECKING:
    from fomav.control.base import Command, Reference, VehicleState
    from fomav.fc.sources import Home
    from fomav.gcs.attach import FcGcs
    from fomav.link.udp import SimLink

__all__ = ["FLUSH_STEPS", "FcLog", "default_log_path"]

FLUSH_STEPS = 10  # steps packed at most before they go to the writer (20 ms of sim at 500 Hz)
FLUSH_BYTES = 256 * 1024
_NAN = float("nan")
_BIG_ENDIAN = cython.declare(cython.bint, sys.byteorder == "big")
# the record layout (fomav.fc.logrecords) as C constants: the header, what a K_FRAMES and a
# K_STEP payload begin with, the doubles of every step and of a command's part, the flags
_HDR = cython.declare(cython.Py_ssize_t, R.HDR.size)  # kind u8, payload length u32, t_ns u64
_T_AT = cython.declare(cython.Py_ssize_t, 5)  # where t_ns is in the header
_K_FRAMES = cython.declare(cython.int, R.K_FRAMES)
_K_STEP = cython.declare(cython.int, R.K_STEP)
_N_FIXED = cython.declare(cython.Py_ssize_t, R.N_STATE + R.N_REF + R.N_TAIL)
_N_CMD = cython.declare(cython.Py_ssize_t, R.N_CMD)
_F_ARMED = cython.declare(cython.int, R.F_ARMED)
_F_CMD = cython.declare(cython.int, R.F_CMD)
assert R.HDR.format == "<BIQ"  # the header written below by hand


_STATE = Fields("pos", "vel", "acc", "euler", "euler_rate", "euler_acc", "omega_r")
_REF = Fields("pos", "vel", "acc", "yaw", "yaw_rate", "yaw_acc")
_CMD = Fields("thrust", "torque", "attitude_target", "internals")


@cython.final
@cython.cclass
class FcLog:
    """The FC's side of the log; see the module doc. Build it with :meth:`open`.

    Records are written straight into one buffer by typed stores and ``memcpy``-like
    slice copies (no ``struct`` call, no Python-level call per record). A frame is
    written when its tap sees it, its time stamped at the next step (the step's time,
    as the format says): :attr:`_stamped` is where the frames not yet stamped begin,
    and any other record goes before them."""

    path = cython.declare(object, visibility="readonly")  # None: no file, the live view only
    live_port = cython.declare(object, visibility="readonly")  # the live view's, or None
    t_ns = cython.declare(object, visibility="readonly")  # log time of the last record
    dropped = cython.declare(object, visibility="readonly")  # bytes dropped: writer gone
    _sink: object
    _out: bytearray  # the records packed since the last flush: _pos bytes of it
    _o: cython.uchar[::1]  # a view of it
    _pos: cython.Py_ssize_t
    _stamped: cython.Py_ssize_t  # frames from here to _pos wait for the next step's time
    _sim_in: cython.int  # link codes of the sim link's directions
    _sim_out: cython.int
    _keys: tuple  # the internals' names of the last step with a command
    _same_keys: cython.bint  # this step's internals have them (set by _fill)
    _values: object  # array('d'): the doubles of a step record, packed as they are
    _vals: cython.double[::1]  # a view of it
    _flush_steps: cython.Py_ssize_t
    _steps: cython.Py_ssize_t
    _last_wall: cython.double  # perf_counter() at the last step
    _walled: cython.bint  # a step was seen (the period is known)
    _sim_link: object
    _closed: cython.bint

    def __init__(self, path: Path | None, sink: Sink, flush_steps: int = FLUSH_STEPS):
        self.path = path
        self.live_port = getattr(sink, "live_port", None)
        self.t_ns = 0
        self.dropped = 0
        self._sink = sink
        self._out = bytearray(FLUSH_BYTES + 64 * 1024)
        self._o = self._out
        self._pos = 0
        self._stamped = 0
        self._sim_in = R.LINK_CODE["sim", "in"]
        self._sim_out = R.LINK_CODE["sim", "out"]
        self._keys = ()
        self._same_keys = True
        self._values = array("d")
        self._vals = self._values
        self._flush_steps = flush_steps
        self._steps = 0
        self._last_wall = 0.0
        self._walled = False
        self._sim_link = None
        self._closed = False
    @classmethod
    def open(cls, path: Path | None, metadata: MetadataSource, *,
             home: Home, nominal: float | None, sim_link: SimLink, gcs: FcGcs | None = None,
             process: bool = True, flush_steps: int = FLUSH_STEPS,
             live: tuple[str, int] | None = None, detach: bool = False,
             build_nice: int = 0, **writer: Any) -> FcLog:
        """Start the run's log at ``path`` (parents created; an unwritable path is a
        UserError) and tap the links.

        ``metadata``: MCAP metadata maps, or a function that makes them, called by the
        writer process after the fork (``partial(fomav.fc.logmeta.fc_metadata, ...)``:
        the FC's start-up does not wait for it);
        ``home``: the world origin (truth is decoded against it); ``nominal``: the
        real-time period in s (None in lockstep); ``sim_link`` and ``gcs``: the links
        whose every datagram is logged, and ``gcs``'s parameters (all at start, then
        each change). ``process=False`` writes in this process (tests, benches);
        ``live``: the address of the live view (:mod:`fomav.log.live`, served by the
        writer; a taken port is a UserError, no file left); ``path=None`` with ``live``:
        no file; ``detach``: :meth:`close` does not wait for a spooled file to be built
        (:func:`fomav.fc.logspool.wait_built` does); ``build_nice``: the nice value the
        spooled file is built at after the flight; ``writer``:
        :class:`fomav.log.FlightLog` options.

        A lockstep writer process without a live view spools the records and builds the
        file after the flight (:mod:`fomav.fc.logspool`); otherwise it builds it as it goes.
        """
        path = Path(path) if path is not None else None
        if path is not None:
            _touch(path)
        spec = WriterSpec(str(path) if path is not None else None, metadata, command_line(),
                          (home.lat, home.lon, home.alt), nominal, writer, live,
                          start_unix_ns=time_ns())
        # lockstep without a live view: spooled, built after the flight, maybe detached
        spec.spool = process and path is not None and nominal is None and live is None
        spec.detach = detach and spec.spool
        spec.build_nice = build_nice
        try:
            sink = open_sink(spec, process)
        except UserError:
            if path is not None:
                path.unlink(missing_ok=True)
            raise
        self: FcLog = cls(path, sink, flush_steps)
        if gcs is not None:
            self.params_at_start(gcs.params)
            gcs.log_hook = self.param  # parameter changes, as FcGcs applies them
            for endpoint in gcs.links:  # GCS and offboard traffic, both directions
                endpoint.tap = partial(self.mavlink, endpoint.name)
        sim_link.tap = self._tap
        self._sim_link = sim_link
        return self

    # --- records ---------------------------------------------------------------------------

    @cython.cfunc
    def _room(self, n: cython.Py_ssize_t) -> cython.Py_ssize_t:
        """Where ``n`` more bytes go (the buffer grows if it must); they are counted used."""
        p: cython.Py_ssize_t = self._pos
        if p + n > len(self._o):
            self._o = None  # a viewed bytearray cannot be resized
            self._out.extend(bytes(max(p + n, 2 * len(self._out)) - len(self._out)))
            self._o = self._out
        self._pos = p + n
        return p

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def _head(self, p: cython.Py_ssize_t, kind: cython.int,
              length: cython.Py_ssize_t) -> cython.Py_ssize_t:
        """A record header at ``p`` (``R.HDR``, little-endian) but its time (:meth:`_time`);
        the payload's offset."""
        self._o[p] = kind
        self._o[p + 1] = length & 0xFF
        self._o[p + 2] = (length >> 8) & 0xFF
        self._o[p + 3] = (length >> 16) & 0xFF
        self._o[p + 4] = (length >> 24) & 0xFF
        return p + _HDR

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def _time(self, p: cython.Py_ssize_t, t_ns: cython.ulonglong) -> cython.void:
        """The log time of the record at ``p`` (little-endian)."""
        if cython.compiled and not _BIG_ENDIAN:
            memcpy(cython.address(self._o[p + _T_AT]), cython.address(t_ns), 8)
            return
        i: cython.int
        for i in range(8):
            self._o[p + _T_AT + i] = (t_ns >> (8 * i)) & 0xFF

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def _stamp(self, t_ns: cython.ulonglong) -> cython.void:
        """The frames seen since the last step get the log time ``t_ns``."""
        q: cython.Py_ssize_t = self._stamped
        end: cython.Py_ssize_t = self._pos
        while q < end:
            self._time(q, t_ns)
            q += _HDR + (self._o[q + 1] | (self._o[q + 2] << 8) | (self._o[q + 3] << 16)
                         | (cython.cast(cython.Py_ssize_t, self._o[q + 4]) << 24))
        self._stamped = end

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def _frame(self, code: cython.int, data: bytes) -> cython.void:
        """A K_FRAMES record of one datagram (its time stamped at the next step)."""
        n: cython.Py_ssize_t = len(data)
        p: cython.Py_ssize_t = self._head(self._room(_HDR + 1 + n), _K_FRAMES, n + 1)
        self._o[p] = code
        self._copy(p + 1, data)

    @cython.cfunc
    def _copy(self, p: cython.Py_ssize_t, data: bytes) -> cython.void:
        """``data`` into the buffer at ``p`` (room made)."""
        if cython.compiled:
            memcpy(cython.address(self._o[p]), cython.cast(cython.p_const_char, data), len(data))
        else:
            self._out[p:p + len(data)] = data

    @cython.ccall
    def _put(self, kind: cython.int, t_ns: cython.ulonglong, payload: bytes) -> None:
        """A record other than frames: before the frames that wait for the next step."""
        held: bytearray = None
        if self._stamped < self._pos:  # (a parameter set between two steps)
            held = self._out[self._stamped:self._pos]
            self._pos = self._stamped
        n: cython.Py_ssize_t = len(payload)
        p: cython.Py_ssize_t = self._room(_HDR + n)
        self._time(p, t_ns)
        self._copy(self._head(p, kind, n), payload)
        self._stamped = self._pos
        if held is not None:
            self._copy(self._room(len(held)), bytes(held))

    def _put_json(self, kind: int, t_ns: int, obj: Any) -> None:
        self._put(kind, t_ns, orjson.dumps(obj, default=str, option=orjson.OPT_SERIALIZE_NUMPY))

    def flush(self) -> None:
        """Hand what is packed to the writer (never blocks; a lagging writer is buffered)."""
        self._stamp(self.t_ns)
        if self._pos:
            view = memoryview(self._out)[:self._pos]  # the sink copies what it keeps
            try:
                self.dropped += self._sink.write(view)
            finally:
                view.release()
            self._pos = self._stamped = 0
        self._steps = 0

    # --- hooks for links and parameters ---------------------------------------------------

    def _tap(self, direction: str, data: bytes | bytearray, _msgs: list[Any] | None) -> None:
        """SimLink tap: the datagram into the buffer, stamped after the next actuator send."""
        if type(data) is not bytes:
            data = bytes(data)
        if direction == "in":
            self._frame(self._sim_in, data)
        elif direction == "out":
            self._frame(self._sim_out, data)
        else:
            raise KeyError(direction)

    def mavlink(self, link: str, direction: str, frame: bytes | bytearray | memoryview,
                msg: Any = None) -> None:
        """Frames on another link (``gcs``, ``offboard``; one frame or one datagram),
        logged at the next step (``msg`` is accepted for symmetry; the writer decodes).
        A pymavlink message's frame is ``msg.get_msgbuf()``."""
        self._frame(R.LINK_CODE[link, direction], bytes(frame))

    def param(self, t_ns: int | None, name: str, value: float, mav_type: int) -> None:
        """A parameter change (``t_ns`` None: now on the sim clock)."""
        self._put_json(R.K_PARAM, self.t_ns if t_ns is None else t_ns,
                       [name, float(value), int(mav_type)])

    def params_at_start(self, params: Iterable[Any]) -> None:
        """Every parameter's value (objects with ``name``, ``value``, ``kind``)."""
        for p in params:
            self.param(self.t_ns, p.name, p.value, p.kind)

    def say(self, text: str, err: bool = False) -> None:
        """A line the FC printed, as a ``foxglove.Log`` event (errors at level error)."""
        self.event("error" if err else "info", text)

    def event(self, level: str, text: str, name: str = "fc") -> None:
        """A ``foxglove.Log`` event on ``/events`` now: ``level`` debug/info/warning/error/
        fatal, ``name`` who says it (``fc``, ``commander``, ``sim``)."""
        if self._closed:
            return
        self._stamp(self.t_ns)
        self._put_json(R.K_EVENT, self.t_ns, [level, text, name])
        self.flush()

    # --- per step ------------------------------------------------------------------------

    @cython.boundscheck(False)
    @cython.wraparound(False)
    def step(self, time_usec: int, armed: bool, state: VehicleState, ref: Reference,
             cmd: Command | None, motors: Sequence[float], compute_us: float,
             lateness_us: float = 0.0, misses: int = 0, names: tuple | None = None,
             values: Any = None) -> None:
        """Pack one control step (call it after the actuator frame was sent);
        ``misses``: the real-time clock's deadline misses so far. ``names`` and
        ``values`` (doubles, as many): the command's internals taken as values
        (``ControlStack.take_internals``) instead of its dict, the same record."""
        t_ns = time_usec * 1000
        t: cython.ulonglong = t_ns
        self.t_ns = t_ns
        now: cython.double = perf_counter()
        period: cython.double = now - self._last_wall if self._walled else _NAN
        self._last_wall = now
        self._walled = True
        self._stamp(t)
        flags: cython.int = _F_ARMED if armed else 0
        internals: dict = None
        n_motors: cython.Py_ssize_t = len(motors)
        n: cython.Py_ssize_t = _N_FIXED + n_motors
        if cmd is not None:
            flags |= _F_CMD
            if names is not None:
                n += _N_CMD + len(names)
            else:
                fields: Fields = _CMD
                d = fields.get(cmd, 3)
                internals = d if type(d) is dict else dict(d)  # a user controller's mapping
                n += _N_CMD + len(internals)
        if n != len(self._vals):  # the internals' count changed: a record of n doubles
            self._vals = None  # a viewed array cannot be resized
            self._values = array("d", bytes(8 * n))
            self._vals = self._values
        try:
            k = self._fill(n, state, ref, cmd, internals, names, values, motors, compute_us,
                           lateness_us, period, misses, False)
        except TypeError:  # a value that is not a number (a user controller's internal)
            k = self._fill(n, state, ref, cmd, internals, names, values, motors, compute_us,
                           lateness_us, period, misses, True)
        if k != n:
            raise ValueError(f"a step record of {n} values got {k} (torque, attitude target "
                             f"and reference vectors take 3)")
        if cmd is not None and not self._same_keys:
            self._keys = names if names is not None else tuple(internals)
            self._put_json(R.K_KEYS, t_ns, self._keys)
        m: cython.Py_ssize_t = 8 * n
        p: cython.Py_ssize_t = self._room(_HDR + 2 + m)
        self._time(p, t)
        p = self._head(p, _K_STEP, 2 + m)
        self._o[p] = flags
        self._o[p + 1] = n_motors
        if _BIG_ENDIAN:  # the format's doubles are little-endian (filled anew each step)
            self._values.byteswap()
        if cython.compiled:
            memcpy(cython.address(self._o[p + 2]), cython.address(self._vals[0]), m)
        else:
            self._out[p + 2:p + 2 + m] = self._values.tobytes()
        self._stamped = self._pos
        self._steps += 1
        if self._steps >= self._flush_steps or self._pos > FLUSH_BYTES:
            self.flush()

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def _fill(self, n: cython.Py_ssize_t, s: Any, r: Any, cmd: Any, internals: dict | None,
              names: tuple | None, values: Any, motors: Any, compute_us: object,
              lateness_us: object, period: cython.double, misses: object,
              convert: cython.bint) -> cython.Py_ssize_t:
        """The step's doubles into :attr:`_vals` in K_STEP order (``convert``: through
        :func:`_as_float`); the count of values given (``n`` at most are written). The
        internals come as ``names`` and ``values`` or, if ``names`` is None, as the dict."""
        v: cython.double[::1] = self._vals
        k: cython.Py_ssize_t = 0
        S: Fields = _STATE
        F: Fields = _REF
        C: Fields = _CMD
        j: cython.Py_ssize_t
        for j in range(6):  # pos, vel, acc, euler, euler_rate, euler_acc
            k = _put_values(v, k, n, S.get(s, j), convert)
        k = _put_value(v, k, n, S.get(s, 6), convert)  # omega_r
        for j in range(3):  # pos, vel, acc
            k = _put_values(v, k, n, F.get(r, j), convert)
        for j in range(3, 6):  # yaw, yaw_rate, yaw_acc
            k = _put_value(v, k, n, F.get(r, j), convert)
        if cmd is not None:
            k = _put_value(v, k, n, C.get(cmd, 0), convert)
            k = _put_values(v, k, n, C.get(cmd, 1), convert)
            k = _put_values(v, k, n, C.get(cmd, 2), convert)
            if names is not None:
                k = self._taken(k, n, names, values)
            elif cython.compiled and not convert:
                k = self._internals(k, n, internals)
            else:
                keys: tuple = self._keys
                same: cython.bint = len(internals) == len(keys)
                i: cython.Py_ssize_t = 0
                for name, x in internals.items():
                    # the same names in the same order as the last step's (literal names
                    # are the same objects: equal ones count too)
                    if same and name is not keys[i] and name != keys[i]:
                        same = False
                    i += 1
                    if k < n:
                        v[k] = _as_float(x) if convert else x
                    k += 1
                self._same_keys = same
        k = _put_values(v, k, n, motors, convert)
        k = _put_value(v, k, n, compute_us, convert)
        k = _put_value(v, k, n, lateness_us, convert)
        if k < n:
            v[k] = period
        k += 1
        return _put_value(v, k, n, misses, convert)

    @cython.cfunc
    @cython.wraparound(False)  # bounds checked: fewer values than names raise
    def _taken(self, k: cython.Py_ssize_t, n: cython.Py_ssize_t, names: tuple,
               values: cython.double[::1]) -> cython.Py_ssize_t:
        """:meth:`_fill`'s copy of internals taken as values (``names`` the same tuple
        step after step: the names are compared by identity first)."""
        self._same_keys = names is self._keys or names == self._keys
        v: cython.double[::1] = self._vals
        m: cython.Py_ssize_t = len(names)
        i: cython.Py_ssize_t
        for i in range(m):
            if k + i < n:
                v[k + i] = values[i]
        return k + m

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def _internals(self, k: cython.Py_ssize_t, n: cython.Py_ssize_t,
                   internals: dict) -> cython.Py_ssize_t:
        """:meth:`_fill`'s loop over the internals as a C walk (compiled only)."""
        keys: tuple = self._keys
        same: cython.bint = len(internals) == len(keys)
        pos: cython.Py_ssize_t = 0
        i: cython.Py_ssize_t = 0
        name: cython.pointer(PyObject) = cython.NULL
        x: cython.pointer(PyObject) = cython.NULL
        vals: cython.p_double = cython.address(self._vals[0])  # n > 0: a step has its state
        while PyDict_Next(internals, cython.address(pos), cython.address(name),
                          cython.address(x)):
            if same and name != PyTuple_GET_ITEM(keys, i) and cython.cast(object, name) != keys[i]:
                same = False
            i += 1
            if k < n:
                vals[k] = cython.cast(object, x)
            k += 1
        self._same_keys = same
        return k

    # --- exit ---------------------------------------------------------------------------

    def close(self, code: int, summary: Mapping[str, Any] | None = None) -> None:
        """The run's summary as metadata; wait until the writer has finished the file."""
        if self._closed:
            return
        self._closed = True
        if self._sim_link is not None:
            self._sim_link.tap = None
        s = dict(summary or {})
        s["exit_code"] = code
        if self.dropped:
            s["log_dropped_bytes"] = self.dropped
        if self._sink.waited:
            s["log_wait_s"] = round(self._sink.waited, 6)  # the FC waited this long for it
        self._put_json(R.K_META, self.t_ns, ["summary", summary_metadata(s)])
        self.flush()
        self._sink.close()


def _touch(path: Path) -> None:
    """Create ``path`` (and its parents) now, so that an unwritable one is the user's error."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        open(path, "wb").close()  # noqa: SIM115 - the error, if any, is the user's
    except OSError as exc:
        raise UserError(f"--log {path}: cannot write the log "
                        f"({exc.strerror or exc})") from None


@cython.cfunc
@cython.boundscheck(False)
@cython.wraparound(False)
def _put_values(v: cython.double[::1], k: cython.Py_ssize_t, n: cython.Py_ssize_t,
                values: Any, convert: cython.bint) -> cython.Py_ssize_t:
    """``values`` into ``v`` from ``k`` on (not past ``n``); the next index (a tuple or
    a list is iterated in C)."""
    if type(values) is tuple and not convert:
        t: tuple = values
        m: cython.Py_ssize_t = len(t)
        if k + m <= n:
            i: cython.Py_ssize_t
            for i in range(m):
                v[k + i] = t[i]
            return k + m
    for x in values:
        if k < n:
            v[k] = _as_float(x) if convert else x
        k += 1
    return k


@cython.cfunc
@cython.inline
@cython.boundscheck(False)
@cython.wraparound(False)
def _put_value(v: cython.double[::1], k: cython.Py_ssize_t, n: cython.Py_ssize_t,
               x: object, convert: cython.bint) -> cython.Py_ssize_t:
    """One value into ``v[k]`` (if ``k < n``); the next index."""
    if k < n:
        v[k] = _as_float(x) if convert else x
    return k + 1


def _as_float(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return _NAN
