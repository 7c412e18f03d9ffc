"""A fast MAVLink 2 codec for the sim link's hot messages; pymavlink handles the rest.

Why: pymavlink's object model costs 15-40 µs per pack + parse, a precompiled
``struct`` codec 2-7 µs (docs/architecture.md, "Placement and waiting"), and the lockstep
loop sends three messages per step. pymavlink stays the reference: every field
order, array length and ``crc_extra`` below is read from its
``MAVLink_*_message`` classes at import time, the bytes are identical to what
pymavlink packs (tests/test_codec.py checks this), and any other valid MAVLink 2
message is decoded by pymavlink so nothing valid is lost.

Compiled with the per-step core (mavshared/compiled.py): the framing, the CRC
and the moves between arguments, payload and named tuple run as C loops over
tables made at import from pymavlink's specs; the payload itself is packed and
unpacked by the same ``struct`` formats pymavlink uses. Run as plain Python the
same source works; only the checksum then comes from ``fastcrc`` (C) instead of
the table loop.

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

import operator
import re
import struct
from collections.abc import Iterable
from typing import Any, NamedTuple

import cython
from cython.cimports.libc.math import isinf

if cython.compiled:
    from cython.cimports.cpython.ref import Py_INCREF
    from cython.cimports.cpython.tuple import PyTuple_New, PyTuple_SET_ITEM
    from cython.cimports.libc.string import memcpy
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

# the same as C constants for the compiled loops
_HLEN2 = cython.declare(cython.Py_ssize_t, HEADER_LEN_V2)
_HLEN1 = cython.declare(cython.Py_ssize_t, HEADER_LEN_V1)
_CRCLEN = cython.declare(cython.Py_ssize_t, CRC_LEN)
_SIGLEN = cython.declare(cython.Py_ssize_t, SIGNATURE_LEN)
_STX2 = cython.declare(cython.int, STX_V2)
_STX1 = cython.declare(cython.int, STX_V1)
_SIGNED = cython.declare(cython.int, IFLAG_SIGNED)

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
_CRC_C = cython.declare(cython.ushort[256])  # the same table as a C array (compiled loops)
_b: cython.int
for _b in range(256):
    _CRC_C[_b] = _CRC_TABLE[_b]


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

# --- layouts: what the compiled encoder and decoder loop over ------------------------
# Made once at import from the specs above (pymavlink's): the hot path is one
# struct.pack_into / unpack (the same struct formats pymavlink packs with, so the
# bytes and the range errors are pymavlink's) with the fields moved in C.

_MAX_FIELDS = 24  # more than any hot message has (ODOMETRY: 18)
_MAX_VALUES = 64  # values in a payload, arrays expanded (ODOMETRY: 61)
_SIZES = {"Q": 8, "q": 8, "d": 8, "I": 4, "i": 4, "f": 4, "H": 2, "h": 2, "B": 1, "b": 1}


def _struct_codes(fmt: str) -> list[str]:
    """``'<QQ16fB'`` -> ``['Q', 'Q', 'f', ... 'B']``: the format code of each value."""
    out: list[str] = []
    for count, code in re.findall(r"(\d*)(\D)", fmt.lstrip("<")):
        if code not in _SIZES:
            raise ValueError(f"codec: struct code {code!r} of a hot message is not handled")
        out.extend(code * int(count or 1))
    return out


@cython.final
@cython.cclass
class _Layout:
    """One hot message: its struct, wire order as indices into the arguments, tuple type."""

    msgid: cython.int
    crc_extra: cython.int
    size: cython.Py_ssize_t  # full payload length
    n_wire: cython.Py_ssize_t
    n_fields: cython.Py_ssize_t
    wire_src: cython.int[24]  # per wire field: its index in pymavlink's argument order
    wire_len: cython.int[24]  # per wire field: array length (0 = scalar)
    field_at: cython.int[24]  # per field (argument order): index of its first value unpacked
    field_len: cython.int[24]
    code: cython.char[64]  # per value (arrays expanded, wire order): struct format code
    off: cython.int[64]  # and its offset in the payload
    pack_into: object
    unpack: object
    unpack_from: object
    cls: object  # the decoded message's named tuple type

    def __init__(self, spec: MsgSpec, cls: type) -> None:
        self.msgid, self.crc_extra, self.size = spec.msgid, spec.crc_extra, spec.max_len
        self.n_wire, self.n_fields = len(spec.wire_order), len(spec.fieldnames)
        pad = [0] * (_MAX_FIELDS - self.n_fields)
        self.wire_src = [spec.fieldnames.index(f) for f in spec.wire_order] + pad
        self.wire_len = [spec.array_lengths[f] for f in spec.wire_order] + pad
        at: dict[str, int] = {}
        pos = 0
        for f in spec.wire_order:
            at[f] = pos
            pos += spec.array_lengths[f] or 1
        self.field_at = [at[f] for f in spec.fieldnames] + pad
        self.field_len = [spec.array_lengths[f] for f in spec.fieldnames] + pad
        codes = _struct_codes(spec.struct.format)
        offs = [sum(_SIZES[c] for c in codes[:i]) for i in range(len(codes))]
        if len(codes) != pos or sum(_SIZES[c] for c in codes) != spec.max_len:
            raise ValueError(f"codec: {spec.name}: struct format does not match its fields")
        self.code = [ord(c) for c in codes] + [0] * (_MAX_VALUES - pos)
        self.off = offs + [0] * (_MAX_VALUES - pos)
        st = spec.struct
        self.pack_into, self.unpack, self.unpack_from = st.pack_into, st.unpack, st.unpack_from
        self.cls = cls


_TUPLE_HEADER = ("msgid", "sysid", "compid", "seq")  # a decoded tuple's first four fields


def _gen_tuple_type(spec: MsgSpec) -> type:
    fields = [(name, int) for name in _TUPLE_HEADER]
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


HOT_TYPES: dict[int, type] = {mid: _gen_tuple_type(s) for mid, s in HOT_SPECS.items()}
Heartbeat = HOT_TYPES[MSG_HEARTBEAT]
HilActuatorControls = HOT_TYPES[MSG_HIL_ACTUATOR_CONTROLS]
HilSensor = HOT_TYPES[MSG_HIL_SENSOR]
HilGps = HOT_TYPES[MSG_HIL_GPS]
HilStateQuaternion = HOT_TYPES[MSG_HIL_STATE_QUATERNION]
Odometry = HOT_TYPES[MSG_ODOMETRY]

_MAX_FRAME = _HLEN2 + 255 + _CRCLEN + _SIGLEN
_ZEROS = tuple(bytes(n) for n in range(256))  # pads a payload truncated on the wire (interpreter)
_tuple_new = tuple.__new__
_LAYOUTS: dict[int, _Layout] = {mid: _Layout(s, HOT_TYPES[mid]) for mid, s in HOT_SPECS.items()}
# The tables of the other messages a Decoder(numeric=True) decodes, made when first seen
# (None: pymavlink decodes it).
_NUMERIC: dict[int, _Layout | None] = {}
_NUMERIC_CODES = frozenset("QqIiHhBbf")  # what _get reads (no char arrays, no doubles)


def numeric_layout(msgid: int) -> _Layout | None:
    """The table of a message of the dialect whose fields are all numbers :func:`_get`
    reads (no char array, no double), within the tables' sizes, and none of them named as
    a header field of the tuple (``seq``...); None for any other."""
    if msgid in _NUMERIC:
        return _NUMERIC[msgid]
    cls = _mav.mavlink_map.get(msgid)
    lay = None
    if cls is not None:
        spec = spec_of(cls)
        try:
            codes = _struct_codes(spec.struct.format)  # one a value, arrays expanded
        except ValueError:  # a char array
            codes = None
        if (codes is not None and set(codes) <= _NUMERIC_CODES and len(codes) <= _MAX_VALUES
                and len(spec.fieldnames) <= _MAX_FIELDS
                and not set(_TUPLE_HEADER) & set(spec.fieldnames)):
            lay = _Layout(spec, _gen_tuple_type(spec))
    _NUMERIC[msgid] = lay
    return lay


_L_HEARTBEAT = cython.declare(_Layout, _LAYOUTS[MSG_HEARTBEAT])
_L_ACTUATORS = cython.declare(_Layout, _LAYOUTS[MSG_HIL_ACTUATOR_CONTROLS])
_L_SENSOR = cython.declare(_Layout, _LAYOUTS[MSG_HIL_SENSOR])
_L_GPS = cython.declare(_Layout, _LAYOUTS[MSG_HIL_GPS])
_L_TRUTH = cython.declare(_Layout, _LAYOUTS[MSG_HIL_STATE_QUATERNION])
_L_ODOMETRY = cython.declare(_Layout, _LAYOUTS[MSG_ODOMETRY])


@cython.cfunc
def _crc(p: cython.p_const_uchar, start: cython.Py_ssize_t, end: cython.Py_ssize_t,
         extra: cython.int) -> cython.int:
    """CRC-16/MCRF4XX of ``p[start:end]`` then the ``crc_extra`` byte (MAVLink's checksum)."""
    if not cython.compiled and _mcrf4xx_fast is not None:  # the interpreter: the C library
        return _mcrf4xx_fast(bytes(p[start:end]) + _BYTE[extra], 0xFFFF)
    crc: cython.uint = 0xFFFF
    i: cython.Py_ssize_t
    for i in range(start, end):
        crc = (crc >> 8) ^ _CRC_C[(crc ^ p[i]) & 0xFF]
    return (crc >> 8) ^ _CRC_C[(crc ^ extra) & 0xFF]


@cython.cfunc
@cython.inline
def _put(lay: _Layout, p: cython.p_uchar, k: cython.Py_ssize_t, v: object,
         flat: object) -> cython.int:
    """Value ``k`` of a payload. Compiled: stored at its offset in ``p`` as ``struct`` packs
    it (the same bytes, the same errors); the interpreter appends it to ``flat`` for one
    ``struct.pack_into`` of the whole payload."""
    if not cython.compiled:
        flat.append(v)
        return 0
    q: cython.p_uchar = p + _HLEN2 + lay.off[k]
    c: cython.char = lay.code[k]
    if c == 102:  # 'f'
        _put_f32(q, v)
    else:
        _put_int(q, c, v)
    return 0


@cython.cfunc
@cython.inline
def _put_f32(q: cython.p_uchar, v: object) -> cython.int:
    """``struct.pack('<f', v)`` into ``q``: float32, round to nearest, little-endian."""
    d: cython.double
    if type(v) is float:
        d = v
    else:
        try:
            d = v
        except Exception:
            raise struct.error("required argument is not a float") from None
    x: cython.float = d
    if isinf(x) and not isinf(d):
        raise OverflowError("float too large to pack with f format")
    u: cython.uint = 0
    if cython.compiled:
        memcpy(cython.address(u), cython.address(x), 4)
    q[0] = u & 0xFF
    q[1] = (u >> 8) & 0xFF
    q[2] = (u >> 16) & 0xFF
    q[3] = u >> 24
    return 0


@cython.cfunc
def _put_int(q: cython.p_uchar, c: cython.char, v: object) -> cython.int:
    """``struct.pack('<' + c, v)`` into ``q`` for the integer codes, little-endian."""
    if type(v) is not int:
        try:
            v = operator.index(v)
        except TypeError:
            raise struct.error("required argument is not an integer") from None
    size: cython.int = 8
    u: cython.ulonglong
    x: cython.longlong
    if c == 81:  # 'Q'
        try:
            u = v
        except OverflowError:
            raise struct.error("argument out of range") from None
    else:
        try:
            x = v
        except OverflowError:
            raise struct.error("argument out of range") from None
        lo: cython.longlong = 0
        hi: cython.longlong = 0
        if c == 66:  # 'B'
            lo, hi, size = 0, 255, 1
        elif c == 98:  # 'b'
            lo, hi, size = -128, 127, 1
        elif c == 72:  # 'H'
            lo, hi, size = 0, 65535, 2
        elif c == 104:  # 'h'
            lo, hi, size = -32768, 32767, 2
        elif c == 73:  # 'I'
            lo, hi, size = 0, 4294967295, 4
        elif c == 105:  # 'i'
            lo, hi, size = -2147483648, 2147483647, 4
        if size < 8 and (x < lo or x > hi):  # 'q': the conversion checked the range
            raise struct.error(f"'{chr(c)}' format requires {lo} <= number <= {hi}")
        u = cython.cast(cython.ulonglong, x)
    i: cython.int
    for i in range(size):
        q[i] = (u >> (8 * i)) & 0xFF
    return 0


# --- encoder --------------------------------------------------------------------------

@cython.final
@cython.cclass
class Encoder:
    """Frames messages from one sender ``(sysid, compid)`` with its own sequence counter.

    The hot-message methods (``heartbeat``, ``hil_actuator_controls``,
    ``hil_sensor``, ``hil_gps``, ``hil_state_quaternion``, ``odometry``) take
    pymavlink's ``*_encode`` arguments (tests/test_codec.py checks the names
    against pymavlink's) and return one framed ``bytes``.
    """

    sysid = cython.declare(cython.int, visibility="public")
    compid = cython.declare(cython.int, visibility="public")
    seq = cython.declare(cython.int, visibility="public")
    _mav: object
    _buf: bytearray  # the frame being built

    def __init__(self, sysid: int = AUTOPILOT_SYSID, compid: int = AUTOPILOT_COMPID) -> None:
        if not (0 <= sysid <= 255 and 0 <= compid <= 255):
            raise ValueError(f"sysid and compid must be 0..255, got {sysid}, {compid}")
        self.sysid = sysid
        self.compid = compid
        self.seq = 0
        self._mav = None
        self._buf = bytearray(_MAX_FRAME)

    @cython.cfunc
    def _frame(self, lay: _Layout, values: tuple) -> bytes:
        """MAVLink 2 frame: trailing zero bytes of the payload dropped, at least one kept."""
        p: cython.p_uchar = self._buf
        msgid: cython.int = lay.msgid
        flat = None if cython.compiled else [self._buf, HEADER_LEN_V2]
        k: cython.Py_ssize_t = 0
        f: cython.Py_ssize_t
        j: cython.Py_ssize_t
        n: cython.Py_ssize_t
        m: cython.Py_ssize_t
        src: cython.Py_ssize_t
        for f in range(lay.n_wire):
            src = lay.wire_src[f]
            v = values[src]
            n = lay.wire_len[f]
            if n == 0:
                _put(lay, p, k, v, flat)
                k += 1
                continue
            m = len(v)
            if m > n:
                raise ValueError(f"array field holds at most {n} values, got {m}")
            for j in range(m):
                _put(lay, p, k + j, v[j], flat)
            for j in range(m, n):  # pad with zeros to the array's length
                _put(lay, p, k + j, 0, flat)
            k += n
        if not cython.compiled:
            lay.pack_into(*flat)
        plen: cython.Py_ssize_t = lay.size
        while plen > 1 and p[_HLEN2 + plen - 1] == 0:
            plen -= 1
        seq: cython.int = self.seq
        self.seq = (seq + 1) & 0xFF
        p[0] = _STX2
        p[1] = plen
        p[2] = 0
        p[3] = 0
        p[4] = seq
        p[5] = self.sysid
        p[6] = self.compid
        p[7] = msgid & 0xFF
        p[8] = (msgid >> 8) & 0xFF
        p[9] = msgid >> 16
        end: cython.Py_ssize_t = _HLEN2 + plen
        crc: cython.int = _crc(p, 1, end, lay.crc_extra)
        p[end] = crc & 0xFF
        p[end + 1] = crc >> 8
        if cython.compiled:
            return p[:end + _CRCLEN]  # a new bytes
        else:
            return bytes(p[:end + _CRCLEN])

    def heartbeat(self, type, autopilot, base_mode, custom_mode, system_status,
                  mavlink_version=MAVLINK_VERSION) -> bytes:
        """Frame HEARTBEAT (0); arguments as pymavlink's ``heartbeat_encode``."""
        return self._frame(_L_HEARTBEAT, (type, autopilot, base_mode, custom_mode,
                                           system_status, mavlink_version))

    def hil_actuator_controls(self, time_usec, controls, mode, flags) -> bytes:
        """Frame HIL_ACTUATOR_CONTROLS (93); ``controls`` up to 16 values (zero-padded)."""
        return self._frame(_L_ACTUATORS, (time_usec, controls, mode, flags))

    def hil_sensor(self, time_usec, xacc, yacc, zacc, xgyro, ygyro, zgyro, xmag, ymag, zmag,
                   abs_pressure, diff_pressure, pressure_alt, temperature, fields_updated,
                   id=0) -> bytes:
        """Frame HIL_SENSOR (107); arguments as pymavlink's ``hil_sensor_encode``."""
        return self._frame(_L_SENSOR, (
            time_usec, xacc, yacc, zacc, xgyro, ygyro, zgyro, xmag, ymag, zmag, abs_pressure,
            diff_pressure, pressure_alt, temperature, fields_updated, id))

    def hil_gps(self, time_usec, fix_type, lat, lon, alt, eph, epv, vel, vn, ve, vd, cog,
                satellites_visible, id=0, yaw=0) -> bytes:
        """Frame HIL_GPS (113); arguments as pymavlink's ``hil_gps_encode``."""
        return self._frame(_L_GPS, (time_usec, fix_type, lat, lon, alt, eph, epv, vel, vn,
                                         ve, vd, cog, satellites_visible, id, yaw))

    def hil_state_quaternion(self, time_usec, attitude_quaternion, rollspeed, pitchspeed,
                             yawspeed, lat, lon, alt, vx, vy, vz, ind_airspeed, true_airspeed,
                             xacc, yacc, zacc) -> bytes:
        """Frame HIL_STATE_QUATERNION (115); arguments as pymavlink's encoder."""
        return self._frame(_L_TRUTH, (
            time_usec, attitude_quaternion, rollspeed, pitchspeed, yawspeed, lat, lon, alt, vx,
            vy, vz, ind_airspeed, true_airspeed, xacc, yacc, zacc))

    def odometry(self, time_usec, frame_id, child_frame_id, x, y, z, q, vx, vy, vz, rollspeed,
                 pitchspeed, yawspeed, pose_covariance, velocity_covariance, reset_counter,
                 estimator_type, quality) -> bytes:
        """Frame ODOMETRY (331); arguments as pymavlink's ``odometry_encode``."""
        return self._frame(_L_ODOMETRY, (
            time_usec, frame_id, child_frame_id, x, y, z, q, vx, vy, vz, rollspeed, pitchspeed,
            yawspeed, pose_covariance, velocity_covariance, reset_counter, estimator_type,
            quality))

    def encode(self, msg: _mav.MAVLink_message) -> bytes:
        """Frame any pymavlink message (cold path) with this sender's ids and sequence."""
        if self._mav is None:
            self._mav = _mav.MAVLink(None, srcSystem=self.sysid, srcComponent=self.compid)
        self._mav.seq = self.seq
        buf = msg.pack(self._mav)
        self.seq = (self.seq + 1) & 0xFF
        return buf


# --- decoder --------------------------------------------------------------------------

_STATS = (
    "datagrams", "frames", "hot", "other", "bad_crc", "truncated", "garbage_bytes",
    "mavlink1", "unknown_id", "foreign_sysid", "signed", "bad_flags", "decode_errors",
    "seq_lost",
)


@cython.final
@cython.cclass
class DecoderStats:
    """Counters of what a :class:`Decoder` accepted and dropped."""

    datagrams = cython.declare(cython.longlong, visibility="public")
    frames = cython.declare(cython.longlong, visibility="public")
    hot = cython.declare(cython.longlong, visibility="public")
    other = cython.declare(cython.longlong, visibility="public")
    bad_crc = cython.declare(cython.longlong, visibility="public")
    truncated = cython.declare(cython.longlong, visibility="public")
    garbage_bytes = cython.declare(cython.longlong, visibility="public")
    mavlink1 = cython.declare(cython.longlong, visibility="public")
    unknown_id = cython.declare(cython.longlong, visibility="public")
    foreign_sysid = cython.declare(cython.longlong, visibility="public")
    signed = cython.declare(cython.longlong, visibility="public")
    bad_flags = cython.declare(cython.longlong, visibility="public")
    decode_errors = cython.declare(cython.longlong, visibility="public")
    seq_lost = cython.declare(cython.longlong, visibility="public")

    def __init__(self) -> None:
        for name in _STATS:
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
        return {name: getattr(self, name) for name in _STATS}

    def __repr__(self) -> str:
        return "DecoderStats(" + ", ".join(f"{k}={v}" for k, v in self.as_dict().items()) + ")"


@cython.ccall
def holds_only(datagram: bytes, a: cython.int, b: cython.int) -> cython.bint:
    """True when ``datagram`` is whole MAVLink 2 frames, each of message id ``a`` or ``b``,
    by their headers alone (nothing is checked or counted: :meth:`Decoder.feed` does that
    when it is fed the datagram). The FC keeps such truth datagrams for after its send."""
    p: cython.p_const_uchar = datagram
    n: cython.Py_ssize_t = len(datagram)
    i: cython.Py_ssize_t = 0
    msgid: cython.int
    while i < n:
        if p[i] != _STX2 or n - i < _HLEN2 + _CRCLEN:
            return False
        msgid = p[i + 7] | (p[i + 8] << 8) | (p[i + 9] << 16)
        if msgid != a and msgid != b:
            return False
        i += _HLEN2 + p[i + 1] + _CRCLEN + (_SIGLEN if p[i + 2] & _SIGNED else 0)
    return i == n and n > 0


@cython.final
@cython.cclass
class Decoder:
    """Decodes datagrams into messages; counts and drops everything malformed.

    ``accept_sysids``: if given, frames from other system ids are counted in
    ``stats.foreign_sysid`` and dropped. Signed frames are not verified and are
    dropped (``stats.signed``): the sim link is unsigned. ``stats.seq_lost``
    estimates frames lost from sequence gaps per ``(sysid, compid)``. ``numeric``:
    every message whose fields are all numbers (:func:`numeric_layout`) is decoded
    by the tables too, into its named tuple (the flight log's writer decodes the GCS
    telemetry so: ~4 µs a message against pymavlink's ~10 µs); the rest by pymavlink.
    """

    accept = cython.declare(object, visibility="public")
    stats = cython.declare(DecoderStats, visibility="readonly")
    _mav: object
    _last_seq: dict  # (sysid << 8 | compid) -> last seq, but for the sender of the last frame
    _key: cython.int  # the sender of the last frame (-1: none yet) and its seq
    _seq: cython.int
    _crc_extra: dict
    _hot: dict
    _numeric: cython.bint
    _pad: bytearray  # a hot payload, zero-padded to its full length (compiled)

    def __init__(self, accept_sysids: Iterable[int] | None = None,
                 numeric: bool = False) -> None:
        self.accept = frozenset(accept_sysids) if accept_sysids is not None else None
        self.stats = DecoderStats()
        self._mav = _mav.MAVLink(None)
        self._last_seq = {}
        self._key = -1
        self._seq = 0
        self._crc_extra = CRC_EXTRA
        self._hot = dict(_LAYOUTS) if numeric else _LAYOUTS
        self._numeric = numeric
        self._pad = bytearray(256)

    def feed(self, datagram: bytes | bytearray | memoryview) -> list[Any]:
        """All valid, accepted messages in one datagram, in order."""
        data: bytes = datagram if type(datagram) is bytes else bytes(datagram)
        p: cython.p_const_uchar = data
        st: DecoderStats = self.stats
        st.datagrams += 1
        out: list = []
        n: cython.Py_ssize_t = len(data)
        i: cython.Py_ssize_t = 0
        stx: cython.int
        while i < n:
            stx = p[i]
            if stx == _STX2:
                i = self._frame_v2(data, i, n, out)
            elif stx == _STX1 and self._is_v1_frame(data, i, n):
                st.mavlink1 += 1
                i += _HLEN1 + p[i + 1] + _CRCLEN
            else:
                st.garbage_bytes += 1
                i += 1
        return out

    @cython.cfunc
    def _frame_v2(self, data: bytes, i: cython.Py_ssize_t, n: cython.Py_ssize_t,
                  out: list) -> cython.Py_ssize_t:
        """Handle the frame starting at ``data[i]``; return the index after it."""
        st: DecoderStats = self.stats
        if n - i < _HLEN2 + _CRCLEN:
            st.truncated += 1
            return n
        p: cython.p_const_uchar = data
        plen: cython.Py_ssize_t = p[i + 1]
        incompat: cython.int = p[i + 2]
        seq: cython.int = p[i + 4]
        sysid: cython.int = p[i + 5]
        compid: cython.int = p[i + 6]
        signed: cython.int = incompat & _SIGNED
        end: cython.Py_ssize_t = (i + _HLEN2 + plen + _CRCLEN
                                  + (_SIGLEN if signed else 0))
        if end > n:
            st.truncated += 1
            return n
        msgid: cython.int = p[i + 7] | (p[i + 8] << 8) | (p[i + 9] << 16)
        crc_extra = self._crc_extra.get(msgid)
        if crc_extra is None:
            st.unknown_id += 1
            return end
        crc_end: cython.Py_ssize_t = i + _HLEN2 + plen
        if _crc(p, i + 1, crc_end, crc_extra) != (p[crc_end] | (p[crc_end + 1] << 8)):
            st.bad_crc += 1
            return i + 1  # resync: a cut frame must not swallow a good one after it
        if incompat & ~_SIGNED:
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
        hot = self._hot.get(msgid)
        if hot is None and self._numeric:
            hot = numeric_layout(msgid)
            if hot is not None:
                self._hot[msgid] = hot
        if hot is not None:
            out.append(_decoded(hot, data, i + _HLEN2, plen, sysid, compid, seq, self._pad))
            st.hot += 1
            return end
        try:
            out.append(self._mav.decode(bytearray(data[i:end])))
            st.other += 1
        except Exception:  # pymavlink raises MAVError and others on odd payloads
            st.frames -= 1
            st.decode_errors += 1
        return end

    @cython.cfunc
    def _track_seq(self, sysid: cython.int, compid: cython.int, seq: cython.int) -> cython.void:
        key: cython.int = (sysid << 8) | compid
        prev: cython.int
        if key == self._key:  # the same sender as the last frame (the sim link's case)
            self.stats.seq_lost += (seq - self._seq - 1) & 0xFF
        else:
            if self._key >= 0:
                self._last_seq[self._key] = self._seq
            last = self._last_seq.pop(key, None)
            if last is not None:
                prev = last
                self.stats.seq_lost += (seq - prev - 1) & 0xFF
            self._key = key
        self._seq = seq

    @cython.cfunc
    def _is_v1_frame(self, data: bytes, i: cython.Py_ssize_t, n: cython.Py_ssize_t) -> cython.bint:
        """A whole MAVLink 1 frame of a known id with a valid CRC starts at ``data[i]``."""
        if n - i < _HLEN1 + _CRCLEN:
            return False
        p: cython.p_const_uchar = data
        plen: cython.Py_ssize_t = p[i + 1]
        end: cython.Py_ssize_t = i + _HLEN1 + plen + _CRCLEN
        crc_extra = self._crc_extra.get(p[i + 5])
        if end > n or crc_extra is None:
            return False
        return _crc(p, i + 1, end - 2, crc_extra) == (p[end - 2] | (p[end - 1] << 8))


@cython.cfunc
def _decoded(lay: _Layout, data: bytes, start: cython.Py_ssize_t, plen: cython.Py_ssize_t,
             sysid: cython.int, compid: cython.int, seq: cython.int, pad: bytearray) -> object:
    """The named tuple of a hot message whose payload is ``data[start:start + plen]``.

    Compiled: each value read from the payload (zero-padded in ``pad``) as ``struct``
    unpacks it; the interpreter unpacks the whole payload with ``struct``.
    """
    full: cython.Py_ssize_t = lay.size
    res: list = [lay.msgid, sysid, compid, seq]
    f: cython.Py_ssize_t
    a: cython.Py_ssize_t
    c: cython.Py_ssize_t
    j: cython.Py_ssize_t
    if cython.compiled:
        src: cython.p_const_uchar = data
        q: cython.p_uchar = pad
        n: cython.Py_ssize_t = plen if plen < full else full
        memcpy(q, src + start, n)
        for j in range(n, full):  # trailing zeros truncated on the wire
            q[j] = 0
        for f in range(lay.n_fields):
            a = lay.field_at[f]
            c = lay.field_len[f]
            if c == 0:
                res.append(_get(q + lay.off[a], lay.code[a]))
                continue
            arr = PyTuple_New(c)
            for j in range(c):
                x = _get(q + lay.off[a + j], lay.code[a + j])
                Py_INCREF(x)  # PyTuple_SET_ITEM steals it
                PyTuple_SET_ITEM(arr, j, x)
            res.append(arr)
    else:
        v: tuple
        if plen < full:
            v = lay.unpack(data[start:start + plen] + _ZEROS[full - plen])
        else:
            v = lay.unpack_from(data, start)
        for f in range(lay.n_fields):
            a = lay.field_at[f]
            c = lay.field_len[f]
            res.append(v[a] if c == 0 else v[a:a + c])
    return _tuple_new(lay.cls, res)


@cython.cfunc
@cython.inline
def _get(q: cython.p_const_uchar, c: cython.char) -> object:
    """``struct.unpack('<' + c, q)[0]`` for the codes of the hot messages (little-endian)."""
    u: cython.uint
    x: cython.float = 0.0
    if c == 102:  # 'f'
        u = q[0] | (q[1] << 8) | (q[2] << 16) | (cython.cast(cython.uint, q[3]) << 24)
        if cython.compiled:
            memcpy(cython.address(x), cython.address(u), 4)
        return cython.cast(cython.double, x)
    if c == 66:  # 'B'
        return q[0]
    if c == 72:  # 'H'
        return q[0] | (q[1] << 8)
    if c == 73 or c == 105:  # 'I', 'i'
        u = q[0] | (q[1] << 8) | (q[2] << 16) | (cython.cast(cython.uint, q[3]) << 24)
        return u if c == 73 else cython.cast(cython.int, u)
    if c == 98:  # 'b'
        return cython.cast(cython.schar, q[0])
    if c == 104:  # 'h'
        return cython.cast(cython.short, q[0] | (q[1] << 8))
    w: cython.ulonglong = 0
    i: cython.int
    for i in range(8):
        w |= cython.cast(cython.ulonglong, q[i]) << (8 * i)
    return w if c == 81 else cython.cast(cython.longlong, w)  # 'Q', 'q'
