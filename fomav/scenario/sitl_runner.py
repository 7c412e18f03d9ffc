"""The SITL pair as child processes, and scenario runs through it.

Orchestration (it may start both sides; it imports neither's internals):

* :class:`Pair` starts ``python -m sim`` and ``python -m fomav fc`` in one new
  process group, each with ``PR_SET_PDEATHSIG`` so that they die with this
  process even if it is killed, waits (bounded) for their ready lines
  (``sim: ready on HOST:PORT``, then ``fc: sim link up``), and stops them
  (SIGINT, then SIGKILL to the group after a grace period).
* :func:`run_sitl` flies a scenario in lockstep as fast as possible with both
  ``--record`` files and merges them into the :class:`RunResult` that
  :func:`fomav.scenario.inprocess.run_in_process` returns: true state and
  disturbance from the sim's record, reference, command, motors and
  internals from the FC's, joined on the sensor step.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fomav.errors import EXIT_CONTROLLER, UserError
from fomav.scenario.progress import FlightBar
from mavshared.address import DEFAULT_HOST, format_hostport

if TYPE_CHECKING:  # numpy and the results load only to merge the records after a flight:
    import numpy as np  # `fomav sitl` starts the pair without them

    from fomav.scenario.result import RunResult
    from fomav.scenario.schema import Scenario

READY_RE = re.compile(r"^sim: ready on (\S+):(\d+)")
FC_UP = "fc: sim link up"
PR_SET_PDEATHSIG = 1

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_CHILD_FAILED = 3
EXIT_START_TIMEOUT = 4
EXIT_INTERRUPTED = 130
# The simulator's exit when its vehicle's state overflowed (sim/server.py, docs/sim.md "Exit
# codes"): the flight is over and lost, and is scored so, as the in-process loop scores it.
SIM_EXIT_DIVERGED = 5


def die_with_parent() -> None:
    """Child side (before exec, or in a fork): SIGTERM when the parent dies (Linux ``prctl``)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # not Linux: the parent's cleanup still applies
        pass


class Child:
    """One child process with its output read by threads (kept, optionally echoed)."""

    def __init__(self, name: str, argv: Sequence[str], pgid: int, echo: bool,
                 cpu: int | None = None, hide: tuple[str, ...] = ()):
        self.name = name
        self.hide = hide  # prefixes of lines kept but never echoed
        self.lines: list[str] = []
        self.err_lines: list[str] = []
        self.echo = echo
        self.echo_err = False  # until the pair is up: a start-up error is reported once
        self._cond = threading.Condition()
        self._stdout_read = False  # to its end: an exited child's last lines are in
        env = dict(os.environ, PYTHONUNBUFFERED="1")

        def pre() -> None:
            die_with_parent()
            if cpu is not None:
                try:
                    os.sched_setaffinity(0, {cpu})
                except OSError:
                    pass

        self.proc = subprocess.Popen(
            list(argv), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, bufsize=1, env=env, process_group=pgid,
            preexec_fn=pre,
        )
        self._threads = [
            threading.Thread(target=self._pump, args=(self.proc.stdout, self.lines, False),
                             daemon=True),
            threading.Thread(target=self._pump, args=(self.proc.stderr, self.err_lines, True),
                             daemon=True),
        ]
        for th in self._threads:
            th.start()

    def _pump(self, stream: Any, store: list[str], is_err: bool) -> None:
        for line in stream:
            line = line.rstrip("\n")
            with self._cond:
                store.append(line)
                self._cond.notify_all()
                echo = (self.echo and (self.echo_err or not is_err)
                        and not line.startswith(self.hide))
            if echo:
                print(line, file=sys.stderr if is_err else sys.stdout, flush=True)
        if not is_err:
            with self._cond:
                self._stdout_read = True
                self._cond.notify_all()

    def release_stderr(self) -> None:
        """Start echoing stderr (after start-up), first what was held back."""
        with self._cond:
            held = list(self.err_lines)
            self.echo_err = True
        if self.echo:
            for line in held:
                if not line.startswith(self.hide):
                    print(line, file=sys.stderr, flush=True)

    def wait_line(self, pattern: re.Pattern[str] | str, deadline: float) -> re.Match | str | None:
        """The first stdout line matching ``pattern`` before ``deadline`` (monotonic), or None."""
        seen = 0
        exited_at = None
        with self._cond:
            while True:
                for line in self.lines[seen:]:
                    if isinstance(pattern, str):
                        if line.startswith(pattern):
                            return line
                    else:
                        m = pattern.match(line)
                        if m:
                            return m
                seen = len(self.lines)
                now = time.monotonic()
                left = deadline - now
                if left <= 0:
                    return None
                # exited: None once every line it wrote has been looked at (a short flight
                # can end before its ready line is read), or a second on (a child of its
                # own, e.g. the log's writer, may hold the pipe open)
                if exited_at is None and self.proc.poll() is not None:
                    exited_at = now
                if exited_at is not None and (self._stdout_read or now - exited_at > 1.0):
                    return None
                self._cond.wait(min(left, 0.05))

    def join_output(self, timeout: float = 1.0) -> None:
        for th in self._threads:
            th.join(timeout)

    def error_line(self) -> str | None:
        """The child's last error line (``... error: ...``), if any."""
        for line in reversed(self.err_lines):
            if line.startswith(SIM_STATS):  # its counters are named "..._errors"
                continue
            if "error" in line or "lost" in line:
                return line
        return self.err_lines[-1] if self.err_lines else None


@dataclass
class PairConfig:
    """How to start the two processes (``fomav sitl`` options map onto these)."""

    scenario: Path | None = None
    realtime: bool = False
    speed: float | None = None  # real time: 1.0 unless given; lockstep: the sim's pace
    rate: int | None = None
    duration: float | None = None
    controller: str | None = None
    gains: Path | None = None
    truth: bool = False
    ideal_sensors: bool = False
    sim_bind: str = "127.0.0.1:0"
    fc_bind: str = "127.0.0.1:0"
    sim_record: Path | None = None
    fc_record: Path | None = None
    log: Path | None = None  # the FC's MCAP flight log; None: --no-log
    log_build_nice: int = 0  # the log's build after the flight (10: another flight follows)
    rt_priority: int | None = None  # real time: SCHED_FIFO priority of both; None: theirs
    # Lockstep placement (docs/sitl.md): True, both on one core without spinning; False,
    # one core each with bounded spins (the faster, measured); None, one core only when
    # this process may use just one (a sweep worker), else one core each.
    one_core: bool | None = None
    start_timeout: float = 15.0
    grace: float = 10.0  # SIGINT to SIGKILL: an FC writing a long record under load needs seconds
    echo: bool = True
    verbose: bool = False  # echo the sim's one-line stats JSON too (kept in err_lines always)
    sim_extra: list[str] = field(default_factory=list)
    fc_extra: list[str] = field(default_factory=list)


# The nice value of a flight log's build that overlaps another flight (the scenario runner's
# flights before its last; ``fomav fc --log-build-nice``): it then takes little from that
# lockstep pair. Any other log is built at nice 0, beside the runner's figures: the runner
# waits for it last (docs/log.md, "What the log costs the pair").
BACKGROUND_BUILD_NICE = 10

SIM_STATS = "sim: stats "  # the sim's last line: its loop counters as one JSON object


def sim_stats(pair: Pair) -> dict[str, Any] | None:
    """The simulator's stats line as a mapping, once it has exited (None before or without)."""
    lines = pair.sim.err_lines if pair.sim is not None else []
    line = next((x for x in reversed(lines) if x.startswith(SIM_STATS)), None)
    return json.loads(line.removeprefix(SIM_STATS)) if line else None


# A child's option under the name the pair's command line gives it (fomav sitl --sim-bind).
PAIR_OPTIONS = {("sim", "--bind"): "--sim-bind", ("fc", "--bind"): "--fc-bind"}
FC_SPIN_US = 300.0  # the FC's bounded spin before blocking, one core each (the sim's: 200)
# The children run the code this process runs: -P keeps the working directory off their
# sys.path (a checkout there would shadow the installed fomav), -m names the package.
CHILD_PYTHON = ("-P", "-m")


def _sim_endpoint(bind: str) -> tuple[str, int]:
    """``(host, port)`` the sim will bind: the given port, or a free one for port 0.

    The port is known before the sim starts so that the FC can start with it. A
    malformed address is a :class:`UserError`; one that cannot be bound is left
    for the sim to report (its own one-line error).
    """
    from fomav.link.address import parse_address

    host, port = parse_address(bind, "--sim-bind")
    if port != 0:
        return host, port
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((host, 0))
        except OSError:
            return host, 0
        return host, s.getsockname()[1]


def _cpus() -> list[int]:
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return []


class Pair:
    """Both processes of the SITL pair; a context manager that always cleans up."""

    def __init__(self, cfg: PairConfig):
        self.cfg = cfg
        self.sim: Child | None = None
        self.fc: Child | None = None
        self.sim_address: tuple[str, int] | None = None

    # --- command lines -----------------------------------------------------------

    def _shared_args(self) -> list[str]:
        """The options both processes take alike: scenario, rate, clock, duration."""
        c = self.cfg
        argv: list[str] = []
        if c.scenario is not None:
            argv += ["--scenario", str(c.scenario)]
        if c.rate is not None:
            argv += ["--rate", str(c.rate)]
        if c.realtime:
            argv += ["--realtime", "--speed", repr(c.speed or 1.0)]
        if c.duration is not None:
            argv += ["--duration", repr(c.duration)]
        if c.rt_priority is not None:
            argv += ["--rt-priority", str(max(0, c.rt_priority))]
        return argv

    def sim_argv(self, bind: str | None = None) -> list[str]:
        c = self.cfg
        argv = [sys.executable, *CHILD_PYTHON, "sim", "--bind", bind or c.sim_bind, "--quiet",
                *self._shared_args()]
        if c.ideal_sensors:
            argv.append("--ideal-sensors")
        if c.sim_record is not None:
            argv += ["--record", str(c.sim_record)]
        if c.speed is not None and not c.realtime:  # lockstep paced: the sim's alone
            argv += ["--speed", repr(c.speed)]
        if self._one_core():
            argv += ["--spin-us", "0"]
        return argv + c.sim_extra

    def fc_argv(self, sim: tuple[str, int]) -> list[str]:
        """The FC's command line; ``sim`` is the address the sim binds (a wildcard: loopback)."""
        c = self.cfg
        host = DEFAULT_HOST if sim[0] == "0.0.0.0" else sim[0]
        argv = [sys.executable, *CHILD_PYTHON, "fomav", "fc", "--sim",
                format_hostport(host, sim[1]),
                "--bind", c.fc_bind, *self._shared_args()]
        if c.controller:
            argv += ["--controller", c.controller]
        if c.gains is not None:
            argv += ["--gains", str(c.gains)]
        if c.truth:
            argv.append("--truth")
        if c.fc_record is not None:
            argv += ["--record", str(c.fc_record)]
        # the FC leaves when its flight ends; the log's writer finishes the file after it
        # (lockstep: builds it from the spool) and wait_log waits for that
        argv += ["--log", str(c.log), "--log-detach"] if c.log is not None else ["--no-log"]
        if c.log is not None and c.log_build_nice:
            argv += ["--log-build-nice", str(c.log_build_nice)]
        if self._two_cores():
            argv += ["--spin-us", repr(FC_SPIN_US)]
        return argv + c.fc_extra

    def _one_core(self) -> bool:
        if self.cfg.realtime:
            return False
        return len(_cpus()) < 2 if self.cfg.one_core is None else self.cfg.one_core

    def _two_cores(self) -> bool:
        return not self.cfg.realtime and not self._one_core() and len(_cpus()) >= 2

    def _placement(self) -> tuple[int | None, int | None]:
        """CPUs of (sim, fc): the same one, one each, or none (real time: the OS decides)."""
        cpus = _cpus()
        if self._one_core() and cpus:
            return cpus[-1], cpus[-1]
        if self._two_cores():
            return cpus[0], cpus[1]
        return None, None

    # --- life cycle -------------------------------------------------------------------

    def start(self) -> None:
        """Start both at once, wait until the sim is ready and the FC sees it.

        Both processes start together, the FC first (their imports and set-up overlap;
        the FC's are the longer): the sim's port is fixed beforehand (a free one when
        the bind port is 0), and the FC greets it every 20 ms until it answers. Raises
        :class:`UserError` (a child's own one-line message when it exits with 2, e.g. an
        address in use) or :class:`PairError` on a timeout; in every case nothing is
        left running.
        """
        c = self.cfg
        sim_cpu, fc_cpu = self._placement()
        deadline = time.monotonic() + c.start_timeout
        host, port = _sim_endpoint(c.sim_bind)
        try:  # the FC first: its start-up is the longer (it greets the sim until it answers)
            self.fc = Child("fc", self.fc_argv((host, port)), 0, c.echo, fc_cpu)
            self.sim = Child("sim", self.sim_argv(format_hostport(host, port)), self.fc.proc.pid,
                             c.echo, sim_cpu, hide=() if c.verbose else (SIM_STATS,))
            m = self.sim.wait_line(READY_RE, deadline)
            if not isinstance(m, re.Match):
                self._startup_failed(self.sim, "the simulator did not report ready")
            self.sim_address = (m.group(1), int(m.group(2)))
            if self.fc.wait_line(FC_UP, deadline) is None:
                self._startup_failed(self.fc, "the flight controller never saw the simulator")
            for ch in self.children():
                ch.release_stderr()
        except BaseException:
            self.stop()
            raise

    def _startup_failed(self, child: Child, what: str) -> None:
        code = child.proc.poll()
        if code is None:
            raise PairError(f"{what} within {self.cfg.start_timeout:g} s", EXIT_START_TIMEOUT)
        child.join_output()
        line = child.error_line() or f"{child.name} exited with code {code}"
        if code == EXIT_USAGE:  # the child's line, naming the option as the pair's user gave it
            msg = line.split("error: ", 1)[-1]
            option = re.match(r"--[\w-]+", msg)
            ours = PAIR_OPTIONS.get((child.name, option.group())) if option else None
            if option and ours:  # and in the hint at a port in use: "give --bind HOST:0"
                msg = (ours + msg[option.end():]).replace(f"give {option.group()} ",
                                                          f"give {ours} ")
            raise UserError(msg)
        raise PairError(f"{child.name} failed to start: {line}", EXIT_START_TIMEOUT)

    def children(self) -> list[Child]:
        return [ch for ch in (self.sim, self.fc) if ch is not None]

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until both have exited (True) or ``timeout`` passed (False)."""
        end = None if timeout is None else time.monotonic() + timeout
        for ch in self.children():
            left = None if end is None else max(0.0, end - time.monotonic())
            try:
                ch.proc.wait(left)
            except subprocess.TimeoutExpired:
                return False
        return True

    def stop(self, sig: int = signal.SIGINT, wait_log: bool = True) -> None:
        """Ask both to stop (``sig``), then kill the group after the grace period; then
        (``wait_log``) wait for the flight log, which its writer finishes after the FC
        (:meth:`wait_log`; a log it could not finish is said on stderr)."""
        kids = [ch for ch in self.children() if ch.proc.poll() is None]
        for ch in kids:
            try:
                ch.proc.send_signal(sig)
            except ProcessLookupError:
                pass
        end = time.monotonic() + self.cfg.grace
        for ch in kids:
            try:
                ch.proc.wait(max(0.0, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        if self.fc is not None:  # the group's leader
            try:
                os.killpg(self.fc.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        for ch in self.children():
            try:
                ch.proc.wait(1.0)
            except subprocess.TimeoutExpired:
                pass
            ch.join_output()
        if wait_log:
            why = self.wait_log()
            if why is not None:
                print(f"fomav: {why}", file=sys.stderr, flush=True)

    def wait_log(self, timeout: float = 120.0) -> str | None:
        """Wait until the flight log is finished (its writer outlives the FC); None when
        it is (or there is none), else one line on what is left."""
        if self.cfg.log is None:
            return None
        from fomav.fc.logspool import wait_built

        return wait_built(self.cfg.log, timeout)

    def __enter__(self) -> Pair:
        self.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()


class PairError(Exception):
    """The pair could not start or a process failed; carries the exit code."""

    def __init__(self, message: str, code: int):
        super().__init__(message)
        self.code = code


# --- scenario runs ---------------------------------------------------------------------

def _gains_file(gains: str | Path | Mapping[str, Any] | None, tmp: Path) -> Path | None:
    if gains is None:
        return None
    if isinstance(gains, Mapping):
        import yaml

        path = tmp / "gains.yaml"
        path.write_text(yaml.safe_dump(dict(gains)))
        return path
    return Path(gains)


PROGRESS_RE = re.compile(r"^fc: progress t=([0-9.]+)")
PROGRESS_EVERY = 0.25  # s of simulated time between the FC's progress lines
FC_GRACE = 0.3  # s the FC may take to finish after the simulator ended (real time)


def run_sitl(scenario: Scenario, controller: str | None = None,
             gains: str | Path | Mapping[str, Any] | None = None, truth: bool = False,
             ideal_sensors: bool = False, progress: bool = False,
             duration: float | None = None, timeout: float | None = None,
             log: str | Path | None = None, realtime: bool | None = None,
             speed: float | None = None, wait_log: bool = True,
             log_build_nice: int = 0) -> RunResult:
    """Fly ``scenario`` through the SITL pair: lockstep as fast as possible, or real time.

    Returns the same :class:`RunResult` as the in-process loop (true state from
    the sim's record). ``realtime``/``speed`` default to the scenario's ``mode``
    and ``speed`` (a ``speed`` given for a lockstep flight paces it: the same flight,
    at most that many times real time). ``timeout`` bounds the wall time (default: generous).
    ``log``: the FC writes its MCAP flight log there (``meta["log"]``); None: no log.
    Ctrl-C (KeyboardInterrupt) stops both processes cleanly and returns what was
    recorded so far with ``meta["interrupted"] = True``. The log's
    writer finishes the file after the pair (``run.wall_time`` is the flight's);
    ``wait_log=False`` returns without waiting for it: call
    :func:`fomav.fc.logspool.wait_built` on the log before reading it;
    ``log_build_nice``: the nice value it is built at (10 where another flight follows
    while it is built, :data:`BACKGROUND_BUILD_NICE`).
    """
    from fomav.scenario.simcheck import check_sim_side

    check_sim_side(scenario)  # the simulator's half: one line, nothing started
    horizon = scenario.duration if duration is None else duration
    rt, spd = scenario.clock(realtime, speed)
    with tempfile.TemporaryDirectory(prefix="fomav-sitl-") as tmpdir:
        tmp = Path(tmpdir)
        cfg = PairConfig(scenario=scenario.source, rate=scenario.rates.control,
                         duration=horizon, controller=controller,
                         gains=_gains_file(gains, tmp), truth=truth, realtime=rt, speed=spd,
                         ideal_sensors=ideal_sensors, sim_record=tmp / "sim.npz",
                         fc_record=tmp / "fc.npz", echo=False,
                         sim_extra=["--physics-rate", str(scenario.rates.physics),
                                    "--ground" if scenario.ground else "--no-ground"],
                         fc_extra=["--quiet", "--progress", repr(PROGRESS_EVERY)],
                         log=Path(log) if log is not None else None,
                         log_build_nice=log_build_nice)
        wall0 = time.perf_counter()
        pair = Pair(cfg)
        bar = FlightBar(horizon, "(SITL)") if progress else None
        interrupted = False
        try:
            pair.start()
            limit = timeout if timeout is not None else 60.0 + 10.0 * horizon / (spd or 1.0)
            _wait_with_progress(pair, limit, bar, horizon, wall0)
        except KeyboardInterrupt:
            interrupted = True  # stop below; keep what both have recorded
        except PairError as exc:
            raise UserError(f"scenario {scenario.name}: SITL pair: {exc}") from None
        finally:
            if bar is not None:
                bar.close()
            pair.stop(wait_log=False)  # the flight is over; its log is finished below
        wall = time.perf_counter() - wall0
        if not interrupted:
            _check_exit(pair)
        elif not ((tmp / "sim.npz").exists() and (tmp / "fc.npz").exists()):
            raise KeyboardInterrupt  # stopped before either side had recorded anything
        result = merge_records(tmp / "sim.npz", tmp / "fc.npz", scenario, wall, truth,
                               ideal_sensors, realtime=rt)
        result.meta["log"] = str(log) if log is not None else None
        if wait_log:
            why = pair.wait_log()
            if why is not None:
                raise UserError(f"scenario {scenario.name}: {why}")
        result.meta["interrupted"] = interrupted
        if rt:
            result.meta["speed"] = spd
        return result


def _sim_time(child: Child | None) -> float | None:
    """The latest simulated time the FC reported (``fc: progress t=...``), if any."""
    if child is None:
        return None
    for line in reversed(child.lines[-8:]):
        m = PROGRESS_RE.match(line)
        if m:
            return float(m.group(1))
    return None


def _wait_with_progress(pair: Pair, limit: float, bar: Any, horizon: float,
                        wall0: float) -> None:
    end = time.monotonic() + limit
    sim_done: float | None = None
    while not pair.wait(0.25):
        if time.monotonic() > end:
            raise PairError(f"did not finish within {limit:g} s", EXIT_CHILD_FAILED)
        if pair.fc is not None and pair.fc.proc.poll() == EXIT_CONTROLLER:
            return  # the run ends with the controller's fault; the caller stops the sim
        if pair.sim is not None and pair.sim.proc.poll() == SIM_EXIT_DIVERGED:
            return  # the vehicle is lost; the caller stops the FC, which keeps its record
        if pair.cfg.realtime and pair.sim is not None and pair.sim.proc.poll() == 0:
            # Real time: the simulator owns time and has finished; the FC's last sensor
            # frame may have been lost on a faulty link, so it would wait and fail over.
            sim_done = sim_done or time.monotonic()
            if time.monotonic() - sim_done > FC_GRACE and pair.fc is not None \
                    and pair.fc.proc.poll() is None:
                pair.fc.proc.send_signal(signal.SIGINT)
        if bar is not None:
            t = _sim_time(pair.fc)
            wall = time.perf_counter() - wall0
            if t is not None:
                bar.advance(t, f"{t / max(wall, 1e-9):.1f}x real time", refresh=True)
    if bar is not None:
        bar.advance(horizon, "")


def _check_exit(pair: Pair) -> None:
    """A child that failed is a UserError; an FC stopped by its controller's fault is not
    (the run is scored, and fails: ``meta["controller_fault"]``), nor a sim whose vehicle
    diverged (scored as lost: ``diverged_at``), nor the FC stopped after it."""
    diverged = pair.sim is not None and pair.sim.proc.returncode == SIM_EXIT_DIVERGED
    for ch in pair.children():
        code = ch.proc.returncode
        if ch is pair.fc and code == EXIT_CONTROLLER:
            continue
        if diverged and (ch is pair.sim or code == EXIT_INTERRUPTED):
            continue
        if code not in (0, None):
            line = ch.error_line() or f"exit code {code}"
            raise UserError(f"SITL {ch.name} process failed (exit {code}): {line}")


def _join_realtime(k_fc: np.ndarray, k_sim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real time: FC rows (the last one per sensor step) with the sim row of that step.

    The FC runs on its own clock with the latest sensor frame, so a step may be
    controlled twice or not at all (link faults, jitter): samples are uneven.
    """
    import numpy as np

    last = len(k_fc) - 1 - np.unique(k_fc[::-1], return_index=True)[1]
    last = np.sort(last)
    sim_of = {int(k): i for i, k in enumerate(k_sim)}
    keep = [(i, sim_of[int(k_fc[i])]) for i in last if int(k_fc[i]) in sim_of]
    fi = np.array([a for a, _ in keep], dtype=np.int64)
    si = np.array([b for _, b in keep], dtype=np.int64)
    return fi, si


def merge_records(sim_path: Path, fc_path: Path, scenario: Scenario, wall: float,
                  truth: bool, ideal_sensors: bool, realtime: bool = False) -> RunResult:
    """One :class:`RunResult` from the sim's truth record and the FC's record."""
    import numpy as np

    from fomav.fc.record import load_record
    from fomav.scenario.events import scenario_events
    from fomav.scenario.inprocess import LOST_POSITION_ERROR, LOST_TILT
    from fomav.scenario.result import RunResult

    with np.load(sim_path, allow_pickle=False) as z:
        sim_t, state, dist = z["t"], z["state"], z["disturbance"]
        sim_meta = json.loads(str(z["meta"])) if "meta" in z.files else {}
    fc, internals, fc_meta = load_record(fc_path)
    period_us = round(1e6 / scenario.rates.control)
    k_fc = np.rint(fc["time_usec"] / period_us).astype(np.int64)
    k_sim = np.rint(sim_t * scenario.rates.control).astype(np.int64)
    # Sim-link faults leave steps the FC never saw (lost or superseded frames): join as in
    # real time (sim/linkfaults.py).
    if realtime or any(f.get("link") == "sim" for f in scenario.link_faults):
        fi, si = _join_realtime(k_fc, k_sim)
        n = len(fi)
    else:
        n = int(min(k_fc.max(initial=-1), k_sim.max(initial=-1)) + 1)
        idx_fc = np.full(n, -1)
        idx_sim = np.full(n, -1)
        ok = k_fc < n
        idx_fc[k_fc[ok]] = np.nonzero(ok)[0]
        ok = k_sim < n
        idx_sim[k_sim[ok]] = np.nonzero(ok)[0]
        missing = np.nonzero((idx_fc < 0) | (idx_sim < 0))[0]
        if missing.size:
            n = int(missing[0])  # the series end at the first step either side lacks
        fi, si = idx_fc[:n], idx_sim[:n]
    s = state[si]
    t = fc["t"][fi]
    ref_pos = fc["ref_pos"][fi]
    # Same "vehicle lost" rule as the in-process loop, applied after the fact.
    err = np.linalg.norm(s[:, 0:3] - ref_pos, axis=1)
    lost = ~((err < LOST_POSITION_ERROR) & (np.abs(s[:, 6]) < LOST_TILT)
             & (np.abs(s[:, 7]) < LOST_TILT))
    diverged_at = None
    if lost.any():
        cut = int(np.argmax(lost))
        diverged_at = float(t[cut])
        n, fi, si, s, t, ref_pos = cut, fi[:cut], si[:cut], s[:cut], t[:cut], ref_pos[:cut]
    summary = fc_meta.get("summary", {})
    flown = float(t[-1] + 1.0 / scenario.rates.control) if n else 0.0
    if diverged_at is None and sim_meta.get("exit_code") == SIM_EXIT_DIVERGED:
        diverged_at = flown  # the state the sim could not go on from: the step after the last
    meta = {
        "scenario": scenario.name,
        "source": str(scenario.source),
        "controller": fc_meta.get("controller"),
        "transport": "sitl-realtime" if realtime else "sitl-lockstep",
        "truth": truth,
        "ideal_sensors": ideal_sensors,
        "rates": {"physics": scenario.rates.physics, "control": scenario.rates.control},
        "duration": flown,
        "seed": scenario.seed,
        "wall_time": wall,
        "real_time_factor": flown / wall if wall > 0 else math.inf,
        "controller_fault": fc_meta.get("controller_fault"),
        "events": scenario_events(scenario),
        "fc": summary,
    }
    est = {f"est_{a}": fc["est_pos"][fi][:, i] for i, a in enumerate("xyz")}
    ints = {k: v[fi] for k, v in internals.items()}
    ints.update(est)
    return RunResult(
        t=t, pos=s[:, 0:3], vel=s[:, 3:6], euler=s[:, 6:9], euler_rate=s[:, 9:12],
        ref_pos=ref_pos, ref_vel=fc["ref_vel"][fi], ref_yaw=fc["ref_yaw"][fi],
        att_target=fc["att_target"][fi], thrust=fc["thrust"][fi], torque=fc["torque"][fi],
        motor_cmd=fc["motor_cmd"][fi], disturbance=dist[si], internals=ints, meta=meta,
        diverged_at=diverged_at,
    )
