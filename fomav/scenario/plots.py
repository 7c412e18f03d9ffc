"""PNG figures of a scored run, like the paper's figures 3-20, and overlays of several runs.

From a :class:`~fomav.scenario.result.RunResult` (either transport): position and
attitude against their references, tracking errors, 2D and 3D paths, the
control inputs ``U1..U4`` and motor commands, the sliding variables ``σ`` (the
controller's ``sigma_*`` internals) and the applied disturbances. Paper frame
(NWU, z up), SI, angles in degrees on the axes. Matplotlib's ``Agg`` canvas on
plain :class:`~matplotlib.figure.Figure` objects (no pyplot state), so plotting
is safe in worker threads and processes.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from fomav.scenario.metrics import sigma_channels, tracking_errors
from fomav.scenario.result import RunResult

POS = ("x", "y", "z")
ANG = ("φ", "θ", "ψ")
DIST = ("D_x", "D_y", "D_z", "D_φ", "D_θ", "D_ψ")
DPI = 100


def _save(fig: Figure, out: Path, name: str, written: list[Path]) -> None:
    fig.tight_layout()
    path = out / name
    fig.savefig(path, dpi=DPI)
    written.append(path)


def _grid(n: int, title: str, height: float = 2.3) -> tuple[Figure, list]:
    fig = Figure(figsize=(8, height * n + 0.8))
    axs = [fig.add_subplot(n, 1, i + 1) for i in range(n)]
    for ax in axs[1:]:
        ax.sharex(axs[0])
    for ax in axs:
        ax.grid(True, alpha=0.4)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    return fig, axs


def _position(r: RunResult, out: Path, w: list[Path]) -> None:
    fig, axs = _grid(3, "Position and reference (world NWU, z up)")
    for i, ax in enumerate(axs):
        ax.plot(r.t, r.pos[:, i], label="vehicle")
        ax.plot(r.t, r.ref_pos[:, i], "--", label="reference")
        ax.set_ylabel(f"{POS[i]} [m]")
    axs[0].legend(loc="upper right")
    _save(fig, out, "position.png", w)


def _attitude(r: RunResult, out: Path, w: list[Path]) -> None:
    fig, axs = _grid(3, "Attitude and targets (ZYX Euler, paper frame)")
    targets = np.column_stack([r.att_target[:, 0], r.att_target[:, 1], r.ref_yaw])
    for i, ax in enumerate(axs):
        ax.plot(r.t, np.degrees(r.euler[:, i]), label="vehicle")
        ax.plot(r.t, np.degrees(targets[:, i]), "--", label="target" if i < 2 else "ψ_d")
        ax.set_ylabel(f"{ANG[i]} [deg]")
    axs[0].legend(loc="upper right")
    _save(fig, out, "attitude.png", w)


def _errors(r: RunResult, out: Path, w: list[Path]) -> None:
    e = tracking_errors(r)
    fig, axs = _grid(2, "Tracking errors e = y - y_d", height=2.8)
    for i in range(3):
        axs[0].plot(r.t, e[:, i], label=f"e_{POS[i]}")
        axs[1].plot(r.t, np.degrees(e[:, 3 + i]), label=f"e_{ANG[i]}")
    axs[0].set_ylabel("position [m]")
    axs[1].set_ylabel("attitude [deg]")
    for ax in axs:
        ax.legend(loc="upper right")
    _save(fig, out, "errors.png", w)


def _paths(runs: Mapping[str, RunResult], out: Path, w: list[Path], suffix: str = "") -> None:
    first = next(iter(runs.values()))
    fig = Figure(figsize=(11, 4.2))
    views = ((0, 1, "top view (x, y)"), (0, 2, "side view (x, z)"), (1, 2, "side view (y, z)"))
    for j, (a, b, title) in enumerate(views):
        ax = fig.add_subplot(1, 3, j + 1)
        ax.plot(first.ref_pos[:, a], first.ref_pos[:, b], "k--", lw=1, label="reference")
        for name, r in runs.items():
            ax.plot(r.pos[:, a], r.pos[:, b], label=name)
        ax.set_xlabel(f"{POS[a]} [m]")
        ax.set_ylabel(f"{POS[b]} [m]")
        ax.set_title(title)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.4)
    fig.axes[0].legend(loc="best", fontsize="small")
    _save(fig, out, f"path2d{suffix}.png", w)

    fig = Figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*first.ref_pos.T, "k--", lw=1, label="reference")
    for name, r in runs.items():
        ax.plot(*r.pos.T, label=name)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="best", fontsize="small")
    ax.set_title("3D path (world NWU, z up)")
    _save(fig, out, f"path3d{suffix}.png", w)


def _controls(r: RunResult, out: Path, w: list[Path]) -> None:
    fig, axs = _grid(3, "Control inputs")
    axs[0].plot(r.t, r.thrust)
    axs[0].set_ylabel("U1 thrust [N]")
    for i, name in enumerate(("U2 (τ_φ)", "U3 (τ_θ)", "U4 (τ_ψ)")):
        axs[1].plot(r.t, r.torque[:, i], label=name)
    axs[1].set_ylabel("torque [N m]")
    axs[1].legend(loc="upper right")
    for j in range(r.motor_cmd.shape[1]):
        axs[2].plot(r.t, r.motor_cmd[:, j], label=f"motor {j + 1}")
    axs[2].set_ylabel("motor command")
    axs[2].legend(loc="upper right", ncol=4, fontsize="small")
    _save(fig, out, "controls.png", w)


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
            ax.plot(r.t, v, label=f"{sym}_{axis}", lw=0.8)
        axs[row].set_ylabel(f"{sym}, translation")
        axs[row + 1].set_ylabel(f"{sym}, rotation")
        row += 2
    for ax in axs:
        if ax.lines:
            ax.legend(loc="upper right", ncol=3, fontsize="small")
    _save(fig, out, "sliding.png", w)


def _disturbances(r: RunResult, out: Path, w: list[Path]) -> None:
    d = r.disturbance
    if not np.any(d):
        return
    fig, axs = _grid(2, "Applied disturbances (eq. 49, m/s² and rad/s²)", height=2.8)
    for i in range(6):
        if np.any(d[:, i]):
            (axs[0] if i < 3 else axs[1]).plot(r.t, d[:, i], label=DIST[i], lw=0.8)
    for ax in axs:
        if ax.lines:
            ax.legend(loc="upper right")
    _save(fig, out, "disturbances.png", w)


FIGURES: tuple[Callable[[RunResult, Path, list[Path]], None], ...] = (
    _position, _attitude, _errors, _controls, _sliding, _disturbances)


def plot_run(r: RunResult, out_dir: str | Path) -> list[Path]:
    """Every figure of one run into ``out_dir``; returns the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    if len(r) < 2:
        return written
    for fig in FIGURES[:3]:
        fig(r, out, written)
    _paths({"vehicle": r}, out, written)
    for fig in FIGURES[3:]:
        fig(r, out, written)
    return written


def plot_comparison(runs: Mapping[str, RunResult], out_dir: str | Path) -> list[Path]:
    """Overlays of several runs of one scenario (e.g. one per controller)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    runs = {k: r for k, r in runs.items() if len(r) >= 2}
    if not runs:
        return written
    _paths(runs, out, written, "_compare")
    fig, axs = _grid(3, "Tracking error, per run")
    for name, r in runs.items():
        e = tracking_errors(r)
        axs[0].plot(r.t, np.linalg.norm(e[:, :3], axis=1), label=name)
        axs[1].plot(r.t, np.degrees(np.max(np.abs(e[:, 3:5]), axis=1)), label=name)
        axs[2].plot(r.t, np.degrees(np.abs(e[:, 5])), label=name)
    axs[0].set_ylabel("|p - p_d| [m]")
    axs[1].set_ylabel("max |e_φ|, |e_θ| [deg]")
    axs[2].set_ylabel("|e_ψ| [deg]")
    axs[0].legend(loc="upper right")
    _save(fig, out, "errors_compare.png", written)
    fig, axs = _grid(2, "Control inputs, per run", height=2.8)
    for name, r in runs.items():
        axs[0].plot(r.t, r.thrust, label=name, lw=0.9)
        axs[1].plot(r.t, np.linalg.norm(r.torque, axis=1), label=name, lw=0.9)
    axs[0].set_ylabel("U1 [N]")
    axs[1].set_ylabel("|(U2, U3, U4)| [N m]")
    axs[0].legend(loc="upper right")
    _save(fig, out, "controls_compare.png", written)
    return written
