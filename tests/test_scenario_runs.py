"""`fomav scenario run` through the real SITL pair: run folder, determinism, comparison, Ctrl-C.

Every flight here is a real pair of processes over UDP (or the in-process loop
where only the runner's bookkeeping is under test); flights are short (1-3 s
simulated) to keep the file fast.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from support import default_sigint, wait_sim_progress

from fomav.scenario.metrics import compute_metrics
from fomav.scenario.schema import load_scenario
from fomav.scenario.sitl_runner import run_sitl

pytestmark = pytest.mark.sitl

ROOT = Path(__file__).resolve().parents[1]
VEHICLE = ROOT / "scenarios" / "vehicles" / "paper-quad.yaml"
FIGURES = ("position.png", "attitude.png", "errors.png", "path2d.png", "path3d.png",
           "controls.png", "sliding.png")

SHORT = f"""\
name: short
duration: 1.5
seed: 4
vehicle: {VEHICLE}
initial_state: {{position: [0.9, 0.1, 0.9]}}
reference: {{type: helix, radius: 1, omega: 0.5, z0: 1, climb: 0.1,
            yaw: {{amplitude: 0.5, omega: 0.5}}}}
criteria: {{max_position_rms: 10.0, rms: {{x: 5.0}}}}
"""


def fomav(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fomav", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_sitl_run_folder_has_log_metrics_figures_and_report(tmp_path):
    from fomav.log.reader import open_log

    out = tmp_path / "run"
    p = fomav("scenario", "run", str(write(tmp_path, SHORT)), "--out", str(out),
              "--controller", "foritsm")
    assert p.returncode == 0, p.stderr
    names = {f.name for f in out.iterdir()}
    assert {"flight.mcap", "metrics.json", "report.md", *FIGURES} <= names
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["passed"] is True and doc["transport"] == "sitl-lockstep"
    assert doc["seed"] == 4 and doc["wall_time"] > 0 and doc["command_line"][-4:] == [
        "--out", str(out), "--controller", "foritsm"]
    assert doc["versions"]["fomav"] and doc["versions"]["python"]
    for kind in ("ise", "iae", "itae", "rms", "max_error"):
        assert set(doc["metrics"][kind]) == {"x", "y", "z", "phi", "theta", "psi"}
    assert [c["name"] for c in doc["criteria"]] == ["no_divergence", "max_position_rms",
                                                    "rms.x"]
    report = (out / "report.md").read_text()
    for fig in FIGURES:
        assert f"({fig})" in report and (out / fig).stat().st_size > 10_000
    assert "PASSED" in report and "| x |" in report
    log = open_log(out / "flight.mcap")
    assert sum(1 for _ in log.decoded(["/fc/control"])) > 500  # 750 control steps flown
    assert "progress" not in p.stdout  # the FC's progress lines feed the bar, not stdout


def test_lockstep_is_bit_for_bit_reproducible_and_the_seed_matters(tmp_path):
    """Same file and seed -> identical metrics (sensor noise and Dryden turbulence on)."""
    text = SHORT + "disturbances:\n  - {type: dryden, intensity: severe, altitude: 5}\n"
    s = load_scenario(write(tmp_path, text))
    a, b = (json.dumps(compute_metrics(run_sitl(s)).to_dict()) for _ in range(2))
    assert a == b
    other = load_scenario(write(tmp_path, text.replace("seed: 4", "seed: 5"), "o.yaml"))
    c = json.dumps(compute_metrics(run_sitl(other)).to_dict())
    assert c != a


def test_comparison_of_three_controllers(tmp_path):
    out = tmp_path / "cmp"
    p = fomav("scenario", "run", str(write(tmp_path, SHORT)), "--in-process", "--out", str(out),
              "--controller", "foritsm,feng2014,pid", "--json", "--no-progress")
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert set(doc["runs"]) == {"foritsm", "feng2014", "pid"}
    for name in ("foritsm", "feng2014", "pid"):
        assert (out / name / "metrics.json").exists() and (out / name / "report.md").exists()
        assert doc["runs"][name]["controller"] == name
    rows = (out / "comparison.csv").read_text().splitlines()
    assert rows[0] == "metric,foritsm,feng2014,pid" and rows[1].startswith("passed,True")
    ise_x = next(r for r in rows if r.startswith("ise.x,")).split(",")[1:]
    assert [float(v) for v in ise_x] == [doc["runs"][n]["metrics"]["ise"]["x"]
                                         for n in ("foritsm", "feng2014", "pid")]
    md = (out / "comparison.md").read_text()
    assert "| ISE x [m² s] |" in md and "**" in md  # best value of each row in bold
    for fig in ("path2d_compare.png", "path3d_compare.png", "errors_compare.png",
                "controls_compare.png"):
        assert f"({fig})" in md and (out / fig).stat().st_size > 10_000
    # PID has no sliding variables: its folder has no sliding.png, FORITSM's has
    assert (out / "foritsm" / "sliding.png").exists()
    assert not (out / "pid" / "sliding.png").exists()


def test_ctrl_c_stops_cleanly_and_keeps_what_was_flown(tmp_path):
    out = tmp_path / "run"
    path = write(tmp_path, SHORT.replace("duration: 1.5", "duration: 120"))
    proc = subprocess.Popen([sys.executable, "-m", "fomav", "scenario", "run", str(path),
                             "--out", str(out), "--no-plots"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint)
    head = wait_sim_progress(proc, 1.5)  # the pair is flying
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    stderr = head + stderr
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["run"]["interrupted"] is True
    assert 1.0 < doc["metrics"]["duration_flown"] < 110
    assert (out / "flight.mcap").stat().st_size > 10_000
    # no process of the pair is left running
    left = subprocess.run(["pgrep", "-f", str(path)], capture_output=True, text=True)
    assert left.stdout.strip() == ""


def test_ctrl_c_in_process_keeps_what_was_flown(tmp_path):
    out = tmp_path / "run"
    path = write(tmp_path, SHORT.replace("duration: 1.5", "duration: 600"))
    proc = subprocess.Popen([sys.executable, "-m", "fomav", "scenario", "run", str(path),
                             "--in-process", "--out", str(out), "--no-plots", "--json"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint)
    head = wait_sim_progress(proc, 1.0)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    stderr = head + stderr
    assert proc.returncode == 130, stderr
    doc = json.loads(stdout)
    assert doc["run"]["interrupted"] is True and 0.5 < doc["run"]["duration"] < 500
    assert json.loads((out / "metrics.json").read_text())["metrics"]["duration_flown"] == \
        pytest.approx(doc["run"]["duration"], abs=0.01)


def test_mission_is_flown_by_the_commander_and_lands(tmp_path):
    s = load_scenario(ROOT / "scenarios" / "mission-survey.yaml")
    r = run_sitl(s, duration=29.0)  # of its 40 s: on the ground from 25.3 s (measured)
    m = compute_metrics(r)
    assert r.diverged_at is None and m.landed_at is not None
    assert m.landing_xy == pytest.approx((2.0, 2.0), abs=0.3)
    assert r.pos[:, 0].max() == pytest.approx(3.0, abs=0.3)  # reached the far waypoint
    assert r.pos[:, 2].max() == pytest.approx(2.5, abs=0.3)
    assert r.pos[0, 2] < 0.05  # started on the ground


def test_in_process_refuses_a_mission(tmp_path):
    out = tmp_path / "run"
    p = fomav("scenario", "run", str(ROOT / "scenarios" / "mission-survey.yaml"),
              "--in-process", "--out", str(out))
    assert p.returncode == 2 and "mission" in p.stderr and "Traceback" not in p.stderr
    assert not out.exists()  # nothing started, nothing written


@pytest.mark.parametrize("args,needle", [
    (["--controller", "foritsm,foritsm"], "each controller once"),
    (["--controller", "foritsm,nosuch"], "nosuch"),
    (["--controller", "foritsm,pid", "--gains", "g.yaml"], "--gains"),
    (["--speed", "0"], "must be in (0, 100]"),  # in lockstep it paces (test_cli_scenario)
    (["--in-process", "--speed", "2"], "SITL runs only"),
    (["--in-process", "--mode", "realtime"], "SITL runs only"),
])
def test_bad_options_exit_2_before_anything_starts(tmp_path, args, needle):
    out = tmp_path / "run"
    p = fomav("scenario", "run", str(write(tmp_path, SHORT)), "--out", str(out), *args)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and not out.exists()


def test_versions_are_what_importlib_metadata_reads():
    """metrics.json's versions come from the dist-info folders' names: the library's answer."""
    from importlib import metadata

    from fomav.scenario.runs import PACKAGES, installed_versions, versions

    found = versions()
    for name in PACKAGES:
        assert found[name] == metadata.version(name), name
    listed = installed_versions()
    for dist in metadata.distributions():  # every installed project, first on the path
        key = dist.metadata["Name"].replace("_", "-").replace(".", "-").lower()
        assert key in listed
    assert listed["pyyaml"] == metadata.version("PyYAML")
