"""``fomav sitl``: start the simulator and the flight controller, run, stop both cleanly.

Both run as child processes in one new process group and die with this one
(``PR_SET_PDEATHSIG``). Without ``--scenario`` the vehicle starts landed and
disarmed at home, in real time, and waits for a ground station on the GCS
link (UDP 14550: QGroundControl, MAVProxy) or the offboard link (UDP 14540:
MAVSDK); the connection strings are printed (docs/gcs.md).

Exit codes: 0 ran to the end, or stopped by Ctrl-C / SIGTERM without
``--scenario`` (the way to end an open-ended pair, so ``make sitl`` ends
clean), 2 bad input (file, option, address in use), 3 a process failed or
lost its peer while running, 4 the pair did not come up within
``--start-timeout``, 130 a ``--scenario`` flight stopped by Ctrl-C / SIGTERM.
The simulator's stats (one JSON object) are written beside the flight log
(``<log>.sim-stats.json``) and shown with ``--verbose``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

from fomav.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sitl", help="run the simulator + flight-controller pair",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="realtime", action="store_false", default=None,
                      help="sensor timestamps are the clock, as fast as possible (default "
                           "with --scenario, unless it says mode: realtime)")
    mode.add_argument("--realtime", dest="realtime", action="store_true", default=None,
                      help="both paced to the wall clock (default without --scenario)")
    p.add_argument("--speed", type=float, default=None,
                   help="real time: speed factor (default 1); lockstep: at most this many "
                        "times real time, the same flight (default: the scenario's speed, "
                        "else as fast as possible)")
    p.add_argument("--rate", type=int, default=None, metavar="HZ",
                   help="sensor and control rate (default: the scenario's, 500)")
    p.add_argument("--scenario", type=Path, default=None, metavar="FILE",
                   help="scenario to fly (default: the nominal paper scenario, in real time)")
    p.add_argument("--controller", default=None, help="foritsm|feng2014|pid|pkg.mod:Class")
    p.add_argument("--gains", type=Path, default=None, metavar="FILE", help="gains YAML file")
    p.add_argument("--truth", action="store_true", help="the FC flies on ground truth")
    p.add_argument("--ideal-sensors", action="store_true", help="no sensor noise or bias")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="sim seconds to fly (default: the scenario's)")
    p.add_argument("--sim-bind", default="127.0.0.1:4560", metavar="HOST:PORT",
                   help="the simulator's sim-link address (default 127.0.0.1:4560)")
    p.add_argument("--fc-bind", default="127.0.0.1:0", metavar="HOST:PORT",
                   help="the flight controller's own sim-link address (default any port)")
    p.add_argument("--record-dir", type=Path, default=None, metavar="DIR",
                   help="write sim.npz and fc.npz records there")
    from fomav.commands.fc import add_log_arguments
    from fomav.gcs.cli import add_gcs_arguments

    add_log_arguments(p)
    add_gcs_arguments(p, default_on=True)
    p.add_argument("--rt-priority", type=int, default=None, metavar="N",
                   help="real time: both processes SCHED_FIFO at priority N when permitted "
                   "(as PX4 does; default 10); 0 = normal priority")
    p.add_argument("--rt-busy-wait", action="store_true",
                   help="real time: the FC polls between steps instead of sleeping (one core "
                   "busy; the fewest deadline misses on a VM; docs/fc.md)")
    p.add_argument("--start-timeout", type=float, default=15.0, metavar="S",
                   help="give up if the pair does not see each other in this time")
    p.add_argument("--verbose", action="store_true",
                   help="show the simulator's stats JSON at the end (always written beside "
                        "the flight log)")
    p.set_defaults(func=run)


def _config(args: argparse.Namespace):
    from fomav.commands.fc import live_address, log_path
    from fomav.gcs.cli import gcs_argv, gcs_options_from_args
    from fomav.link.address import parse_address
    from fomav.scenario.schema import load_scenario
    from fomav.scenario.sitl_runner import PairConfig

    parse_address(args.sim_bind, "--sim-bind")
    parse_address(args.fc_bind, "--fc-bind")
    if args.speed is not None and not args.speed > 0:
        raise UserError(f"--speed {args.speed:g}: must be > 0")
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration {args.duration:g}: must be > 0")
    scenario = args.scenario
    realtime, speed = args.realtime, args.speed  # with a scenario: its clock under these
    gcs_options_from_args(args)  # one-line errors before anything starts
    live = ["--foxglove", args.foxglove] if live_address(args) is not None else []
    if scenario is None:
        if realtime is None:
            realtime = True
        print(f"fomav sitl: no --scenario: landed and disarmed at home "
              f"{'in real time' if realtime else 'in lockstep'}, waiting for a ground "
              "station", flush=True)
        sim_extra: list[str] = []
    else:
        # one-line error before anything starts; the sim learns the ground rule from us
        # (missions and take-off/landing sequences start landed: docs/scenarios.md), and
        # the file's mode and speed apply unless the options say otherwise
        sc = load_scenario(scenario)
        sim_extra = ["--ground" if sc.ground else "--no-ground"]
        realtime, speed = sc.clock(realtime, speed)
    rec = args.record_dir
    if rec is not None:
        rec.mkdir(parents=True, exist_ok=True)
    return PairConfig(
        scenario=scenario, realtime=bool(realtime), speed=speed, rate=args.rate,
        duration=args.duration, controller=args.controller, gains=args.gains,
        truth=args.truth, ideal_sensors=args.ideal_sensors, sim_bind=args.sim_bind,
        fc_bind=args.fc_bind, sim_record=rec / "sim.npz" if rec else None,
        fc_record=rec / "fc.npz" if rec else None, start_timeout=args.start_timeout,
        fc_extra=gcs_argv(args) + (['--rt-busy-wait'] if args.rt_busy_wait else []) + live,
        log=log_path(args), rt_priority=args.rt_priority,
        sim_extra=sim_extra, verbose=args.verbose,
    )


def run(args: argparse.Namespace) -> int:
    from fomav.scenario.sitl_runner import (
        EXIT_CHILD_FAILED,
        EXIT_INTERRUPTED,
        EXIT_OK,
        Pair,
        PairError,
    )
    from mavshared.heap import startup_heap

    with startup_heap():  # the checks' imports: no GC passes over them, frozen after
        cfg = _config(args)
    pair = Pair(cfg)
    stop: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        stop.append(signum)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    up = False
    try:
        try:
            pair.start()
        except PairError as exc:
            print(f"fomav: error: sitl: {exc}", file=sys.stderr)
            return exc.code
        up = True
        if stop:
            return EXIT_INTERRUPTED
        print("fomav sitl: pair up (Ctrl-C stops both); fly another scenario with "
              "'fomav sitl --scenario FILE' or 'fomav scenario run FILE'", flush=True)
        from fomav.gcs.cli import connection_help

        for line in connection_help(args):
            print(f"fomav sitl: {line}", flush=True)
        while not stop:
            codes = [ch.proc.poll() for ch in pair.children()]
            if any(c not in (None, 0) for c in codes):
                failed = [ch for ch, c in zip(pair.children(), codes, strict=True)
                          if c not in (None, 0)]
                ch = failed[0]
                time.sleep(0.2)  # let its last lines arrive
                print(f"fomav: error: sitl: {ch.name} exited with code {ch.proc.returncode}"
                      f" ({ch.error_line() or 'no message'})", file=sys.stderr)
                return EXIT_CHILD_FAILED
            if all(c == 0 for c in codes):
                return EXIT_OK
            time.sleep(0.05)
        if cfg.scenario is None:  # the open-ended pair's normal end
            print(f"fomav sitl: stopped ({signal.Signals(stop[0]).name})", flush=True)
            return EXIT_OK
        return EXIT_INTERRUPTED
    finally:
        pair.stop()
        for s, h in old.items():
            signal.signal(s, h)
        if up:
            _keep_stats(pair, cfg.log)
        elif cfg.log is not None and args.log is None:  # no flight: its named log goes
            cfg.log.unlink(missing_ok=True)


def _keep_stats(pair, log: Path | None) -> None:
    """The sim's stats beside the flight log (``<log>.sim-stats.json``), and where they are."""
    from fomav.scenario.sitl_runner import sim_stats

    stats = sim_stats(pair)
    if log is None or not log.exists():
        return
    where = ""
    if stats is not None:
        path = log.with_name(log.stem + ".sim-stats.json")
        path.write_text(json.dumps(stats, indent=1) + "\n")
        where = f" (simulator stats: {path})"
    print(f"fomav sitl: flight log {log}{where}", flush=True)
