"""A fast MAVLink 2 codec for the sim link's hot messages; pymavlink handles the rest.

Why: pymavlink's object model costs 15-40 µs per pack + parse, a precompiled
``struct`` codec 2-7 µs (docs/architecture.md, "Placement and waiting"), and the lockstep
loop sends three messages per step. pymavlink stays the reference: every field
order, array length and ``crc_extra`` below is read from its
``MAVLink_*_message`` classes at import time, the bytes are identical to what
pymavlink packs (tests/test_codec.py checks this), and any other valid MAVLink 2
message is decoded by pymavlink so nothing valid is lost.

Hot messages: HEARTBEAT (0), HIL_ACTUATOR_CONTROLS (93), HIL_SENSOR (107),
HIL_GPS (113), HIL_STATE_QUATERNION (115), ODOMETRY (331: the same truth in float
fields, which ``fomav fc --truth`` flies on; docs/sitl.md).

* :class:`Encoder` ``(sysid, compid)``: one method per hot message taking the
  fields in pymavlink's ``*_encode`` argument order (keywords work too), each
  returning one framed ``bytes``; :meth:`Encoder.encode` frames any pymavlink
  message with the same sequence counter.
* :class:`Decoder` ``(accept_sysids=None)``: :meth:`Decoder.feed` takes one UDP
  datagram (which may hold several frames) and returns the messages in it. Hot
  messages come back as named tuples (``msgid``, ``sysid``, ``compid``, ``seq``
  then the fields in pymavlink's ``fieldnames`` order, arrays as tuples; they
  also answer ``get_type()`` like pymavlink's messages); the others as
  pymavlink messages. Anything malformed is counted in :attr:`Decoder.stats`
  and dropped, never raised.

A datagram is parsed on its own: a frame cut at the end of a datagram is
counted as truncated (UDP keeps frames whole; nobody splits them). After a bad
CRC the parser resynchronises on the next byte, so a corrupt or cut frame
cannot swallow a good frame that follows it in the same datagram; the bytes
scanned on the way count as garbage.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as _mav

try:  # pymavlink depends on fastcrc (C); keep a pure-Python fallback all the same
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx_fast
except ImportError:  # pragma: no cover - exercised only without fastcrc
    _mcrf4xx_fast = None

# --- identities on the sim link (documented in docs/mavlink.md) ------------------

AUTOPILOT_SYSID = 1
AUTOPILOT_COMPID = _mav.MAV_COMP_ID_AUTOPILOT1  # 1
SIM_SYSID = 1
# The common dialect has no simulator component id; PX4's SITL accepts any.
# MAV_COMP_ID_USER1 (25) is the first id reserved for private components.
SIM_COMPID = _mav.MAV_COMP_ID_USER1

MAVLINK_VERSION = 3  # HEARTBEAT.mavlink_version as the spec prescribes

MSG_HEARTBEAT = _mav.MAVLINK_MSG_ID_HEARTBEAT
MSG_HIL_ACTUATOR_CONTROLS = _mav.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
MSG_HIL_SENSOR = _mav.MAVLINK_MSG_ID_HIL_SENSOR
MSG_HIL_GPS = _mav.MAVLINK_MSG_ID_HIL_GPS
MSG_HIL_STATE_QUATERNION = _mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
MSG_ODOMETRY = _mav.MAVLINK_MSG_ID_ODOMETRY

LOCKSTEP_FLAG = _mav.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP  # flags bit 0
ARMED_FLAG = _mav.MAV_MODE_FLAG_SAFETY_ARMED  # mode / base_mode bit 7

# --- framing constants -----------------------------------------------------------

STX_V2 = 0xFD
STX_V1 = 0xFE
HEADER_LEN_V2 = 10
HEADER_LEN_V1 = 6
CRC_LEN = 2
SIGNATURE_LEN = 13
IFLAG_SIGNED = 0x01

_BYTE = tuple(bytes((b,)) for b in range(256))  # crc_extra as a 1-byte string, made once
_HDR = struct.Struct("<BBBBBBHB")  # header after STX: len, incompat, compat, seq, sys, comp, id
_CRC = struct.Struct("<H")


# --- CRC-16/MCRF4XX (X.25) -------------------------------------------------------

def _make_crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0x8408 if crc & 1 else crc >> 1
        table.append(crc)
    return tuple(table)


_CRC_TABLE = _make_crc_table()


def _mcrf4xx_py(data: bytes, crc: int = 0xFFFF) -> int:
    table = _CRC_TABLE
    for b in data:
        crc = (crc >> 8) ^ table[(crc ^ b) & 0xFF]
    return crc


mcrf4xx = _mcrf4xx_fast or _mcrf4xx_py
"""``mcrf4xx(data, crc=0xFFFF) -> int``: MAVLink's checksum (CRC-16/MCRF4XX)."""


# --- message specs from pymavlink ---------------------------------------------------

class MsgSpec(NamedTuple):
    """What the codec needs of one message, read from pymavlink's class."""

    msgid: int
    name: str
    crc_extra: int
    fieldnames: tuple[str, ...]  # pymavlink's argument order (XML order)
    wire_order: tuple[str, ...]  # payload order (sorted by type size, extensions last)
    array_lengths: dict[str, int]  # 0 = scalar
    struct: struct.Struct  # the whole payload, extensions included

    @property
    def max_len(self) -> int:
        return self.struct.size


def spec_of(cls: type) -> MsgSpec:
    """Build the :class:`MsgSpec` of a pymavlink ``MAVLink_*_message`` class."""
    # pymavlink lists array_lengths in wire order (ordered_fieldnames)
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    return MsgSpec(
        msgid=cls.id,
        name=cls.msgname,
        crc_extra=cls.crc_extra,
        fieldnames=tuple(cls.fieldnames),
        wire_order=tuple(cls.ordered_fieldnames),
        array_lengths=lengths,
        struct=struct.Struct(cls.unpacker.format),
    )


_HOT_CLASSES = (
    _mav.MAVLink_heartbeat_message,
    _mav.MAVLink_hil_actuator_controls_message,
    _mav.MAVLink_hil_sensor_message,
    _mav.MAVLink_hil_gps_message,
    _mav.MAVLink_hil_state_quaternion_message,
    _mav.MAVLink_odometry_message,
)
HOT_SPECS: dict[int, MsgSpec] = {c.id: spec_of(c) for c in _HOT_CLASSES}

# crc_extra of every message pymavlink knows: the CRC of any frame can be checked.
CRC_EXTRA: dict[int, int] = {mid: cls.crc_extra for mid, cls in _mav.mavlink_map.items()}

# Defaults for trailing arguments, where the spec has an obvious "not set" value.
_DEFAULTS: dict[int, dict[str, str]] = {
    MSG_HEARTBEAT: {"mavlink_version": str(MAVLINK_VERSION)},
    MSG_HIL_SENSOR: {"id": "0"},
    MSG_HIL_GPS: {"id": "0", "yaw": "0"},
}


# --- code generation: one straight-line function per message ------------------------
# Generated once at import from the specs above, so the hot path is a single
# struct.pack / unpack call with no per-field loops or dict look-ups.

def _flat_args(spec: MsgSpec) -> list[str]:
    """Payload values in wire order, arrays expanded element by element."""
    out = []
    for name in spec.wire_order:
        n = spec.array_lengths[name]
        out.extend([f"{name}[{i}]" for i in range(n)] if n else [name])
    return out


def _fit(values: Sequence[float], n: int) -> tuple[float, ...]:
    """Pad an array field with zeros to its length (more than ``n`` is an error)."""
    if len(values) > n:
        raise ValueError(f"array field holds at most {n} values, got {len(values)}")
    return tuple(values) + (0,) * (n - len(values))


def _gen_encoder_method(spec: MsgSpec) -> Any:
    defaults = _DEFAULTS.get(spec.msgid, {})
    params = ", ".join(
        f"{f}={defaults[f]}" if f in defaults else f for f in spec.fieldnames
    )
    pads = "".join(
        f"    if len({f}) != {n}:\n        {f} = _fit({f}, {n})\n"
        for f, n in spec.array_lengths.items()
        if n
    )
    src = (
        f"def {spec.name.lower()}(self, {params}):\n"
        + pads
        + f"    return self._frame({spec.msgid}, {spec.crc_extra},"
        f" _pack({', '.join(_flat_args(spec))}))\n"
    )
    namespace: dict[str, Any] = {"_pack": spec.struct.pack, "_fit": _fit}
    exec(compile(src, f"<codec {spec.name} encoder>", "exec"), namespace)
    fn = namespace[spec.name.lower()]
    fn.__doc__ = f"Frame {spec.name} ({spec.msgid}); arguments as pymavlink's ``*_encode``."
    return fn


def _gen_tuple_type(spec: MsgSpec) -> type:
    fields = [("msgid", int), ("sysid", int), ("compid", int), ("seq", int)]
    fields += [(f, Any) for f in spec.fieldnames]
    base = NamedTuple(_camel(spec.name), fields)  # type: ignore[misc]
    name = spec.name
    msgid = spec.msgid
    cls = type(
        base.__name__,
        (base,),
        {
            "__slots__": (),
            "msgname": name,
            "get_type": lambda self: name,
            "get_msgId": lambda self: msgid,
            "get_srcSystem": lambda self: self.sysid,
            "get_srcComponent": lambda self: self.compid,
            "get_seq": lambda self: self.seq,
            "to_dict": lambda self: {"mavpackettype": name, **self._asdict()},
            "__doc__": f"Decoded {name} ({msgid}): header fields, then pymavlink's fields.",
        },
    )
    cls.__module__ = __name__
    return cls


def _camel(name: str) -> str:
    return "".join(part.capitalize() for part in name.split("_"))


def _gen_decoder(spec: MsgSpec, cls: type) -> Any:
    """``dec(sysid, compid, seq, payload_full_length) -> cls``."""
    index: dict[str, str] = {}
    pos = 0
    for name in spec.wire_order:
        n = spec.array_lengths[name]
        if n:
            index[name] = "(" + ", ".join(f"v[{pos + i}]" for i in range(n)) + ")"
            pos += n
        else:
            index[name] = f"v[{pos}]"
            pos += 1
    values = ", ".join(index[f] for f in spec.fieldnames)
    src = (
        "def dec(sysid, compid, seq, payload):\n"
        "    v = _unpack(payload)\n"
        f"    return _new(_cls, ({spec.msgid}, sysid, compid, seq, {values}))\n"
    )
    namespace: dict[str, Any] = {"_unpack": spec.struct.unpack, "_new": tuple.__new__, "_cls": cls}
    exec(compile(src, f"<codec {spec.name} decoder>", "exec"), namespace)
    return namespace["dec"]


HOT_TYPES: dict[int, type] = {mid: _gen_tuple_type(s) for mid, s in HOT_SPECS.items()}
Heartbeat = HOT_TYPES[MSG_HEARTBEAT]
HilActuatorControls = HOT_TYPES[MSG_HIL_ACTUATOR_CONTROLS]
HilSensor = HOT_TYPES[MSG_HIL_SENSOR]
HilGps = HOT_TYPES[MSG_HIL_GPS]
HilStateQuaternion = HOT_TYPES[MSG_HIL_STATE_QUATERNION]
Odometry = HOT_TYPES[MSG_ODOMETRY]

# msgid -> (decoder, full payload length)
_HOT_DECODERS: dict[int, tuple[Any, int]] = {
    mid: (_gen_decoder(s, HOT_TYPES[mid]), s.max_len) for mid, s in HOT_SPECS.items()
}


# --- encoder --------------------------------------------------------------------------

class Encoder:
    """Frames messages from one sender ``(sysid, compid)`` with its own sequence counter.

    The hot-message methods (``heartbeat``, ``hil_actuator_controls``,
    ``hil_sensor``, ``hil_gps``, ``hil_state_quaternion``) are generated from
    pymavlink's specs; their signatures are pymavlink's ``*_encode`` ones.
    """

    __slots__ = ("sysid", "compid", "seq", "_mav")

    def __init__(self, sysid: int = AUTOPILOT_SYSID, compid: int = AUTOPILOT_COMPID) -> None:
        if not (0 <= sysid <= 255 and 0 <= compid <= 255):
            raise ValueError(f"sysid and compid must be 0..255, got {sysid}, {compid}")
        self.sysid = sysid
        self.compid = compid
        self.seq = 0
        self._mav: _mav.MAVLink | None = None

    def _frame(self, msgid: int, crc_extra: int, payload: bytes) -> bytes:
        """MAVLink 2 frame: trailing zero bytes of the payload dropped, at least one kept."""
        body = payload.rstrip(b"\x00") or b"\x00"
        seq = self.seq
        self.seq = (seq + 1) & 0xFF
        frame = _HDR.pack(
            len(body), 0, 0, seq, self.sysid, self.compid, msgid & 0xFFFF, msgid >> 16
        )
        frame += body
        return b"\xfd" + frame + _CRC.pack(mcrf4xx(frame + _BYTE[crc_extra], 0xFFFF))

    def encode(self, msg: _mav.MAVLink_message) -> bytes:
        """Frame any pymavlink message (cold path) with this sender's ids and sequence."""
        if self._mav is None:
            self._mav = _mav.MAVLink(None, srcSystem=self.sysid, srcComponent=self.compid)
        self._mav.seq = self.seq
        buf = msg.pack(self._mav)
        self.seq = (self.seq + 1) & 0xFF
        return buf


for _spec in HOT_SPECS.values():
    setattr(Encoder, _spec.name.lower(), _gen_encoder_method(_spec))


# --- decoder --------------------------------------------------------------------------

class DecoderStats:
    """Counters of what a :class:`Decoder` accepted and dropped."""

    __slots__ = (
        "datagrams", "frames", "hot", "other", "bad_crc", "truncated", "garbage_bytes",
        "mavlink1", "unknown_id", "foreign_sysid", "signed", "bad_flags", "decode_errors",
        "seq_lost",
    )

    def __init__(self) -> None:
        for name in self.__slots__:
            setattr(self, name, 0)

    @property
    def dropped(self) -> int:
        """Frames (or garbage runs) dropped, garbage counted per byte."""
        return (
            self.bad_crc + self.truncated + self.garbage_bytes + self.mavlink1
            + self.unknown_id + self.foreign_sysid + self.signed + self.bad_flags
            + self.decode_errors
        )

    def as_dict(self) -> dict[str, int]:
        return {name: getattr(self, name) for name in self.__slots__}

    def __repr__(self) -> str:
        return "DecoderStats(" + ", ".join(f"{k}={v}" for k, v in self.as_dict().items()) + ")"


class Decoder:
    """Decodes datagrams into messages; counts and drops everything malformed.

    ``accept_sysids``: if given, frames from other system ids are counted in
    ``stats.foreign_sysid`` and dropped. Signed frames are not verified and are
    dropped (``stats.signed``): the sim link is unsigned. ``stats.seq_lost``
    estimates frames lost from sequence gaps per ``(sysid, compid)``.
    """

    __slots__ = ("accept", "stats", "_mav", "_last_seq")

    def __init__(self, accept_sysids: Iterable[int] | None = None) -> None:
        self.accept = frozenset(accept_sysids) if accept_sysids is not None else None
        self.stats = DecoderStats()
        self._mav = _mav.MAVLink(None)
        self._last_seq: dict[int, int] = {}

    def feed(self, datagram: bytes | bytearray | memoryview) -> list[Any]:
        """All valid, accepted messages in one datagram, in order."""
        data = datagram if type(datagram) is bytes else bytes(datagram)
        st = self.stats
        st.datagrams += 1
        out: list[Any] = []
        n = len(data)
        i = 0
        while i < n:
            stx = data[i]
            if stx == STX_V2:
                i = self._frame_v2(data, i, n, out)
            elif stx == STX_V1 and self._is_v1_frame(data, i, n):
                st.mavlink1 += 1
                i += HEADER_LEN_V1 + data[i + 1] + CRC_LEN
            else:
                st.garbage_bytes += 1
                i += 1
        return out

    def _frame_v2(self, data: bytes, i: int, n: int, out: list[Any]) -> int:
        """Handle the frame starting at ``data[i]``; return the index after it."""
        st = self.stats
        if n - i < HEADER_LEN_V2 + CRC_LEN:
            st.truncated += 1
            return n
        plen, incompat, _compat, seq, sysid, compid, id_lo, id_hi = _HDR.unpack_from(data, i + 1)
        signed = incompat & IFLAG_SIGNED
        end = i + HEADER_LEN_V2 + plen + CRC_LEN + (SIGNATURE_LEN if signed else 0)
        if end > n:
            st.truncated += 1
            return n
        msgid = id_lo | (id_hi << 16)
        crc_extra = CRC_EXTRA.get(msgid)
        if crc_extra is None:
            st.unknown_id += 1
            return end
        crc_end = i + HEADER_LEN_V2 + plen
        if mcrf4xx(data[i + 1 : crc_end] + _BYTE[crc_extra], 0xFFFF) != (
            data[crc_end] | (data[crc_end + 1] << 8)
        ):
            st.bad_crc += 1
            return i + 1  # resync: a cut frame must not swallow a good one after it
        if incompat & ~IFLAG_SIGNED:
            st.bad_flags += 1
            return end
        if signed:
            st.signed += 1
            return end
        if self.accept is not None and sysid not in self.accept:
            st.foreign_sysid += 1
            return end
        st.frames += 1
        self._track_seq(sysid, compid, seq)
        hot = _HOT_DECODERS.get(msgid)
        if hot is not None:
            dec, full = hot
            payload = data[i + HEADER_LEN_V2 : crc_end]
            if plen < full:
                payload += bytes(full - plen)
            elif plen > full:
                payload = payload[:full]
            out.append(dec(sysid, compid, seq, payload))
            st.hot += 1
            return end
        try:
            out.append(self._mav.decode(bytearray(data[i:end])))
            st.other += 1
        except Exception:  # pymavlink raises MAVError and others on odd payloads
            st.frames -= 1
            st.decode_errors += 1
        return end

    def _track_seq(self, sysid: int, compid: int, seq: int) -> None:
        key = (sysid << 8) | compid
        last = self._last_seq.get(key)
        if last is not None:
            self.stats.seq_lost += (seq - last - 1) & 0xFF
        self._last_seq[key] = seq

    @staticmethod
    def _is_v1_frame(data: bytes, i: int, n: int) -> bool:
        """A whole MAVLink 1 frame of a known id with a valid CRC starts at ``data[i]``."""
        if n - i < HEADER_LEN_V1 + CRC_LEN:
            return False
        plen = data[i + 1]
        end = i + HEADER_LEN_V1 + plen + CRC_LEN
        crc_extra = CRC_EXTRA.get(data[i + 5])
        if end > n or crc_extra is None:
            return False
        crc = mcrf4xx(data[i + 1 : end - 2] + _BYTE[crc_extra], 0xFFFF)
        return crc == (data[end - 2] | (data[end - 1] << 8))
