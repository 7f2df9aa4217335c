"""Rendering by windows: any canvas in tiles, serially, in worker processes or on a Dask cluster.

Every window of a plan gives exactly the numbers of the same pixels of the whole (see
:class:`graylitho_cad.raster.zbuffer.Plan`), so a mask is byte-identical whatever the tiling and the
number of workers. Results come back in order, with a bounded number in flight, so memory stays
bounded by a few tiles.
"""

from __future__ import annotations

import collections
import pickle
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from .zbuffer import Window

#: Tiles in flight per worker: enough to keep workers busy, few enough to bound memory.
IN_FLIGHT_PER_WORKER = 2


def tile_windows(rows: int, cols: int, tile: int) -> list[Window]:
    """Row-major tiles of ``tile`` x ``tile`` pixels covering rows x cols (edges smaller).

    >>> [(w.r0, w.c0, w.rows, w.cols) for w in tile_windows(3, 5, 2)]
    [(0, 0, 2, 2), (0, 2, 2, 2), (0, 4, 2, 1), (2, 0, 1, 2), (2, 2, 1, 2), (2, 4, 1, 1)]
    """
    return [Window(r, c, min(tile, rows - r), min(tile, cols - c))
            for r in range(0, rows, tile) for c in range(0, cols, tile)]


def map_windows(job: Callable[[Window], Any], windows: Iterable[Window], *, workers: int = 1,
                scheduler: str | None = None, threads: int = 1) -> Iterator[Any]:
    """``job(window)`` for each window, in order.

    Parameters
    ----------
    job : callable
        Must be picklable for a Dask ``scheduler``; worker processes inherit it by fork.
    workers : int, >= 1
        Local worker processes (1: this process).
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``), or a
        ``distributed.Client``; the job is sent to the cluster once.
    threads : int, >= 1
        With one worker: threads of this process running windows side by side, for a job that
        spends its time in code that releases the GIL (compiled kernels). The first window runs
        alone, so whatever the job builds on first use is built once.
    """
    windows = list(windows)
    if scheduler is not None:
        yield from _map_dask(job, windows, scheduler)
    elif workers <= 1 and threads > 1 and len(windows) > 2:
        yield job(windows[0])
        yield from _map_threads(job, windows[1:], threads)
    elif workers <= 1 or len(windows) <= 1:
        for window in windows:
            yield job(window)
    else:
        yield from _map_processes(job, windows, workers)


def _bounded(submit: Callable[[Window], Any], result: Callable[[Any], Any],
             windows: list[Window], limit: int) -> Iterator[Any]:
    pending: collections.deque = collections.deque()
    feed = iter(windows)
    for window in feed:
        pending.append(submit(window))
        if len(pending) >= limit:
            break
    while pending:
        done = pending.popleft()
        for window in feed:
            pending.append(submit(window))
            break
        yield result(done)


def _serve(job: Callable[[Window], Any], tasks, results) -> None:
    """A forked worker's loop: its job is this function's argument, inherited by the fork (not
    pickled); it runs ``job`` on each ``(index, window)`` it is given until None, and sends back
    ``(index, True, result)`` or ``(index, False, error)``."""
    while (task := tasks.get()) is not None:
        index, window = task
        try:
            results.put((index, True, job(window)))
        except BaseException as error:  # re-raised in the parent, as itself if it pickles
            try:
                pickle.dumps(error)
            except Exception:
                error = RuntimeError(f"{type(error).__name__}: {error}")
            results.put((index, False, error))


def _stop(pool: list, tasks, results, finished: bool) -> None:
    """End the workers: asked to (every result taken), else at once (an error, or the caller
    stopped early, with windows still in flight)."""
    for process in pool:
        if finished:
            tasks.put(None)
        else:
            process.kill()
    for process in pool:
        process.join(timeout=None if finished else 5)
    tasks.close()
    results.close()


def _map_threads(job, windows: list[Window], threads: int) -> Iterator[Any]:
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(max_workers=threads)
    try:
        yield from _bounded(lambda w: pool.submit(job, w), lambda f: f.result(), windows,
                            threads * IN_FLIGHT_PER_WORKER)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


#: Seconds between checks that the workers are still alive while waiting for a result.
POLL_SECONDS = 0.5


def _map_processes(job, windows: list[Window], workers: int) -> Iterator[Any]:
    import multiprocessing
    import queue

    context = multiprocessing.get_context("fork")
    tasks, results = context.Queue(), context.Queue()
    pool = [context.Process(target=_serve, args=(job, tasks, results), daemon=True)
            for _ in range(min(workers, len(windows)))]
    for process in pool:
        process.start()
    done: dict[int, tuple[bool, Any]] = {}
    sent, limit, finished = 0, workers * IN_FLIGHT_PER_WORKER, False
    try:
        for index in range(len(windows)):
            while sent < len(windows) and sent - index < limit:
                tasks.put((sent, windows[sent]))
                sent += 1
            while index not in done:
                try:
                    got, ok, value = results.get(timeout=POLL_SECONDS)
                except queue.Empty:
                    if any(p.exitcode not in (None, 0) for p in pool):
                        raise RuntimeError("a worker process died while rendering a window; "
                                           "render again with fewer workers") from None
                    continue
                done[got] = (ok, value)
            ok, value = done.pop(index)
            if not ok:
                raise value
            yield value
        finished = True
    finally:
        _stop(pool, tasks, results, finished)


#: Seconds a Dask scheduler has to answer before the render is refused.
CONNECT_SECONDS = 10


def _map_dask(job, windows: list[Window], scheduler) -> Iterator[Any]:
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover
        from ..errors import UsageError

        raise UsageError("a Dask scheduler needs Dask distributed: pip install "
                         "'graylitho-cad[cluster]'") from None
    own = not hasattr(scheduler, "submit")
    try:
        client = Client(scheduler, set_as_default=False, timeout=CONNECT_SECONDS) if own \
            else scheduler
    except (OSError, TimeoutError) as error:  # before any output: not "cannot write MASK"
        from ..errors import UsageError

        raise UsageError(f"scheduler={scheduler}: no scheduler answers there within "
                         f"{CONNECT_SECONDS} s ({str(error) or type(error).__name__}); start "
                         f"one (dask scheduler) or leave scheduler= out") from None
    try:
        remote_job = client.scatter(job, broadcast=True)
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        yield from _bounded(lambda w: client.submit(_call, remote_job, w, pure=False),
                            lambda f: f.result(), windows, workers * IN_FLIGHT_PER_WORKER)
    finally:
        if own:
            client.close()


def _call(job, window):
    return job(window)
