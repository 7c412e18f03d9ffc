"""``FlightLog``: the one MCAP file a flight-controller run writes.

The flight controller calls it from its loop, so every method is cheap: JSON
by ``orjson`` (~0.5 µs for a 16-field message against ~5-7 µs for ``json``),
MCAP message records packed by :class:`fomav.log.mcapio.McapWriter`, chunks
compressed on a background thread, and optional per-topic decimation for
high-rate records (``rates``). ``bench/bench_log.py`` measures the cost.

Times are the sim clock in ns (``time_usec * 1000``). Topic names and schemas:
:mod:`fomav.log.topics`, :mod:`fomav.log.schemas` and ``docs/log.md``.
"""

from __future__ import annotations

import fnmatch
import os
import sys
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import orjson
from pymavlink.dialects.v20 import common as _mav

from fomav import __version__
from fomav.log import topics as T
from fomav.log.live import LiveServer, LiveWriter
from fomav.log.mcapio import McapWriter
from fomav.log.schemas import (
    FOMAV_SCHEMAS,
    encode_schema,
    foxglove_schema,
    infer_schema,
    mavlink_schema,
)
from mavshared.codec import Decoder

_DUMPS = orjson.dumps
_OPTS = orjson.OPT_SERIALIZE_NUMPY  # OPT_NON_STR_KEYS (slower) only when a record needs it
_OPTS_ANY_KEYS = _OPTS | orjson.OPT_NON_STR_KEYS

DEFAULT_RATES: dict[str, float | None] = {
    "/mavlink/sim/*": 50.0,  # decoded sim-link messages; raw frames are never decimated
    "/fc/params": None,  # every change: replay answers parameter requests from these
    "/fc/control": None,  # every step: sliding variables and control parts chatter
    "/fc/*": 100.0,
    "/sim/*": 100.0,
    "/pose/*": 50.0,
    "/tf*": 50.0,  # /tf (estimated) and /tf/truth
}
"""Maximum rate (Hz) per topic pattern unless ``rates`` is given; ``None`` = every message.
Why each: ``docs/log.md`` ("Rates"); the cost: ``python -m bench log``."""

LOG_LEVELS = {"unknown": 0, "debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}


def _default(obj: Any) -> Any:
    """orjson fallback: bytes (pymavlink char/uint8 arrays) and other odd values."""
    if isinstance(obj, bytes | bytearray):
        return obj.decode("latin-1").rstrip("\x00")
    if isinstance(obj, set | frozenset):
        return sorted(obj)
    if hasattr(obj, "tolist"):
        return obj.tolist()
    return str(obj)


def dumps(obj: Any) -> bytes:
    """Encode one message as JSON the way every fomav topic does."""
    try:
        return _DUMPS(obj, default=_default, option=_OPTS)
    except orjson.JSONEncodeError:  # e.g. int keys
        return _DUMPS(obj, default=_default, option=_OPTS_ANY_KEYS)


def frame_msgid(frame: bytes) -> int | None:
    """The message id of a MAVLink 1 or 2 frame, or None when ``frame`` is not one."""
    if len(frame) >= 12 and frame[0] == 0xFD:
        return frame[7] | (frame[8] << 8) | (frame[9] << 16)
    if len(frame) >= 8 and frame[0] == 0xFE:
        return frame[5]
    return None


def stamp(t_ns: int) -> dict[str, int]:
    """Foxglove ``time``: ``{sec, nsec}``."""
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


@dataclass(slots=True)
class _Chan:
    """A channel with its decimation state."""

    cid: int
    period_ns: int  # 0 = every message
    last_ns: int = -(2**63)


@dataclass(slots=True)
class _MavType:
    """Per (link, direction, msgid): decoded channel and the field names to copy."""

    chan: _Chan
    fields: tuple[str, ...]


_UNKNOWN = _MavType(_Chan(0, 0), ())  # a message id the dialect lacks: kept raw only


@dataclass(slots=True)
class _Link:
    """Per (link, direction): the raw channel and the decoded types by message id."""

    raw_cid: int
    types: dict[int, _MavType]


class FlightLog:
    """One run's MCAP log. Use as a context manager; see ``docs/log.md``.

    ``metadata``: named string maps stored as MCAP metadata (scenario, vehicle,
    gains...). ``rates``: maximum rate in Hz per topic (exact name or
    ``fnmatch`` pattern, first match wins; ``None`` or absent = every message;
    default :data:`DEFAULT_RATES`, ``{}`` logs everything); raw MAVLink frames
    are never decimated, so replay stays byte-exact.
    ``chunk_size`` (bytes) and ``flush_interval`` (s, log or wall time) bound
    what a crash can lose. ``decode_mavlink=False`` logs raw frames only.
    ``live``: a :class:`fomav.log.live.LiveServer` that serves the same channels to
    Foxglove clients; with ``path=None`` nothing is written to a file and a record
    no client subscribes to is not built. ``start_unix_ns``: the run's start on the
    wall clock (metadata ``fomav.start_unix_ns``; default: now).
    Thread-safe (one lock); bad frames are counted in :attr:`stats`, not raised.
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | None,
        *,
        metadata: Mapping[str, Mapping[str, Any]] | None = None,
        chunk_size: int = 256 * 1024,
        flush_interval: float | None = 0.5,
        rates: Mapping[str, float | None] | None = DEFAULT_RATES,
        decode_mavlink: bool = True,
        compression_level: int = 1,
        background: bool = True,
        command_line: Sequence[str] | None = None,
        live: LiveServer | None = None,
        start_unix_ns: int | None = None,
    ) -> None:
        self.path = Path(path) if path is not None else None
        mcap = None if path is None else McapWriter(
            path, library=f"{T.LIBRARY_PREFIX}{__version__}", chunk_size=chunk_size,
            flush_interval=flush_interval, compression_level=compression_level,
            background=background)
        if live is None and mcap is None:
            raise ValueError("FlightLog: no path and no live server: nowhere to write")
        self._w: Any = mcap if live is None else LiveWriter(live, mcap)
        # live only (no file): a record no client subscribes to is not built (wants, frames)
        self._live_only: LiveWriter | None = self._w if mcap is None else None
        if self._live_only is not None:
            self.wants = self._wants_live  # type: ignore[method-assign]
        self._lock = threading.Lock()
        self._rates = dict(rates or {})
        self._decode = decode_mavlink
        self._decoder = Decoder(numeric=True)  # the GCS telemetry by the tables too
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, _Chan] = {}
        self._links: dict[tuple[str, str], _Link] = {}
        # bad_frames: not a MAVLink frame (dropped); unknown_id: a frame of a message this
        # dialect lacks (e.g. PROTOCOL_VERSION, 300): kept raw, no decoded topic
        self.stats = {"bad_frames": 0, "undecodable": 0, "unknown_id": 0}
        cmd = list(command_line) if command_line is not None else sys.argv
        self._w.add_metadata(T.FOMAV_METADATA, {
            "version": __version__,
            "format": "fomav-log 1",
            "command_line": " ".join(cmd),
            "start_unix_ns": str(time.time_ns() if start_unix_ns is None else start_unix_ns),
        })
        for name, data in (metadata or {}).items():
            self._w.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    # --- context manager ---------------------------------------------------------------

    def __enter__(self) -> FlightLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Finish the file (last chunk, summary, indexes). Idempotent."""
        with self._lock:
            self._w.close()

    def flush(self) -> None:
        """Close the open chunk now (e.g. before a risky operation)."""
        with self._lock:
            self._w.flush()

    # --- channels -------------------------------------------------------------------------

    def _schema_id(self, name: str, schema: dict[str, Any]) -> int:
        sid = self._schema_ids.get(name)
        if sid is None:
            sid = self._schema_ids[name] = self._w.add_schema(name, "jsonschema",
                                                              encode_schema(schema))
        return sid

    def _period_ns(self, topic: str) -> int:
        if topic.endswith("/raw"):
            return 0
        for pattern, hz in self._rates.items():
            if topic == pattern or fnmatch.fnmatchcase(topic, pattern):
                return int(1e9 / hz) if hz else 0
        return 0

    def wants(self, topic: str, t_ns: int) -> bool:
        """Whether a record on ``topic`` at ``t_ns`` would be kept (skip building it if not)."""
        ch = self._channels.get(topic)
        if ch is None:
            return True
        return not ch.period_ns or t_ns - ch.last_ns >= ch.period_ns

    def next_due(self, topics: Iterable[str]) -> int:
        """The earliest log time at which :meth:`wants` can say yes for any of ``topics``
        (0: at any time, e.g. a topic without a channel yet or not decimated): a caller
        skips asking about each of them before it."""
        t = 2**63
        channels = self._channels
        for topic in topics:
            ch = channels.get(topic)
            if ch is None or not ch.period_ns:
                return 0
            due = ch.last_ns + ch.period_ns
            if due < t:
                t = due
        return t

    def _wants_live(self, topic: str, t_ns: int) -> bool:
        """:meth:`wants` without a file: also only while a client subscribes to ``topic``."""
        ch = self._channels.get(topic)
        if ch is None:
            return True  # its first record makes (and advertises) the channel
        return (not ch.period_ns or t_ns - ch.last_ns >= ch.period_ns) \
            and self._w.wanted(ch.cid)

    def _channel(self, topic: str, schema_name: str, schema: dict[str, Any]) -> _Chan:
        ch = self._channels.get(topic)
        if ch is None:
            cid = self._w.add_channel(topic, "json", self._schema_id(schema_name, schema))
            ch = self._channels[topic] = _Chan(cid, self._period_ns(topic))
        return ch

    def _due(self, ch: _Chan, t_ns: int) -> bool:
        """Decimation: True when ``ch`` may take a message at ``t_ns``."""
        if ch.period_ns and t_ns - ch.last_ns < ch.period_ns:
            return False
        ch.last_ns = t_ns
        return True

    # --- MAVLink ---------------------------------------------------------------------------

    def mavlink(self, link: str, direction: str, t_ns: int, frame: bytes, msg: Any = None) -> None:
        """Log one MAVLink frame seen on ``link`` going ``direction`` ('in' or 'out').

        The raw bytes always go to ``/mavlink/{link}/{direction}/raw``; the
        decoded message (``msg``: a codec named tuple or a pymavlink message;
        decoded here from ``frame`` when None) to ``.../{MSGNAME}``.
        """
        self.mavlink_frames(link, direction, t_ns, (frame,), (msg,))

    def mavlink_frames(self, link: str, direction: str, t_ns: int, frames: Sequence[bytes],
                       msgs: Sequence[Any] | None = None) -> None:
        """:meth:`mavlink` for several frames at one time (one datagram), under one lock.

        Decoded messages are built only when their topic's rate is due (a frame is
        decoded here then, unless ``msgs`` has it already)."""
        stats = self.stats
        live = self._live_only
        with self._lock:
            lk = self._links.get((link, direction))
            if lk is None:
                lk = self._link(link, direction)
            types = lk.types
            raw = []
            keep_raw = live is None or live.wanted(lk.raw_cid)
            for i, frame in enumerate(frames):
                msgid = frame_msgid(frame)
                if msgid is None:
                    stats["bad_frames"] += 1
                    continue
                if keep_raw:
                    raw.append(frame)
                if not self._decode:
                    continue
                mt = types.get(msgid)
                if mt is None:
                    mt = types[msgid] = self._mav_type(link, direction, msgid)
                if mt is _UNKNOWN:
                    stats["unknown_id"] += 1
                    continue
                ch = mt.chan
                if ch.period_ns and t_ns - ch.last_ns < ch.period_ns:
                    continue
                if live is not None and not live.wanted(ch.cid):
                    continue
                ch.last_ns = t_ns
                msg = msgs[i] if msgs is not None else None
                if msg is None:
                    decoded = self._decoder.feed(frame)
                    if not decoded:
                        stats["undecodable"] += 1
                        continue
                    msg = decoded[0]
                self._w.add_message(ch.cid, t_ns, dumps(_message_dict(msg, mt.fields)))
            if raw:
                self._w.add_raw(lk.raw_cid, t_ns, raw)

    def _link(self, link: str, direction: str) -> _Link:
        ch = self._channel(T.raw_topic(link, direction), "fomav.MavlinkRaw",
                           FOMAV_SCHEMAS["fomav.MavlinkRaw"])
        lk = self._links[(link, direction)] = _Link(ch.cid, {})
        return lk

    def _mav_type(self, link: str, direction: str, msgid: int) -> _MavType:
        """The decoded topic of ``msgid`` on one link and direction (its channel is made
        when the first message is due), or :data:`_UNKNOWN` for an id pymavlink lacks."""
        cls = _mav.mavlink_map.get(msgid)
        if cls is None:
            return _UNKNOWN
        ch = self._channel(T.mavlink_topic(link, direction, cls.msgname),
                           f"mavlink.{cls.msgname}", mavlink_schema(msgid))
        return _MavType(ch, tuple(cls.fieldnames))

    # --- records ---------------------------------------------------------------------------

    def record(self, topic: str, t_ns: int, obj: Mapping[str, Any],
               schema_name: str | None = None) -> None:
        """Log a JSON record (controller internals, estimator, truth, timing...).

        ``schema_name`` one of ``fomav.*`` in :data:`FOMAV_SCHEMAS` uses that
        schema; anything else gets a schema inferred from this first object.
        """
        with self._lock:
            ch = self._channels.get(topic)
            if ch is None:
                name = schema_name or topic
                schema = FOMAV_SCHEMAS.get(name) or infer_schema(name, dict(obj))
                ch = self._channel(topic, name, schema)
            if self._due(ch, t_ns):
                self._w.add_message(ch.cid, t_ns, dumps(obj))

    def _foxglove(self, topic: str, kind: str, t_ns: int, obj: dict[str, Any]) -> None:
        with self._lock:
            ch = self._channels.get(topic)
            if ch is None:
                ch = self._channel(topic, f"foxglove.{kind}", foxglove_schema(kind))
            if self._due(ch, t_ns):
                self._w.add_message(ch.cid, t_ns, dumps(obj))

    def pose(self, topic: str, t_ns: int, frame_id: str, position: Sequence[float],
             quaternion: Sequence[float]) -> None:
        """``foxglove.PoseInFrame``; ``quaternion`` is ``(w, x, y, z)`` as in mavshared.frames."""
        w, x, y, z = quaternion
        self._foxglove(topic, "PoseInFrame", t_ns, {
            "timestamp": stamp(t_ns),
            "frame_id": frame_id,
            "pose": {
                "position": {"x": position[0], "y": position[1], "z": position[2]},
                "orientation": {"x": x, "y": y, "z": z, "w": w},
            },
        })

    def transform(self, t_ns: int, parent_frame_id: str, child_frame_id: str,
                  translation: Sequence[float], rotation: Sequence[float],
                  topic: str = T.TF) -> None:
        """``foxglove.FrameTransform`` (child in parent); ``rotation`` is ``(w, x, y, z)``."""
        w, x, y, z = rotation
        self._foxglove(topic, "FrameTransform", t_ns, {
            "timestamp": stamp(t_ns),
            "parent_frame_id": parent_frame_id,
            "child_frame_id": child_frame_id,
            "translation": {"x": translation[0], "y": translation[1], "z": translation[2]},
            "rotation": {"x": x, "y": y, "z": z, "w": w},
        })

    def location_fix(self, t_ns: int, latitude: float, longitude: float, altitude: float, *,
                     frame_id: str = "gps", covariance: Sequence[float] | None = None,
                     covariance_type: int = 0, topic: str = T.GPS) -> None:
        """``foxglove.LocationFix`` (degrees, metres; covariance ENU row-major, 9 values)."""
        self._foxglove(topic, "LocationFix", t_ns, {
            "timestamp": stamp(t_ns),
            "frame_id": frame_id,
            "latitude": latitude,
            "longitude": longitude,
            "altitude": altitude,
            "position_covariance": list(covariance) if covariance is not None else [0.0] * 9,
            "position_covariance_type": covariance_type,
        })

    def event(self, level: int | str, message: str, t_ns: int, *, name: str = "fomav",
              file: str = "", line: int = 0, topic: str = T.EVENTS) -> None:
        """``foxglove.Log``: ``level`` 0-5 or one of :data:`LOG_LEVELS` ('info', 'error'...)."""
        lvl = LOG_LEVELS.get(level.lower(), 0) if isinstance(level, str) else int(level)
        self._foxglove(topic, "Log", t_ns, {
            "timestamp": stamp(t_ns), "level": lvl, "message": message,
            "name": name, "file": file, "line": line,
        })

    def metadata(self, name: str, data: Mapping[str, Any]) -> None:
        """MCAP metadata record (values stored as strings)."""
        with self._lock:
            self._w.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    # --- conveniences for the flight controller ---------------------------------------------

    def control_step(self, t_ns: int, state: Any, reference: Any, command: Any) -> None:
        """One control step from :mod:`fomav.control.base` objects (``VehicleState``,
        ``Reference``, ``Command``) to ``/fc/state``, ``/fc/reference``, ``/fc/control``."""
        if self.wants(T.STATE, t_ns):
            self.record(T.STATE, t_ns, state_dict(state), "fomav.VehicleState")
        if self.wants(T.REFERENCE, t_ns):
            self.record(T.REFERENCE, t_ns, reference_dict(reference), "fomav.Reference")
        if self.wants(T.CONTROL, t_ns):
            self.control(t_ns, command)

    def control(self, t_ns: int, command: Any) -> None:
        """``/fc/control`` of one :class:`~fomav.control.base.Command` (internals as keys)."""
        internals = command.internals
        self.control_values(t_ns, command.thrust, command.torque, command.attitude_target,
                            internals.keys(), internals.values())

    def control_values(self, t_ns: int, thrust: float, torque: Sequence[float],
                       attitude_target: Sequence[float], keys: Iterable[str],
                       values: Iterable[Any]) -> None:
        """``/fc/control`` from a command's parts, its internals as keys and values (one
        dict and one orjson call)."""
        with self._lock:
            ch = self._channels.get(T.CONTROL)
            if ch is None:
                ch = self._channel(T.CONTROL, "fomav.Control", FOMAV_SCHEMAS["fomav.Control"])
            if self._due(ch, t_ns):
                d = {"thrust": thrust, "torque": torque, "attitude_target": attitude_target}
                d.update(zip(keys, values, strict=True))
                self._w.add_message(ch.cid, t_ns, dumps(d))

    def param(self, t_ns: int, name: str, value: float, mav_type: int) -> None:
        """A parameter value (log every parameter at start, then each change)."""
        self.record(T.PARAMS, t_ns, {"name": name, "value": value, "type": mav_type},
                    "fomav.ParamChange")


def state_dict(state: Any) -> dict[str, Any]:
    """``fomav.VehicleState`` record of a :class:`fomav.control.base.VehicleState`."""
    return {"pos": state.pos, "vel": state.vel, "acc": state.acc, "euler": state.euler,
            "euler_rate": state.euler_rate, "euler_acc": state.euler_acc,
            "omega_r": state.omega_r}


def reference_dict(ref: Any) -> dict[str, Any]:
    """``fomav.Reference`` record of a :class:`fomav.control.base.Reference`."""
    return {"pos": ref.pos, "vel": ref.vel, "acc": ref.acc, "yaw": ref.yaw,
            "yaw_rate": ref.yaw_rate, "yaw_acc": ref.yaw_acc}


def _message_dict(msg: Any, fields: tuple[str, ...]) -> dict[str, Any]:
    """Decoded-message JSON object: header ids, then the fields in pymavlink's order."""
    if isinstance(msg, tuple):  # mavshared.codec hot tuple: msgid, sysid, compid, seq, fields...
        d = {"_sysid": msg[1], "_compid": msg[2]}
        d.update(zip(fields, msg[4:], strict=False))
        return d
    d = {"_sysid": msg.get_srcSystem(), "_compid": msg.get_srcComponent()}
    for f in fields:
        d[f] = getattr(msg, f)
    return d
