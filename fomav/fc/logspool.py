"""The lockstep log writer's spool: the FC's records kept as they came, the log built
from them once the flight is over.

Why: in lockstep both processes of the pair keep a core busy (bounded spins), so
every µs the writer spends building topics during the flight is a µs the pair
waits (docs/log.md, "What the log costs the pair"). During a lockstep flight
the writer therefore only copies the FC's records (:mod:`fomav.fc.logrecords`)
from their ring to ``LOG.records`` beside the log; when the FC is done it
builds the MCAP file from them with the same :class:`~fomav.fc.logtopics.LogRecorder`
that builds it live (real time, the live view), and removes the spool.

The spool is a header (:data:`MAGIC`, the :class:`~fomav.fc.logspec.WriterSpec`
as JSON) and the record stream as it came from the FC: what the page cache
holds survives a ``kill -9`` of the FC and the writer, and ``fomav log recover
LOG.records OUT`` builds the log from it (every complete record; a record cut
by the kill is dropped).
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import orjson

from fomav.errors import UserError
from fomav.fc.logspec import WriterSpec
from fomav.log.topics import spool_path

if TYPE_CHECKING:
    from fomav.fc.logtopics import LogRecorder

MAGIC = b"FOMAV-RECORDS 1\n"
LIMIT = 512 * 1024 * 1024  # spool bytes at most (~5 min of sim at 500 Hz): then built as it goes
_LEN = struct.Struct("<I")
READ_SIZE = 1 << 20


def open_spool(spec: WriterSpec) -> int:
    """Create the spool of ``spec.path`` with its header; the fd to append records to."""
    assert spec.path is not None
    head = orjson.dumps(asdict(spec))
    fd = os.open(spool_path(spec.path), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.write(fd, MAGIC + _LEN.pack(len(head)) + head)
    return fd


def read_spec(f: object, name: str) -> WriterSpec:
    """The header of an open spool: the writer's spec (a bad one is a UserError)."""
    read = f.read  # type: ignore[attr-defined]
    if read(len(MAGIC)) != MAGIC:
        raise UserError(f"{name}: not a fomav records spool (bad magic)")
    raw = read(_LEN.size)
    try:
        (n,) = _LEN.unpack(raw)
        doc = orjson.loads(read(n))
        return WriterSpec(**{**doc, "home": tuple(doc["home"]), "live": None})
    except (struct.error, orjson.JSONDecodeError, TypeError, KeyError) as exc:
        raise UserError(f"{name}: records spool with a bad header ({exc})") from None


def build(spool: str | os.PathLike[str], out: str | os.PathLike[str] | None = None,
          recorder: LogRecorder | None = None) -> bytes:
    """Build the log of ``spool`` at ``out`` (default: the path it was spooled for), or
    feed it into ``recorder`` (left open); returns what follows the last complete record
    (a record a kill cut, or the next read's)."""
    from fomav.fc.logtopics import BadRecord, LogRecorder  # the writer's side, to build

    with open(spool, "rb") as f:
        spec = read_spec(f, os.fspath(spool))
        start = f.tell()
        if out is not None:
            spec.path = os.fspath(out)
        rec = recorder if recorder is not None else LogRecorder.from_spec(spec)
        try:
            rest = feed(lambda: f.read(READ_SIZE), rec)
        except BadRecord as exc:
            if recorder is None:
                rec.close()  # everything before the bad record: nothing readable is lost
            raise UserError(f"{os.fspath(spool)}: the record at byte {start + exc.at} does "
                            f"not read ({exc}); {spec.path} holds the flight's records "
                            "before it") from None
    if recorder is None:
        rec.close()
    return rest


def feed(read: Callable[[], bytes], rec: LogRecorder, pending: bytes = b"") -> bytes:
    """Every record ``read()`` gives, until it gives nothing, into ``rec`` (``pending``:
    a cut record before them); returns what follows the last complete record. A record
    that does not read raises :class:`~fomav.fc.logtopics.BadRecord`, at its offset in
    what ``read()`` gave."""
    from fomav.fc.logtopics import BadRecord  # imported with ``rec``'s class already

    buf = bytearray(pending)
    used = -len(buf)  # bytes of the stream before ``buf``, from where ``read`` began
    while True:
        chunk = read()
        if not chunk:
            return bytes(buf)
        buf += chunk
        try:
            n = rec.feed(buf)
        except BadRecord as exc:
            exc.at += used  # where in what ``read`` gave
            raise
        used += n
        del buf[:n]


def error_path(log: str | os.PathLike[str]) -> Path:
    """Where a detached writer that failed leaves its one line (its terminal is gone)."""
    return Path(os.fspath(log) + ".error")


def lock(path: str) -> int:
    """An fd holding an exclusive ``flock`` on ``path``: taken before the writer is
    forked, so that no waiter can come before it; the writer holds it while it works."""
    import fcntl

    fd = os.open(path, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    return fd


def wait_built(log: str | os.PathLike[str], timeout: float = 120.0) -> str | None:
    """Wait until the writer of ``log`` is done (its lock is released; a writer killed
    releases it too). None if it finished the file (or there is no file: no log was
    begun), else one line saying what is left."""
    import fcntl
    import time

    try:
        fd = os.open(log, os.O_RDONLY)
    except FileNotFoundError:
        return None
    except OSError as exc:
        return f"{log}: {exc.strerror or exc}"
    try:
        end = time.monotonic() + timeout
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > end:
                    return f"{log}: its writer is still building it after {timeout:g} s"
                time.sleep(0.01)
    finally:
        os.close(fd)
    spool = spool_path(log)
    if not spool.exists():
        return None
    err = error_path(log)
    why = err.read_text().strip() if err.exists() else "the writer was stopped"
    return (f"{log}: not built ({why}); the flight's records are in {spool}: "
            f"`fomav log recover {spool} OUT.mcap` builds the log from them")

