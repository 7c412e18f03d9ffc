"""What the FC's log writer needs to open the file: one small picklable record, so that the
FC can start its writer (:mod:`fomav.fc.logpipe`) without importing the writer's side
(:mod:`fomav.fc.logtopics`, the MCAP writer); the forked writer imports that when it
builds the file."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

Maps = Mapping[str, Mapping[str, Any]]
# the metadata maps, or what makes them: called by the writer after the fork, so that the
# FC's start-up does not wait for them (fomav.fc.logmeta.fc_metadata reads files, dumps YAML)
MetadataSource = Maps | Callable[[], Maps]


@dataclass
class WriterSpec:
    """Everything the writer needs to open the file (it crosses the fork; resolved, it is
    plain data: the spool's header)."""

    path: str | None  # None: no file (the live view only)
    metadata: MetadataSource  # :meth:`resolve` makes it the maps
    command_line: list[str]
    home: tuple[float, float, float]  # lat, lon, alt of the paper's world origin
    nominal: float | None  # real time: the nominal period (s); lockstep: None
    writer: dict[str, Any] = field(default_factory=dict)  # FlightLog options
    live: tuple[str, int] | None = None  # the live view's address (--foxglove), or None
    spool: bool = False  # lockstep: spool the records, build the log after the flight
    detach: bool = False  # the FC does not wait for the file (``fomav fc --log-detach``)
    build_nice: int = 0  # the spooled file's build after the flight (``--log-build-nice``)
    start_unix_ns: int | None = None  # wall clock at the FC's start (None: when the log opens)

    def resolve(self) -> None:
        """The metadata as plain maps (made now if the FC gave what makes them)."""
        md = self.metadata() if callable(self.metadata) else self.metadata
        self.metadata = {k: dict(v) for k, v in md.items()}
