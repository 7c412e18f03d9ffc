"""The compiled per-step core and its plain-Python source fly the same flights, bit for bit.

Each core module (``mavshared.compiled.CORE_MODULES``) has one source; Cython
compiles it where a C compiler is present and the interpreter runs it
otherwise or under ``FOMAV_PURE_PYTHON=1``. These tests start real
interpreters in both modes and compare what they compute.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from mavshared.compiled import CORE_MODULES, ENV_PURE, pure_python_forced, status
from tests.reference_runs import CONTROLLERS, PAPER

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = json.loads((ROOT / "tests" / "data" / "inprocess_reference.json").read_text())
SHORT = 6.0  # s: the horizon of the plain-Python flights (about 10 s of interpreter each)


def _env(pure: bool) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != ENV_PURE}
    if pure:
        env[ENV_PURE] = "1"
    env["PYTHONPATH"] = str(ROOT)
    return env


def _digests(pure: bool, duration: float | None) -> dict[str, dict]:
    code = ("import json, sys; from tests.reference_runs import digest, PAPER, CONTROLLERS; "
            "from mavshared.compiled import status; "
            f"d = {{f'{{s}}/{{c}}': digest(s, c, {duration!r}) "
            "for s in PAPER for c in CONTROLLERS}; "
            "json.dump({'status': status(), 'digests': d}, sys.stdout)")
    out = subprocess.run([sys.executable, "-c", code], env=_env(pure), cwd=ROOT,
                         capture_output=True, text=True, timeout=600, check=True)
    result = json.loads(out.stdout)
    assert all(v is (not pure) for v in result["status"].values()) or not _compiler(), \
        result["status"]
    return result["digests"]


def _compiler() -> bool:
    cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
    return shutil.which(cc) is not None


def test_core_is_compiled_where_a_compiler_is() -> None:
    """`make` built every core module; none is shadowed by its source."""
    if pure_python_forced() or not _compiler():
        assert not any(status().values())
    else:
        assert status() == {name: True for name in CORE_MODULES}


def test_the_switch_runs_the_sources() -> None:
    out = subprocess.run([sys.executable, "-m", "mavshared"], env=_env(True), cwd=ROOT,
                         capture_output=True, text=True, timeout=60, check=True).stdout
    assert out.count("plain Python") == len(CORE_MODULES) + 1
    assert f"{ENV_PURE} is set" in out


def test_an_edited_source_is_not_shadowed_by_its_stale_build(tmp_path: Path) -> None:
    """A .py newer than its extension runs as Python (the edit is what runs)."""
    for pkg in ("sim", "mavshared"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg)
    src = tmp_path / "sim" / "model.py"
    src.write_text(src.read_text() + "\nEDITED = True\n")
    os.utime(src, None)
    ext = [p for p in (tmp_path / "sim").glob("model.*") if p.suffix in (".so", ".pyd")]
    for p in ext:
        os.utime(p, (src.stat().st_mtime - 10, src.stat().st_mtime - 10))
    code = ("import sim.model as m; from mavshared.compiled import is_compiled; "
            "print(getattr(m, 'EDITED', False), is_compiled(m))")
    env = _env(False) | {"PYTHONPATH": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=60, check=True).stdout
    assert out.split() == ["True", "False"]


def _edited(source: Path) -> None:
    """Date ``source`` 10 s after its compiled extension, as an edit after the build."""
    built = max(p.stat().st_mtime for p in source.parent.glob(source.stem + ".*")
                if p.suffix in (".so", ".pyd"))
    os.utime(source, (built + 10, built + 10))


def test_an_installed_core_runs_compiled(tmp_path: Path) -> None:
    """An install from a wheel writes each .py a moment after its extension: that is not
    an edit (before, such an install ran the whole core as plain Python)."""
    if pure_python_forced() or not _compiler():
        pytest.skip("nothing compiled here")
    skip = shutil.ignore_patterns("*.c", "__pycache__")
    for pkg in ("fomav", "sim", "mavshared"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=skip)
    for name in CORE_MODULES:
        source = tmp_path.joinpath(*name.split(".")).with_suffix(".py")
        (ext,) = [p for p in source.parent.glob(source.stem + ".*") if p.suffix in (".so", ".pyd")]
        os.utime(source, ns=(ext.stat().st_mtime_ns + 1_000_000,) * 2)  # 1 ms later
    code = "import json; from mavshared.compiled import status; print(json.dumps(status()))"
    env = _env(False) | {"PYTHONPATH": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=60, check=True).stdout
    assert json.loads(out) == {name: True for name in CORE_MODULES}


def test_a_module_cimporting_an_edited_source_runs_as_source_too(tmp_path: Path) -> None:
    """sim.sensors calls mavshared.frames and mavshared.units at C level: with frames.py
    edited, all three run as Python (the compiled sensors could not call a frames that is
    not compiled; the sensors' source could not reach the cdef members of a compiled
    units); mavshared.codec, joined to none of them, stays compiled."""
    if pure_python_forced() or not _compiler():
        pytest.skip("nothing compiled here")
    for pkg in ("sim", "mavshared"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg)
    src = tmp_path / "mavshared" / "frames.py"
    src.write_text(src.read_text() + "\nEDITED = True\n")
    _edited(src)
    code = ("import sim.sensors as s, mavshared.frames as f, mavshared.units as u; "
            "import mavshared.codec as c; from mavshared.compiled import is_compiled; "
            "print(f.EDITED, is_compiled(f), is_compiled(s), is_compiled(u), is_compiled(c), "
            "s.snapshot.__module__)")
    env = _env(False) | {"PYTHONPATH": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=60, check=True).stdout
    assert out.split() == ["True", "False", "False", "False", "True", "sim.sensors"]


def test_an_edited_controller_flies_as_source_beside_the_compiled_core(
        tmp_path: Path, compiled_short) -> None:
    """foritsm.py and the estimator's attitude.py edited, not rebuilt: they and the modules
    joined to them by cimports run as Python, the rest compiled, and FORITSM flies as
    compiled (before, the edited FORITSM could not import the compiled sliding mode's
    C-only members)."""
    if pure_python_forced() or not _compiler():
        pytest.skip("nothing compiled here")
    skip = shutil.ignore_patterns("*.c", "__pycache__")
    for pkg in ("fomav", "sim", "mavshared", "scenarios"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=skip)
    (tmp_path / "tests").mkdir()
    shutil.copy(ROOT / "tests" / "reference_runs.py", tmp_path / "tests")
    for name in ("fomav/control/foritsm.py", "fomav/estimator/attitude.py"):
        _edited(tmp_path / name)
    code = ("import json, sys; import fomav.estimator.estimator; "
            "from tests.reference_runs import digest; from mavshared.compiled import status; "
            f"json.dump({{'status': status(), 'digest': digest('paper-nominal', 'foritsm', "
            f"{SHORT!r})}}, sys.stdout)")
    env = _env(False) | {"PYTHONPATH": str(tmp_path)}
    out = json.loads(subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                                    capture_output=True, text=True, timeout=300,
                                    check=True).stdout)
    source = {m for m, compiled in out["status"].items() if not compiled}
    assert {"fomav.control.foritsm", "fomav.estimator.attitude",
            "fomav.estimator.estimator"} <= source
    assert {"fomav.control.sliding", "mavshared.frames", "sim.model"} <= source
    assert {"mavshared.codec", "sim.stochastic", "fomav.scenario.reference"}.isdisjoint(source)
    assert out["digest"] == compiled_short["paper-nominal/foritsm"]
    said = subprocess.run([sys.executable, "-m", "fomav", "log", "info", "missing.mcap"],
                          env=env, cwd=tmp_path, capture_output=True, text=True,
                          timeout=60).stderr.splitlines()
    assert said[0] == ("fomav: note: fomav/control/foritsm.py, fomav/estimator/attitude.py "
                       f"edited since the core was built: {len(source)} core modules run as "
                       "plain Python, slower (make core rebuilds them)"), said


@pytest.fixture(scope="module")
def compiled_short() -> dict[str, dict]:
    return _digests(pure=False, duration=SHORT)


def test_plain_python_flies_the_paper_scenarios_as_the_compiled_core(compiled_short) -> None:
    """Three paper scenarios x three controllers, in process: same series and metrics."""
    plain = _digests(pure=True, duration=SHORT)
    assert plain.keys() == compiled_short.keys() == {f"{s}/{c}" for s in PAPER
                                                     for c in CONTROLLERS}
    for key, d in plain.items():
        assert d == compiled_short[key], key


def test_the_paper_scenarios_fly_as_the_reference_says() -> None:
    """Whole flights, bit for bit against tests/data/inprocess_reference.json.

    The reference was written by the interpreted core before it was compiled;
    a change of behaviour regenerates it (tests/reference_runs.py says how).
    """
    full = _digests(pure=pure_python_forced(), duration=None)
    for key, d in full.items():
        assert d == REFERENCE[key], key


def test_every_core_module_has_its_build_beside_it() -> None:
    """What `fomav` checks (without importing) to say the core is not compiled."""
    from mavshared.compiled import unbuilt

    assert unbuilt() == ([] if _compiler() else list(CORE_MODULES))


# Fractional integrals and Caputo derivatives of every shape class the compiled history
# updates reproduce np.dot's (OpenBLAS dgemv_t) order for: channels mod 4 and SOE terms K
# mod 4 all seen, through step(), advance() and affine(out=), across the subnormal flush
# (every 64 steps); the derivative's schemes, with and without starting corrections, and
# its affine(); one channel too, where np.dot is OpenBLAS's ddot.
_FRACTIONAL = """
import hashlib, json, sys
import numpy as np
from fomav.fractional import CaputoDerivative, FractionalFilter, FractionalIntegral
h, ks = hashlib.sha256(), set()
rng = np.random.default_rng(7)
for ch in (1, 2, 3, 4, 5, 6, 7, 9, 18):
    for tol, t_max in ((1e-4, 10.0), (1e-5, 100.0), (1e-7, 1e4), (1e-9, 1e4)):
        op = FractionalIntegral(rng.uniform(0.05, 1.0, ch), 0.002, ch, tol=tol, t_max=t_max)
        ks.add(op._state.shape[1] % 4)
        for n in range(200):
            x = rng.normal(size=ch) * 10 ** rng.uniform(-3, 3)
            if n % 3 == 0:
                g, o = op.affine(out=(np.empty(ch), np.empty(ch)))
                op.advance(x)
                h.update(g.tobytes() + o.tobytes())
            else:
                h.update(np.asarray(op.step(x)).tobytes())
        h.update(op._state.tobytes())
        for scheme, corr in (("l1-2", 0), ("l1", 0), ("l1-2", 2 * (ch in (2, 5)))):
            d = CaputoDerivative(rng.uniform(0.05, 0.95, ch), 0.002, ch, tol=tol, t_max=t_max,
                                 scheme=scheme, corrections=corr)
            ks.add(d._state.shape[1] % 4)
            for n in range(200):
                if n == 100:
                    d.reset()
                x = rng.normal(size=ch) * 10 ** rng.uniform(-3, 3)
                if n % 3 == 0:
                    h.update(np.asarray(d.affine()).tobytes())
                h.update(np.asarray(d.step(x)).tobytes() + d._hist.tobytes())
            h.update(d._state.tobytes())
    f = FractionalFilter(rng.uniform(0.3, 1.0, ch), rng.uniform(0, 5, ch), 0.002, ch)
    for n in range(150):
        h.update(np.asarray(f.step(rng.normal(size=ch))).tobytes())
json.dump({"sha": h.hexdigest(), "k_mod_4": sorted(ks)}, sys.stdout)
"""


def test_fractional_integrals_agree_plain_and_compiled() -> None:
    """The compiled history updates (C loops, np.dot's summation order) are numpy's, bit for
    bit."""
    runs = [json.loads(subprocess.run([sys.executable, "-c", _FRACTIONAL], env=_env(pure),
                                      cwd=ROOT, capture_output=True, text=True, timeout=300,
                                      check=True).stdout) for pure in (True, False)]
    assert runs[0]["k_mod_4"] == [0, 1, 2, 3]
    assert runs[0] == runs[1]


# The estimator on a sensor stream with noise, gaps (no gyro, no accelerometer, no
# magnetometer, no baro in some frames), GPS at 10 Hz and a GPS outage.
_ESTIMATOR = """
import hashlib, json, math, sys
import numpy as np
from fomav.estimator.estimator import Estimator
rng, h, est = np.random.default_rng(11), hashlib.sha256(), Estimator(9.81, declination=0.1)
for k in range(4000):
    t = k * 0.002
    w = (0.3 * math.sin(t), -0.2 * math.cos(0.7 * t), 0.1 + 0.05 * math.sin(2 * t))
    gyro = tuple(v + 0.01 * rng.normal() for v in w) if k % 97 else None
    f = (0.5 * math.sin(t), -0.4 * math.cos(t), 9.81 + 0.2 * math.sin(3 * t))
    acc = tuple(v + 0.05 * rng.normal() for v in f) if k % 89 else None
    mag = (0.2 * math.cos(t), -0.2 * math.sin(t), -0.4) if k % 7 else None
    baro = 1.0 + 0.3 * t + 0.1 * rng.normal() if k % 5 else None
    est.sensor(t, gyro, acc, mag, baro, 0.002)
    if k % 50 == 0 and not 2000 <= k < 2600:
        est.gps(t, (math.cos(t), math.sin(t), 1.0 + 0.3 * t), (-math.sin(t), math.cos(t), 0.3),
                0.6, 0.9)
    if est.ready:
        s = est.state()
        h.update(repr((s.pos, s.vel, s.acc, s.euler, s.euler_rate)).encode())
json.dump({"sha": h.hexdigest()}, sys.stdout)
"""


def test_the_estimator_agrees_plain_and_compiled() -> None:
    """Mahony attitude and the Kalman position, compiled and as Python, bit for bit."""
    runs = [json.loads(subprocess.run([sys.executable, "-c", _ESTIMATOR], env=_env(pure),
                                      cwd=ROOT, capture_output=True, text=True, timeout=300,
                                      check=True).stdout) for pure in (True, False)]
    assert runs[0] == runs[1]


def _sitl_digest(pure: bool, log: Path) -> dict:
    """The digest of a 2 s lockstep flight; the pair's processes inherit the mode."""
    code = ("import json, sys; from tests.reference_runs import sitl_digest; "
            "from mavshared.compiled import status; "
            f"d = sitl_digest('paper-nominal', 'foritsm', 2.0, {str(log)!r}); "
            "json.dump({'status': status(), 'digest': d}, sys.stdout)")
    out = subprocess.run([sys.executable, "-c", code], env=_env(pure), cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout)
    assert all(v is (not pure) for v in result["status"].values()) or not _compiler(), \
        result["status"]
    return result["digest"]


@pytest.mark.sitl
def test_the_lockstep_pair_flies_the_same_plain_and_compiled(tmp_path: Path) -> None:
    """The sim's and the FC's per-step path (frames, sources, estimator, commander, control,
    the FC's side of the log) through the real pair: the same flight, bit for bit."""
    compiled = _sitl_digest(False, tmp_path / "compiled.mcap")
    plain = _sitl_digest(True, tmp_path / "plain.mcap")
    assert plain == compiled
    assert (tmp_path / "compiled.mcap").stat().st_size > 0 and (tmp_path / "plain.mcap").exists()
