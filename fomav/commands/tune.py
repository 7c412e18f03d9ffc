"""``fomav tune``: re-tune the stored gains of the controllers on the nominal scenario.

Same optimiser, cost, horizon and restarts for every controller, and a budget of
flights proportional to its number of searched coordinates (:mod:`fomav.tuning`):
``--restarts K`` starts per controller (the stored gains and K-1 seeded random
points of its tunable box), the lowest final cost kept. Writes
``fomav/control/gains/NAME.yaml`` (or into ``--gains-dir``), and every start's
final gains with ``restarts.json`` (every start's costs) into ``--restarts-dir``
for ``fomav results --transport sitl --restarts DIR``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from fomav.errors import UserError
from mavshared.datafiles import data_dir

DEFAULT_SCENARIO = data_dir("scenarios") / "paper-nominal.yaml"
DEFAULT_CONTROLLERS = ("foritsm", "feng2014", "pid")
# Flights per searched coordinate and start: about what the committed FORITSM gains had
# (2 passes of 160 flights over its 37 coordinates).
DEFAULT_PER_COORDINATE = 8
DEFAULT_SPREAD = 0.2  # docs/runner.md: starts from the whole box did not tune within the budget
DEFAULT_RESTARTS_DIR = data_dir("tuning")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("tune", help="tune controller gains on the nominal scenario")
    p.add_argument("--controller", action="append", metavar="NAME",
                   help="controller to tune (repeatable; default: foritsm, feng2014, pid)")
    p.add_argument("--restarts", type=int, default=1, metavar="K",
                   help="starts per controller: the stored gains and K-1 seeded random "
                   "points of its tunable box that fly; the best is kept (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts (default 0)")
    p.add_argument("--spread", type=float, default=DEFAULT_SPREAD, metavar="S",
                   help="random starts within S of the stored gains in the box's normalised "
                   f"coordinates, 1 the whole box (default {DEFAULT_SPREAD:g})")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--per-coordinate", type=int, metavar="F",
                        help="flights per start: F for each searched coordinate "
                        f"(default {DEFAULT_PER_COORDINATE})")
    budget.add_argument("--budget", type=int, metavar="N",
                        help="flights per start, the same N for every controller")
    p.add_argument("--horizon", type=float, metavar="S",
                   help="simulated seconds per flight (default: the scenario's duration)")
    p.add_argument("--scenario", default=str(DEFAULT_SCENARIO), metavar="FILE",
                   help="scenario to tune on (default: scenarios/paper-nominal.yaml)")
    p.add_argument("--gains-dir", metavar="DIR",
                   help="write NAME.yaml here instead of fomav/control/gains/")
    p.add_argument("--restarts-dir", metavar="DIR",
                   help="every start's gains and restarts.json (default: tuning/, or the "
                   "--gains-dir when one is given)")
    p.add_argument("--jobs", type=int, default=1, metavar="J",
                   help="fly a controller's starts in J worker processes (default 1)")
    p.set_defaults(func=cmd_tune)


def _dir(path: str | None, option: str) -> Path | None:
    out = Path(path) if path else None
    if out is not None and not out.is_dir():
        raise UserError(f"{option} {out}: not a directory")
    return out


def _check(args: argparse.Namespace) -> None:
    if args.budget is not None and args.budget < 2:
        raise UserError(f"--budget must be at least 2 flights, got {args.budget}")
    if args.per_coordinate is not None and args.per_coordinate < 1:
        raise UserError(f"--per-coordinate must be at least 1, got {args.per_coordinate}")
    if not 1 <= args.restarts <= 1000:
        raise UserError(f"--restarts {args.restarts}: must be in 1..1000")
    if not 0.0 < args.spread <= 1.0:
        raise UserError(f"--spread {args.spread:g}: must be in (0, 1]")
    if not 1 <= args.jobs <= 1024:
        raise UserError(f"--jobs {args.jobs}: must be in 1..1024")
    if not 0 <= args.seed < 2**32:
        raise UserError(f"--seed {args.seed}: must be in 0..2**32-1")
    if args.horizon is not None and not args.horizon > 0:
        raise UserError(f"--horizon must be > 0 s, got {args.horizon}")


def cmd_tune(args: argparse.Namespace) -> int:
    from fomav.control import controller_class
    from fomav.scenario.schema import load_scenario
    from fomav.tuning import best_of, budget_for, gains_header, tune_restarts, write_gains

    _check(args)
    scenario = load_scenario(args.scenario)
    out_dir = _dir(args.gains_dir, "--gains-dir")
    restarts_dir = _dir(args.restarts_dir, "--restarts-dir") or out_dir or DEFAULT_RESTARTS_DIR
    names = args.controller or list(DEFAULT_CONTROLLERS)
    for name in names:
        controller_class(name)  # a bad name is one line before anything flies
    per_coordinate = args.per_coordinate or (None if args.budget else DEFAULT_PER_COORDINATE)

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    restarts_dir.mkdir(parents=True, exist_ok=True)
    summary = _read_summary(restarts_dir)
    for name in names:
        budget = args.budget or budget_for(name, per_coordinate)
        t0 = time.perf_counter()
        results = tune_restarts(name, scenario, args.restarts, budget, args.horizon,
                                args.seed, log, args.jobs, args.spread)
        best = best_of(results)
        for r in results:
            write_gains(r, gains_header(r, scenario, budget),
                        restarts_dir / f"{name}-r{r.restart}.yaml")
            print(f"{name} r{r.restart} (from {r.start}): cost {r.start_cost:.5g} -> "
                  f"{r.best_cost:.5g} in {r.evaluations} flights ({r.wall_time:.0f} s)")
        target = out_dir / f"{name}.yaml" if out_dir else None
        path = write_gains(best, gains_header(best, scenario, budget, results), target)
        summary["controllers"][name] = _entry(results, best, budget, per_coordinate, args,
                                              scenario)
        print(f"{name}: kept r{best.restart}, cost {best.start_cost:.5g} -> "
              f"{best.best_cost:.5g} ({len(results)} starts of {budget} flights, "
              f"{time.perf_counter() - t0:.0f} s); wrote {path}")
    (restarts_dir / "restarts.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"every start's gains and costs: {restarts_dir / 'restarts.json'}")
    return 0


def _read_summary(folder: Path) -> dict[str, Any]:
    """The folder's ``restarts.json`` (other controllers' entries are kept), or a new one."""
    try:
        data = json.loads((folder / "restarts.json").read_text())
        if isinstance(data.get("controllers"), dict):
            return data
    except (OSError, ValueError, AttributeError):
        pass
    return {"controllers": {}}


def _entry(results: list, best: Any, budget: int, per_coordinate: int | None,
           args: argparse.Namespace, scenario: Any) -> dict[str, Any]:
    from fomav.tuning import coordinates

    return {
        "coordinates": coordinates(best.controller), "budget": budget,
        "per_coordinate": per_coordinate, "seed": args.seed, "spread": args.spread,
        "restarts": len(results),
        "scenario": Path(scenario.source).name, "horizon": best.horizon, "kept": best.restart,
        "starts": [{"restart": r.restart, "start": r.start, "start_cost": r.start_cost,
                    "final_cost": r.best_cost, "flights": r.evaluations,
                    "gains": f"{best.controller}-r{r.restart}.yaml"} for r in results],
    }
