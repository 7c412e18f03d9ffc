"""MCAP records in and out: a cheap chunked writer and a reader that survives truncation.

Why not ``mcap.writer.Writer`` for the hot path: its ``add_message`` costs ~3 µs
(a dataclass and a record builder per message) and it compresses chunks on the
caller's thread. Here a message is appended in place to the open chunk's
``bytearray`` (:class:`fomav.log.chunk.OpenChunk`, compiled: a raw frame's message
built there too) and finished chunks are compressed and written by a
background thread (zstd and file writes release the GIL). The rare records
(schema, channel, chunk, indexes, statistics, footer) are serialised by the
``mcap`` package's own record classes, so the file is the format the ``mcap``
reader expects: chunks with message indexes, then a summary with schemas,
channels, statistics, chunk and metadata indexes and summary offsets.

Crash window: a chunk is closed when it exceeds ``chunk_size`` bytes or spans
``flush_interval`` seconds of log time or of wall time, whichever comes first,
and every closed chunk is written and flushed to the OS. ``kill -9`` loses the
open chunk and at most the one being compressed.
"""

from __future__ import annotations

import io
import os
import queue
import struct
import sys
import threading
import time
import zlib
from array import array
from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import BinaryIO

import zstandard
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import get_chunk_data_stream

from fomav.log.chunk import OpenChunk

MAGIC = b"\x89MCAP0\r\n"
_REC_HDR = struct.Struct("<BQ")
_BIG_ENDIAN = sys.byteorder == "big"
assert array("Q").itemsize == 8


def _record_bytes(record: McapRecord) -> bytes:
    b = RecordBuilder()
    record.write(b)
    return b.end()


def _message_index_bytes(channel_id: int, records: array) -> bytes:
    """A MessageIndex record from the flat ``(log_time, offset)`` pairs, without a Python
    loop (the writer thread holds the GIL for Python work, which delays the FC's loop)."""
    n = len(records) // 2
    if _BIG_ENDIAN:
        records = array("Q", records)
        records.byteswap()
    return (struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + 16 * n, channel_id, 16 * n)
            + records.tobytes())


class McapWriter:
    """Chunked, zstd-compressed MCAP writer with a summary; see the module doc."""

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        library: str,
        profile: str = "",
        chunk_size: int = 256 * 1024,
        flush_interval: float | None = 0.5,
        compression_level: int = 1,
        background: bool = True,
    ) -> None:
        self._f: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._chunk_size = chunk_size
        self._interval_ns = int(flush_interval * 1e9) if flush_interval else 2**63
        self._interval_wall = flush_interval or float("inf")
        self._zstd = zstandard.ZstdCompressor(level=compression_level)
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._counts: dict[int, int] = defaultdict(int)
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._t_start = 2**64 - 1
        self._t_end = 0
        self._n_messages = 0
        self._offset = 0
        self._chunk = OpenChunk(time.monotonic())
        self._error: BaseException | None = None
        self._closed = False
        self._write_raw(MAGIC + _record_bytes(Header(profile=profile, library=library)))
        self._f.flush()
        self._queue: queue.SimpleQueue | None = None
        self._thread: threading.Thread | None = None
        if background:
            self._queue = queue.SimpleQueue()
            self._thread = threading.Thread(target=self._worker, name="mcap-writer", daemon=True)
            self._thread.start()

    # --- records added on the caller's thread ------------------------------------

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Register a schema; its record goes into the open chunk (chunks self-describe)."""
        sid = len(self._schemas) + 1
        schema = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._schemas[sid] = schema
        self._chunk.buf += _record_bytes(schema)
        return sid

    def add_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        """Register a channel; its record goes into the open chunk."""
        cid = len(self._channels) + 1
        channel = Channel(id=cid, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata={})
        self._channels[cid] = channel
        self._chunk.buf += _record_bytes(channel)
        return cid

    def add_message(self, channel_id: int, t_ns: int, data: bytes) -> None:
        """Append one message to the open chunk: the hot path, kept to a few operations
        (counts and time bounds come from the index when the chunk closes)."""
        self.add_messages(channel_id, t_ns, (data,))

    def add_messages(self, channel_id: int, t_ns: int, datas: Sequence[bytes]) -> None:
        """Append messages of one channel at one log time (e.g. the frames of a datagram)."""
        self._open(t_ns).put(channel_id, t_ns, datas)
        if len(self._chunk.buf) > self._chunk_size:
            self.flush()

    def add_raw(self, channel_id: int, t_ns: int, frames: list[bytes]) -> None:
        """One ``fomav.MavlinkRaw`` message (``{"frame":"<base64>"}``) per frame, at one
        log time."""
        self._open(t_ns).put_raw(channel_id, t_ns, frames)
        if len(self._chunk.buf) > self._chunk_size:
            self.flush()

    def _open(self, t_ns: int) -> OpenChunk:
        """The chunk a message at ``t_ns`` goes into: the open one, unless it spans the
        flush interval of log time or wall time already (then closed first)."""
        c = self._chunk
        if c.index and (t_ns - c.t_first >= self._interval_ns
                        or time.monotonic() - c.wall_start >= self._interval_wall):
            self.flush()
            c = self._chunk
        return c

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a metadata record (after closing the open chunk, as the format requires)."""
        self.flush()
        self._submit(("meta", name, {str(k): str(v) for k, v in data.items()}))

    def flush(self) -> None:
        """Close the open chunk and hand it to the writer thread (no-op when it is empty)."""
        c = self._chunk
        self._chunk = OpenChunk(time.monotonic())
        if not c.index:
            if c.buf:  # schema/channel records only: carry them into the next chunk
                self._chunk.buf += c.buf
            return
        t_min, t_max, n = 2**64 - 1, 0, 0
        counts = self._counts
        for cid, idx in c.index.items():
            times = idx[0::2]
            counts[cid] += len(times)
            n += len(times)
            t_min = min(t_min, min(times))
            t_max = max(t_max, max(times))
        c.n, c.t_min, c.t_max = n, t_min, t_max
        self._n_messages += n
        self._t_start = min(self._t_start, t_min)
        self._t_end = max(self._t_end, t_max)
        self._submit(("chunk", c))

    def close(self) -> None:
        """Write the last chunk, the data end and the summary; close the file."""
        if self._closed:
            return
        self._closed = True
        self.flush()
        if self._thread is not None:
            self._submit(None)
            self._thread.join()
        try:
            self._write_summary()
        finally:
            self._f.close()
        if self._error is not None:
            raise OSError(f"writing the log failed: {self._error}") from self._error

    @property
    def message_count(self) -> int:
        """Messages added so far (including the open chunk)."""
        return self._n_messages + sum(len(i) for i in self._chunk.index.values()) // 2

    # --- the writer thread ----------------------------------------------------------

    def _submit(self, item: tuple | None) -> None:
        if self._queue is None:
            if item is not None:
                self._handle(item)
        else:
            self._queue.put(item)

    def _worker(self) -> None:
        assert self._queue is not None
        while (item := self._queue.get()) is not None:
            self._handle(item)

    def _handle(self, item: tuple) -> None:
        if self._error is not None:
            return
        try:
            if item[0] == "chunk":
                self._write_chunk(item[1])
            else:
                self._write_metadata(item[1], item[2])
            self._f.flush()
        except BaseException as exc:  # noqa: BLE001 - reported from close()
            self._error = exc

    def _write_raw(self, data: bytes) -> None:
        self._f.write(data)
        self._offset += len(data)

    def _write_chunk(self, c: OpenChunk) -> None:
        raw = bytes(c.buf)
        compressed = self._zstd.compress(raw)
        chunk = Chunk(
            message_start_time=c.t_min,
            message_end_time=c.t_max,
            uncompressed_size=len(raw),
            uncompressed_crc=zlib.crc32(raw),
            compression="zstd",
            data=compressed,
        )
        chunk_bytes = _record_bytes(chunk)
        start = self._offset
        self._write_raw(chunk_bytes)
        index_start = self._offset
        offsets: dict[int, int] = {}
        parts = []
        pos = index_start
        for cid, records in c.index.items():
            rec = _message_index_bytes(cid, records)
            offsets[cid] = pos
            pos += len(rec)
            parts.append(rec)
        self._write_raw(b"".join(parts))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=c.t_min,
            message_end_time=c.t_max,
            chunk_start_offset=start,
            chunk_length=len(chunk_bytes),
            message_index_offsets=offsets,
            message_index_length=pos - index_start,
            compression="zstd",
            compressed_size=len(compressed),
            uncompressed_size=len(raw),
        ))

    def _write_metadata(self, name: str, data: dict[str, str]) -> None:
        rec = _record_bytes(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._offset, length=len(rec),
                                                    name=name))
        self._write_raw(rec)

    def _write_summary(self) -> None:
        self._write_raw(_record_bytes(DataEnd(data_section_crc=0)))
        summary_start = self._offset
        groups: list[tuple[int, list[McapRecord]]] = [
            (Opcode.SCHEMA, list(self._schemas.values())),
            (Opcode.CHANNEL, list(self._channels.values())),
            (Opcode.STATISTICS, [self._statistics()]),
            (Opcode.CHUNK_INDEX, list(self._chunk_indexes)),
            (Opcode.METADATA_INDEX, list(self._metadata_indexes)),
        ]
        offsets = []
        for opcode, records in groups:
            if not records:
                continue
            data = b"".join(_record_bytes(r) for r in records)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=self._offset,
                                         group_length=len(data)))
            self._write_raw(data)
        offset_start = self._offset
        self._write_raw(b"".join(_record_bytes(o) for o in offsets))
        # Footer CRC 0 = not computed (allowed by the spec).
        footer = Footer(summary_start=summary_start, summary_offset_start=offset_start,
                        summary_crc=0)
        self._write_raw(_record_bytes(footer) + MAGIC)

    def _statistics(self) -> Statistics:
        n = self._n_messages
        return Statistics(
            message_count=n,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes),
            message_start_time=self._t_start if n else 0,
            message_end_time=self._t_end if n else 0,
            channel_message_counts=dict(self._counts),
        )


# --- reading, robust to a crash ------------------------------------------------------

_READERS = {
    Opcode.HEADER: lambda s, n: Header.read(s),
    Opcode.FOOTER: lambda s, n: Footer.read(s),
    Opcode.SCHEMA: lambda s, n: Schema.read(s),
    Opcode.CHANNEL: lambda s, n: Channel.read(s),
    Opcode.MESSAGE: lambda s, n: Message.read(s, n),
    Opcode.CHUNK: lambda s, n: Chunk.read(s),
    Opcode.METADATA: lambda s, n: Metadata.read(s),
    Opcode.STATISTICS: lambda s, n: Statistics.read(s),
    Opcode.DATA_END: lambda s, n: DataEnd.read(s),
}


_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


def chunk_records(chunk: Chunk) -> list[McapRecord]:
    """The schema, channel and message records of ``chunk``, decompressed and its CRC
    checked by ``mcap`` (``get_chunk_data_stream``).

    Why not ``mcap``'s ``breakup_chunk``: it reads each field of each message from a
    stream, ~7 µs a message (a 25 s flight's log has ~86,000); here a message's fields
    are one ``unpack_from`` of the chunk's bytes. A record that runs past the chunk's end
    raises, as a cut chunk must: none of its records are read.
    """
    stream, size = get_chunk_data_stream(chunk, validate_crc=True)
    data = stream.read(size)
    records: list[McapRecord] = []
    pos = 0
    while pos < size:
        if pos + 9 > size:
            raise ValueError("a record header cut by the chunk's end")
        opcode, length = _REC_HDR.unpack_from(data, pos)
        body = pos + 9
        pos = body + length
        if pos > size:
            raise ValueError("a record runs past the chunk's end")
        if opcode == Opcode.MESSAGE:
            if length < _MESSAGE_HEAD.size:
                raise ValueError("a message record shorter than its header")
            cid, seq, log_time, publish_time = _MESSAGE_HEAD.unpack_from(data, body)
            records.append(Message(channel_id=cid, log_time=log_time, publish_time=publish_time,
                                   sequence=seq, data=data[body + _MESSAGE_HEAD.size:pos]))
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            records.append(_READERS[opcode](ReadDataStream(io.BytesIO(data[body:pos])), length))
    return records


def chunk_at(f: BinaryIO, offset: int, length: int) -> list[McapRecord]:
    """The records of the chunk record of ``length`` bytes at ``offset`` (a chunk index's
    place); raises where it does not read, as :func:`chunk_records` does."""
    f.seek(offset)
    data = f.read(length)
    if len(data) < length or length < 9:
        raise ValueError("the file ends inside the chunk")
    opcode, size = _REC_HDR.unpack_from(data)
    if opcode != Opcode.CHUNK or 9 + size != length:
        raise ValueError("no chunk record where its index says")
    return chunk_records(Chunk.read(ReadDataStream(io.BytesIO(data[9:]))))


def corrupt_reason(offset: int, exc: BaseException) -> str:
    """Why a reading stopped at the record at ``offset`` (``ScanResult.stop_reason``)."""
    return f"corrupt record at byte {offset}: {exc}"


class NotMcapError(ValueError):
    """The file does not start with the MCAP magic."""


@dataclass
class ScanResult:
    """What a scan ended with: whether the file was complete, and why it stopped if not."""

    complete: bool = False
    stop_reason: str = ""
    stop_offset: int = 0
    header: Header | None = None


def scan_records(f: BinaryIO, result: ScanResult) -> Iterator[McapRecord]:
    """Yield every record of an MCAP stream in file order, chunks opened.

    Stops cleanly (setting ``result``) at the first truncated or corrupt record
    instead of raising: a file cut by ``kill -9`` yields every complete chunk.
    Summary-section records are not yielded; ``result.complete`` says whether a
    footer and closing magic were found.
    """
    if f.read(8) != MAGIC:
        raise NotMcapError("not an MCAP file")
    offset = 8
    in_summary = False
    while True:
        hdr = f.read(9)
        if len(hdr) < 9:
            result.stop_reason = "truncated (no summary: the writer did not finish)"
            result.stop_offset = offset
            return
        opcode, length = _REC_HDR.unpack(hdr)
        body = f.read(length) if length < 2**32 else b""
        if len(body) < length:
            result.stop_reason = f"truncated inside a record at byte {offset}"
            result.stop_offset = offset
            return
        offset += 9 + length
        reader = _READERS.get(opcode)
        if reader is None:
            continue
        try:
            record = reader(ReadDataStream(io.BytesIO(body)), length)
            inner = chunk_records(record) if isinstance(record, Chunk) else None
        except Exception as exc:  # noqa: BLE001 - a corrupt record ends the readable part
            result.stop_reason = corrupt_reason(offset - 9 - length, exc)
            result.stop_offset = offset - 9 - length
            return
        if isinstance(record, Header):
            result.header = record
        elif isinstance(record, DataEnd):
            in_summary = True
        elif isinstance(record, Footer):
            result.complete = f.read(8) == MAGIC
            if not result.complete:
                result.stop_reason = "footer without closing magic"
            return
        elif inner is not None:
            yield from inner
        elif not in_summary and not isinstance(record, Statistics):
            yield record
