"""`fomav results --transport sitl`, `fomav tune --restarts`: statistics, real flights, bad input.

The statistics on known inputs (a verdict each way, undecided, the sign-test edge,
coverage on synthetic samples); the command through the real lockstep pair, twice,
on a 1 s horizon (2 cores: 4 flights a run); bad input; tune with two restarts.
"""

from __future__ import annotations

import csv
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from fomav import stats
from fomav.scenario import verdicts

ROOT = Path(__file__).resolve().parents[1]


def fomav(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fomav", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def one_line_error(p: subprocess.CompletedProcess, needle: str) -> None:
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1 and needle in lines[0], p.stderr
    assert "Traceback" not in p.stderr


# --- statistics on known inputs ---------------------------------------------------------

def test_interval_ranks_and_coverage():
    assert [stats.rank_k(n) for n in (3, 5, 6, 10, 20)] == [None, None, 1, 2, 6]
    assert stats.coverage(20) == pytest.approx(0.958611, abs=1e-6)
    e = stats.median_ci([float(v) for v in range(1, 21)])
    assert (e.median, e.lo, e.hi, e.n) == (10.5, 6.0, 15.0, 20)
    small = stats.median_ci([1.0, 2.0, 3.0])
    assert small.median == 2.0 and (small.lo, small.hi) == (-math.inf, math.inf)


def test_verdict_each_way_and_undecided():
    below = stats.median_ci(list(np.linspace(0.5, 0.9, 20)))
    above = stats.median_ci(list(np.linspace(1.1, 1.5, 20)))
    ties = stats.median_ci([1.0] * 20)
    mixed = stats.median_ci(list(np.linspace(0.5, 1.5, 20)))
    assert stats.verdict(below) == stats.HOLDS
    assert stats.verdict(above) == stats.DOES_NOT_HOLD
    assert stats.verdict(ties) == stats.DOES_NOT_HOLD  # equal is not lower
    assert stats.verdict(mixed) == stats.UNDECIDED
    assert stats.verdict(stats.median_ci([0.1, 0.2, 0.3])) == stats.UNDECIDED  # too few seeds


def test_verdict_is_a_sign_test_at_its_edge():
    """20 seeds: FORITSM lower on 15 holds, on 14 it cannot be told (x_(15) is the bound)."""
    for lower, expected in ((15, stats.HOLDS), (14, stats.UNDECIDED)):
        ratios = [0.5] * lower + [2.0] * (20 - lower)
        assert stats.verdict(stats.median_ci(ratios)) == expected
    # the other side mirrors it: higher on 15 does not hold, on 14 it cannot be told
    assert stats.verdict(stats.median_ci([0.5] * 5 + [2.0] * 15)) == stats.DOES_NOT_HOLD
    assert stats.verdict(stats.median_ci([0.5] * 6 + [2.0] * 14)) == stats.UNDECIDED
    assert stats.verdict(stats.median_ci([0.5] * 5 + [1.0] * 15)) == stats.DOES_NOT_HOLD


def test_paired_ratios_lost_and_unordered_pairs():
    inf = math.inf
    assert stats.paired_ratios([inf, 1.0, inf, 0.0, 2.0, math.nan],
                               [1.0, inf, inf, 0.0, 0.0, 1.0]) == [inf, 0.0, inf]
    assert stats.all_of([stats.HOLDS, stats.HOLDS]) == stats.HOLDS
    assert stats.all_of([stats.HOLDS, stats.UNDECIDED]) == stats.UNDECIDED
    assert stats.all_of([stats.UNDECIDED, stats.DOES_NOT_HOLD]) == stats.DOES_NOT_HOLD


@pytest.mark.parametrize("n", [6, 20])
def test_interval_covers_the_median_as_stated(n):
    """Lognormal (continuous) and Poisson (ties) samples: coverage at least the nominal 95 %."""
    rng = np.random.default_rng(2024)
    reps = 3000
    for draw, true in ((lambda: rng.lognormal(0.0, 0.7, n), 1.0),
                       (lambda: rng.poisson(3.0, n).astype(float), 3.0)):
        hits = 0
        for _ in range(reps):
            e = stats.median_ci(list(draw()))
            hits += e.lo <= true <= e.hi
        # binomial standard error of the estimate ~0.004: 3 of them below 95 % fails
        assert hits / reps >= stats.LEVEL - 0.012, (n, hits / reps)


# --- robustness over restarts (the real evaluation on constructed rows) ------------------

def _rows(values: dict[tuple[str, str], list[float]]) -> list[dict]:
    rows = []
    for (ctrl, label), xs in values.items():
        for seed, x in enumerate(xs):
            m = {"ise": dict.fromkeys(verdicts.AXES, x), "iadu_torque": x, "iadu_thrust": x,
                 "position_rms": x, "position_max": x, "settling_time": x,
                 "attitude_max_after_1s": x, "diverged": False}
            rows.append({"index": len(rows), "seed": seed, "error": None, "metrics": m,
                         "point": {"scenario": "paper-nominal", "controller": ctrl,
                                   "gains": label}})
    return rows


def test_robust_and_depends_on_tuning(tmp_path):
    from fomav.control import GAINS_DIR

    stored = yaml.safe_load((GAINS_DIR / "pid.yaml").read_text())
    other = dict(stored, MC_ROLL_P=stored["MC_ROLL_P"] * 2)
    (tmp_path / "pid-r1.yaml").write_text(yaml.safe_dump(other))
    restarts = {"pid": [verdicts.GainSet("r0", GAINS_DIR / "pid.yaml"),
                        verdicts.GainSet("r1", tmp_path / "pid-r1.yaml")]}
    p = verdicts.plan(["paper-nominal"], ["foritsm", "pid"], 8, 1.0, restarts)
    assert p.alias[("pid", "r0")] == verdicts.STORED  # the same gains are flown once
    assert len(p.instances) == 3 * 8 and {i.seed for i in p.instances} == set(range(8))
    fo = [1.0 + 0.01 * k for k in range(8)]
    good = [2.0] * 8
    out = verdicts.evaluate(p, _rows({("foritsm", "stored"): fo, ("pid", "stored"): good,
                                      ("pid", "r1"): good}))
    c = out.comparisons[("paper-nominal", "pid", "position_rms")]
    assert (c.verdict, c.robustness) == (stats.HOLDS, "robust")
    out = verdicts.evaluate(p, _rows({("foritsm", "stored"): fo, ("pid", "stored"): good,
                                      ("pid", "r1"): [0.5] * 8}))
    c = out.comparisons[("paper-nominal", "pid", "position_rms")]
    assert c.verdict == stats.HOLDS and c.under_restarts == [stats.HOLDS, stats.DOES_NOT_HOLD]
    assert c.robustness == "depends on tuning"


def test_default_names_are_the_papers():
    known = verdicts.known_scenarios()
    assert verdicts.parse_names(None, known, "--scenarios", verdicts.PAPER_SCENARIOS) == list(
        verdicts.PAPER_SCENARIOS) and len(known) > 3
    assert verdicts.parse_names("pid,foritsm,pid", verdicts.CONTROLLERS, "--c") == ["pid",
                                                                                    "foritsm"]


def test_sections_of_one_file_are_kept(tmp_path):
    from fomav.commands.results import write_section

    f = tmp_path / "r.md"
    write_section(f, "sitl", "## SITL one")
    write_section(f, "in-process", "# In process")
    write_section(f, "sitl", "## SITL two")
    text = f.read_text()
    assert text.index("# In process") < text.index("## SITL two") and "SITL one" not in text


# --- the command through the real pair ------------------------------------------------------

def _numbers(md: Path) -> str:
    """The section without its "Generated by" line (commit, date, wall time)."""
    return "\n".join(ln for ln in md.read_text().splitlines()
                     if not ln.startswith("Generated by"))


@pytest.mark.sitl
def test_sitl_results_twice_same_numbers(tmp_path):
    args = ("results", "--transport", "sitl", "--seeds", "2", "--scenarios", "paper-nominal",
            "--controllers", "foritsm,pid", "--duration", "1", "--jobs", "2")
    texts = []
    for run in ("a", "b"):
        out = tmp_path / f"{run}.md"
        p = fomav(*args, "--out", str(out), "--rows", str(tmp_path / f"{run}.csv"))
        assert p.returncode == 0, p.stderr
        assert re.search(r"4 flights through the SITL pair in \d+ s", p.stderr), p.stderr
        texts.append(_numbers(out))
    rows = list(csv.DictReader((tmp_path / "a.csv").open()))
    resent = [r for f in ("a.csv", "b.csv") for r in csv.DictReader((tmp_path / f).open())
              if r["repeated_frames"] != "0"]
    if texts[0] != texts[1] and resent:
        # a loaded machine: the simulator re-sent a frame and the FC fused its GPS fix twice
        # (docs/runner.md, "Reproducibility"); the numbers are only promised without re-sends
        pytest.xfail(f"re-sent sensor frames in {len(resent)} flights changed the numbers")
    assert texts[0] == texts[1]
    assert [(r["controller"], r["seed"], r["error"]) for r in rows] == [
        ("foritsm", "0", ""), ("foritsm", "1", ""), ("pid", "0", ""), ("pid", "1", "")]
    assert rows[0]["ise.x"] != rows[1]["ise.x"]  # another seed, other noise
    assert rows[0]["ise.x"] != rows[2]["ise.x"]  # another controller on the same noise
    md = texts[0]
    assert "| metric | FORITSM (n=2) | PID (n=2) | FORITSM / PID | verdict |" in md
    assert "every verdict is undecided" in md  # 2 seeds decide nothing:
    assert "*: **undecided**" in md and not re.search(r"\*: \*\*(holds|does not hold)", md)
    assert "| holds |" not in md and "| does not hold |" not in md
    assert "Every instance flew." in md


@pytest.mark.sitl
def test_sitl_results_on_a_dask_local_cluster(tmp_path):
    """The same flights on a Dask cluster give the local executor's numbers."""
    distributed = pytest.importorskip("distributed")
    args = ("results", "--transport", "sitl", "--seeds", "1", "--scenarios", "paper-nominal",
            "--controllers", "pid", "--duration", "0.5", "--no-progress")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        p = fomav(*args, "--scheduler", cluster.scheduler_address, "--out",
                  str(tmp_path / "d.md"), "--rows", str(tmp_path / "d.csv"))
    assert p.returncode == 0, p.stderr
    assert f"Dask scheduler {cluster.scheduler_address}" in p.stderr
    p = fomav(*args, "--jobs", "1", "--out", str(tmp_path / "l.md"), "--rows",
              str(tmp_path / "l.csv"))
    assert p.returncode == 0, p.stderr
    dask_rows, local_rows = (list(csv.DictReader((tmp_path / f).open()))
                             for f in ("d.csv", "l.csv"))
    for row in (*dask_rows, *local_rows):
        row.pop("wall_s")
    resent = [r for r in (*dask_rows, *local_rows) if r.pop("repeated_frames") != "0"]
    if dask_rows != local_rows and resent:  # as in test_sitl_results_twice_same_numbers
        pytest.xfail("a re-sent sensor frame changed the numbers")
    assert dask_rows == local_rows and len(dask_rows) == 1


@pytest.mark.sitl
@pytest.mark.parametrize("args,needle", [
    (("--scenarios", "paper-nominal,nosuch"), "--scenarios nosuch: unknown"),
    (("--controllers", "foritsm,lqr"), "--controllers lqr: unknown"),
    (("--seeds", "0"), "--seeds 0"),
    (("--duration", "-1"), "--duration -1"),
    (("--scheduler", "tcp://127.0.0.1:9"),  # nothing listens: refused at once, not retried
     "--scheduler tcp://127.0.0.1:9: cannot connect (connection refused"),
], ids=["scenario", "controller", "seeds", "duration", "scheduler"])
def test_bad_input_one_line_nothing_flown(tmp_path, args, needle):
    out = tmp_path / "r.md"
    p = fomav("results", "--transport", "sitl", "--seeds", "2", "--duration", "0.5",
              *args, "--out", str(out))
    one_line_error(p, needle)
    assert not out.exists()


@pytest.mark.sitl
def test_in_process_refuses_sitl_options(tmp_path):
    one_line_error(fomav("results", "--seeds", "3", "--out", str(tmp_path / "r.md")),
                   "--seeds: only with --transport sitl")


# --- tune --restarts --------------------------------------------------------------------

@pytest.mark.sitl
def test_tune_two_restarts_keeps_the_best(tmp_path):
    p = fomav("tune", "--controller", "pid", "--restarts", "2", "--per-coordinate", "1",
              "--horizon", "0.5", "--gains-dir", str(tmp_path))
    assert p.returncode == 0, p.stderr
    entry = json.loads((tmp_path / "restarts.json").read_text())["controllers"]["pid"]
    assert entry["coordinates"] == 14 and entry["budget"] == 14  # 1 flight per coordinate
    r0, r1 = entry["starts"]
    assert r0["start"] == "the stored gains" and r1["start"].startswith("a random point")
    assert r0["start_cost"] != r1["start_cost"]
    for r in (r0, r1):
        assert 1 <= r["flights"] <= 14 and r["final_cost"] <= r["start_cost"]
        assert f"pid r{r['restart']} " in p.stdout
    kept = min((r0, r1), key=lambda r: r["final_cost"])
    assert entry["kept"] == kept["restart"]
    stored = yaml.safe_load((tmp_path / "pid.yaml").read_text())
    assert stored == yaml.safe_load((tmp_path / kept["gains"]).read_text())
    assert "Best of 2 starts" in (tmp_path / "pid.yaml").read_text()


def test_random_starts_are_seeded():
    from fomav.control import controller_class
    from fomav.tuning import random_start, tuning_space

    params = tuning_space(controller_class("feng2014").tunable())
    a = random_start(params, 0, "feng2014", 1)
    assert np.array_equal(a, random_start(params, 0, "feng2014", 1))
    assert not np.array_equal(a, random_start(params, 0, "feng2014", 2))
    assert not np.array_equal(a, random_start(params, 1, "feng2014", 1))
    assert a.shape == (21,) and np.all((a >= 0) & (a <= 1))


@pytest.mark.sitl
def test_tune_bad_restarts():
    one_line_error(fomav("tune", "--restarts", "0"), "--restarts 0")


def test_a_random_start_is_one_that_flies():
    from fomav.control import apply_overrides, controller_class, default_gains
    from fomav.scenario.inprocess import run_in_process
    from fomav.scenario.metrics import compute_metrics
    from fomav.scenario.schema import load_scenario
    from fomav.tuning import decode, flying_start, random_starts, tuning_space

    scenario = load_scenario(ROOT / "scenarios/paper-nominal.yaml")
    u, draws = flying_start("feng2014", scenario, 0, 2)
    assert np.array_equal(u, flying_start("feng2014", scenario, 0, 2)[0])
    params = tuning_space(controller_class("feng2014").tunable())
    drawn = random_starts(params, 0, "feng2014", 2)
    earlier = [next(drawn) for _ in range(draws)]
    assert np.array_equal(earlier[-1], u)
    base = default_gains(controller_class("feng2014"))

    def lost(v):
        run = run_in_process(scenario, controller="feng2014",
                             gains=apply_overrides(base, decode(params, v)),
                             duration=scenario.duration)
        return compute_metrics(run).diverged

    assert draws > 1 and not lost(u) and all(lost(v) for v in earlier[:-1])


def test_a_restart_far_above_the_best_is_listed_but_not_flown(tmp_path):
    from fomav.scenario import verdict_table, verdicts

    costs = [0.106, 0.206, 13.1]  # the kept start, one within 2x, one that did not converge
    starts = [{"restart": i, "start": "x", "start_cost": 1.0, "final_cost": c, "flights": 1,
               "gains": f"pid-r{i}.yaml"} for i, c in enumerate(costs)]
    data = {"controllers": {"pid": {"coordinates": 14, "kept": 0, "starts": starts}}}
    (tmp_path / "restarts.json").write_text(json.dumps(data))
    sets = verdicts.load_restarts(tmp_path, ["pid"])["pid"]
    assert [g.label for g in sets] == ["r0", "r1"]
    rows = verdict_table.restarts_table(data, ["pid"])[2:]
    assert [r.rsplit("|", 2)[1].strip() for r in rows] == ["yes", "yes", "no (> 2x the best)"]
