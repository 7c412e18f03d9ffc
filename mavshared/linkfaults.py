"""Link faults on a MAVLink link: parsing, seeded per-datagram decisions, a wall-clock queue.

Shared by both ends so that the sim link and the GCS link fault the same way
from the same scenario entries: the simulator applies ``link: sim`` entries
(``sim/linkfaults.py`` adds its error class and its lockstep schedule), the flight
controller applies ``link: gcs`` entries (``fomav/gcs/link.py``). This module
knows no transport: a datagram is opaque bytes with an opaque address.

An entry (``link_faults[i]``) has a ``type``, a ``link`` (``sim`` | ``gcs``),
a ``direction`` (``out``: what the applying process sends, the default;
``in``: what it receives; ``both``), a window ``[start, end)`` in simulated
seconds and an optional ``label``:

* ``loss``: each datagram is lost with ``probability``;
* ``burst``: Gilbert-Elliott bursts: a burst starts at a datagram with
  ``probability`` and lasts a geometric number of datagrams of mean ``length``;
* ``latency``: each datagram is delayed by ``delay + U(0, jitter)`` s;
* ``reorder``: with ``probability`` a datagram is held back by ``gap`` s;
* ``duplicate``: with ``probability`` a second copy follows after ``gap`` s.

Entries act in list order on each datagram (losses decide, delays add), one
uniform draw per active entry and datagram, from a generator seeded by the
scenario seed: one stream per link and direction. Errors are ``ValueError``
whose text is one line, ``source: link_faults[i].key: expected (got value)``.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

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
# SeedSequence spawn keys: the sim link's stream predates the GCS link's (kept bit for bit).
SEED_TAGS = {"sim": 0x11F7, "gcs": 0x6C5}

TextNumber = Callable[[str], float]  # a string value -> float, or ValueError("expected ...")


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


# --- parsing --------------------------------------------------------------------------

class _Entry:
    """Reads one entry's keys, naming ``where.key`` in every error."""

    def __init__(self, raw: Mapping[str, Any], where: str, text: TextNumber | None) -> None:
        self.raw, self.where, self.text = raw, where, text

    def fail(self, key: str, expected: str, got: str | None = "") -> ValueError:
        return ValueError(f"{self.where}.{key}: {expected}{'' if got is None else got}")

    def bad(self, key: str, expected: str) -> ValueError:
        return self.fail(key, expected, f" (got {self.raw.get(key)!r})")

    def number(self, key: str, default: float | None = None, finite: bool = True) -> float:
        if key not in self.raw:
            if default is None:
                raise self.fail(key, "missing (expected a number)")
            return default
        value = self.raw[key]
        if isinstance(value, int | float) and not isinstance(value, bool):
            out = float(value)
        elif isinstance(value, str) and self.text is not None:
            try:
                out = self.text(value)
            except ValueError as exc:
                raise self.bad(key, str(exc)) from None
        else:
            raise self.bad(key, "must be a number")
        if math.isnan(out) or (finite and math.isinf(out)):
            raise self.bad(key, "must be a finite number")
        return out

    def choice(self, key: str, options: Sequence[str], default: str | None = None) -> str:
        value = self.raw.get(key, default)
        if value is None:
            raise self.fail(key, f"missing (expected one of {', '.join(options)})")
        if value not in options:
            raise self.fail(key, f"must be one of {', '.join(options)}", f" (got {value!r})")
        return value

    def probability(self) -> float:
        p = self.number("probability")
        if not 0.0 <= p <= 1.0:
            raise self.bad("probability", "must be in [0, 1]")
        return p

    def seconds(self, key: str, default: float | None, positive: bool = False) -> float:
        v = self.number(key, default)
        if v < 0.0 or (positive and v == 0.0):
            raise self.bad(key, f"must be {'>' if positive else '>='} 0 s")
        return v


def parse_link_fault(raw: Any, where: str, text: TextNumber | None = None) -> LinkFault:
    """One ``link_faults[i]`` entry (``where`` = ``"source: link_faults[i]"``).

    ``text`` reads numbers given as strings (the simulator's ``'5/7*pi'``
    expressions); without it a string is not a number.
    """
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: expected a mapping with a 'type' (got {raw!r})")
    f = _Entry(raw, where, text)
    kind = f.choice("type", LINK_FAULT_TYPES)
    allowed = ("type", "link", "direction", "start", "end", "label") + _KEYS[kind]
    unknown = sorted(set(raw) - set(allowed), key=str)
    if unknown:
        raise f.fail(str(unknown[0]), f"unknown key (expected one of {', '.join(allowed)})")
    link = f.choice("link", LINKS)
    direction = f.choice("direction", DIRECTIONS, "out")
    start = f.number("start", 0.0)
    end = f.number("end", math.inf, finite=False)
    if end <= start:
        raise f.fail("end", "must be greater than start", f" (got end={end:g}, start={start:g})")
    label = raw.get("label", "")
    if not isinstance(label, str):
        raise f.bad("label", "must be a string")
    common = {"kind": kind, "link": link, "direction": direction, "start": start, "end": end,
              "label": label}
    if kind == "loss":
        return LinkFault(**common, probability=f.probability())
    if kind == "burst":
        length = f.number("length")
        if length < 1.0:
            raise f.bad("length", "must be >= 1 (mean datagrams per burst)")
        return LinkFault(**common, probability=f.probability(), length=length)
    if kind == "latency":
        return LinkFault(**common, delay=f.seconds("delay", None),
                         jitter=f.seconds("jitter", 0.0))
    if kind == "reorder":
        return LinkFault(**common, probability=f.probability(),
                         gap=f.seconds("gap", 0.005, positive=True))
    return LinkFault(**common, probability=f.probability(), gap=f.seconds("gap", 0.0))


def parse_link_faults(value: Any, source: str, path: str = "link_faults",
                      text: TextNumber | None = None) -> list[LinkFault]:
    """Validate the whole list, ``sim`` and ``gcs`` entries alike (``None`` = none)."""
    if value is None:
        return []
    if not isinstance(value, list):
        raise ValueError(f"{source}: {path}: must be a list of entries (got {value!r})")
    return [parse_link_fault(raw, f"{source}: {path}[{i}]", text) for i, raw in enumerate(value)]


# --- decisions ------------------------------------------------------------------------

class LinkFaultModel:
    """The fate of each datagram on one link: the delays of its copies (none = lost)."""

    def __init__(self, faults: Sequence[LinkFault], seed: int, link: str) -> None:
        self.link = link
        self.faults = [f for f in faults if f.link == link]
        seq = np.random.SeedSequence(seed, spawn_key=(SEED_TAGS[link],))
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


# --- real time: the wall-clock queue ----------------------------------------------------

class RealtimeLink:
    """Delayed datagrams waiting for their wall-clock time (:func:`wall`), both directions."""

    def __init__(self, model: LinkFaultModel) -> None:
        self.model = model
        self.inbound = model.has("in")
        self._q: list[tuple[float, int, str, bytes, Any]] = []
        self._seq = 0

    def route(self, direction: str, data: bytes, addr: Any, t_sim: float,
              now: float) -> list[tuple[bytes, Any]]:
        """The copies to pass on now; the delayed ones are queued until ``now + delay``."""
        now_list = []
        for d in self.model.decide(direction, t_sim):
            if d <= 0.0:
                now_list.append((data, addr))
            else:
                self._seq += 1
                heapq.heappush(self._q, (now + d, self._seq, direction, data, addr))
        return now_list

    def due(self, now: float) -> list[tuple[str, bytes, Any]]:
        """The queued copies whose time has come, in delivery order."""
        out = []
        q = self._q
        while q and q[0][0] <= now:
            _, _, direction, data, addr = heapq.heappop(q)
            out.append((direction, data, addr))
        return out

    def next_due(self) -> float:
        return self._q[0][0] if self._q else math.inf

    def __len__(self) -> int:
        return len(self._q)


def wall() -> float:
    """The clock real-time delays count in."""
    return time.monotonic()
