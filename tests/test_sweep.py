"""`fomav sweep`: tiny sweeps on local worker processes, a Dask LocalCluster, SITL pairs.

Kept tiny (2 cores): 1 s flights, 2-8 instances.
"""

from __future__ import annotations

import contextlib
import csv
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from fomav.errors import UserError
from fomav.scenario import sweep
from fomav.scenario.sweep import expand, run_sweep, seed_note, summary_rows

ROOT = Path(__file__).resolve().parents[1]
VEHICLE = ROOT / "scenarios" / "vehicles" / "paper-quad.yaml"

SWEEP = f"""\
name: tiny
duration: 1.0
seed: 10
vehicle: {VEHICLE}
initial_state: {{position: [0.9, 0.1, 0.9]}}
reference: {{type: helix, radius: 1, omega: 0.5, z0: 1, climb: 0.1}}
disturbances:
  - {{type: sinusoids, axis: x, terms: [{{amp: 1.0, freq: 4}}]}}
criteria: {{max_position_rms: 0.15}}
sweep:
  seeds: 2
  grid:
    controller: [foritsm, pid]
    "disturbances[0].terms[0].amp": [0.0, 8.0]
"""


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def fomav(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fomav", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def test_expand_grid_times_seeds(tmp_path):
    base, instances = expand(write(tmp_path, SWEEP))
    assert len(instances) == 8 and base.name == "tiny"
    points = [dict(i.point) for i in instances]
    assert points[0] == {"controller": "foritsm", "disturbances[0].terms[0].amp": 0.0}
    assert [i.seed for i in instances[:2]] == [10, 11]
    assert "sweep" not in instances[0].text and "amp: 8.0" in instances[-1].text
    _, more = expand(write(tmp_path, SWEEP), seeds=3)
    assert len(more) == 12


@pytest.mark.sitl
def test_local_sweep_in_process_tables_and_failures(tmp_path):
    out = tmp_path / "sw"
    p = fomav("sweep", str(write(tmp_path, SWEEP)), "--in-process", "--out", str(out),
              "--jobs", "2", "--no-progress")
    assert p.returncode == 1, p.stderr  # the strong disturbance fails max_position_rms
    assert "8 instances" in p.stderr
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert len(rows) == 8 and len(list((out / "instances").glob("*.yaml"))) == 8
    by = {(r["controller"], r["disturbances[0].terms[0].amp"], r["seed"]): r for r in rows}
    # the in-process loop has ideal sensors and no noise: the seed does not matter there
    assert by[("pid", "0.0", "10")]["position_rms"] == by[("pid", "0.0", "11")]["position_rms"]
    # ... and the user is told so, once
    notes = [ln for ln in p.stderr.splitlines() if ln.startswith("fomav sweep: note:")]
    assert len(notes) == 1 and "the seed changes nothing in this file" in notes[0]
    assert "its 2 seeds fly identical runs" in notes[0]
    assert float(by[("pid", "8.0", "10")]["ise.x"]) > 2 * float(by[("pid", "0.0", "10")]["ise.x"])
    summary = list(csv.DictReader((out / "summary.csv").open()))
    assert len(summary) == 4
    for s in summary:
        assert s["instances"] == "2"
        assert int(s["passed"]) + int(s["failed"]) + int(s["errors"]) == 2
        assert float(s["position_rms p5"]) <= float(s["position_rms p50"]) \
            <= float(s["position_rms p95"])
    strong = [s for s in summary if s["disturbances[0].terms[0].amp"] == "8.0"]
    assert all(s["failed"] == "2" for s in strong)
    md = (out / "summary.md").read_text()
    assert "| controller | disturbances[0].terms[0].amp |" in md and "p5/p50/p95" in md
    assert "# Sweep: tiny" in p.stdout


def test_seed_note_only_where_the_seed_changes_nothing(tmp_path):
    """Noise or Dryden entries follow the seed in process; SITL and one seed need no note."""
    plain, _ = expand(write(tmp_path, SWEEP))
    assert seed_note(plain, 2, in_process=True) is not None
    assert seed_note(plain, 2, in_process=False) is None
    assert seed_note(plain, 1, in_process=True) is None
    noisy = SWEEP.replace("criteria:", "  - {type: noise, axis: z, sigma: 0.3, bandwidth: 2}\n"
                          "criteria:")
    base, _ = expand(write(tmp_path, noisy, "noisy.yaml"))
    assert seed_note(base, 2, in_process=True) is None
    gusts, _ = expand(ROOT / "scenarios" / "wind-dryden-gusts.yaml")
    assert seed_note(gusts, 3, in_process=True) is None


@pytest.mark.sitl
def test_sitl_sweep_seeds_change_the_noise(tmp_path):
    """Two lockstep pairs in parallel (one core each): different seeds, different flights."""
    text = SWEEP.replace("controller: [foritsm, pid]", "controller: [pid]").replace(
        "[0.0, 8.0]", "[0.0]")
    rows = run_sweep(write(tmp_path, text), tmp_path / "out", jobs=2)
    assert [r["error"] for r in rows] == [None, None]
    assert [r["seed"] for r in rows] == [10, 11]
    a, b = (r["metrics"]["ise"]["x"] for r in rows)
    assert a != b  # sensor noise follows the seed
    assert rows[0]["metrics"]["duration_flown"] == pytest.approx(1.0)


@pytest.mark.sitl
def test_sweep_on_a_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")  # the 'dask' extra (in 'test' too)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                                  dashboard_address=None) as cluster:
        p = fomav("sweep", str(write(tmp_path, SWEEP)), "--in-process", "--seeds", "1",
                  "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "d"),
                  "--no-progress")
    assert p.returncode == 1, p.stderr
    rows = list(csv.DictReader((tmp_path / "d" / "results.csv").open()))
    assert len(rows) == 4 and all(r["error"] == "" for r in rows)
    local = list(csv.DictReader(open(_local_reference(tmp_path))))
    # same instances, same numbers, whichever executor flew them
    assert [r["position_rms"] for r in rows] == [r["position_rms"] for r in local]


def test_a_scheduler_address_where_a_silent_server_listens_is_a_user_error(monkeypatch):
    """Dask waits for a scheduler's handshake without a bound (a web server, say, waits
    for a request line that never comes); the sweep gives up on it."""
    pytest.importorskip("distributed")
    monkeypatch.setattr(sweep, "DASK_CONNECT_S", 1.0)
    listener = socket.create_server(("127.0.0.1", 0))
    accepted: list[socket.socket] = []

    def accept() -> None:
        with contextlib.suppress(OSError):
            while True:
                accepted.append(listener.accept()[0])

    threading.Thread(target=accept, daemon=True).start()
    address = f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    try:
        with pytest.raises(UserError, match=f"--scheduler {address}: what answers there is "
                                            "not a Dask scheduler .no handshake within 2 s"):
            sweep.run_dask([], True, address)
    finally:  # the closed sockets end Dask's wait in the abandoned thread
        listener.close()
        for conn in accepted:
            conn.close()


def _local_reference(tmp_path: Path) -> Path:
    run_sweep(write(tmp_path, SWEEP, "l.yaml"), tmp_path / "l", seeds=1, jobs=1,
              in_process=True)
    return tmp_path / "l" / "results.csv"


BAD = [
    (SWEEP.replace('"disturbances[0].terms[0].amp"', '"disturbances[3].terms[0].amp"'),
     "disturbances[3] does not exist"),
    (SWEEP.replace("[0.0, 8.0]", "[0.0, fast]"), "sweep instance 0002"),
    (SWEEP.replace("[foritsm, pid]", "[foritsm, nosuch]"), "nosuch"),
]


@pytest.mark.sitl
@pytest.mark.parametrize("text,needle", BAD, ids=["missing-path", "bad-value", "bad-controller"])
def test_bad_sweep_exit_2_before_anything_flies(tmp_path, text, needle):
    out = tmp_path / "sw"
    p = fomav("sweep", str(write(tmp_path, text)), "--in-process", "--out", str(out),
              "--no-progress")
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1 and needle in lines[0], p.stderr
    assert not (out / "results.csv").exists()


def test_summary_counts_errors_separately():
    rows = [{"index": 0, "point": {"c": 1}, "passed": True, "failed": [], "error": None,
             "metrics": {"position_rms": 0.1, "diverged": False}},
            {"index": 1, "point": {"c": 1}, "passed": False, "failed": ["x"], "error": None,
             "metrics": {"position_rms": 0.3, "diverged": True}},
            {"index": 2, "point": {"c": 1}, "passed": False, "failed": [], "error": "boom",
             "metrics": None}]
    (s,) = summary_rows(rows)
    assert (s["instances"], s["passed"], s["failed"], s["errors"], s["diverged"]) == (3, 1, 1,
                                                                                      1, 1)
    assert s["position_rms p50"] == pytest.approx(0.2)  # over the instances that flew


def test_seeds_option_must_be_positive(tmp_path):
    with pytest.raises(UserError, match="--seeds"):
        expand(write(tmp_path, SWEEP), seeds=0)
