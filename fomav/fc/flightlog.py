"""The flight controller's side of its MCAP log: what
:class:`~fomav.fc.process.FlightController` calls.

The FC does not build the log. It packs what each step saw into compact binary
records (:mod:`fomav.fc.logrecords`, a few µs a step) and hands batches to a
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
writer sees the pipe close and finishes the file. If the writer dies too, the
file ends with its last complete chunk and ``fomav log recover`` mends it.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Iterable, Mapping
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import orjson

from fomav.errors import UserError
from fomav.fc import logrecords as R
from fomav.fc.logmeta import command_line, default_log_path, summary_metadata
from fomav.fc.logpipe import Sink, open_sink
from fomav.fc.logtopics import WriterSpec

if TYPE_CHECKING:
    from fomav.control.base import Command, Reference, VehicleState
    from fomav.fc.sources import Home
    from fomav.gcs.attach import FcGcs
    from fomav.link.udp import SimLink

__all__ = ["FLUSH_STEPS", "FcLog", "default_log_path"]

FLUSH_STEPS = 10  # steps packed at most before they go to the writer (20 ms of sim at 500 Hz)
FLUSH_BYTES = 256 * 1024
_NAN = float("nan")


class FcLog:
    """The FC's side of the log; see the module doc. Build it with :meth:`open`."""

    def __init__(self, path: Path | None, sink: Sink, flush_steps: int = FLUSH_STEPS):
        self.path = path  # None: no file, the live view only
        self.live_port: int | None = getattr(sink, "live_port", None)
        self.t_ns = 0
        self.dropped = 0  # bytes of records dropped because the writer was gone
        self._sink = sink
        self._buf = bytearray()
        self._pending: list[tuple[int, bytes]] = []
        self._keys: tuple[str, ...] = ()
        self._structs: dict[tuple[bool, int, int], struct.Struct] = {}
        self._flush_steps = flush_steps
        self._steps = 0
        self._last_wall: float | None = None
        self._sim_link: SimLink | None = None
        self._closed = False

    @classmethod
    def open(cls, path: Path | None, metadata: Mapping[str, Mapping[str, Any]], *,
             home: Home, nominal: float | None, sim_link: SimLink, gcs: FcGcs | None = None,
             process: bool = True, flush_steps: int = FLUSH_STEPS,
             live: tuple[str, int] | None = None, **writer: Any) -> FcLog:
        """Start the run's log at ``path`` (parents created; an unwritable path is a
        UserError) and tap the links.

        ``metadata``: MCAP metadata maps (:func:`fomav.fc.logmeta.fc_metadata`);
        ``home``: the world origin (truth is decoded against it); ``nominal``: the
        real-time period in s (None in lockstep); ``sim_link`` and ``gcs``: the links
        whose every datagram is logged, and ``gcs``'s parameters (all at start, then
        each change). ``process=False`` writes in this process (tests, benches);
        ``live``: the address of the live view (:mod:`fomav.log.live`, served by the
        writer; a taken port is a UserError, no file left); ``path=None`` with ``live``:
        no file; ``writer``: :class:`fomav.log.FlightLog` options.
        """
        path = Path(path) if path is not None else None
        if path is not None:
            _touch(path)
        spec = WriterSpec(str(path) if path is not None else None,
                          {k: dict(v) for k, v in metadata.items()}, command_line(),
                          (home.lat, home.lon, home.alt), nominal, writer, live)
        try:
            sink = open_sink(spec, process)
        except UserError:
            if path is not None:
                path.unlink(missing_ok=True)
            raise
        self = cls(path, sink, flush_steps)
        if gcs is not None:
            self.params_at_start(gcs.params)
            gcs.log_hook = self.param  # parameter changes, as FcGcs applies them
            for endpoint in gcs.links:  # GCS and offboard traffic, both directions
                endpoint.tap = partial(self.mavlink, endpoint.name)
        sim_link.tap = self._tap
        self._sim_link = sim_link
        return self

    # --- records ---------------------------------------------------------------------------

    def _put_json(self, kind: int, t_ns: int, obj: Any) -> None:
        R.put(self._buf, kind, t_ns,
              orjson.dumps(obj, default=str, option=orjson.OPT_SERIALIZE_NUMPY))

    def flush(self) -> None:
        """Hand what is packed to the writer (never blocks; a lagging writer is buffered)."""
        if self._pending:
            self._pack_frames(self.t_ns)
        if self._buf:
            data, self._buf = self._buf, bytearray()
            self.dropped += self._sink.write(data)
        self._steps = 0

    # --- hooks for links and parameters ---------------------------------------------------

    def _tap(self, direction: str, data: bytes, _msgs: list[Any] | None) -> None:
        """SimLink tap: keep the datagram; it is packed after the next actuator send."""
        self._pending.append((R.LINK_CODE["sim", direction], data))

    def mavlink(self, link: str, direction: str, frame: bytes, msg: Any = None) -> None:
        """Frames on another link (``gcs``, ``offboard``; one frame or one datagram),
        logged at the next step (``msg`` is accepted for symmetry; the writer decodes).
        A pymavlink message's frame is ``msg.get_msgbuf()``."""
        self._pending.append((R.LINK_CODE[link, direction], bytes(frame)))

    def _pack_frames(self, t_ns: int) -> None:
        pending, self._pending = self._pending, []
        buf = self._buf
        for code, data in pending:
            R.put(buf, R.K_FRAMES, t_ns, bytes((code,)) + data)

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
        if self._pending:
            self._pack_frames(self.t_ns)
        self._put_json(R.K_EVENT, self.t_ns, [level, text, name])
        self.flush()

    # --- per step ------------------------------------------------------------------------

    def _struct(self, has_cmd: bool, n_motors: int, n_keys: int) -> struct.Struct:
        key = (has_cmd, n_motors, n_keys)
        st = self._structs.get(key)
        if st is None:
            n = R.N_STATE + R.N_REF + (R.N_CMD + n_keys if has_cmd else 0) + n_motors + R.N_TAIL
            st = self._structs[key] = struct.Struct(f"<BB{n}d")
        return st

    def step(self, time_usec: int, armed: bool, state: VehicleState, ref: Reference,
             cmd: Command | None, motors: list[float], compute_us: float,
             lateness_us: float = 0.0, misses: int = 0) -> None:
        """Pack one control step (call it after the actuator frame was sent);
        ``misses``: the real-time clock's deadline misses so far."""
        t_ns = time_usec * 1000
        self.t_ns = t_ns
        now = time.perf_counter()
        period = now - self._last_wall if self._last_wall is not None else _NAN
        self._last_wall = now
        if self._pending:
            self._pack_frames(t_ns)
        s, r = state, ref
        vals = (*s.pos, *s.vel, *s.acc, *s.euler, *s.euler_rate, *s.euler_acc, s.omega_r,
                *r.pos, *r.vel, *r.acc, r.yaw, r.yaw_rate, r.yaw_acc)
        flags = R.F_ARMED if armed else 0
        n_keys = 0
        if cmd is not None:
            internals = cmd.internals
            keys = tuple(internals)
            if keys != self._keys:
                self._keys = keys
                self._put_json(R.K_KEYS, t_ns, keys)
            n_keys = len(keys)
            flags |= R.F_CMD
            vals += (cmd.thrust, *cmd.torque, *cmd.attitude_target, *internals.values())
        vals += (*motors, compute_us, lateness_us, period, misses)
        st = self._struct(cmd is not None, len(motors), n_keys)
        try:
            packed = st.pack(flags, len(motors), *vals)
        except struct.error:  # a value that is not a number (a user controller's internal)
            packed = st.pack(flags, len(motors), *map(_as_float, vals))
        R.put(self._buf, R.K_STEP, t_ns, packed)
        self._steps += 1
        if self._steps >= self._flush_steps or len(self._buf) > FLUSH_BYTES:
            self.flush()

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


def _as_float(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return _NAN
