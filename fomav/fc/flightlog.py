"""The flight controller's MCAP log: what :class:`~fomav.fc.process.FlightController` calls.

Why a writer process: in the lockstep pair both processes share one core
(docs/sitl.md), so every microsecond the FC spends logging adds to the step.
Building ~15 JSON records, base64 of every frame and zstd compression cost
the real pair ~25-40 % of its step in this process (``bench/bench_log.py``).
So the FC only packs each step into a compact binary record (a few µs) and
hands batches through a pipe to a forked writer process on the other core(s),
which builds the MCAP file with :class:`fomav.log.FlightLog` (``docs/log.md``).

The FC's side (:class:`FcLog`):

* :meth:`FcLog.open` at the end of the FC's constructor: metadata (scenario
  file text, vehicle, gains, FC options; the writer adds version and command
  line), the parameter table at start, a tap on the sim link so every datagram
  in and out is seen, and the writer process;
* :meth:`FcLog.step` once per control step, **after** HIL_ACTUATOR_CONTROLS
  went out: the frames seen since the last step and the step (state,
  reference, command with its internals, motors, loop timing);
* :meth:`FcLog.say` for every line the FC prints (a ``foxglove.Log`` event:
  sim link up, failsafe, stop...);
* :meth:`FcLog.close` at exit: the run's summary as metadata; waits until the
  writer has finished the file (summary and indexes).

Other links (the GCS and offboard links) log through :meth:`FcLog.mavlink`,
parameter changes through :meth:`FcLog.param`; both are stamped with the FC's
sim clock. Log time is the sim clock: ``time_usec * 1000``.

The writer's side (:class:`LogRecorder`) turns records into topics: decimation
by ``FlightLog.wants`` (records it will not keep are never built), truth and
GPS decoded from the logged frames, arming changes and deadline misses as
events. Crash window: ``kill -9`` of the FC loses at most the records not yet
handed over (:data:`FLUSH_STEPS` steps); the writer sees the pipe close and
finishes the file. If the writer dies too, the file is cut after its last
complete chunk (``flush_interval``, 0.5 s) and ``fomav log recover`` mends it.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import signal
import struct
import sys
import time
import traceback
from collections.abc import Iterable, Mapping
from functools import partial
from pathlib import Path
from typing import Any

import orjson
import yaml

from fomav.control.base import Command, Reference, VehicleState
from fomav.errors import UserError
from fomav.fc.sources import Home, truth_pose
from fomav.log import FlightLog
from fomav.log import topics as T
from fomav.log.writer import reference_dict, state_dict
from mavshared import frames as fr
from mavshared.codec import MSG_HIL_GPS, MSG_HIL_STATE_QUATERNION, MSG_ODOMETRY, Decoder
from mavshared.rtsched import background_priority

LOG_DIR = Path("logs")
MISS_EVENT_PERIOD_NS = 1_000_000_000  # at most one deadline-miss event per sim second
FLUSH_STEPS = 10  # steps packed before a batch goes to the writer (20 ms of sim at 500 Hz)
FLUSH_BYTES = 256 * 1024
BACKLOG_WAIT = 256 * 1024  # bytes held in the FC while the writer lags; beyond: wait for it
CLOSE_TIMEOUT = 60.0  # s the FC waits for the writer to finish the file
PIPE_SIZE = 1 << 20
_NAN = float("nan")
_SAT_EPS = 1e-9

# Records from the FC to the writer: header (kind, payload length, t_ns), payload.
_HDR = struct.Struct("<BIQ")
K_FRAMES, K_STEP, K_KEYS, K_EVENT, K_PARAM, K_META = range(1, 7)
_N_STATE = 19  # pos, vel, acc, euler, euler_rate, euler_acc (3 each), omega_r
_N_REF = 12  # pos, vel, acc (3 each), yaw, yaw_rate, yaw_acc
_N_CMD = 7  # thrust, torque (3), attitude_target (3)
_N_TAIL = 4  # compute_us, lateness_us, period (s), deadline misses
F_ARMED, F_CMD = 1, 2
_LINK_CODE = {(link, d): 2 * i + j for i, link in enumerate(T.LINKS)
              for j, d in enumerate(T.DIRECTIONS)}
_CODE_LINK = {v: k for k, v in _LINK_CODE.items()}


def default_log_path(tag: str = "fc", directory: Path = LOG_DIR) -> Path:
    """``logs/2026-12-14T08-30-00Z-fc.mcap`` (UTC now); ``-2``, ``-3``... if it exists."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H-%M-%SZ")
    path = directory / f"{stamp}-{tag}.mcap"
    n = 2
    while path.exists():
        path = directory / f"{stamp}-{tag}-{n}.mcap"
        n += 1
    return path


def split_frames(data: bytes) -> list[bytes]:
    """The MAVLink 2 frames of one datagram (the sim packs several into one), by length."""
    out = []
    i, n = 0, len(data)
    while i + 12 <= n and data[i] == 0xFD:
        end = i + 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
        if end > n:
            break
        out.append(data[i:end])
        i = end
    if i < n:
        out.append(data[i:])  # not a frame: the writer counts it as bad
    return out


def other_cpus() -> set[int] | None:
    """CPUs this process is not pinned to (the log writer goes there), or None.

    In lockstep ``fomav sitl`` pins the FC to a core of its own and the sim to
    the other (docs/sitl.md): the writer shares the sim's core (``SCHED_BATCH``,
    a fair share); the log's work on the FC's core would add to every step.
    """
    try:
        others = set(range(os.cpu_count() or 1)) - os.sched_getaffinity(0)
    except (AttributeError, OSError):
        return None
    return others or None


def command_line(argv: list[str] | None = None) -> list[str]:
    """The command line as a user typed it (``python -m fomav`` shown as ``fomav``)."""
    argv = list(sys.argv if argv is None else argv)
    if argv and (argv[0].endswith(("fomav/__main__.py", "/fomav")) or argv[0] == "fomav"):
        argv[0] = "fomav"
    return argv


def _file_text(path: Path | None) -> str:
    if path is None:
        return ""
    try:
        return Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        return f"<unreadable: {exc}>"


def _flat(tree: Any, prefix: str = "") -> dict[str, Any]:
    """Nested gains to ``a.b.c`` keys (metadata values are strings)."""
    if not isinstance(tree, Mapping):
        return {prefix: tree}
    out: dict[str, Any] = {}
    for k, v in tree.items():
        out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


def fc_metadata(fc: Any) -> dict[str, dict[str, Any]]:
    """Scenario, vehicle, gains and FC options of one run, as MCAP metadata maps."""
    from fomav.control import controller_choice, controller_class, resolve_gains

    o = fc.opts
    sc = o.scenario
    meta: dict[str, dict[str, Any]] = {}
    if sc is not None:
        meta["scenario"] = {"name": sc.name, "file": str(sc.source), "text": _file_text(sc.source),
                            "duration": sc.duration, "seed": sc.seed}
    else:
        meta["scenario"] = {"name": "", "file": "", "text": ""}
    vehicle = o.vehicle or (sc.vehicle if sc else None)
    vpath = Path(vehicle) if vehicle is not None else None
    meta["vehicle"] = {"file": str(vpath or "paper-quad (default)"), "text": _file_text(vpath),
                       "mass": fc.airframe.mass, "rotors": len(fc.airframe.rotors)}
    name, source = controller_choice(sc, o.controller, o.gains)
    try:
        tree = resolve_gains(controller_class(name), source)
    except Exception as exc:  # noqa: BLE001 - the controller was built; keep the log going
        tree = {"error": str(exc)}
    meta["gains"] = {"controller": name, "source": str(source) if source is not None
                     else "defaults", "yaml": yaml.safe_dump(tree, sort_keys=False),
                     **_flat(tree)}
    meta["fc"] = {"rate_hz": fc.rate, "mode": "realtime" if o.realtime else "lockstep",
                  "speed": o.speed, "state_source": "truth" if o.truth else "estimator",
                  "sim": f"{o.sim[0]}:{o.sim[1]}",
                  "home": f"{fc.home.lat},{fc.home.lon},{fc.home.alt}",
                  "frames": "paper NWU/FLU on /fc, /sim, /pose, /tf; MAVLink NED/FRD on /mavlink"}
    for k, v in o.extra_meta.items():
        meta.setdefault("extra", {})[k] = v
    return meta


def _param_store(fc: Any) -> Any:
    """The FC's parameter store (the GCS side's, :mod:`fomav.params`), or None."""
    store = getattr(getattr(fc, "gcs", None), "params", None)
    return store if store is not None and hasattr(store, "__iter__") else None


class FcLog:
    """The FC's side of the log; see the module doc. Build it with :meth:`open`."""

    def __init__(self, fc: Any, path: Path, sink: Any, flush_steps: int = FLUSH_STEPS):
        self.fc = fc
        self.path = path
        self.t_ns = 0
        self.dropped = 0  # bytes of records dropped because the writer lagged too far
        self._sink = sink
        self._buf = bytearray()
        self._pending: list[tuple[int, bytes]] = []
        self._keys: tuple[str, ...] = ()
        self._structs: dict[tuple[bool, int, int], struct.Struct] = {}
        self._flush_steps = flush_steps
        self._steps = 0
        self._last_wall: float | None = None
        self._closed = False

    @classmethod
    def open(cls, fc: Any, path: Path, *, process: bool = True, flush_steps: int = FLUSH_STEPS,
             **writer: Any) -> FcLog:
        """Start the run's log at ``path`` (parents created); an unwritable path is a
        UserError. ``process=False`` writes in this process (no fork; tests, benches)."""
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            open(path, "wb").close()  # noqa: SIM115 - the error, if any, is the user's
        except OSError as exc:
            raise UserError(f"--log {path}: cannot write the log "
                            f"({exc.strerror or exc})") from None
        spec = {"path": str(path), "metadata": fc_metadata(fc), "command_line": command_line(),
                "home": (fc.home.lat, fc.home.lon, fc.home.alt),
                "nominal": fc.dt / fc.opts.speed if fc.opts.realtime else None,
                "writer": writer}
        if process and hasattr(os, "fork"):
            sink: Any = _PipeSink(spec)
        else:
            sink = _DirectSink(LogRecorder.from_spec(spec))
        self = cls(fc, path, sink, flush_steps)
        store = _param_store(fc)
        if store is not None:
            self.params_at_start(store)
        gcs = getattr(fc, "gcs", None)
        if gcs is not None and hasattr(gcs, "log_hook"):
            gcs.log_hook = self.param  # parameter changes, as FcGcs applies them
            for endpoint in gcs.links:  # GCS and offboard traffic, both directions
                endpoint.tap = partial(self.mavlink, endpoint.name)
        fc.link.tap = self._tap
        return self

    # --- records ---------------------------------------------------------------------------

    def _put(self, kind: int, t_ns: int, payload: bytes) -> None:
        buf = self._buf
        buf += _HDR.pack(kind, len(payload), t_ns)
        buf += payload

    def _put_json(self, kind: int, t_ns: int, obj: Any) -> None:
        self._put(kind, t_ns, orjson.dumps(obj, default=str,
                                           option=orjson.OPT_SERIALIZE_NUMPY))

    def flush(self) -> None:
        """Hand what is packed to the writer (never blocks; a lagging writer is buffered)."""
        if self._pending:
            self._pack_frames(self.t_ns)
        if self._buf:
            data, self._buf = self._buf, bytearray()
            self.dropped += self._sink.write(data)
        self._steps = 0

    # --- hooks for links and parameters ---------------------------------------------------

    def _tap(self, direction: str, data: bytes, _msgs: list[Any] | None) -> None:
        """SimLink tap: keep the datagram; it is packed after the next actuator send."""
        self._pending.append((_LINK_CODE["sim", direction], data))

    def mavlink(self, link: str, direction: str, frame: bytes, msg: Any = None) -> None:
        """Frames on another link (``gcs``, ``offboard``; one frame or one datagram),
        logged at the next step (``msg`` is accepted for symmetry; the writer decodes).
        A pymavlink message's frame is ``msg.get_msgbuf()``."""
        self._pending.append((_LINK_CODE[link, direction], bytes(frame)))

    def _pack_frames(self, t_ns: int) -> None:
        pending, self._pending = self._pending, []
        put = self._put
        for code, data in pending:
            put(K_FRAMES, t_ns, bytes((code,)) + data)

    def param(self, t_ns: int | None, name: str, value: float, mav_type: int) -> None:
        """A parameter change (``t_ns`` None: now on the sim clock)."""
        self._put_json(K_PARAM, self.t_ns if t_ns is None else t_ns,
                       [name, float(value), int(mav_type)])

    def params_at_start(self, params: Iterable[Any]) -> None:
        """Every parameter's value (objects with ``name``, ``value``, ``kind``)."""
        for p in params:
            self.param(self.t_ns, p.name, p.value, p.kind)

    def say(self, text: str, err: bool = False) -> None:
        """A line the FC printed, as a ``foxglove.Log`` event (errors at level error)."""
        if self._closed:
            return
        if self._pending:
            self._pack_frames(self.t_ns)
        self._put_json(K_EVENT, self.t_ns, ["error" if err else "info", text])
        self.flush()

    # --- per step ------------------------------------------------------------------------

    def _struct(self, has_cmd: bool, n_motors: int, n_keys: int) -> struct.Struct:
        key = (has_cmd, n_motors, n_keys)
        st = self._structs.get(key)
        if st is None:
            n = _N_STATE + _N_REF + (_N_CMD + n_keys if has_cmd else 0) + n_motors + _N_TAIL
            st = self._structs[key] = struct.Struct(f"<BB{n}d")
        return st

    def step(self, time_usec: int, armed: bool, state: Any, ref: Any, cmd: Any,
             motors: list[float], compute_us: float, lateness_us: float = 0.0) -> None:
        """Pack one control step (call it after the actuator frame was sent)."""
        t_ns = time_usec * 1000
        self.t_ns = t_ns
        now = time.perf_counter()
        period = now - self._last_wall if self._last_wall is not None else _NAN
        self._last_wall = now
        if self._pending:
            self._pack_frames(t_ns)
        s, r = state, ref
        vals = (*s.pos, *s.vel, *s.acc, *s.euler, *s.euler_rate, *s.euler_acc, s.omega_r,
                *r.pos, *r.vel, *r.acc, r.yaw, r.yaw_rate, r.yaw_acc)
        flags = F_ARMED if armed else 0
        n_keys = 0
        if cmd is not None:
            internals = cmd.internals
            keys = tuple(internals)
            if keys != self._keys:
                self._keys = keys
                self._put_json(K_KEYS, t_ns, keys)
            n_keys = len(keys)
            flags |= F_CMD
            vals += (cmd.thrust, *cmd.torque, *cmd.attitude_target, *internals.values())
        clock = getattr(self.fc, "clock", None)
        vals += (*motors, compute_us, lateness_us, period,
                 clock.misses if clock is not None else 0)
        st = self._struct(cmd is not None, len(motors), n_keys)
        try:
            packed = st.pack(flags, len(motors), *vals)
        except struct.error:  # a value that is not a number (a user controller's internal)
            packed = st.pack(flags, len(motors), *map(_as_float, vals))
        self._put(K_STEP, t_ns, packed)
        self._steps += 1
        if self._steps >= self._flush_steps or len(self._buf) > FLUSH_BYTES:
            self.flush()

    # --- exit ---------------------------------------------------------------------------

    def close(self, code: int, summary: Mapping[str, Any] | None = None) -> None:
        """The run's summary as metadata; wait until the writer has finished the file."""
        if self._closed:
            return
        self._closed = True
        try:
            self.fc.link.tap = None
        except AttributeError:
            pass
        s = dict(summary or {})
        s["exit_code"] = code
        if self.dropped:
            s["log_dropped_bytes"] = self.dropped
        waited = getattr(self._sink, "waited", 0.0)
        if waited:
            s["log_wait_s"] = round(waited, 6)  # the FC waited this long for its writer
        self._put_json(K_META, self.t_ns, ["summary", {
            k: v if isinstance(v, str | int | float) or v is None
            else yaml.safe_dump(v, default_flow_style=True).strip()
            for k, v in _plain(s).items()}])
        self.flush()
        self._sink.close()


class _DirectSink:
    """Records straight into a :class:`LogRecorder` in this process."""

    def __init__(self, recorder: LogRecorder):
        self.recorder = recorder

    def write(self, data: bytearray) -> int:
        self.recorder.feed(data)
        return 0

    def close(self) -> None:
        self.recorder.close()


class _PipeSink:
    """Records through a pipe to a forked writer process (:func:`_writer_main`)."""

    def __init__(self, spec: dict[str, Any]):
        rfd, wfd = os.pipe()
        try:
            import fcntl

            fcntl.fcntl(wfd, fcntl.F_SETPIPE_SZ, PIPE_SIZE)
        except (ImportError, AttributeError, OSError):
            pass
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the writer
            os.close(wfd)
            _writer_main(rfd, spec)  # never returns
        os.close(rfd)
        os.set_blocking(wfd, False)
        self.pid = pid
        self.fd: int | None = wfd
        self.backlog = bytearray()
        self.waited = 0.0  # s the FC waited for a lagging writer

    def write(self, data: bytearray) -> int:
        """Write what the pipe takes, keep the rest for the next call; when more than
        :data:`BACKLOG_WAIT` is held, wait for the writer (what the FC holds is what a
        ``kill -9`` would lose). Returns the bytes dropped (the writer is gone)."""
        fd = self.fd
        if fd is None:
            return len(data)
        if self.backlog:
            self.backlog += data
            data = self.backlog
        try:
            try:
                n = os.write(fd, data)
            except BlockingIOError:
                n = 0
            if len(data) - n > BACKLOG_WAIT:
                t0 = time.perf_counter()
                os.set_blocking(fd, True)
                try:
                    while len(data) - n > BACKLOG_WAIT // 2:
                        n += os.write(fd, memoryview(data)[n:])
                finally:
                    os.set_blocking(fd, False)
                    self.waited += time.perf_counter() - t0
        except OSError:  # the writer is gone: nothing more can be logged
            self.fd = None
            self.backlog = bytearray()
            return len(data)
        self.backlog = bytearray(data[n:]) if n < len(data) else bytearray()
        return 0

    def close(self) -> None:
        """Send the rest (blocking, bounded), close the pipe, wait for the writer."""
        fd = self.fd
        if fd is not None:
            os.set_blocking(fd, True)
            try:
                if self.backlog:
                    os.write(fd, self.backlog)
            except OSError:
                pass
            os.close(fd)
            self.fd = None
        end = time.monotonic() + CLOSE_TIMEOUT
        while time.monotonic() < end:
            try:
                pid, _ = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:
                return
            if pid:
                return
            time.sleep(0.005)
        print(f"fc: log writer still busy after {CLOSE_TIMEOUT:g} s; leaving it to finish",
              file=sys.stderr, flush=True)


def _writer_main(rfd: int, spec: dict[str, Any]) -> None:
    """The forked writer: records from ``rfd`` into the MCAP file, until the pipe closes."""
    code = 0
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):  # it stops when the FC's pipe closes
            signal.signal(sig, signal.SIG_IGN)
        os.closerange(3, rfd)  # the FC's sockets and files are not the writer's
        os.closerange(rfd + 1, 1 << 16)
        cpus = other_cpus()
        if cpus:
            try:
                os.sched_setaffinity(0, cpus)
            except OSError:
                pass
        background_priority(spec["nominal"] is not None)  # never in the FC's way
        rec = LogRecorder.from_spec(spec)
        buf = bytearray()
        while True:
            chunk = os.read(rfd, PIPE_SIZE)
            if not chunk:
                break
            buf += chunk
            used = rec.feed(buf)
            del buf[:used]
        rec.close()
    except BaseException:  # noqa: BLE001 - one report, then out without the FC's cleanup
        print("fc: log writer failed:", traceback.format_exc().strip().splitlines()[-1],
              file=sys.stderr, flush=True)
        code = 1
    finally:
        os._exit(code)


class LogRecorder:
    """The writer's side: FC records into topics of a :class:`~fomav.log.FlightLog`."""

    def __init__(self, log: FlightLog, home: Home, nominal: float | None):
        self.log = log
        self.home = home
        self.nominal = nominal
        self.decoder = Decoder()
        self.keys: tuple[str, ...] = ()
        self._truth: Any = None
        self._truth_odometry = False
        self._armed: bool | None = None
        self._period_max = 0.0
        self._misses = 0
        self._miss_event_ns = -MISS_EVENT_PERIOD_NS
        self._handlers = {K_FRAMES: self._frames, K_STEP: self._step, K_KEYS: self._set_keys,
                          K_EVENT: self._event, K_PARAM: self._param, K_META: self._meta}

    @classmethod
    def from_spec(cls, spec: dict[str, Any]) -> LogRecorder:
        log = FlightLog(spec["path"], metadata=spec["metadata"],
                        command_line=spec["command_line"], **spec["writer"])
        return cls(log, Home(*spec["home"]), spec["nominal"])

    def feed(self, buf: bytearray | bytes) -> int:
        """Handle every complete record in ``buf``; returns the bytes used."""
        off, n = 0, len(buf)
        hdr = _HDR.size
        view = memoryview(buf)
        handlers = self._handlers
        try:
            while off + hdr <= n:
                kind, length, t_ns = _HDR.unpack_from(buf, off)
                end = off + hdr + length
                if end > n:
                    break
                handlers[kind](t_ns, bytes(view[off + hdr:end]))
                off = end
        finally:
            view.release()
        return off

    def close(self) -> None:
        self.log.close()

    # --- record kinds ---------------------------------------------------------------------

    def _frames(self, t_ns: int, payload: bytes) -> None:
        link, direction = _CODE_LINK[payload[0]]
        data = payload[1:]
        frames = split_frames(data)
        msgs = self.decoder.feed(data) if link == "sim" and direction == "in" else None
        if msgs is not None and len(msgs) != len(frames):
            msgs = None  # a frame the decoder dropped: the writer decodes each itself
        self.log.mavlink_frames(link, direction, t_ns, frames, msgs)
        if msgs:
            for m in msgs:
                self._note(t_ns, m)

    def _note(self, t_ns: int, m: Any) -> None:
        mid = m.msgid
        if mid == MSG_ODOMETRY:
            self._truth, self._truth_odometry = m, True
        elif mid == MSG_HIL_STATE_QUATERNION and not self._truth_odometry:
            self._truth = m
        elif mid == MSG_HIL_GPS and m.fix_type >= 2:
            ok = m.eph != 65535 and m.epv != 65535
            h, v = (m.eph * 0.01) ** 2, (m.epv * 0.01) ** 2
            self.log.location_fix(t_ns, m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3,
                                  covariance=(h, 0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, v) if ok
                                  else None, covariance_type=1 if ok else 0)

    def _set_keys(self, _t_ns: int, payload: bytes) -> None:
        self.keys = tuple(orjson.loads(payload))

    def _event(self, t_ns: int, payload: bytes) -> None:
        level, text = orjson.loads(payload)
        self.log.event(level, text, t_ns, name="fc")

    def _param(self, t_ns: int, payload: bytes) -> None:
        name, value, kind = orjson.loads(payload)
        self.log.param(t_ns, name, value, kind)

    def _meta(self, _t_ns: int, payload: bytes) -> None:
        name, data = orjson.loads(payload)
        self.log.metadata(name, data)

    def _step(self, t_ns: int, payload: bytes) -> None:
        flags, n_motors = payload[0], payload[1]
        v = struct.unpack_from(f"<{(len(payload) - 2) // 8}d", payload, 2)
        state = VehicleState(t_ns * 1e-9, v[0:3], v[3:6], v[6:9], v[9:12], v[12:15], v[15:18],
                             v[18])
        ref = Reference(v[19:22], v[22:25], v[25:28], v[28], v[29], v[30])
        i = _N_STATE + _N_REF
        cmd = None
        if flags & F_CMD:
            k = len(self.keys)
            cmd = Command(v[i], v[i + 1:i + 4], v[i + 4:i + 7],
                          dict(zip(self.keys, v[i + 7:i + 7 + k], strict=True)))
            i += _N_CMD + k
        motors = v[i:i + n_motors]
        compute_us, lateness_us, period, misses = v[i + n_motors:i + n_motors + _N_TAIL]
        self.step(t_ns, bool(flags & F_ARMED), state, ref, cmd, motors, compute_us,
                  lateness_us, period, int(misses))

    def step(self, t_ns: int, armed: bool, state: Any, ref: Any, cmd: Any,
             motors: Any, compute_us: float, lateness_us: float, period: float,
             misses: int) -> None:
        """One control step's topics (each built only when its rate is due)."""
        log = self.log
        wants = log.wants
        if armed != self._armed:
            if self._armed is not None or armed:
                log.event("info", "armed" if armed else "disarmed", t_ns, name="fc")
            self._armed = armed
        if cmd is not None and wants(T.CONTROL, t_ns):
            log.control(t_ns, cmd)
        if wants(T.STATE, t_ns):
            log.record(T.STATE, t_ns, state_dict(state), "fomav.VehicleState")
        if wants(T.REFERENCE, t_ns):
            log.record(T.REFERENCE, t_ns, reference_dict(ref), "fomav.Reference")
        if wants(T.MOTORS, t_ns):
            log.record(T.MOTORS, t_ns, {
                "commands": motors,
                "saturated": [u <= _SAT_EPS or u >= 1.0 - _SAT_EPS for u in motors]},
                "fomav.Motors")
        self._timing(t_ns, period, compute_us, lateness_us, misses)
        if wants(T.POSE_ESTIMATED, t_ns) or wants(T.TF, t_ns):
            q = fr.euler_to_quat(*state.euler)
            log.pose(T.POSE_ESTIMATED, t_ns, T.WORLD_FRAME, state.pos, q)
            log.transform(t_ns, T.WORLD_FRAME, T.BODY_FRAME, state.pos, q)
        if self._truth is not None:
            self._truth_records(t_ns)

    def _timing(self, t_ns: int, period: float, compute_us: float, lateness_us: float,
                misses: int) -> None:
        if period > self._period_max:
            self._period_max = period
        if misses > self._misses:
            if t_ns - self._miss_event_ns >= MISS_EVENT_PERIOD_NS:
                self.log.event("warning", f"deadline missed ({misses} in total)", t_ns,
                               name="fc")
                self._miss_event_ns = t_ns
            self._misses = misses
        if not self.log.wants(T.TIMING, t_ns):
            return
        nominal = self.nominal
        self.log.record(T.TIMING, t_ns, {
            "period": period,
            "jitter": period - nominal if nominal is not None else _NAN,
            "compute": compute_us * 1e-6,
            "deadline_misses": misses,
            "lateness": lateness_us * 1e-6,
            "period_max": self._period_max,  # longest period since the last record
        }, "fomav.LoopTiming")
        self._period_max = 0.0

    def _truth_records(self, t_ns: int) -> None:
        log = self.log
        wants = log.wants
        need_truth = wants(T.TRUTH, t_ns)
        need_pose = wants(T.POSE_TRUTH, t_ns) or wants(T.TF_TRUTH, t_ns)
        if not (need_truth or need_pose):
            return
        q, pos, vel, omega = truth_pose(self._truth, self.home)
        if need_truth:
            log.record(T.TRUTH, t_ns, {"pos": pos, "vel": vel, "euler": fr.quat_to_euler(q),
                                       "rates": omega}, "fomav.Truth")
        if need_pose:
            log.pose(T.POSE_TRUTH, t_ns, T.WORLD_FRAME, pos, q)
            log.transform(t_ns, T.WORLD_FRAME, T.TRUTH_BODY_FRAME, pos, q, topic=T.TF_TRUTH)


def _as_float(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return _NAN


def _plain(obj: Any) -> Any:
    """numpy scalars and tuples to plain Python (for YAML in the summary metadata)."""
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if hasattr(obj, "item"):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    return obj
