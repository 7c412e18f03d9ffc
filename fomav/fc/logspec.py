"""What the FC's log writer needs to open the file: one small picklable record, so that the
FC can start its writer (:mod:`fomav.fc.logpipe`) without importing the writer's side
(:mod:`fomav.fc.logtopics`, the MCAP writer); the forked writer imports that when it
builds the file."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class WriterSpec:
    """Everything the writer needs to open the file (picklable: it crosses the fork)."""

    path: str | None  # None: no file (the live view only)
    metadata: dict[str, dict[str, Any]]
    command_line: list[str]
    home: tuple[float, float, float]  # lat, lon, alt of the paper's world origin
    nominal: float | None  # real time: the nominal period (s); lockstep: None
    writer: dict[str, Any] = field(default_factory=dict)  # FlightLog options
    live: tuple[str, int] | None = None  # the live view's address (--foxglove), or None
    spool: bool = False  # lockstep: spool the records, build the log after the flight
    detach: bool = False  # the FC does not wait for the file (``fomav fc --log-detach``)
