"""The records the flight controller hands its log writer: one format, both ends.

:class:`~fomav.fc.flightlog.FcLog` writes them on the FC's side (by typed stores
into its buffer, the header as :data:`HDR` packs it); :class:`~fomav.fc.logtopics.LogRecorder`
reads them in the writer and builds the topics. A record is a header (kind, payload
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

from fomav.log import topics as T

HDR = struct.Struct("<BIQ")  # kind, payload length, t_ns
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
