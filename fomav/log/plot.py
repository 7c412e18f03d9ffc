"""``fomav log plot``: PNG figures like the paper's, from the topics the FC writes.

Position and attitude against their references, tracking errors, the 3D path
(equal scales on x, y, z) and the control inputs. Truth (``/sim/truth``) is
preferred over the estimate (``/fc/state``) when both are present; attitude
references come from ``/fc/control.attitude_target``. Tracking errors exist only
while the controller runs (a ``/fc/control`` record within a period and a half,
as the scorer counts only rows with a command): none before arming, none after
disarming, none across a gap, so a landed vehicle does not keep its last error.
A figure whose topics are absent is skipped. Without ``--out`` the figures go
into ``<log name>-plots/`` beside the log.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fomav.errors import UserError
from fomav.log import topics as T
from fomav.log.reader import open_log
from fomav.plotting import BOX_3D, equal_axes_3d, line, new_figure, save, thin_path
from fomav.scenario.events import events_from, mark_events

PLOT_TOPICS = (T.REFERENCE, T.STATE, T.TRUTH, T.CONTROL, T.MOTORS)
AXES = ("x", "y", "z")
ANGLES = ("φ", "θ", "ψ")
GAP_PERIODS = 1.5  # a record further than this many periods from the next is a gap

Series = tuple[np.ndarray, list[Any]]


def default_out_dir(path: str | os.PathLike[str]) -> Path:
    """``runs/x/flight.mcap`` -> ``runs/x/flight-plots/`` (beside the log)."""
    p = Path(path)
    return p.with_name(f"{p.stem}-plots")


def _series(log: Any) -> dict[str, Series]:
    data: dict[str, tuple[list[float], list[Any]]] = {t: ([], []) for t in PLOT_TOPICS}
    for topic, t_ns, obj in log.decoded(PLOT_TOPICS):
        data[topic][0].append(t_ns / 1e9)
        data[topic][1].append(obj)
    return {k: (np.asarray(v[0]), v[1]) for k, v in data.items() if v[0]}


def _col(objs: list[Any], key: str, i: int | None = None) -> np.ndarray:
    vals = [(o.get(key) if i is None else (o.get(key) or [None] * 3)[i]) for o in objs]
    return np.array([np.nan if v is None else v for v in vals], dtype=float)


def _period(t: np.ndarray) -> float:
    return float(np.median(np.diff(t))) if len(t) > 1 else np.inf


def with_gaps(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` with a NaN after each gap in the records, so a line does not bridge it."""
    if len(t) < 2:
        return t, y
    gaps = np.flatnonzero(np.diff(t) > GAP_PERIODS * _period(t)) + 1
    return (np.insert(t.astype(float), gaps, np.nan), np.insert(y.astype(float), gaps, np.nan))


def controller_active(t: np.ndarray, control_t: np.ndarray) -> np.ndarray:
    """Which times ``t`` have a controller record within :data:`GAP_PERIODS` periods."""
    if len(control_t) == 0:
        return np.zeros(len(t), dtype=bool)
    i = np.searchsorted(control_t, t)
    before = control_t[np.clip(i - 1, 0, len(control_t) - 1)]
    after = control_t[np.clip(i, 0, len(control_t) - 1)]
    near = np.minimum(np.abs(t - before), np.abs(after - t))
    return near <= GAP_PERIODS * _period(control_t) if len(control_t) > 1 else near <= 0.0


def tracking_errors(actual: Series, ref: Series | None,
                    ctrl: Series | None) -> tuple[np.ndarray, np.ndarray | None]:
    """Position errors ``(N, 3)`` (reference - flown) and attitude errors (target - flown),
    at the flown samples; NaN where the controller was not running."""
    t = actual[0]
    active = controller_active(t, ctrl[0]) if ctrl is not None else np.ones(len(t), bool)
    pos = np.full((len(t), 3), np.nan)
    if ref is not None:
        for i in range(3):
            pos[:, i] = np.interp(t, ref[0], _col(ref[1], "pos", i)) - _col(actual[1], "pos", i)
        pos[~active] = np.nan
    att = None
    if ctrl is not None:
        att = np.column_stack([
            np.interp(t, ctrl[0], _col(ctrl[1], "attitude_target", i))
            - _col(actual[1], "euler", i) for i in range(3)])
        att[~active] = np.nan
    return pos, att


def plot(path: str | os.PathLike[str],
         out_dir: str | os.PathLike[str] | None = None) -> list[Path]:
    """Write the figures into ``out_dir`` (default :func:`default_out_dir`); their paths."""
    log = open_log(path)
    s = _series(log)
    actual = s.get(T.TRUTH) or s.get(T.STATE)
    if not s or (actual is None and T.CONTROL not in s):
        raise UserError(f"{log.path}: nothing to plot; expected some of "
                        + ", ".join(PLOT_TOPICS))
    out = Path(out_dir) if out_dir is not None else default_out_dir(path)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot create the folder ({exc.strerror})") from None
    label = "truth" if T.TRUTH in s else "estimate"
    ref, ctrl = s.get(T.REFERENCE), s.get(T.CONTROL)
    events = log_events(log)
    written: list[Path] = []
    if actual is not None:
        _tracking(written, out, "Position (world NWU)", "position.png", actual, "pos", label,
                  ref, "pos", "reference", AXES, "m", np.asarray, events)
        _tracking(written, out, "Attitude (ZYX Euler, paper frame)", "attitude.png", actual,
                  "euler", label, ctrl, "attitude_target", "target", ANGLES, "deg",
                  np.degrees, events)
        if ref is not None or ctrl is not None:
            _errors(written, out, actual, ref, ctrl, label, events)
        _path3d(written, out, actual, ref, label)
    if ctrl is not None:
        _controls(written, out, ctrl, s.get(T.MOTORS), events)
    return written


def log_events(log: Any) -> list[dict[str, Any]]:
    """The scenario's events (:mod:`fomav.scenario.events`) from the scenario text stored in
    the log's metadata; none for a log without one (a flight from a ground station)."""
    import yaml

    text = log.metadata.get("scenario", {}).get("text")
    try:
        tree = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        return []
    if not isinstance(tree, dict):
        return []
    sensors = tree.get("sensors") if isinstance(tree.get("sensors"), dict) else {}
    return events_from(tree.get("disturbances") or [], sensors.get("faults") or [],
                       tree.get("link_faults") or [], math.inf)


def _stack(n: int, height: float, title: str, events: Sequence[Mapping] = ()
           ) -> tuple[Any, list[Any]]:
    """``n`` stacked time axes; each scenario event a labelled vertical line."""
    fig = new_figure(8, height)
    axs = [fig.add_subplot(n, 1, i + 1) for i in range(n)]
    for ax in axs[1:]:
        ax.sharex(axs[0])
    for ax in axs:
        ax.grid(True)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    mark_events(axs, events)
    return fig, axs


def _tracking(written: list[Path], out: Path, title: str, name: str, actual: Series,
              key: str, label: str, target: Series | None, target_key: str,
              target_label: str, names: tuple[str, ...], unit: str, scale: Any,
              events: Sequence[Mapping] = ()) -> None:
    """Three stacked axes: flown ``key`` solid, ``target_key`` of ``target`` dashed."""
    fig, axs = _stack(3, 7, title, events)
    for i, ax in enumerate(axs):
        line(ax, actual[0], scale(_col(actual[1], key, i)), label=label)
        if target is not None:
            line(ax, *with_gaps(target[0], scale(_col(target[1], target_key, i))), "--",
                 label=target_label)
        ax.set_ylabel(f"{names[i]} [{unit}]")
    axs[0].legend()
    written.append(save(fig, out / name))


def _errors(written: list[Path], out: Path, actual: Series, ref: Series | None,
            ctrl: Series | None, label: str, events: Sequence[Mapping] = ()) -> None:
    pos, att = tracking_errors(actual, ref, ctrl)
    fig, axs = _stack(2, 6, f"Tracking errors (reference - {label}, while the controller runs)",
                      events)
    if ref is not None:
        for i in range(3):
            line(axs[0], actual[0], pos[:, i], label=f"e_{AXES[i]}")
    if att is not None:
        for i in range(3):
            line(axs[1], actual[0], np.degrees(att[:, i]), label=f"e_{ANGLES[i]}")
    axs[0].set_ylabel("position error [m]")
    axs[1].set_ylabel("attitude error [deg]")
    for ax in axs:
        if ax.lines:
            ax.legend(loc="upper right")
    written.append(save(fig, out / "errors.png"))


def _path3d(written: list[Path], out: Path, actual: Series, ref: Series | None,
            label: str) -> None:
    fig = new_figure(7, 6)
    ax = fig.add_subplot(projection="3d")
    p = np.column_stack([_col(actual[1], "pos", i) for i in range(3)])
    ax.plot(*p[thin_path(p)].T, label=label)
    if ref is not None:
        q = np.column_stack([_col(ref[1], "pos", i) for i in range(3)])
        ax.plot(*q[thin_path(q)].T, "--", label="reference")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    equal_axes_3d(ax)
    ax.legend()
    ax.set_title("3D path (world NWU, z up, equal scales)")
    written.append(save(fig, out / "path3d.png", BOX_3D))


def _controls(written: list[Path], out: Path, ctrl: Series, motors: Series | None,
              events: Sequence[Mapping] = ()) -> None:
    n = 3 if motors is not None else 2
    fig, axs = _stack(n, 2.4 * n + 1, "Control inputs", events)
    line(axs[0], *with_gaps(ctrl[0], _col(ctrl[1], "thrust")))
    axs[0].set_ylabel("U1 thrust [N]")
    for i, name in enumerate(("U2", "U3", "U4")):
        line(axs[1], *with_gaps(ctrl[0], _col(ctrl[1], "torque", i)), label=name)
    axs[1].set_ylabel("torque [N m]")
    axs[1].legend(loc="upper right")
    if motors is not None:
        cmds = np.array([m.get("commands") or [] for m in motors[1]], dtype=float)
        for j in range(cmds.shape[1] if cmds.ndim == 2 else 0):
            line(axs[2], motors[0], cmds[:, j], label=f"motor {j + 1}")
        axs[2].set_ylabel("motor command")
        if axs[2].lines:
            axs[2].legend(loc="upper right")
    written.append(save(fig, out / "controls.png"))
