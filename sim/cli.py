"""``python -m sim`` / ``fomav sim``: the simulator process on its own.

Exit codes: 0 normal stop (duration reached, SIGINT, SIGTERM); 2 bad option,
file or address, or port in use (one line on stderr); 3 controller lost;
4 no controller within ``--wait-peer``. docs/sim.md describes every option.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from mavshared.address import AddressError, parse_hostport
from mavshared.rtsched import DEFAULT_RT_PRIORITY
from sim.errors import SimConfigError

if TYPE_CHECKING:  # the server (numpy, the model) loads only when the command runs
    from sim.server import ServerOptions, SimServer
    from sim.world import World

EXIT_CONFIG = 2


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit 2."""

    def error(self, message: str) -> NoReturn:
        print(f"sim: error: {message} (see python -m sim --help)", file=sys.stderr)
        raise SystemExit(EXIT_CONFIG)


def _hostport(text: str) -> tuple[str, int]:
    try:
        return parse_hostport(text)
    except AddressError as exc:
        raise argparse.ArgumentTypeError(f"{exc}, got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="sim", description="The quadrotor simulator process (sim link over UDP).")
    a = p.add_argument
    a("--bind", type=_hostport, default=("127.0.0.1", 4560), metavar="HOST:PORT",
      help="UDP address to bind (default 127.0.0.1:4560; port 0 = any free port)")
    a("--target", type=_hostport, default=None, metavar="HOST:PORT",
      help="controller address (default: learned from the first datagram)")
    a("--scenario", type=Path, help="scenario file: initial state, home, disturbances, "
      "sensors, seed, duration, rates")
    a("--vehicle", type=Path, help="vehicle file (overrides the scenario's)")
    a("--rate", type=int, default=None, help="sensor/control rate in Hz (default 500)")
    a("--physics-rate", type=int, default=None, help="RK4 rate in Hz (default 1000)")
    a("--realtime", action="store_true", help="pace to the wall clock (default: lockstep)")
    a("--lockstep", dest="realtime", action="store_false", help="lockstep (the default)")
    a("--speed", type=float, default=None, help="real time: speed factor (default 1.0); "
      "lockstep: at most this many times real time, the same flight (default: as fast as "
      "possible)")
    a("--duration", type=float, default=None, help="sim seconds to run (default: the "
      "scenario's, else until stopped)")
    a("--seed", type=int, default=None, help="noise seed (default: the scenario's, else 0)")
    a("--ideal-sensors", action="store_true", help="no sensor noise, bias or drift")
    a("--no-truth", dest="send_truth", action="store_false",
      help="do not send HIL_STATE_QUATERNION")
    a("--record", type=Path, help="write the ground truth of every sensor step to this .npz")
    a("--wait-peer", type=float, default=30.0, help="s to wait for the controller (default 30)")
    a("--resend-timeout", type=float, default=0.25, help="s before re-sending (default 0.25)")
    a("--loss-timeout", type=float, default=5.0, help="s of silence = controller lost "
      "(default 5)")
    a("--on-loss", choices=("exit", "free-run"), default="exit",
      help="on controller loss: exit 3 (default) or free-run in real time")
    a("--spin-us", type=float, default=200.0, help="bounded spin before blocking, µs "
      "(default 200)")
    a("--rt-priority", type=int, default=DEFAULT_RT_PRIORITY, metavar="N",
      help=f"real time: run SCHED_FIFO at priority N when permitted, as PX4 does; 0 = normal "
      f"priority (default {DEFAULT_RT_PRIORITY})")
    a("--accept-sysid", type=int, action="append", default=None,
      help="system id(s) accepted from the controller (default 1)")
    a("--ground", action=argparse.BooleanOptionalAction, default=None,
      help="flat ground at home altitude (z = 0) the vehicle rests on, takes off from and "
      "lands on (default: on without --scenario, where the vehicle starts landed)")
    a("--quiet", action="store_true", help="print only the ready line and errors")
    return p


def options_from_args(args: argparse.Namespace, world: World) -> ServerOptions:
    """Merge command-line options over the scenario's (the command line wins)."""
    from sim.server import ServerOptions

    return ServerOptions(
        bind=args.bind,
        target=args.target,
        rate=_given(args.rate, world.control_rate, 500),  # --rate 0 is an error, not 500
        physics_rate=_given(args.physics_rate, world.physics_rate, 1000),
        realtime=args.realtime,
        speed=args.speed,
        duration=args.duration if args.duration is not None else world.duration,
        resend_timeout=args.resend_timeout,
        loss_timeout=args.loss_timeout,
        wait_peer=args.wait_peer,
        on_loss=args.on_loss,
        spin_us=args.spin_us,
        rt_priority=args.rt_priority,
        record=args.record,
        accept_sysids=tuple(args.accept_sysid or (1,)),
        send_truth=args.send_truth,
        ground=args.ground if args.ground is not None else args.scenario is None,
        quiet=args.quiet,
    )


def _given(option: int | None, from_file: int | None, default: int) -> int:
    """The option when given (even 0, which the options then refuse), else the file's, else
    the default."""
    if option is not None:
        return option
    return from_file if from_file else default


def _build(args: argparse.Namespace) -> SimServer:
    """The :class:`~sim.server.SimServer` of the parsed options (the world loaded)."""
    from dataclasses import replace

    from sim.server import SimServer
    from sim.world import load_world

    world = load_world(args.scenario, args.vehicle)
    if args.seed is not None:
        if not 0 <= args.seed < 2**32:
            raise SimConfigError(f"--seed: must be 0..2**32-1, got {args.seed}")
        world = replace(world, seed=args.seed)
    return SimServer(world, options_from_args(args, world), ideal_sensors=args.ideal_sensors)


def run(argv: list[str] | None = None) -> int:
    """Parse, build and serve; :class:`SimConfigError` propagates (callers print it)."""
    from mavshared.heap import startup_heap

    args = build_parser().parse_args(argv)
    with startup_heap():  # no GC passes over the imports and the build; frozen after
        server = _build(args)

    def stop(_signum: int, _frame: object) -> None:
        server.stop_requested = True

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    return server.run()


def main(argv: list[str] | None = None) -> int:
    """Entry point: bad input is one line on stderr and exit 2, never a traceback."""
    try:
        return run(argv)
    except SimConfigError as exc:
        print(f"sim: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG
