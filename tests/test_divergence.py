"""A flight whose model overflows: scored lost at the same time by every transport and build.

An angular acceleration of 1e300 rad/s² on φ from 0.5 s takes the state to inf in one step. The
in-process loop stops there (its lost rule fails on NaN); the simulator process stops
with exit 5 and one line (docs/sim.md, "Exit codes"), and the runner scores the flight
as lost, as it scores the in-process one. Plain Python's math raises where C's gives
inf or NaN; the model turns that into the same non-finite state.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from fomav.scenario.inprocess import run_in_process
from fomav.scenario.schema import load_scenario
from fomav.scenario.sitl_runner import run_sitl
from mavshared.compiled import ENV_PURE

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
LOST_AT = 0.502  # the step after the disturbance's start: the first non-finite state
OVERFLOW = {"type": "sinusoids", "axis": "phi", "start": 0.5, "end": 2,
            "terms": [{"amp": 1e300, "freq": 4, "fn": "sin"}]}


def _overflowing(tmp_path: Path) -> Path:
    tree = yaml.safe_load((SCENARIOS / "paper-nominal.yaml").read_text())
    tree.update(name="overflow", duration=2, disturbances=[OVERFLOW],
                vehicle=str(SCENARIOS / tree["vehicle"]))
    path = tmp_path / "overflow.yaml"
    path.write_text(yaml.safe_dump(tree))
    return path


def _fomav(*args: str, pure: bool = False) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != ENV_PURE}
    if pure:
        env[ENV_PURE] = "1"
    return subprocess.run([sys.executable, "-m", "fomav", *args], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=240)


@pytest.mark.sitl
def test_an_overflowing_flight_is_lost_at_the_same_step_in_sitl_and_in_process(tmp_path):
    s = load_scenario(_overflowing(tmp_path))
    ip = run_in_process(s)
    pair = run_sitl(s)
    assert ip.diverged_at == pytest.approx(LOST_AT) and pair.diverged_at == ip.diverged_at
    assert pair.meta["duration"] == pytest.approx(LOST_AT)  # the flight ended there
    for r in (ip, pair):
        assert np.all(np.isfinite(r.pos)) and np.all(np.isfinite(r.euler))


@pytest.mark.sitl
@pytest.mark.realtime
def test_an_overflowing_real_time_flight_is_lost_there_too(tmp_path):
    """Paced to the wall clock, the FC on its own clock: lost at the step after the FC's
    last controlled one, which may lag the sim's by a few steps on a loaded host."""
    r = run_sitl(load_scenario(_overflowing(tmp_path)), realtime=True)
    assert r.meta["transport"] == "sitl-realtime"
    assert 0.45 <= r.diverged_at <= LOST_AT + 1e-9
    assert np.all(np.isfinite(r.pos)) and np.all(np.isfinite(r.euler))


@pytest.mark.sitl
@pytest.mark.parametrize("transport", ["--in-process", "--no-log"])
def test_plain_python_scores_the_overflow_as_the_compiled_core(tmp_path, transport):
    """Both builds, in process and through the pair: lost at 0.502 s, no traceback."""
    scenario = _overflowing(tmp_path)
    for pure in (False, True):
        p = _fomav("scenario", "run", str(scenario), transport, "--json", "--no-plots",
                   "--no-progress", "--out", str(tmp_path / f"run-{pure}"), pure=pure)
        assert p.returncode == 1, p.stderr  # criteria failed
        assert "Traceback" not in p.stderr
        doc = json.loads(p.stdout)
        assert doc["metrics"]["diverged_at"] == pytest.approx(LOST_AT), pure
        failed = {c["name"] for c in doc["criteria"] if not c["passed"]}
        assert "no_divergence" in failed


@pytest.mark.sitl
def test_fomav_sitl_names_the_sims_line_not_its_stats(tmp_path):
    """`fomav sitl`: the sim exits 5 with its one line, which the error quotes (the stats
    line after it counts ``..._errors`` and is not the error)."""
    p = _fomav("sitl", "--scenario", str(_overflowing(tmp_path)), "--lockstep", "--no-log",
               "--sim-bind", "127.0.0.1:0", "--no-gcs", "--no-offboard")
    assert p.returncode == 3, (p.stdout, p.stderr)
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("fomav: error:")]
    assert len(errors) == 1 and "sim exited with code 5" in errors[0], p.stderr
    assert f"the vehicle's state is no longer finite at t = {LOST_AT:.3f} s" in errors[0]
    assert "stats" not in errors[0] and "Traceback" not in p.stderr
