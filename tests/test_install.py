"""What an install from a wheel (``pip install .``: no source tree) needs beyond the packages.

Building and installing a real wheel costs minutes of compiling; these tests hold the
parts it relies on instead: the data folders the wheel carries (pyproject.toml's
``data-files``) and how ``mavshared.datafiles`` finds them in an environment's prefix.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_carries_every_scenario_vehicle_and_tuning_file() -> None:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    shipped = {Path(f) for patterns in data["data-files"].values() for pattern in patterns
               for f in [p.relative_to(ROOT) for p in ROOT.glob(pattern)]}
    wanted = {p.relative_to(ROOT) for folder in ("scenarios", "tuning")
              for p in (ROOT / folder).rglob("*") if p.is_file()}
    assert wanted and wanted <= shipped, sorted(wanted - shipped)
    for target, patterns in data["data-files"].items():  # each to its own folder
        for pattern in patterns:
            assert target == "share/fomav/" + str(Path(pattern).parent)


def test_without_a_source_tree_the_data_come_from_the_prefix(tmp_path: Path) -> None:
    """A venv whose prefix holds share/fomav/scenarios, and mavshared without a tree."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True,
                   timeout=120)
    share = venv / "share" / "fomav" / "scenarios" / "vehicles"
    share.mkdir(parents=True)
    shutil.copy(ROOT / "scenarios" / "vehicles" / "paper-quad.yaml", share)
    site = tmp_path / "site"
    shutil.copytree(ROOT / "mavshared", site / "mavshared",
                    ignore=shutil.ignore_patterns("*.c", "*.so", "__pycache__"))
    code = "from mavshared.datafiles import data_dir; print(data_dir('scenarios'))"
    out = subprocess.run([str(venv / "bin" / "python"), "-c", code], cwd=tmp_path,
                         env={"PYTHONPATH": str(site)}, capture_output=True, text=True,
                         timeout=60, check=True).stdout.strip()
    assert Path(out) == venv / "share" / "fomav" / "scenarios"
    assert Path(out, "vehicles", "paper-quad.yaml").is_file()
