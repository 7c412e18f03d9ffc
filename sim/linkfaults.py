"""Sim-link faults: the simulator's adapter of :mod:`mavshared.linkfaults`.

The entries, their decisions and the wall-clock queue are shared with the
flight controller (which applies ``link: gcs`` entries on the GCS link); here
they get the simulator's error class and its lockstep loop. ``link: sim``
entries act on the sim link, ``direction`` ``out`` is what the simulator sends
(sensor frames, heartbeats), ``in`` what it receives. Semantics
(docs/sim.md, "Link faults"):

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
import sys
from collections.abc import Sequence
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
from sim.disturbances import eval_number
from sim.errors import SimConfigError

_EXPR = "must be a number or an expression of pi such as '5/7*pi'"


def _text_number(text: str) -> float:
    """Numbers as text: the same expressions as every other scenario number here."""
    try:
        return eval_number(text)
    except ValueError:
        raise ValueError(_EXPR) from None


def parse_link_fault(raw: Any, where: str) -> LinkFault:
    """One ``link_faults[i]`` entry."""
    try:
        return _shared.parse_link_fault(raw, where, _text_number)
    except ValueError as exc:
        raise SimConfigError(str(exc)) from None


def parse_link_faults(value: Any, source: str, path: str = "link_faults") -> list[LinkFault]:
    """Validate the whole list, ``sim`` and ``gcs`` entries alike (``None`` = none)."""
    try:
        return _shared.parse_link_faults(value, source, path, _text_number)
    except ValueError as exc:
        raise SimConfigError(str(exc)) from None


class LinkFaultModel(_shared.LinkFaultModel):
    """The decisions for the ``link: sim`` entries (the GCS link's are the FC's)."""

    def __init__(self, faults: Sequence[LinkFault], seed: int) -> None:
        super().__init__(faults, seed, link="sim")


# --- lockstep: the loop, counted in sensor steps ----------------------------------------

def run_lockstep(srv: Any) -> int:
    """The simulator's lockstep loop with link faults (``sim.server.SimServer`` ``srv``).

    Same exchange as ``SimServer._run_lockstep`` (one answer per delivered
    frame, watchdog, loss handling), with the schedule of the module docstring.
    """
    model: LinkFaultModel = srv.link_faults
    total = srv._steps_total()
    period = srv.period_us * 1e-6
    out_q: list[tuple[int, int, int, bytes]] = []  # (due step, seq, stamp µs, datagram)
    in_q: list[tuple[int, int, Any]] = []  # (due step, seq, actuator message)
    seq = 0
    held: Any = None
    fc_last = -1  # newest stamp the controller has been given
    last: tuple[int, bytes] | None = None
    k = 0
    while not srv.stop_requested and (total is None or k < total):
        t_us = k * srv.period_us
        datagram = srv._frames(k)
        last = (t_us, datagram)
        delays = [0.0] if k == 0 else model.decide("out", k * period)
        for d in delays:
            seq += 1
            heapq.heappush(out_q, (k + round(d / period), seq, t_us, datagram))
        srv._heartbeat()
        newest: tuple[int, bytes] | None = None
        while out_q and out_q[0][0] <= k:
            _, _, stamp, data = heapq.heappop(out_q)
            srv._send(data)
            if stamp > fc_last:
                fc_last = stamp
                newest = (stamp, data)
        if newest is not None:
            code = _exchange(srv, newest)
            if code is not None:
                return code
            answer = srv._answer
            for d in ([0.0] if k == 0 else model.decide("in", k * period)):
                seq += 1
                heapq.heappush(in_q, (k + round(d / period), seq, answer))
        while in_q and in_q[0][0] <= k:
            held = heapq.heappop(in_q)[2]
        srv._advance(k, srv._motors(held))
        k += 1
    if last is not None and fc_last < last[0] and not srv.stop_requested:
        srv._send(last[1])  # the controller's last step: delivered, answered, not integrated
        code = _exchange(srv, last)
        if code is not None:
            return code
    return 0


def _exchange(srv: Any, frame: tuple[int, bytes]) -> int | None:
    """Wait for the answer to ``frame`` (stamp, datagram); an exit code if the run ends."""
    srv._expect_us = frame[0]
    srv._answer = None
    outcome = srv._await_answer(frame[1])
    if outcome == "ok":
        srv.stats.answered += 1
        return None
    if outcome == "stop":
        return 0
    if outcome == "lost" and srv.opts.on_loss == "free-run":
        print("sim: controller lost; free-running in real time", file=sys.stderr)
        srv.link_faults = None  # free-running: the faults end with the exchange
        return srv._run_realtime(srv.stats.steps, from_lockstep=True)
    return srv._report_loss(outcome)

