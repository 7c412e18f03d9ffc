"""``fomav log plot``: PNG figures like the paper's, from the topics the FC writes.

Position and attitude against their references, tracking errors, the 3D path
and the control inputs. Truth (``/sim/truth``) is preferred over the estimate
(``/fc/state``) when both are present; attitude references come from
``/fc/control.attitude_target``. A figure whose topics are absent is skipped.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from fomav.errors import UserError
from fomav.log import topics as T
from fomav.log.reader import open_log

PLOT_TOPICS = (T.REFERENCE, T.STATE, T.TRUTH, T.CONTROL, T.MOTORS)
AXES = ("x", "y", "z")
ANGLES = ("φ", "θ", "ψ")


def _series(log: Any) -> dict[str, tuple[np.ndarray, list[Any]]]:
    data: dict[str, tuple[list[float], list[Any]]] = {t: ([], []) for t in PLOT_TOPICS}
    for topic, t_ns, obj in log.decoded(PLOT_TOPICS):
        data[topic][0].append(t_ns / 1e9)
        data[topic][1].append(obj)
    return {k: (np.asarray(v[0]), v[1]) for k, v in data.items() if v[0]}


def _col(objs: list[Any], key: str, i: int | None = None) -> np.ndarray:
    vals = [(o.get(key) if i is None else (o.get(key) or [None] * 3)[i]) for o in objs]
    return np.array([np.nan if v is None else v for v in vals], dtype=float)


def plot(path: str | os.PathLike[str], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write the figures into ``out_dir``; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log = open_log(path)
    s = _series(log)
    actual = s.get(T.TRUTH) or s.get(T.STATE)
    if not s or (actual is None and T.CONTROL not in s):
        raise UserError(f"{log.path}: nothing to plot; expected some of "
                        + ", ".join(PLOT_TOPICS))
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    label = "truth" if T.TRUTH in s else "estimate"
    ref = s.get(T.REFERENCE)
    ctrl = s.get(T.CONTROL)
    written: list[Path] = []

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        p = out / name
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)

    def tracking(title: str, name: str, key: str, target: Any, target_key: str,
                 names: tuple[str, ...], unit: str, scale: Any) -> None:
        """Three stacked axes: flown ``key`` solid, ``target_key`` of ``target`` dashed."""
        fig, axs = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
        for i, ax in enumerate(axs):
            ax.plot(actual[0], scale(_col(actual[1], key, i)), label=label)
            if target is not None:
                ax.plot(target[0], scale(_col(target[1], target_key, i)), "--",
                        label="reference")
            ax.set_ylabel(f"{names[i]} [{unit}]")
            ax.grid(True)
        axs[0].legend()
        axs[-1].set_xlabel("t [s]")
        fig.suptitle(title)
        save(fig, name)

    if actual is not None:
        tracking("Position (world NWU)", "position.png", "pos", ref, "pos", AXES, "m",
                 np.asarray)
        tracking("Attitude (ZYX Euler, paper frame)", "attitude.png", "euler", ctrl,
                 "attitude_target", ANGLES, "deg", np.degrees)

        if ref is not None:
            fig, axs = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
            for i in range(3):
                e = np.interp(actual[0], ref[0], _col(ref[1], "pos", i)) - _col(
                    actual[1], "pos", i)
                axs[0].plot(actual[0], e, label=f"e_{AXES[i]}")
            if ctrl is not None:
                for i in range(3):
                    e = np.interp(actual[0], ctrl[0], _col(ctrl[1], "attitude_target", i)) - \
                        _col(actual[1], "euler", i)
                    axs[1].plot(actual[0], np.degrees(e), label=f"e_{ANGLES[i]}")
            axs[0].set_ylabel("position error [m]")
            axs[1].set_ylabel("attitude error [deg]")
            axs[1].set_xlabel("t [s]")
            for ax in axs:
                ax.grid(True)
                ax.legend(loc="upper right")
            fig.suptitle("Tracking errors (reference - " + label + ")")
            save(fig, "errors.png")

        fig = plt.figure(figsize=(7, 6))
        ax = fig.add_subplot(projection="3d")
        ax.plot(_col(actual[1], "pos", 0), _col(actual[1], "pos", 1), _col(actual[1], "pos", 2),
                label=label)
        if ref is not None:
            ax.plot(_col(ref[1], "pos", 0), _col(ref[1], "pos", 1), _col(ref[1], "pos", 2), "--",
                    label="reference")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.legend()
        ax.set_title("3D path (world NWU, z up)")
        save(fig, "path3d.png")

    if ctrl is not None:
        motors = s.get(T.MOTORS)
        n = 3 if motors is not None else 2
        fig, axs = plt.subplots(n, 1, sharex=True, figsize=(8, 2.4 * n + 1))
        axs[0].plot(ctrl[0], _col(ctrl[1], "thrust"))
        axs[0].set_ylabel("U1 thrust [N]")
        for i, name in enumerate(("U2", "U3", "U4")):
            axs[1].plot(ctrl[0], _col(ctrl[1], "torque", i), label=name)
        axs[1].set_ylabel("torque [N m]")
        axs[1].legend(loc="upper right")
        if motors is not None:
            cmds = np.array([m.get("commands") or [] for m in motors[1]], dtype=float)
            for j in range(cmds.shape[1] if cmds.ndim == 2 else 0):
                axs[2].plot(motors[0], cmds[:, j], label=f"motor {j + 1}")
            axs[2].set_ylabel("motor command")
            axs[2].legend(loc="upper right")
        for ax in axs:
            ax.grid(True)
        axs[-1].set_xlabel("t [s]")
        fig.suptitle("Control inputs")
        save(fig, "controls.png")
    return written
