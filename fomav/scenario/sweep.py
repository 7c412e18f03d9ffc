"""Sweeps: many instances of one scenario (seeds x a parameter grid), in parallel, tabulated.

An instance is the scenario file with grid values written into it (``controller``
sets ``controller.name``; any other key is a path into the file such as
``disturbances[0].terms[0].amp`` that must exist) and its own ``seed``
(``seed, seed+1, ...``). Every instance file is written and validated (both
halves: the loader and the simulator's) before the first one flies. Instances
run on local cores (:class:`concurrent.futures.ProcessPoolExecutor`, each worker
pinned to one core so that a SITL pair's two processes share it, as the
lockstep runner wants) or on a Dask distributed cluster (``scheduler``); each is
a lockstep SITL pair or, ``in_process``, the in-process loop. The results are
one row per instance (``results.csv``) and per grid point the percentiles of
the main metrics and the failure counts (``summary.csv``, ``summary.md``).
``docs/runner.md`` describes the files.
"""

from __future__ import annotations

import copy
import csv
import itertools
import multiprocessing as mp
import os
import socket
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fomav.errors import UserError
from fomav.scenario.schema import Scenario, load_scenario, parse_key_path
from fomav.scenario.simcheck import check_sim_side
from fomav.scenario.validate import format_path, load_yaml

# Metrics summarised per grid point (dotted paths into Metrics.to_dict()).
SUMMARY_METRICS = (
    "position_rms", "position_max", "attitude_max_after_1s", "settling_time",
    "ise.x", "ise.y", "ise.z", "ise.phi", "ise.theta", "ise.psi",
    "iadu_thrust", "iadu_torque", "thrust_rms", "torque_rms",
)
PERCENTILES = (5, 50, 95)


@dataclass(frozen=True)
class Instance:
    """One scenario instance: its grid point, seed and the scenario text to fly."""

    index: int
    point: tuple[tuple[str, Any], ...]
    seed: int
    text: str  # the instance's scenario YAML (absolute vehicle and gains paths)
    name: str


def _absolute_paths(tree: dict[str, Any], base: Path) -> None:
    """Vehicle and gains paths relative to the scenario file -> absolute (instances move)."""
    if isinstance(tree.get("vehicle"), str):
        tree["vehicle"] = str((base / tree["vehicle"]).resolve())
    else:
        from fomav.scenario.schema import DEFAULT_VEHICLE

        tree["vehicle"] = str((base / DEFAULT_VEHICLE).resolve())
    ctrl = tree.get("controller")
    if isinstance(ctrl, dict) and isinstance(ctrl.get("gains"), str):
        ctrl["gains"] = str((base / ctrl["gains"]).resolve())


def _set(tree: Any, key: str, value: Any, source: Path) -> None:
    """Write ``value`` at the key path ``key`` (which must exist) of ``tree``."""
    if key == "controller":
        ctrl = tree.get("controller")
        tree["controller"] = {**(ctrl if isinstance(ctrl, dict) else {}), "name": value}
        return
    path = parse_key_path(key)
    node = tree
    for i, part in enumerate(path):
        where = format_path(path[:i + 1])
        last = i == len(path) - 1
        if isinstance(part, int):
            if not isinstance(node, list) or not 0 <= part < len(node):
                raise UserError(f"{source}: key 'sweep.grid.{key}': {where} does not exist in "
                                "the scenario (a grid key must name an existing value)")
        elif not isinstance(node, dict) or part not in node:
            raise UserError(f"{source}: key 'sweep.grid.{key}': {where} does not exist in the "
                            "scenario (a grid key must name an existing value)")
        if last:
            node[part] = value
        else:
            node = node[part]


def expand(path: str | Path, seeds: int | None = None) -> tuple[Scenario, list[Instance]]:
    """The base scenario and its instances: grid points x ``seeds`` (default: the file's)."""
    base = load_scenario(path)
    tree, _ = load_yaml(path, "scenario")
    source = Path(path)
    spec = base.sweep
    n_seeds = seeds if seeds is not None else (spec.seeds if spec else 1)
    if n_seeds < 1:
        raise UserError(f"--seeds {n_seeds}: must be >= 1")
    grid = spec.grid if spec else {}
    tree = instance_tree(tree, source)
    keys = list(grid)
    out: list[Instance] = []
    for values in itertools.product(*(grid[k] for k in keys)):
        point = tuple(zip(keys, values, strict=True))
        inst = copy.deepcopy(tree)
        for k, v in point:
            _set(inst, k, v, source)
        for j in range(n_seeds):
            out.append(make_instance(inst, point, base.seed + j, len(out)))
    return base, out


def instance_tree(tree: dict[str, Any], source: Path) -> dict[str, Any]:
    """A scenario file's tree ready to copy into instances: no ``sweep``, absolute paths."""
    tree = copy.deepcopy(tree)
    tree.pop("sweep", None)
    _absolute_paths(tree, source.resolve().parent)
    return tree


def make_instance(tree: dict[str, Any], point: tuple[tuple[str, Any], ...], seed: int,
                  index: int) -> Instance:
    """Instance ``index`` of ``tree`` (an :func:`instance_tree`) with its own ``seed``."""
    inst = dict(tree, seed=seed % 2**32)
    return Instance(index, point, inst["seed"], yaml.safe_dump(inst, sort_keys=False),
                    f"{index:04d}")


def validate(instances: Sequence[Instance], folder: Path, source: Path) -> None:
    """Write each instance file into ``folder`` and validate it fully (nothing flies yet)."""
    from fomav.scenario.simcheck import check_controllers, check_sim_side

    folder.mkdir(parents=True, exist_ok=True)
    for inst in instances:
        p = folder / f"{inst.name}.yaml"
        p.write_text(inst.text)
        try:
            scenario = load_scenario(p)
            check_sim_side(scenario)
            check_controllers(scenario)
        except UserError as exc:
            point = ", ".join(f"{k}={v!r}" for k, v in inst.point) or "no grid"
            raise UserError(f"{source}: sweep instance {inst.name} ({point}, seed "
                            f"{inst.seed}): {exc}") from None


def check_executor(seeds: int | None, jobs: int | None, scheduler: str | None) -> None:
    """The ``--seeds``/``--jobs``/``--scheduler`` options of a sweep: one line when bad."""
    if seeds is not None and not 1 <= seeds <= 100_000:
        raise UserError(f"--seeds {seeds}: must be in 1..100000")
    if jobs is not None and not 1 <= jobs <= 1024:
        raise UserError(f"--jobs {jobs}: must be in 1..1024")
    if jobs is not None and scheduler:
        raise UserError("--jobs: the Dask scheduler decides the parallelism; give one of "
                        "--jobs or --scheduler")


# --- one instance (runs in a worker: a top-level function, plain data in and out) ---------

def run_instance(inst: Instance, in_process: bool) -> dict[str, Any]:
    """Fly one instance; a row of plain data (an exception becomes ``error``, never raised)."""
    row: dict[str, Any] = {"index": inst.index, "name": inst.name, "seed": inst.seed,
                           "point": dict(inst.point), "passed": False, "failed": [],
                           "error": None, "metrics": None, "wall": 0.0,
                           "repeated_frames": None}  # sensor frames the FC saw twice (SITL)
    w0 = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory(prefix="fomav-sweep-") as tmp:
            p = Path(tmp) / f"{inst.name}.yaml"
            p.write_text(inst.text)
            scenario = load_scenario(p)
            if in_process:
                from fomav.scenario.inprocess import run_in_process

                result = run_in_process(scenario)
            else:
                from fomav.scenario.sitl_runner import run_sitl

                result = run_sitl(scenario)
            from fomav.scenario.report import failed, summarize

            summary = summarize(result, scenario)
        row.update(passed=summary["passed"], failed=[c["name"] for c in failed(summary)],
                   metrics=summary["metrics"], controller=summary["controller"],
                   repeated_frames=(summary["run"].get("fc") or {}).get("stale_sensor"))
    except Exception as exc:  # a failed instance is data for the table, not a crash
        lines = [ln for ln in traceback.format_exception_only(exc) if ln.strip()]
        row["error"] = lines[-1].strip() if lines else type(exc).__name__
    row["wall"] = time.perf_counter() - w0
    return row


# --- executors ------------------------------------------------------------------------------

def _pin(counter: Any, cpus: Sequence[int]) -> None:
    """Worker initializer: one core per worker (the SITL pair then shares it)."""
    with counter.get_lock():
        i = counter.value
        counter.value += 1
    try:
        os.sched_setaffinity(0, {cpus[i % len(cpus)]})
    except (AttributeError, OSError):
        pass


def local_cpus() -> list[int]:
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return list(range(os.cpu_count() or 1))


def run_local(instances: Sequence[Instance], in_process: bool,
              jobs: int | None = None) -> Iterator[dict[str, Any]]:
    """Rows as instances finish, on ``jobs`` local worker processes (default: every core)."""
    cpus = local_cpus()
    n = max(1, min(jobs or len(cpus), len(instances)))
    ctx = mp.get_context("spawn")  # no inherited threads or sockets from this process
    counter = ctx.Value("i", 0)
    with ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_pin,
                             initargs=(counter, cpus)) as pool:
        futures = [pool.submit(run_instance, inst, in_process) for inst in instances]
        try:
            for f in as_completed(futures):
                yield f.result()
        except BaseException:
            for f in futures:
                f.cancel()
            raise


def run_dask(instances: Sequence[Instance], in_process: bool,
             scheduler: str) -> Iterator[dict[str, Any]]:
    """Rows as instances finish on the Dask cluster at ``scheduler`` (``tcp://HOST:PORT``).

    Connects at once (an unreachable scheduler is a :class:`UserError` before anything
    is submitted or any progress shown); the rows come as the returned iterator is read.
    Workers need fomav installed and the vehicle (and gains) files at the paths the
    instances name (the same checkout, or a shared file system).
    """
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UserError("--scheduler: Dask is not installed; pip install 'fomav[dask]' "
                        "(dask[distributed])") from None
    return _dask_rows(_connect(scheduler), instances, in_process)


DASK_CONNECT_S = 10.0  # s: to connect, and again for the scheduler's handshake


def _connect(scheduler: str) -> Any:
    """A Dask client of ``scheduler``, or a :class:`UserError` within about twice
    :data:`DASK_CONNECT_S`: a refused port at once (Dask would retry it until its
    timeout), and a peer that is not a Dask scheduler (Dask waits for its handshake
    without a bound: an HTTP server never sends one) once the handshake's time is up."""
    from distributed import Client

    got: dict[str, Any] = {}

    def connect() -> None:
        try:
            _refuses(scheduler)
            got["client"] = Client(scheduler, timeout=f"{DASK_CONNECT_S:g}s")
        except BaseException as exc:  # noqa: BLE001 - reported below
            got["error"] = exc

    t = threading.Thread(target=connect, name="dask-connect", daemon=True)
    t.start()
    t.join(2 * DASK_CONNECT_S)
    if "client" in got:
        return got["client"]
    exc = got.get("error")
    if isinstance(exc, (OSError, TimeoutError, ValueError)):
        raise UserError(f"--scheduler {scheduler}: cannot connect ({exc})")
    what = type(exc).__name__ if exc is not None else \
        f"no handshake within {2 * DASK_CONNECT_S:g} s"
    raise UserError(f"--scheduler {scheduler}: what answers there is not a Dask scheduler "
                    f"({what})")


def _refuses(scheduler: str) -> None:
    """Raise (an ``OSError``) where a TCP scheduler's port cannot be reached: Dask's client
    retries a refused connection until its timeout, so a mistyped port cost 10 s."""
    from distributed.comm.addressing import parse_address, parse_host_port

    scheme, location = parse_address(scheduler)
    if scheme != "tcp":
        return
    try:
        socket.create_connection(parse_host_port(location), timeout=DASK_CONNECT_S).close()
    except ConnectionRefusedError:
        raise ConnectionRefusedError("connection refused: no scheduler listens there") from None
    except TimeoutError:
        raise TimeoutError(f"no answer within {DASK_CONNECT_S:g} s") from None


def _dask_rows(client: Any, instances: Sequence[Instance],
               in_process: bool) -> Iterator[dict[str, Any]]:
    from distributed import as_completed as dask_completed

    try:
        futures = client.map(run_instance, list(instances), in_process=in_process, pure=False)
        for f in dask_completed(futures):
            yield f.result()
    finally:
        client.close()


# --- tables -------------------------------------------------------------------------------

def _metric(row: dict[str, Any], key: str) -> float:
    value: Any = row.get("metrics") or {}
    for part in key.split("."):
        value = value.get(part) if isinstance(value, dict) else None
    return float(value) if isinstance(value, int | float) else float("nan")


def group_rows(rows: Iterable[dict[str, Any]]) -> dict[tuple, list[dict[str, Any]]]:
    """Rows by grid point (in grid order)."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for row in sorted(rows, key=lambda r: r["index"]):
        groups.setdefault(tuple(row["point"].items()), []).append(row)
    return groups


def summary_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per grid point: instance and failure counts, percentiles of :data:`SUMMARY_METRICS`."""
    out = []
    for point, group in group_rows(rows).items():
        s: dict[str, Any] = dict(point)
        s["instances"] = len(group)
        s["passed"] = sum(1 for r in group if r["passed"])
        s["failed"] = sum(1 for r in group if not r["passed"] and r["error"] is None)
        s["errors"] = sum(1 for r in group if r["error"] is not None)
        s["diverged"] = sum(1 for r in group if (r.get("metrics") or {}).get("diverged"))
        for key in SUMMARY_METRICS:
            vals = np.array([_metric(r, key) for r in group])
            vals = vals[np.isfinite(vals)]
            for q in PERCENTILES:
                s[f"{key} p{q}"] = float(np.percentile(vals, q)) if vals.size else None
        out.append(s)
    return out


def write_tables(out: Path, rows: Sequence[dict[str, Any]], grid_keys: Sequence[str],
                 title: str) -> list[Path]:
    """``results.csv`` (one row per instance), ``summary.csv`` and ``summary.md``."""
    rows = sorted(rows, key=lambda r: r["index"])
    res = out / "results.csv"
    with res.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["instance", *grid_keys, "seed", "passed", "failed", "error", "wall_s",
                    *SUMMARY_METRICS])
        for r in rows:
            w.writerow([r["name"], *(r["point"].get(k) for k in grid_keys), r["seed"],
                        r["passed"], " ".join(r["failed"]), r["error"] or "",
                        f"{r['wall']:.3f}", *(_cell(_metric(r, k)) for k in SUMMARY_METRICS)])
    summ = summary_rows(rows)
    cols = [*grid_keys, "instances", "passed", "failed", "errors", "diverged",
            *(f"{k} p{q}" for k in SUMMARY_METRICS for q in PERCENTILES)]
    scsv = out / "summary.csv"
    with scsv.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for s in summ:
            w.writerow([_cell(s.get(c)) for c in cols])
    md = out / "summary.md"
    md.write_text(_markdown(summ, grid_keys, title))
    return [res, scsv, md]


def _cell(v: Any) -> Any:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return ""
    return repr(v) if isinstance(v, float) else v


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _markdown(summ: Sequence[dict[str, Any]], grid_keys: Sequence[str], title: str) -> str:
    shown = ("position_rms", "position_max", "attitude_max_after_1s", "iadu_torque")
    head = [*grid_keys, "n", "pass", "fail", "error", "lost",
            *(f"{k} p5/p50/p95" for k in shown)]
    lines = [f"# Sweep: {title}", "", "| " + " | ".join(head) + " |",
             "|" + " --- |" * len(head)]
    for s in summ:
        cells = [_fmt(s.get(k)) for k in grid_keys]
        cells += [str(s["instances"]), str(s["passed"]), str(s["failed"]), str(s["errors"]),
                  str(s["diverged"])]
        cells += [" / ".join(_fmt(s[f"{k} p{q}"]) for q in PERCENTILES) for k in shown]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "fail: a criterion failed; error: the instance could not be flown (see "
              "results.csv); lost: the vehicle was lost. Percentiles over the instances "
              "of a row (its seeds); every metric in summary.csv, definitions in "
              "docs/metrics.md.", ""]
    return "\n".join(lines)


def run_sweep(path: str | Path, out: Path, seeds: int | None = None, jobs: int | None = None,
              scheduler: str | None = None, in_process: bool = False,
              on_row: Callable[[dict[str, Any]], None] | None = None,
              on_start: Callable[[int], None] | None = None) -> list[dict[str, Any]]:
    """Expand, validate, fly every instance, write the tables; the rows (index order).

    ``on_start(n)`` is called once every instance is valid, ``on_row(row)`` as each ends.
    """
    base, instances = expand(path, seeds)
    validate(instances, out / "instances", Path(path))
    note = seed_note(base, len({i.seed for i in instances}), in_process)
    if note:
        print(f"fomav sweep: note: {note}", file=sys.stderr)
    stream = (run_dask(instances, in_process, scheduler) if scheduler
              else run_local(instances, in_process, jobs))
    if on_start is not None:
        on_start(len(instances))
    rows: list[dict[str, Any]] = []
    for row in stream:
        rows.append(row)
        if on_row is not None:
            on_row(row)
    grid_keys = list(base.sweep.grid) if base.sweep else []
    write_tables(out, rows, grid_keys, f"{base.name} ({len(instances)} instances, "
                 f"{'in-process' if in_process else 'SITL lockstep'})")
    return sorted(rows, key=lambda r: r["index"])


def seed_note(base: Scenario, n_seeds: int, in_process: bool) -> str | None:
    """A line when the seeds of an in-process sweep fly identical runs, else None.

    In process the seed drives only the disturbance list's noise and Dryden
    entries (sensors and link faults act in the SITL pair alone).
    """
    if not in_process or n_seeds < 2 or check_sim_side(base).disturbances.seeded:
        return None
    return (f"{base.source}: in process the seed changes nothing in this file (no noise or "
            f"dryden disturbance; sensor noise and link faults act only in SITL): its "
            f"{n_seeds} seeds fly identical runs; drop --in-process for seeded sensors")


def progress_bar(total: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="run", file=sys.stderr, leave=False)
