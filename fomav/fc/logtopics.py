"""The log writer's side: the FC's records (:mod:`fomav.fc.logrecords`) into topics.

:class:`LogRecorder` runs in the writer process (or in the FC's, for tests) and
writes through :class:`fomav.log.FlightLog`: decimation by ``FlightLog.wants``
(records it will not keep are never built), truth and GPS decoded from the
logged sim-link frames, arming changes and deadline misses as events.
Topics and rates: ``docs/log.md``.
"""

from __future__ import annotations

import struct
from typing import Any

import orjson

from fomav.control.base import Reference, VehicleState
from fomav.fc import logrecords as R
from fomav.fc.logspec import WriterSpec
from fomav.fc.sources import Home, truth_pose
from fomav.log import FlightLog
from fomav.log import topics as T
from fomav.log.writer import frame_msgid, reference_dict, state_dict
from mavshared import frames as fr
from mavshared.codec import MSG_HIL_GPS, MSG_HIL_STATE_QUATERNION, MSG_ODOMETRY, Decoder

MISS_EVENT_PERIOD_NS = 1_000_000_000  # at most one deadline-miss event per sim second
_NAN = float("nan")
_SAT_EPS = 1e-9
# the decimated topics of a step (FlightLog.next_due: none is due before it) and of truth
_STEP_TOPICS = (T.STATE, T.REFERENCE, T.MOTORS, T.TIMING, T.POSE_ESTIMATED, T.TF)
_TRUTH_TOPICS = (T.TRUTH, T.POSE_TRUTH, T.TF_TRUTH)


class BadRecord(Exception):
    """A record :meth:`LogRecorder.feed` cannot read (a corrupt spool): at byte ``at`` of
    the buffer it was given, and why; every record before it is in the log."""

    def __init__(self, at: int, why: str) -> None:
        super().__init__(why)
        self.at = at


# What a record whose bytes are not what its kind says raises in its handler.
_UNREADABLE = (struct.error, ValueError, IndexError, KeyError, TypeError, ArithmeticError)


def split_frames(data: bytes) -> list[bytes]:
    """The MAVLink 2 frames of one datagram (the sim packs several into one), by length."""
    out = []
    i, n = 0, len(data)
    while i + 12 <= n and data[i] == 0xFD:
        end = i + 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
        if end > n:
            break
        out.append(data[i:end])
        i = end
    if i < n:
        out.append(data[i:])  # not a frame: the writer counts it as bad
    return out


class LogRecorder:
    """The writer's side: FC records into topics of a :class:`~fomav.log.FlightLog`."""

    def __init__(self, log: FlightLog, home: Home, nominal: float | None):
        self.log = log
        self.home = home
        self.nominal = nominal
        self.live: Any = None  # the live view's LiveServer (from_spec), if any
        self.decoder = Decoder()
        self.keys: tuple[str, ...] = ()
        self._truth_frame: bytes | None = None  # the latest truth frame (decoded when due)
        self._truth_msg: Any = None  # ... decoded, until the next one comes
        self._truth_odometry = False
        self._unpack: dict[int, struct.Struct] = {}
        self._armed: bool | None = None
        self._period_max = 0.0
        self._misses = 0
        self._miss_event_ns = -MISS_EVENT_PERIOD_NS
        self._quiet_until = 0  # log time before which no decimated step topic is due
        self._handlers = {R.K_FRAMES: self._frames, R.K_STEP: self._step,
                          R.K_KEYS: self._set_keys, R.K_EVENT: self._event,
                          R.K_PARAM: self._param, R.K_META: self._meta}

    @classmethod
    def from_spec(cls, spec: WriterSpec) -> LogRecorder:
        """The file and the live view's server (started first: its address may be taken,
        a :class:`~fomav.errors.UserError`, and then no file is begun)."""
        live = None
        if spec.live is not None:
            from fomav.log.live import LiveServer

            live = LiveServer(*spec.live)
        spec.resolve()
        log = FlightLog(spec.path, metadata=spec.metadata, command_line=spec.command_line,
                        live=live, start_unix_ns=spec.start_unix_ns, **spec.writer)
        rec = cls(log, Home(*spec.home), spec.nominal)
        rec.live = live
        return rec

    def feed(self, buf: bytearray | bytes) -> int:
        """Handle every complete record in ``buf``; returns the bytes used (a record cut
        by the hand-over's chunking waits for the next read). A record that does not read
        raises :class:`BadRecord`."""
        off, n, size = 0, len(buf), R.HDR.size
        unpack = R.HDR.unpack_from
        handlers = self._handlers
        view = memoryview(buf)
        try:
            while off + size <= n:
                kind, length, t_ns = unpack(buf, off)
                end = off + size + length
                if end > n:
                    break
                handler = handlers.get(kind)
                if handler is None:
                    raise BadRecord(off, f"unknown record kind {kind}")
                try:
                    handler(t_ns, bytes(view[off + size:end]))
                except _UNREADABLE as exc:
                    raise BadRecord(off, f"record kind {kind} of {length} bytes does not read "
                                         f"({type(exc).__name__}: {exc})") from None
                off = end
        finally:
            view.release()
        return off

    def close(self) -> None:
        """Finish the file; stop the live view, with one line on what its clients did."""
        self.log.close()
        if self.live is not None:
            print(f"fc: {self.live.report()}", flush=True)

    # --- record kinds ---------------------------------------------------------------------

    def _frames(self, t_ns: int, payload: bytes) -> None:
        """One datagram: every frame raw (decoded topics as their rates fall due, decoded
        by the log); on the sim link the latest truth frame is kept (decoded only when a
        truth record is due) and each GPS fix becomes ``/gps``."""
        link, direction = R.CODE_LINK[payload[0]]
        frames = split_frames(payload[1:])
        self.log.mavlink_frames(link, direction, t_ns, frames)
        if link != "sim" or direction != "in":
            return
        for f in frames:
            mid = frame_msgid(f)
            if mid == MSG_ODOMETRY or (mid == MSG_HIL_STATE_QUATERNION
                                       and not self._truth_odometry):
                if self._truth_frame is None:
                    self._quiet_until = 0  # the truth topics are due now
                self._truth_frame, self._truth_msg = f, None
                self._truth_odometry = self._truth_odometry or mid == MSG_ODOMETRY
            elif mid == MSG_HIL_GPS:
                for m in self.decoder.feed(f):
                    self._gps(t_ns, m)

    def _gps(self, t_ns: int, m: Any) -> None:
        if m.fix_type < 2:
            return
        ok = m.eph != 65535 and m.epv != 65535
        h, v = (m.eph * 0.01) ** 2, (m.epv * 0.01) ** 2
        self.log.location_fix(t_ns, m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3,
                              covariance=(h, 0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, v) if ok
                              else None, covariance_type=1 if ok else 0)

    def _set_keys(self, _t_ns: int, payload: bytes) -> None:
        self.keys = tuple(orjson.loads(payload))

    def _event(self, t_ns: int, payload: bytes) -> None:
        level, text, *name = orjson.loads(payload)
        self.log.event(level, text, t_ns, name=name[0] if name else "fc")

    def _param(self, t_ns: int, payload: bytes) -> None:
        name, value, kind = orjson.loads(payload)
        self.log.param(t_ns, name, value, kind)

    def _meta(self, _t_ns: int, payload: bytes) -> None:
        name, data = orjson.loads(payload)
        self.log.metadata(name, data)

    def _step(self, t_ns: int, payload: bytes) -> None:
        """One control step's topics, each built only when its rate is due (``wants``)."""
        flags, n_motors = payload[0], payload[1]
        st = self._unpack.get(len(payload))
        if st is None:
            st = self._unpack[len(payload)] = struct.Struct(f"<{(len(payload) - 2) // 8}d")
        v = st.unpack_from(payload, 2)
        log = self.log
        wants = log.wants
        armed = bool(flags & R.F_ARMED)
        if armed != self._armed:
            if self._armed is not None or armed:
                log.event("info", "armed" if armed else "disarmed", t_ns, name="fc")
            self._armed = armed
        i = R.N_STATE + R.N_REF
        if flags & R.F_CMD:
            k = len(self.keys)
            if wants(T.CONTROL, t_ns):
                log.control_values(t_ns, v[i], v[i + 1:i + 4], v[i + 4:i + 7], self.keys,
                                   v[i + 7:i + 7 + k])
            i += R.N_CMD + k
        if t_ns < self._quiet_until:  # none of the decimated topics below is due
            tail = i + n_motors
            compute_us, lateness_us, period, misses = v[tail:tail + R.N_TAIL]
            self._timing(t_ns, period, compute_us, lateness_us, int(misses))
            return
        if wants(T.STATE, t_ns):
            log.record(T.STATE, t_ns, state_dict(VehicleState(
                t_ns * 1e-9, v[0:3], v[3:6], v[6:9], v[9:12], v[12:15], v[15:18], v[18])),
                "fomav.VehicleState")
        if wants(T.REFERENCE, t_ns):
            log.record(T.REFERENCE, t_ns, reference_dict(Reference(
                v[19:22], v[22:25], v[25:28], v[28], v[29], v[30])), "fomav.Reference")
        motors = v[i:i + n_motors]
        if wants(T.MOTORS, t_ns):
            log.record(T.MOTORS, t_ns, {
                "commands": motors,
                "saturated": [u <= _SAT_EPS or u >= 1.0 - _SAT_EPS for u in motors]},
                "fomav.Motors")
        compute_us, lateness_us, period, misses = v[i + n_motors:i + n_motors + R.N_TAIL]
        self._timing(t_ns, period, compute_us, lateness_us, int(misses))
        if wants(T.POSE_ESTIMATED, t_ns) or wants(T.TF, t_ns):
            pos = v[0:3]
            q = fr.euler_to_quat(*v[9:12])
            log.pose(T.POSE_ESTIMATED, t_ns, T.WORLD_FRAME, pos, q)
            log.transform(t_ns, T.WORLD_FRAME, T.BODY_FRAME, pos, q)
        if self._truth_frame is not None:
            self._truth_records(t_ns)
            self._quiet_until = log.next_due(_STEP_TOPICS + _TRUTH_TOPICS)
        else:
            self._quiet_until = log.next_due(_STEP_TOPICS)

    def _timing(self, t_ns: int, period: float, compute_us: float, lateness_us: float,
                misses: int) -> None:
        if period > self._period_max:
            self._period_max = period
        if misses > self._misses:
            if t_ns - self._miss_event_ns >= MISS_EVENT_PERIOD_NS:
                self.log.event("warning", f"deadline missed ({misses} in total)", t_ns,
                               name="fc")
                self._miss_event_ns = t_ns
            self._misses = misses
        if not self.log.wants(T.TIMING, t_ns):
            return
        nominal = self.nominal
        self.log.record(T.TIMING, t_ns, {
            "period": period,
            "jitter": period - nominal if nominal is not None else _NAN,
            "compute": compute_us * 1e-6,
            "deadline_misses": misses,
            "lateness": lateness_us * 1e-6,
            "period_max": self._period_max,  # longest period since the last record
        }, "fomav.LoopTiming")
        self._period_max = 0.0

    def _truth_records(self, t_ns: int) -> None:
        log = self.log
        wants = log.wants
        need_truth = wants(T.TRUTH, t_ns)
        need_pose = wants(T.POSE_TRUTH, t_ns) or wants(T.TF_TRUTH, t_ns)
        if not (need_truth or need_pose):
            return
        if self._truth_msg is None:
            msgs = self.decoder.feed(self._truth_frame)
            if not msgs:
                return
            self._truth_msg = msgs[0]
        q, pos, vel, omega = truth_pose(self._truth_msg, self.home)
        if need_truth:
            log.record(T.TRUTH, t_ns, {"pos": pos, "vel": vel, "euler": fr.quat_to_euler(q),
                                       "rates": omega}, "fomav.Truth")
        if need_pose:
            log.pose(T.POSE_TRUTH, t_ns, T.WORLD_FRAME, pos, q)
            log.transform(t_ns, T.WORLD_FRAME, T.TRUTH_BODY_FRAME, pos, q, topic=T.TF_TRUTH)
