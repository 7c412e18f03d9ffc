"""The FC's log records, byte for byte: compiled and plain ``FcLog`` write the same
stream, and it is the stream the record format had before ``FcLog`` wrote it by typed
stores (``SHA256``, made by the ``struct``-packing ``FcLog`` of main at f1031a9).

A scripted run drives every hook the FC uses (sim taps both ways, a GCS frame as a
memoryview, a parameter set between the taps and the step, events, steps without and
with a command, a state that is not a dataclass, internals whose names change, a
non-number internal, a mapping that is not a dict, internals taken as values instead
of a dict, a record larger than the buffer, flushes by step count) in a fresh
interpreter, compiled and under ``FOMAV_PURE_PYTHON=1``. The timing tail's wall clock is
replaced by a counter so that the bytes are reproducible.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from mavshared.compiled import ENV_PURE

ROOT = Path(__file__).resolve().parent.parent
SHA256 = "99754064d33267dfc41cf51c1acba512875e45e0e519d13f7f793afd4802ee8b"
SIZE = 448_051

_SCRIPT = r"""
import hashlib, itertools, json, sys
from array import array
from collections import UserDict
from dataclasses import fields
from types import SimpleNamespace
from fomav.control.base import Command, Reference, VehicleState
from fomav.fc import flightlog
from fomav.fc.flightlog import FcLog
from mavshared.compiled import status


class Sink:
    waited = 0.0

    def __init__(self):
        self.data = bytearray()

    def write(self, data):
        self.data += data
        return 0

    def close(self):
        pass


flightlog.perf_counter = itertools.count(0.0, 0.002).__next__  # the period: reproducible
sink = Sink()
log = FcLog(None, sink, flush_steps=7)
names = [f"k{i}" for i in range(40)]
for k in range(60):
    t = 1_000_000 + 2000 * k
    state = VehicleState(t * 1e-6, (0.1 * k, -0.2, 1.5), (0.01, 0.0, -0.3 * k),
                         (0.0, 1e-3 * k, 9.8), (0.01 * k, -0.02, 0.03), (0.0, 0.0, k * 1e-4),
                         (1e-5, 2e-5, -3e-5), omega_r=3.0 * k)
    ref = Reference((1.0, 2.0, 0.5 * k), (0.0, 0.1, 0.0), (0.0, 0.0, -0.01), yaw=0.1 * k,
                    yaw_rate=0.01, yaw_acc=-0.001)
    if k in (50, 51):  # any object with the fields will do (read by getattr)
        state = SimpleNamespace(**{f.name: getattr(state, f.name) for f in fields(state)})
    log._tap("in", bytes(range(k % 50 + 10)), None)
    log._tap("in", bytearray(b"\xfd" * 30), None)
    if k % 9 == 4:  # set between the sim's frames and the step: it goes before them
        log.param(None, "MIS_TAKEOFF_ALT", 2.5 + k, 9)
    log.mavlink("gcs", "out", memoryview(b"\xfe\x09" + bytes(k)))
    if k % 13 == 6:
        log.event("warning", f"event {k}", "commander")
    if k == 20:  # larger than the buffer
        log.say("x" * 400_000)
    cmd = None
    if k >= 5:
        internals = {n: 0.5 * k + i for i, n in enumerate(names[:30 + k // 20])}
        if k == 33:
            internals["user"] = "not a number"  # logged as NaN
        cmd = Command(1.0 + k, (0.1, 0.2, 0.3 * k), [0.0, 0.01, k * 1.0],
                      UserDict(internals) if k == 40 else internals)
    log._tap("out", bytes([k]) * 20, None)
    taken = {}
    if cmd is not None and k % 3 == 1 and k != 40:  # as values (take_internals): same bytes
        taken = {"names": tuple(internals), "values": array("d", internals.values())}
        cmd = Command(cmd.thrust, cmd.torque, cmd.attitude_target, {})
    log.step(t, k >= 3, state, ref, cmd, [0.1 * k, 0.2, 0.3, 0.4], 12.5 + k, 0.5, k // 10,
             **taken)
log.close(0, {"steps": 60})
json.dump({"compiled": status()["fomav.fc.flightlog"], "size": len(sink.data),
           "sha256": hashlib.sha256(sink.data).hexdigest()}, sys.stdout)
"""


def _run(pure: bool) -> dict:
    env = {k: v for k, v in os.environ.items() if k != ENV_PURE}
    if pure:
        env[ENV_PURE] = "1"
    env["PYTHONPATH"] = str(ROOT)
    out = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, cwd=ROOT,
                         capture_output=True, text=True, timeout=120, check=True)
    return json.loads(out.stdout)


def test_compiled_and_plain_fclog_write_the_same_records_as_before() -> None:
    plain, compiled = _run(True), _run(False)
    assert plain["compiled"] is False
    assert (plain["size"], plain["sha256"]) == (SIZE, SHA256)
    assert (compiled["size"], compiled["sha256"]) == (SIZE, SHA256)
