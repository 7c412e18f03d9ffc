"""``fomav sim ...``: the simulator process on its own (split hosts, debugging).

Every argument goes to ``python -m sim`` unchanged (``fomav sim --help`` lists
them); ``sim`` is imported only when the command runs. Its config errors
(:class:`sim.errors.SimConfigError`) become one line and exit 2.
"""

from __future__ import annotations

import argparse

from fomav.errors import UserError


def register(subparsers: argparse._SubParsersAction) -> None:
    # prefix_chars no option can start with: every argument is passed through as is
    p = subparsers.add_parser("sim", help="run the simulator process (python -m sim)",
                              add_help=False, prefix_chars="\x00")
    p.add_argument("argv", nargs=argparse.REMAINDER)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from sim import cli
    from sim.errors import SimConfigError

    try:
        return cli.run(list(args.argv))
    except SimConfigError as exc:
        raise UserError(str(exc)) from None
