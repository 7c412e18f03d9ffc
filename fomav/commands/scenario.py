"""``fomav scenario run FILE``: fly a scenario and score it.

In process (``--in-process``: the model and the flight stack in one Python
process, no network) or, once it exists, through the SITL pair
(``fomav.scenario.sitl_runner.run_sitl``). Prints a table, or one JSON object
with ``--json``; exit 0 when the scenario's criteria pass, 1 when one fails
(named on stderr), 2 on bad input.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path

from fomav.errors import UserError
from fomav.scenario.report import failed, format_table, summarize
from fomav.scenario.schema import load_scenario

EXIT_CRITERIA = 1


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("scenario", help="run and score scenario files")
    sub = parser.add_subparsers(dest="scenario_command", metavar="SUBCOMMAND")
    run = sub.add_parser("run", help="fly a scenario and print its metrics")
    run.add_argument("file", help="scenario YAML file (see docs/scenarios.md)")
    run.add_argument("--in-process", action="store_true",
                     help="fly model and controller in this process (no network)")
    run.add_argument("--controller", metavar="NAME",
                     help="foritsm | feng2014 | pid | package.module:Class "
                          "(default: the scenario's)")
    run.add_argument("--gains", metavar="FILE", help="gains YAML file (default: the stored ones)")
    run.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    run.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    log = run.add_mutually_exclusive_group()
    log.add_argument("--log", type=Path, metavar="PATH.mcap",
                     help="SITL: the FC's MCAP flight log (default logs/<UTC time>-<scenario>"
                          ".mcap)")
    log.add_argument("--no-log", action="store_true", help="SITL: write no flight log")
    run.set_defaults(func=cmd_run)
    parser.set_defaults(func=lambda args: _usage(parser))


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def _sitl_runner():
    """``run_sitl`` of the SITL transport, or a one-line error while it does not exist."""
    name = "fomav.scenario.sitl_runner"
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name != name:
            raise
        module = None
    if module is None or not hasattr(module, "run_sitl"):
        raise UserError("the SITL transport is not available yet; use --in-process to fly "
                        "the scenario in this process")
    return module.run_sitl


def _log_path(args: argparse.Namespace, name: str) -> Path | None:
    """The SITL run's flight log: ``--log``, none with ``--no-log``, else under ``logs/``."""
    from fomav.commands.fc import log_path
    from fomav.fc.flightlog import default_log_path

    if args.log is None and not args.no_log:
        return default_log_path(name)
    return log_path(args)


def cmd_run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.file)
    progress = not args.no_progress
    if args.in_process and args.log is not None:
        raise UserError(f"--log {args.log}: the in-process loop writes no flight log "
                        "(fly through the SITL pair for one)")
    if args.in_process:
        from fomav.scenario.inprocess import run_in_process

        result = run_in_process(scenario, controller=args.controller, gains=args.gains,
                                progress=progress)
    else:
        run_sitl = _sitl_runner()
        result = run_sitl(scenario, controller=args.controller, gains=args.gains,
                          progress=progress, log=_log_path(args, scenario.name))
        if result.meta.get("log") and not args.json:
            print(f"flight log: {result.meta['log']}", file=sys.stderr)
    summary = summarize(result, scenario)
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(format_table(summary))
    bad = failed(summary)
    if bad:
        names = ", ".join(c["name"] for c in bad)
        print(f"fomav: scenario {scenario.name}: criteria failed: {names}", file=sys.stderr)
        return EXIT_CRITERIA
    return 0
