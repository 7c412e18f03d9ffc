"""Where the FC's log records go: through a shared ring to a forked writer process, or
straight into a :class:`~fomav.fc.logtopics.LogRecorder` in this process (tests, benches).

Why a process: in the lockstep pair each process has a core (docs/sitl.md), and
building the topics (JSON, base64, compression) on the FC's thread would add to
every step. The writer is forked at start, placed on the other core(s) at a
background priority (:func:`place_writer`), and reads until the FC's end of its
pipe closes. In lockstep without a live view it only spools the records during
the flight and builds the file from them after it (:mod:`fomav.fc.logspool`);
otherwise it builds the file as the records come.

Why a ring and not the pipe itself: a pipe write of a batch (13 KB every 10 steps)
cost the FC 15-20 µs, more when it woke the writer, and each wake-up put the writer
on the sim's core; the FC now copies each batch into a ring of shared memory
(:class:`Ring`, mapped before the fork) and makes no system call, and the writer
takes what is there every :data:`POLL_S`. The pipe stays, carrying nothing: its
end closing tells the writer that the FC is done (or gone). A ``kill -9`` of the FC
loses only what it had not yet put in the ring: the writer still maps it.

The writer holds an ``flock`` on the log file while it works and leaves the FC's
process group: it may outlive the FC (``--log-detach``, or an FC killed by the
pair's stop), and whoever waits for the file waits for the lock
(:func:`~fomav.fc.logspool.wait_built`).
"""

from __future__ import annotations

import mmap
import os
import select
import signal
import sys
import time
import traceback
from typing import TYPE_CHECKING, Protocol

from fomav.errors import UserError
from fomav.fc import logspool
from fomav.fc.logspec import WriterSpec
from mavshared.rtsched import background_priority

if TYPE_CHECKING:
    from fomav.fc.logtopics import LogRecorder

BACKLOG_WAIT = 256 * 1024  # bytes held in the FC while the writer lags; beyond: wait for it
CLOSE_TIMEOUT = 60.0  # s the FC waits for the writer to finish the file
RING_SIZE = 1 << 20  # bytes of the shared ring (what the pipe's buffer held before)
POLL_S = 0.005  # s between the writer's looks at the ring
WAIT_S = 0.0005  # s between the FC's looks at a full ring
LIVE_START_TIMEOUT = 30.0  # s for the writer to import foxglove-sdk and bind (a loaded machine)


class Sink(Protocol):
    """Takes packed records (:mod:`fomav.fc.logrecords`)."""

    waited: float  # s the FC waited for its writer

    def write(self, data: bytearray) -> int:
        """Hand over ``data``; returns the bytes dropped (the writer is gone)."""
        ...

    def close(self) -> None:
        """Hand over the rest and wait until the file is finished."""
        ...


def open_sink(spec: WriterSpec, process: bool = True) -> Sink:
    """A writer process behind a shared ring (``process``, where ``fork`` exists), else in
    process.

    With a live view (``spec.live``) the writer starts its server before this returns
    (a taken port is a :class:`~fomav.errors.UserError` here, before the FC flies);
    the sink's ``live_port`` is the port it listens on."""
    if process and hasattr(os, "fork"):
        return RingSink(spec)
    from fomav.fc.logtopics import LogRecorder

    return DirectSink(LogRecorder.from_spec(spec))


class DirectSink:
    """Records straight into a :class:`LogRecorder` in this process."""

    waited = 0.0

    def __init__(self, recorder: LogRecorder):
        self.recorder = recorder
        self.live_port = recorder.live.port if recorder.live is not None else None

    def write(self, data: bytearray) -> int:
        self.recorder.feed(data)
        return 0

    def close(self) -> None:
        self.recorder.close()


class Ring:
    """A byte ring in shared memory between one producer (the FC) and one consumer (the
    writer), mapped before the fork; two 64-bit counters (bytes put, bytes taken in
    total) in the first cache lines, the data after them.

    No lock and no system call: each side writes one counter. The writer takes only
    what the FC had put by its *previous* look (:data:`POLL_S` earlier), so the bytes
    are there before their count is used even where a CPU makes stores visible out of
    order (the counter stores are aligned 64-bit, read whole); once the FC's end of
    the pipe has closed (a system call on both sides orders them) it takes everything.
    """

    _PUT, _TAKEN = 0, 8  # the counters' indexes (u64): 64 bytes apart
    _DATA = 128

    def __init__(self, size: int = RING_SIZE):
        self.size = size
        self.mem = mmap.mmap(-1, self._DATA + size)  # anonymous: shared with the child
        self._ctr = memoryview(self.mem)[:self._DATA].cast("Q")

    def free(self) -> int:
        """Bytes the producer may put now."""
        return self.size - (self._ctr[self._PUT] - self._ctr[self._TAKEN])

    def put(self, data: bytes | bytearray | memoryview) -> None:
        """Append ``data`` (the caller checked :meth:`free`)."""
        put = self._ctr[self._PUT]
        n = len(data)
        at = put % self.size
        first = min(n, self.size - at)
        base = self._DATA
        self.mem[base + at:base + at + first] = data[:first]
        if first < n:
            self.mem[base:base + n - first] = data[first:]
        self._ctr[self._PUT] = put + n

    def put_count(self) -> int:
        return self._ctr[self._PUT]

    def take(self, upto: int) -> bytes:
        """The bytes put before count ``upto`` that were not taken yet (one copy)."""
        taken = self._ctr[self._TAKEN]
        n = upto - taken
        if n <= 0:
            return b""
        at = taken % self.size
        first = min(n, self.size - at)
        base = self._DATA
        out = self.mem[base + at:base + at + first]
        if first < n:
            out += self.mem[base:base + n - first]
        self._ctr[self._TAKEN] = taken + n
        return out


class RingReader:
    """The writer's side: :meth:`read` as ``os.read`` on a pipe would give it (blocks until
    there is something, ``b""`` once the FC is done and everything was taken)."""

    def __init__(self, ring: Ring, end_fd: int):
        self.ring = ring
        self.end_fd = end_fd  # the FC's end closing: done (or gone)
        self._seen = ring.put_count()
        self._done = False

    def read(self) -> bytes:
        ring = self.ring
        while True:
            out = ring.take(ring.put_count() if self._done else self._seen)
            if out or self._done:
                return out
            self._seen = ring.put_count()  # taken at the next look (the class doc says why)
            if select.select([self.end_fd], [], [], POLL_S)[0] and not os.read(self.end_fd, 1):
                self._done = True


def other_cpus() -> set[int] | None:
    """CPUs this process is not pinned to (the log writer goes there), or None.

    In lockstep ``fomav sitl`` pins the FC to a core of its own and the sim to
    the other (docs/sitl.md): the writer shares the sim's core.
    """
    try:
        others = set(range(os.cpu_count() or 1)) - os.sched_getaffinity(0)
    except (AttributeError, OSError):
        return None
    return others or None


def place_writer(realtime: bool) -> None:
    """The writer's core and priority: the other core(s) (the sim's, in the pair), at
    :func:`~mavshared.rtsched.background_priority` (``SCHED_BATCH`` in lockstep,
    ``SCHED_IDLE`` in real time; ``docs/log.md``, "What the log costs the pair")."""
    cpus = other_cpus()
    if cpus:
        try:
            os.sched_setaffinity(0, cpus)
        except OSError:
            pass
    background_priority(realtime)


class RingSink:
    """Records through a shared :class:`Ring` to a forked writer process
    (:func:`writer_main`)."""

    def __init__(self, spec: WriterSpec):
        ring = Ring()
        rfd, wfd = os.pipe()  # carries nothing: its closing ends the writer's reading
        srfd, swfd = os.pipe() if spec.live is not None else (-1, -1)
        lock_fd = logspool.lock(spec.path) if spec.path is not None else -1
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the writer
            os.close(wfd)
            if srfd >= 0:
                os.close(srfd)
            writer_main(RingReader(ring, rfd), spec, swfd, lock_fd)  # never returns
        os.close(rfd)
        if lock_fd >= 0:
            os.close(lock_fd)  # the writer's copy holds the lock
        self.detach = spec.detach
        self.ring = ring
        self.pid = pid
        self.fd: int | None = wfd
        self.backlog = bytearray()
        self.waited = 0.0  # s the FC waited for a lagging writer
        self.live_port: int | None = None
        if srfd >= 0:
            os.close(swfd)
            self._live_started(srfd)

    def _live_started(self, status_fd: int) -> None:
        """Wait for the writer's word on its live server: ``ok PORT`` or the one-line error
        (then the writer has exited and this raises it as a :class:`UserError`)."""
        end = time.monotonic() + LIVE_START_TIMEOUT
        got = b""
        try:
            while not got.endswith(b"\n") and time.monotonic() < end:
                if select.select([status_fd], [], [], 0.05)[0]:
                    chunk = os.read(status_fd, 4096)
                    if not chunk:
                        break
                    got += chunk
        finally:
            os.close(status_fd)
        word, _, rest = got.decode(errors="replace").strip().partition(" ")
        if word == "ok":
            self.live_port = int(rest)
            return
        self._abandon()
        raise UserError(rest if word == "error" else
                        f"--foxglove: the live view did not start within "
                        f"{LIVE_START_TIMEOUT:g} s")

    def _abandon(self) -> None:
        """The writer failed to start: close the pipe and reap it (killed if it hangs)."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        try:
            os.waitpid(self.pid, 0)
        except ChildProcessError:
            pass

    def _writer_gone(self) -> bool:
        """The writer has exited (reaped here): nothing more can be logged."""
        try:
            pid, _ = os.waitpid(self.pid, os.WNOHANG)
        except ChildProcessError:
            pid = self.pid
        if not pid:
            return False
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        self.backlog = bytearray()
        return True

    def _put(self, data: bytes | bytearray | memoryview) -> int:
        """As much of ``data`` into the ring as fits; the bytes put."""
        n = min(len(data), self.ring.free())
        if n:
            self.ring.put(data[:n] if n < len(data) else data)
        return n

    def write(self, data: bytearray | memoryview) -> int:
        """Put what the ring takes, keep the rest for the next call; when more than
        :data:`BACKLOG_WAIT` is held, wait for the writer (what the FC holds is what a
        ``kill -9`` would lose). Returns the bytes dropped (the writer is gone)."""
        if self.fd is None:
            return len(data)
        if self.backlog:
            self.backlog += data
            data = self.backlog
        n = self._put(data)
        if len(data) - n > BACKLOG_WAIT:
            t0 = time.perf_counter()
            try:
                while len(data) - n > BACKLOG_WAIT // 2:
                    time.sleep(WAIT_S)
                    if self._writer_gone():
                        return len(data) - n
                    n += self._put(memoryview(data)[n:])
            finally:
                self.waited += time.perf_counter() - t0
        self.backlog = bytearray(data[n:]) if n < len(data) else bytearray()
        return 0

    def close(self) -> None:
        """Put the rest (waiting for room, bounded), close the pipe, wait for the writer
        (not when detached: the ring holds the rest, the writer builds the file after the
        FC is gone, and :func:`~fomav.fc.logspool.wait_built` waits for it)."""
        end = time.monotonic() + CLOSE_TIMEOUT
        if self.fd is not None and self.backlog:
            data, n = self.backlog, 0
            while n < len(data) and time.monotonic() < end and not self._writer_gone():
                n += self._put(memoryview(data)[n:])
                if n < len(data):
                    time.sleep(WAIT_S)
            self.backlog = bytearray()
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        if self.detach:
            return
        while time.monotonic() < end:
            try:
                pid, _ = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:
                return
            if pid:
                return
            time.sleep(0.005)
        print(f"fc: log writer still busy after {CLOSE_TIMEOUT:g} s; leaving it to finish",
              file=sys.stderr, flush=True)


def _close_fds_but(keep: set[int]) -> None:
    """Close every descriptor from 3 up except ``keep``: the FC's sockets and files are
    not the writer's."""
    low = 3
    for fd in sorted(k for k in keep if k >= 3):
        os.closerange(low, fd)
        low = fd + 1
    os.closerange(low, 1 << 16)


def writer_main(src: RingReader, spec: WriterSpec, status_fd: int = -1,
                lock_fd: int = -1) -> None:
    """The forked writer: records from ``src`` into the MCAP file, until the FC is done
    (``spec.spool``: into the spool, then the file from it; :mod:`fomav.fc.logspool`).

    With a live view it starts the server first and tells the FC on ``status_fd``
    (``ok PORT`` or ``error MESSAGE``, one line; :meth:`PipeSink._live_started`).
    ``lock_fd`` holds the log's lock until the writer exits."""
    code = 0
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):  # it stops when the FC's pipe closes
            signal.signal(sig, signal.SIG_IGN)
        _close_fds_but({src.end_fd, status_fd, lock_fd})
        os.setpgid(0, 0)  # it may outlive the FC: out of the group the pair's stop kills
        place_writer(spec.nominal is not None)
        spec.resolve()  # the metadata, if the FC left them to be made here
        if spec.spool:
            _spool_then_build(src, spec)
            return
        try:
            from fomav.fc.logtopics import LogRecorder  # the writer's side: after the fork

            rec = LogRecorder.from_spec(spec)
        except UserError as exc:
            if status_fd < 0:
                raise
            os.write(status_fd, f"error {exc}\n".encode())
            code = 2
            return
        if status_fd >= 0:
            os.write(status_fd, f"ok {rec.live.port}\n".encode())
            os.close(status_fd)
        _feed_until_closed(src, rec)
    except BaseException:  # noqa: BLE001 - one report, then out without the FC's cleanup
        code = 1
        line = traceback.format_exc().strip().splitlines()[-1]
        print("fc: log writer failed:", line, file=sys.stderr, flush=True)
        if spec.detach and spec.path is not None:  # its stderr may be gone: for wait_built
            try:
                logspool.error_path(spec.path).write_text(f"log writer failed: {line}\n")
            except OSError:
                pass
    finally:
        os._exit(code)


def _feed_until_closed(src: RingReader, rec: LogRecorder, buf: bytes = b"") -> None:
    """Records from ``src`` into ``rec`` as they come (``buf``: a cut record before them);
    the file is finished when the FC is done."""
    logspool.feed(src.read, rec, buf)
    _after_flight()
    rec.close()


def _spool_then_build(src: RingReader, spec: WriterSpec) -> None:
    """Lockstep: copy the records to the spool while the pair flies (the writer costs
    the pair a ``write`` of what the ring holds every :data:`POLL_S`), then build the
    file from the spool.
    Past :data:`~fomav.fc.logspool.LIMIT` the spool is built and the rest goes live."""
    assert spec.path is not None
    fd = logspool.open_spool(spec)
    size = 0
    try:
        while size <= logspool.LIMIT:
            chunk = src.read()
            if not chunk:
                break
            view = memoryview(chunk)
            while view:
                view = view[os.write(fd, view):]
            size += len(chunk)
    finally:
        os.close(fd)
    spool = logspool.spool_path(spec.path)
    if size <= logspool.LIMIT:  # the flight is over
        if spec.detach:  # the FC is gone: its terminal's pipes must close with it
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, 1)
            os.dup2(null, 2)
            os.close(null)
        _after_flight(spec.build_nice)
        logspool.build(spool)
        spool.unlink()
        return
    from fomav.fc.logtopics import LogRecorder

    rec = LogRecorder.from_spec(spec)
    rest = logspool.build(spool, recorder=rec)
    spool.unlink()  # its records are in the file's closed chunks now
    _feed_until_closed(src, rec, rest)


def _after_flight(nice: int = 0) -> None:
    """The FC is done, the loop is over: the writer finishes on every core in the
    normal class (a background writer starved by other work would keep the file waiting),
    at ``nice``."""
    try:
        os.sched_setaffinity(0, range(os.cpu_count() or 1))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    except (AttributeError, OSError):
        pass
