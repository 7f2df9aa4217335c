"""How many processors this process may use, and how many of them the machine leaves idle:
the one rule for the threads of a render and of a correction."""

from __future__ import annotations

import os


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
