"""A recipe, rendered: scene -> height map -> depth -> gray, with timings and warnings.

One render path: :mod:`.prepare` builds and checks the scene and the forward model,
:mod:`.windows` renders the canvas as a stream of windows, gathered here into arrays (in memory)
or written by :mod:`.outputs` tile by tile into a tiled BigTIFF; :mod:`.outputs` writes the files.
"""

from __future__ import annotations

import dataclasses
import time
import warnings as warnings_module
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ..design.budget import check_tile
from ..design.recipe import Recipe
from ..errors import UsageError
from ..exposure.calibration.calibrations import Calibration
from ..exposure.forward.model import ErrorSums, ForwardModel, depth_error
from ..exposure.mask import depth_from_heights, gray_from_depth
from ..geometry.cache import DiskCache
from ..progress import Callback, Meter, reporting
from ..raster.tiles import tile_windows
from .outputs import (
    TiledWriter,
    check_outputs,
    commit_sidecar,
    preview_title,
    provenance,
    sidecar_path,
    sidecar_payload,
    write_outputs,
    write_render_preview,
)
from .prepare import (
    CORRECTION_NEEDS_PSF,
    Prepared,
    calibration_for,
    check_canvas,
    check_levels,
    forward_model_for,
    prepare,
)
from .rendering import Rendering
from .results import CorrectionReport, DepthError, Prediction, Sidecar
from .windows import (
    BAND_PIXELS,
    Tally,
    WindowJob,
    WindowResult,
    band_windows,
    gather,
    threads_for,
    window_job,
)

if TYPE_CHECKING:
    from ..exposure.psf.spread import PSF
    from ..machines.profile import MachineProfile

__all__ = ["BAND_PIXELS", "CORRECTION_NEEDS_PSF", "DEFAULT_TILE", "STREAM_PIXELS", "Prepared",
           "Rendering", "WindowJob", "WindowResult", "calibration_for", "check_canvas",
           "check_outputs", "forward_model_for", "predict", "prediction_block",
           "prediction_warnings", "prepare", "provenance", "render", "render_prepared",
           "render_tiled", "sidecar_path", "sidecar_payload", "streams", "write_outputs"]


#: Canvases larger than this many pixels are rendered tile by tile into a tiled BigTIFF.
STREAM_PIXELS = 64_000_000
#: TIFF tile side for streamed masks, pixels.
DEFAULT_TILE = 1024


def streams(recipe: Recipe, tile: int | None) -> bool:
    """Whether a render goes tile by tile to a tiled BigTIFF (asked for, or a large canvas)."""
    rows, cols = recipe.canvas.shape
    return tile is not None or rows * cols > STREAM_PIXELS


class DaskClient(Protocol):
    """A ``distributed.Client`` given as the scheduler (a client is told from an address by
    its ``submit``)."""

    def submit(self, func: Callable[..., object], /, *args: object,
               pure: bool = ...) -> object: ...


def render(recipe: Recipe, *, calibration: Calibration | None = None, workers: int = 1,
           scheduler: str | DaskClient | None = None, cache: bool | DiskCache = True,
           psf: str | Mapping[str, object] | PSF | None = None, correct: bool | None = None,
           machine: MachineProfile | None = None, keep: tuple[str, ...] = ("heights", "depth"),
           progress: bool | Callback | None = None) -> Rendering:
    """Render a recipe in memory to heights, depth and gray levels, and predict what they develop.

    Parameters
    ----------
    recipe : Recipe
    calibration : Calibration, optional
        Overrides the recipe's ``calibration``.
    workers : int, >= 1
        Local worker processes rasterizing bands of rows.
    scheduler : str or distributed.Client, optional
        A Dask distributed scheduler to rasterize on instead: its address
        (``tcp://host:8786``) or a client.
    cache : bool or DiskCache
        Reuse tessellations from this on-disk cache (True: the one the environment names).
    psf : str, mapping or PSF, optional
        Overrides the recipe's ``psf`` (``"gaussian 1.5 um"``, a mapping as in a recipe, or a
        parsed :class:`~graylitho_cad.exposure.psf.spread.PSF`).
    correct : bool, optional
        Proximity-correct the levels (the recipe's ``correction`` by default); needs a PSF.
    machine : MachineProfile, optional
        Overrides the recipe's ``machine`` (a profile from
        :func:`~graylitho_cad.machines.profile.load_machine`).
    keep : tuple of "heights", "depth", "predicted"
        The maps to keep besides the gray levels; leaving them out saves 8 bytes a pixel each.
    progress : None, bool or callable, optional
        Progress of long work (the correction's windows or iterations): True for a bar on
        stderr when it is a terminal and the work lasts over a second; False for none; a
        callable is called ``(what, done, total)`` at each step instead; None (the default)
        keeps the choice of an enclosing :func:`graylitho_cad.progress.reporting`, which is
        the bar unless told otherwise.
    """
    with reporting(progress):
        prepared = prepare(recipe, calibration=calibration, cache=cache, psf=psf,
                           machine=machine, correct=correct)
        rendering = render_prepared(prepared, workers=workers, scheduler=scheduler, keep=keep,
                                    correct=correct)
    _warn(rendering.warnings)
    return rendering


def _warn(messages) -> None:
    """Tell a Python caller each warning of a render through :mod:`warnings` (the CLI prints
    them itself)."""
    from ..errors import GrayLithoWarning

    for message in messages:
        warnings_module.warn(message, GrayLithoWarning, stacklevel=3)


def render_prepared(prepared: Prepared, *, workers: int = 1, scheduler=None,
                    keep: tuple[str, ...] = ("heights", "depth"),
                    correct: bool | None = None) -> Rendering:
    """Rasterize a :class:`Prepared` recipe in memory (see :func:`render`)."""
    recipe, calibration, model = prepared.recipe, prepared.calibration, prepared.model
    correct = recipe.correction if correct is None else correct
    timings = dict(prepared.timings)
    warnings = list(prepared.warnings) + check_levels(recipe, correct=correct, tiled=False,
                                                      model=model)
    start = time.perf_counter()
    rows, cols = recipe.canvas.shape
    # The whole image chooses the levels when it diffuses their error (or keeps the heights):
    # the windows then give heights alone.
    whole = "heights" in keep or recipe.dither != "none"
    need_depth = "depth" in keep or correct or model.psf is not None
    job = window_job(prepared, mirror="none", levels=not whole, keep_heights=whole,
                     keep_depth=bool(need_depth))
    tally = Tally(recipe.max_depth)
    bands = band_windows(rows, cols, workers, threads_for(job, workers=workers,
                                                          scheduler=scheduler))
    arrays = gather(job, bands, tally, workers=workers,
                    scheduler=scheduler)
    heights, depth, gray = arrays.heights, arrays.depth, arrays.gray
    if whole:
        assert heights is not None  # kept by the job
        timings["rasterize"] = time.perf_counter() - start
        start = time.perf_counter()
        depth, gray, caught = _whole_levels(heights, recipe, calibration, model)
        warnings += caught
        tally.score.add(model.predict(gray, blur=False), depth)
        timings["calibrate"] = time.perf_counter() - start
    else:
        if tally.clipped:
            warnings.append(_clip_warning(tally.clipped, calibration))
        timings["rasterize+calibrate"] = time.perf_counter() - start
    assert gray is not None  # chosen by the windows or the whole image
    score, correction = tally.score, None
    if correct:
        from ..exposure.correction.correct import correct as correct_levels

        start = time.perf_counter()
        assert depth is not None  # a correction needs the depth (need_depth)
        result = correct_levels(depth, model, max_depth=recipe.max_depth, start=gray)
        gray = result.gray
        correction = CorrectionReport.from_dict(result.describe())
        score = ErrorSums(recipe.max_depth)
        score.add(model.predict(gray, blur=False), depth)
        timings["correct"] = time.perf_counter() - start
    start = time.perf_counter()
    prediction, predicted = predict(model, gray, depth, max_depth=recipe.max_depth,
                                    unblurred=score.result(), keep="predicted" in keep)
    if correction is not None:
        prediction = dataclasses.replace(prediction, correction=correction)
    warnings += prediction_warnings(prediction, recipe.max_depth)
    timings["predict"] = time.perf_counter() - start
    return Rendering(recipe=recipe, scene=prepared.scene, calibration=calibration,
                     heights=heights if "heights" in keep else None,
                     depth=depth if "depth" in keep else None, gray=gray, warnings=warnings,
                     timings=timings, prediction=prediction, predicted=predicted,
                     correction=correction)


def _whole_levels(heights: np.ndarray, recipe: Recipe, calibration: Calibration,
                  model: ForwardModel) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The depth and levels of the whole height map (error diffusion needs it whole), and the
    warnings choosing them gave."""
    depth = depth_from_heights(heights, max_depth=recipe.max_depth, polarity=recipe.polarity)
    with warnings_module.catch_warnings(record=True) as caught:
        warnings_module.simplefilter("always")
        gray = gray_from_depth(depth, calibration, tone=recipe.tone,
                               dither=None if recipe.dither == "none" else recipe.dither,
                               response=model.response)
    return depth, gray, [str(w.message) for w in caught]


def predict(model: ForwardModel, gray: np.ndarray, depth: np.ndarray | None, *,
            max_depth: float, unblurred: dict,
            keep: bool = False) -> tuple[Prediction, np.ndarray | None]:
    """The sidecar's ``prediction``: the depth error of the written levels against the design,
    without blur and, when the model has a PSF, with it; and the predicted map if ``keep``."""
    predicted = with_blur = None
    if model.psf is not None and depth is not None:
        predicted = model.predict(gray)
        with_blur = depth_error(predicted, depth, max_depth=max_depth)
    elif keep:
        predicted = model.predict(gray, blur=False)
    return prediction_block(model, unblurred=unblurred, with_blur=with_blur), \
        predicted if keep else None


def prediction_block(model: ForwardModel, *, unblurred: dict,
                     with_blur: dict | None) -> Prediction:
    """The ``prediction`` a sidecar records: the model, its psf and gray response, and the
    depth error without and with blur (None when not computed); the errors are given in the
    form of :func:`~graylitho_cad.exposure.forward.depth_error`."""
    return Prediction(psf=None if model.psf is None else model.psf.describe(),
                      response=model.gray_response.describe(),
                      without_blur=DepthError.from_dict(unblurred),
                      with_blur=None if with_blur is None else DepthError.from_dict(with_blur))


def prediction_warnings(prediction: Prediction, max_depth: float) -> list[str]:
    """A warning for each prediction far from the design: RMS beyond 5 % of max_depth, or more
    than 5 % of the pixels off by more than 5 % of it."""
    out = []
    # A corrected mask is meant to be judged under its psf, not level by level.
    errors = [("under the psf", prediction.with_blur)]
    if prediction.correction is None:
        errors.insert(0, ("of the levels written", prediction.without_blur))
    for what, stats in errors:
        if not stats or not (stats.rms > 0.05 * max_depth or stats.fraction_off > 0.05):
            continue
        out.append(f"the predicted depth {what} is far from the design: RMS "
                   f"{stats.rms:.3g} µm ({100 * stats.rms / max_depth:.1f} % of "
                   f"max_depth), {100 * stats.fraction_off:.1f} % of pixels off by more than "
                   f"5 % of max_depth (largest {stats.max_abs:.3g} µm)")
    return out


def _clip_warning(count: int, calibration: Calibration) -> str:
    return (f"{count} pixels deeper than the deepest reachable depth "
            f"{calibration.max_reach:.4g} µm were clipped to it")


def render_tiled(recipe: Recipe, mask: str | Path, *, tile: int | None = None, depth=None,
                 preview=None, force: bool = False, workers: int = 1, scheduler=None,
                 cache: bool | DiskCache = True, progress: bool = False, psf=None) -> Sidecar:
    """Render ``recipe`` tile by tile straight into a tiled BigTIFF mask, with bounded memory.

    The bytes depend on the recipe and ``tile`` alone, not on ``workers`` or ``scheduler``.
    Returns the sidecar written (:class:`~graylitho_cad.pipeline.results.Sidecar`).

    Parameters
    ----------
    tile : int, multiple of 16
        TIFF tile side, pixels (default 1024); also the unit of work.
    depth, preview : path, optional
        Also write the depth map (tiled float32 BigTIFF) and a sampled PNG preview.
    workers : int
        Local worker processes.
    scheduler : str or distributed.Client, optional
        Dask distributed scheduler address.
    """
    from ..io.commit import OutputSet

    tile = _check_tiling(recipe, mask, tile)
    check_outputs(mask, depth=depth, preview=preview, force=force)
    prepared = prepare(recipe, cache=cache, psf=psf)
    calibration = prepared.calibration
    rows, cols = recipe.canvas.shape
    windows = tile_windows(rows, cols, tile)
    job = window_job(prepared, keep_depth=bool(depth) and recipe.mirror == "none")
    with reporting(None if progress else False):
        meter = Meter("rendering tiles", len(windows), unit="tile")
    tiles = TiledWriter(job, windows, tile=tile, pixel=recipe.canvas.pixel,
                        preview=bool(preview), meter=meter, workers=workers,
                        scheduler=scheduler)
    with OutputSet(mask, sidecar=sidecar_path(mask), others=(depth, preview),
                   force=force) as out:
        tiles.write(out, mask, depth)
        warnings = list(prepared.warnings)
        if tiles.tally.clipped:
            warnings.append(_clip_warning(tiles.tally.clipped, calibration))
        prediction = prediction_block(prepared.model, unblurred=tiles.tally.score.result(),
                                      with_blur=None)
        if prepared.model.psf is not None:
            prediction = dataclasses.replace(
                prediction, with_blur_note="not computed while streaming tiles; graylitho "
                                           "simulate predicts the written mask tile by tile")
        warnings += prediction_warnings(prediction, recipe.max_depth)
        if preview:
            assert tiles.sampled is not None  # made when a preview is asked
            write_render_preview(out.part(preview), tiles.sampled, recipe=recipe,
                                 calibration=calibration, pixel=recipe.canvas.pixel * tiles.stride,
                                 title=preview_title(recipe, stride=tiles.stride))
        payload = sidecar_payload(recipe, prepared.scene, calibration, mask,
                                  gray_range=tiles.tally.gray_range, depth=depth,
                                  preview=preview, warnings=warnings, tile=tile,
                                  hashed=out.part(mask), prediction=prediction)
        commit_sidecar(out, mask, payload)
    _warn(warnings)
    return Sidecar.of(sidecar_path(mask), payload)


def _check_tiling(recipe: Recipe, mask: str | Path, tile: int | None) -> int:
    """The tile side of a tiled render (default 1024), checked with what a tiled mask can be."""
    from ..io.mask_file import mask_format

    tile = DEFAULT_TILE if tile is None else tile
    if tile <= 0 or tile % 16:
        raise UsageError(f"tile={tile} must be a positive multiple of 16 pixels")
    check_tile(tile)
    if mask_format(mask) != "tiff":
        raise UsageError(f"{mask}: tiled masks are written as TIFF; use a .tif name")
    check_levels(recipe, correct=recipe.correction, tiled=True)
    return tile
