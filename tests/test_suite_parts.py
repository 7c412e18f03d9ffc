"""``make test``'s parts: the real-time ones collect only the files that say ``mark.realtime``
(Makefile ``RT_FILES``), so a real-time test marked some other way must fail the run
(tests/conftest.py), not run in no part."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _collect(tmp: Path, test_text: str) -> subprocess.CompletedProcess:
    tests = tmp / "tests"
    tests.mkdir()
    shutil.copy(ROOT / "tests" / "conftest.py", tests / "conftest.py")
    (tests / "test_x.py").write_text(test_text)
    (tmp / "pytest.ini").write_text("[pytest]\nmarkers =\n    realtime: wall clock\n")
    return subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q",
                           "-p", "no:cacheprovider", "tests"], cwd=tmp, capture_output=True,
                          text=True, timeout=120)


def test_a_realtime_test_whose_file_never_says_so_fails_the_collection(tmp_path) -> None:
    p = _collect(tmp_path, "import pytest\n\n@getattr(pytest.mark, 'real' + 'time')\n"
                           "def test_hidden():\n    pass\n")
    assert p.returncode == 4, p.stdout + p.stderr
    assert "test_x.py::test_hidden: realtime, but its file never says mark.realtime" \
        in p.stdout + p.stderr


def test_a_marked_realtime_test_collects(tmp_path) -> None:
    p = _collect(tmp_path, "import pytest\n\n@pytest.mark.realtime\ndef test_seen():\n"
                           "    pass\n")
    assert p.returncode == 0 and "test_x.py::test_seen" in p.stdout, p.stdout + p.stderr

