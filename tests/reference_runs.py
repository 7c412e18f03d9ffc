"""Digests of in-process flights: the bit-for-bit check of the compiled core.

``digest(scenario, controller, duration)`` flies the scenario in process and
returns its metrics (floats as ``repr``, so equal means bit-identical) and one
SHA-256 over every recorded series. ``tests/data/inprocess_reference.json``
holds the digests of the three paper scenarios for the three controllers;
``tests/test_compiled.py`` holds the compiled core and the plain-Python core
to them. Regenerate it (only where a change of behaviour is meant, and say so
in the commit) with::

    python -m tests.reference_runs > tests/data/inprocess_reference.json
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PAPER = ("paper-nominal", "paper-increasing-frequency", "paper-increasing-amplitude")
CONTROLLERS = ("foritsm", "feng2014", "pid")


def _exact(value: Any) -> Any:
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, dict):
        return {k: _exact(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_exact(v) for v in value]
    return value


def digest(scenario: str, controller: str, duration: float | None = None) -> dict[str, Any]:
    """Metrics and a hash of the series of one in-process flight."""
    from fomav.scenario.inprocess import run_in_process
    from fomav.scenario.schema import load_scenario

    sc = load_scenario(ROOT / "scenarios" / f"{scenario}.yaml")
    return _digest(run_in_process(sc, controller, duration=duration))


def sitl_digest(scenario: str, controller: str, duration: float, log: str | None = None
                ) -> dict[str, Any]:
    """The same for a lockstep flight of the real SITL pair (both processes in this
    interpreter's mode: they inherit ``FOMAV_PURE_PYTHON``), with its flight log at ``log``."""
    from fomav.scenario.schema import load_scenario
    from fomav.scenario.sitl_runner import run_sitl

    sc = load_scenario(ROOT / "scenarios" / f"{scenario}.yaml")
    return _digest(run_sitl(sc, controller, duration=duration, log=log))


def _digest(r: Any) -> dict[str, Any]:
    """Metrics (exact) and one SHA-256 over every recorded series of the RunResult ``r``."""
    from fomav.scenario.metrics import compute_metrics

    h = hashlib.sha256()
    for name in ("t", "pos", "vel", "euler", "euler_rate", "att_target", "thrust", "torque",
                 "motor_cmd", "disturbance"):
        h.update(np.ascontiguousarray(getattr(r, name), dtype=float).tobytes())
    for name in sorted(r.internals):
        h.update(name.encode())
        h.update(np.ascontiguousarray(r.internals[name], dtype=float).tobytes())
    metrics = compute_metrics(r).to_dict()
    # The per-event windows came after the reference (2f9d6c9) and are computed from the
    # same series: the reference compares what it has, every metric of the whole run.
    metrics.pop("events", None)
    return {"series_sha256": h.hexdigest(), "metrics": _exact(metrics)}


def main(argv: list[str]) -> int:
    duration = float(argv[0]) if argv else None
    out = {f"{s}/{c}": digest(s, c, duration) for s in PAPER for c in CONTROLLERS}
    json.dump(out, sys.stdout, indent=1, sort_keys=True)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
