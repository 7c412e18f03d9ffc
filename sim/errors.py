"""The simulator's own error type (``sim`` never imports ``fomav``)."""

from __future__ import annotations


class SimConfigError(Exception):
    """Bad simulator input (vehicle file, disturbance list, option).

    The message is one line naming the file, the key path and what is expected;
    the CLI layer prints it and exits 2.
    """
