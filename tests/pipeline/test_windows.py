"""One render path: every window job gives one result type, and any windows of the written
image, gathered, give the whole mask as written."""

from __future__ import annotations

import numpy as np
import pytest

from graylitho_cad import Recipe, Shape
from graylitho_cad.errors import UsageError
from graylitho_cad.pipeline import prepare, render
from graylitho_cad.pipeline.prepare import check_levels
from graylitho_cad.pipeline.windows import Tally, WindowResult, gather, stream, window_job
from graylitho_cad.raster.tiles import tile_windows


def recipe(**options) -> Recipe:
    return Recipe.create(size=(40, 24), pixel=0.5, max_depth=10, shapes=[
        Shape.of("cone", radius=9, height=9, at=(14, 12)),
        Shape.of("ramp", size=[12, 10], height=6, at=(31, 12))], **options)


@pytest.mark.parametrize("mirror, flip", [("none", lambda a: a), ("x", np.fliplr),
                                          ("y", np.flipud)])
def test_tiles_of_the_written_image_are_the_mask_as_written(mirror, flip):
    whole = render(recipe(mirror=mirror), keep=("depth",))
    prepared = prepare(recipe(mirror=mirror))
    written = np.zeros_like(whole.gray)
    depth = np.zeros_like(whole.depth)
    job = window_job(prepared, keep_depth=True)
    for window, result in stream(job, tile_windows(*whole.gray.shape, 16)):
        assert isinstance(result, WindowResult) and result.heights is None
        written[window.r0:window.r0 + window.rows, window.c0:window.c0 + window.cols] = \
            result.gray
        shown = job.design_window(window)
        depth[shown.r0:shown.r0 + shown.rows, shown.c0:shown.c0 + shown.cols] = result.depth
    assert np.array_equal(written, flip(whole.gray))
    assert np.array_equal(depth, whole.depth)


def test_a_job_without_levels_gives_heights_alone():
    prepared = prepare(recipe())
    job = window_job(prepared, mirror="none", levels=False, keep_heights=True)
    tally = Tally(10)
    arrays = gather(job, tile_windows(48, 80, 32), tally)
    assert arrays.gray is None and arrays.depth is None
    # Cone of radius 9, height 9 at (14, 12): the pixel centre nearest the apex is 0.25 µm
    # from it along each axis (closed form of a right cone).
    r, c = int((24 - 12) / 0.5), int(14 / 0.5)
    apex = 9 * (1 - np.hypot(0.25, 0.25) / 9)
    assert arrays.heights[r, c] == pytest.approx(apex, abs=1e-9)
    assert tally.clipped == 0 and tally.score.n == 0


def test_levels_checks_say_why_once():
    with pytest.raises(UsageError, match="cannot be rendered tile by tile"):
        check_levels(recipe(dither="floyd-steinberg"), correct=False, tiled=True)
    with pytest.raises(UsageError, match="is not streamed tile by tile"):
        check_levels(recipe(), correct=True, tiled=True)
    with pytest.raises(UsageError, match="^correction needs a psf"):
        check_levels(recipe(), correct=True, tiled=False, model=prepare(recipe()).model)
    warned = check_levels(recipe(dither="floyd-steinberg"), correct=False, tiled=False,
                          model=prepare(recipe()).model)
    assert len(warned) == 1 and "error diffusion adds the exposures" in warned[0]


def test_threads_run_a_compiled_job_to_the_same_results_in_order():
    import threading

    import graylitho_cad.exposure.fused_kernels  # noqa: F401 (the compiled pass, loaded)
    from graylitho_cad.raster.tiles import map_windows
    from graylitho_cad.raster.zbuffer import STAMP_MEMBERS_LOADED, Window

    side = int(np.ceil(np.sqrt(STAMP_MEMBERS_LOADED)))  # enough to be stamped, compiled
    lenses = Recipe.create(size=(8 * side, 8 * side), pixel=0.5, max_depth=10, shapes=[
        Shape.of("lens_array", lens={"diameter": 7, "sag": 3}, pitch=8, count=side,
                 at=(4 * side, 4 * side))])
    job = window_job(prepare(lenses))
    assert job.compiled and not window_job(prepare(lenses), levels=False).compiled
    rows, cols = lenses.canvas.shape
    bands = [Window(r, 0, min(24, rows - r), cols) for r in range(0, rows, 24)]
    ran_in: list[int] = []

    def recorded(window):
        ran_in.append(threading.get_ident())
        return job(window)

    alone = list(map_windows(job, bands))
    threaded = list(map_windows(recorded, bands, threads=2))
    assert len(set(ran_in)) >= 2  # the windows after the first ran in the pool's threads
    streamed = [result for _, result in stream(job, bands)]
    for results in (threaded, streamed):
        assert len(results) == len(alone)
        for one, other in zip(alone, results):
            assert np.array_equal(one.gray, other.gray)
            assert vars(one.score) == vars(other.score)
    tally = Tally(10)
    for result in streamed:
        tally.add(result)
    # The highest pixel centres are 0.25 µm from a lens's axis in x and y: on a sphere of
    # radius (3.5² + 3²) / (2 · 3), 3 µm of sag less the fall there, under 10 µm of resist.
    radius = (3.5**2 + 3**2) / 6
    top = 3 - (radius - np.sqrt(radius**2 - 2 * 0.25**2))
    assert tally.gray_range == (int(np.floor(255 * (10 - top) / 10 + 0.5)), 255)


def test_a_large_canvas_whose_heights_load_numba_runs_in_threads_from_the_first_window(tmp_path):
    """In a fresh process numba is not loaded until the first window stamps its lenses; the
    number of threads is chosen before that, from what the plan's heights will load."""
    import subprocess
    import sys

    child = """
import sys
from graylitho_cad import Recipe, Shape
from graylitho_cad.exposure.fused import FUSED_PIXELS
from graylitho_cad.pipeline.prepare import prepare
from graylitho_cad.pipeline.windows import threads_for, window_job
from graylitho_cad.raster.zbuffer import STAMP_MEMBERS
side = 320  # members: above the count that is always stamped
assert side * side >= STAMP_MEMBERS
big = Recipe.create(size=(1500, 1500), pixel=0.5, max_depth=10, shapes=[Shape.of(
    "lens_array", lens={"diameter": 4, "sag": 1}, pitch=4.5, count=side, at=(750, 750))])
assert big.canvas.shape[0] * big.canvas.shape[1] >= FUSED_PIXELS
small = Recipe.create(size=(200, 200), pixel=0.5, max_depth=10, shapes=[Shape.of(
    "lens_array", lens={"diameter": 4, "sag": 1}, pitch=4.5, count=40, at=(100, 100))])
jobs = [window_job(prepare(recipe)) for recipe in (big, small)]
print("numba" in sys.modules, [job.compiled for job in jobs], [threads_for(job) for job in jobs])
"""
    done = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True,
                          check=True, cwd=tmp_path)  # the installed package, not the checkout
    from graylitho_cad.pipeline.windows import threads

    assert done.stdout.split("\n")[0] == f"False [True, False] [{threads()}, 1]"
