"""What a flight log says about its run: MCAP metadata maps and the log's default path.

Scenario (with the file's text), vehicle, gains (resolved, as YAML and as
``a.b.c`` keys) and the FC's options at start (:func:`fc_metadata`); the run's
summary at the end (:func:`summary_metadata`). ``docs/log.md`` lists the keys.
"""

from __future__ import annotations

import datetime as _dt
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import yaml

if TYPE_CHECKING:
    from fomav.control.airframe import Airframe
    from fomav.fc.sources import Home
    from fomav.scenario.schema import Scenario


class RunOptions(Protocol):
    """What :func:`fc_metadata` reads of the FC's options (``fomav.fc.process.FcOptions``)."""

    scenario: Scenario | None
    vehicle: Path | None
    controller: str | None
    gains: str | None
    realtime: bool
    speed: float
    truth: bool
    sim: tuple[str, int]
    extra_meta: dict[str, Any]

LOG_DIR = Path("logs")


def default_log_path(tag: str = "fc", directory: Path = LOG_DIR) -> Path:
    """``logs/2026-12-14T08-30-00Z-fc.mcap`` (UTC now); ``-2``, ``-3``... if taken.

    The name is taken by creating the file empty, so that two pairs started in the same
    second never share one; where it cannot be created, the FC's own check says why.
    """
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H-%M-%SZ")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError:
        pass  # the name is still returned: the FC's check of it says why
    n = 1
    while True:
        path = directory / (f"{stamp}-{tag}.mcap" if n == 1 else f"{stamp}-{tag}-{n}.mcap")
        try:
            path.open("x").close()
        except FileExistsError:
            n += 1
            continue
        except OSError:
            pass
        return path


def command_line(argv: list[str] | None = None) -> list[str]:
    """The command line as a user typed it (``python -m fomav`` shown as ``fomav``)."""
    argv = list(sys.argv if argv is None else argv)
    if argv and (argv[0].endswith(("fomav/__main__.py", "/fomav")) or argv[0] == "fomav"):
        argv[0] = "fomav"
    return argv


def _file_text(path: Path | None) -> str:
    if path is None:
        return ""
    try:
        return Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        return f"<unreadable: {exc}>"


def _flat(tree: Any, prefix: str = "") -> dict[str, Any]:
    """Nested gains to ``a.b.c`` keys (metadata values are strings)."""
    if not isinstance(tree, Mapping):
        return {prefix: tree}
    out: dict[str, Any] = {}
    for k, v in tree.items():
        out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


def fc_metadata(opts: RunOptions, airframe: Airframe, rate: float,
                home: Home) -> dict[str, dict[str, Any]]:
    """Scenario, vehicle, gains and FC options of one run, as MCAP metadata maps."""
    from fomav.control import controller_choice, controller_class, resolve_gains

    sc = opts.scenario
    meta: dict[str, dict[str, Any]] = {}
    if sc is not None:
        meta["scenario"] = {"name": sc.name, "file": str(sc.source), "text": _file_text(sc.source),
                            "duration": sc.duration, "seed": sc.seed}
    else:
        meta["scenario"] = {"name": "", "file": "", "text": ""}
    vehicle = opts.vehicle or (sc.vehicle if sc else None)
    vpath = Path(vehicle) if vehicle is not None else None
    meta["vehicle"] = {"file": str(vpath or "paper-quad (default)"), "text": _file_text(vpath),
                       "mass": airframe.mass, "rotors": len(airframe.rotors)}
    name, source = controller_choice(sc, opts.controller, opts.gains)
    try:
        tree = resolve_gains(controller_class(name), source)
    except Exception as exc:  # noqa: BLE001 - the controller was built; keep the log going
        tree = {"error": str(exc)}
    meta["gains"] = {"controller": name, "source": str(source) if source is not None
                     else "defaults", "yaml": yaml.safe_dump(tree, sort_keys=False),
                     **_flat(tree)}
    meta["fc"] = {"rate_hz": rate, "mode": "realtime" if opts.realtime else "lockstep",
                  "speed": opts.speed, "state_source": "truth" if opts.truth else "estimator",
                  "sim": f"{opts.sim[0]}:{opts.sim[1]}",
                  "home": f"{home.lat},{home.lon},{home.alt}",
                  "frames": "paper NWU/FLU on /fc, /sim, /pose, /tf; MAVLink NED/FRD on /mavlink"}
    for k, v in opts.extra_meta.items():
        meta.setdefault("extra", {})[k] = v
    return meta


def summary_metadata(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The run's summary as one metadata map: scalars as they are, the rest as inline YAML."""
    return {k: v if isinstance(v, str | int | float) or v is None
            else yaml.safe_dump(v, default_flow_style=True).strip()
            for k, v in _plain(summary).items()}


def _plain(obj: Any) -> Any:
    """numpy scalars and tuples to plain Python (for YAML in the summary metadata)."""
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if hasattr(obj, "item"):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    return obj
