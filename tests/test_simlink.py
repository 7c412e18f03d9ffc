"""The FC's sim link holding a step's truth datagram for after the send (fomav.link.udp).

Real UDP sockets: a "sim" socket sends what the simulator sends in lockstep (a
HIL_SENSOR datagram, then a truth datagram of HIL_STATE_QUATERNION + ODOMETRY).
"""

from __future__ import annotations

import socket
import time

import pytest

from fomav.link.udp import SimLink
from mavshared.codec import (
    MSG_HIL_SENSOR,
    MSG_HIL_STATE_QUATERNION,
    MSG_ODOMETRY,
    SIM_COMPID,
    SIM_SYSID,
    Encoder,
    holds_only,
)

ZERO3 = (0.0, 0.0, 0.0)


def _sensor(enc: Encoder, usec: int) -> bytes:
    return enc.hil_sensor(usec, 0.0, 0.0, -9.81, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4, 1013.0, 0.0,
                          0.0, 0.0, 0x1FFF, 0)


def _truth(enc: Encoder, usec: int) -> bytes:
    hsq = enc.hil_state_quaternion(usec, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 473977420,
                                   85455940, 488000, 0, 0, 0, 0, 0, 0, 0, 0)
    odo = enc.odometry(usec, 1, 1, 1.0, 2.0, -3.0, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0,
                       0.0, 0.0, 0.0, (float("nan"),) * 21, (float("nan"),) * 21, 0, 0, 0)
    return hsq + odo


def _ids(msgs: list) -> list[int]:
    return [m.msgid for m in msgs]


@pytest.fixture
def pair():
    sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sim.bind(("127.0.0.1", 0))
    link = SimLink(sim.getsockname())
    enc = Encoder(SIM_SYSID, SIM_COMPID)
    taps: list[bytes] = []
    link.tap = lambda direction, data, _msgs: taps.append(bytes(data))
    yield sim, link, enc, taps
    link.close()
    sim.close()


def _send(sim: socket.socket, link: SimLink, *grams: bytes) -> None:
    for g in grams:
        sim.sendto(g, link.address)
    time.sleep(0.05)  # all of them on the link's socket before it reads


def test_truth_read_with_the_sensors_waits_for_take_held(pair) -> None:
    sim, link, enc, taps = pair
    link.hold_truth = True
    sensor, truth = _sensor(enc, 2000), _truth(enc, 2000)
    _send(sim, link, sensor, truth)
    assert _ids(link.receive(0.5)) == [MSG_HIL_SENSOR]
    assert link.held == [truth] and taps == [sensor]  # read, neither decoded nor tapped
    assert _ids(link.take_held()) == [MSG_HIL_STATE_QUATERNION, MSG_ODOMETRY]
    assert link.held == [] and taps == [sensor, truth]


def test_without_hold_truth_and_without_a_sensor_first_nothing_waits(pair) -> None:
    sim, link, enc, _ = pair
    _send(sim, link, _sensor(enc, 2000), _truth(enc, 2000))
    assert _ids(link.drain()) == [MSG_HIL_SENSOR, MSG_HIL_STATE_QUATERNION, MSG_ODOMETRY]
    link.hold_truth = True
    _send(sim, link, _truth(enc, 4000), _sensor(enc, 6000))  # a late truth, then sensors
    assert _ids(link.drain()) == [MSG_HIL_STATE_QUATERNION, MSG_ODOMETRY, MSG_HIL_SENSOR]
    assert link.held == []


def test_held_datagrams_not_taken_come_first_at_the_next_read(pair) -> None:
    sim, link, enc, _ = pair
    link.hold_truth = True
    _send(sim, link, _sensor(enc, 2000), _truth(enc, 2000))
    assert _ids(link.drain()) == [MSG_HIL_SENSOR]
    _send(sim, link, _sensor(enc, 4000))
    msgs = link.drain()  # the kept truth first, in the order the sim sent them
    assert _ids(msgs) == [MSG_HIL_STATE_QUATERNION, MSG_ODOMETRY, MSG_HIL_SENSOR]
    assert [m.time_usec for m in msgs] == [2000, 2000, 4000]


def test_holds_only_reads_the_frame_headers() -> None:
    enc = Encoder(SIM_SYSID, SIM_COMPID)
    truth = _truth(enc, 2000)
    ids = (MSG_HIL_STATE_QUATERNION, MSG_ODOMETRY)
    assert holds_only(truth, *ids)
    assert not holds_only(truth + _sensor(enc, 2000), *ids)  # a sensor frame in it
    assert not holds_only(_sensor(enc, 2000), *ids)
    assert not holds_only(truth[:-1], *ids)  # a cut frame
    assert not holds_only(b"", *ids)
