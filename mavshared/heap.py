"""Python's cyclic GC around the start-up of the two processes (both sides use it).

While a process imports (numpy, pymavlink, the controllers) and builds its tables,
CPython runs dozens of young collections over the growing heap: ~12 ms of the
flight controller's start-up and ~10 ms of the simulator's, measured, to free a
few hundred objects of a few 10^5. None of that heap becomes garbage later, and
a generation-2 pass over it mid-flight took 14-40 ms (docs/fc.md, "Clock"). So
the GC is off while a process starts (:func:`startup_heap`), and what it built
is then frozen, moved out of the GC's reach without a collection
(:func:`freeze_heap`); the GC runs again on what the flight allocates.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


def freeze_heap() -> None:
    """Move every object alive now out of the GC's reach (no collection first: at the end
    of start-up it would walk the whole heap to free a few hundred objects)."""
    gc.freeze()


@contextmanager
def startup_heap() -> Iterator[None]:
    """No cyclic GC inside; on leaving without an error the heap is frozen. The GC's
    state before is restored either way (a failed start in a test process leaves it on)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
        freeze_heap()
    finally:
        if enabled:
            gc.enable()
