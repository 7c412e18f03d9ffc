"""Reports as a user reads them: markdown tables that render, units on metric rows, settling.

`fomav scenario run --in-process --controller foritsm,pid` writes real run folders; the
tables of ``report.md`` and ``comparison.md`` are parsed as a markdown renderer splits
them (on unescaped ``|``), so a cell such as ``max |σ| after 1 s`` that split its row
fails here.
"""

from __future__ import annotations

import copy
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from support import ROOT, SHORT

from fomav.scenario.report import NOT_SETTLED, format_table, settling_text
from fomav.scenario.runs import report_markdown, write_comparison

CELL_SPLIT = re.compile(r"(?<!\\)\|")


def tables(md: str) -> list[list[list[str]]]:
    """Every markdown table: rows of cells, split where a renderer splits them."""
    out: list[list[list[str]]] = []
    previous = False
    for line in md.splitlines():
        is_row = line.startswith("|")
        if is_row:
            cells = [c.strip().replace("\\|", "|") for c in CELL_SPLIT.split(line)[1:-1]]
            if not previous:
                out.append([])
            out[-1].append(cells)
        previous = is_row
    return out


def assert_rectangular(md: str) -> list[list[list[str]]]:
    found = tables(md)
    assert found, md
    for table in found:
        widths = {len(row) for row in table}
        assert widths == {len(table[0])}, table
    return found


@pytest.fixture(scope="module")
def comparison(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("reports")
    scenario = tmp / "short.yaml"
    scenario.write_text(SHORT)
    out = tmp / "run"
    p = subprocess.run([sys.executable, "-m", "fomav", "scenario", "run", str(scenario),
                        "--in-process", "--controller", "foritsm,pid", "--no-plots",
                        "--no-progress", "--out", str(out)],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    return out


def test_comparison_table_renders_with_units(comparison: Path) -> None:
    (table,) = assert_rectangular((comparison / "comparison.md").read_text())
    assert table[0] == ["metric", "foritsm", "pid"]
    labels = [row[0] for row in table[2:]]
    assert "max |σ| after 1 s [m/s², rad/s²]" in labels
    assert "ISE x [m² s]" in labels and "RMS ψ [rad]" in labels
    for label in labels[1:]:  # every metric row but the verdict names its unit
        assert re.search(r"\[[^\]]+\]$", label), label
    sigma = table[2 + labels.index("max |σ| after 1 s [m/s², rad/s²]")]
    assert sigma[2] == "—"  # PID has no σ


def test_run_report_tables_render_with_units(comparison: Path) -> None:
    md = (comparison / "foritsm" / "report.md").read_text()
    criteria, metrics = assert_rectangular(md)
    assert criteria[0] == ["criterion", "value", "limit", "result"]
    assert metrics[0] == ["axis", "unit u", "ISE [u² s]", "IAE [u s]", "ITAE [u s²]",
                          "RMS [u]", "max [u]"]
    assert [row[1] for row in metrics[2:]] == ["m", "m", "m", "rad", "rad", "rad"]
    assert "m/s², rad/s²" in md


def test_settling_in_the_last_second_says_did_not_settle(comparison: Path) -> None:
    # 0.9 m off at the start of a 1.5 s flight: inside the 5 cm band only near the end
    m = json.loads((comparison / "foritsm" / "metrics.json").read_text())["metrics"]
    assert m["settling_time"] is not None and m["duration_flown"] - m["settling_time"] < 1.0
    assert f"settling (0.05 m band) {NOT_SETTLED}" in (
        comparison / "foritsm" / "report.md").read_text()
    (table,) = tables((comparison / "comparison.md").read_text())
    row = next(r for r in table if r[0] == "settling time [s]")
    assert row[1:] == [NOT_SETTLED, NOT_SETTLED]


def test_settling_at_the_very_end_is_not_settling(comparison: Path, tmp_path: Path) -> None:
    doc = json.loads((comparison / "foritsm" / "metrics.json").read_text())
    late, early, never = (copy.deepcopy(doc) for _ in range(3))
    for d, t in ((late, 19.97), (early, 4.0), (never, None)):
        d["metrics"]["settling_time"], d["metrics"]["duration_flown"] = t, 20.0
    assert settling_text(late["metrics"]) == settling_text(never["metrics"]) == NOT_SETTLED
    assert settling_text(early["metrics"]) == "4 s"
    assert NOT_SETTLED in report_markdown(late, [], tmp_path)
    assert "settling (0.05 m band) 4 s" in report_markdown(early, [], tmp_path)
    assert "settling time (0.05 m band) did not settle" in format_table(late)
    write_comparison(tmp_path, {"late": late, "early": early, "never": never}, {},
                     plots=False)
    (table,) = tables((tmp_path / "comparison.md").read_text())
    row = next(r for r in table if r[0] == "settling time [s]")
    assert row[1:] == [NOT_SETTLED, "4", NOT_SETTLED]  # one number: nothing to be bold against


def test_cells_with_pipes_are_escaped(comparison: Path, tmp_path: Path) -> None:
    doc = json.loads((comparison / "foritsm" / "metrics.json").read_text())
    doc["criteria"][0]["name"] = "a|b"  # a user-visible name with a pipe
    (criteria, _) = assert_rectangular(report_markdown(doc, [], tmp_path))
    assert criteria[2][0] == "a|b"


def test_text_table_has_units(comparison: Path) -> None:
    doc = json.loads((comparison / "foritsm" / "metrics.json").read_text())
    text = format_table(doc)
    assert "ISE [u² s]" in text and "RMS [u]" in text
    assert re.search(r"^φ\s+rad\s", text, re.M) and re.search(r"^x\s+m\s", text, re.M)


def test_comparison_links_reach_each_controllers_report(tmp_path: Path) -> None:
    scenario = tmp_path / "short.yaml"
    scenario.write_text(SHORT)
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "fomav", "scenario", "run", str(scenario),
                        "--in-process", "--controller", "pid,fomav.control.pid:CascadedPid",
                        "--no-plots", "--no-progress", "--out", str(out)],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    links = re.findall(r"\]\(([^)]+/report\.md)\)", (out / "comparison.md").read_text())
    assert len(links) == 2 and all((out / link).exists() for link in links), links
