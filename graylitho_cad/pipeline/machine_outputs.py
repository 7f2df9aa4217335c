"""A rendering written for a machine: pre-flight against its profile, then one mask or its
exposure fields (``STEM_rRR_cCC.EXT`` and ``STEM.fields.csv``) with a sidecar.

The recipe's ``machine:`` (or ``--machine``) names the profile; ``fields:`` asks for a split (and
so does a canvas larger than the machine's frame). The split works on the rendered, unmirrored gray
levels; each field file is then mirrored as the recipe asks, like a single mask.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..design.recipe import Recipe
from ..errors import MachineError, UsageError
from ..geometry.cache import DiskCache
from ..machines.fields import FieldGrid, manifest_text, plan_fields, split_fields
from ..machines.preflight import check_limits
from ..machines.profile import MachineProfile, load_machine
from ..progress import meter
from .rendering import Rendering
from .results import Sidecar

if TYPE_CHECKING:
    from ..exposure.psf.spread import PSF
    from .render_recipe import DaskClient



def machine_for(settings, override: str | None = None) -> MachineProfile | None:
    """The profile a recipe (or sweep) names, or ``override`` (``--machine``) if given; None
    without either. A recipe's path is relative to the recipe; errors name its line."""
    if override:
        return load_machine(override, base_dir=Path.cwd(), where="machine")
    if not settings.machine:
        return None
    base = settings.source.parent if settings.source else None
    return load_machine(settings.machine, base_dir=base, where=settings.machine_where)


def field_grid_for(recipe, profile: MachineProfile | None) -> FieldGrid | None:
    """The exposure fields of a recipe on a machine: asked for with ``fields:``, or needed
    because the canvas is larger than the frame; None when the canvas is one mask."""
    rows, cols = recipe.canvas.shape
    wanted = recipe.fields is not None
    if profile is None or profile.frame is None:
        if wanted:
            where = f"{recipe.source}: " if recipe.source else ""
            raise MachineError(f"{where}fields: needs a machine whose profile states its frame "
                               f"(machine: NAME in the recipe, or machine=)")
        return None
    fcols, frows = profile.frame
    if not wanted and cols <= fcols and rows <= frows:
        return None
    overlap = float(recipe.fields.overlap if recipe.fields else 0.0)
    try:
        return plan_fields((rows, cols), profile.frame, overlap=overlap, pixel=recipe.canvas.pixel)
    except MachineError as error:
        where = f"{recipe.source}: " if recipe.source else ""
        raise MachineError(f"{where}{profile.label()}: {error}") from None


def field_paths(mask: str | os.PathLike, grid: FieldGrid) -> tuple[list[Path], Path]:
    """Every field file the grid can write, and the manifest ``STEM.fields.csv``."""
    mask = Path(mask)
    names = [mask.with_name(f"{mask.stem}_r{r:02d}_c{c:02d}{mask.suffix}")
             for r in range(grid.counts[0]) for c in range(grid.counts[1])]
    return names, mask.with_name(f"{mask.stem}.fields.csv")


def check_machine_outputs(mask, grid: FieldGrid | None, *, depth=None, preview=None,
                          profile_plot=None, force: bool = False) -> None:
    """Refuse, before any work, outputs that exist (without ``force``) or clash."""
    from ..io.atomic import check_outputs_writable
    from ..io.mask_file import mask_format
    from .render_recipe import check_outputs, sidecar_path

    if grid is None:
        check_outputs(mask, depth=depth, preview=preview, force=force)
        extra = [profile_plot] if profile_plot else []
    else:
        mask_format(mask)
        files, manifest = field_paths(mask, grid)
        extra = [*files, manifest, sidecar_path(mask),
                 *(p for p in (depth, preview, profile_plot) if p)]
    if extra:
        check_outputs_writable(extra, force=force, names="the masks, manifest, sidecar, depth "
                                                         "map, preview and profile plot")


def preflight(recipe, gray: np.ndarray, mask, profile: MachineProfile,
              grid: FieldGrid | None) -> None:
    """Every limit of ``profile`` the rendered mask (or each of its fields) breaks, at once.
    ``recipe`` is the Recipe or Sweep, ``gray`` its rendered levels."""
    from ..io.mask_file import mask_format

    lit = gray[gray > 0]
    rows, cols = grid.frame if grid is not None else gray.shape
    check_limits(profile, what=f"{Path(mask).name}" + (" (each field)" if grid else ""),
                 rows=rows, cols=cols, pixel=recipe.canvas.pixel, bits=8 * gray.itemsize,
                 gray_low=int(lit.min()) if lit.size else None,
                 gray_high=int(gray.max()) if gray.size else None,
                 file_format=mask_format(mask), mirror=recipe.mirror)


def write_fields(rendering, mask, profile: MachineProfile, grid: FieldGrid, *, depth=None,
                 preview=None, force: bool = False,
                 extra: dict[Path, bytes] | None = None) -> Sidecar:
    """Split the rendering into exposure fields and write them, the manifest and the sidecar
    (and the whole design's depth map and preview, and the files of ``extra`` {path: bytes},
    if asked) as one :class:`~graylitho_cad.io.commit.OutputSet`: the manifest stands for the
    mask, the field files are its companions, and field files of an older set that this one
    does not write (fields now black, or beyond a smaller grid) are removed. Returns the
    sidecar's content."""
    from ..exposure.mask import mirrored
    from ..io.commit import OutputSet
    from ..io.mask_file import write_mask
    from ..io.sidecar import file_sha256, write_sidecar
    from ..io.tiff import write_tiff
    from .render_recipe import sidecar_path, sidecar_payload

    recipe, calibration = rendering.recipe, rendering.calibration
    mask = Path(mask)
    pixel = recipe.canvas.pixel
    fields = split_fields(rendering.gray, grid, profile.response(calibration.g_max))
    lows = [int(f.gray[f.gray > 0].min()) for f in fields if not f.black]
    if lows:  # blending shares levels out: the fields' lowest level may be below the design's
        check_limits(profile, what=f"{mask.name} (the blended fields)", rows=grid.frame[0],
                     cols=grid.frame[1], pixel=pixel, bits=8 * rendering.gray.itemsize,
                     gray_low=min(lows))
    _, manifest = field_paths(mask, grid)
    written = [(f, mask.with_name(f.name(mask.stem, mask.suffix))) for f in fields
               if not f.black]
    kept = {p for _, p in written}
    stale = [p for p in _field_files_on_disk(mask) if p not in kept]
    extra = {Path(p): data for p, data in (extra or {}).items()}
    with OutputSet(manifest, sidecar=sidecar_path(mask), others=[*kept, depth, preview, *extra],
                   removed=stale, force=force) as out:
        for path, data in extra.items():
            out.part(path).write_bytes(data)
        with meter("writing exposure fields", len(written), unit="field") as progress:
            for f, path in written:
                write_mask(out.part(path), mirrored(f.gray, recipe.mirror), pixel=pixel,
                           force=True, name=path.stem, rules=profile.writer_rules())
                progress.step()
        out.part(manifest).write_bytes(
            manifest_text(fields, stem=mask.stem, suffix=mask.suffix).encode())
        if depth:
            write_tiff(out.part(depth), rendering.depth.astype(np.float32), pixel=pixel,
                       force=True)
        if preview:
            _preview(rendering, out.part(preview), force=True, fields=grid.rects())
        payload = sidecar_payload(recipe, rendering.scene, calibration, manifest,
                                  gray_range=(int(rendering.gray.min()),
                                              int(rendering.gray.max())),
                                  depth=depth, preview=preview, warnings=rendering.warnings,
                                  hashed=out.part(manifest))
        rows, cols = rendering.gray.shape
        payload["image"] = {
            "file": None, "rows": rows, "cols": cols, "bits": recipe.bits, "pixel_um": pixel,
            "gray_min": int(rendering.gray.min()), "gray_max": int(rendering.gray.max()),
            "layout": f"{grid.counts[0]} x {grid.counts[1]} exposure fields of "
                      f"{grid.frame[1]} x {grid.frame[0]} px"}
        payload["fields"] = {
            "manifest": manifest.name, "sha256": file_sha256(out.part(manifest)),
            "rows": grid.counts[0], "cols": grid.counts[1],
            "frame_px": [grid.frame[1], grid.frame[0]], "overlap_um": grid.overlap * pixel,
            "blend": recipe.fields.blend if recipe.fields else "linear",
            "files": [{"file": p.name, "row": f.row, "col": f.col, "x": f.x, "y": f.y,
                       "sha256": file_sha256(out.part(p))} for f, p in written],
            "skipped_black": [f.name(mask.stem, mask.suffix) for f in fields if f.black]}
        payload["machine"] = profile.describe()
        write_sidecar(out.part(sidecar_path(mask)), payload, force=True)
    return Sidecar.of(sidecar_path(mask), payload)


def _field_files_on_disk(mask: Path) -> list[Path]:
    """The files beside ``mask`` named like its exposure fields (``STEM_rRR_cCC.EXT``)."""
    import re

    pattern = re.compile(rf"{re.escape(mask.stem)}_r\d{{2,}}_c\d{{2,}}{re.escape(mask.suffix)}")
    try:
        names = sorted(os.listdir(mask.parent))
    except OSError:
        return []
    return [mask.with_name(n) for n in names if pattern.fullmatch(n)]


def _preview(rendering, preview, *, force: bool, fields=()) -> None:
    from ..io.preview import write_preview

    recipe, calibration = rendering.recipe, rendering.calibration
    name = recipe.source.name if recipe.source else "recipe"
    write_preview(preview, rendering.gray, pixel=recipe.canvas.pixel, force=force,
                  g_max=calibration.g_max, level_table=calibration.level_table(),
                  depth=rendering.depth, calibration=calibration.describe(),
                  max_depth=recipe.max_depth, reach=calibration.max_reach, fields=fields,
                  title=f"{name}: {recipe.polarity}, max_depth {recipe.max_depth:g} µm, "
                        f"mirror {recipe.mirror} (preview shows the unmirrored design)")


@dataclass(frozen=True)
class MachineRendering:
    """A rendering for a machine: checked against its profile when written, and split into
    exposure fields when the recipe asks (``fields:``) or the canvas is larger than the
    machine's frame (see :func:`render_fields`).

    Attributes
    ----------
    rendering : Rendering
        The whole design's render (design orientation, before ``mirror``).
    machine : MachineProfile or None
        The profile it is written for (None: a plain mask).
    grid : FieldGrid or None
        The exposure fields it is split into (None: one mask).
    """

    rendering: Rendering
    machine: MachineProfile | None
    grid: FieldGrid | None

    def check(self, path: str | Path) -> None:
        """Refuse, at once, every limit of the machine the mask written as ``path`` (or each of
        its fields) breaks (nothing without a machine)."""
        if self.machine is not None:
            preflight(self.rendering.recipe, self.rendering.gray, path, self.machine,
                      self.grid)

    def write(self, path: str | Path, *, depth: str | Path | None = None,
              preview: str | Path | None = None,
              predicted: str | Path | None = None,
              preview_region: tuple[float, float, float, float] | None = None,
              force: bool = False, extra: dict[Path, bytes] | None = None) -> Sidecar:
        """Check the mask against the machine (:meth:`check`), then write it as
        ``graylitho render --machine`` does, as one set: with exposure fields, the field files
        ``STEM_rRR_cCC.EXT``, the manifest ``STEM.fields.csv`` and the sidecar (and the whole
        design's ``depth`` map and ``preview``, and the files of ``extra`` {path: bytes}, such as
        a profile's plot); else the mask as
        :meth:`Rendering.write <graylitho_cad.pipeline.rendering.Rendering.write>` writes it,
        its polygons bound by the machine's writer rules, the sidecar naming the machine.

        Raises
        ------
        MachineError
            The mask breaks a limit of the machine.
        UsageError
            ``predicted`` or ``preview_region`` asked of a design split into fields.
        OutputExistsError
            An output exists and ``force`` is False, or an output is an input.
        """
        from .outputs import write_outputs

        grid, profile, rendering = self.grid, self.machine, self.rendering
        if grid is not None and (predicted or preview_region):
            raise UsageError("predicted= and preview_region= work on one mask; a design split "
                             "into exposure fields is predicted field by field with graylitho "
                             "simulate")
        check_machine_outputs(path, grid, depth=depth, preview=preview, force=force)
        self.check(path)
        if grid is not None:
            assert profile is not None  # fields need a machine's frame
            return write_fields(rendering, path, profile, grid, depth=depth, preview=preview,
                                force=force, extra=extra)

        def amend(payload: dict, _part) -> None:
            if profile is not None:  # the sidecar also names the machine checked against
                payload["machine"] = profile.describe()

        return write_outputs(rendering, path, depth=depth, preview=preview, predicted=predicted,
                             preview_region=preview_region, force=force, amend=amend,
                             rules=profile.writer_rules() if profile is not None else None,
                             extra=extra)


def machine_plan(recipe: Recipe, machine: MachineProfile | str | None = None
                 ) -> tuple[MachineProfile | None, FieldGrid | None]:
    """The profile a render for a machine uses (``machine``, a profile or its name or path;
    else the recipe's ``machine``), checked complete, and the exposure fields it splits into
    (None: one mask)."""
    profile = machine if isinstance(machine, MachineProfile) else machine_for(recipe, machine)
    if profile is not None:
        profile.require_complete()
    return profile, field_grid_for(recipe, profile)


def render_fields(recipe: Recipe, *, machine: MachineProfile | str | None = None,
                  keep: tuple[str, ...] = ("depth",),
                  psf: str | Mapping[str, object] | PSF | None = None,
                  correct: bool | None = None, workers: int = 1,
                  scheduler: str | DaskClient | None = None,
                  cache: bool | DiskCache = True) -> MachineRendering:
    """Render a recipe for a machine: through its gray response and point spread, then split
    into exposure fields when the recipe asks (``fields:``) or its canvas is larger than the
    machine's frame; ``.write(path)`` checks it against the machine's limits and writes it as
    ``graylitho render --machine`` does.

    Parameters
    ----------
    recipe : Recipe
    machine : MachineProfile or str, optional
        The profile, or its name or path (overrides the recipe's ``machine``; without either,
        a plain render).
    keep : tuple of "heights", "depth", "predicted"
        The maps to keep (see :func:`~graylitho_cad.pipeline.render_recipe.render`); a depth
        map or preview written needs ``"depth"``.
    psf, correct, workers, scheduler, cache
        As for :func:`~graylitho_cad.pipeline.render_recipe.render`.

    Raises
    ------
    MachineError
        ``fields:`` without a machine that states its frame, or fields that do not fit it.
    UsageError
        ``correct`` asked of a design split into exposure fields.
    """
    from .render_recipe import render

    profile, grid = machine_plan(recipe, machine)
    if grid is not None and correct:
        raise UsageError("correct=True works on one mask; a design split into exposure "
                         "fields is predicted field by field with graylitho simulate")
    rendering = render(recipe, keep=keep, workers=workers, scheduler=scheduler, cache=cache,
                       psf=psf, machine=profile, correct=correct)
    return MachineRendering(rendering=rendering, machine=profile, grid=grid)
