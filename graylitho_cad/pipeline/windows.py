"""The windows of a render: one picklable job per window, one result type, one stream.

An in-memory render and a tiled one are the same stream of windows (bands of rows, or TIFF
tiles), run here, in worker processes or on a Dask cluster (:func:`graylitho_cad.raster.tiles.
map_windows`), and fed to an array or to the tiled writer (:mod:`.outputs`). Every window gives
exactly the numbers of the same pixels of the whole, so the bytes never depend on the windows.
"""

from __future__ import annotations

import warnings as warnings_module
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from .. import processors
from ..exposure.calibration.calibrations import Calibration, gray_dtype
from ..exposure.forward.model import ErrorSums, ForwardModel
from ..exposure.fused import applies as fused_applies
from ..exposure.fused import calibrate_window
from ..exposure.mask import Mirror, Polarity, Tone, depth_from_heights, gray_from_depth, mirrored
from ..raster.tiles import map_windows
from ..raster.zbuffer import Plan, Window, block_mean
from .prepare import Prepared

#: Pixels rasterized per band of an in-memory render.
BAND_PIXELS = 1 << 20


@dataclass(frozen=True)
class WindowResult:
    """What one window rendered to.

    ``gray`` is the window's levels as written (after the job's ``mirror``), None when the job
    chooses no levels (the whole image chooses them: error diffusion); ``depth`` (µm) and
    ``heights`` (µm) are in design orientation, None unless asked; ``clipped`` counts the depths
    clipped to the calibration's reach; ``score`` holds the partial sums of the levels' depth
    error without blur (None without a model or levels).
    """

    gray: np.ndarray | None
    depth: np.ndarray | None
    heights: np.ndarray | None
    clipped: int
    score: ErrorSums | None


@dataclass(frozen=True)
class WindowJob:
    """What one window of the canvas renders to; picklable, so windows can go to other
    processes. A window is one of the *written* image (after ``mirror``); the job renders the
    design pixels it shows and returns a :class:`WindowResult`."""

    plan: Plan
    subsamples: int
    max_depth: float
    polarity: Polarity
    tone: Tone
    calibration: Calibration
    mirror: Mirror
    rows: int
    cols: int
    #: Choose each window's levels (False: return heights, the whole image chooses them).
    levels: bool = True
    keep_depth: bool = False
    keep_heights: bool = False
    #: Score each window's levels against its design depth without blur (partial sums).
    model: ForwardModel | None = None

    @property
    def compiled(self) -> bool:
        """Whether a window runs in compiled kernels that release the GIL (the heights stamped
        or rasterized, the levels and their error in one pass), so threads can run windows side
        by side. Asked before the first window, when numba may not be loaded yet: it is when
        the plan's heights will load it."""
        return self.levels and not self.plan.regional and self.polarity in ("resist", "mold") \
            and fused_applies(self.calibration, self.model, canvas_pixels=self.rows * self.cols,
                              loading=self.plan.loads_numba)

    def design_window(self, window: Window) -> Window:
        """The design pixels shown by a window of the written image."""
        r0, c0 = window.r0, window.c0
        if self.mirror == "x":
            c0 = self.cols - (window.c0 + window.cols)
        elif self.mirror == "y":
            r0 = self.rows - (window.r0 + window.rows)
        return Window(r0, c0, window.rows, window.cols)

    def heights(self, window: Window) -> np.ndarray:
        """The pixel heights (µm) of a design window: the mean of its sub-samples."""
        n = self.subsamples
        samples = self.plan.heights(Window(window.r0 * n, window.c0 * n, window.rows * n,
                                           window.cols * n))
        return block_mean(samples, n)

    def __call__(self, window: Window) -> WindowResult:
        heights = self.heights(self.design_window(window))
        kept = heights if self.keep_heights else None
        if not self.levels:
            return WindowResult(None, None, kept, 0, None)
        fused = calibrate_window(heights, max_depth=self.max_depth, polarity=self.polarity,
                                 calibration=self.calibration, tone=self.tone, model=self.model,
                                 with_depth=self.keep_depth, canvas_pixels=self.rows * self.cols)
        if fused is not None:  # numba loaded: one compiled pass, the same numbers
            gray, depth, clipped, score = fused
            return WindowResult(mirrored(gray, self.mirror), depth, kept, clipped, score)
        depth = depth_from_heights(heights, max_depth=self.max_depth, polarity=self.polarity)
        clipped = self.calibration.count_beyond_reach(depth) if self.calibration.clip else 0
        with warnings_module.catch_warnings():
            warnings_module.simplefilter("ignore")  # clipping is counted over all windows
            gray = gray_from_depth(depth, self.calibration, tone=self.tone)
        score = None
        if self.model is not None:
            score = ErrorSums(self.max_depth)
            score.add(self.model.predict(gray, blur=False), depth)
        return WindowResult(mirrored(gray, self.mirror), depth if self.keep_depth else None,
                            kept, clipped, score)


def window_job(prepared: Prepared, *, mirror: Mirror | None = None, levels: bool = True,
               keep_depth: bool = False, keep_heights: bool = False) -> WindowJob:
    """The job of a prepared recipe (``mirror``: the recipe's unless given; ``levels``: choose
    and score each window's levels)."""
    recipe = prepared.recipe
    rows, cols = recipe.canvas.shape
    return WindowJob(prepared.plan, recipe.antialias, recipe.max_depth, recipe.polarity,
                     recipe.tone, prepared.calibration,
                     recipe.mirror if mirror is None else mirror, rows, cols, levels=levels,
                     keep_depth=keep_depth, keep_heights=keep_heights,
                     model=prepared.model if levels else None)


def band_windows(rows: int, cols: int, workers: int = 1, threads: int = 1) -> list[Window]:
    """Bands of whole rows for an in-memory render: small enough to stay in cache, at least
    two per worker, and with ``threads`` (see :func:`stream`) two per thread after the first
    (which runs alone)."""
    count = max(2 * workers, 2 * threads + 1 if threads > 1 else 1)
    band = max(16, min(BAND_PIXELS // cols, -(-rows // count)))
    return [Window(r, 0, min(band, rows - r), cols) for r in range(0, rows, band)]


#: Most threads of one process running a compiled job's windows.
MAX_THREADS = 4


def threads() -> int:
    """Threads for a compiled job in one process: the processors this process may use, at most
    :data:`MAX_THREADS` (their results do not depend on the number)."""
    return min(MAX_THREADS, processors.usable())


def stream(job: WindowJob, windows: list[Window], *, workers: int = 1,
           scheduler=None) -> Iterator[tuple[Window, WindowResult]]:
    """Each window with its result, in order (see :func:`~graylitho_cad.raster.tiles.
    map_windows`); with one worker, a compiled job's windows run in :func:`threads` threads.
    The results and their order are the same either way."""
    return zip(windows, map_windows(job, windows, workers=workers, scheduler=scheduler,
                                    threads=threads_for(job, workers=workers,
                                                        scheduler=scheduler)))


def threads_for(job: WindowJob, *, workers: int = 1, scheduler=None) -> int:
    """The threads :func:`stream` runs ``job``'s windows in."""
    return threads() if workers <= 1 and scheduler is None and job.compiled else 1


class Tally:
    """What a stream's results add up to: depths clipped, the error sums, the range of levels."""

    def __init__(self, max_depth: float) -> None:
        self.clipped = 0
        self.score = ErrorSums(max_depth)
        self.low: int | None = None
        self.high: int | None = None

    def add(self, result: WindowResult) -> None:
        self.clipped += result.clipped
        self.score.merge(result.score)
        if result.gray is not None and result.gray.size:
            low, high = int(result.gray.min()), int(result.gray.max())
            self.low = low if self.low is None else min(self.low, low)
            self.high = high if self.high is None else max(self.high, high)

    @property
    def gray_range(self) -> tuple[int, int]:
        return (self.low or 0, self.high or 0)


class Arrays:
    """A stream gathered into whole-canvas arrays (design orientation): the levels, and the
    depth and heights when the job keeps them."""

    def __init__(self, job: WindowJob) -> None:
        shape = (job.rows, job.cols)
        self.gray = np.empty(shape, dtype=gray_dtype(job.calibration.g_max)) \
            if job.levels else None
        self.depth = np.empty(shape) if job.keep_depth and job.levels else None
        self.heights = np.empty(shape) if job.keep_heights else None

    def put(self, window: Window, result: WindowResult) -> None:
        rows = slice(window.r0, window.r0 + window.rows)
        cols = slice(window.c0, window.c0 + window.cols)
        for target, block in ((self.gray, result.gray), (self.depth, result.depth),
                              (self.heights, result.heights)):
            if target is not None:
                target[rows, cols] = block


def gather(job: WindowJob, windows: list[Window], tally: Tally, *, workers: int = 1,
           scheduler=None) -> Arrays:
    """Run the stream into whole-canvas arrays (the job must not mirror), adding up ``tally``."""
    assert job.mirror == "none"  # arrays are in design orientation
    arrays = Arrays(job)
    for window, result in stream(job, windows, workers=workers, scheduler=scheduler):
        tally.add(result)
        arrays.put(window, result)
    return arrays
