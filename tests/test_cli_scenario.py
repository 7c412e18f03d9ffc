"""The real CLI in a subprocess: `fomav scenario run`, `fomav tune`, bad input -> exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from support import SHORT

pytestmark = pytest.mark.sitl

ROOT = Path(__file__).resolve().parents[1]
VEHICLE = ROOT / "scenarios" / "vehicles" / "paper-quad.yaml"
GAINS = ROOT / "fomav" / "control" / "gains"



def fomav(*args: str, timeout: float = 120, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fomav", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd)


def run(tmp_path: Path, *args: str, plots: bool = False, **kw) -> subprocess.CompletedProcess:
    """``fomav scenario run ARGS`` with a fresh run folder under ``tmp_path``."""
    out = tmp_path / f"run{len(list(tmp_path.glob('run*')))}"
    extra = () if plots else ("--no-plots",)
    return fomav("scenario", "run", *args, "--out", str(out), *extra, **kw)


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def assert_one_line_error(p: subprocess.CompletedProcess, *needles: str) -> None:
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, p.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


@pytest.mark.parametrize("controller", ["foritsm", "feng2014", "pid"])
def test_json_output_has_every_metric(tmp_path, controller):
    p = run(tmp_path, str(write(tmp_path, SHORT)), "--in-process",
              "--controller", controller, "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    m = out["metrics"]
    axes = {"x", "y", "z", "phi", "theta", "psi"}
    for kind in ("ise", "iae", "itae"):
        assert set(m[kind]) == axes and all(v >= 0 for v in m[kind].values())
    for key in ("iadu_thrust", "iadu_torque", "position_rms", "position_max",
                "settling_time", "sigma_max_after_1s", "attitude_max_after_1s"):
        assert key in m
    assert (m["sigma_max_after_1s"] is None) == (controller == "pid")
    assert out["controller"] == controller and out["passed"] is True
    assert out["run"]["duration"] == pytest.approx(1.5)
    assert "s sim" not in p.stderr  # ~10 ms of flight: shorter than the bar's delay


def test_text_table_and_failing_criteria_exit_1(tmp_path):
    text = SHORT.replace("max_position_rms: 10.0", "max_position_rms: 1.0e-6")
    p = run(tmp_path, str(write(tmp_path, text)), "--in-process",
              "--controller", "pid", "--no-progress")
    assert p.returncode == 1
    assert "ISE" in p.stdout and "FAIL max_position_rms" in p.stdout
    assert "criteria failed: max_position_rms" in p.stderr


def test_gains_file_option(tmp_path):
    gains = write(tmp_path, "MPC_XY_P: 0.5\n", "g.yaml")
    p = run(tmp_path, str(write(tmp_path, SHORT)), "--in-process",
              "--controller", "pid", "--gains", str(gains), "--json", "--no-progress")
    assert p.returncode == 0, p.stderr
    base = run(tmp_path, str(write(tmp_path, SHORT)), "--in-process",
                 "--controller", "pid", "--json", "--no-progress")
    # a different position gain flies a different flight
    assert json.loads(p.stdout)["metrics"]["ise"]["x"] != \
        json.loads(base.stdout)["metrics"]["ise"]["x"]


def test_without_in_process_flies_the_sitl_pair(tmp_path):
    """The default transport is the SITL pair: same metric keys, a flight of the same shape."""
    path = write(tmp_path, SHORT)
    common = ("--controller", "pid", "--json", "--no-progress")
    sitl = run(tmp_path, str(path), *common, "--no-log")
    assert sitl.returncode == 0, sitl.stderr
    local = run(tmp_path, str(path), "--in-process", *common)
    a, b = json.loads(sitl.stdout)["metrics"], json.loads(local.stdout)["metrics"]
    assert a.keys() == b.keys()
    # Sensors and estimator on in SITL, from a cold estimator: over 1.5 s the start-up
    # transient (first GPS fixes) dominates (measured 0.23 m against 0.07 m in process).
    assert b["position_rms"] < a["position_rms"] < 0.5


def test_speed_paces_a_lockstep_flight_without_changing_it(tmp_path):
    """`--speed` in lockstep, as `fomav sitl --speed` and PX4's PX4_SIM_SPEED_FACTOR: at most
    that many times real time, and the same flight bit for bit."""
    path = write(tmp_path, SHORT)
    common = ("--controller", "pid", "--json", "--no-progress", "--no-log")
    paced = run(tmp_path, str(path), *common, "--speed", "1")
    assert paced.returncode == 0, paced.stderr
    fast = run(tmp_path, str(path), *common)
    a, b = json.loads(paced.stdout), json.loads(fast.stdout)
    assert a["metrics"] == b["metrics"] and a["transport"] == "sitl-lockstep"
    assert a["run"]["wall_time"] >= 0.95 * 1.5  # paced: unpaced it takes a fraction of that
    assert b["run"]["wall_time"] < 0.95 * 1.5
    # the same pace from the file (`speed` with `mode: lockstep`)
    by_file = run(tmp_path, str(write(tmp_path, SHORT + "speed: 1\n", "paced.yaml")), *common)
    c = json.loads(by_file.stdout)
    assert c["metrics"] == b["metrics"] and c["run"]["wall_time"] >= 0.95 * 1.5


BAD_SCENARIOS = [
    (None, ["nope.yaml", "not found"]),
    ("name: [x\n", ["s.yaml:2", "not valid YAML"]),
    (SHORT + "colour: red\n", ["s.yaml:8", "'colour'", "unknown key"]),
    (SHORT.replace("duration: 1.5", "duration: [1]"), ["s.yaml:2", "'duration'", "number"]),
    (SHORT.replace("duration: 1.5", "duration: -3"), ["'duration'", "> 0"]),
    (SHORT + "rates: {physics: 1000, control: 3000}\n", ["rates.control", "<= 1000"]),
    (SHORT + "disturbances:\n  - {type: gust, axis: x}\n", ["s.yaml", "disturbances[0].type"]),
    (SHORT + "controller: {name: nosuch.module:Thing}\n", ["nosuch.module"]),
    (SHORT + "sensors:\n  faults:\n    - {type: stuck, sensor: gyro, start: 1, end: 3}\n"
     "    - {type: dropout, sensor: gyro, start: 2, end: 4}\n",
     ["s.yaml:11", "sensors.faults[1]", "overlaps"]),
    (SHORT + "vehicle_overrides: {mass: heavy}\n", ["s.yaml:8", "vehicle_overrides.mass"]),
]


@pytest.mark.parametrize("text,needles", BAD_SCENARIOS, ids=[n[-1] for _, n in BAD_SCENARIOS])
def test_bad_scenario_exit_2_one_line(tmp_path, text, needles):
    path = tmp_path / "nope.yaml" if text is None else write(tmp_path, text)
    p = run(tmp_path, str(path), "--in-process", "--no-progress")
    assert_one_line_error(p, *needles)


def _foritsm_gains() -> dict:
    return yaml.safe_load((GAINS / "foritsm.yaml").read_text())


def _bad_gains() -> list[tuple[str, list[str]]]:
    unknown = _foritsm_gains()
    unknown["axes"]["x"] = dict(unknown["axes"]["x"], kapa1=1.0)
    wrong_type = _foritsm_gains()
    wrong_type["axes"]["z"] = dict(wrong_type["axes"]["z"], kappa1="fast")
    out_of_range = _foritsm_gains()
    out_of_range["axes"]["phi"] = dict(out_of_range["axes"]["phi"], mu=7.0)
    return [
        ("missing", ["g.yaml", "not found"]),
        ("axes: {x: [unclosed\n", ["g.yaml", "not valid YAML"]),
        (yaml.safe_dump(unknown), ["g.yaml", "axes.x.kapa1"]),
        (yaml.safe_dump(wrong_type), ["g.yaml", "axes.z.kappa1"]),
        (yaml.safe_dump(out_of_range), ["g.yaml", "axes.phi.mu"]),
    ]


@pytest.mark.parametrize("case", range(5), ids=["missing", "not-yaml", "unknown-key",
                                                 "wrong-type", "out-of-range"])
def test_bad_gains_exit_2_one_line(tmp_path, case):
    text, needles = _bad_gains()[case]
    gains = tmp_path / "g.yaml"
    if text != "missing":
        gains.write_text(text)
    p = run(tmp_path, str(write(tmp_path, SHORT)), "--in-process",
              "--controller", "foritsm", "--gains", str(gains), "--no-progress")
    assert_one_line_error(p, *needles)


def test_tune_writes_gains_with_header(tmp_path):
    p = fomav("tune", "--controller", "pid", "--budget", "4", "--horizon", "0.5",
              "--gains-dir", str(tmp_path))
    assert p.returncode == 0, p.stderr
    text = (tmp_path / "pid.yaml").read_text()
    assert text.startswith("# Tuned by `fomav tune`") and "Nelder-Mead" in text
    tuned, stored = yaml.safe_load(text), yaml.safe_load((GAINS / "pid.yaml").read_text())
    assert set(tuned) == set(stored)  # same structure
    assert tuned["MC_PITCH_P"] == tuned["MC_ROLL_P"]  # symmetric axes tied
    assert "wrote" in p.stdout


def test_tune_bad_budget():
    assert_one_line_error(fomav("tune", "--budget", "1"), "--budget")
