"""Figures off the critical path: a process that loads matplotlib while the runner works.

``fomav scenario run`` spends as long loading matplotlib as drawing with it.
:class:`FigureWorker` forks a process at the start of the command (the CLI has no
threads yet, and has imported little), which at once imports matplotlib and
draws a tiny figure (fonts, text layout, 3D axes) in a thread, at normal priority while
the runner parses, imports and checks on the other core. :meth:`~FigureWorker.quiet`
drops that thread to nice 19 before the pair is spawned, so that it takes only
idle time from the pair's start-up and the lockstep flight. After the flight it
draws the run's figures in two processes (itself and a fork of itself, which
shares the run's arrays), each taking the next group of figures, the costliest
first, from one pipe of group numbers.

Whatever goes wrong in the worker (it died, a figure raised), the figures are
drawn again in the calling process, so a bug shows its usual traceback. The
worker ignores Ctrl-C (the runner decides), and exits when the runner's end of
the pipe closes, whichever way the runner ended.

The worker's matplotlib is imported without the artists' generated ``set()``
signatures and property docstrings (:func:`fomav.plotting.lean_matplotlib`): nothing
in this process reads a docstring, and making them is over a third of the warm-up's CPU.
"""

from __future__ import annotations

import gc
import json
import multiprocessing
import os
import signal
import threading
import traceback
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the worker is forked before the runner imports numpy: it imports its own
    from fomav.scenario.result import RunResult

# Costliest first, so that two processes each taking the next one finish together; a group
# is drawn by one process on one reused grid (plots.reusing_grids). Measured on the nominal
# run, G instructions: controls + position + attitude 1.89 (2.16 each on its own grid),
# sliding 1.15, path2d 0.77, path3d 0.64, errors 0.58.
RUN_ORDER = (("controls", "position", "attitude"), ("sliding",), ("path2d",), ("path3d",),
             ("errors", "disturbances"))
COMPARE_ORDER = (("path3d",), ("errors",), ("path2d",), ("controls",))


class FigureWorker:
    """The worker process (warming up from its start); :meth:`plot_run` and
    :meth:`plot_comparison` as in :mod:`fomav.scenario.plots`, returning the same files
    in the same order."""

    def __init__(self) -> None:
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, self._conn), daemon=True,
                                 name="fomav-figures")
        self._proc.start()
        child.close()
        self._alive = True

    def quiet(self) -> None:
        """What is left of the warm-up at nice 19 (call it before the flight's processes
        start: they need both cores)."""
        self._send(("quiet",))

    def plot_run(self, r: RunResult, out_dir: str | Path) -> list[Path]:
        from fomav.scenario import plots

        return self._job(("run", plots.figure_data(r), str(out_dir)),
                         lambda: plots.plot_run(r, out_dir))

    def plot_comparison(self, runs: Mapping[str, RunResult], out_dir: str | Path) -> list[Path]:
        from fomav.scenario import plots

        slim = {name: plots.figure_data(r) for name, r in runs.items()}
        return self._job(("compare", slim, str(out_dir)),
                         lambda: plots.plot_comparison(runs, out_dir))

    def close(self) -> None:
        """Stop the worker (it exits on the closed pipe) and reap it."""
        if self._alive:
            self._send(None)
        self._alive = False
        self._conn.close()
        self._proc.join(2.0)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(1.0)

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _send(self, msg: Any) -> bool:
        if not self._alive:
            return False
        try:
            self._conn.send(msg)
            return True
        except (OSError, ValueError):
            self._alive = False
            return False

    def _job(self, msg: tuple, local: Callable[[], list[Path]]) -> list[Path]:
        """Send a drawing job; its files, or drawn here if the worker cannot."""
        if self._send(msg):
            try:
                status, value = self._conn.recv()
            except (EOFError, OSError):
                status, value = "dead", None
                self._alive = False
            if status == "ok":
                return [Path(p) for p in value]
        return local()


# --- the worker side ---------------------------------------------------------------------

def _serve(conn: Any, parent_end: Any) -> None:
    parent_end.close()  # ours is the only end left open here: EOF once the runner's closes
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from fomav.scenario.sitl_runner import die_with_parent

    die_with_parent()
    warming = threading.Thread(target=_warm_frozen, daemon=True)
    warming.start()  # its native_id is set once start() returns
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        if msg[0] == "quiet":
            if warming.is_alive():
                _lowest_priority(warming.native_id)
            continue
        warming.join()  # drawing needs what it loads; and no thread may run at the fork
        try:
            conn.send(("ok", [str(p) for p in _draw(msg)]))
        except Exception:  # the runner draws again itself and shows the traceback
            conn.send(("error", traceback.format_exc()))


def _lowest_priority(tid: int | None) -> None:
    """Nice 19 for one thread (Linux nice is per thread): it then takes only what the
    pair leaves idle, and never delays a wake-up of the sim or the FC. Drawing, in the
    main thread, stays at normal priority (a thread without an id is left as it is:
    ``0`` would be the calling thread, the drawing one)."""
    if tid is None:
        return
    try:
        os.setpriority(os.PRIO_PROCESS, tid, 19)
    except (OSError, AttributeError):
        pass


def _warm_frozen() -> None:
    """:func:`_warm` with the cyclic GC off (its passes over the growing heap are ~3 % of
    the import), then what it built frozen out of the GC's reach (the drawing's own
    passes walk only what drawing allocates)."""
    gc.disable()
    try:
        _warm()
    except Exception:  # drawing imports again and reports a real problem
        pass
    finally:
        gc.freeze()
        gc.enable()


def _warm() -> None:
    """Import what drawing needs and draw once: fonts, text layout, 3D axes, PNG."""
    import io

    from fomav.plotting import lean_matplotlib, new_figure, write_png

    lean_matplotlib()
    from fomav.scenario import plots  # noqa: F401  (matplotlib, mplot3d on first use)

    fig = new_figure(2, 2)
    fig.add_subplot(1, 2, 1).plot([0, 1], [0, 1], label="σ")
    ax = fig.add_subplot(1, 2, 2, projection="3d")
    ax.plot([0, 1], [0, 1], [0, 1])
    ax.set_title("x [m]")
    write_png(fig, io.BytesIO())


def _draw(msg: tuple) -> list[Path]:
    """Draw a job's figures in two processes: this one and a fork sharing its arrays."""
    from fomav.scenario import plots

    kind, data, out = msg
    if kind == "run":
        order, table, plot = RUN_ORDER, plots.FIGURES, plots.plot_run
    else:
        order, table, plot = COMPARE_ORDER, plots.COMPARE_FIGURES, plots.plot_comparison

    def one(group: Sequence[str]) -> dict[str, list[Path]]:
        with plots.reusing_grids():
            return {name: plot(data, out, [name]) for name in group}

    listed = {n for group in order for n in group}
    groups = [[n for n in g if n in table] for g in order] + [[n] for n in table
                                                                if n not in listed]
    done = _share([g for g in groups if g], one)
    return [p for name in table for p in done.get(name, [])]


def _share(groups: Sequence[Sequence[str]], draw: Callable[[Sequence[str]], dict[str, list[Path]]]
           ) -> dict[str, list[Path]]:
    """``{name: files}``, each group drawn once by whichever of two processes is free."""
    tickets_r, tickets_w = os.pipe()
    os.write(tickets_w, bytes(range(len(groups))))
    os.close(tickets_w)
    result_r, result_w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the helper: draw until the tickets run out, report, leave
        code = 0
        try:
            os.close(result_r)
            mine = _take(tickets_r, groups, draw)
            with os.fdopen(result_w, "w") as f:
                json.dump({k: [str(p) for p in v] for k, v in mine.items()}, f)
        except BaseException:
            code = 1
        finally:
            os._exit(code)
    os.close(result_w)
    try:
        done = _take(tickets_r, groups, draw)
    finally:
        with os.fdopen(result_r) as f:
            text = f.read()
        _, status = os.waitpid(pid, 0)
        os.close(tickets_r)
    if status != 0 or not text:
        raise RuntimeError("figure helper process failed")
    done.update({k: [Path(p) for p in v] for k, v in json.loads(text).items()})
    return done


def _take(tickets: int, groups: Sequence[Sequence[str]],
          draw: Callable[[Sequence[str]], dict[str, list[Path]]]) -> dict[str, list[Path]]:
    done: dict[str, list[Path]] = {}
    while True:
        b = os.read(tickets, 1)  # one byte at a time: each ticket to one process
        if not b:
            return done
        done.update(draw(groups[b[0]]))
