"""The files of a render: the mask (whole or tile by tile), its depth map, predicted depth,
preview, reliefs and sidecar, committed together; and the one preview title and sidecar of both."""

from __future__ import annotations

import dataclasses
import queue
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import numpy as np

from ..design.recipe import Recipe
from ..errors import UsageError
from ..exposure.calibration.calibrations import Calibration, gray_dtype
from ..exposure.mask import mirrored
from ..geometry.scene import Scene
from ..progress import Meter
from ..raster.zbuffer import Window
from .results import CorrectionReport, Prediction, Sidecar
from .windows import Tally, WindowJob, stream

#: The streamed preview is sampled to at most this many pixels a side.
PREVIEW_SIDE = 2048


class Rendered(Protocol):
    """What :func:`write_outputs` reads of a rendering
    (:class:`~graylitho_cad.pipeline.rendering.Rendering`, which writes itself through it)."""

    recipe: Recipe
    scene: Scene
    calibration: Calibration
    depth: np.ndarray | None
    gray: np.ndarray
    warnings: list[str]
    prediction: Prediction | None
    predicted: np.ndarray | None
    correction: CorrectionReport | None

    @property
    def mask(self) -> np.ndarray: ...


def sidecar_path(mask: str | Path) -> Path:
    """Where the provenance JSON of a mask goes (see :func:`graylitho_cad.io.sidecar.sidecar_for`):
    ``MASK.json`` beside a ``.tif`` mask, ``MASK.EXT.json`` beside any other."""
    from ..io.sidecar import sidecar_for

    return sidecar_for(mask)


def check_outputs(mask: str | Path, *, depth=None, preview=None, predicted=None,
                  force: bool = False) -> None:
    """Refuse, before any work, outputs that exist (without ``force``), clash or have an unknown
    format."""
    from ..io.atomic import check_outputs_writable
    from ..io.mask_file import mask_format

    mask_format(mask)
    check_outputs_writable([mask, sidecar_path(mask), *layer_properties(mask),
                            *(p for p in (depth, preview, predicted) if p)],
                           force=force, names="the mask, its sidecar (.json), the depth map"
                                               + (", the predicted depth" if predicted else "")
                                               + " and the preview")


def layer_properties(mask: str | Path) -> list[Path]:
    """``[MASK.lyp]`` for a GDSII or OASIS mask (KLayout's layer properties, written beside
    it), else ``[]``."""
    if Path(mask).suffix.lower() not in (".gds", ".oas"):
        return []
    from ..io.lyp import lyp_path

    return [lyp_path(mask)]


def write_layer_properties(out, mask: str | Path, layers: dict, calibration: Calibration,
                           payload: dict) -> None:
    """Write ``MASK.lyp`` (the layers of gray level -> layer ``layers`` named by level and
    depth) into the output set ``out`` and name it in the sidecar's section of the mask."""
    from ..io.lyp import level_depths, write_lyp

    for path in layer_properties(mask):
        write_lyp(out.part(path), layers, depths=level_depths(layers, calibration),
                  g_max=calibration.g_max, force=True)
        key = "oasis" if Path(mask).suffix.lower() == ".oas" else "gds"
        payload.setdefault(key, {})["layer_properties"] = path.name


def write_outputs(rendering: Rendered, mask: str | Path, *, depth=None, preview=None,
                  predicted=None, relief=None, predicted_relief=None,
                  preview_region=None, force: bool = False, rules=None, extra=None,
                  amend=None) -> Sidecar:
    """Write the mask (mirrored as the recipe asks), its sidecar JSON and, if asked, the depth
    map and the predicted depth (float32 µm, before mirroring), a PNG preview and the designed
    or predicted relief as a 3D mesh (``.stl`` in µm, ``.glb`` in metres; the sidecar's
    ``reliefs`` records each file's unit). The preview shows the design depth, or after a
    proximity correction (when the predicted depth is kept) the depth the corrected mask is
    predicted to develop; ``preview_region`` (x0, y0, x1, y1; µm) shows only that rectangle,
    at native resolution. ``rules`` (:class:`~graylitho_cad.io.gds.WriterRules`, e.g. a machine
    profile's) bound the polygons of a GDSII or DXF mask. ``extra`` ({path: bytes}) are more
    companions of the set (a wafer's site list and map), and ``amend(payload, part)`` adds to
    the sidecar's content before it is written (``part(path)`` is the temporary of an output).
    Return the sidecar written (:class:`~graylitho_cad.pipeline.results.Sidecar`)."""
    from ..io.commit import OutputSet
    from ..io.mask_file import describe_vector, write_mask
    from ..io.tiff import write_tiff

    check_outputs(mask, depth=depth, preview=preview, predicted=predicted, force=force)
    _check_kept(rendering, depth=depth, predicted=predicted, relief=relief,
                predicted_relief=predicted_relief)
    recipe, calibration = rendering.recipe, rendering.calibration
    pixel = recipe.canvas.pixel
    written = rendering.mask
    extra = {Path(p): data for p, data in (extra or {}).items()}
    with OutputSet(mask, sidecar=sidecar_path(mask),
                   others=(depth, preview, predicted, relief, predicted_relief,
                           *layer_properties(mask), *extra), force=force) as out:
        for path, data in extra.items():
            out.part(path).write_bytes(data)
        vector = write_mask(out.part(mask), written, pixel=pixel, force=True,
                            name=Path(mask).stem, rules=rules)
        for path, values in ((depth, rendering.depth), (predicted, rendering.predicted)):
            if path:
                assert values is not None  # checked above
                write_tiff(out.part(path), values.astype(np.float32), pixel=pixel, force=True)
        if preview:
            corrected = rendering.correction is not None and rendering.predicted is not None
            try:
                write_render_preview(
                    out.part(preview), rendering.gray, recipe=recipe, calibration=calibration,
                    pixel=pixel, depth=rendering.predicted if corrected else rendering.depth,
                    region=preview_region, title=preview_title(recipe, corrected=corrected),
                    quantity="predicted depth of the corrected mask" if corrected
                    else "developed depth")
            except ValueError as error:
                raise UsageError(f"preview_region: {error}") from None
        payload = sidecar_payload(rendering.recipe, rendering.scene, calibration, mask,
                                  gray_range=(int(written.min()), int(written.max())),
                                  depth=depth, preview=preview,
                                  warnings=rendering.warnings, hashed=out.part(mask),
                                  prediction=rendering.prediction, predicted=predicted)
        payload.update(describe_vector(vector, written))
        if "vector" in vector and vector["format"] in ("gds", "oas"):
            write_layer_properties(out, mask, vector["vector"]["layers"], calibration, payload)
        reliefs = [(p, of, d) for p, of, d in ((relief, "designed", rendering.depth),
                                               (predicted_relief, "predicted",
                                                rendering.predicted)) if p]
        if reliefs:
            payload["reliefs"] = _write_reliefs(out, reliefs, recipe)
        if amend is not None:
            amend(payload, out.part)
        commit_sidecar(out, mask, payload)
    return Sidecar.of(sidecar_path(mask), payload)


def _check_kept(rendering: Rendered, *, depth, predicted, relief, predicted_relief) -> None:
    """Refuse an output whose map the rendering did not keep."""
    no_predicted = ("write_outputs: this rendering kept no predicted depth; render with "
                    "keep=('predicted',)")
    no_depth = "write_outputs: this rendering kept no depth map; render with keep=('depth',)"
    if predicted and rendering.predicted is None:
        raise UsageError(no_predicted)
    if depth and rendering.depth is None:
        raise ValueError(no_depth)
    if predicted_relief and rendering.predicted is None:
        raise UsageError(no_predicted)
    if relief and rendering.depth is None:
        raise ValueError(no_depth)


def _write_reliefs(out, reliefs: list, recipe: Recipe) -> list[dict]:
    """Write each (path, what it shows, depth map) as a mesh of heights; their descriptions."""
    from ..io.relief import describe_relief, write_relief

    for path, _, shown in reliefs:
        assert shown is not None  # checked by _check_kept
        heights = recipe.max_depth - shown if recipe.polarity == "resist" else shown
        write_relief(out.part(path), heights.clip(min=0.0, max=recipe.max_depth),
                     pixel=recipe.canvas.pixel, force=True)
    return [describe_relief(p, of=of) for p, of, _ in reliefs]


def preview_title(recipe: Recipe, *, corrected: bool = False, stride: int | None = None) -> str:
    """The title of a render's preview: the recipe, polarity and mirror, and what it shows (the
    unmirrored design, or prediction after a correction; every ``stride``-th pixel of a tiled
    render)."""
    name = recipe.source.name if recipe.source else "recipe"
    if stride is not None:
        return (f"{name}: {recipe.polarity}, every {stride}th pixel, mirror {recipe.mirror} "
                f"(preview shows the unmirrored design)")
    return (f"{name}: {recipe.polarity}, max_depth {recipe.max_depth:g} um, mirror "
            f"{recipe.mirror} (preview shows the unmirrored "
            f"{'prediction' if corrected else 'design'})")


def write_render_preview(path, gray: np.ndarray, *, recipe: Recipe, calibration: Calibration,
                         pixel: float, title: str, depth: np.ndarray | None = None,
                         region=None, quantity: str = "developed depth") -> None:
    """Write the PNG preview of a render's levels (design orientation): the depth (or the levels'
    depth) from 0 to ``max_depth``, the calibration's name and reach."""
    from ..io.preview import write_preview

    write_preview(path, gray, pixel=pixel, force=True, g_max=calibration.g_max,
                  level_table=calibration.level_table(), depth=depth,
                  calibration=calibration.describe(), max_depth=recipe.max_depth,
                  reach=calibration.max_reach, region=region, quantity=quantity, title=title)


def commit_sidecar(out, mask: str | Path, payload: dict) -> None:
    """Write a render's sidecar into its output set (put in place last, with the others)."""
    from ..io.sidecar import write_sidecar

    write_sidecar(out.part(sidecar_path(mask)), payload, force=True)


class TiledWriter:
    """A stream of windows written tile by tile into a tiled BigTIFF mask (and depth map), with
    bounded memory, sampling the preview and adding up the results on the way."""

    def __init__(self, job: WindowJob, windows: list[Window], *, tile: int, pixel: float,
                 preview: bool, meter: Meter, workers: int = 1, scheduler=None) -> None:
        self.job, self.windows, self.tile, self.pixel = job, windows, tile, pixel
        self.meter, self.workers, self.scheduler = meter, workers, scheduler
        rows, cols = job.rows, job.cols
        self.stride = max(1, -(-max(rows, cols) // PREVIEW_SIDE))
        self.sampled = np.zeros((-(-rows // self.stride), -(-cols // self.stride)),
                                dtype=gray_dtype(job.calibration.g_max)) if preview else None
        self.tally = Tally(job.max_depth)

    def _gray_tiles(self, depth_queue: queue.Queue | None):
        for window, result in stream(self.job, self.windows, workers=self.workers,
                                     scheduler=self.scheduler):
            self.tally.add(result)
            assert result.gray is not None  # the job chooses levels
            if self.sampled is not None:
                _sample_into(self.sampled, mirrored(result.gray, self.job.mirror),
                             self.job.design_window(window), self.stride)
            if depth_queue is not None and result.depth is not None:
                depth_queue.put(result.depth.astype(np.float32))
            self.meter.step()
            yield result.gray

    def write(self, out, mask: str | Path, depth=None) -> None:
        """Write the mask (and ``depth``) into the output set ``out``."""
        from ..io.tiff import write_tiled_tiff

        job, tile, pixel = self.job, self.tile, self.pixel
        depth_queue: queue.Queue = queue.Queue(maxsize=4)
        writer = None
        if depth and job.keep_depth:
            writer = _thread_writer(out.part(depth), depth_queue, job.rows, job.cols, tile,
                                    pixel, True)
        try:
            write_tiled_tiff(out.part(mask), self._gray_tiles(depth_queue if writer else None),
                             shape=(job.rows, job.cols), dtype=gray_dtype(job.calibration.g_max),
                             tile=tile, pixel=pixel, force=True)
        finally:
            self.meter.close()
            if writer is not None:
                depth_queue.put(None)
                writer.join()
        if writer is not None and writer.error:
            raise writer.error
        if depth and not job.keep_depth:
            # A mirrored mask is written in another tile order than the depth map: second pass.
            depth_job = dataclasses.replace(job, mirror="none", keep_depth=True)
            tiles = (r.depth.astype(np.float32) for _, r in
                     stream(depth_job, self.windows, workers=self.workers,
                            scheduler=self.scheduler) if r.depth is not None)
            write_tiled_tiff(out.part(depth), tiles, shape=(job.rows, job.cols),
                             dtype=np.float32, tile=tile, pixel=pixel, force=True)


def provenance(settings, mask, *, gray_range: tuple[int, int], depth=None, preview=None,
               warnings=(), tile: int | None = None, hashed=None) -> dict:
    """What every sidecar records of a written mask: the recipe as given and resolved, the
    image, its orientation and the files beside it (deterministic: no times, no absolute
    paths). ``settings`` is a Recipe or a Sweep; ``hashed`` is the file holding the mask's
    bytes when it is not yet in place (default ``mask``)."""
    from .._version import __version__
    from ..io.sidecar import file_sha256

    rows, cols = settings.canvas.shape
    return {
        "graylitho_cad": __version__,
        "recipe_file": settings.source.name if settings.source else None,
        "recipe": settings.raw,
        "resolved": settings.resolved(),
        "image": {"file": Path(mask).name, "sha256": file_sha256(hashed or mask), "rows": rows,
                  "cols": cols, "bits": settings.bits, "pixel_um": settings.canvas.pixel,
                  "gray_min": gray_range[0], "gray_max": gray_range[1],
                  "layout": f"tiled BigTIFF, {tile} x {tile} px tiles" if tile else "strips"},
        "orientation": {"row0": "top (largest y)", "col0": "left (x = 0)",
                        "sample": "pixel centres: x = (c + 0.5) p, y = H - (r + 0.5) p",
                        "mirror": settings.mirror, "antialias": settings.antialias},
        "tone": settings.tone,
        "depth_file": Path(depth).name if depth else None,
        "preview_file": Path(preview).name if preview else None,
        "warnings": list(warnings),
    }


def sidecar_payload(recipe: Recipe, scene: Scene, calibration: Calibration, mask, *,
                    gray_range: tuple[int, int], depth=None, preview=None,
                    warnings: Sequence[str] = (), tile: int | None = None, hashed=None,
                    prediction: Prediction | None = None, predicted=None) -> dict:
    """The sidecar of a rendered recipe: its :func:`provenance`, calibration, scene and
    predicted error."""
    return {
        **provenance(recipe, mask, gray_range=gray_range, depth=depth, preview=preview,
                     warnings=warnings, tile=tile, hashed=hashed),
        "calibration": calibration.describe(),
        "polarity": recipe.polarity,
        "scene": {"shapes": len(scene.items), "unique_meshes": scene.unique_meshes(),
                  "triangles": sum(i.triangle_count() for i in scene.items),
                  "tolerance_um": recipe.tolerance},
        "prediction": None if prediction is None else prediction.to_dict(),
        "predicted_file": Path(predicted).name if predicted else None,
    }


def _sample_into(sampled: np.ndarray, gray: np.ndarray, window: Window, stride: int) -> None:
    """Copy the pixels of ``gray`` (design window) whose indices are multiples of ``stride``."""
    r_first = -(-window.r0 // stride) * stride
    c_first = -(-window.c0 // stride) * stride
    block = gray[r_first - window.r0::stride, c_first - window.c0::stride]
    sampled[r_first // stride:r_first // stride + block.shape[0],
            c_first // stride:c_first // stride + block.shape[1]] = block


def _thread_writer(path, source, rows, cols, tile, pixel, force):
    """Write float32 tiles taken from ``source`` (ended by None) into a tiled BigTIFF, in a
    thread, so that one pass over the tiles feeds both the mask and the depth map."""
    import threading

    from ..io.tiff import write_tiled_tiff

    ended = threading.Event()  # the producer's None was taken: nothing more will come

    def tiles():
        while (item := source.get()) is not None:
            yield item
        ended.set()

    class Writer(threading.Thread):
        error = None

        def run(self):
            try:
                write_tiled_tiff(path, tiles(), shape=(rows, cols), dtype=np.float32, tile=tile,
                                 pixel=pixel, force=force)
            except BaseException as error:  # re-raised in the main thread
                self.error = error
                while not ended.is_set() and source.get() is not None:
                    pass  # drain, so the producer never blocks (until its None)

    writer = Writer(daemon=True)
    writer.start()
    return writer
