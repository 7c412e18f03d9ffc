"""``fomav fc``: the flight-controller process on its own (split hosts, debugging).

Exit codes: 0 stopped normally (duration reached, SIGINT/SIGTERM), 2 bad
input (file, option, address in use), 3 simulator lost (after the failsafe),
4 no simulator seen within ``--wait-sim``, 5 the controller gave a command that
cannot be flown (not a Command, a non-finite value; one line). See docs/fc.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fomav.errors import UserError
from mavshared.address import format_hostport
from mavshared.rtsched import DEFAULT_RT_PRIORITY

LIVE_DEFAULT = "127.0.0.1:8765"  # Foxglove's default WebSocket connection (fomav.log.live)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fc", help="run the flight-controller process",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_fc_arguments(p)
    p.set_defaults(func=run)


def add_fc_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``fomav fc`` (``fomav sitl`` passes them through)."""
    p.add_argument("--sim", default="127.0.0.1:4560", metavar="HOST:PORT",
                   help="the simulator's sim-link address (default 127.0.0.1:4560)")
    p.add_argument("--bind", default="127.0.0.1:0", metavar="HOST:PORT",
                   help="the FC's own sim-link address (default 127.0.0.1, any port)")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="control rate (default: the scenario's, else 500)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="realtime", action="store_false",
                      help="sensor timestamps are the clock (default)")
    mode.add_argument("--realtime", dest="realtime", action="store_true",
                      help="fixed-rate loop on the monotonic clock")
    p.set_defaults(realtime=False)
    p.add_argument("--speed", type=float, default=1.0,
                   help="real-time speed factor (with --realtime)")
    p.add_argument("--truth", action="store_true",
                   help="fly on HIL_STATE_QUATERNION ground truth instead of the estimator")
    p.add_argument("--scenario", type=Path, default=None, metavar="FILE",
                   help="fly this scenario (reference, controller, gains); else wait disarmed")
    p.add_argument("--controller", default=None,
                   help="foritsm|feng2014|pid|pkg.mod:Class (default: the scenario's)")
    p.add_argument("--gains", default=None, metavar="FILE", help="gains YAML file")
    p.add_argument("--vehicle", type=Path, default=None, metavar="FILE",
                   help="vehicle file (default: the scenario's, else paper-quad)")
    p.add_argument("--record", type=Path, default=None, metavar="PATH.npz",
                   help="write the FC-side series at exit")
    add_log_arguments(p)
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after this much sim time (default: the scenario's; none idle)")
    p.add_argument("--sim-timeout", type=float, default=1.0, metavar="S",
                   help="no sensor frame for this long -> failsafe (default 1)")
    p.add_argument("--lost-exit", type=float, default=2.0, metavar="S",
                   help="seconds in failsafe before exiting with code 3 (default 2)")
    p.add_argument("--wait-sim", type=float, default=15.0, metavar="S",
                   help="give up (exit 4) if no sensor frame arrives in this time (default 15)")
    p.add_argument("--spin-us", type=float, default=0.0, metavar="US",
                   help="lockstep: spin this long before blocking on the socket (default 0)")
    p.add_argument("--rt-spin-us", type=float, default=700.0, metavar="US",
                   help="real time: block until this long before each release, then spin "
                   "(default 700; a period or more = never block, one core busy)")
    p.add_argument("--rt-busy-wait", action="store_true",
                   help="real time: poll the link between steps instead of sleeping (one core "
                   "busy, normal priority; the fewest deadline misses on a VM)")
    p.add_argument("--rt-priority", type=int, default=DEFAULT_RT_PRIORITY, metavar="N",
                   help="real time: run SCHED_FIFO at priority N when permitted, as PX4 "
                   f"does; 0 = normal priority (default {DEFAULT_RT_PRIORITY})")
    p.add_argument("--home", default=None, metavar="LAT,LON,ALT",
                   help="local origin (default: the scenario's home, else PX4 SITL's)")
    p.add_argument("--declination", type=float, default=None, metavar="DEG",
                   help="magnetic declination, east positive (default from the scenario/WMM)")
    p.add_argument("--quiet", action="store_true", help="only errors on the terminal")
    p.add_argument("--log-detach", action="store_true",
                   help="exit without waiting for the log's writer to finish the file (the "
                   "scenario runner waits for it after its figures; docs/log.md)")
    p.add_argument("--log-build-nice", type=int, default=0, metavar="N",
                   help="lockstep: build the log after the flight at nice N, 0-19 (default 0; "
                   "the scenario runner builds at 10 a log whose build overlaps its next flight)")
    p.add_argument("--progress", type=float, default=None, metavar="S",
                   help="print 'fc: progress t=...' every S sim seconds, even with --quiet "
                   "(the scenario runner's progress bar)")
    from fomav.gcs.cli import add_gcs_arguments

    add_gcs_arguments(p, default_on=False)


def options_from_args(args: argparse.Namespace):
    """Validated :class:`~fomav.fc.process.FcOptions` from parsed arguments."""
    from fomav.fc.process import FcOptions
    from fomav.gcs.cli import gcs_options_from_args
    from fomav.link.address import parse_address
    from fomav.scenario.schema import load_scenario

    for name in ("rate", "speed", "sim_timeout", "lost_exit", "wait_sim", "progress"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            raise UserError(f"--{name.replace('_', '-')} {value:g}: must be > 0")
    if not 0 <= args.log_build_nice <= 19:
        raise UserError(f"--log-build-nice {args.log_build_nice}: must be 0-19")
    if args.rate is not None and args.rate > 5000:
        raise UserError(f"--rate {args.rate:g}: at most 5000 Hz")
    home = None
    if args.home:
        try:
            home = tuple(float(v) for v in args.home.split(","))
            assert len(home) == 3
        except (ValueError, AssertionError):
            raise UserError(f"--home {args.home!r}: expected LAT,LON,ALT in degrees and m") \
                from None
    scenario = load_scenario(args.scenario) if args.scenario is not None else None
    return FcOptions(
        log=log_path(args), foxglove=live_address(args), log_detach=args.log_detach,
        log_build_nice=args.log_build_nice,
        sim=parse_address(args.sim, "--sim"), bind=parse_address(args.bind, "--bind"),
        rate=args.rate, realtime=args.realtime, speed=args.speed, truth=args.truth,
        scenario=scenario, controller=args.controller, gains=args.gains, vehicle=args.vehicle,
        record=args.record, duration=args.duration, sim_timeout=args.sim_timeout,
        lost_exit=args.lost_exit, wait_sim=args.wait_sim, spin_us=max(0.0, args.spin_us),
        rt_priority=max(0, args.rt_priority), rt_spin_us=max(0.0, args.rt_spin_us),
        rt_busy_wait=args.rt_busy_wait,
        home=home, declination_deg=args.declination, quiet=args.quiet,
        gcs=gcs_options_from_args(args, scenario), progress=args.progress,
    )


def add_log_arguments(p: argparse.ArgumentParser) -> None:
    """``--log PATH.mcap`` or ``--no-log`` (``fomav fc`` and ``fomav sitl``; :func:`log_path`)."""
    log = p.add_mutually_exclusive_group()
    log.add_argument("--log", type=Path, default=None, metavar="PATH.mcap",
                     help="the FC's MCAP flight log (default: logs/<UTC time>-fc.mcap; "
                          "docs/log.md)")
    log.add_argument("--no-log", action="store_true", help="write no flight log")
    p.add_argument("--foxglove", nargs="?", const=LIVE_DEFAULT, default=None,
                   metavar="HOST:PORT",
                   help="serve the log's topics live to Foxglove over WebSocket (default "
                        f"{LIVE_DEFAULT}; port 0: any free one; also with --no-log; "
                        "docs/log.md, 'Live view')")


def live_address(args: argparse.Namespace) -> tuple[str, int] | None:
    """``--foxglove [HOST:PORT]`` as an address (a malformed one is a UserError), or None."""
    text = getattr(args, "foxglove", None)
    if text is None:
        return None
    from fomav.link.address import parse_address

    return parse_address(text, "--foxglove")


def log_path(args: argparse.Namespace) -> Path | None:
    """``--log PATH``, none with ``--no-log``, else a new ``logs/<UTC time>-fc.mcap``."""
    if getattr(args, "no_log", False):
        return None
    path = getattr(args, "log", None)
    if path is None:
        from fomav.fc.logmeta import default_log_path  # not the log's writer side: start-up

        return default_log_path()
    if path.is_dir():
        raise UserError(f"--log {path}: is a directory; expected a file path such as "
                        f"{path / 'flight.mcap'}")
    return path


def run(args: argparse.Namespace) -> int:
    from mavshared.heap import startup_heap

    with startup_heap():  # no GC passes over the imports and the build; frozen after
        from fomav.fc.process import FlightController

        fc = FlightController(options_from_args(args))
    if fc.flog is not None and not args.quiet:
        if fc.flog.path is not None:
            print(f"fc: flight log {fc.flog.path}", flush=True)
        if fc.flog.live_port is not None:
            host = fc.opts.foxglove[0] if fc.opts.foxglove else "127.0.0.1"
            print(f"fc: live view ws://{format_hostport(host, fc.flog.live_port)} "
                  "(Foxglove: Open connection, Foxglove WebSocket; layout "
                  "docs/foxglove-layout.json)", flush=True)
    return fc.run()
