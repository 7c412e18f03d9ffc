"""The records the flight controller hands its log writer: one format, both ends.

:class:`~fomav.fc.flightlog.FcLog` packs them on the FC's side (cheap: a
``struct.pack`` per step); :class:`~fomav.fc.logtopics.LogRecorder` reads them
in the writer and builds the topics. A record is a header (kind, payload
length, log time in ns) and a payload:

* ``K_FRAMES``: one link code byte, then one datagram as it went over the wire;
* ``K_STEP``: flags, motor count, then (little-endian) doubles: state, reference, (command,
  attitude target and internals), motors, timing tail (see :data:`N_STATE`...);
* ``K_KEYS``: the internals' key names (JSON list), whenever they change;
* ``K_EVENT``, ``K_PARAM``, ``K_META``: JSON ``[level, text, name]``,
  ``[name, value, type]``, ``[name, {key: value}]``.
"""

from __future__ import annotations

import struct
from array import array
from typing import Any

from fomav.log import topics as T

HDR = struct.Struct("<BIQ")  # kind, payload length, t_ns
_FRAME_HDR = struct.Struct("<BIQB")  # a K_FRAMES header and its link code
_STEP_HDR = struct.Struct("<BIQBB")  # a K_STEP header, its flags and motor count
K_FRAMES, K_STEP, K_KEYS, K_EVENT, K_PARAM, K_META = range(1, 7)

# K_STEP payload: flags (F_*), number of motors, then doubles in this order
N_STATE = 19  # pos, vel, acc, euler, euler_rate, euler_acc (3 each), omega_r
N_REF = 12  # pos, vel, acc (3 each), yaw, yaw_rate, yaw_acc
N_CMD = 7  # thrust, torque (3), attitude_target (3); the internals follow
N_TAIL = 4  # compute_us, lateness_us, period (s), deadline misses
F_ARMED, F_CMD = 1, 2

LINK_CODE = {(link, d): 2 * i + j for i, link in enumerate(T.LINKS)
             for j, d in enumerate(T.DIRECTIONS)}
CODE_LINK = {v: k for k, v in LINK_CODE.items()}


def put(buf: bytearray, kind: int, t_ns: int, payload: bytes) -> None:
    """Append one record to ``buf``."""
    buf += HDR.pack(kind, len(payload), t_ns)
    buf += payload


def put_frames(buf: bytearray, t_ns: int, frames: list[tuple[int, bytes]]) -> None:
    """Append a ``K_FRAMES`` record to ``buf`` for each ``(link code, datagram)``."""
    pack = _FRAME_HDR.pack
    for code, datagram in frames:
        buf += pack(K_FRAMES, len(datagram) + 1, t_ns, code)
        buf += datagram


def put_step(buf: bytearray, t_ns: int, flags: int, n_motors: int, doubles: Any) -> None:
    """Append a ``K_STEP`` record to ``buf``; ``doubles``: little-endian, in payload order
    (bytes, or an ``array('d')`` on a little-endian machine)."""
    buf += _STEP_HDR.pack(K_STEP, 2 + 8 * len(doubles) if isinstance(doubles, array)
                          else 2 + len(doubles), t_ns, flags, n_motors)
    buf += doubles
