"""``fomav scenario run FILE``: fly a scenario, score it, write its run folder.

Through the SITL pair by default (lockstep as fast as possible, or real time
when the file says ``mode: realtime``), or in process (``--in-process``: the
model and the flight stack in one Python process, no network). The run folder
(``--out``, default ``runs/<UTC>-<name>/``) gets the MCAP flight log,
``metrics.json``, the figures and ``report.md``; ``--controller a,b,c`` flies
the scenario with each and adds a comparison. Prints a table, or one JSON
object with ``--json``. Exit 0 when the criteria pass, 1 when one fails (named
on stderr), 2 on bad input (nothing started), 3 when a flight log could not be
finished (named on stderr, its records kept), 130 when stopped with Ctrl-C (what
was flown is scored and written).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from fomav.errors import UserError
from fomav.scenario.schema import MODES, Scenario, load_scenario

EXIT_CRITERIA = 1
EXIT_LOG = 3  # a flight log its writer could not finish (sitl_runner.EXIT_CHILD_FAILED)
EXIT_INTERRUPTED = 130


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("scenario", help="run and score scenario files")
    sub = parser.add_subparsers(dest="scenario_command", metavar="SUBCOMMAND")
    run = sub.add_parser("run", help="fly a scenario, print its metrics, write its run folder")
    run.add_argument("file", help="scenario YAML file (see docs/scenarios.md)")
    run.add_argument("--in-process", action="store_true",
                     help="fly model and controller in this process (no network)")
    run.add_argument("--controller", metavar="NAME[,NAME...]",
                     help="foritsm | feng2014 | pid | package.module:Class (default: the "
                          "scenario's); several, comma-separated, fly one after the other "
                          "and are compared")
    run.add_argument("--gains", metavar="FILE", help="gains YAML file (default: the stored ones)")
    run.add_argument("--out", type=Path, metavar="DIR",
                     help="run folder (default runs/<UTC time>-<scenario name>/)")
    run.add_argument("--mode", choices=MODES, help="SITL: override the scenario's mode")
    run.add_argument("--speed", type=float, help="real time: speed factor (default: the "
                     "scenario's, else 1); lockstep: at most this many times real time, the "
                     "same flight (default: as fast as possible)")
    run.add_argument("--no-plots", action="store_true", help="write no figures")
    run.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    run.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    log = run.add_mutually_exclusive_group()
    log.add_argument("--log", type=Path, metavar="PATH.mcap",
                     help="SITL: the FC's MCAP flight log (default: flight.mcap in the run "
                          "folder)")
    log.add_argument("--no-log", action="store_true", help="SITL: write no flight log")
    run.set_defaults(func=cmd_run)
    parser.set_defaults(func=lambda args: _usage(parser))


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def controller_list(text: str | None, scenario: Scenario) -> list[str]:
    """``"foritsm,pid"`` -> names (default: the scenario's); duplicates are an error."""
    if text is None:
        return [scenario.controller.name]
    names = [n.strip() for n in text.split(",")]
    if not all(names):
        raise UserError(f"--controller {text!r}: expected NAME or NAME,NAME,... without empty "
                        "names")
    if len(set(names)) != len(names):
        raise UserError(f"--controller {text!r}: each controller once")
    return names


def _options(args: argparse.Namespace, scenario: Scenario, names: list[str]) -> None:
    if args.in_process and (args.log is not None or args.mode or args.speed is not None):
        bad = "--log" if args.log is not None else ("--mode" if args.mode else "--speed")
        raise UserError(f"{bad}: applies to SITL runs only (the in-process loop has no "
                        "processes, clock or flight log)")
    if args.in_process and scenario.mission is not None:
        raise UserError(f"{scenario.source}: key 'mission': missions are flown by the "
                        "commander in the SITL pair; run without --in-process")
    if args.gains is not None and len(names) > 1:
        raise UserError("--gains: give one controller with a gains file (a gains file "
                        "belongs to one controller)")
    if args.log is not None and len(names) > 1:
        raise UserError("--log: one flight log per controller is written into each "
                        "controller's folder; leave --log out with several controllers")
    if args.speed is not None and not 0 < args.speed <= 100:
        raise UserError(f"--speed {args.speed:g}: must be in (0, 100]")


def fly(scenario: Scenario, controller: str, args: argparse.Namespace, out: Path,
        last: bool = True) -> Any:
    """One flight of ``scenario`` with ``controller``: the :class:`RunResult`.

    A SITL flight's log may still be being built: :func:`finish_logs` waits for it. The
    log of a flight that is not the ``last`` is built in the background (nice 10) while
    the next one flies; the last one's beside the figures, at normal priority (the
    command waits for it last).
    """
    progress = not args.no_progress
    if args.in_process:
        from fomav.scenario.inprocess import run_in_process

        return run_in_process(scenario, controller=controller, gains=args.gains,
                              progress=progress)
    from fomav.scenario.runs import LOG_NAME
    from fomav.scenario.sitl_runner import BACKGROUND_BUILD_NICE, run_sitl

    log = None if args.no_log else (args.log or out / LOG_NAME)
    realtime = None if args.mode is None else args.mode == "realtime"
    return run_sitl(scenario, controller=controller, gains=args.gains, progress=progress,
                    log=log, realtime=realtime, speed=args.speed, wait_log=False,
                    log_build_nice=0 if last else BACKGROUND_BUILD_NICE)


def cmd_run(args: argparse.Namespace) -> int:
    # The figure worker first: it imports matplotlib on the other core while this process
    # imports and checks (a bad input closes it again).
    with _figures(not args.no_plots) as figures:
        return _run(args, figures)


def _run(args: argparse.Namespace, figures: _figures) -> int:
    from mavshared.heap import startup_heap

    with startup_heap():  # imports and pre-flight checks: no GC passes over them, frozen after
        from fomav.scenario.report import format_table, summarize  # numpy, metrics: not at start-up
        from fomav.scenario.runs import (
            controller_folder,
            default_out_dir,
            prepare_out_dir,
            write_comparison,
            write_run,
        )
        from fomav.scenario.simcheck import check_controllers, check_sim_side

        scenario = load_scenario(args.file)
        names = controller_list(args.controller, scenario)
        _options(args, scenario, names)
        check_sim_side(scenario)
        check_controllers(scenario, names, args.gains)
        root = prepare_out_dir(args.out or default_out_dir(scenario.name))
    summaries: dict[str, dict[str, Any]] = {}
    results: dict[str, Any] = {}
    interrupted = False
    figures.quiet()  # the flights' processes need both cores
    for i, name in enumerate(names):
        out = prepare_out_dir(root / controller_folder(name)) if len(names) > 1 else root
        result = fly(scenario, name, args, out, last=i == len(names) - 1)
        summary = summarize(result, scenario)
        summary["out"] = str(out)
        write_run(out, scenario, result, summary, plots=not args.no_plots,
                  figures_by=figures.drawer)
        summaries[name], results[name] = summary, result
        if not args.json:
            print(format_table(summary))
            print(f"run folder: {out}", file=sys.stderr)
        if result.meta.get("interrupted"):
            interrupted = True
            break
    if len(summaries) > 1:
        write_comparison(root, summaries, results, plots=not args.no_plots,
                         figures_by=figures.drawer)
        if not args.json:
            print(f"comparison: {root / 'comparison.md'}", file=sys.stderr)
    figures.close()  # it exits while the logs are finished
    log_failed = finish_logs(results.values())
    if args.json:
        doc = next(iter(summaries.values())) if len(names) == 1 else {
            "scenario": scenario.name, "out": str(root), "runs": summaries}
        print(json.dumps(doc, allow_nan=False))
    code = _exit_code(scenario, summaries, interrupted)
    return code or (EXIT_LOG if log_failed else 0)


def finish_logs(results: Iterable[Any]) -> bool:
    """Wait for the flight logs of ``results`` (built by their writers while the figures
    were drawn); one line for each that could not be finished. True if any."""
    failed = False
    for result in results:
        log = result.meta.get("log")
        if not log:  # in process, or --no-log: nothing to wait for (nor its modules to load)
            continue
        from fomav.fc.logspool import wait_built

        why = wait_built(log)
        if why is not None:
            print(f"fomav: {why}", file=sys.stderr)
            failed = True
    return failed


class _figures:
    """The figure worker of a run with figures (warming up from the command's start)."""

    def __init__(self, enabled: bool) -> None:
        self.drawer: Any = None
        if enabled:
            from fomav.scenario.figworker import FigureWorker

            self.drawer = FigureWorker()

    def quiet(self) -> None:
        if self.drawer is not None:
            self.drawer.quiet()

    def close(self) -> None:
        if self.drawer is not None:
            self.drawer.close()
            self.drawer = None

    def __enter__(self) -> _figures:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _exit_code(scenario: Scenario, summaries: dict[str, dict[str, Any]],
               interrupted: bool) -> int:
    from fomav.scenario.report import failed

    for name, summary in summaries.items():
        for c in summary["run"].get("not_applied", []):
            print(f"fomav: note: {scenario.name}: '{c}' is not applied by the in-process loop "
                  "(ideal sensors, no links)", file=sys.stderr)
        fault = summary["run"].get("controller_fault")
        if fault:
            print(f"fomav: {fault}", file=sys.stderr)
        bad = failed(summary)
        if bad:
            label = f" ({name})" if len(summaries) > 1 else ""
            print(f"fomav: scenario {scenario.name}{label}: criteria failed: "
                  f"{', '.join(c['name'] for c in bad)}", file=sys.stderr)
    if interrupted:
        print(f"fomav: scenario {scenario.name}: interrupted; the flown part was scored and "
              "written", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_CRITERIA if any(failed(s) for s in summaries.values()) else 0
