"""The one entry point, ``fomav``: each command lives in :mod:`fomav.commands`."""

from __future__ import annotations

import argparse
import importlib
import sys

from fomav.errors import EXIT_USAGE, UserError


def shadowing_line() -> str:
    """The one line when ``import fomav`` found a folder, not this package.

    A folder named ``fomav`` on ``PYTHONPATH`` without ``__init__.py`` (the
    clone itself, when PYTHONPATH names the folder that holds it so that one's
    own controller imports) becomes a namespace package that hides the real one.
    """
    import fomav

    where = ", ".join(dict.fromkeys(str(p) for p in getattr(fomav, "__path__", []))) or "?"
    return (f"fomav: error: the folder {where} hides the fomav package (a folder named "
            "'fomav' on PYTHONPATH, e.g. the clone); put your own modules in a folder "
            "without a 'fomav' in it and set PYTHONPATH to that folder (README: Your own "
            "controller)")


try:
    from fomav import __version__
except ImportError:  # only the namespace package of a shadowing folder lacks it
    print(shadowing_line(), file=sys.stderr)
    sys.exit(EXIT_USAGE)

# Command modules, each exposing ``register(subparsers)``; a module's parser sets
# ``func(args) -> int``. Imported lazily-by-name so one broken command cannot
# stop the others from working.
COMMAND_MODULES = (
    "fomav.commands.scenario",
    "fomav.commands.sweep",
    "fomav.commands.tune",
    "fomav.commands.results",
    "fomav.commands.sitl",
    "fomav.commands.sim",
    "fomav.commands.fc",
    "fomav.commands.log",
    "fomav.commands.replay",
)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; with ``command``, only that command's module is imported and registered.

    ``fomav fc`` and ``fomav sim`` start inside every SITL pair: loading the other eight
    command modules (and what they import) would only delay them.
    """
    parser = argparse.ArgumentParser(prog="fomav", description=__doc__)
    parser.add_argument("--version", action="version", version=f"fomav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        if command is not None and name.rpartition(".")[2] != command:
            continue
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # not written yet
                continue
            raise
        module.register(sub)
    return parser


def _command(argv: list[str]) -> str | None:
    """``argv[0]`` when it names one of our commands, else None (all are loaded: help, errors)."""
    names = {m.rpartition(".")[2] for m in COMMAND_MODULES}
    return argv[0] if argv and argv[0] in names else None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    _one_blas_thread()
    from mavshared.heap import startup_heap

    with startup_heap():  # the parser imports the command's modules: no GC passes over them
        parser = build_parser(_command(argv))
        args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    _note_plain_core(args.command)
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"fomav: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("fomav: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `fomav log info LOG | head`: the reader had what it wanted
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def _one_blas_thread() -> None:
    """One OpenBLAS thread for numpy, unless the environment chose (``BLAS_THREADS``).

    numpy's OpenBLAS starts a thread per core when numpy is imported: ~30 ms of CPU in
    every fomav process, 60 ms of wall on a loaded 2-core machine (docs/performance.md),
    while fomav's arrays are too small for a BLAS call to gain from threads. Set before
    numpy is imported; the processes a command starts inherit it.
    """
    import os

    if not any(os.environ.get(name) for name in BLAS_THREADS):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


def _note_plain_core(command: str) -> None:
    """One line when the per-step core was installed without a compiler, or parts of it
    were edited since the build (docs/performance.md).

    Said by the command a user typed, not by the ``fc``/``sim`` children of a pair.
    """
    from mavshared.compiled import NOT_BUILT, pure_python_forced, runs_as_source, stale

    if command in ("fc", "sim") or pure_python_forced():
        return
    unbuilt, changed = stale()  # one look at the core's files
    if unbuilt:
        print(NOT_BUILT, file=sys.stderr)
    elif changed:
        files = ", ".join(name.replace(".", "/") + ".py" for name in changed)
        print(f"fomav: note: {files} edited since the core was built: {len(runs_as_source())} "
              "core modules run as plain Python, slower (make core rebuilds them)",
              file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
