"""Sim-link faults: the simulator's adapter of :mod:`mavshared.linkfaults`.

The entries, their decisions and the wall-clock queue are shared with the
flight controller (which applies ``link: gcs`` entries on the GCS link); here
they get the simulator's error class and their lockstep schedule,
:class:`FaultedLink`, which the one lockstep loop (``sim/server.py``) asks what
goes out at each step and which answer is in force. ``link: sim`` entries act
on the sim link, ``direction`` ``out`` is what the simulator sends (sensor
frames, heartbeats), ``in`` what it receives. Semantics (docs/sim.md, "Link
faults"):

* **real time**: delays are wall-clock seconds; every datagram the simulator
  sends (sensor frames, heartbeats) and every one it receives goes through;
* **lockstep**: only the sensor datagrams (out) and the actuator answers (in),
  and delays count in sensor steps, ``round(delay / T)``. The frames made at
  step k are delivered at step ``k + d``; the simulator waits for an answer
  only when it delivered a frame newer than every frame delivered before (the
  controller answers exactly those), otherwise it integrates with the command
  in force. An answer that arrives is applied at ``k + d_in`` (or never, if
  lost). So the controller sees the sensor frame of ``t_{k−d}`` at step k,
  the run stays deterministic per seed, and it never waits for an answer
  that cannot come. The handshake at ``t_0`` is never faulted. At the end
  the newest frame is delivered so the controller reaches its last step.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Sequence
from typing import Any

from mavshared import linkfaults as _shared
from mavshared.linkfaults import (  # noqa: F401  (the simulator's names for them)
    DIRECTIONS,
    LINK_FAULT_TYPES,
    LINKS,
    LinkFault,
    RealtimeLink,
    wall,
)
from sim.errors import SimConfigError
from sim.fields import text_number


def parse_link_fault(raw: Any, where: str) -> LinkFault:
    """One ``link_faults[i]`` entry."""
    try:
        return _shared.parse_link_fault(raw, where, text_number)
    except ValueError as exc:
        raise SimConfigError(str(exc)) from None


def parse_link_faults(value: Any, source: str, path: str = "link_faults") -> list[LinkFault]:
    """Validate the whole list, ``sim`` and ``gcs`` entries alike (``None`` = none)."""
    try:
        return _shared.parse_link_faults(value, source, path, text_number)
    except ValueError as exc:
        raise SimConfigError(str(exc)) from None


class LinkFaultModel(_shared.LinkFaultModel):
    """The decisions for the ``link: sim`` entries (the GCS link's are the FC's)."""

    def __init__(self, faults: Sequence[LinkFault], seed: int) -> None:
        super().__init__(faults, seed, link="sim")


# --- lockstep: the schedule, counted in sensor steps ------------------------------------

Send = Callable[[bytes], None]
TruthFrames = Callable[[int, Any], bytes]  # (step, sensor snapshot) -> truth frames, or b""


class FaultedLink:
    """The lockstep loop's sim link with faults (``sim.server.LockstepLink``).

    The schedule of the module docstring: the frames of ``t_k`` (one datagram,
    truth included) are queued for their due steps, an answer for its own; the
    loop waits only for a frame newer than every one delivered before. ``send``
    puts a datagram on the wire, ``truth`` builds a step's truth frames.
    """

    def __init__(self, model: LinkFaultModel, period_us: int, send: Send,
                 truth: TruthFrames) -> None:
        self.model = model
        self.period = period_us * 1e-6
        self._send, self._truth = send, truth
        self._out: list[tuple[int, int, int, bytes]] = []  # (due step, seq, stamp µs, datagram)
        self._in: list[tuple[int, int, Any]] = []  # (due step, seq, actuator message)
        self._seq = 0
        self._held: Any = None  # the command in force
        self._fc_last = -1  # newest stamp the controller has been given
        self._last: tuple[int, bytes] | None = None  # the newest frame made

    def _queue(self, queue: list[Any], k: int, direction: str, item: tuple[Any, ...]) -> None:
        """Schedule ``item`` for each copy the faults let through (``t_0``: never faulted)."""
        period = self.period
        for d in ([0.0] if k == 0 else self.model.decide(direction, k * period)):
            self._seq += 1
            heapq.heappush(queue, (k + round(d / period), self._seq, *item))

    def out(self, k: int, stamp: int, sensors: bytes, snap: Any) -> tuple[int, bytes] | None:
        """Send the frames due at step ``k``, oldest first; the newest new one is awaited."""
        datagram = sensors + self._truth(k, snap)
        self._last = (stamp, datagram)
        self._queue(self._out, k, "out", (stamp, datagram))
        newest: tuple[int, bytes] | None = None
        queue = self._out
        while queue and queue[0][0] <= k:
            _, _, t_us, data = heapq.heappop(queue)
            self._send(data)
            if t_us > self._fc_last:
                self._fc_last = t_us
                newest = (t_us, data)
        return newest

    def command(self, k: int, answer: Any) -> Any:
        """Queue ``answer`` (if any); the last one due at step ``k`` is in force."""
        if answer is not None:
            self._queue(self._in, k, "in", (answer,))
        queue = self._in
        while queue and queue[0][0] <= k:
            self._held = heapq.heappop(queue)[2]
        return self._held

    def last(self) -> tuple[int, bytes] | None:
        """The newest frame, sent now if the controller never had it (it ends on that step)."""
        frame = self._last
        if frame is None or self._fc_last >= frame[0]:
            return None
        self._send(frame[1])
        self._fc_last = frame[0]
        return frame
