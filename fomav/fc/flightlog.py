"""The flight controller's MCAP log: what :class:`~fomav.fc.process.FlightController` calls.

One :class:`FcLog` per run wraps a :class:`fomav.log.FlightLog` (``docs/log.md``)
and keeps the FC's side to four calls:

* :meth:`FcLog.open` at the end of the FC's constructor: metadata (scenario
  file text, vehicle, gains, FC options; the writer adds version and command
  line), the parameter table at start, and a tap on the sim link so every
  datagram in and out is seen;
* :meth:`FcLog.step` once per control step, **after** HIL_ACTUATOR_CONTROLS
  went out (the sim integrates meanwhile): the frames seen since the last step,
  then the step's records, each built only when the writer's decimation
  (``FlightLog.wants``) will keep it;
* :meth:`FcLog.say` for every line the FC prints (a ``foxglove.Log`` event:
  sim link up, failsafe, stop...); arming changes and deadline misses are
  detected here;
* :meth:`FcLog.close` at exit: the run's summary as metadata, then the file's
  summary and indexes.

Other links (the GCS and offboard links) log through :meth:`FcLog.mavlink`,
parameter changes through :meth:`FcLog.param`; both are stamped with the FC's
sim clock. Log time is the sim clock: ``time_usec * 1000``.
"""

from __future__ import annotations

import datetime as _dt
import math
import sys
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from fomav.errors import UserError
from fomav.fc.sources import truth_pose
from fomav.log import FlightLog
from fomav.log import topics as T
from fomav.log.writer import control_dict, reference_dict, state_dict
from mavshared import frames as fr
from mavshared.codec import MSG_HIL_GPS, MSG_HIL_STATE_QUATERNION, MSG_ODOMETRY

LOG_DIR = Path("logs")
MISS_EVENT_PERIOD_NS = 1_000_000_000  # at most one deadline-miss event per sim second
PENDING_LIMIT = 256  # frames buffered between steps before they are written anyway
_NAN = float("nan")
_SAT_EPS = 1e-9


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
    from fomav.control import controller_class, resolve_gains
    from fomav.fc.process import controller_choice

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
    """The FC's logging object; see the module doc. Build it with :meth:`open`."""

    def __init__(self, log: FlightLog, fc: Any):
        self.log = log
        self.fc = fc
        self.path = log.path
        self.t_ns = 0
        self._pending: list[tuple[str, str, bytes, Any]] = []
        self._truth: Any = None
        self._truth_odometry = False
        self._armed: bool | None = None
        self._last_wall: float | None = None
        self._period_max = 0.0
        self._misses = 0
        self._miss_event_ns = -MISS_EVENT_PERIOD_NS
        self._nominal = fc.dt / fc.opts.speed if fc.opts.realtime else None
        self._closed = False

    @classmethod
    def open(cls, fc: Any, path: Path, **writer: Any) -> FcLog:
        """Start the run's log at ``path`` (parents created); an unwritable path is a UserError."""
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            log = FlightLog(path, metadata=fc_metadata(fc), command_line=command_line(),
                            **writer)
        except OSError as exc:
            raise UserError(f"--log {path}: cannot write the log "
                            f"({exc.strerror or exc})") from None
        self = cls(log, fc)
        store = _param_store(fc)
        if store is not None:
            self.params_at_start(store)
        gcs = getattr(fc, "gcs", None)
        if gcs is not None and hasattr(gcs, "log_hook"):
            gcs.log_hook = self.param  # parameter changes, as FcGcs applies them
        fc.link.tap = self._tap
        return self

    # --- hooks for links and parameters ---------------------------------------------------

    def _tap(self, direction: str, data: bytes, msgs: list[Any] | None) -> None:
        """SimLink tap: buffer the datagram; it is written after the next actuator send."""
        pending = self._pending
        pending.append(("sim", direction, data, msgs))
        if len(pending) > PENDING_LIMIT:
            self._drain(self.t_ns)

    def mavlink(self, link: str, direction: str, frame: bytes, msg: Any = None) -> None:
        """One frame on another link (``gcs``, ``offboard``), logged at the next step.

        ``msg`` is the decoded message (a pymavlink message's ``get_msgbuf()`` is
        its frame), else the writer decodes ``frame`` when its rate is due.
        """
        self._pending.append((link, direction, frame, [msg] if msg is not None else None))
        if len(self._pending) > PENDING_LIMIT:
            self._drain(self.t_ns)

    def param(self, t_ns: int | None, name: str, value: float, mav_type: int) -> None:
        """A parameter change (``t_ns`` None: now on the sim clock)."""
        self.log.param(self.t_ns if t_ns is None else t_ns, name, float(value), int(mav_type))

    def params_at_start(self, params: Iterable[Any]) -> None:
        """Every parameter's value (objects with ``name``, ``value``, ``kind``)."""
        for p in params:
            self.log.param(self.t_ns, p.name, float(p.value), int(p.kind))

    def say(self, text: str, err: bool = False) -> None:
        """A line the FC printed, as a ``foxglove.Log`` event (errors at level error)."""
        if self._closed:
            return
        self._drain(self.t_ns)
        self.log.event("error" if err else "info", text, self.t_ns, name="fc")

    # --- per step ------------------------------------------------------------------------

    def _drain(self, t_ns: int) -> None:
        """Write the buffered frames at ``t_ns``; note truth and GPS on the way."""
        pending = self._pending
        if not pending:
            return
        self._pending = []
        mavlink = self.log.mavlink
        for link, direction, data, msgs in pending:
            if msgs is not None and len(msgs) == 1 and len(data) > 2 and len(data) == (
                    12 + data[1] + (13 if data[2] & 1 else 0)):
                frames: list[bytes] = [data]
            else:
                frames = split_frames(data)
                if msgs is not None and len(frames) != len(msgs):
                    msgs = None
            for i, frame in enumerate(frames):
                m = msgs[i] if msgs is not None else None
                mavlink(link, direction, t_ns, frame, m)
                if m is not None and link == "sim" and direction == "in":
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

    def step(self, time_usec: int, armed: bool, state: Any, ref: Any, cmd: Any,
             motors: list[float], compute_us: float, lateness_us: float = 0.0) -> None:
        """Log one control step (call it after the actuator frame was sent)."""
        t_ns = time_usec * 1000
        self.t_ns = t_ns
        now = time.perf_counter()
        period = now - self._last_wall if self._last_wall is not None else _NAN
        self._last_wall = now
        if period > self._period_max:
            self._period_max = period
        if self._pending:
            self._drain(t_ns)
        if armed != self._armed:
            if self._armed is not None or armed:
                self.log.event("info", "armed" if armed else "disarmed", t_ns, name="fc")
            self._armed = armed
        log = self.log
        wants = log.wants
        if cmd is not None and wants(T.CONTROL, t_ns):
            log.record(T.CONTROL, t_ns, control_dict(cmd), "fomav.Control")
        if wants(T.STATE, t_ns):
            log.record(T.STATE, t_ns, state_dict(state), "fomav.VehicleState")
        if wants(T.REFERENCE, t_ns):
            log.record(T.REFERENCE, t_ns, reference_dict(ref), "fomav.Reference")
        if wants(T.MOTORS, t_ns):
            log.record(T.MOTORS, t_ns, {
                "commands": motors,
                "saturated": [u <= _SAT_EPS or u >= 1.0 - _SAT_EPS for u in motors]},
                "fomav.Motors")
        self._timing(t_ns, period, compute_us, lateness_us)
        if wants(T.POSE_ESTIMATED, t_ns) or wants(T.TF, t_ns):
            q = fr.euler_to_quat(*state.euler)
            log.pose(T.POSE_ESTIMATED, t_ns, T.WORLD_FRAME, state.pos, q)
            log.transform(t_ns, T.WORLD_FRAME, T.BODY_FRAME, state.pos, q)
        if self._truth is not None:
            self._truth_records(t_ns)

    def _timing(self, t_ns: int, period: float, compute_us: float, lateness_us: float) -> None:
        clock = getattr(self.fc, "clock", None)
        misses = int(clock.misses) if clock is not None else 0
        if misses > self._misses:
            if t_ns - self._miss_event_ns >= MISS_EVENT_PERIOD_NS:
                self.log.event("warning", f"deadline missed ({misses} in total)", t_ns,
                               name="fc")
                self._miss_event_ns = t_ns
            self._misses = misses
        if not self.log.wants(T.TIMING, t_ns):
            return
        nominal = self._nominal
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
        q, pos, vel, omega = truth_pose(self._truth, self.fc.home)
        if need_truth:
            log.record(T.TRUTH, t_ns, {"pos": pos, "vel": vel, "euler": fr.quat_to_euler(q),
                                       "rates": omega}, "fomav.Truth")
        if need_pose:
            log.pose(T.POSE_TRUTH, t_ns, T.WORLD_FRAME, pos, q)
            log.transform(t_ns, T.WORLD_FRAME, T.TRUTH_BODY_FRAME, pos, q, topic=T.TF_TRUTH)

    # --- exit ---------------------------------------------------------------------------

    def close(self, code: int, summary: Mapping[str, Any] | None = None) -> None:
        """Write what is buffered, the run's summary as metadata, and finish the file."""
        if self._closed:
            return
        self._drain(self.t_ns)
        self._closed = True
        try:
            self.fc.link.tap = None
        except AttributeError:
            pass
        s = dict(summary or {})
        s["exit_code"] = code
        self.log.metadata("summary", {k: v if isinstance(v, str | int | float) or v is None
                                      else yaml.safe_dump(v, default_flow_style=True).strip()
                                      for k, v in _plain(s).items()})
        self.log.close()

    @property
    def stats(self) -> dict[str, int]:
        return dict(self.log.stats)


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
