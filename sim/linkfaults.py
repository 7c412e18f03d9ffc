"""Link faults: loss, bursts, latency, jitter, reordering, duplication on a MAVLink link.

The scenario's ``link_faults:`` list; each entry has a ``type``, a ``link``
(``sim``: applied here, by the simulator, to the sim link; ``gcs``: parsed
and passed on, the flight controller applies them), a ``direction`` (``out``:
what the simulator sends, the default; ``in``: what it receives; ``both``), a
window ``[start, end)`` in simulated seconds and an optional ``label``:

* ``loss``: each datagram is lost with ``probability``;
* ``burst``: Gilbert-Elliott bursts: a burst starts at a datagram with
  ``probability`` and lasts a geometric number of datagrams of mean ``length``
  (every datagram of a burst is lost);
* ``latency``: each datagram is delayed by ``delay + U(0, jitter)`` s (jitter
  alone reorders datagrams closer than it);
* ``reorder``: with ``probability`` a datagram is held back by ``gap`` s so
  the next ones overtake it;
* ``duplicate``: with ``probability`` a second copy follows after ``gap`` s.

Entries act in list order on each datagram (losses first decide, delays add).
Decisions come from a generator seeded by the scenario seed, one stream per
direction. Semantics (docs/sim.md, "Link faults"):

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
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.disturbances import _check_keys, _Fields, window_times
from sim.errors import SimConfigError

LINKS = ("sim", "gcs")
DIRECTIONS = ("out", "in", "both")
_KEYS = {
    "loss": ("probability",),
    "burst": ("probability", "length"),
    "latency": ("delay", "jitter"),
    "reorder": ("probability", "gap"),
    "duplicate": ("probability", "gap"),
}
LINK_FAULT_TYPES = tuple(_KEYS)
_SEED_TAG = 0x11F7


@dataclass(frozen=True, slots=True)
class LinkFault:
    """One parsed entry."""

    kind: str
    link: str
    direction: str
    start: float
    end: float
    probability: float = 0.0
    length: float = 1.0  # burst: mean datagrams
    delay: float = 0.0  # s
    jitter: float = 0.0  # s
    gap: float = 0.0  # s
    label: str = ""

    def acts_on(self, direction: str) -> bool:
        return self.direction in (direction, "both")


def _probability(f: _Fields) -> float:
    p = f.number("probability")
    if not 0.0 <= p <= 1.0:
        raise f.fail("probability", "must be in [0, 1]", f.raw.get("probability"))
    return p


def _seconds(f: _Fields, key: str, default: float | None, positive: bool = False) -> float:
    v = f.number(key, default)
    if v < 0.0 or (positive and v == 0.0):
        raise f.fail(key, f"must be {'>' if positive else '>='} 0 s", f.raw.get(key))
    return v


def parse_link_fault(raw: Any, where: str) -> LinkFault:
    """One ``link_faults[i]`` entry."""
    if not isinstance(raw, dict):
        raise SimConfigError(f"{where}: expected a mapping with a 'type' (got {raw!r})")
    f = _Fields(raw, where)
    kind = f.choice("type", LINK_FAULT_TYPES)
    _check_keys(f, ("type", "link", "direction", "start", "end", "label") + _KEYS[kind])
    link = f.choice("link", LINKS)
    direction = f.choice("direction", DIRECTIONS, "out")
    start, end = window_times(f)
    label = raw.get("label", "")
    if not isinstance(label, str):
        raise f.fail("label", "must be a string", label)
    common = {"kind": kind, "link": link, "direction": direction, "start": start, "end": end,
              "label": label}
    if kind == "loss":
        return LinkFault(**common, probability=_probability(f))
    if kind == "burst":
        length = f.number("length")
        if length < 1.0:
            raise f.fail("length", "must be >= 1 (mean datagrams per burst)", raw.get("length"))
        return LinkFault(**common, probability=_probability(f), length=length)
    if kind == "latency":
        return LinkFault(**common, delay=_seconds(f, "delay", None),
                         jitter=_seconds(f, "jitter", 0.0))
    if kind == "reorder":
        return LinkFault(**common, probability=_probability(f),
                         gap=_seconds(f, "gap", 0.005, positive=True))
    return LinkFault(**common, probability=_probability(f), gap=_seconds(f, "gap", 0.0))


def parse_link_faults(value: Any, source: str, path: str = "link_faults") -> list[LinkFault]:
    """Validate the whole list, ``sim`` and ``gcs`` entries alike (``None`` = none)."""
    if value is None:
        return []
    if not isinstance(value, list):
        raise SimConfigError(f"{source}: {path}: must be a list of entries (got {value!r})")
    return [parse_link_fault(raw, f"{source}: {path}[{i}]") for i, raw in enumerate(value)]


class LinkFaultModel:
    """The fate of each datagram: the delays of the copies delivered (none = lost)."""

    def __init__(self, faults: Sequence[LinkFault], seed: int) -> None:
        self.faults = [f for f in faults if f.link == "sim"]
        seq = np.random.SeedSequence(seed, spawn_key=(_SEED_TAG,))
        self._rng = {d: np.random.default_rng(s) for d, s in zip(("out", "in"), seq.spawn(2),
                                                                   strict=True)}
        self._burst = {"out": False, "in": False}
        self.counts = {f"{d}_{k}": 0 for d in ("out", "in")
                       for k in ("datagrams", "lost", "delayed", "duplicated")}

    def __len__(self) -> int:
        return len(self.faults)

    def has(self, direction: str) -> bool:
        return any(f.acts_on(direction) for f in self.faults)

    def decide(self, direction: str, t: float) -> list[float]:
        """Delays (s) of the copies of one datagram at sim time ``t``; ``[]`` = lost."""
        c = self.counts
        c[f"{direction}_datagrams"] += 1
        active = [f for f in self.faults if f.acts_on(direction) and f.start <= t < f.end]
        if not active:
            return [0.0]
        rng = self._rng[direction]
        delay, extra = 0.0, []
        lost = False
        for f in active:
            u = float(rng.random())  # one draw per entry and datagram: a fixed stream
            if f.kind == "loss":
                lost = lost or u < f.probability
            elif f.kind == "burst":
                if self._burst[direction]:
                    self._burst[direction] = u >= 1.0 / f.length
                    lost = True
                elif u < f.probability:
                    self._burst[direction] = True
                    lost = True
            elif f.kind == "latency":
                delay += f.delay + f.jitter * u
            elif f.kind == "reorder" and u < f.probability:
                delay += f.gap
            elif f.kind == "duplicate" and u < f.probability:
                extra.append(f.gap)
        if lost:
            c[f"{direction}_lost"] += 1
            return []
        if delay > 0.0:
            c[f"{direction}_delayed"] += 1
        c[f"{direction}_duplicated"] += len(extra)
        return [delay] + [delay + g for g in extra]


# --- real time: wall-clock queues -------------------------------------------------------

class RealtimeLink:
    """Delayed datagrams waiting for their wall-clock time, both directions."""

    def __init__(self, model: LinkFaultModel) -> None:
        self.model = model
        self.inbound = model.has("in")
        self._q: list[tuple[float, int, str, bytes, Any]] = []
        self._seq = 0

    def route(self, direction: str, data: bytes, addr: Any, t_sim: float,
              now: float) -> list[tuple[bytes, Any]]:
        """The copies to pass on now; the delayed ones are queued."""
        now_list = []
        for d in self.model.decide(direction, t_sim):
            if d <= 0.0:
                now_list.append((data, addr))
            else:
                self._seq += 1
                heapq.heappush(self._q, (now + d, self._seq, direction, data, addr))
        return now_list

    def due(self, now: float) -> list[tuple[str, bytes, Any]]:
        out = []
        q = self._q
        while q and q[0][0] <= now:
            _, _, direction, data, addr = heapq.heappop(q)
            out.append((direction, data, addr))
        return out

    def next_due(self) -> float:
        return self._q[0][0] if self._q else math.inf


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


def wall() -> float:
    """The clock real-time delays count in."""
    return time.monotonic()
