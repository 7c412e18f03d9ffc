"""A researcher's controller with the mistakes a new user makes: each is one line, none passes.

The controllers below are loaded by import path (``test_controller_mistakes:Class``)
by the real CLI and by the SITL flight-controller process, as a user's would be.
A command the stack cannot fly ends the run at that step and fails every
criterion (``controller_output`` first); a class that cannot be built as the
stack builds it is a one-line error before anything flies.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fomav.control import default_gains, load_controller
from fomav.control.airframe import load_airframe
from fomav.control.base import Command, Reference, VehicleState
from fomav.control.check import ControllerFault
from fomav.control.pid import CascadedPid
from fomav.control.stack import ControlStack
from fomav.errors import UserError
from fomav.scenario.inprocess import run_in_process
from fomav.scenario.metrics import check_criteria, compute_metrics
from fomav.scenario.schema import load_scenario

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
TAKEOFF = ROOT / "scenarios" / "takeoff-land.yaml"
AF = load_airframe()
DT = 0.002


class _Pid:
    """The built-in PID (a final compiled class: composed, not subclassed)."""

    name = "broken"

    def __init__(self, airframe, gains, dt) -> None:
        self.inner = CascadedPid(airframe, default_gains("pid"), dt)

    def reset(self) -> None:
        self.inner.reset()


class NanThrust(_Pid):
    """Every command's thrust is NaN (the run used to pass no_divergence and lands_within)."""

    def update(self, state, ref):
        cmd = self.inner.update(state, ref)
        cmd.thrust = math.nan
        return cmd


class LateNanTorque(_Pid):
    """Flies well for 1 s, then a NaN pitch torque."""

    def update(self, state, ref):
        cmd = self.inner.update(state, ref)
        if state.t >= 1.0:
            cmd.torque = (cmd.torque[0], math.nan, cmd.torque[2])
        return cmd


class ReturnsTuple(_Pid):
    """``update`` returns ``(thrust, torque)`` instead of a Command."""

    def update(self, state, ref):
        cmd = self.inner.update(state, ref)
        return cmd.thrust, cmd.torque


class OneArgument:
    """``__init__(self, airframe)``: not the documented ``(airframe, gains, dt)``."""

    def __init__(self, airframe) -> None:
        self.airframe = airframe

    def reset(self) -> None:
        pass

    def update(self, state, ref):
        return Command(4.77, (0.0, 0.0, 0.0))


class UpdateWithoutRef(_Pid):
    def update(self, state):  # the stack calls update(state, ref)
        return self.inner.update(state, Reference())


def _env() -> dict[str, str]:
    path = os.pathsep.join(p for p in (str(HERE), os.environ.get("PYTHONPATH")) if p)
    return dict(os.environ, PYTHONPATH=path, MPLBACKEND="Agg")


def _fomav(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fomav", *args], env=_env(), cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def _fault_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if "controller test_controller_mistakes." in ln]


# --- in process ----------------------------------------------------------------------------

@pytest.mark.sitl
def test_nan_thrust_fails_takeoff_land_in_process_with_one_line(tmp_path):
    """The CLI, in process: exit 1, every criterion failed, one line naming class, time, field."""
    p = _fomav("scenario", "run", str(TAKEOFF), "--in-process", "--controller",
               "test_controller_mistakes:NanThrust", "--json", "--no-plots", "--no-progress",
               "--out", str(tmp_path / "run"))
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr
    doc = json.loads(p.stdout)
    assert not doc["passed"] and not any(c["passed"] for c in doc["criteria"])
    names = [c["name"] for c in doc["criteria"]]
    assert names[:2] == ["no_divergence", "controller_output"]
    assert {"stays_airborne", "lands_within.time", "lands_within.distance"} <= set(names)
    (line,) = _fault_lines(p.stderr)
    assert "test_controller_mistakes.NanThrust" in line and "non-finite thrust" in line
    assert "t = 0.000 s" in line and "field thrust" in line
    assert doc["run"]["controller_fault"] == line.removeprefix("fomav: ")
    report = (tmp_path / "run" / "report.md").read_text()
    assert "**Controller fault**" in report and "FAILED: no_divergence, controller_output" in report


@pytest.mark.sitl
def test_a_tuple_from_update_is_one_line_not_a_traceback(tmp_path):
    p = _fomav("scenario", "run", str(TAKEOFF), "--in-process", "--controller",
               "test_controller_mistakes:ReturnsTuple", "--no-plots", "--no-progress",
               "--out", str(tmp_path / "run"))
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
    (line,) = _fault_lines(p.stderr)
    assert "returned a tuple" in line and "expected a fomav.control.base.Command" in line


def test_a_late_nan_torque_stops_the_run_at_that_step():
    """The per-step check (after the first command): the series end at the faulty step."""
    sc = load_scenario(TAKEOFF)
    r = run_in_process(sc, controller="test_controller_mistakes:LateNanTorque")
    fault = r.meta["controller_fault"]
    assert "LateNanTorque" in fault and "torque[1]" in fault and "t = 1.000 s" in fault
    assert r.t[-1] == pytest.approx(1.0 - DT) and r.diverged_at is None
    assert np.isfinite(r.thrust).all() and np.isfinite(r.torque).all()
    m = compute_metrics(r)
    assert not any(c.passed for c in check_criteria(m, sc.criteria, r))


# --- through the SITL pair -------------------------------------------------------------------

@pytest.mark.sitl
def test_nan_thrust_fails_takeoff_land_through_the_pair(tmp_path):
    """Real sim and FC processes: the FC stops at the fault, the runner scores the run failed."""
    p = _fomav("scenario", "run", str(TAKEOFF), "--controller",
               "test_controller_mistakes:NanThrust", "--json", "--no-plots", "--no-progress",
               "--out", str(tmp_path / "run"))
    assert p.returncode == 1, p.stderr
    doc = json.loads(p.stdout)
    assert not doc["passed"] and not any(c["passed"] for c in doc["criteria"])
    assert doc["run"]["fc"]["controller_fault"] == doc["run"]["controller_fault"]
    (line,) = _fault_lines(p.stderr)
    assert "NanThrust" in line and "field thrust" in line and "t = 3.000 s" in line  # armed at 3 s
    assert doc["run"]["duration"] < 4.0  # it stopped there, not at the scenario's 20 s


@pytest.mark.sitl
def test_fomav_sitl_reports_the_fc_exit_of_a_faulty_controller():
    """`fomav sitl`: the FC exits with code 5 and its line; the pair stops (exit 3)."""
    p = _fomav("sitl", "--scenario", str(TAKEOFF), "--lockstep", "--controller",
               "test_controller_mistakes:NanThrust", "--no-log", "--sim-bind", "127.0.0.1:0",
               "--no-gcs", "--no-offboard", timeout=60)
    assert p.returncode == 3, (p.stdout, p.stderr)
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("fomav: error:")]
    assert len(errors) == 1 and "fc exited with code 5" in errors[0]
    assert "NanThrust gave a non-finite thrust" in errors[0] and "Traceback" not in p.stderr


# --- before anything flies ------------------------------------------------------------------

@pytest.mark.sitl
def test_a_clone_named_fomav_on_pythonpath_is_one_line(tmp_path):
    """PYTHONPATH naming the folder that holds a clone called ``fomav``: what to do, exit 2."""
    (tmp_path / "fomav").symlink_to(ROOT, target_is_directory=True)
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    for argv in (["-m", "fomav", "--version"], ["-m", "fomav", "sitl", "--help"]):
        p = subprocess.run([sys.executable, *argv], env=env, cwd=tmp_path,
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and p.stdout == "", (p.stdout, p.stderr)
        (line,) = p.stderr.splitlines()
        assert line.startswith(f"fomav: error: the folder {tmp_path / 'fomav'} hides the "
                               "fomav package") and "set PYTHONPATH to that folder" in line


@pytest.mark.parametrize("cls,expected", [
    ("OneArgument", "class OneArgument must define __init__(self, airframe, gains, dt) "
                    "(fomav/control/base.py); its __init__ takes (self, airframe)"),
    ("UpdateWithoutRef", "class UpdateWithoutRef must define update(self, state, ref) "
                         "(fomav/control/base.py); its update takes (self, state)"),
])
def test_a_class_the_stack_cannot_call_is_one_line(cls, expected):
    with pytest.raises(UserError) as info:
        load_controller(f"test_controller_mistakes:{cls}", AF, DT)
    msg = str(info.value)
    assert msg == f"controller 'test_controller_mistakes:{cls}': {expected}"


def test_a_module_that_fails_to_import_is_one_line(tmp_path, monkeypatch):
    """A module that raises while it is imported: the line names the file and line."""
    (tmp_path / "mine.py").write_text("from fomav.control.pid import CascadedPid\n"
                                      "GAIN = 1.0 / 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(UserError) as info:
        load_controller("mine:Mine", AF, DT)
    msg = str(info.value)
    assert msg.startswith("controller 'mine:Mine': importing module 'mine' failed: ")
    assert "\n" not in msg and f"{tmp_path / 'mine.py'}:2" in msg


@pytest.mark.parametrize("cmd,field", [
    (Command(4.0, (0.0, 0.0)), "torque"),
    (Command(4.0, (0.0, 0.0, 0.0), internals=None), "internals"),  # type: ignore[arg-type]
    (Command("4", (0.0, 0.0, 0.0)), "thrust"),  # type: ignore[arg-type]
    (Command(4.0, (0.0, 0.0, 0.0), (0.0, math.inf, 0.0)), "attitude_target[1]"),
    (None, "type"),
])
def test_the_first_command_is_checked_in_full(cmd, field):
    class Fixed:
        def reset(self) -> None:
            pass

        def update(self, state, ref):
            return cmd

    stack = ControlStack(Fixed(), AF, DT)
    with pytest.raises(ControllerFault) as info:
        stack.update(VehicleState(t=0.5), Reference())
    assert info.value.field == field and info.value.t == 0.5
    assert f"(field {field};" in str(info.value) and "\n" not in str(info.value)

