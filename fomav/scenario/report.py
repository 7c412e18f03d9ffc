"""Turning a scored run into the JSON object and the text table the CLI prints."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from fomav.scenario.metrics import CriterionResult, check_criteria, compute_metrics, json_safe
from fomav.scenario.result import RunResult
from fomav.scenario.schema import AXES, Scenario

AXIS_LABELS = {"x": "x", "y": "y", "z": "z", "phi": "φ", "theta": "θ", "psi": "ψ"}
AXIS_UNITS = {"x": "m", "y": "m", "z": "m", "phi": "rad", "theta": "rad", "psi": "rad"}
# Per-axis metrics: (key, label, unit in terms of the axis unit u).
AXIS_METRICS = (("ise", "ISE", "{u}² s"), ("iae", "IAE", "{u} s"), ("itae", "ITAE", "{u} s²"),
                ("rms", "RMS", "{u}"), ("max_error", "max", "{u}"))
SIGMA_UNITS = "m/s², rad/s²"  # σ = U1 + D: translation and rotation channels (docs/foritsm.md)
# s: an error inside the settling band for less than this before the run ended has not
# settled (a 20 s run "settled at 19.97 s" said nothing about settling)
SETTLED_HOLD = 1.0
NOT_SETTLED = "did not settle"
# Criteria without a limit: the run either has the property or not.
UNLIMITED = ("no_divergence", "controller_output")


def settled_at(metrics: dict[str, Any]) -> float | None:
    """The settling time, or None where it never settled or held for under :data:`SETTLED_HOLD`."""
    t, end = metrics.get("settling_time"), metrics.get("duration_flown")
    if t is None or (end is not None and end - t < SETTLED_HOLD):
        return None
    return t


def settling_text(metrics: dict[str, Any]) -> str:
    """``"2.34 s"`` or ``"did not settle"`` (:func:`settled_at`)."""
    t = settled_at(metrics)
    return NOT_SETTLED if t is None else f"{t:.4g} s"


def md_cell(value: Any) -> str:
    """Text for a markdown table cell: ``|`` escaped (``max |σ|`` split a row), one line."""
    return " ".join(str(value).split()).replace("|", "\\|")


def summarize(result: RunResult, scenario: Scenario) -> dict[str, Any]:
    """The one JSON object of ``fomav scenario run --json``: metrics, criteria, run facts."""
    metrics = compute_metrics(result)
    criteria = check_criteria(metrics, scenario.criteria, result)
    return {
        "scenario": scenario.name,
        "controller": result.meta.get("controller"),
        "transport": result.meta.get("transport"),
        "passed": all(c.passed for c in criteria),
        "metrics": metrics.to_dict(),
        "criteria": [json_safe(asdict(c)) for c in criteria],
        "run": {k: v for k, v in result.meta.items() if k not in ("controller", "transport")},
    }


def failed(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """The criteria of a summary that did not pass."""
    return [c for c in summary["criteria"] if not c["passed"]]


def heading(label: str, unit: str) -> str:
    """``"ISE [u² s]"``: a per-axis metric with its unit in terms of the axis unit ``u``."""
    return f"{label} [{unit.format(u='u')}]"


def _num(v: float | None, unit: str = "") -> str:
    return "—" if v is None else f"{v:.4g}{unit}"


def format_table(summary: dict[str, Any]) -> str:
    """Human-readable table of a summary (what ``fomav scenario run`` prints)."""
    m, run = summary["metrics"], summary["run"]
    lines = [
        f"scenario {summary['scenario']}   controller {summary['controller']}   "
        f"transport {summary['transport']}",
        f"{_num(run.get('duration'), ' s')} simulated in {_num(run.get('wall_time'), ' s')} "
        f"({_num(run.get('real_time_factor'))}x real time)",
        "",
        f"{'axis':<6}{'unit u':<8}" + "".join(f"{heading(label, unit):>14}"
                                               for _, label, unit in AXIS_METRICS),
    ]
    for a in AXES:
        lines.append(f"{AXIS_LABELS[a]:<6}{AXIS_UNITS[a]:<8}"
                     + "".join(f"{_num(m[key][a]):>14}" for key, _, _ in AXIS_METRICS))
    sigma = m["sigma_max_after_1s"]
    lines += [
        "",
        f"IADU thrust {_num(m['iadu_thrust'], ' N')}   IADU torques "
        f"{_num(m['iadu_torque'], ' N m')}",
        f"position error RMS {_num(m['position_rms'], ' m')}, max "
        f"{_num(m['position_max'], ' m')}; settling time ({m['settling_band']:g} m band) "
        f"{settling_text(m)}",
        f"max attitude error after 1 s {_num(m['attitude_max_after_1s'], ' rad')}; "
        f"max |σ| after 1 s "
        f"{_num(sigma, f' ({SIGMA_UNITS})') if sigma is not None else 'n/a (no σ)'}",
    ]
    lines.append(f"control effort: RMS thrust {_num(m['thrust_rms'], ' N')}, RMS torque "
                 f"{_num(m['torque_rms'], ' N m')}; lowest altitude "
                 f"{_num(m['altitude_min'], ' m')}; landed at {_num(m['landed_at'], ' s')}")
    if m.get("events"):
        lines += ["", f"after each event, to the next (recovery: back within the "
                      f"{m['settling_band']:g} m band for the rest of the window):"]
        lines += [f"  {event_line(ev)}" for ev in m["events"]]
    if m["diverged"]:
        lines.append(f"VEHICLE LOST at t = {m['diverged_at']:.3f} s")
    if run.get("controller_fault"):
        lines.append(f"CONTROLLER FAULT: {run['controller_fault']}")
    lines += ["", "criteria:"]
    lines += [f"  {_criterion_line(c)}" for c in summary["criteria"]]
    lines.append("PASSED" if summary["passed"] else
                 "FAILED: " + ", ".join(c["name"] for c in failed(summary)))
    return "\n".join(lines)


NOT_RECOVERED = "did not recover"


def recovery_text(ev: dict[str, Any]) -> str:
    """``"1.23 s"`` or ``"did not recover"`` (within the event's window)."""
    r = ev.get("recovery_time")
    return NOT_RECOVERED if r is None else f"{r:.3g} s"


def event_line(ev: dict[str, Any]) -> str:
    """``t = 10 s release (to 20 s): peak 0.1 m at 10.6 s, recovery 1.2 s, RMS 0.03 m``."""
    at = f" at {ev['peak_at']:.4g} s" if ev.get("peak_at") is not None else ""
    return (f"t = {ev['t']:.4g} s {ev['label']} (to {ev['until']:.4g} s): peak "
            f"{_num(ev['peak_error'], ' m')}{at}, "
            f"{'recovery ' if ev.get('recovery_time') is not None else ''}{recovery_text(ev)}, RMS "
            f"{_num(ev['rms_error'], ' m')}")


def _criterion_line(c: dict[str, Any] | CriterionResult) -> str:
    c = c if isinstance(c, dict) else asdict(c)
    mark = "ok  " if c["passed"] else "FAIL"
    if c["name"] in UNLIMITED:
        return f"{mark} {c['name']}"
    return f"{mark} {c['name']}: {_num(c['value'])} {limit_sign(c['name'])} {c['limit']:g}"


def limit_sign(name: str) -> str:
    """``>=`` for the lower limits (``stays_airborne``), ``<=`` for every other criterion."""
    return ">=" if name == "stays_airborne" else "<="
