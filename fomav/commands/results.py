"""``fomav results --out docs/results.md``: the paper's comparison, measured here.

``--transport in-process`` (the default) flies FORITSM, Feng 2014 and PID with
their stored (tuned) gains on the paper's three scenarios in process, once each,
and writes the ISE and IADU tables beside the paper's Tables 2 and 3, with the
paper's claims checked one by one against the measured numbers (the verdicts
are computed, not written by hand).

``--transport sitl --seeds N`` flies every scenario x controller x seed through
the lockstep SITL pair (:mod:`fomav.scenario.verdicts`) and writes medians with
95 % intervals, the paired ratios and a three-word verdict per claim
(:mod:`fomav.scenario.verdict_table`).

Each transport writes its own section of ``--out`` (between marker comments)
and keeps the other's, so both live in one ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from fomav.errors import UserError
from fomav.scenario.schema import load_scenario
from mavshared.datafiles import TREE, data_dir

# an install from a wheel has no docs/ of its own to write into
DEFAULT_OUT = TREE / "docs" / "results.md" if (TREE / "docs").is_dir() else Path("results.md")
SCENARIOS = ("paper-nominal", "paper-increasing-amplitude", "paper-increasing-frequency")
CONTROLLERS = ("foritsm", "feng2014", "pid")
LABELS = {"foritsm": "FORITSM", "feng2014": "Feng 2014", "pid": "PID"}
PAPER_AXES = ("x", "y", "z", "psi", "theta", "phi")  # Table 2's row order
SYMBOL = {"x": "x", "y": "y", "z": "z", "psi": "ψ", "theta": "θ", "phi": "φ"}
# Labbadi et al. 2023, Table 2 (ISE, scenario 2) and Table 3 (IADU, scenario 2):
# proposed method (FORITSM) and the control of ref. 12 (Feng et al. 2014).
PAPER_ISE = {
    "x": (0.1824, 0.7673), "y": (0.002, 0.2617), "z": (0.2718, 0.4283),
    "psi": (0.1111, 0.2822), "theta": (0.0348, 0.0373), "phi": (0.0234, 0.0344),
}
PAPER_IADU = {"torque": (0.0954, 0.1033), "thrust": (6.3070, 7.476)}
DEFAULT_SEEDS = 20
# What regenerates the SITL section of docs/results.md (the Makefile's `verdicts`).
FULL_SITL_COMMAND = ("fomav results --transport sitl --seeds 20 --restarts tuning "
                     "--out docs/results.md")
SITL_ONLY = ("seeds", "scenarios", "controllers", "duration", "restarts", "jobs", "scheduler",
             "rows")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("results", help="fly the paper's comparison and write the tables")
    p.add_argument("--out", default=str(DEFAULT_OUT), metavar="FILE",
                   help="markdown file whose section to write (default docs/results.md in "
                        "a source tree, else results.md here)")
    p.add_argument("--transport", choices=("in-process", "sitl"), default="in-process",
                   help="one in-process run per scenario and controller (default), or "
                   "--seeds runs of each through the lockstep SITL pair")
    p.add_argument("--seeds", type=int, metavar="N", help="sitl: seeds per scenario and "
                   f"controller (default {DEFAULT_SEEDS})")
    p.add_argument("--scenarios", metavar="A,B", help="sitl: scenario names (default: the "
                   "paper's three)")
    p.add_argument("--controllers", metavar="A,B", help="sitl: foritsm, feng2014, pid "
                   "(default: all three)")
    p.add_argument("--duration", type=float, metavar="S", help="sitl: fly S simulated "
                   "seconds of each scenario instead of its duration")
    p.add_argument("--restarts", type=Path, metavar="DIR", help="sitl: also fly every "
                   "restart's gains from `fomav tune --restarts` (DIR/restarts.json) and say "
                   "which verdicts are robust to tuning")
    p.add_argument("--jobs", type=int, metavar="J", help="sitl: local worker processes "
                   "(default: every core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="sitl: fly on this Dask scheduler "
                   "(tcp://HOST:PORT) instead of local processes")
    p.add_argument("--rows", type=Path, metavar="CSV", help="sitl: also write one row per "
                   "flight (seed, error, every scored metric)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")
    p.set_defaults(func=cmd_results)


def fly_all(progress: bool) -> dict[str, dict[str, dict[str, Any]]]:
    """``{scenario: {controller: summary}}`` for the nine flights."""
    from fomav.scenario.inprocess import run_in_process
    from fomav.scenario.report import summarize

    out: dict[str, dict[str, dict[str, Any]]] = {}
    for name in SCENARIOS:
        scenario = load_scenario(data_dir("scenarios") / f"{name}.yaml")
        out[name] = {}
        for c in CONTROLLERS:
            result = run_in_process(scenario, controller=c, progress=progress)
            out[name][c] = summarize(result, scenario)
            m = out[name][c]["metrics"]
            print(f"{name} {c}: position RMS {m['position_rms']:.4g} m, "
                  f"{result.meta['real_time_factor']:.1f}x real time", file=sys.stderr)
    return out


def _f(v: float | None) -> str:
    return "—" if v is None else f"{v:.4g}"


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}" if b else "—"


def _comparison_table(first: str, rows: list[tuple[str, dict[str, float], tuple[float, float]]],
                      with_paper: bool, paper_ratio: bool) -> list[str]:
    """Each controller's value, FORITSM / Feng, and (``with_paper``) the paper's two values."""
    head = f"| {first} | " + " | ".join(LABELS[c] for c in CONTROLLERS) + " | FORITSM / Feng |"
    sep = "| --- " * (len(CONTROLLERS) + 2) + "|"
    if with_paper:
        head += " paper: proposed | paper: ref. 12 |" + (" paper ratio |" if paper_ratio else "")
        sep += " ---: | ---: |" + (" ---: |" if paper_ratio else "")
    lines = [head, sep]
    for label, v, (p, q) in rows:
        row = f"| {label} | " + " | ".join(_f(v[c]) for c in CONTROLLERS)
        row += f" | {_ratio(v['foritsm'], v['feng2014'])} |"
        if with_paper:
            row += f" {p:g} | {q:g} |" + (f" {_ratio(p, q)} |" if paper_ratio else "")
        lines.append(row)
    return lines


def ise_table(runs: dict[str, dict[str, Any]], with_paper: bool) -> list[str]:
    rows = [(SYMBOL[a], {c: runs[c]["metrics"]["ise"][a] for c in CONTROLLERS}, PAPER_ISE[a])
            for a in PAPER_AXES]
    return _comparison_table("axis", rows, with_paper, paper_ratio=True)


def iadu_table(runs: dict[str, dict[str, Any]], with_paper: bool) -> list[str]:
    rows = [(label, {c: runs[c]["metrics"][f"iadu_{key}"] for c in CONTROLLERS}, PAPER_IADU[key])
            for key, label in (("torque", "total torques (N m)"), ("thrust", "total thrust (N)"))]
    return _comparison_table("signal", rows, with_paper, paper_ratio=False)


def other_table(runs: dict[str, dict[str, Any]]) -> list[str]:
    lines = ["| | " + " | ".join(LABELS[c] for c in CONTROLLERS) + " |",
             "| --- " * (len(CONTROLLERS) + 1) + "|"]
    rows = (("position RMS (m)", "position_rms"), ("position max (m)", "position_max"),
            ("settling time, 0.05 m (s)", "settling_time"),
            ("attitude max after 1 s (rad)", "attitude_max_after_1s"),
            ("max abs(σ) after 1 s", "sigma_max_after_1s"))
    for label, key in rows:
        lines.append(f"| {label} | " + " | ".join(_f(runs[c]["metrics"][key])
                                                  for c in CONTROLLERS) + " |")
    lines.append("| vehicle lost | " + " | ".join(
        "yes" if runs[c]["metrics"]["diverged"] else "no" for c in CONTROLLERS) + " |")
    lines.append("| real-time factor | " + " | ".join(
        f"{runs[c]['run']['real_time_factor']:.1f}x" for c in CONTROLLERS) + " |")
    return lines


def _pos_ise(s: dict[str, Any]) -> float:
    return sum(s["metrics"]["ise"][a] for a in ("x", "y", "z"))


def _att_ise(s: dict[str, Any]) -> float:
    return sum(s["metrics"]["ise"][a] for a in ("phi", "theta", "psi"))


def claims(res: dict[str, dict[str, dict[str, Any]]]) -> list[str]:
    """The paper's claims with a computed verdict each."""
    s2, s3, s1 = (res["paper-increasing-amplitude"], res["paper-increasing-frequency"],
                  res["paper-nominal"])
    fo, fe = s2["foritsm"]["metrics"], s2["feng2014"]["metrics"]
    better = [a for a in PAPER_AXES if fo["ise"][a] < fe["ise"][a]]
    worse = [a for a in PAPER_AXES if a not in better]
    out = []

    def verdict(ok: bool) -> str:
        return "**holds here**" if ok else "**does not hold here**"

    out.append(
        f"* Table 2, *FORITSM has a lower ISE than Feng 2014 on every axis in scenario 2*: "
        f"{verdict(not worse)}. Lower on {', '.join(SYMBOL[a] for a in better) or 'none'}"
        + (f"; higher on {', '.join(SYMBOL[a] for a in worse)}." if worse else ".")
        + " The paper's ratios FORITSM/Feng are "
        + ", ".join(f"{SYMBOL[a]} {_ratio(*PAPER_ISE[a])}" for a in PAPER_AXES) + "; measured "
        + ", ".join(f"{SYMBOL[a]} {_ratio(fo['ise'][a], fe['ise'][a])}" for a in PAPER_AXES)
        + ".")
    for key, label in (("torque", "torques are"), ("thrust", "thrust is")):
        a, b = fo[f"iadu_{key}"], fe[f"iadu_{key}"]
        out.append(f"* Table 3, *FORITSM's {label} smoother (lower IADU) than Feng 2014's in "
                   f"scenario 2*: {verdict(a < b)} ({_f(a)} against {_f(b)}, ratio "
                   f"{_ratio(a, b)}; paper {_ratio(*PAPER_IADU[key])}).")
    a, b = _pos_ise(s3["foritsm"]), _pos_ise(s3["feng2014"])
    c, d = _att_ise(s3["foritsm"]), _att_ise(s3["feng2014"])
    out.append(f"* Section 5.4, *FORITSM outperforms Feng 2014 under increasing frequencies*: "
               f"position ISE (x+y+z) {_f(a)} against {_f(b)} ({verdict(a < b)} for position), "
               f"attitude ISE (φ+θ+ψ) {_f(c)} against {_f(d)} ({verdict(c < d)} for attitude).")
    n_fo, n_fe = s1["foritsm"]["metrics"], s1["feng2014"]["metrics"]
    change = n_fo["position_rms"] / n_fe["position_rms"] - 1.0
    out.append(f"* Section 5.2, *nominal: FORITSM tracks fast and precisely while Feng 2014 "
               f"overshoots*: {verdict(change <= -0.1)}: FORITSM's position RMS is "
               f"{_f(n_fo['position_rms'])} m against {_f(n_fe['position_rms'])} m "
               f"({100 * abs(change):.0f} % {'lower' if change < 0 else 'higher'}; we call "
               f"10 % or more a clear difference), settling {_f(n_fo['settling_time'])} s "
               f"against {_f(n_fe['settling_time'])} s, max error "
               f"{_f(n_fo['position_max'])} m against {_f(n_fe['position_max'])} m.")
    pid_wins = [n for n, r in res.items() if _pos_ise(r["pid"]) < _pos_ise(r["foritsm"])]
    out.append(f"* Not in the paper: the cascaded PID has a lower position ISE than FORITSM on "
               f"{len(pid_wins)} of 3 scenarios"
               + (f" ({', '.join(pid_wins)})." if pid_wins else "."))
    lost = [f"{c} on {n}" for n, r in res.items() for c in CONTROLLERS
            if r[c]["metrics"]["diverged"]]
    out.append("* Every controller keeps the vehicle flying on all three scenarios: "
               + (verdict(True) + "." if not lost else "**no**: lost " + ", ".join(lost) + "."))
    return out


def caveats(res: dict[str, dict[str, dict[str, Any]]],
            floor: dict[str, tuple[float, float]]) -> list[str]:
    """Measured facts that bound how far the comparison can be read."""
    from fomav.control import controller_class
    from fomav.tuning import tuning_space

    dims = {c: len(tuning_space(controller_class(c).tunable())) for c in CONTROLLERS}
    budgets = _budgets()
    t2, f2 = floor["paper-increasing-amplitude"]
    return [
        "* **Search per coordinate.** Every controller got the same optimiser and cost; "
        + ", ".join(f"{LABELS[c]} searched {dims[c]} coordinates"
                    + (f" with {budgets[c]} flights per start ({budgets[c] / dims[c]:.3g} per "
                       "coordinate)" if budgets[c] else "") for c in CONTROLLERS)
        + " (the tuning headers above give each cost reduction). `fomav tune "
        "--per-coordinate F` gives every controller the same flights per coordinate.",
        "* **IADU magnitudes.** Cancelling the scenario-2 disturbances alone needs torques "
        "and thrust that vary about as much as `J·D_φ,θ,ψ` and `m·D_z`: their IADU over "
        f"the run is {t2:.3g} N m and {f2:.3g} N (computed from the applied disturbance). "
        "The paper's Table 3 values (0.0954 N m, 6.307 N) are below that floor, so the paper "
        "must compute IADU on some other scale or signal; only the ratios compare.",
        "* **The verdicts move with the tuning.** With the first-pass gains (commit `b69de86`, "
        "one 160-flight pass each) FORITSM had the lower scenario-2 ISE on all six axes and "
        "the lower IADU of both thrust and torques (ratios 0.91 and 0.72); one more pass of "
        "the same optimiser for every controller flipped ψ and the torque IADU (above). "
        "Differences of tens of percent between FORITSM and Feng 2014 are within what "
        "tuning alone changes here.",
        "* **Tuning horizon.** Gains were tuned on the full nominal run (8π s) only; the "
        "disturbed runs test them unchanged, as the paper does (Remark 5).",
    ]


def disturbance_floor(scenario_name: str) -> tuple[float, float]:
    """IADU of ``J·D_att`` (summed over axes) and of ``m·D_z``: what rejection must vary."""
    import numpy as np

    from fomav.control.airframe import load_airframe
    from fomav.scenario.metrics import iadu
    from sim.disturbances import parse_disturbances

    s = load_scenario(data_dir("scenarios") / f"{scenario_name}.yaml")
    af = load_airframe(s.vehicle)
    t = np.arange(round(s.duration * s.rates.control)) / s.rates.control
    d = parse_disturbances(s.disturbances, str(s.source)).sample(t)
    torque = d[:, 3:] * np.array([af.Jxx, af.Jyy, af.Jzz])
    return iadu(torque), iadu(af.mass * d[:, 2])


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, cwd=TREE, timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _header(c: str) -> list[str]:
    """The tuning header of the stored gains of ``c``, without the comment marks."""
    from fomav.control import GAINS_DIR
    from fomav.tuning import TUNED_END

    head = []
    for ln in (GAINS_DIR / f"{c}.yaml").read_text().splitlines():
        if not ln.startswith("#") or ln == TUNED_END:
            break
        head.append(ln[2:])
    return head


def _budgets() -> dict[str, int | None]:
    """Flights per start of each stored gains file (``N of M flights`` in its header)."""
    import re

    out: dict[str, int | None] = {}
    for c in CONTROLLERS:
        m = re.search(r"\d+ of (\d+) flights", " ".join(_header(c)))
        out[c] = int(m.group(1)) if m else None
    return out


def _gains_headers() -> list[str]:
    return [f"* `{c}.yaml`: " + (" ".join(_header(c)) or "(no header)") for c in CONTROLLERS]


def render(res: dict[str, dict[str, dict[str, Any]]], wall: float) -> str:
    s2 = res["paper-increasing-amplitude"]
    lines = [
        "# Results: the paper's comparison, measured",
        "",
        f"Generated by `fomav results --out docs/results.md` (`make results`) at commit "
        f"`{_commit()}`, {time.strftime('%Y-%m-%d')}, in {wall:.0f} s. In-process loop "
        "(physics 1 kHz RK4, control 500 Hz, ideal sensors), the paper's three scenarios "
        "(`scenarios/paper-*.yaml`, choices in `docs/scenarios.md`), metrics as defined in "
        "`docs/metrics.md`. Gains: each controller tuned on the nominal scenario by the same "
        "optimiser and cost (`fomav tune`, `fomav/tuning.py`), used unchanged on the "
        "disturbed scenarios:",
        "",
        *_gains_headers(),
        "",
        "The paper's absolute numbers are not comparable with ours: its trajectory, initial "
        "state, duration, rotor model and gains are not given (the figures are lost), and "
        "our ISE integrates over the whole run including the initial transient from a 0.35 m "
        "error. Compare the **ratios** FORITSM / Feng 2014 instead. The paper compares with "
        "two further controllers (its refs. 48, 49) that are not implemented here; the PID "
        "column is our own baseline, not the paper's.",
        "",
        "One run per scenario and controller with ideal sensors: the section *Through the "
        "SITL pair* below flies the comparison over many seeds with noisy sensors and the "
        "estimator, and gives each claim a verdict with a 95 % interval (`make verdicts`: "
        f"`{FULL_SITL_COMMAND}`, after `fomav tune --restarts 3`).",
        "",
        "## What holds and what does not",
        "",
        *claims(res),
        "",
        "Read with these measured caveats:",
        "",
        *caveats(res, {n: disturbance_floor(n) for n in SCENARIOS}),
        "",
        "## Scenario 2, increasing amplitudes (eqs. 101-102): ISE beside Table 2",
        "",
        *ise_table(s2, with_paper=True),
        "",
        "## Scenario 2: IADU beside Table 3",
        "",
        *iadu_table(s2, with_paper=True),
        "",
    ]
    for name, title in (("paper-nominal", "Nominal"),
                        ("paper-increasing-frequency",
                         "Scenario 3, increasing frequencies (eqs. 103-104)")):
        lines += [f"## {title}: ISE", "", *ise_table(res[name], with_paper=False), "",
                  f"## {title}: IADU", "", *iadu_table(res[name], with_paper=False), ""]
    lines += ["## Other metrics", ""]
    for name in SCENARIOS:
        lines += [f"### {name}", "", *other_table(res[name]), ""]
    return "\n".join(lines)


def cmd_results(args: argparse.Namespace) -> int:
    if args.transport == "sitl":
        return cmd_results_sitl(args)
    for name in SITL_ONLY:
        if getattr(args, name) is not None:
            raise UserError(f"--{name}: only with --transport sitl")
    t0 = time.perf_counter()
    res = fly_all(progress=not args.no_progress)
    text = render(res, time.perf_counter() - t0)
    out = write_section(Path(args.out), "in-process", text)
    print(f"wrote {out}")
    return 0


# --- the SITL transport -------------------------------------------------------------

def _sitl_plan(args: argparse.Namespace) -> Any:
    """The flights the options ask for; every bad option is one line (nothing flown)."""
    from fomav.scenario import verdicts
    from fomav.scenario.sweep import check_executor

    seeds = DEFAULT_SEEDS if args.seeds is None else args.seeds
    check_executor(seeds, args.jobs, args.scheduler)
    scenarios = verdicts.parse_names(args.scenarios, verdicts.known_scenarios(), "--scenarios",
                                     verdicts.PAPER_SCENARIOS)
    controllers = verdicts.parse_names(args.controllers, verdicts.CONTROLLERS, "--controllers")
    restarts = (verdicts.load_restarts(args.restarts, controllers)
                if args.restarts is not None else None)
    p = verdicts.plan(scenarios, controllers, seeds, args.duration, restarts)
    verdicts.validate(p)
    return p


def cmd_results_sitl(args: argparse.Namespace) -> int:
    from fomav.scenario import verdicts
    from fomav.scenario.sweep import progress_bar

    p = _sitl_plan(args)
    t0 = time.perf_counter()
    bar = None

    def on_start(n: int) -> None:
        nonlocal bar
        bar = progress_bar(n, not args.no_progress)

    def on_row(row: dict[str, Any]) -> None:
        if bar is not None:
            bar.update(1)

    try:
        rows = verdicts.fly(p, args.jobs, args.scheduler, on_start, on_row)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    outcome = verdicts.evaluate(p, rows)
    text = render_sitl(outcome, args, wall)
    out = write_section(Path(args.out), "sitl", text)
    if args.rows is not None:
        write_rows(args.rows, rows)
    errors = outcome.errors()
    print(f"results: {len(rows)} flights through the SITL pair in {wall:.0f} s "
          f"({wall / max(len(rows), 1):.2f} s per flight, {_workers(args)}), "
          f"{len(errors)} could not fly; wrote {out}", file=sys.stderr)
    for r in errors[:5]:
        print(f"results: {r['point']}, seed {r['seed']}: {r['error']}", file=sys.stderr)
    return 0


def _workers(args: argparse.Namespace) -> str:
    if args.scheduler:
        return f"Dask scheduler {args.scheduler}"
    from fomav.scenario.sweep import local_cpus

    return f"{args.jobs or len(local_cpus())} local workers"


def sitl_command(args: argparse.Namespace) -> str:
    """The command line that regenerates the section (options that change numbers only)."""
    parts = ["fomav results --transport sitl", f"--seeds {args.seeds or DEFAULT_SEEDS}"]
    for opt in ("scenarios", "controllers", "duration", "restarts"):
        v = getattr(args, opt)
        if v is not None:
            parts.append(f"--{opt} {v:g}" if isinstance(v, float) else f"--{opt} {v}")
    return " ".join(parts + [f"--out {args.out}"])


def _machine() -> str:
    import os
    import platform

    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{platform.system()} {platform.machine()}, {os.cpu_count()} CPUs ({model}), "
            f"Python {platform.python_version()}")


def render_sitl(out: Any, args: argparse.Namespace, wall: float) -> str:
    """The SITL section: how it was made, the claims, the restarts, one table per scenario."""
    import json

    from fomav import stats
    from fomav.scenario import verdict_table as vt
    from fomav.scenario import verdicts

    p = out.plan
    n = len(p.instances)
    horizon = f"the first {p.duration:g} s of each scenario" if p.duration else \
        "each scenario's full duration"
    lines = [
        f"## Through the SITL pair: {p.seeds} seeds per scenario and controller",
        "",
        f"Generated by `{sitl_command(args)}` at commit `{_commit()}`, "
        f"{time.strftime('%Y-%m-%d')}: {n} flights in {wall:.0f} s ({wall / max(n, 1):.2f} s "
        f"per flight with {_workers(args)}; {_machine()}).",
        "",
        f"Each flight is the lockstep SITL pair (`fomav.scenario.sitl_runner.run_sitl`: noisy "
        f"sensors, the estimator, motor limits; no log) over {horizon}, with the stored gains "
        "unless a restart is named. Seed k is the scenario's seed + k for every controller: "
        "the same sensor noise and turbulence whichever controller flies. Cells give the "
        "median over the seeds and its 95 % interval `[lo, hi]`; comparisons the ratio "
        "FORITSM / other seed by seed (paired), its median and 95 % interval. The intervals "
        "are the distribution-free ones for a median (binomial order statistics, the "
        f"sign-test interval, `fomav/stats.py`): for {p.seeds} seeds "
        + (f"`[x_({stats.rank_k(p.seeds)}), x_({p.seeds + 1 - stats.rank_k(p.seeds)})]` of "
           f"the sorted values, coverage {100 * stats.coverage(p.seeds):.1f} % for any "
           "distribution" if stats.rank_k(p.seeds) else
           "unbounded: fewer than 6 seeds cannot bound a median at 95 %, so every verdict "
           "is undecided")
        + ". A percentile bootstrap was the alternative: on lognormal samples it covered "
        "the median 93-95 % of the time for 6-20 samples and 75 % for 3 (it bounds an "
        "interval that the data cannot). A lost vehicle counts as worse than any flight "
        "that stayed up (+∞ on every metric), a flight that never settles within 0.05 m "
        "as +∞ settling time; a pair where both are +∞ has no order and is left out "
        "(the ratio's n says so).",
        "",
        "Verdict, for a ratio whose paper side is below 1 (FORITSM lower): **holds** when "
        "the whole interval lies below 1, **does not hold** when it lies at or above 1, "
        "**undecided** otherwise. A claim over several metrics holds when each holds and "
        "does not hold when one does not.",
        "",
        "### The paper's claims",
        "",
        *vt.claim_lines(out),
        "",
    ]
    if args.restarts is not None:
        f = args.restarts / "restarts.json" if args.restarts.is_dir() else args.restarts
        data = json.loads(f.read_text())
        lines += [
            "### Robust to tuning?",
            "",
            f"`fomav tune --restarts` (`{f}`): {_restart_summary(data)} Every claim above "
            "was also scored with the final gains of every restart that counts as a tuning "
            f"(final cost within {verdicts.TUNED_FACTOR:g}x its controller's best: one that "
            "ends far above did not converge within the budget, and is listed but not flown), "
            "FORITSM's restart i against the other controller's restart j for every i and j: "
            "**robust** when each combination gives the verdict of the stored gains, "
            "**depends on tuning** otherwise.",
            "",
            *vt.restarts_table(data, p.controllers),
            "",
        ]
    for s in p.scenarios:
        lines += [f"### {s}", "", *vt.scenario_table(out, s), ""]
    lines += ["### Flights that could not be flown", "", *vt.error_lines(out), "",
              vt.repeated_line(out), ""]
    return "\n".join(lines)


def _restart_summary(data: dict[str, Any]) -> str:
    """What the restarts were, in one sentence per distinct setting."""
    said: dict[str, list[str]] = {}
    for c, e in data["controllers"].items():
        per = (f"{e['per_coordinate']} flights per searched coordinate and start"
               if e.get("per_coordinate") else f"{e['budget']} flights per start")
        k = e["restarts"] - 1
        spread = e.get("spread", 1.0)
        box = ("the tunable box" if spread >= 1.0 else
               f"the tunable box within {spread:g} of the stored gains (normalised)")
        text = (f"{e['restarts']} starts (the stored gains and {k} seeded random "
                f"point{'s' if k != 1 else ''} of {box} whose flight keeps the vehicle up, "
                f"seed {e['seed']}), {per}, on "
                f"{e['scenario']} over {e['horizon']:.4g} s")
        said.setdefault(text, []).append(c)
    if len(said) == 1:
        return f"per controller {next(iter(said))}; the best kept."
    return " ".join(f"{', '.join(cs)}: {t}." for t, cs in said.items()) + " The best kept."


def write_rows(path: Path, rows: list[dict[str, Any]]) -> None:
    """One CSV row per flight: cell, seed, error, wall time and every scored metric."""
    import csv

    from fomav.scenario.verdicts import METRICS, metric_value

    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scenario", "controller", "gains", "seed", "error", "lost", "wall_s",
                    "repeated_frames", *(k for k, _ in METRICS)])
        for r in rows:
            m = r["metrics"]
            w.writerow([r["point"]["scenario"], r["point"]["controller"], r["point"]["gains"],
                        r["seed"], r["error"] or "", bool(m and m.get("diverged")),
                        f"{r['wall']:.3f}", r.get("repeated_frames") or 0,
                        *(repr(metric_value(m, k)) if m else "" for k, _ in METRICS)])


# --- one file, a section per transport ------------------------------------------------

def _markers(key: str) -> tuple[str, str]:
    return (f"<!-- fomav results --transport {key}: begin -->",
            f"<!-- fomav results --transport {key}: end -->")


SECTION_ORDER = ("in-process", "sitl")


def write_section(path: Path, key: str, text: str) -> Path:
    """Put ``text`` in ``path`` as section ``key``; the other sections are kept as they are.

    A file without markers (an old one, or none) keeps nothing but the new section.
    """
    old = path.read_text() if path.exists() else ""
    parts = {}
    for k in SECTION_ORDER:
        begin, end = _markers(k)
        if begin in old and end in old:
            parts[k] = old[old.index(begin) + len(begin):old.index(end)].strip("\n")
    parts[key] = text.strip("\n")
    body = []
    for k in SECTION_ORDER:
        if k in parts:
            begin, end = _markers(k)
            body += [begin, parts[k], end, ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(body))
    return path
