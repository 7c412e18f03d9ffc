"""The paper's comparison over seeds through the SITL pair: medians, intervals, verdicts.

Behind ``fomav results --transport sitl``. Every scenario x controller x gains x
seed is one sweep instance (:mod:`fomav.scenario.sweep`: the lockstep pair with
noisy sensors, the estimator and the motor limits; no log, no figures), flown on
local cores or a Dask cluster. Seed ``k`` is the scenario's ``seed + k`` for
every controller, so the sensor noise and turbulence of seed ``k`` are the same
draws whichever controller flies (the simulator draws them from the seed alone).

The statistics (:mod:`fomav.stats`): per cell the median over seeds and its
distribution-free 95 % interval; per comparison ``FORITSM / other`` the ratio
seed by seed (paired), its median and interval, and the verdict. A lost vehicle
scores ``+inf`` on every metric and a flight that never settles ``+inf``
settling time (worse than any finite value; the interval uses only the order).

Gains: each controller's stored gains (label ``stored``) and, given the restarts
file that ``fomav tune --restarts`` writes, every restart's final gains (``r0``,
``r1``, ...; a restart whose gains equal the stored ones is flown once). A verdict
is **robust** when every combination of FORITSM's and the other controller's
restart gains gives the same verdict, else it **depends on tuning**.
"""

from __future__ import annotations

import itertools
import json
import math
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fomav import stats
from fomav.errors import UserError
from fomav.scenario.sweep import Instance, instance_tree, make_instance
from mavshared.datafiles import data_dir

SCENARIO_DIR = data_dir("scenarios")
PAPER_SCENARIOS = ("paper-nominal", "paper-increasing-amplitude", "paper-increasing-frequency")
CONTROLLERS = ("foritsm", "feng2014", "pid")
STORED = "stored"
AXES = ("x", "y", "z", "psi", "theta", "phi")  # Table 2's row order
SYMBOL = {"x": "x", "y": "y", "z": "z", "psi": "ψ", "theta": "θ", "phi": "φ"}

# (key, label): every metric scored, lower is better for each.
METRICS: tuple[tuple[str, str], ...] = (
    *((f"ise.{a}", f"ISE {SYMBOL[a]}") for a in AXES),
    ("ise.position", "ISE x+y+z"),
    ("ise.attitude", "ISE φ+θ+ψ"),
    ("iadu_torque", "IADU torques (N m)"),
    ("iadu_thrust", "IADU thrust (N)"),
    ("position_rms", "position RMS (m)"),
    ("position_max", "position max (m)"),
    ("settling_time", "settling, 0.05 m (s)"),
    ("attitude_max_after_1s", "attitude max after 1 s (rad)"),
)


# --- planning --------------------------------------------------------------------------

def parse_names(text: str | None, known: Sequence[str], option: str,
                default: Sequence[str] | None = None) -> list[str]:
    """``a,b`` -> names, each one of ``known`` (None: ``default``, else all); a bad one is
    one line naming it."""
    if text is None:
        return list(default if default is not None else known)
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise UserError(f"{option}: empty list; expected some of {', '.join(known)}")
    for n in names:
        if n not in known:
            raise UserError(f"{option} {n}: unknown; expected one of {', '.join(known)}")
    return list(dict.fromkeys(names))


def known_scenarios() -> list[str]:
    """The paper's three first, then the other scenario files' names."""
    others = sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml") if p.stem not in PAPER_SCENARIOS)
    return [*PAPER_SCENARIOS, *others]


@dataclass(frozen=True)
class GainSet:
    """One controller's gains to fly: the stored ones (``path`` None) or a restart's file."""

    label: str
    path: Path | None = None
    cost: float | None = None  # the restart's final tuning cost


TUNED_FACTOR = 2.0  # a restart counts as a tuning when it ends within this of the best


def counts_as_tuning(start: Mapping[str, Any], starts: Sequence[Mapping[str, Any]]) -> bool:
    """A restart whose final cost is within :data:`TUNED_FACTOR` of its controller's best.

    One that ends far above (it did not converge within the budget: a random start
    of FORITSM ended at 13.1 against 0.106) is a failed search, not another tuning;
    robustness under it would say nothing about tuning. The table lists it all the same.
    """
    best = min(r["final_cost"] for r in starts)
    return start["final_cost"] <= TUNED_FACTOR * best


def load_restarts(path: Path, controllers: Sequence[str]) -> dict[str, list[GainSet]]:
    """``{controller: [GainSet per restart that counts as a tuning]}`` from a
    ``restarts.json`` (or its folder)."""
    f = path / "restarts.json" if path.is_dir() else path
    try:
        data = json.loads(f.read_text())
        table = data["controllers"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(f"--restarts {f}: not a restarts file of `fomav tune --restarts` "
                        f"({exc})") from None
    out: dict[str, list[GainSet]] = {}
    for c in controllers:
        if c not in table:
            raise UserError(f"--restarts {f}: no restarts of controller '{c}'")
        starts = table[c]["starts"]
        out[c] = [GainSet(f"r{r['restart']}", (f.parent / r["gains"]).resolve(),
                          r.get("final_cost")) for r in starts if counts_as_tuning(r, starts)]
    return out


def _gains_key(c: str, g: GainSet) -> str:
    """What a gain set flies, for de-duplication: the gains themselves, canonical JSON."""
    from fomav.control import GAINS_DIR, load_gains

    return json.dumps(load_gains(g.path or GAINS_DIR / f"{c}.yaml"), sort_keys=True)


@dataclass
class Plan:
    """What to fly, and which flown gain set each label stands for."""

    scenarios: list[str]
    controllers: list[str]
    seeds: int
    duration: float | None
    gains: dict[str, list[GainSet]]  # per controller: stored first, then restarts
    alias: dict[tuple[str, str], str] = field(default_factory=dict)  # (ctrl, label) -> flown
    instances: list[Instance] = field(default_factory=list)


def plan(scenarios: Sequence[str], controllers: Sequence[str], seeds: int,
         duration: float | None = None,
         restarts: Mapping[str, list[GainSet]] | None = None) -> Plan:
    """Every instance to fly: scenario x controller x distinct gains x seed."""
    from fomav.scenario.validate import load_yaml

    if seeds < 1:
        raise UserError(f"--seeds {seeds}: must be >= 1")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise UserError(f"--duration {duration:g}: must be > 0 s")
    p = Plan(list(scenarios), list(controllers), seeds, duration, {})
    flown: dict[tuple[str, str], str] = {}
    for c in controllers:
        p.gains[c] = [GainSet(STORED), *(restarts or {}).get(c, [])]
        for g in p.gains[c]:
            key = _gains_key(c, g)
            p.alias[(c, g.label)] = flown.setdefault((c, key), g.label)
    for s in scenarios:
        source = SCENARIO_DIR / f"{s}.yaml"
        tree, _ = load_yaml(source, "scenario")
        tree = instance_tree(tree, source)
        if duration is not None:
            tree["duration"] = duration
        base_seed = int(tree.get("seed", 0) or 0)
        for c in controllers:
            for g in p.gains[c]:
                if p.alias[(c, g.label)] != g.label:
                    continue
                ctrl: dict[str, Any] = {"name": c}
                if g.path is not None:
                    ctrl["gains"] = str(g.path)
                cell = dict(tree, controller=ctrl)
                point = (("scenario", s), ("controller", c), ("gains", g.label))
                for k in range(seeds):
                    p.instances.append(make_instance(cell, point, base_seed + k,
                                                     len(p.instances)))
    return p


def validate(p: Plan) -> None:
    """Load and check one instance per cell (seeds change nothing the checks read)."""
    from fomav.scenario.sweep import validate as validate_instances

    firsts = {tuple(i.point): i for i in reversed(p.instances)}
    with tempfile.TemporaryDirectory(prefix="fomav-results-") as tmp:
        for s in p.scenarios:
            cells = [i for pt, i in firsts.items() if dict(pt)["scenario"] == s]
            validate_instances(cells, Path(tmp), SCENARIO_DIR / f"{s}.yaml")


def fly(p: Plan, jobs: int | None = None, scheduler: str | None = None,
        on_start: Callable[[int], None] | None = None,
        on_row: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Every instance of ``p`` through the pair; the rows in instance order.

    ``on_start(n)`` once the executor is there (a Dask scheduler is reached first),
    ``on_row(row)`` as each instance ends.
    """
    from fomav.scenario.sweep import run_dask, run_local

    stream = (run_dask(p.instances, False, scheduler) if scheduler
              else run_local(p.instances, False, jobs))
    if on_start is not None:
        on_start(len(p.instances))
    rows = []
    for row in stream:
        rows.append(row)
        if on_row is not None:
            on_row(row)
    return sorted(rows, key=lambda r: r["index"])


# --- statistics ------------------------------------------------------------------------

def metric_value(metrics: Mapping[str, Any], key: str) -> float:
    """One scored value of a flight (lower is better): ``+inf`` if lost or never settled."""
    if metrics.get("diverged"):
        return math.inf
    ise = metrics["ise"]
    if key == "ise.position":
        return sum(float(ise[a]) for a in ("x", "y", "z"))
    if key == "ise.attitude":
        return sum(float(ise[a]) for a in ("phi", "theta", "psi"))
    if key.startswith("ise."):
        return float(ise[key[4:]])
    v = metrics.get(key)
    if v is None:
        return math.inf if key == "settling_time" else math.nan
    return float(v)


Samples = dict[tuple[str, str, str], dict[int, dict[str, Any]]]  # (scen, ctrl, label) -> seed


def samples(rows: Iterable[dict[str, Any]]) -> Samples:
    """The flown rows by cell and seed (rows that could not fly are left out)."""
    out: Samples = {}
    for r in rows:
        pt = r["point"]
        cell = out.setdefault((pt["scenario"], pt["controller"], pt["gains"]), {})
        if r["error"] is None and r["metrics"] is not None:
            cell[r["seed"]] = r["metrics"]
    return out


def cell_estimate(cell: Mapping[int, Mapping[str, Any]], key: str) -> stats.Estimate:
    return stats.median_ci([metric_value(m, key) for _, m in sorted(cell.items())])


def ratio_estimate(a: Mapping[int, Mapping[str, Any]], b: Mapping[int, Mapping[str, Any]],
                   key: str) -> stats.Estimate:
    """The paired ratio ``a / b`` over the seeds both flew."""
    seeds = sorted(set(a) & set(b))
    return stats.median_ci(stats.paired_ratios([metric_value(a[k], key) for k in seeds],
                                               [metric_value(b[k], key) for k in seeds]))


@dataclass
class Comparison:
    """``FORITSM / other`` on one metric of one scenario, with the stored gains."""

    scenario: str
    other: str
    metric: str
    ratio: stats.Estimate
    verdict: str
    under_restarts: list[str] = field(default_factory=list)  # one verdict per combination

    @property
    def robustness(self) -> str | None:
        if not self.under_restarts:
            return None
        if all(v == self.verdict for v in self.under_restarts):
            return "robust"
        return "depends on tuning"


@dataclass
class Outcome:
    """Everything the SITL section shows, computed from the rows."""

    plan: Plan
    rows: list[dict[str, Any]]
    cells: Samples
    comparisons: dict[tuple[str, str, str], Comparison]  # (scenario, other, metric)

    def cell(self, scenario: str, controller: str, label: str = STORED) -> dict[int, Any]:
        return self.cells.get((scenario, controller,
                               self.plan.alias[(controller, label)]), {})

    def errors(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["error"] is not None]

    def lost(self, scenario: str, controller: str) -> int:
        return sum(1 for m in self.cell(scenario, controller).values() if m.get("diverged"))


def evaluate(p: Plan, rows: list[dict[str, Any]]) -> Outcome:
    """The comparisons of FORITSM against every other controller flown, per metric."""
    out = Outcome(p, rows, samples(rows), {})
    if "foritsm" not in p.controllers:
        return out
    for s in p.scenarios:
        for other in (c for c in p.controllers if c != "foritsm"):
            for key, _ in METRICS:
                est = ratio_estimate(out.cell(s, "foritsm"), out.cell(s, other), key)
                comp = Comparison(s, other, key, est, stats.verdict(est))
                if len(p.gains["foritsm"]) > 1 or len(p.gains[other]) > 1:
                    for gf, go in itertools.product(p.gains["foritsm"][1:] or p.gains["foritsm"],
                                                    p.gains[other][1:] or p.gains[other]):
                        r = ratio_estimate(out.cell(s, "foritsm", gf.label),
                                           out.cell(s, other, go.label), key)
                        comp.under_restarts.append(stats.verdict(r))
                out.comparisons[(s, other, key)] = comp
    return out
