"""``fomav sweep FILE``: many instances of a scenario (seeds x grid) in parallel, tabulated.

``--seeds N`` seeds per grid point (default: the file's ``sweep.seeds``, else 1);
the grid is the file's ``sweep.grid``. Local worker processes on every core by
default (``--jobs``), or a Dask cluster (``--scheduler tcp://HOST:PORT``, the
``dask`` extra). Each instance is a lockstep SITL pair, or the in-process loop
with ``--in-process``. Writes ``results.csv``, ``summary.csv``, ``summary.md``
and the instance files into ``--out`` (default ``runs/<UTC>-sweep-<name>/``).
Exit 0 when every instance passed its criteria, 1 when one failed or could not
be flown, 2 on bad input (nothing started). docs/runner.md has the details.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fomav.errors import UserError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("sweep", help="run many instances of a scenario and tabulate them",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", help="scenario YAML file, optionally with a 'sweep:' section")
    p.add_argument("--seeds", type=int, metavar="N", help="seeds per grid point")
    p.add_argument("--jobs", type=int, metavar="J", help="local worker processes "
                   "(default: every core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler "
                   "(e.g. tcp://127.0.0.1:8786) instead of local processes")
    p.add_argument("--in-process", action="store_true", help="each instance in the "
                   "in-process loop instead of a SITL pair")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default "
                   "runs/<UTC time>-sweep-<name>/)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fomav.scenario.runs import default_out_dir, prepare_out_dir
    from fomav.scenario.schema import load_scenario
    from fomav.scenario.sweep import progress_bar, run_sweep

    if args.seeds is not None and not 1 <= args.seeds <= 100_000:
        raise UserError(f"--seeds {args.seeds}: must be in 1..100000")
    if args.jobs is not None and not 1 <= args.jobs <= 1024:
        raise UserError(f"--jobs {args.jobs}: must be in 1..1024")
    if args.jobs is not None and args.scheduler:
        raise UserError("--jobs: the Dask scheduler decides the parallelism; give one of "
                        "--jobs or --scheduler")
    name = load_scenario(args.file).name
    out = prepare_out_dir(args.out or default_out_dir(f"sweep-{name}"))
    bar = None

    def on_start(n: int) -> None:
        nonlocal bar
        bar = progress_bar(n, not args.no_progress)

    def on_row(row: dict) -> None:
        if bar is not None:
            bar.update(1)

    try:
        rows = run_sweep(args.file, out, args.seeds, args.jobs, args.scheduler,
                         args.in_process, on_row, on_start)
    finally:
        if bar is not None:
            bar.close()
    print((out / "summary.md").read_text())
    bad = [r for r in rows if not r["passed"]]
    errors = [r for r in bad if r["error"]]
    print(f"sweep: {len(rows)} instances, {len(rows) - len(bad)} passed, "
          f"{len(bad) - len(errors)} failed criteria, {len(errors)} errors; tables in {out}",
          file=sys.stderr)
    for r in errors[:5]:
        print(f"sweep: instance {r['name']}: {r['error']}", file=sys.stderr)
    return 1 if bad else 0
