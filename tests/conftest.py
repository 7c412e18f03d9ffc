"""Suite-wide set-up: each pytest-xdist worker gets a core of its own.

``make test`` runs the suite on two workers (``pytest -n 2``). A SITL pair started
by a test takes the placement of the process that starts it
(``fomav.scenario.sitl_runner.PairConfig.one_core``): on a worker pinned to one
core both processes share that core without spinning, as in a sweep worker, so two
workers' pairs never spin against each other. A lockstep flight is the same bit for
bit in either placement. Without xdist nothing is pinned.
"""

from __future__ import annotations

import os


def pytest_configure(config) -> None:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")  # "gw0", "gw1", ...
    if not worker.startswith("gw") or not hasattr(os, "sched_setaffinity"):
        return
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[int(worker[2:]) % len(cpus)]})
