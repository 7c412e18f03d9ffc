"""``fomav replay LOG --foxglove``: every topic of a log to Foxglove, at the replay's position.

The log's schemas and channels are advertised through the same
:class:`fomav.log.live.LiveWriter` the flight controller's writer uses (so the
live view of a replay looks exactly like the live view of the flight), and each
message is sent when the replay's clock passes its log time, in file order
(which is time order within each topic). A seek or a loop re-reads the file
from the start and skips to the new position (the reader survives cut files).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

from mcap.records import Channel, Message, Schema

from fomav.log.live import LiveServer, LiveWriter

if TYPE_CHECKING:
    from fomav.log.reader import FomavLog


class LivePlayback:
    """Messages of ``log`` to ``server`` up to the time :meth:`advance` is given."""

    def __init__(self, log: FomavLog, server: LiveServer):
        self.log = log
        self.server = server
        self.writer = LiveWriter(server)
        self.sent = 0  # messages handed over (sent where a client subscribes)
        self._schemas: dict[int, int] = {}  # file schema id -> writer schema id
        self._channels: dict[int, int] = {}  # file channel id -> writer channel id
        self._it: Iterator[Message] | None = None
        self._next: Message | None = None
        self.seek(0)

    def _messages(self) -> Iterator[Message]:
        """The file's messages in file order; its schemas and channels advertised on the way
        (once: ids are the file's, the same on every pass)."""
        for rec in self.log.records():
            if isinstance(rec, Message):
                if rec.channel_id in self._channels:
                    yield rec
            elif isinstance(rec, Schema) and rec.id not in self._schemas:
                self._schemas[rec.id] = self.writer.add_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel) and rec.id not in self._channels \
                    and rec.schema_id in self._schemas:
                self._channels[rec.id] = self.writer.add_channel(
                    rec.topic, rec.message_encoding, self._schemas[rec.schema_id])

    def seek(self, t_ns: int) -> None:
        """Go to log time ``t_ns`` (messages before it are skipped, not sent)."""
        self.server.rewind()
        self._it = self._messages()
        self._next = next(self._it, None)
        while self._next is not None and self._next.log_time < t_ns:
            self._next = next(self._it, None)

    def advance(self, t_ns: int) -> None:
        """Send every message up to log time ``t_ns``."""
        it, m = self._it, self._next
        add = self.writer.add_message
        channels = self._channels
        while m is not None and m.log_time <= t_ns:
            add(channels[m.channel_id], m.log_time, m.data)
            self.sent += 1
            m = next(it, None)  # type: ignore[arg-type]
        self._next = m

    def close(self) -> None:
        self.writer.close()
