"""The SITL section of ``docs/results.md``: the paper's claims with three-word verdicts, tables.

Rendered from an :class:`fomav.scenario.verdicts.Outcome`; every number comes
from the flights (nothing here is written by hand but the paper's claims).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from fomav import stats
from fomav.scenario.verdicts import AXES, METRICS, SYMBOL, TUNED_FACTOR, Outcome, counts_as_tuning

LABELS = {"foritsm": "FORITSM", "feng2014": "Feng 2014", "pid": "PID"}
METRIC_LABEL = dict(METRICS)
S1, S2, S3 = "paper-nominal", "paper-increasing-amplitude", "paper-increasing-frequency"


@dataclass(frozen=True)
class Claim:
    """One claim of the paper: FORITSM lower than Feng 2014 on every metric listed."""

    where: str
    text: str
    scenario: str
    metrics: tuple[str, ...]
    note: str = ""


CLAIMS = (
    Claim("Table 2", "FORITSM has a lower ISE than Feng 2014 on every axis in scenario 2", S2,
          tuple(f"ise.{a}" for a in AXES)),
    Claim("Table 3", "FORITSM's torques are smoother (lower IADU) than Feng 2014's in "
          "scenario 2", S2, ("iadu_torque",)),
    Claim("Table 3", "FORITSM's thrust is smoother (lower IADU) than Feng 2014's in "
          "scenario 2", S2, ("iadu_thrust",)),
    Claim("Section 5.2", "nominal: FORITSM tracks precisely (lower position RMS than "
          "Feng 2014)", S1, ("position_rms",)),
    Claim("Section 5.2", "nominal: FORITSM tracks fast (settles sooner than Feng 2014)", S1,
          ("settling_time",)),
    Claim("Section 5.2", "nominal: Feng 2014 overshoots (FORITSM has the lower position max)",
          S1, ("position_max",),
          "our position max includes the 0.35 m initial error, which often dominates it"),
    Claim("Section 5.3", "increasing amplitudes: Feng 2014 oscillates more (FORITSM has the "
          "lower position RMS and attitude max)", S2, ("position_rms", "attitude_max_after_1s")),
    Claim("Section 5.4", "increasing frequencies: FORITSM outperforms Feng 2014 in position "
          "(ISE x+y+z)", S3, ("ise.position",)),
    Claim("Section 5.4", "increasing frequencies: FORITSM outperforms Feng 2014 in attitude "
          "(ISE φ+θ+ψ)", S3, ("ise.attitude",)),
    Claim("Section 5.4", "increasing frequencies: FORITSM converges faster (settles sooner "
          "than Feng 2014)", S3, ("settling_time",)),
)


# --- formatting ------------------------------------------------------------------------

def num(v: float, digits: int = 4) -> str:
    if math.isnan(v):
        return "—"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    return f"{v:.{digits}g}"


def estimate(e: stats.Estimate, digits: int = 4) -> str:
    """``median [lo, hi]``."""
    if e.n == 0:
        return "—"
    return f"{num(e.median, digits)} [{num(e.lo, 3)}, {num(e.hi, 3)}]"


def bold(v: str) -> str:
    return f"**{v}**"


# --- claims ----------------------------------------------------------------------------

def claim_verdict(out: Outcome, claim: Claim, other: str = "feng2014") -> tuple[str, str | None]:
    """The claim's verdict with the stored gains, and its robustness under the restarts."""
    comps = [out.comparisons[(claim.scenario, other, k)] for k in claim.metrics]
    v = stats.all_of([c.verdict for c in comps])
    if not comps[0].under_restarts:
        return v, None
    combos = zip(*(c.under_restarts for c in comps), strict=True)
    per_combo = [stats.all_of(list(vs)) for vs in combos]
    same = sum(1 for x in per_combo if x == v)
    if same == len(per_combo):
        return v, "robust"
    return v, f"depends on tuning: {v} under {same} of {len(per_combo)} restart combinations"


def _ratios(out: Outcome, scenario: str, other: str, keys: Sequence[str]) -> str:
    parts = []
    for k in keys:
        c = out.comparisons[(scenario, other, k)]
        label = SYMBOL[k[4:]] if k.startswith("ise.") and k[4:] in SYMBOL else METRIC_LABEL[k]
        parts.append(f"{label} {estimate(c.ratio, 3)} {c.verdict}")
    return "; ".join(parts)


def claim_lines(out: Outcome) -> list[str]:
    p = out.plan
    lines = []
    if "foritsm" in p.controllers and "feng2014" in p.controllers:
        for claim in CLAIMS:
            if claim.scenario not in p.scenarios:
                continue
            v, robust = claim_verdict(out, claim)
            tail = f" ({robust})" if robust else ""
            note = f" ({claim.note})" if claim.note else ""
            lines.append(f"* {claim.where}, *{claim.text}*: {bold(v)}{tail}. FORITSM / Feng "
                         f"2014 median [95 % interval]: "
                         f"{_ratios(out, claim.scenario, 'feng2014', claim.metrics)}{note}.")
    if "foritsm" in p.controllers and "pid" in p.controllers:
        for s in p.scenarios:
            for key, what in (("ise.position", "position"), ("ise.attitude", "attitude")):
                claim = Claim("", "", s, (key,))
                v, robust = claim_verdict(out, claim, "pid")
                tail = f" ({robust})" if robust else ""
                lines.append(f"* Not in the paper, *FORITSM has a lower {what} ISE than the "
                             f"cascaded PID in {s}*: {bold(v)}{tail}: FORITSM / PID "
                             f"{estimate(out.comparisons[(s, 'pid', key)].ratio, 3)}.")
    lost = [f"{LABELS[c]} in {out.lost(s, c)} of {len(out.cell(s, c))} flights of {s}"
            for s in p.scenarios for c in p.controllers if out.lost(s, c)]
    lines.append("* Every controller keeps the vehicle flying on every seed: "
                 + (bold("yes") + "." if not lost else bold("no") + ": lost " + ", ".join(lost)
                    + "."))
    return lines


# --- tables ----------------------------------------------------------------------------

def scenario_table(out: Outcome, scenario: str) -> list[str]:
    """Per metric: each controller's median [interval], FORITSM's paired ratios and verdicts."""
    p = out.plan
    others = [c for c in p.controllers if c != "foritsm"] if "foritsm" in p.controllers else []
    head = ["metric", *(f"{LABELS[c]} (n={len(out.cell(scenario, c))})" for c in p.controllers)]
    for o in others:
        head += [f"FORITSM / {LABELS[o]}", "verdict"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    from fomav.scenario.verdicts import cell_estimate

    for key, label in METRICS:
        row = [label, *(estimate(cell_estimate(out.cell(scenario, c), key))
                        for c in p.controllers)]
        for o in others:
            comp = out.comparisons[(scenario, o, key)]
            n_pairs = min(len(out.cell(scenario, "foritsm")), len(out.cell(scenario, o)))
            extra = f" (n={comp.ratio.n})" if comp.ratio.n < n_pairs else ""
            robust = f", {comp.robustness}" if comp.robustness else ""
            row += [estimate(comp.ratio, 3) + extra, comp.verdict + robust]
        lines.append("| " + " | ".join(row) + " |")
    lost = [f"{LABELS[c]} {out.lost(scenario, c)}" for c in p.controllers]
    lines += ["", f"Vehicles lost (of the flights above): {', '.join(lost)}."]
    return lines


def restarts_table(restarts: Mapping[str, Any], controllers: Sequence[str]) -> list[str]:
    """Every restart of ``fomav tune --restarts``: where it started, its final cost."""
    lines = ["| controller | coordinates | restart | started from | start cost | final cost "
             "| flights | kept | a tuning |", "|" + " --- |" * 9]
    for c in controllers:
        entry = restarts["controllers"].get(c)
        if entry is None:
            continue
        for r in entry["starts"]:
            tuned = ("yes" if counts_as_tuning(r, entry["starts"])
                     else f"no (> {TUNED_FACTOR:g}x the best)")
            lines.append(f"| {LABELS.get(c, c)} | {entry['coordinates']} | r{r['restart']} | "
                         f"{r['start']} | {num(r['start_cost'], 5)} | "
                         f"{num(r['final_cost'], 5)} | {r['flights']} | "
                         f"{'yes' if r['restart'] == entry['kept'] else ''} | "
                         f"{tuned} |")
    return lines


def error_lines(out: Outcome) -> list[str]:
    errs = out.errors()
    if not errs:
        return ["Every instance flew."]
    return [f"* {r['point']['scenario']}, {r['point']['controller']} ({r['point']['gains']} "
            f"gains), seed {r['seed']}: {r['error']}" for r in errs]


def repeated_line(out: Outcome) -> str:
    """How many flights saw a sensor frame twice (the simulator re-sent it: a slow answer)."""
    hit = [r for r in out.rows if r.get("repeated_frames")]
    if not hit:
        return "No flight saw a re-sent sensor frame."
    return (f"{len(hit)} of {len(out.rows)} flights saw re-sent sensor frames (the FC answered "
            "later than the simulator's re-send timeout); the FC takes a re-sent step's "
            "frames once, so they fly as the others (docs/runner.md, \"Reproducibility\").")
