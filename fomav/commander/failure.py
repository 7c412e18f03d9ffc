"""MAV_CMD_INJECT_FAILURE as PX4 SITL answers it; what it accepts goes to the simulator.

PX4's MAVLink receiver answers DENIED while ``SYS_FAILURE_EN`` is 0 (the default)
and passes the command on otherwise; its simulator and failure injector then
answer ACCEPTED or UNSUPPORTED by their catalogue. Here the same catalogue
(:mod:`mavshared.failure`, shared with the simulator) gives the answer at once,
and each accepted request waits in :attr:`FailureRequests.outbox` until the
flight controller forwards it over the sim link (:mod:`fomav.gcs.attach`), where
the simulator applies it with its fault engine and acknowledges.
"""

from __future__ import annotations

from collections import deque

from fomav.commander.port import CommanderPort
from mavshared import failure as fl


class FailureRequests:
    """Failure-injection commands of a commander; see the module docstring."""

    def __init__(self, commander: CommanderPort):
        self.c = commander
        self.outbox: deque[fl.Failure] = deque(maxlen=64)  # accepted, not forwarded yet

    def command(self, p: list[float]) -> int:
        """COMMAND_LONG/INT params: unit, type, instance -> MAV_RESULT (nothing else changes
        unless ACCEPTED)."""
        if int(self.c.p.value("SYS_FAILURE_EN")) == 0:
            return fl.DENIED
        f = fl.decode(p[0], p[1], p[2])
        if f is None:
            return fl.DENIED
        result = fl.check(f)
        if result == fl.ACCEPTED:
            self.outbox.append(f)
        return result
