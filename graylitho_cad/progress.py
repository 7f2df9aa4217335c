"""Progress of long work: a bar on stderr (tqdm) when stderr is a terminal and the work lasts
longer than about a second; a callback for Python callers; nothing at all when silenced.

Each long loop (correction iterations and windows, tiles, sweep cells, exposure fields, GDSII
levels, manifest rows) counts its steps with a :class:`Meter`::

    with meter("correcting windows", total=len(windows)) as m:
        for window in windows:
            ...
            m.step()

Who sees it is chosen once, around the work, with :func:`reporting`: ``reporting(False)`` is
silence (the CLI's ``--quiet``), ``reporting(callback)`` calls ``callback(what, done, total)`` at
each step instead of drawing a bar, ``reporting(True)`` draws the bar on a terminal (as by
default) and ``reporting(None)`` keeps what an outer block chose.
"""

from __future__ import annotations

import contextlib
import contextvars
import sys
from collections.abc import Callable, Iterator

#: ``callback(what, done, total)``: what is being done, steps done so far, steps in all (0 when
#: not known in advance).
Callback = Callable[[str, int, int], None]

#: Seconds of work before a bar appears (shorter work shows none).
DELAY = 1.0

_CHOICE: contextvars.ContextVar = contextvars.ContextVar("graylitho_progress", default=True)


@contextlib.contextmanager
def reporting(progress: bool | Callback | None) -> Iterator[None]:
    """Within the block, progress goes to ``progress``: True (a bar on a terminal), False
    (nothing), a callback ``(what, done, total)``, or None (what the enclosing block chose)."""
    if progress is not None and progress is not True and progress is not False \
            and not callable(progress):
        raise TypeError(f"progress must be None, True, False or a callable (what, done, "
                        f"total), not {progress!r}")
    if progress is None:
        yield
        return
    token = _CHOICE.set(progress)
    try:
        yield
    finally:
        _CHOICE.reset(token)


class Meter:
    """Counts the steps of one piece of work and shows them as :func:`reporting` chose."""

    def __init__(self, what: str, total: int = 0, *, unit: str = "") -> None:
        self.what, self.total, self.done = what, int(total), 0
        choice = _CHOICE.get()
        self.callback = choice if callable(choice) else None
        self.bar = None
        if choice is True and _terminal():
            from tqdm import tqdm

            self.bar = tqdm(total=self.total or None, desc=what, unit=unit or "it",
                            delay=DELAY, leave=False, file=sys.stderr, dynamic_ncols=True)

    def step(self, count: int = 1) -> None:
        """``count`` more steps are done."""
        self.done += count
        if self.bar is not None:
            self.bar.update(count)
        if self.callback is not None:
            self.callback(self.what, self.done, self.total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self) -> Meter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def meter(what: str, total: int = 0, *, unit: str = "") -> Meter:
    """A :class:`Meter` of ``total`` steps (0: not known) of ``what``."""
    return Meter(what, total, unit=unit)


def counted(items, what: str, *, unit: str = ""):
    """Yield from ``items`` (a sized collection), a :class:`Meter` step for each."""
    with meter(what, len(items), unit=unit) as progress:
        for item in items:
            yield item
            progress.step()


def _terminal() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed
        return False
