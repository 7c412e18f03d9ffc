"""Output folders of scenario runs: log, ``metrics.json``, PNG figures, ``report.md``.

One folder per run (``runs/<UTC>-<name>/`` by default)::

    flight.mcap      the FC's MCAP flight log (SITL runs; docs/log.md)
    metrics.json     every metric per axis, criteria results, run facts, versions,
                     seed, wall time, the command line
    *.png            figures (fomav.scenario.plots)
    report.md        a short report that shows them

Several controllers on one scenario (``--controller a,b``): one such folder per
controller under the run folder, and ``comparison.md`` / ``comparison.csv`` /
overlay figures beside them. ``docs/runner.md`` describes the files.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import platform
import re
import sys
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from fomav.errors import UserError
from fomav.scenario.metrics import json_safe
from fomav.scenario.report import (
    AXIS_LABELS,
    AXIS_METRICS,
    AXIS_UNITS,
    NOT_RECOVERED,
    NOT_SETTLED,
    SIGMA_UNITS,
    UNLIMITED,
    failed,
    heading,
    limit_sign,
    md_cell,
    settled_at,
    settling_text,
)
from fomav.scenario.result import RunResult
from fomav.scenario.schema import AXES, Scenario

LOG_NAME = "flight.mcap"
PACKAGES = ("fomav", "numpy", "scipy", "pymavlink", "mcap", "matplotlib", "pyyaml")


def utc_stamp() -> str:
    return datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")


def default_out_dir(name: str, root: str | Path = "runs") -> Path:
    """``runs/<UTC>-<name>/`` (a new folder; ``-2``, ``-3`` ... if that one exists)."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "scenario"
    base = Path(root) / f"{utc_stamp()}-{safe}"
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def controller_folder(name: str) -> str:
    """A controller's folder in a comparison (``pkg.mod:Class`` -> ``pkg.mod_Class``)."""
    return name.replace(":", "_").replace("/", "_")


def prepare_out_dir(path: str | Path) -> Path:
    """Create ``path`` (and parents); a file there, or an unwritable place, is a one-line error."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot create the folder ({exc.strerror})") from None
    return out


def versions() -> dict[str, str]:
    """Python, platform and the versions of the packages a result depends on."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    found = installed_versions()
    for name in PACKAGES:
        version = found.get(_project_key(name))
        if version is None:  # not installed as name-version.dist-info: ask the library
            from importlib import metadata

            try:
                version = metadata.version(name)
            except metadata.PackageNotFoundError:
                version = "not installed"
        out[name] = version
    return out


def installed_versions() -> dict[str, str]:
    """Installed project (normalized name) -> version, from the names of the
    ``{name}-{version}.dist-info`` folders on ``sys.path`` (the installed-projects
    specification names them so; the first on the path wins, as for imports).

    A listing of each path entry: ~1 ms, where importlib.metadata's import and its
    parse of each project's METADATA cost ~35 ms, a tenth of an in-process run.
    """
    out: dict[str, str] = {}
    for entry in sys.path:
        try:
            names = os.listdir(entry or ".")
        except OSError:  # a zip, a missing folder
            continue
        for folder in names:
            if folder.endswith(".dist-info"):
                name, _, version = folder[:-len(".dist-info")].partition("-")
                if version:
                    out.setdefault(_project_key(name), version)
    return out


def _project_key(name: str) -> str:
    """A project's name as the packaging specifications compare them (PEP 503)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def _sha256(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def run_document(summary: dict[str, Any], scenario: Scenario,
                 argv: Sequence[str] | None = None) -> dict[str, Any]:
    """What ``metrics.json`` holds: the summary plus provenance."""
    run = summary.get("run", {})
    return json_safe({
        **summary,
        "seed": scenario.seed,
        "wall_time": run.get("wall_time"),
        "scenario_file": str(scenario.source),
        "scenario_sha256": _sha256(Path(scenario.source)),
        "command_line": list(sys.argv if argv is None else argv),
        "utc": utc_stamp(),
        "versions": versions(),
    })


def write_run(out: Path, scenario: Scenario, result: RunResult, summary: dict[str, Any],
              argv: Sequence[str] | None = None, plots: bool = True,
              figures_by: Any = None) -> list[Path]:
    """Write ``metrics.json``, the figures and ``report.md`` into ``out``; the files written.

    ``figures_by``: what draws them (``plot_run``, ``plot_comparison``), e.g. a
    :class:`~fomav.scenario.figworker.FigureWorker`; default :mod:`fomav.scenario.plots`.
    """
    out = prepare_out_dir(out)
    doc = run_document(summary, scenario, argv)
    metrics_path = out / "metrics.json"
    metrics_path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    figures = _drawer(figures_by).plot_run(result, out) if plots else []
    report = out / "report.md"
    report.write_text(report_markdown(doc, figures, out))
    return [metrics_path, *figures, report]


def _drawer(figures_by: Any) -> Any:
    if figures_by is not None:
        return figures_by
    from fomav.scenario import plots

    return plots


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _row(*cells: Any) -> str:
    """One markdown table row, each cell escaped (:func:`~fomav.scenario.report.md_cell`)."""
    return "| " + " | ".join(md_cell(c) for c in cells) + " |"


def report_markdown(doc: dict[str, Any], figures: Sequence[Path], out: Path) -> str:
    """A short report: verdict, criteria, metrics per axis, run facts, the figures."""
    m, run = doc["metrics"], doc.get("run", {})
    verdict = "PASSED" if doc["passed"] else "FAILED: " + ", ".join(
        c["name"] for c in failed(doc))
    lines = [
        f"# {doc['scenario']} — {doc['controller']}",
        "",
        f"**{verdict}** · transport {doc['transport']} · seed {doc['seed']} · "
        f"{_fmt(run.get('duration'))} s simulated in {_fmt(run.get('wall_time'))} s "
        f"({_fmt(run.get('real_time_factor'))}x real time)"
        + (" · **interrupted (Ctrl-C): partial flight**" if run.get("interrupted") else ""),
        "",
        f"Scenario file `{doc['scenario_file']}`; command `{' '.join(doc['command_line'])}`.",
        "",
        *([f"**Controller fault**: {run['controller_fault']}", ""]
          if run.get("controller_fault") else []),
        "## Criteria",
        "",
        "| criterion | value | limit | result |",
        "| --- | --- | --- | --- |",
    ]
    for c in doc["criteria"]:
        limit = "—" if c["name"] in UNLIMITED else f"{limit_sign(c['name'])} {c['limit']:g}"
        lines.append(_row(c["name"], _fmt(c["value"]), limit,
                          "ok" if c["passed"] else "**FAIL**"))
    lines += ["", "## Metrics", "",
              _row("axis", "unit u", *(heading(label, unit) for _, label, unit in AXIS_METRICS)),
              "| --- " * (2 + len(AXIS_METRICS)) + "|"]
    for a in AXES:
        lines.append(_row(AXIS_LABELS[a], AXIS_UNITS[a],
                          *(_fmt(m[k][a]) for k, _, _ in AXIS_METRICS)))
    sigma = m["sigma_max_after_1s"]
    lines += [
        "",
        f"Position error RMS {_fmt(m['position_rms'])} m, max {_fmt(m['position_max'])} m; "
        f"settling ({m['settling_band']:g} m band) {settling_text(m)}; max attitude "
        f"error after 1 s {_fmt(m['attitude_max_after_1s'])} rad; max |σ| after 1 s "
        + (f"{_fmt(sigma)} ({SIGMA_UNITS})." if sigma is not None else "n/a (no σ)."),
        f"IADU thrust {_fmt(m['iadu_thrust'])} N, torques {_fmt(m['iadu_torque'])} N m; RMS "
        f"thrust {_fmt(m['thrust_rms'])} N, torque {_fmt(m['torque_rms'])} N m; lowest "
        f"altitude {_fmt(m['altitude_min'])} m; "
        + (f"landed at {_fmt(m['landed_at'])} s." if m["landed_at"] is not None
           else "not landed at the end."),
        "",
        *_events_table(m),
        "Definitions: docs/metrics.md.",
        "",
    ]
    if figures:
        lines += ["## Figures", ""]
        for f in figures:
            rel = f.relative_to(out) if f.is_relative_to(out) else f
            lines += [f"![{f.stem}]({rel.as_posix()})", ""]
    return "\n".join(lines) + "\n"


def _events_heading(m: Mapping[str, Any]) -> list[str]:
    """The section's title and what its windows are (a run's report, a comparison)."""
    return ["## After each event", "",
            f"Each window runs from the event to the next one (or the end); recovery: back "
            f"within the {m['settling_band']:g} m band for the rest of the window.", ""]


def _events_table(m: dict[str, Any]) -> list[str]:
    """After each event, to the next: peak error and when, recovery time, RMS (markdown)."""
    if not m.get("events"):
        return []
    lines = [*_events_heading(m),
             _row("t [s]", "event", "until [s]", "peak error [m]", "peak at [s]",
                  "recovery [s]", "RMS error [m]"),
             "| --- " * 7 + "|"]
    for ev in m["events"]:
        lines.append(_row(_fmt(ev["t"]), ev["label"], _fmt(ev["until"]),
                          _fmt(ev["peak_error"]), _fmt(ev["peak_at"]),
                          NOT_RECOVERED if ev["recovery_time"] is None
                          else _fmt(ev["recovery_time"]),
                          _fmt(ev["rms_error"])))
    return [*lines, ""]


# --- comparison of several controllers ---------------------------------------------------

COMPARE_ROWS: tuple[tuple[str, str], ...] = (
    *((f"ise.{a}", f"ISE {AXIS_LABELS[a]} [{AXIS_UNITS[a]}² s]") for a in AXES),
    *((f"rms.{a}", f"RMS {AXIS_LABELS[a]} [{AXIS_UNITS[a]}]") for a in AXES),
    ("position_rms", "position RMS [m]"),
    ("position_max", "position max [m]"),
    ("attitude_max_after_1s", "attitude max after 1 s [rad]"),
    ("settling_time", "settling time [s]"),
    ("iadu_thrust", "IADU thrust [N]"),
    ("iadu_torque", "IADU torques [N m]"),
    ("thrust_rms", "RMS thrust [N]"),
    ("torque_rms", "RMS torque [N m]"),
    ("sigma_max_after_1s", f"max |σ| after 1 s [{SIGMA_UNITS}]"),
)


def metric_value(metrics: Mapping[str, Any], key: str) -> Any:
    """``"ise.x"`` -> ``metrics["ise"]["x"]``."""
    if key == "settling_time":
        return settled_at(metrics)  # None: did not settle (or only at the very end)
    value: Any = metrics
    for part in key.split("."):
        value = value.get(part) if isinstance(value, Mapping) else None
    return value


def write_comparison(out: Path, summaries: Mapping[str, dict[str, Any]],
                     results: Mapping[str, RunResult], plots: bool = True,
                     figures_by: Any = None) -> list[Path]:
    """``comparison.md``, ``comparison.csv`` and overlay figures of one scenario's runs."""

    names = list(summaries)
    csv_path = out / "comparison.csv"
    with csv_path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["metric", *names])
        w.writerow(["passed", *(summaries[n]["passed"] for n in names)])
        for key, _ in COMPARE_ROWS:
            w.writerow([key, *(_csv(metric_value(summaries[n]["metrics"], key)) for n in names)])
    figures = _drawer(figures_by).plot_comparison(results, out) if plots else []
    first = summaries[names[0]]
    lines = [f"# {first['scenario']}: comparison of {', '.join(names)}", "",
             f"transport {first['transport']} · seed {first['run'].get('seed')} · same "
             "scenario file, each controller with its stored (or the scenario's) gains", "",
             _row("metric", *names),
             "| --- |" + " --- |" * len(names),
             _row("verdict", *("pass" if summaries[n]["passed"] else "**FAIL**"
                               for n in names))]
    for key, label in COMPARE_ROWS:
        vals = [metric_value(summaries[n]["metrics"], key) for n in names]
        nums = [v for v in vals if isinstance(v, int | float)]
        best = min(nums) if nums else None
        missing = NOT_SETTLED if key == "settling_time" else "—"
        cells = [("**" + _fmt(v) + "**") if v is not None and v == best and len(nums) > 1
                 else (missing if v is None else _fmt(v)) for v in vals]
        lines.append(_row(label, *cells))
    lines += ["", "Bold: the lowest value of a row. Per-controller folders hold each run's "
              "report, metrics and figures.", ""]
    lines += _compare_events(summaries, names)
    for n in names:
        lines.append(f"* [{n}]({controller_folder(n)}/report.md)")
    lines.append("")
    for f in figures:
        lines += [f"![{f.stem}]({f.name})", ""]
    md = out / "comparison.md"
    md.write_text("\n".join(lines) + "\n")
    return [csv_path, md, *figures]


_EVENT_ROWS = (("peak_error", "peak error [m]"), ("peak_at", "peak at [s]"),
               ("recovery_time", "recovery [s]"), ("rms_error", "RMS error [m]"))


def _compare_events(summaries: Mapping[str, dict[str, Any]], names: list[str]) -> list[str]:
    """One table per scenario event (the same events for every run): each controller's
    peak error, its time, recovery and RMS in that event's window (bold: the lowest)."""
    runs = [summaries[n]["metrics"].get("events") or [] for n in names]
    if not runs[0] or any(len(r) != len(runs[0]) for r in runs):
        return []
    lines = _events_heading(summaries[names[0]]["metrics"])
    for i, ev in enumerate(runs[0]):
        lines += [f"### t = {_fmt(ev['t'])} s: {ev['label']} (to {_fmt(ev['until'])} s)", "",
                  _row("", *names), "| --- |" + " --- |" * len(names)]
        for key, label in _EVENT_ROWS:
            vals = [r[i][key] for r in runs]
            nums = [v for v in vals if isinstance(v, int | float)]
            best = min(nums) if len(nums) > 1 and key != "peak_at" else None
            cells = [(NOT_RECOVERED if key == "recovery_time" else "—") if v is None
                     else f"**{_fmt(v)}**" if v == best else _fmt(v) for v in vals]
            lines.append(_row(label, *cells))
        lines.append("")
    return lines


def _csv(v: Any) -> Any:
    return "" if v is None else (repr(v) if isinstance(v, float) else v)
