"""Reading fomav logs, complete or cut short by a crash.

Every tool (info, export, plot, recover, replay) opens a log through
:func:`open_log`, which turns each kind of bad input into one
:class:`fomav.errors.UserError` line: missing, empty, not MCAP, MCAP written by
something other than fomav, or cut before the first complete chunk. A finished
log opens from its summary (header, metadata, statistics) without reading a
chunk; any other file is scanned. Messages are read record by record
(:func:`fomav.log.mcapio.scan_records`), so a file whose writer was killed reads
up to its last complete chunk.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import orjson
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.summary import Summary

from fomav.errors import UserError
from fomav.log import topics as T
from fomav.log.mcapio import (
    MAGIC,
    NotMcapError,
    ScanResult,
    chunk_at,
    corrupt_reason,
    scan_records,
)


@dataclass
class LogMessage:
    """One message: topic, log time (ns, sim clock), raw JSON bytes."""

    topic: str
    t_ns: int
    data: bytes
    schema: str

    def obj(self) -> Any:
        """The decoded JSON object."""
        return orjson.loads(self.data)


@dataclass
class FomavLog:
    """An opened, validated fomav log. Each iteration re-reads the file from the start."""

    path: Path
    library: str
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = False
    stop_reason: str = ""
    _summary: Summary | None = field(default=None, compare=False, repr=False)  # finished
    _by_index: bool = field(default=False, compare=False, repr=False)  # chunks name channels

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[LogMessage]:
        """Messages in file order (per topic in time order), optionally only ``topics``.

        Some topics of a finished log: only the chunks whose index names one of their
        channels are read (a corrupt chunk of other topics goes unnoticed; all topics,
        as ``info`` reads them, read every chunk)."""
        wanted = set(topics) if topics is not None else None
        if wanted is not None and self._by_index:
            yield from self._indexed(wanted)
            return
        schemas: dict[int, str] = {}
        channels: dict[int, tuple[str, str]] = {}
        result = ScanResult()
        with open(self.path, "rb") as f:
            for rec in scan_records(f, result):
                if isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    if ch is not None and (wanted is None or ch[0] in wanted):
                        yield LogMessage(ch[0], rec.log_time, rec.data, ch[1])
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, schemas.get(rec.schema_id, ""))
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
        self.complete = result.complete
        self.stop_reason = result.stop_reason

    def topics(self) -> list[str]:
        """The topics that hold messages, sorted: a finished log's from its statistics."""
        summary = self._summary
        counts = summary.statistics.channel_message_counts if summary is not None else None
        if not counts:  # not finished, or no per-channel counts written
            return sorted({m.topic for m in self.messages()})
        return sorted({ch.topic for cid, ch in summary.channels.items() if counts.get(cid)})

    def message_count(self) -> int:
        """Messages in the log: a finished log's from its statistics."""
        if self._summary is not None:
            return self._summary.statistics.message_count
        return sum(1 for _ in self.messages())

    def _indexed(self, wanted: set[str]) -> Iterator[LogMessage]:
        summary = self._summary
        schemas = {sid: sc.name for sid, sc in summary.schemas.items()}
        channels = {cid: (ch.topic, schemas.get(ch.schema_id, ""))
                    for cid, ch in summary.channels.items() if ch.topic in wanted}
        with open(self.path, "rb") as f:
            for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                if channels.keys().isdisjoint(ci.message_index_offsets):
                    continue
                try:
                    records = chunk_at(f, ci.chunk_start_offset, ci.chunk_length)
                except Exception as exc:  # noqa: BLE001 - as the scan: the readable part ends
                    self.complete = False
                    self.stop_reason = corrupt_reason(ci.chunk_start_offset, exc)
                    return
                for rec in records:
                    if isinstance(rec, Message):
                        ch = channels.get(rec.channel_id)
                        if ch is not None:
                            yield LogMessage(ch[0], rec.log_time, rec.data, ch[1])

    def records(self) -> Iterator[Any]:
        """Schema, channel, message and metadata records in file order (for recovery)."""
        result = ScanResult()
        with open(self.path, "rb") as f:
            yield from scan_records(f, result)
        self.complete = result.complete
        self.stop_reason = result.stop_reason

    def decoded(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """``(topic, t_ns, object)`` for every message (undecodable JSON is skipped)."""
        for m in self.messages(topics):
            try:
                yield m.topic, m.t_ns, orjson.loads(m.data)
            except orjson.JSONDecodeError:
                continue


def _check_file(path: Path) -> None:
    if not path.exists():
        raise UserError(f"{path}: no such log file")
    if path.is_dir():
        raise UserError(f"{path}: is a directory; expected an MCAP log file")
    if path.stat().st_size == 0:
        spool = T.spool_path(path)
        if spool.exists():
            raise UserError(f"{path}: not built yet, or its writer was stopped; the flight's "
                            f"records are in {spool}: `fomav log recover {path} OUT.mcap` "
                            "builds the log from them")
        raise UserError(f"{path}: empty file; expected an MCAP log written by fomav")
    if not os.access(path, os.R_OK):
        raise UserError(f"{path}: not readable")


def open_log(path: str | os.PathLike[str]) -> FomavLog:
    """Open and validate a fomav log; raise :class:`UserError` (one line) if it is not one."""
    p = Path(path)
    _check_file(p)
    return _from_summary(p) or _scanned(p)


def _scanned(p: Path) -> FomavLog:
    """Any file, read from its start to its end or its first bad record."""
    result = ScanResult()
    metadata: dict[str, dict[str, str]] = {}
    any_message = False
    try:
        with open(p, "rb") as f:
            for rec in scan_records(f, result):
                if isinstance(rec, Metadata):
                    metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Message):
                    any_message = True
    except NotMcapError:
        raise UserError(
            f"{p}: not an MCAP file (bad magic); expected a log written by fomav"
        ) from None
    library = result.header.library if result.header else ""
    if result.header is None:
        raise UserError(f"{p}: MCAP file cut before its header ({result.stop_reason}); "
                        "nothing to read")
    if not library.startswith(T.LIBRARY_PREFIX) and T.FOMAV_METADATA not in metadata:
        raise UserError(f"{p}: MCAP file written by {library or 'an unknown writer'!r}, "
                        "not by fomav; expected a fomav flight log")
    if not any_message and not result.complete:
        raise UserError(f"{p}: fomav log {result.stop_reason} before its first complete chunk; "
                        "no messages to read")
    return FomavLog(p, library, metadata, result.complete, result.stop_reason)


def _from_summary(p: Path) -> FomavLog | None:
    """A finished fomav log opened from its summary by ``mcap``'s seeking reader (header,
    metadata by their index, the message count), no chunk read; ``None`` for any other
    file (cut, foreign, no summary, not MCAP), which the scan then reads and names."""
    try:
        with open(p, "rb") as f:
            f.seek(-len(MAGIC), os.SEEK_END)
            if f.read() != MAGIC:
                return None
            f.seek(0)
            reader = SeekingReader(f)  # reads the leading magic
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                return None
            header = reader.get_header()
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except Exception:  # noqa: BLE001 - anything unreadable: the scan says what
        return None
    if not header.library.startswith(T.LIBRARY_PREFIX) and T.FOMAV_METADATA not in metadata:
        return None
    if summary.statistics.message_count == 0:
        return None
    # chunks read by their index only where every chunk's index names its channels
    by_index = bool(summary.chunk_indexes) and all(
        ci.message_index_offsets for ci in summary.chunk_indexes)
    return FomavLog(p, header.library, metadata, complete=True, _summary=summary,
                    _by_index=by_index)
