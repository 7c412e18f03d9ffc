"""Run every benchmark module ``bench/bench_*.py`` (each has ``main() -> None``).

``python -m bench [NAME ...]`` runs only the named ones (``fractional``, ``model``...).
Benchmarks print ratios measured side by side in one run: these machines are
shared and noisy, so absolute microseconds are indicative only. Every tree measured has
its bytecode written first (a baseline's export too), as a user's runs have it.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    names = sorted(
        m.name.removeprefix("bench_")
        for m in pkgutil.iter_modules([str(Path(__file__).parent)])
        if m.name.startswith("bench_")
    )
    chosen = argv or names
    unknown = [n for n in chosen if n not in names]
    if unknown:
        print(f"bench: unknown benchmark {unknown[0]!r}; expected one of {names}", file=sys.stderr)
        return 2
    from bench.bench_inprocess import byte_compile

    byte_compile(Path(__file__).resolve().parents[1])  # the working tree as make core leaves it
    for name in chosen:
        print(f"== bench {name} ==", flush=True)
        importlib.import_module(f"bench.bench_{name}").main()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
