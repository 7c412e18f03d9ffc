"""Command-line options of the GCS and offboard links, shared by ``fomav fc`` and ``fomav sitl``.

``fomav fc`` opens no link unless asked (``--gcs``, ``--offboard``), so that
scenario runs never collide on ports; ``fomav sitl`` opens both by default.
The autopilot's own ports default to any free port on 127.0.0.1: it speaks
first (to 14550 / 14540), and clients answer the address they heard.
With a scenario, its ``link: gcs`` faults go into the options
(:func:`gcs_link_faults`).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mavshared.address import format_hostport, parse_hostport

if TYPE_CHECKING:
    from mavshared.address import Address
    from mavshared.linkfaults import LinkFault

GCS_DEFAULT = "127.0.0.1:14550"
OFFBOARD_DEFAULT = "127.0.0.1:14540"

GCS_TARGET: Address = ("127.0.0.1", 14550)
GCS_BIND: Address = ("127.0.0.1", 18570)  # PX4 SITL's own GCS port
OFFBOARD_TARGET: Address = ("127.0.0.1", 14540)
OFFBOARD_BIND: Address = ("127.0.0.1", 14580)  # PX4 SITL's own offboard port


@dataclass
class GcsOptions:
    """Links and files of the ground-station side (``--gcs``, ``--offboard``, ...)."""

    gcs: Address | None = GCS_TARGET
    gcs_bind: Address = GCS_BIND
    offboard: Address | None = OFFBOARD_TARGET
    offboard_bind: Address = OFFBOARD_BIND
    signing_key: Path | None = None
    params_file: Path | None = None  # loaded at start if it exists; PREFLIGHT_STORAGE saves
    link_faults: tuple[LinkFault, ...] = ()  # the scenario's ``link: gcs`` ones
    seed: int = 0  # the scenario seed: the link faults' decisions


def add_gcs_arguments(p: argparse.ArgumentParser, default_on: bool) -> None:
    """``--gcs``, ``--offboard``, their bind addresses, ``--signing-key``, ``--params``."""
    on = " (default on)" if default_on else ""
    p.add_argument("--gcs", nargs="?", const=GCS_DEFAULT, default=GCS_DEFAULT if default_on
                   else None, metavar="HOST:PORT",
                   help=f"GCS link: send to HOST:PORT (default {GCS_DEFAULT}; QGroundControl, "
                        f"MAVProxy) and answer whoever talks{on}")
    p.add_argument("--offboard", nargs="?", const=OFFBOARD_DEFAULT,
                   default=OFFBOARD_DEFAULT if default_on else None, metavar="HOST:PORT",
                   help=f"offboard link: send to HOST:PORT (default {OFFBOARD_DEFAULT}, "
                        f"MAVSDK's udpin://0.0.0.0:14540){on}")
    if default_on:
        p.add_argument("--no-gcs", dest="gcs", action="store_const", const=None,
                       help="no GCS link")
        p.add_argument("--no-offboard", dest="offboard", action="store_const", const=None,
                       help="no offboard link")
    p.add_argument("--gcs-bind", default="127.0.0.1:0", metavar="HOST:PORT",
                   help="the autopilot's own GCS-link address (default 127.0.0.1, any port)")
    p.add_argument("--offboard-bind", default="127.0.0.1:0", metavar="HOST:PORT",
                   help="the autopilot's own offboard-link address (default 127.0.0.1, any port)")
    p.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                   help="MAVLink 2 signing on both links: 64 hex digits or a passphrase; "
                        "unsigned messages are then dropped")
    p.add_argument("--params", type=Path, default=None, metavar="FILE",
                   help="parameter YAML: loaded at start if it exists, written by "
                        "PREFLIGHT_STORAGE (save)")


def gcs_argv(args: argparse.Namespace) -> list[str]:
    """The same options as ``fomav fc`` arguments (``fomav sitl`` passes them on)."""
    out: list[str] = []
    if args.gcs:
        out += ["--gcs", args.gcs, "--gcs-bind", args.gcs_bind]
    if args.offboard:
        out += ["--offboard", args.offboard, "--offboard-bind", args.offboard_bind]
    if args.signing_key is not None:
        out += ["--signing-key", str(args.signing_key)]
    if args.params is not None:
        out += ["--params", str(args.params)]
    return out


def gcs_link_faults(scenario: Any) -> tuple[Any, ...]:
    """The ``link: gcs`` entries of a scenario's ``link_faults``, parsed (one-line errors).

    The other entries are the simulator's to check (it also accepts numbers
    as expressions such as ``'5/7*pi'``; here they are plain numbers).
    """
    from fomav.errors import UserError

    out = []
    for i, raw in enumerate(scenario.link_faults or ()):
        if isinstance(raw, dict) and raw.get("link") == "gcs":
            from mavshared.linkfaults import parse_link_fault  # numpy: only for such faults

            try:
                out.append(parse_link_fault(raw, f"{scenario.source}: link_faults[{i}]"))
            except ValueError as exc:
                raise UserError(str(exc)) from None
    return tuple(out)


def gcs_options_from_args(args: argparse.Namespace, scenario: Any = None) -> Any:
    """Validated :class:`GcsOptions`, or None when no link is asked for.

    With a ``scenario`` (:class:`fomav.scenario.schema.Scenario`), its GCS-link
    faults and seed come along.
    """
    from fomav.link.address import parse_address

    gcs = parse_address(args.gcs, "--gcs") if args.gcs else None
    off = parse_address(args.offboard, "--offboard") if args.offboard else None
    gb = parse_address(args.gcs_bind, "--gcs-bind")
    ob = parse_address(args.offboard_bind, "--offboard-bind")
    if args.signing_key is not None:
        from fomav.gcs.link import load_key

        load_key(args.signing_key)  # one-line error now rather than later
    faults = gcs_link_faults(scenario) if scenario is not None else ()  # checked, link or not
    if gcs is None and off is None:
        return None if args.params is None else GcsOptions(None, gb, None, ob, None, args.params)
    return GcsOptions(gcs, gb, off, ob, args.signing_key, args.params, faults,
                      scenario.seed if scenario is not None else 0)


def connection_help(args: argparse.Namespace) -> list[str]:
    """How QGroundControl, MAVProxy and MAVSDK connect to the links ``args`` opened."""
    out = []
    if args.gcs:
        host, port = parse_hostport(args.gcs)
        out.append(f"QGroundControl: UDP port {port} (auto-connects on 14550)")
        out.append(f"MAVProxy: mavproxy.py --master=udpin:{format_hostport(host, port)}")
    if args.offboard:
        port = parse_hostport(args.offboard)[1]
        out.append(f'MAVSDK: await System().connect("udpin://0.0.0.0:{port}")')
    if args.signing_key is not None:
        out.append(f"signing on: clients need the key in {args.signing_key}")
    return out or ["no GCS or offboard link (--no-gcs --no-offboard)"]
