"""PNG figures of a scored run, like the paper's figures 3-20, and overlays of several runs.

From a :class:`~fomav.scenario.result.RunResult` (either transport): position and
attitude against their references, tracking errors, 2D and 3D paths, the
control inputs ``U1..U4`` and motor commands, the sliding variables ``σ`` (the
controller's ``sigma_*`` internals) and the applied disturbances. Paper frame
(NWU, z up), SI, angles in degrees on the axes. Lines are reduced to what the
figure can show (:mod:`fomav.plotting`); matplotlib's ``Agg`` canvas on plain
``Figure`` objects (no pyplot state), so plotting is safe in worker threads and
processes (:mod:`fomav.scenario.figworker` draws them beside the flight). Within
one :func:`plot_run` (or :func:`reusing_grids`), figures of the same stacked grid
are drawn on one figure, emptied between them: its axes and ticks are built once.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from fomav.plotting import (
    BOX_3D,
    STACKED,
    VIEWS,
    Margins,
    equal_axes_3d,
    line,
    new_figure,
    save,
    thin_path,
)
from fomav.scenario.events import mark_events
from fomav.scenario.metrics import sigma_channels, tracking_errors
from fomav.scenario.result import RunResult

# Internals the figures draw (sliding.png); the rest stay out of what is sent to a worker.
FIGURE_INTERNALS = ("S_", "sigma_")
POS = ("x", "y", "z")
ANG = ("φ", "θ", "ψ")
DIST = ("D_x", "D_y", "D_z", "D_φ", "D_θ", "D_ψ")


def _save(fig, out: Path, name: str, written: list[Path], margins: Margins = STACKED,
          events: Sequence[Mapping] = ()) -> None:
    """Write ``fig``; on time figures each scenario event is a labelled vertical line."""
    if events:
        mark_events(fig.axes, events)
    written.append(save(fig, out / name, margins))


def _events(r: RunResult) -> list:
    """The scenario's events (:mod:`fomav.scenario.events`) as the run recorded them."""
    return list(r.meta.get("events") or [])


_reuse = threading.local()  # .grids: {(rows, height): (fig, axes)} inside reusing_grids()


@contextmanager
def reusing_grids() -> Iterator[None]:
    """Inside, a stacked grid drawn before is emptied and drawn on again (building the
    axes and their ticks was ~20 % of such a figure); this thread only, nestable."""
    if getattr(_reuse, "grids", None) is not None:
        yield
        return
    _reuse.grids = {}
    try:
        yield
    finally:
        _reuse.grids = None


def _grid(n: int, title: str, height: float = 2.3) -> tuple[object, list]:
    """``n`` stacked time axes sharing x, a grid on each, titled: built, or one built
    before inside :func:`reusing_grids`, emptied."""
    grids = getattr(_reuse, "grids", None)
    key = (n, height)
    if grids is not None and key in grids:
        fig, axs = grids[key]
        _empty(axs)
    else:
        fig = new_figure(8, height * n + 0.8)
        axs = [fig.add_subplot(n, 1, i + 1) for i in range(n)]
        for ax in axs[1:]:
            ax.sharex(axs[0])
        for ax in axs:
            ax.grid(True, alpha=0.4)
        axs[-1].set_xlabel("t [s]")
        if grids is not None:
            grids[key] = (fig, axs)
    fig.suptitle(title)
    return fig, axs


def _empty(axs: list) -> None:
    """The axes as :func:`_grid` built them: no lines, texts, legend or y label; a fresh
    view (an axes left empty keeps it), limits, ticks and the colour cycle automatic."""
    from matplotlib.ticker import AutoLocator

    for ax in axs:
        for artist in [*ax.lines, *ax.texts, *ax.collections, *ax.patches]:
            artist.remove()
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        ax.set_ylabel("")
        ax.set_prop_cycle(None)
        ax.relim()
        ax.set(xlim=(0.0, 1.0), ylim=(0.0, 1.0))  # on x, for all the shared axes
        ax.xaxis.set_major_locator(AutoLocator())  # pinned by the last save
        ax.yaxis.set_major_locator(AutoLocator())
    for ax in axs:  # once every limit is set: setting shared x limits stops their autoscale
        ax.set_autoscale_on(True)


def _position(r: RunResult, out: Path, w: list[Path]) -> None:
    fig, axs = _grid(3, "Position and reference (world NWU, z up)")
    for i, ax in enumerate(axs):
        line(ax, r.t, r.pos[:, i], label="vehicle")
        line(ax, r.t, r.ref_pos[:, i], "--", label="reference")
        ax.set_ylabel(f"{POS[i]} [m]")
    axs[0].legend(loc="upper right")
    _save(fig, out, "position.png", w, events=_events(r))


def _attitude(r: RunResult, out: Path, w: list[Path]) -> None:
    fig, axs = _grid(3, "Attitude and targets (ZYX Euler, paper frame)")
    targets = np.column_stack([r.att_target[:, 0], r.att_target[:, 1], r.ref_yaw])
    for i, ax in enumerate(axs):
        line(ax, r.t, np.degrees(r.euler[:, i]), label="vehicle")
        line(ax, r.t, np.degrees(targets[:, i]), "--", label="target" if i < 2 else "ψ_d")
        ax.set_ylabel(f"{ANG[i]} [deg]")
    axs[0].legend(loc="upper right")
    _save(fig, out, "attitude.png", w, events=_events(r))


def _errors(r: RunResult, out: Path, w: list[Path]) -> None:
    e = tracking_errors(r)
    fig, axs = _grid(2, "Tracking errors e = y - y_d", height=2.8)
    for i in range(3):
        line(axs[0], r.t, e[:, i], label=f"e_{POS[i]}")
        line(axs[1], r.t, np.degrees(e[:, 3 + i]), label=f"e_{ANG[i]}")
    axs[0].set_ylabel("position [m]")
    axs[1].set_ylabel("attitude [deg]")
    for ax in axs:
        ax.legend(loc="upper right")
    _save(fig, out, "errors.png", w, events=_events(r))


def _thinned(runs: Mapping[str, RunResult]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The reference path (of the first run) and each run's path, thinned for drawing."""
    first = next(iter(runs.values()))
    ref = first.ref_pos[thin_path(first.ref_pos)]
    return ref, {name: r.pos[thin_path(r.pos)] for name, r in runs.items()}


def _paths2d(runs: Mapping[str, RunResult], out: Path, w: list[Path], suffix: str = "") -> None:
    ref, paths = _thinned(runs)
    fig = new_figure(11, 4.2)
    views = ((0, 1, "top view (x, y)"), (0, 2, "side view (x, z)"), (1, 2, "side view (y, z)"))
    for j, (a, b, title) in enumerate(views):
        ax = fig.add_subplot(1, 3, j + 1)
        ax.plot(ref[:, a], ref[:, b], "k--", lw=1, label="reference")
        for name, p in paths.items():
            ax.plot(p[:, a], p[:, b], label=name)
        ax.set_xlabel(f"{POS[a]} [m]")
        ax.set_ylabel(f"{POS[b]} [m]")
        ax.set_title(title, y=1.0)  # placed, not moved clear of ticks above (none here)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.4)
    fig.axes[0].legend(loc="best", fontsize="small")
    _save(fig, out, f"path2d{suffix}.png", w, VIEWS)


def _path3d(runs: Mapping[str, RunResult], out: Path, w: list[Path], suffix: str = "") -> None:
    ref, paths = _thinned(runs)
    fig = new_figure(7, 6)
    ax = fig.add_subplot(projection="3d")
    ax.plot(*ref.T, "k--", lw=1, label="reference")
    for name, p in paths.items():
        ax.plot(*p.T, label=name)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    equal_axes_3d(ax)
    ax.legend(loc="best", fontsize="small")
    ax.set_title("3D path (world NWU, z up, equal scales)")
    _save(fig, out, f"path3d{suffix}.png", w, BOX_3D)


def _controls(r: RunResult, out: Path, w: list[Path]) -> None:
    fig, axs = _grid(3, "Control inputs")
    line(axs[0], r.t, r.thrust)
    axs[0].set_ylabel("U1 thrust [N]")
    for i, name in enumerate(("U2 (τ_φ)", "U3 (τ_θ)", "U4 (τ_ψ)")):
        line(axs[1], r.t, r.torque[:, i], label=name)
    axs[1].set_ylabel("torque [N m]")
    axs[1].legend(loc="upper right")
    for j in range(r.motor_cmd.shape[1]):
        line(axs[2], r.t, r.motor_cmd[:, j], label=f"motor {j + 1}")
    axs[2].set_ylabel("motor command")
    axs[2].legend(loc="upper right", ncol=4, fontsize="small")
    _save(fig, out, "controls.png", w, events=_events(r))


def _sliding(r: RunResult, out: Path, w: list[Path]) -> None:
    """Sliding surfaces ``S`` (eqs. 57-62) and variables ``σ`` (eq. 16); none for PID."""
    groups = {"S": {k[2:]: v for k, v in r.internals.items() if k.startswith("S_")},
              "σ": {k.removeprefix("sigma_"): v for k, v in sigma_channels(r).items()}}
    groups = {k: v for k, v in groups.items() if v}
    if not groups:
        return  # PID and other controllers without sliding variables
    fig, axs = _grid(2 * len(groups), "Sliding variables", height=2.1)
    row = 0
    for sym, chans in groups.items():
        for axis, v in chans.items():
            ax = axs[row] if axis in POS else axs[row + 1]
            line(ax, r.t, v, label=f"{sym}_{axis}", lw=0.8)
        axs[row].set_ylabel(f"{sym}, translation")
        axs[row + 1].set_ylabel(f"{sym}, rotation")
        row += 2
    for ax in axs:
        if ax.lines:
            ax.legend(loc="upper right", ncol=3, fontsize="small")
    _save(fig, out, "sliding.png", w, events=_events(r))


def _disturbances(r: RunResult, out: Path, w: list[Path]) -> None:
    d = r.disturbance
    if not np.any(d):
        return
    fig, axs = _grid(2, "Applied disturbances (eq. 49, m/s² and rad/s²)", height=2.8)
    for i in range(6):
        if np.any(d[:, i]):
            line(axs[0] if i < 3 else axs[1], r.t, d[:, i], label=DIST[i], lw=0.8)
    for ax in axs:
        if ax.lines:
            ax.legend(loc="upper right")
    _save(fig, out, "disturbances.png", w, events=_events(r))


Figure = Callable[[RunResult, Path, list[Path]], None]
# In the order of the run folder's listing (docs/runner.md); by name for a subset.
FIGURES: dict[str, Figure] = {
    "position": _position, "attitude": _attitude, "errors": _errors,
    "path2d": lambda r, out, w: _paths2d({"vehicle": r}, out, w),
    "path3d": lambda r, out, w: _path3d({"vehicle": r}, out, w),
    "controls": _controls, "sliding": _sliding, "disturbances": _disturbances,
}


def figure_data(r: RunResult) -> RunResult:
    """``r`` with only the internals the figures draw (a tenth of the bytes to send)."""
    keep = {k: v for k, v in r.internals.items() if k.startswith(FIGURE_INTERNALS)}
    return dataclasses.replace(r, internals=keep)


def plot_run(r: RunResult, out_dir: str | Path, names: Sequence[str] | None = None) -> list[Path]:
    """The figures of one run (``names``: those of :data:`FIGURES`, default all) into
    ``out_dir``; returns the files written (a figure with nothing to show is skipped)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    if len(r) < 2:
        return written
    with reusing_grids():
        for name in FIGURES if names is None else names:
            FIGURES[name](r, out, written)
    return written


Runs = Mapping[str, RunResult]


def _errors_compare(runs: Runs, out: Path, w: list[Path]) -> None:
    fig, axs = _grid(3, "Tracking error, per run")
    for name, r in runs.items():
        e = tracking_errors(r)
        line(axs[0], r.t, np.linalg.norm(e[:, :3], axis=1), label=name)
        line(axs[1], r.t, np.degrees(np.max(np.abs(e[:, 3:5]), axis=1)), label=name)
        line(axs[2], r.t, np.degrees(np.abs(e[:, 5])), label=name)
    axs[0].set_ylabel("|p - p_d| [m]")
    axs[1].set_ylabel("max |e_φ|, |e_θ| [deg]")
    axs[2].set_ylabel("|e_ψ| [deg]")
    axs[0].legend(loc="upper right")
    _save(fig, out, "errors_compare.png", w, events=_events(next(iter(runs.values()))))


def _controls_compare(runs: Runs, out: Path, w: list[Path]) -> None:
    fig, axs = _grid(2, "Control inputs, per run", height=2.8)
    for name, r in runs.items():
        line(axs[0], r.t, r.thrust, label=name, lw=0.9)
        line(axs[1], r.t, np.linalg.norm(r.torque, axis=1), label=name, lw=0.9)
    axs[0].set_ylabel("U1 [N]")
    axs[1].set_ylabel("|(U2, U3, U4)| [N m]")
    axs[0].legend(loc="upper right")
    _save(fig, out, "controls_compare.png", w, events=_events(next(iter(runs.values()))))


COMPARE_FIGURES: dict[str, Callable[[Runs, Path, list[Path]], None]] = {
    "path2d": lambda runs, out, w: _paths2d(runs, out, w, "_compare"),
    "path3d": lambda runs, out, w: _path3d(runs, out, w, "_compare"),
    "errors": _errors_compare, "controls": _controls_compare,
}


def plot_comparison(runs: Runs, out_dir: str | Path,
                    names: Sequence[str] | None = None) -> list[Path]:
    """Overlays of several runs of one scenario (e.g. one per controller); ``names``
    as :func:`plot_run`'s, of :data:`COMPARE_FIGURES`."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    runs = {k: r for k, r in runs.items() if len(r) >= 2}
    if not runs:
        return written
    with reusing_grids():
        for name in COMPARE_FIGURES if names is None else names:
            COMPARE_FIGURES[name](runs, out, written)
    return written
