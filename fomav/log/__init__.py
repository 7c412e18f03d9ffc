"""The MCAP flight log: writer (:class:`FlightLog`), reader (:func:`open_log`) and tools.

Layout, topics and schemas: ``docs/log.md``.
"""

from fomav.log.reader import FomavLog, LogMessage, open_log
from fomav.log.writer import FlightLog

__all__ = ["FlightLog", "FomavLog", "LogMessage", "open_log"]
