"""The FC-to-writer ring of fomav/fc/logpipe.py: bytes in order across its wrap, the reader's
look-one-poll-behind rule, and the end once the FC's end of the pipe closes."""

from __future__ import annotations

import os
import time

from fomav.fc.logpipe import POLL_S, Ring, RingReader


def test_ring_keeps_bytes_in_order_across_its_wrap() -> None:
    ring = Ring(64)
    got = b""
    sent = b""
    for k in range(10):  # 10 x 40 bytes through 64: wraps every other put
        data = bytes((k * 40 + i) % 251 for i in range(40))
        assert ring.free() >= len(data)
        ring.put(data)
        sent += data
        got += ring.take(ring.put_count())
        assert ring.free() == 64
    assert got == sent


def test_reader_takes_what_was_put_a_look_before_and_everything_at_the_end() -> None:
    ring = Ring(1 << 16)
    rfd, wfd = os.pipe()
    try:
        reader = RingReader(ring, rfd)
        ring.put(b"first")
        t0 = time.monotonic()
        assert reader.read() == b"first"  # seen at one look, taken at the next
        assert time.monotonic() - t0 >= 0.9 * POLL_S
        ring.put(b"last")
        os.close(wfd)  # the FC is done: everything, then the end
        wfd = -1
        assert reader.read() == b"last"
        assert reader.read() == b""
    finally:
        os.close(rfd)
        if wfd >= 0:
            os.close(wfd)
