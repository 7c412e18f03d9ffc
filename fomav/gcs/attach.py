"""Wiring of the commander, parameters and GCS links into the flight-controller process.

:class:`FcGcs` is what :class:`fomav.fc.process.FlightController` holds instead
of a fixed flight program. Per control step the FC calls

1. :meth:`FcGcs.before` with the state, :attr:`FcGcs.health` filled: parameter changes
   are applied (gains into the flying controller via :class:`fomav.params.live.LiveGains`,
   everything else is read from the store where it is used), the commander
   advances, the stack is reset when a flight begins, the offboard attitude
   target is handed to the stack; it returns the reference;
2. the controller runs (unless :attr:`idle`);
3. :meth:`FcGcs.after` with the command: the GCS links are serviced (bounded
   receive, telemetry on the simulated clock); the commander's events (and its
   log-only notes) go to :attr:`FcGcs.event_hook` (the flight log's ``/events``) and the failures it
   accepted (MAV_CMD_INJECT_FAILURE) to :attr:`FcGcs.forward_failure` (the sim link).

Parameter sets are logged: one line on stdout and :attr:`param_log`; a
``log_hook(t_ns, name, value, mav_type)`` (the MCAP writer's ``param``) is
called when the FC sets one.

A scenario's ``link: gcs`` faults (:attr:`GcsOptions.link_faults`) act on the
GCS link, not the offboard link, seeded by the scenario seed; their windows
count on the FC's simulated clock, their delays in wall-clock seconds
(:mod:`fomav.gcs.link`).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mav

from fomav.commander.commander import Commander
from fomav.commander.port import Health
from fomav.control import controller_class, resolve_gains
from fomav.control.base import Command, Reference, VehicleState, controller_hooks, gains_schema
from fomav.gcs.cli import GcsOptions
from fomav.mission.plan import Geo
from fomav.params.live import LiveGains
from fomav.params.table import build_store, builtin_trees

if TYPE_CHECKING:  # the links and their server load only when a link is asked for
    from fomav.gcs.link import MavEndpoint
    from fomav.gcs.server import GcsServer

class FcGcs:
    """Commander + parameters + GCS server for one FC run."""

    def __init__(self, opts: GcsOptions | None, controller: Any, controller_name: str,
                 gains: Any, airframe: Any, dt: float, home: tuple[float, float, float],
                 external: Any = None, quiet: bool = False):
        self.dt = dt
        self.quiet = quiet
        self.airframe = airframe
        tree = resolve_gains(controller_class(controller_name), gains)
        trees = builtin_trees(controller_name, tree) if controller_name in ("foritsm", "feng2014",
                                                                             "pid") \
            else {controller_name: (tree, _schema(controller_name)), **builtin_trees(
                "foritsm", resolve_gains(controller_class("foritsm"), None))}
        self.params = build_store(trees, 1.0 / dt)
        self._params_seen = -1  # the store's version at the last before(): -1 drains the first
        self.live = LiveGains(controller_name, tree, airframe, dt)
        self.prefix = controller_name + ":"
        self.geo = Geo(*home)
        takes_attitude = controller_hooks(controller).attitude_target
        self.commander = Commander(self.params, self.geo, airframe.hover_thrust,
                                   airframe.thrust_max, takes_attitude, external, airframe.g)
        self.commander.wall = time.monotonic  # GCS and offboard clients keep wall time
        self.param_log: list[tuple[float, str, float]] = []
        self.log_hook: Any = None
        # (severity, text) of each commander event (STATUSTEXT), and each accepted failure
        # injection (a mavshared.failure.Failure): set by the FC (flight log, sim link)
        self.event_hook: Callable[[int, str], None] | None = None
        self.forward_failure: Callable[[Any], None] | None = None
        self.restarted: list[str] = []
        opts = opts or GcsOptions(gcs=None, offboard=None)
        if opts.params_file is not None and opts.params_file.exists():
            self.params.load_yaml(opts.params_file, strict=False)  # applied at the first step
        self.link_faults = None
        if opts.link_faults:  # the scenario's link: gcs faults (numpy: only for them)
            from mavshared.linkfaults import LinkFaultModel

            self.link_faults = LinkFaultModel(opts.link_faults, opts.seed, "gcs")
        self.server = self._serve(opts) if opts.gcs is not None or opts.offboard is not None \
            else None
        if self.server is not None:
            self.server.on_event = self._event
        self.t = 0.0

    def _serve(self, opts: GcsOptions) -> GcsServer:
        """The server of the links asked for (imported only then: the pair's FC has none)."""
        from fomav.gcs.link import MavEndpoint, load_key
        from fomav.gcs.server import GcsServer

        key = load_key(opts.signing_key) if opts.signing_key is not None else None
        links = []
        if opts.gcs is not None:
            links.append(MavEndpoint("gcs", opts.gcs_bind, opts.gcs, key, 0,
                                     self.link_faults, lambda: self.t))
        if opts.offboard is not None:
            try:
                links.append(MavEndpoint("offboard", opts.offboard_bind, opts.offboard, key, 1))
            except Exception:
                for ln in links:
                    ln.close()
                raise
        return GcsServer(links, self.commander, self.params, self.geo,
                         self.airframe.thrust_max, opts.params_file)

    @property
    def links(self) -> list[MavEndpoint]:
        return self.server.links if self.server is not None else []

    # --- per step ---------------------------------------------------------------------

    def before(self, t: float, state: VehicleState | None, stack: Any,
               thrust: float) -> tuple[Reference, Any]:
        """Apply parameter changes, advance the commander; the reference (and the controller).

        The caller has filled :attr:`health` (the commander's checks) for this step.
        """
        self.t = t
        c = self.commander
        if self.params.version != self._params_seen:  # a set since the last step
            self._params_seen = self.params.version
            self._apply_params(t, stack)
        c.update(t, state, thrust)
        ref = c.reference(t)
        if c.reset_pending:
            c.reset_pending = False
            stack.reset()
        stack.set_attitude_target(c.attitude_target)
        return ref, stack.controller

    @property
    def health(self) -> Health:
        """What the commander checks (:class:`~fomav.commander.port.Health`), filled by the
        flight controller before each :meth:`before`."""
        return self.commander.health

    @property
    def idle(self) -> bool:
        return self.commander.idle

    @property
    def idle_command(self) -> float:
        return float(self.params.value("FMV_IDLE"))

    def after(self, t: float, state: VehicleState | None, cmd: Command | None,
              load: float, gps_fix: int, taken: tuple[tuple, Any] | None = None) -> None:
        """The step's GCS work after the send; ``taken``: the command's internals as
        (names, values) when they were taken as values (its dict is empty then)."""
        c = self.commander
        if self.server is not None:
            self.server.service(t, state, cmd, load, gps_fix, self.dt, taken)
        else:
            while c.events:
                self._event(*c.events.popleft())
            c.reached.clear()
        while c.notes:
            self._event(*c.notes.popleft())
        out, forward = c.failures.outbox, self.forward_failure
        while out:
            f = out.popleft()
            if forward is not None:
                forward(f)

    def _event(self, severity: int, text: str) -> None:
        """A commander event (sent as STATUSTEXT when links are up) to :attr:`event_hook`."""
        if self.event_hook is not None:
            self.event_hook(severity, text)

    def _apply_params(self, t: float, stack: Any) -> None:
        changes = self.params.take_changes()
        if not changes:
            return
        gains = {}
        for p in changes:
            self.param_log.append((t, p.name, float(p.value)))
            if not self.quiet:
                print(f"fc: param {p.name} = {p.value:g} at t = {t:.3f} s", flush=True)
            if self.log_hook is not None:
                self.log_hook(int(t * 1e9), p.name, float(p.value), p.kind)
            if p.target.startswith(self.prefix):
                gains[p.target[len(self.prefix):]] = float(p.value)
        if gains:
            try:
                new, restarted = self.live.apply(stack.controller, gains)
            except Exception as exc:  # a combination the controller rejects: keep flying
                self.commander.say(f"Gains rejected: {exc}"[:50], mav.MAV_SEVERITY_ERROR)
                print(f"fc: gains rejected: {exc}", file=sys.stderr, flush=True)
                return
            if new is not stack.controller:
                stack.set_controller(new)
            self.restarted = restarted

    def close(self) -> None:
        if self.server is not None:
            self.server.close()

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {"param_sets": len(self.param_log),
                               "mode": self.commander.mode.name}
        if self.server is not None:
            out["gcs"] = dict(self.server.counters)
            out["links"] = {ln.name: dict(ln.stats) for ln in self.links}
            if self.link_faults is not None and any(ln.faults is not None for ln in self.links):
                out["gcs_link_faults"] = dict(self.link_faults.counts)
            su = sorted(self.server.service_us)
            if su:
                out["gcs_service_us_p50"] = su[len(su) // 2]
                out["gcs_service_us_p99"] = su[min(len(su) - 1, int(len(su) * 0.99))]
        return out

    def connection_lines(self) -> list[str]:
        """Where ground stations connect (printed by ``fomav fc``/``fomav sitl``)."""
        out = []
        for ln in self.links:
            h, p = ln.address
            tgt = ln.target
            if ln.name == "gcs":
                out.append(f"GCS link {h}:{p} -> {tgt[0]}:{tgt[1] if tgt else '-'}: "
                           f"QGroundControl (UDP {tgt[1] if tgt else 14550}, auto-connect), "
                           f"MAVProxy: mavproxy.py --master=udpin:{tgt[0] if tgt else h}:"
                           f"{tgt[1] if tgt else 14550}")
            else:
                out.append(f"offboard link {h}:{p} -> {tgt[0]}:{tgt[1] if tgt else '-'}: "
                           f"MAVSDK: udpin://0.0.0.0:{tgt[1] if tgt else 14540} "
                           f"(or udpout://{h}:{p})")
        return out


def _schema(name: str) -> Any:
    return gains_schema(controller_class(name))

