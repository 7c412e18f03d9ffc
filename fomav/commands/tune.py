"""``fomav tune``: re-tune the stored gains of the controllers on the nominal scenario.

Same optimiser, cost, horizon and budget for every controller
(:mod:`fomav.tuning`); writes ``fomav/control/gains/NAME.yaml`` (or ``--gains-dir``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fomav.errors import UserError
from fomav.scenario.schema import load_scenario

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SCENARIO = ROOT / "scenarios" / "paper-nominal.yaml"
DEFAULT_CONTROLLERS = ("foritsm", "feng2014", "pid")
DEFAULT_BUDGET = 160  # what the committed gains used (2 passes; docs/results.md)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("tune", help="tune controller gains on the nominal scenario")
    p.add_argument("--controller", action="append", metavar="NAME",
                   help="controller to tune (repeatable; default: foritsm, feng2014, pid)")
    p.add_argument("--budget", type=int, default=DEFAULT_BUDGET,
                   help=f"flights per controller (default {DEFAULT_BUDGET})")
    p.add_argument("--horizon", type=float, metavar="S",
                   help="simulated seconds per flight (default: the scenario's duration)")
    p.add_argument("--scenario", default=str(DEFAULT_SCENARIO), metavar="FILE",
                   help="scenario to tune on (default: scenarios/paper-nominal.yaml)")
    p.add_argument("--gains-dir", metavar="DIR",
                   help="write NAME.yaml here instead of fomav/control/gains/")
    p.set_defaults(func=cmd_tune)


def cmd_tune(args: argparse.Namespace) -> int:
    from fomav.tuning import gains_header, tune, write_gains

    if args.budget < 2:
        raise UserError(f"--budget must be at least 2 flights, got {args.budget}")
    if args.horizon is not None and not args.horizon > 0:
        raise UserError(f"--horizon must be > 0 s, got {args.horizon}")
    scenario = load_scenario(args.scenario)
    out_dir = Path(args.gains_dir) if args.gains_dir else None
    if out_dir is not None and not out_dir.is_dir():
        raise UserError(f"--gains-dir {out_dir}: not a directory")

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    for name in args.controller or DEFAULT_CONTROLLERS:
        result = tune(name, scenario, args.budget, args.horizon, log=log)
        target = out_dir / f"{name}.yaml" if out_dir else None
        path = write_gains(result, gains_header(result, scenario, args.budget), target)
        print(f"{name}: cost {result.start_cost:.5g} -> {result.best_cost:.5g} in "
              f"{result.evaluations} flights ({result.wall_time:.0f} s); wrote {path}")
    return 0
