"""Suite-wide set-up: each pytest-xdist worker gets a core of its own; real-time tests
live where the Makefile looks for them.

``make test`` runs the suite on two workers (``pytest -n 2``). A SITL pair started
by a test takes the placement of the process that starts it
(``fomav.scenario.sitl_runner.PairConfig.one_core``): on a worker pinned to one
core both processes share that core without spinning, as in a sweep worker, so two
workers' pairs never spin against each other. A lockstep flight is the same bit for
bit in either placement. Without xdist nothing is pinned.

``make test``'s real-time parts collect only the files whose text says
``mark.realtime`` (Makefile ``RT_FILES``): a ``realtime`` test marked some other way
would run in no part, so collecting one fails the run.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def pytest_configure(config) -> None:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")  # "gw0", "gw1", ...
    if not worker.startswith("gw") or not hasattr(os, "sched_setaffinity"):
        return
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[int(worker[2:]) % len(cpus)]})


def pytest_collection_modifyitems(config, items) -> None:
    said: dict[Path, bool] = {}
    for item in items:
        if item.get_closest_marker("realtime") is None:
            continue
        path = Path(str(item.fspath))
        if path not in said:
            said[path] = "mark.realtime" in path.read_text()
        if not said[path]:
            raise pytest.UsageError(f"{item.nodeid}: realtime, but its file never says "
                                    "mark.realtime: make test's real-time parts would skip it")
