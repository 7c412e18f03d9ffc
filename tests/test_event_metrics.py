"""Each disturbance, fault and event of a scenario gets its own window of metrics and a
labelled line in every time figure: payload-drop's score was the start-up's fall, and
nothing said what happened after the release."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fomav.log.plot import log_events
from fomav.log.reader import open_log
from fomav.plotting import new_figure
from fomav.scenario.events import mark_events, scenario_events
from fomav.scenario.inprocess import run_in_process
from fomav.scenario.metrics import compute_metrics, event_metrics
from fomav.scenario.report import format_table, summarize
from fomav.scenario.runs import report_markdown
from fomav.scenario.schema import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"


def test_events_of_the_scenario_files():
    ev = {name: scenario_events(load_scenario(SCEN / f"{name}.yaml")) for name in
          ("payload-drop", "gps-loss-5s", "wind-dryden-gusts", "paper-nominal",
           "paper-increasing-amplitude", "link-loss-latency-realtime")}
    assert ev["payload-drop"] == [{"t": 10.0, "label": "release"}]
    assert ev["gps-loss-5s"] == [{"t": 10.0, "label": "GPS lost"},
                                 {"t": 15.0, "label": "GPS lost ends"}]
    assert [e["label"] for e in ev["wind-dryden-gusts"]] == [
        "turbulence", "gust N", "gust N ends", "bump E", "bump E ends"]
    assert ev["paper-nominal"] == []
    # the paper's stepped amplitudes: one change per time, grouped by type
    assert ev["paper-increasing-amplitude"][0] == {"t": 0.0,
                                                   "label": "sinusoids x, y, z, phi, theta, psi"}
    assert ev["paper-increasing-amplitude"][1]["label"] == "sinusoids y"
    assert [e["t"] for e in ev["link-loss-latency-realtime"]] == [0.0, 5.0, 10.0]


def test_event_window_peak_recovery_rms():
    t = np.arange(0.0, 10.0, 0.01)
    err = np.where((t >= 4.0) & (t < 5.0), 0.2, 0.01)
    events = [{"t": 2.0, "label": "a"}, {"t": 4.0, "label": "b"}, {"t": 8.0, "label": "c"}]
    a, b, c = event_metrics(t, err, events, 10.0, band=0.05)
    assert a["until"] == 4.0 and a["peak_error"] == pytest.approx(0.01)
    assert a["recovery_time"] == 0.0
    assert b["peak_error"] == 0.2 and b["peak_at"] == pytest.approx(4.0)
    assert b["recovery_time"] == pytest.approx(1.0)
    assert b["rms_error"] == pytest.approx(np.sqrt((0.2**2 * 100 + 0.01**2 * 300) / 400))
    assert c["until"] == 10.0
    never = event_metrics(t, np.where(t > 9.0, 1.0, 0.0), events[2:], 10.0)
    assert never[0]["recovery_time"] is None  # did not recover within its window
    assert event_metrics(t[:300], err[:300], events[1:], 3.0) == []  # never reached


def test_payload_drop_scores_the_release_in_its_own_window(tmp_path):
    sc = load_scenario(SCEN / "payload-drop.yaml")
    r = run_in_process(sc, controller="pid")
    assert r.meta["events"] == [{"t": 10.0, "label": "release"}]
    (ev,) = compute_metrics(r).events
    print(ev)
    assert ev["until"] == pytest.approx(20.0) and 10.0 < ev["peak_at"] < 12.0
    assert ev["peak_error"] > 0.03 and 0.0 < ev["recovery_time"] < 3.0
    summary = summarize(r, sc)
    text = format_table(summary)
    assert "t = 10 s release (to 20 s): peak" in text and "recovery 0.8" in text
    doc = {**summary, "seed": 0, "scenario_file": str(sc.source), "command_line": ["x"]}
    md = report_markdown(json.loads(json.dumps(doc)), [], tmp_path)
    assert "## After each event" in md and "| 10 | release | 20 |" in md


def test_a_comparison_has_each_events_window_per_controller(tmp_path):
    from fomav.scenario.runs import write_comparison

    sc = load_scenario(SCEN / "payload-drop.yaml")
    results = {n: run_in_process(sc, controller=n) for n in ("pid", "feng2014")}
    summaries = {n: json.loads(json.dumps(summarize(r, sc))) for n, r in results.items()}
    write_comparison(tmp_path, summaries, results, plots=False)
    md = (tmp_path / "comparison.md").read_text()
    assert "### t = 10 s: release (to 20 s)" in md
    row = next(x for x in md.splitlines() if x.startswith("| peak error [m] |"))
    peaks = [summaries[n]["metrics"]["events"][0]["peak_error"] for n in ("pid", "feng2014")]
    cells = [c.strip() for c in row.strip("|").split("|")][1:]
    assert len(cells) == 2 and cells[peaks.index(min(peaks))].startswith("**")


def test_every_time_figure_marks_the_events():
    fig = new_figure(8, 4)
    axs = [fig.add_subplot(2, 1, i + 1) for i in range(2)]
    mark_events(axs, [{"t": 10.0, "label": "release"}, {"t": 15.0, "label": "GPS lost ends"}])
    for ax in axs:
        assert sorted(ln.get_xdata()[0] for ln in ax.lines) == [10.0, 15.0]
    assert [t.get_text() for t in axs[0].texts] == ["release", "GPS lost ends"]
    assert len(axs[1].texts) == 0  # the label once, on the top axes


@pytest.mark.sitl
def test_a_flight_log_carries_its_events_to_log_plot(tmp_path):
    """Through the pair with a flight log: `fomav log plot` marks the scenario's events."""
    from fomav.cli import main as cli
    from fomav.scenario.sitl_runner import run_sitl

    log = tmp_path / "f.mcap"
    run_sitl(load_scenario(SCEN / "payload-drop.yaml"), controller="pid", duration=10.5,
             log=log)
    assert log_events(open_log(log)) == [{"t": 10.0, "label": "release"}]
    assert cli(["log", "plot", str(log), "--out", str(tmp_path / "plots")]) == 0
    assert (tmp_path / "plots" / "errors.png").stat().st_size > 10_000
