"""The MCAP flight log: writer (:class:`FlightLog`), reader (:func:`open_log`) and tools.

Layout, topics and schemas: ``docs/log.md``. The names below load their module
when first used, so a process that only writes (the flight controller's log
writer) never imports the reader, and the package's modules import it freely.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {"FlightLog": "fomav.log.writer", "FomavLog": "fomav.log.reader",
         "LogMessage": "fomav.log.reader", "open_log": "fomav.log.reader"}

__all__ = ["FlightLog", "FomavLog", "LogMessage", "open_log"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'fomav.log' has no attribute {name!r}")
