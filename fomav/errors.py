"""Errors a user can cause: reported as one line, exit code 2, no traceback."""

from __future__ import annotations


class UserError(Exception):
    """A mistake in input the user controls (file, key, value, port).

    The message must name the file, key or value and what is expected; the CLI
    prints it as one line and exits with :data:`EXIT_USAGE`.
    """


EXIT_USAGE = 2
