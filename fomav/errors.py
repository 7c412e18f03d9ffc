"""Errors a user can cause: reported as one line, exit code 2, no traceback."""

from __future__ import annotations


class UserError(Exception):
    """A mistake in input the user controls (file, key, value, port).

    The message must name the file, key or value and what is expected; the CLI
    prints it as one line and exits with :data:`EXIT_USAGE`.
    """


EXIT_USAGE = 2
# The flight controller's exit when its controller gave a command it cannot fly
# (fomav.control.check.ControllerFault); the scenario runner scores such a run as failed.
EXIT_CONTROLLER = 5
