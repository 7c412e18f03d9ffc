"""``fomav log info | export | plot | recover``: look into a flight log (docs/log.md)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from fomav.errors import UserError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("log", help="inspect, export, plot or recover an MCAP flight log",
                              description=__doc__)
    sub = p.add_subparsers(dest="log_command", metavar="ACTION")

    info = sub.add_parser("info", help="duration, topics, counts, rates, gaps, metadata")
    info.add_argument("log", help="MCAP log file")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.add_argument("--full", action="store_true",
                      help="every metadata value (the controller's gains are folded otherwise)")
    info.set_defaults(func=_info)

    exp = sub.add_parser("export", help="topics to CSV or JSON Lines, one file per topic")
    exp.add_argument("log", help="MCAP log file")
    fmt = exp.add_mutually_exclusive_group(required=True)
    fmt.add_argument("--csv", dest="fmt", action="store_const", const="csv")
    fmt.add_argument("--json", dest="fmt", action="store_const", const="json")
    exp.add_argument("--topic", action="append", metavar="T",
                     help="topic to export (repeatable; default: all)")
    exp.add_argument("--out", default=".", metavar="DIR", help="output folder (default: .)")
    exp.set_defaults(func=_export)

    plot = sub.add_parser("plot", help="PNG figures: position, attitude, errors, 3D path, controls")
    plot.add_argument("log", help="MCAP log file")
    plot.add_argument("--out", metavar="DIR",
                      help="output folder (default: <log name>-plots/ beside the log)")
    plot.set_defaults(func=_plot)

    rec = sub.add_parser("recover", help="write a clean, indexed copy of a crashed log")
    rec.add_argument("input", help="the damaged or unfinished log")
    rec.add_argument("output", help="the new file")
    rec.set_defaults(func=_recover)

    p.set_defaults(func=lambda args: _usage(p))


def _usage(p: argparse.ArgumentParser) -> int:
    p.print_help(sys.stderr)
    return 2


def _info(args: argparse.Namespace) -> int:
    from fomav.log.tools import format_info, info

    d = info(args.log)
    print(json.dumps(d, indent=2) if args.json else format_info(d, args.full))
    return 0


def _export(args: argparse.Namespace) -> int:
    from fomav.log.tools import export

    for path in export(args.log, args.fmt, args.topic, args.out):
        print(path)
    return 0


def _plot(args: argparse.Namespace) -> int:
    from fomav.log.plot import default_out_dir, plot
    from fomav.plotting import lean_matplotlib

    lean_matplotlib()  # this process draws and exits: no artist docstrings to build
    written = plot(args.log, args.out)
    for path in written:
        print(path)
    out = args.out if args.out is not None else default_out_dir(args.log)
    print(f"fomav log plot: {len(written)} figures in {out}", file=sys.stderr)
    return 0


def _recover(args: argparse.Namespace) -> int:
    from fomav.log.tools import recover

    spool = _spool_of(Path(args.input))
    if spool is not None:
        return _build_from_spool(spool, Path(args.output))
    try:
        r = recover(args.input, args.output)
    except OSError as exc:
        raise UserError(f"{args.output}: cannot write ({exc.strerror or exc})") from None
    state = "complete" if r["input_complete"] else f"incomplete: {r['input_stop_reason']}"
    print(f"recovered {r['messages']} messages on {r['channels']} channels into {args.output} "
          f"(input {state})")
    return 0


def _spool_of(path: Path) -> Path | None:
    """The records spool to build from: ``path`` itself (``LOG.records``), or the spool of
    a log its writer never built (an empty ``LOG`` beside ``LOG.records``)."""
    from fomav.log.topics import SPOOL_SUFFIX, spool_path

    if path.name.endswith(SPOOL_SUFFIX) and path.is_file():
        return path
    spool = spool_path(path)
    if spool.is_file() and path.is_file() and path.stat().st_size == 0:
        return spool
    return None


def _build_from_spool(spool: Path, out: Path) -> int:
    """``fomav log recover`` of a lockstep flight whose log was never built."""
    from fomav.fc.logspool import build
    from fomav.log.reader import open_log
    from fomav.log.tools import check_new_output

    check_new_output(out, spool, spool.with_suffix(""))
    try:
        cut = build(spool, out)
    except OSError as exc:
        raise UserError(f"{out}: cannot write ({exc.strerror or exc})") from None
    log = open_log(out)  # finished: its summary's statistics, no message read again
    dropped = f"; a cut last record of {len(cut)} bytes dropped" if cut else ""
    print(f"built {log.message_count()} messages on {len(log.topics())} topics into {out} "
          f"from the flight's records in {spool}{dropped}")
    return 0
