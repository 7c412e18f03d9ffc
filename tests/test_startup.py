"""What the SITL pair loads to start: only what the run needs (docs/sitl.md, "Start-up").

The pair's two children run for real with ``PYTHONPROFILEIMPORTTIME=1`` (inherited), so
each prints every module it imports; the parent of ``fomav sitl`` is checked up to the
moment it would spawn them.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fomav.scenario.sitl_runner import Pair, PairConfig

pytestmark = pytest.mark.sitl

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios" / "paper-nominal.yaml"

# loaded only for a flight log, a --record file, GCS/offboard links, or figures
FC_NOT_NEEDED = {"mcap", "zstandard", "lz4", "orjson", "fomav.log.mcapio", "fomav.log.writer",
                 "fomav.fc.logtopics", "fomav.fc.logpipe", "fomav.fc.flightlog",
                 "fomav.fc.record", "fomav.gcs.server", "fomav.gcs.link", "scipy",
                 "matplotlib", "pandas"}


def _imported(lines: list[str]) -> set[str]:
    """Module names in ``-X importtime`` lines (``import time: self | cumulative | name``)."""
    return {ln.rsplit("|", 1)[1].strip() for ln in lines
            if ln.startswith("import time:") and "imported package" not in ln}


def test_the_pair_without_log_record_or_links_loads_none_of_them(monkeypatch) -> None:
    monkeypatch.setenv("PYTHONPROFILEIMPORTTIME", "1")
    with Pair(PairConfig(scenario=NOMINAL, duration=0.1, echo=False)) as pair:
        assert pair.wait(60)
    assert pair.fc is not None and pair.sim is not None
    assert (pair.sim.proc.returncode, pair.fc.proc.returncode) == (0, 0), pair.fc.err_lines[-3:]
    fc, sim = _imported(pair.fc.err_lines), _imported(pair.sim.err_lines)
    assert {"fomav.fc.process", "numpy", "pymavlink.dialects.v20.common"} <= fc  # it did run
    assert fc & FC_NOT_NEEDED == set()
    assert "sim.server" in sim and sim & {"fomav", "scipy", "matplotlib", "pandas"} == set()


def test_a_lockstep_fc_with_its_log_leaves_the_writers_side_to_the_writer(tmp_path,
                                                                         monkeypatch) -> None:
    """The FC packs records and forks the writer; building topics and the MCAP file is
    the writer's (imported there, after the flight), so the FC loads none of it."""
    monkeypatch.setenv("PYTHONPROFILEIMPORTTIME", "1")
    log = tmp_path / "f.mcap"
    with Pair(PairConfig(scenario=NOMINAL, duration=0.1, echo=False, log=log)) as pair:
        assert pair.wait(60)
    assert pair.fc is not None and pair.fc.proc.returncode == 0, pair.fc.err_lines[-3:]
    fc = _imported(pair.fc.err_lines)
    assert {"fomav.fc.flightlog", "fomav.fc.logpipe", "fomav.fc.logspool"} <= fc
    writer_side = {"mcap", "zstandard", "lz4", "fomav.log.mcapio", "fomav.log.writer",
                   "fomav.fc.logtopics"}
    assert fc & writer_side == set()
    from fomav.log.tools import info

    assert info(log)["complete"]  # and the writer built the file


def test_fomav_sitl_checks_its_options_without_numpy_or_mavlink() -> None:
    # everything `fomav sitl` does before it spawns the pair, in a fresh interpreter
    code = ("import sys\n"
            "from fomav.cli import build_parser\n"
            "from fomav.commands.sitl import _config\n"
            f"args = build_parser('sitl').parse_args(['sitl', '--scenario', {str(NOMINAL)!r},\n"
            "                                         '--no-log'])\n"
            "cfg = _config(args)\n"
            "heavy = {'numpy', 'pymavlink', 'mavshared.codec', 'fomav.gcs.attach',\n"
            "         'fomav.control.stack', 'fomav.fc.flightlog'}\n"
            "print('LOADED', sorted(heavy & set(sys.modules)), cfg.sim_extra)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       timeout=60)
    assert "LOADED [] ['--no-ground']" in p.stdout, p.stderr


# an in-process run needs numpy, the model, the stack and tqdm (its progress bar, which loads
# importlib.metadata); none of these (numpy.random: the nominal scenario has no noise, wind or
# random disturbance; multiprocessing: the bar's lock is a thread lock)
IN_PROCESS_NOT_NEEDED = {"scipy", "numpy.random", "multiprocessing",
                         "matplotlib", "pymavlink", "mcap", "zstandard", "orjson",
                         "fomav.fc.logspool", "fomav.scenario.plots", "fomav.scenario.figworker",
                         "fomav.scenario.sitl_runner"}


def test_an_in_process_run_loads_no_log_mavlink_or_figures(tmp_path) -> None:
    """``fomav scenario run --in-process --no-plots`` to exit: the flight (~0.1 s) ends
    before its progress bar is due, so not even the bar's library (tqdm) loads."""
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-X", "importtime", "-m", "fomav", "scenario", "run",
                        str(NOMINAL), "--controller", "foritsm", "--in-process", "--no-plots",
                        "--out", str(out)], capture_output=True, text=True, cwd=ROOT,
                       timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    loaded = _imported(p.stderr.splitlines())
    assert {"numpy", "fomav.scenario.inprocess", "fomav.fractional.operators"} <= loaded  # flown
    assert "s sim" not in p.stderr and (out / "metrics.json").exists()
    assert loaded & (IN_PROCESS_NOT_NEEDED | {"tqdm", "importlib.metadata"}) == set()
