"""The figure worker: same figures as drawing in process, falls back, never outlives the runner.

Real processes throughout (the worker is a fork of the test process, its helper a
fork of the worker); the run is a short in-process flight.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from support import ROOT, SHORT

from fomav.scenario import plots
from fomav.scenario.figworker import FigureWorker
from fomav.scenario.inprocess import run_in_process
from fomav.scenario.schema import load_scenario

SHORT_DISTURBED = SHORT.replace(
    "criteria:", "disturbances: [{type: step, axis: x, start: 0.5, value: 0.3}]\ncriteria:")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict:
    path = tmp_path_factory.mktemp("fw") / "short.yaml"
    path.write_text(SHORT_DISTURBED)
    scenario = load_scenario(path)
    return {c: run_in_process(scenario, controller=c) for c in ("foritsm", "pid")}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie has exited
        return f.read().split(")")[-1].split()[0] != "Z"


def test_worker_draws_what_plot_run_draws_in_the_same_order(runs, tmp_path: Path) -> None:
    local = plots.plot_run(runs["foritsm"], tmp_path / "local")
    with FigureWorker() as worker:
        worker.quiet()
        got = worker.plot_run(runs["foritsm"], tmp_path / "worker")
        pid_files = worker.plot_run(runs["pid"], tmp_path / "pid")  # a second job, no σ
        compare = worker.plot_comparison(runs, tmp_path / "cmp")
    assert [p.name for p in got] == [p.name for p in local]
    assert [p.name for p in local] == ["position.png", "attitude.png", "errors.png",
                                       "path2d.png", "path3d.png", "controls.png",
                                       "sliding.png", "disturbances.png"]
    assert all(p.parent == tmp_path / "worker" and p.stat().st_size > 10_000 for p in got)
    assert "sliding.png" not in {p.name for p in pid_files}
    assert [p.name for p in compare] == [p.name for p in plots.plot_comparison(
        runs, tmp_path / "cmp-local")]


def _pixels(path: Path) -> bytes:
    from PIL import Image

    with Image.open(path) as im:
        return im.convert("RGB").tobytes()


def test_a_reused_grid_draws_the_pixels_of_a_fresh_one(runs, tmp_path: Path) -> None:
    # one plot_run draws position, attitude and controls on one grid, and errors and
    # disturbances on another (with the event's line and label on each): each the same
    # pixels as drawn on a figure of its own; so for the worker's groups
    r = runs["foritsm"]
    together = plots.plot_run(r, tmp_path / "together")
    alone = [p for name in plots.FIGURES for p in plots.plot_run(r, tmp_path / "alone", [name])]
    with FigureWorker() as worker:
        grouped = worker.plot_run(r, tmp_path / "worker")
    assert [p.name for p in together] == [p.name for p in alone] == [p.name for p in grouped]
    assert {"disturbances.png", "controls.png"} <= {p.name for p in together}
    for a, b, c in zip(together, alone, grouped, strict=True):
        assert _pixels(a) == _pixels(b) == _pixels(c), a.name


def _niceness(pid: int) -> list[int]:
    """The nice value of each thread of ``pid`` (field 19 of /proc/PID/task/TID/stat)."""
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            out.append(int((task / "stat").read_text().split(")")[-1].split()[16]))
        except (FileNotFoundError, ProcessLookupError):  # the thread just ended
            pass
    return out


def _polled(check, seconds: float = 20.0) -> bool:
    end = time.monotonic() + seconds
    while not check():
        if time.monotonic() > end:
            return False
        time.sleep(0.01)
    return True


def test_the_worker_warms_up_unasked_and_quiet_drops_it_to_nice_19() -> None:
    with FigureWorker() as worker:
        pid = worker._proc.pid
        base = os.getpriority(os.PRIO_PROCESS, 0)  # the test's own (the worker's main thread)
        assert base < 19
        assert _polled(lambda: len(_niceness(pid)) == 2)  # the warm-up thread, at base
        assert _niceness(pid) == [base, base]
        worker.quiet()  # the import takes > 0.2 s: the thread is still there
        assert _polled(lambda: sorted(_niceness(pid)) == [base, 19], 5.0)
        assert _polled(lambda: "ft2font" in Path(f"/proc/{pid}/maps").read_text())
        assert _polled(lambda: _niceness(pid) == [base])  # done; drawing stays at base


def test_a_dead_worker_falls_back_to_drawing_here(runs, tmp_path: Path) -> None:
    worker = FigureWorker()
    os.kill(worker._proc.pid, signal.SIGKILL)
    worker._proc.join(5)
    files = worker.plot_run(runs["foritsm"], tmp_path / "fallback")
    worker.close()
    assert "position.png" in {p.name for p in files} and all(p.exists() for p in files)


def test_a_figure_that_fails_in_the_worker_raises_its_own_error_here(runs, tmp_path: Path
                                                                     ) -> None:
    broken = dataclasses.replace(runs["pid"], pos=runs["pid"].pos[:5])  # 5 rows, not 750
    with FigureWorker() as worker:
        with pytest.raises(ValueError):  # drawn again here: the usual traceback
            worker.plot_run(broken, tmp_path / "bad")
        assert worker.plot_run(runs["pid"], tmp_path / "after")  # the worker still serves


def test_worker_dies_with_a_killed_runner() -> None:
    code = ("import sys, time\n"
            "from fomav.scenario.figworker import FigureWorker\n"
            "w = FigureWorker(); print(w._proc.pid, flush=True); time.sleep(60)\n")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                         cwd=ROOT)
    worker = int(p.stdout.readline())
    assert _alive(worker)
    p.kill()
    p.wait(10)
    end = time.monotonic() + 20
    while _alive(worker) and time.monotonic() < end:
        time.sleep(0.05)
    assert not _alive(worker)


def test_the_runner_imports_no_plotting_or_unused_libraries(tmp_path: Path) -> None:
    # the whole `fomav scenario run` with figures, in a fresh interpreter: matplotlib only
    # ever loads in the worker, scipy and pandas nowhere
    (tmp_path / "s.yaml").write_text(SHORT)
    code = ("import sys\n"
            "from fomav.cli import main\n"
            f"code = main(['scenario', 'run', {str(tmp_path / 's.yaml')!r}, '--in-process',\n"
            f"             '--no-progress', '--json', '--out', {str(tmp_path / 'run')!r}])\n"
            "heavy = sorted({m.split('.')[0] for m in sys.modules}\n"
            "               & {'matplotlib', 'mpl_toolkits', 'PIL', 'scipy', 'pandas'})\n"
            "print('HEAVY', heavy, code)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       timeout=300)
    assert "HEAVY [] 0" in p.stdout, p.stderr
    assert (tmp_path / "run" / "sliding.png").stat().st_size > 10_000


def test_fomav_fc_loads_only_its_own_command() -> None:
    code = ("import sys\n"
            "from fomav.cli import main\n"
            "try:\n"
            "    main(['fc', '--help'])\n"
            "except SystemExit:\n"
            "    pass\n"
            "print('COMMANDS', sorted(m for m in sys.modules\n"
            "                         if m.startswith('fomav.commands.')))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       timeout=60)
    assert "COMMANDS ['fomav.commands.fc']" in p.stdout, p.stderr
    full = subprocess.run([sys.executable, "-m", "fomav", "--help"], capture_output=True,
                          text=True, cwd=ROOT, timeout=60)
    assert all(c in full.stdout for c in ("scenario", "sweep", "sitl", "fc", "log", "replay"))


def test_the_workers_lean_matplotlib_draws_the_pixels_of_the_usual_one(runs, tmp_path):
    """The worker's matplotlib, without the artists' generated ``set()`` docstrings
    (``lean_matplotlib``), and the usual import, each in a fresh process (a command run
    in this one may have made it lean): the same pixels."""
    import pickle

    import matplotlib.figure  # noqa: F401 (loaded here, whichever tests ran before)

    from fomav.plotting import lean_matplotlib

    assert not lean_matplotlib()  # matplotlib is loaded here: nothing changes
    data = tmp_path / "data.pkl"
    data.write_bytes(pickle.dumps(plots.figure_data(runs["foritsm"])))
    code = ("import pickle, sys\n"
            "from fomav.plotting import lean_matplotlib\n"
            "lean = sys.argv[3] == 'lean'\n"
            "assert lean_matplotlib() if lean else True\n"
            "from fomav.scenario import plots\n"
            "import matplotlib.lines\n"
            "assert ('Properties:' in (matplotlib.lines.Line2D.set.__doc__ or '')) != lean\n"
            "with open(sys.argv[1], 'rb') as f:\n"
            "    plots.plot_run(pickle.load(f), sys.argv[2])\n")
    for kind in ("usual", "lean"):
        subprocess.run([sys.executable, "-c", code, str(data), str(tmp_path / kind), kind],
                       cwd=ROOT, check=True, timeout=120)
    usual = sorted((tmp_path / "usual").glob("*.png"))
    assert len(usual) == 8
    for p in usual:
        assert _pixels(tmp_path / "lean" / p.name) == _pixels(p), p.name
