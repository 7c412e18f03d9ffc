"""Gain tuning by numerical optimisation on the nominal scenario (the paper's Remark 5).

Every controller gets the same treatment, so the comparison in
``docs/results.md`` is fair by construction:

* the same scenario (``scenarios/paper-nominal.yaml``) and horizon;
* the same cost (:func:`cost`): position ISE + attitude ISE + a small IADU term;
  a lost vehicle or a non-finite score costs :data:`LOST_COST` (large, finite,
  smaller the later the loss, so the optimiser still sees a slope);
* the same optimiser: ``scipy.optimize.minimize(method="Nelder-Mead",
  adaptive=True)`` in normalised coordinates ``u ∈ [0, 1]^d`` with bounds,
  initial simplex steps of :data:`SIMPLEX_STEP`, at most ``budget`` flights
  per start;
* the same restarts (:func:`tune_restarts`): start 0 is the stored gains,
  starts 1..K-1 seeded random points of the normalised box that fly
  (:func:`flying_start`);
  the lowest final cost is kept, and a budget proportional to the number of
  searched coordinates (:func:`budget_for`) gives every controller the same
  search per coordinate;
* the same search space rule: each controller's ``tunable()`` box, a parameter
  log-scaled when its box spans two decades or more (a zero lower bound is
  replaced by ``hi·1e-6``), and the symmetric axes tied (the vehicle has
  ``J_xx = J_yy`` and equal drag): ``y`` follows ``x``, ``θ`` follows ``φ``,
  ``PITCH`` follows ``ROLL``.

Orchestration: it flies the in-process loop, so it may import ``sim`` (through
:mod:`fomav.scenario.inprocess`).
"""

from __future__ import annotations

import math
import time
import zlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.optimize import minimize

from fomav.control import GAINS_DIR, apply_overrides, controller_class, default_gains
from fomav.scenario.inprocess import run_in_process
from fomav.scenario.metrics import Metrics, compute_metrics
from fomav.scenario.schema import Scenario

# cost weights: J = Σ ISE(x,y,z) + W_ATT Σ ISE(φ,θ,ψ) + W_IADU_T IADU_T + W_IADU_TAU IADU_τ
W_ATT = 1.0  # per rad² s (a 0.1 rad error counts like a 0.1 m error)
W_IADU_THRUST = 1e-3  # per N
W_IADU_TORQUE = 1e-2  # per N m
LOST_COST = 1e4
MAX_DRAWS = 200  # random points tried for a start that flies (flight losses end early)
SIMPLEX_STEP = 0.05  # initial simplex edge in normalised coordinates
LOG_SPAN = 100.0  # boxes with hi/lo at least this are searched in log scale
ZERO_FLOOR = 1e-6  # a zero lower bound becomes hi * ZERO_FLOOR in log scale
TIES = ((".y.", ".x."), (".theta.", ".phi."), ("PITCH", "ROLL"))
METHOD = "Nelder-Mead"


@dataclass(frozen=True, slots=True)
class Param:
    """One searched coordinate, and the gain paths that follow it."""

    path: str
    lo: float
    hi: float
    log: bool
    followers: tuple[str, ...] = ()

    def decode(self, u: float) -> float:
        u = min(max(u, 0.0), 1.0)
        if self.log:
            return math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)

    def encode(self, value: float) -> float:
        value = min(max(value, self.lo), self.hi)
        if self.log:
            return (math.log(value) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (value - self.lo) / (self.hi - self.lo) if self.hi > self.lo else 0.0


def _leader(path: str, tunable: Mapping[str, Any]) -> str | None:
    for follower, leader in TIES:
        if follower in path and path.replace(follower, leader) in tunable:
            return path.replace(follower, leader)
    return None


def tuning_space(tunable: Mapping[str, tuple[float, float]]) -> list[Param]:
    """The searched coordinates for a ``tunable()`` box (ties and log scale applied)."""
    followers: dict[str, list[str]] = {}
    leaders = []
    for path in tunable:
        leader = _leader(path, tunable)
        if leader is None:
            leaders.append(path)
        else:
            followers.setdefault(leader, []).append(path)
    params = []
    for path in leaders:
        lo, hi = (float(v) for v in tunable[path])
        lo_eff = lo if lo > 0 else hi * ZERO_FLOOR
        log = hi > 0 and hi / lo_eff >= LOG_SPAN
        params.append(Param(path, lo_eff if log else lo, hi, log,
                            tuple(followers.get(path, ()))))
    return params


def get_path(tree: Mapping[str, Any], dotted: str) -> Any:
    node: Any = tree
    for key in dotted.split("."):
        node = node[key]
    return node


def decode(params: list[Param], u: np.ndarray) -> dict[str, float]:
    """Normalised coordinates -> ``{gain path: value}`` (followers included)."""
    out: dict[str, float] = {}
    for p, ui in zip(params, u, strict=True):
        value = float(f"{p.decode(float(ui)):.6g}")
        out[p.path] = value
        for f in p.followers:
            out[f] = value
    return out


def cost(m: Metrics, horizon: float) -> float:
    """The one tuning cost (module docstring); finite for every run."""
    if m.diverged:
        return LOST_COST * (2.0 - min(m.duration_flown / horizon, 1.0))
    j = (sum(m.ise[a] for a in ("x", "y", "z"))
         + W_ATT * sum(m.ise[a] for a in ("phi", "theta", "psi"))
         + W_IADU_THRUST * m.iadu_thrust + W_IADU_TORQUE * m.iadu_torque)
    return j if math.isfinite(j) else LOST_COST * 2.0


@dataclass
class TuneResult:
    controller: str
    start_cost: float
    best_cost: float
    best_overrides: dict[str, float]
    best_gains: dict[str, Any]
    evaluations: int
    wall_time: float
    horizon: float
    history: list[float] = field(default_factory=list)
    restart: int = 0
    start: str = "the stored gains"


def coordinates(name: str) -> int:
    """How many coordinates ``name``'s tuning searches (ties applied)."""
    return len(tuning_space(controller_class(name).tunable()))


def budget_for(name: str, per_coordinate: int) -> int:
    """Flights per start: ``per_coordinate`` for each searched coordinate."""
    return per_coordinate * coordinates(name)


def stored_point(base: Mapping[str, Any], params: list[Param]) -> np.ndarray:
    """The gains ``base`` in the normalised coordinates of the tuning space ``params``."""
    return np.array([p.encode(float(get_path(base, p.path))) for p in params])


def fly(name: str, scenario: Scenario, base: Mapping[str, Any], overrides: dict[str, float],
        horizon: float) -> Metrics:
    """One in-process flight of ``name`` with ``base`` gains changed by ``overrides``."""
    run = run_in_process(scenario, controller=name, gains=apply_overrides(base, overrides),
                         duration=horizon)
    return compute_metrics(run)


def random_starts(params: list[Param], seed: int, name: str, restart: int,
                  center: np.ndarray | None = None, spread: float = 1.0) -> Iterator[np.ndarray]:
    """Uniform points of the normalised box, drawn from ``(seed, name, restart)`` alone;
    with ``center``, of the box cut to ``center +- spread`` (``spread`` 1: the whole box)."""
    ss = np.random.SeedSequence(seed, spawn_key=(zlib.crc32(name.encode()), restart))
    rng = np.random.default_rng(ss)
    lo = np.zeros(len(params)) if center is None else np.clip(center - spread, 0.0, 1.0)
    hi = np.ones(len(params)) if center is None else np.clip(center + spread, 0.0, 1.0)
    while True:
        yield lo + (hi - lo) * rng.random(len(params))


def random_start(params: list[Param], seed: int, name: str, restart: int) -> np.ndarray:
    """The first of :func:`random_starts` over the whole box."""
    return next(random_starts(params, seed, name, restart))


def flying_start(name: str, scenario: Scenario, seed: int, restart: int,
                 horizon: float | None = None, spread: float = 1.0) -> tuple[np.ndarray, int]:
    """The first of :func:`random_starts` (within ``spread`` of the stored gains) whose
    flight keeps the vehicle up, and the draws.

    A uniform point of a 14-37 coordinate box mostly loses the vehicle at once,
    and from there the simplex sees a flat :data:`LOST_COST` and never finds
    its way back (two FORITSM starts stayed at 1.68e4 for 90 flights). A
    restart is meant to be another *tuning*, so its start must fly; after
    :data:`MAX_DRAWS` draws that all fall, the last is used and its cost says so.
    """
    cls = controller_class(name)
    base = default_gains(cls)
    params = tuning_space(cls.tunable())
    horizon = scenario.duration if horizon is None else horizon
    center = stored_point(base, params) if spread < 1.0 else None
    for draw, u in enumerate(random_starts(params, seed, name, restart, center, spread), 1):
        if not fly(name, scenario, base, decode(params, u), horizon).diverged or draw == MAX_DRAWS:
            return u, draw
    raise AssertionError("unreachable")


def tune(name: str, scenario: Scenario, budget: int, horizon: float | None = None,
         log: Callable[[str], None] = print, start: np.ndarray | None = None,
         restart: int = 0, seed: int = 0, draws_note: str = "") -> TuneResult:
    """Minimise :func:`cost` over ``name``'s tunable box with at most ``budget`` flights.

    Starts from the stored gains, or from ``start`` (normalised coordinates).
    """
    cls = controller_class(name)
    base = default_gains(cls)
    params = tuning_space(cls.tunable())
    horizon = scenario.duration if horizon is None else horizon
    if start is None:
        u0 = stored_point(base, params)
        where = "the stored gains"
    else:
        u0 = np.asarray(start, dtype=float)
        where = f"a random point (seed {seed}{draws_note})"
    tag = f"tune {name}" + (f" r{restart}" if restart else "")
    history: list[float] = []
    best: dict[str, Any] = {"cost": math.inf, "overrides": {}}
    t0 = time.perf_counter()

    def objective(u: np.ndarray) -> float:
        overrides = decode(params, u)
        j = cost(fly(name, scenario, base, overrides, horizon), horizon)
        history.append(j)
        if j < best["cost"]:
            best.update(cost=j, overrides=overrides)
        if len(history) % 10 == 0 or len(history) == 1:
            log(f"{tag}: {len(history)}/{budget} flights, cost {j:.5g}, best "
                f"{best['cost']:.5g} ({time.perf_counter() - t0:.0f} s)")
        return j

    simplex = np.vstack([u0] + [_vertex(u0, i) for i in range(len(u0))])
    minimize(objective, u0, method=METHOD, bounds=[(0.0, 1.0)] * len(u0),
             options={"maxfev": budget, "initial_simplex": simplex, "adaptive": True,
                      "xatol": 1e-4, "fatol": 1e-6})
    return TuneResult(name, history[0], best["cost"], best["overrides"],
                      apply_overrides(base, best["overrides"]), len(history),
                      time.perf_counter() - t0, horizon, history, restart, where)


def tune_restarts(name: str, scenario: Scenario, restarts: int, budget: int,
                  horizon: float | None = None, seed: int = 0,
                  log: Callable[[str], None] = print, jobs: int = 1,
                  spread: float = 1.0) -> list[TuneResult]:
    """:func:`tune` from ``restarts`` starts (the stored gains, then seeded random points).

    The starts are independent, so ``jobs > 1`` runs them in worker processes
    (the same results: each start depends on its own seed only).
    """
    args = [(name, scenario, budget, horizon, r, seed, spread) for r in range(restarts)]
    if jobs <= 1 or restarts == 1:
        return [_tune_start(*a, log) for a in args]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=min(jobs, restarts),
                             mp_context=mp.get_context("spawn")) as pool:
        return list(pool.map(_tune_in_worker, args))


def _tune_in_worker(a: tuple) -> TuneResult:
    """One start in a worker process, its progress on the worker's stderr."""
    import sys

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    return _tune_start(*a, log)


def _tune_start(name: str, scenario: Scenario, budget: int, horizon: float | None,
                restart: int, seed: int, spread: float,
                log: Callable[[str], None]) -> TuneResult:
    """Start ``restart``: the stored gains (0) or a :func:`flying_start`."""
    if restart == 0:
        return tune(name, scenario, budget, horizon, log)
    u0, draws = flying_start(name, scenario, seed, restart, horizon, spread)
    within = f", within {spread:g} of the stored gains" if spread < 1.0 else ""
    note = f"{within}, the first of {draws} draws that flies" if draws < MAX_DRAWS else \
        f"{within}, none of {draws} draws flew: the last"
    return tune(name, scenario, budget, horizon, log, u0, restart, seed, note)


def best_of(results: list[TuneResult]) -> TuneResult:
    """The lowest final cost (the first start on a tie)."""
    return min(results, key=lambda r: (r.best_cost, r.restart))


def _vertex(u0: np.ndarray, i: int) -> np.ndarray:
    """Simplex vertex ``i``: a step along coordinate ``i``, inwards at the upper bound."""
    v = u0.copy()
    v[i] = u0[i] + SIMPLEX_STEP if u0[i] + SIMPLEX_STEP <= 1.0 else u0[i] - SIMPLEX_STEP
    return v


# --- writing the gains file ---------------------------------------------------------

class _NoAliasDumper(yaml.SafeDumper):
    """Write shared sub-mappings (YAML anchors in the source) out in full."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


TUNED_MARK = "# Tuned by `fomav tune`"
TUNED_END = "# The disturbed scenarios use these gains unchanged."


def gains_header(result: TuneResult, scenario: Scenario, budget: int,
                 restarts: list[TuneResult] | None = None) -> str:
    """The comment block that says how a gains file was tuned (and, kept, of which start)."""
    lines = [
        f"{TUNED_MARK} ({time.strftime('%Y-%m-%d')}): scipy.optimize {METHOD} (adaptive),",
        f"# {result.evaluations} of {budget} flights of {Path(scenario.source).name} over "
        f"{result.horizon:.4g} s ({budget / coordinates(result.controller):.3g} per searched "
        "coordinate),",
        f"# cost = ISE(x,y,z) + {W_ATT:g} ISE(phi,theta,psi) + {W_IADU_THRUST:g} IADU_thrust + "
        f"{W_IADU_TORQUE:g} IADU_torques",
        f"# (fomav/tuning.py): {result.start_cost:.5g} at the start, {result.best_cost:.5g} "
        "tuned.",
        f"# Started from {result.start}; searched this controller's tunable() box",
        "# (log-scaled), y tied to x, theta to phi, PITCH to ROLL.",
    ]
    if restarts and len(restarts) > 1:
        costs = ", ".join(f"r{r.restart} {r.best_cost:.5g}" for r in restarts)
        lines += [f"# Best of {len(restarts)} starts (r0 the stored gains, the others random "
                  "points of the box that fly):", f"# final costs {costs}; r{result.restart} kept."]
    return "\n".join([*lines, TUNED_END])


def write_gains(result: TuneResult, header: str, path: Path | None = None) -> Path:
    """Write the tuned gains (structure of the stored file) under ``header``.

    The stored file's own leading comments are kept below the header; a previous
    tuning header is replaced.
    """
    stored = GAINS_DIR / f"{result.controller}.yaml"
    path = path or stored
    old = stored.read_text().splitlines() if stored.exists() else []
    lead = []
    for line in old:
        if not line.startswith("#"):
            break
        lead.append(line)
    if lead and lead[0].startswith(TUNED_MARK) and TUNED_END in lead:
        lead = lead[lead.index(TUNED_END) + 1:]
    body = yaml.dump(result.best_gains, Dumper=_NoAliasDumper, sort_keys=False,
                     default_flow_style=None, width=96)
    path.write_text("\n".join([header, *lead, body]))
    return path
