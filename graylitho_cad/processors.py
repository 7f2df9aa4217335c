"""How many processors this process may use, and how many of them the machine leaves idle:
the one rule for the threads of a render and of a correction; and the thread that loads
compiled kernels beside other work."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import threading
    from collections.abc import Callable


def usable() -> int:
    """Processors this process may run on (its affinity where the system says, else all)."""
    count = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, count or 1)


def idle() -> int:
    """Of :func:`usable`, those the load average over the last minute leaves to this process
    (which, already running, may be one of the load): on a busy machine, threads would only
    share a processor."""
    count = usable()
    try:
        others = max(0.0, os.getloadavg()[0] - 1.0)
    except (AttributeError, OSError):  # not known here: take them as idle
        others = 0.0
    return max(1, min(count, round(count - others)))


def in_background(load: Callable[[], object], name: str) -> threading.Thread:
    """Run ``load()`` in a daemon thread called ``name`` and return the thread: the loading of
    compiled kernels (numba and their cached machine code) beside other work. An exception in
    it is dropped: the caller meets it again, and reports it, when it calls the kernel itself."""
    import contextlib
    import threading

    def run() -> None:
        with contextlib.suppress(Exception):  # met again where the kernel is called
            load()

    thread = threading.Thread(target=run, name=name, daemon=True)
    thread.start()
    return thread
