"""The MCAP chunk being filled: message records appended in place (the log's hot path).

A 25 s flight's log is ~100 k messages, 60 % of them raw MAVLink frames; building it
from the spool after the flight is what ``fomav scenario run`` waits for last. Each
message is a record (opcode, length, channel, sequence, log and publish time, data)
appended to the chunk's bytes, and its ``(log_time, offset)`` pair to the chunk's
message index of its channel. Compiled (``mavshared.compiled``) that is a resize and a
few ``memcpy`` into the ``bytearray`` and two stores into the index's ``array('Q')``;
the interpreter runs the same steps with ``struct`` and ``+=``. The bytes are the same
(``tests/test_log_build.py``).

A raw frame's message is the JSON ``fomav.MavlinkRaw`` object ``{"frame":"<base64>"}``
(:meth:`OpenChunk.put_raw`): built here in place instead of as a Python ``bytes`` value
and then copied.
"""

from __future__ import annotations

import struct
import sys
from array import array
from binascii import b2a_base64

import cython

if cython.compiled:  # resize and memcpy into the buffer, stores into the index's array
    from cython.cimports.cpython import array as carray
    from cython.cimports.cpython.bytearray import PyByteArray_AS_STRING, PyByteArray_Resize
    from cython.cimports.libc.string import memcpy

MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish
MESSAGE_FIXED = 2 + 4 + 8 + 8  # the message record's fields before its data
OP_MESSAGE = 0x05
RAW_HEAD, RAW_TAIL = b'{"frame":"', b'"}'  # a raw frame's JSON around its base64
_HEAD = cython.declare(cython.Py_ssize_t, MESSAGE.size)
_LITTLE = cython.declare(cython.bint, sys.byteorder == "little")
assert MESSAGE.size == 31 and len(RAW_HEAD) == 10 and len(RAW_TAIL) == 2


def raw_json(frame: bytes) -> bytes:
    """A raw frame's ``fomav.MavlinkRaw`` message, as :meth:`OpenChunk.put_raw` writes it
    (the live view sends it so)."""
    return RAW_HEAD + b2a_base64(frame, newline=False) + RAW_TAIL


@cython.final
@cython.cclass
class OpenChunk:
    """The chunk being filled on the writer's thread: its records' bytes (``buf``: the
    schema and channel records too) and, per channel, the flat ``(log_time, offset)`` pairs
    of its message index (``index``)."""

    buf = cython.declare(bytearray, visibility="public")
    index = cython.declare(dict, visibility="public")  # channel: log_time, offset, ...
    t_first = cython.declare(object, visibility="public")  # the first message's log time
    wall_start = cython.declare(cython.double, visibility="public")
    # set when the chunk is closed (from the index: nothing per message)
    n = cython.declare(object, visibility="public")
    t_min = cython.declare(object, visibility="public")
    t_max = cython.declare(object, visibility="public")

    def __init__(self, wall_start: float = 0.0) -> None:
        self.buf = bytearray()
        self.index = {}
        self.t_first = 0
        self.wall_start = wall_start
        self.n, self.t_min, self.t_max = 0, 0, 0

    @cython.ccall
    def put(self, channel_id: cython.int, t_ns: cython.ulonglong, datas: object) -> None:
        """Messages of one channel at one log time (e.g. the frames of a datagram); each a
        ``bytes``-like value."""
        idx: object = self._channel(channel_id, t_ns)
        for data in datas:
            self._record(idx, channel_id, t_ns, data if type(data) is bytes else bytes(data),
                         False)

    @cython.ccall
    def put_raw(self, channel_id: cython.int, t_ns: cython.ulonglong, frames: list) -> None:
        """One ``fomav.MavlinkRaw`` message per frame (``bytes``-like):
        ``{"frame":"<base64>"}``."""
        idx: object = self._channel(channel_id, t_ns)
        for frame in frames:
            self._record(idx, channel_id, t_ns, b2a_base64(frame, newline=False), True)

    @cython.cfunc
    def _channel(self, channel_id: cython.int, t_ns: cython.ulonglong) -> object:
        """The index of ``channel_id`` in this chunk (made at its first message)."""
        idx = self.index.get(channel_id)
        if idx is None:
            if not self.index:
                self.t_first = t_ns
            idx = self.index[channel_id] = array("Q")
        return idx

    @cython.cfunc
    def _record(self, idx: object, channel_id: cython.int, t_ns: cython.ulonglong,
                data: bytes, raw: cython.bint) -> cython.void:
        """The record of ``data`` (``raw``: inside a raw frame's JSON) at the end of
        ``buf``, its time and offset into ``idx``."""
        buf: bytearray = self.buf
        off: cython.Py_ssize_t = len(buf)
        n: cython.Py_ssize_t = len(data) + (len(RAW_HEAD) + len(RAW_TAIL) if raw else 0)
        if cython.compiled and _LITTLE:
            a: carray.array = idx
            k: cython.Py_ssize_t = len(a)
            carray.resize_smart(a, k + 2)
            a.data.as_ulonglongs[k] = t_ns
            a.data.as_ulonglongs[k + 1] = off
            PyByteArray_Resize(buf, off + _HEAD + n)
            p: cython.p_char = PyByteArray_AS_STRING(buf) + off
            length: cython.ulonglong = MESSAGE_FIXED + n
            channel: cython.ushort = channel_id
            zero: cython.uint = 0
            p[0] = OP_MESSAGE
            memcpy(p + 1, cython.address(length), 8)
            memcpy(p + 9, cython.address(channel), 2)
            memcpy(p + 11, cython.address(zero), 4)  # sequence: 0 (optional in MCAP)
            memcpy(p + 15, cython.address(t_ns), 8)
            memcpy(p + 23, cython.address(t_ns), 8)
            p += _HEAD
            if raw:
                head: bytes = RAW_HEAD
                memcpy(p, cython.cast(cython.p_const_char, head), 10)
                p += 10
            memcpy(p, cython.cast(cython.p_const_char, data), len(data))
            if raw:
                tail: bytes = RAW_TAIL
                memcpy(p + len(data), cython.cast(cython.p_const_char, tail), 2)
            return
        idx.append(t_ns)
        idx.append(off)
        buf += MESSAGE.pack(OP_MESSAGE, MESSAGE_FIXED + n, channel_id, 0, t_ns, t_ns)
        if raw:
            buf += RAW_HEAD
        buf += data
        if raw:
            buf += RAW_TAIL
