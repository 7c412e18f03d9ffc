"""The flight controller's own work per lockstep step, counted in instructions.

``python -m bench fcstep`` (``BENCH_BASELINE=REV``, default 2f9d6c9;
``BENCH_TREES=DIR[:DIR]`` adds checked-out, built trees, e.g. main's):

1. a real lockstep flight (the sim a child, the FC in this process) records the
   sim's datagrams once;
2. each tree's :class:`~fomav.fc.process.FlightController` runs its own lockstep
   loop on them in a fresh process, its sim link fed the recorded datagrams (the
   same decode, taps and dispatch; its sends go to a socket nobody reads): no sim,
   no waiting, so only the FC's work counts;
3. under ``valgrind --tool=callgrind`` (when installed) the instructions of a
   3 s and a 6 s replay are subtracted and divided by the steps between them
   (start-up cancels out): instructions a step, repeatable under any load;
   without valgrind, thread CPU µs a step (noisy on a shared machine).

Modes: ``nolog``; ``log``: the FC's side of the flight log (``FcLog``: taps,
``step``, packing) with a sink that drops the bytes (the writer process's work
is ``bench log``'s), for trees whose ``FcLog(path, sink)`` takes a sink;
``presend``: what the sim waits for, from a HIL_SENSOR datagram's arrival (its
decode, dispatch, the estimator, the commander, the controller) to the
HIL_ACTUATOR_CONTROLS send, without the log: callgrind collects only there (a
client request toggles it; built with the C compiler when valgrind's
``callgrind.h`` is installed), the instructions of a 3 s replay per step;
``presend+truth``: the same with each step's truth datagram (HIL_STATE_QUATERNION,
ODOMETRY) waiting on the socket behind its sensors, read by the link's own drain, as
in a live pair, where it usually comes in the same read.
"""

from __future__ import annotations

import os
import pickle
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from bench.bench_inprocess import _export

REPO = Path(__file__).resolve().parents[1]
NOMINAL = REPO / "scenarios" / "paper-nominal.yaml"
BASELINE = "2f9d6c9"
CAPTURE_S = 8.0
SHORT_S, LONG_S = 3.0, 6.0  # replayed sim seconds (callgrind), both in the flight

_REPLAY = r"""
import os, pickle, socket, sys, tempfile, time
from pathlib import Path
grams_file, mode, duration = sys.argv[1], sys.argv[2], float(sys.argv[3])
from fomav.fc.process import FcOptions, FlightController
from fomav.scenario.schema import load_scenario
grams = pickle.loads(Path(grams_file).read_bytes())
class Null:
    waited = 0.0
    def write(self, data): return 0
    def close(self): pass
if mode == "log":
    from fomav.fc.flightlog import FcLog
    try:
        FcLog(Path(tempfile.mkdtemp()) / "fc.mcap", Null())
    except TypeError:
        sys.exit("its FcLog takes no sink")
sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
sink.bind(("127.0.0.1", 0))
fc = FlightController(FcOptions(sim=sink.getsockname(), scenario=load_scenario(
    "scenarios/paper-nominal.yaml"), quiet=True, duration=duration))
link = fc.link
if mode == "log":
    fc.flog = FcLog(Path(tempfile.mkdtemp()) / "fc.mcap", Null())
    link.tap = fc.flog._tap
it, addr = iter(grams), link.sim
on = None  # presend: collecting from a HIL_SENSOR datagram's arrival to the actuator send
batched = mode == "presend+truth"
if batched:
    mode = "presend"
if mode == "presend":
    sys.path.insert(0, os.environ["FCSTEP_TOGGLE"])
    from fcstep_toggle import toggle
    on, send = [False], link.send
    def sent(frame):
        send(frame)
        if on[0] and frame[7] == 93:  # HIL_ACTUATOR_CONTROLS
            toggle()
            on[0] = False
    link.send = sent
def receive(timeout):
    out = []
    try:
        data = next(it)
        if on is not None and data[7] == 107 and not on[0]:  # HIL_SENSOR
            toggle()
            on[0] = True
        link._take(data, addr, out)
    except StopIteration:
        fc.stop_reason = "end of the recording"
    return out
class Queue:  # presend+truth: the socket, holding a sensor datagram and the truth after it
    def __init__(self, sock):
        self.sock, self.q = sock, []
    def recvfrom(self, n):
        if not self.q:
            raise BlockingIOError
        return self.q.pop(0), addr
    def sendto(self, data, to):
        return self.sock.sendto(data, to)
if batched:  # as in a live pair, where the truth usually comes in the sensors' read
    link.sock = queue = Queue(link.sock)
    ahead, link_receive = [next(it, None)], link.receive
    def receive(timeout):
        data = ahead[0]
        if data is None:
            fc.stop_reason = "end of the recording"
            return []
        if data[7] == 107 and not on[0]:
            toggle()
            on[0] = True
        queue.q.append(data)
        ahead[0] = next(it, None)
        if data[7] == 107 and ahead[0] is not None and ahead[0][7] == 115:
            queue.q.append(ahead[0])  # the step's HIL_STATE_QUATERNION + ODOMETRY
            ahead[0] = next(it, None)
        return link_receive(0.0)
    link.receive = receive
else:
    link.receive, link.drain = receive, lambda: []
fc._t_start, fc._w_start = time.monotonic(), time.perf_counter()
import gc
gc.collect()
gc.freeze()  # as FlightController.run does (freeze_heap): no GC pass walks the start-up heap
c0 = time.thread_time()
fc._run_lockstep()
c1 = time.thread_time()
n = fc.counters["steps"]
print(f"steps={n} cpu_us={(c1 - c0) / n * 1e6:.2f}")
"""


def capture(path: Path, seconds: float = CAPTURE_S) -> int:
    """The sim's datagrams of a real lockstep flight of ``seconds``, pickled to ``path``."""
    from fomav.fc.process import FcOptions, FlightController
    from fomav.scenario.schema import load_scenario
    from fomav.scenario.sitl_runner import FC_SPIN_US, _sim_endpoint

    host, port = _sim_endpoint("127.0.0.1:0")
    sim = subprocess.Popen([sys.executable, "-m", "sim", "--bind", f"{host}:{port}", "--quiet",
                            "--scenario", str(NOMINAL), "--duration", repr(seconds)], cwd=REPO)
    try:
        fc = FlightController(FcOptions(sim=(host, port), scenario=load_scenario(NOMINAL),
                                        quiet=True, spin_us=FC_SPIN_US, duration=seconds))
        grams: list[bytes] = []
        take = fc.link._take

        def keep(data: bytes, addr: tuple, out: list) -> None:
            grams.append(bytes(data))
            take(data, addr, out)

        fc.link._take = keep  # type: ignore[method-assign]
        fc.run()
    finally:
        sim.wait(30)
    path.write_bytes(pickle.dumps(grams))
    return len(grams)


_TOGGLE_C = r"""
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <valgrind/callgrind.h>
static PyObject *toggle(PyObject *self, PyObject *args) {
    CALLGRIND_TOGGLE_COLLECT;
    Py_RETURN_NONE;
}
static PyMethodDef methods[] = {{"toggle", toggle, METH_NOARGS, NULL}, {NULL, NULL, 0, NULL}};
static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "fcstep_toggle", NULL, -1, methods};
PyMODINIT_FUNC PyInit_fcstep_toggle(void) { return PyModule_Create(&module); }
"""


def build_toggle(into: Path) -> Path | None:
    """A tiny extension whose ``toggle()`` switches callgrind's collection (None: no compiler
    or no valgrind header)."""
    import sysconfig

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None or not Path("/usr/include/valgrind/callgrind.h").exists():
        return None
    src = into / "fcstep_toggle.c"
    src.write_text(_TOGGLE_C)
    so = into / f"fcstep_toggle{sysconfig.get_config_var('EXT_SUFFIX')}"
    done = subprocess.run([cc, "-O2", "-shared", "-fPIC", f"-I{sysconfig.get_paths()['include']}",
                           str(src), "-o", str(so)], capture_output=True)
    return into if done.returncode == 0 else None


def _replay(root: Path, grams: Path, mode: str, seconds: float,
            callgrind: Path | None, toggle: Path | None = None) -> tuple[int, float, int | None]:
    """(steps, thread CPU µs a step, instructions or None) of one replay of ``root``."""
    cmd = [sys.executable, "-c", _REPLAY, str(grams), mode, repr(seconds)]
    if callgrind is not None:
        cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={callgrind}",
               *(["--collect-atstart=no"] if mode.startswith("presend") else []), *cmd]
    env = dict(os.environ, PYTHONPATH=str(root))
    if toggle is not None:
        env["FCSTEP_TOGGLE"] = str(toggle)
    out = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=1800)
    m = re.search(r"steps=(\d+) cpu_us=([\d.]+)", out.stdout)
    if m is None:
        raise RuntimeError(out.stderr.strip().splitlines()[-1] if out.stderr.strip() else
                           f"exit {out.returncode}")
    ir = None
    if callgrind is not None:
        for line in callgrind.read_text().splitlines():
            if line.startswith(("summary:", "totals:")):
                ir = int(line.split()[1])
    return int(m.group(1)), float(m.group(2)), ir


def per_step(root: Path, grams: Path, mode: str, tmp: Path) -> str:
    """Instructions a step (callgrind: long minus short replay), else thread CPU µs."""
    if mode.startswith("presend"):
        toggle = build_toggle(tmp) if shutil.which("valgrind") else None
        if toggle is None:
            return "n/a (needs valgrind, its callgrind.h and a C compiler)"
        n, _, i = _replay(root, grams, mode, SHORT_S, tmp / "presend.cg", toggle)
        assert i is not None
        return f"{i / n / 1000:8.1f} k instructions"
    if shutil.which("valgrind") is None:
        _, us, _ = _replay(root, grams, mode, LONG_S * 3, None)
        return f"{us:8.1f} µs CPU"
    n1, _, i1 = _replay(root, grams, mode, SHORT_S, tmp / "short.cg")
    n2, _, i2 = _replay(root, grams, mode, LONG_S, tmp / "long.cg")
    assert i1 is not None and i2 is not None
    return f"{(i2 - i1) / (n2 - n1) / 1000:8.1f} k instructions"


def main() -> None:
    rev = os.environ.get("BENCH_BASELINE", BASELINE)
    with tempfile.TemporaryDirectory(prefix="bench-fcstep-") as t:
        tmp = Path(t)
        trees = {rev: _export(rev, tmp / "baseline"), "working tree": REPO}
        for extra in filter(None, os.environ.get("BENCH_TREES", "").split(":")):
            trees[extra] = Path(extra)
        grams = tmp / "grams.pkl"
        print(f"FC lockstep loop on {capture(grams)} recorded sim datagrams "
              f"({CAPTURE_S:g} s nominal flight), per step:")
        for mode in ("nolog", "log", "presend", "presend+truth"):
            for name, root in trees.items():
                try:
                    figure = per_step(root, grams, mode, tmp)
                except RuntimeError as exc:
                    figure = f"n/a ({str(exc)[-80:]})"
                print(f"  {mode:13s}  {name:28s} {figure}", flush=True)
