"""Calibration chips for a machine: each chip fits one frame, as many chips as the levels need.

The machine gives the pixel (its objective's), the canvas (its frame) and the largest level (its
gray range). The squares are laid out as :func:`~graylitho_cad.exposure.calibration.chip.make_chip`
does, with
each square's level printed inside it at gray 0; when the levels do not fit in one frame they are
dealt, in order, to chips 1, 2, ... of one frame each (``CHIP_1.tif``, ``CHIP_2.tif``, ...), each
with its own orientation mark, manifest and sidecar.
"""

from __future__ import annotations

import math

from ..errors import MachineError
from ..exposure.calibration.chip import Chip, default_levels, make_chip
from .profile import MachineProfile


def frame_capacity(profile: MachineProfile, *, size: float, gap: float, pixel: float) -> int:
    """How many squares (besides the mark) one frame holds."""
    if profile.frame is None:
        raise MachineError(f"{profile.label()} states no frame; a chip for it needs one")
    fcols, frows = profile.frame
    pitch = (size + gap) / pixel
    cols = max(int(round((fcols - gap / pixel) // pitch)), 0)
    rows = max(int(round((frows - gap / pixel) // pitch)), 0)
    return cols * rows - 1


def machine_chips(profile: MachineProfile, *, count: int | None = None,
                  levels: list[int] | None = None, size: float = 100.0, gap: float = 20.0,
                  pixel: float | None = None, order: str = "ascending",
                  seed: int = 0, response: list[int] | None = None) -> list[Chip]:
    """The chips, one frame each, that carry ``levels`` (by default ``count`` levels, 50, from 1
    to 150, or to the machine's highest level if lower), dealt in order to as few frames as hold
    them, as evenly as possible.

    Parameters
    ----------
    pixel : float, optional
        Overrides the objective's pixel (µm); needed when the profile states none.
    response : list of int, optional
        Levels of response cells (see :func:`~graylitho_cad.exposure.calibration.chip.make_chip`);
        the
        squares and the cells must then fit in one frame, to be exposed and developed together.

    >>> from graylitho_cad.machines.profile import load_machine
    >>> [len(c.squares) for c in machine_chips(load_machine("smartprint-uv-x10"))]
    [25, 25]
    """
    profile.require_complete()
    if not size > 0:
        raise MachineError(f"chip: size={size:g} must be > 0")
    if not gap >= 0:
        raise MachineError(f"chip: gap={gap:g} must be >= 0")
    if profile.frame is None:
        raise MachineError(f"{profile.label()} states no frame; a chip for it needs one")
    pixel = pixel if pixel is not None else profile.pixel
    if pixel is None:
        raise MachineError(f"{profile.label()} states no pixel size; give pixel=")
    g_max = profile.gray_range[1] if profile.gray_range else 255
    if levels is None:
        levels = default_levels(50 if count is None else count, 1,
                                g_max if response else min(150, g_max))
    elif count is not None and count != len(levels):
        raise MachineError(f"chip: count={count} does not match the {len(levels)} levels given")
    capacity = frame_capacity(profile, size=size, gap=gap, pixel=pixel)
    if capacity < 1:
        raise MachineError(f"chip: a {size:g} µm square with gap {gap:g} µm and the mark do not "
                           f"fit in the {profile.frame[0]} x {profile.frame[1]} px frame of "
                           f"{profile.label()}")
    levels = [int(v) for v in levels]
    if len(set(levels)) != len(levels):
        repeated = next(v for v in levels if levels.count(v) > 1)
        raise MachineError(f"chip: level {repeated} is given twice; levels must be distinct")
    if order in ("ascending", "descending"):
        levels = sorted(levels, reverse=order == "descending")
    elif order == "shuffled":
        import numpy as np

        levels = [levels[i] for i in np.random.default_rng(seed).permutation(len(levels))]
    if response:
        need = len(levels) + 3 * len(set(response))
        if need > capacity:
            raise MachineError(f"chip: {len(levels)} squares and {need - len(levels)} response "
                               f"cells do not fit in one frame of {profile.label()} ({capacity} "
                               f"cells of {size:g} µm with gap {gap:g} µm); the cells must be "
                               f"exposed with the squares: give fewer levels or smaller squares")
        return [make_chip(levels=levels, size=size, gap=gap, pixel=pixel,
                          canvas=(profile.frame[0] * pixel, profile.frame[1] * pixel),
                          order=order, seed=seed, g_max=g_max, labels=True, response=response)]
    n = math.ceil(len(levels) / capacity)
    per = math.ceil(len(levels) / n)
    canvas = (profile.frame[0] * pixel, profile.frame[1] * pixel)
    return [make_chip(levels=levels[k:k + per], size=size, gap=gap, pixel=pixel, canvas=canvas,
                      order=order, seed=seed, g_max=g_max, labels=True)
            for k in range(0, len(levels), per)]


def chip_paths(out, count: int, *, manifest=None, preview=None) -> list[dict]:
    """The files of each chip: ``tif``, ``manifest``, ``sidecar`` and ``preview`` (or None).
    One chip keeps the names given; several get ``_1``, ``_2``, ... before the suffix."""
    from pathlib import Path

    def numbered(path, k):
        path = Path(path)
        return path if count == 1 else path.with_name(f"{path.stem}_{k}{path.suffix}")

    out = Path(out)
    manifest = Path(manifest) if manifest else out.with_suffix(".csv")
    return [{"tif": numbered(out, k), "manifest": numbered(manifest, k),
             "sidecar": numbered(out.with_suffix(".json"), k),
             "preview": numbered(preview, k) if preview else None}
            for k in range(1, count + 1)]


def write_machine_chips(chips: list[Chip], profile: MachineProfile, out, *, manifest=None,
                        preview=None, force: bool = False) -> list[dict]:
    """Check every chip against the machine and every output, then write each chip's mask,
    manifest, sidecar JSON and (if asked) preview, all chips one committed set (the files of an
    earlier run under these names that this one does not write are removed in the same commit).
    Returns the file sets."""
    import numpy as np

    from .._version import __version__
    from ..exposure.calibration.chip import chip_family, response_manifest_path, write_chip_parts
    from ..io.atomic import check_outputs_writable
    from ..io.commit import OutputSet
    from ..io.mask_file import mask_format
    from ..io.preview import write_preview
    from ..io.sidecar import file_sha256, write_sidecar
    from .preflight import check_limits

    paths = chip_paths(out, len(chips), manifest=manifest, preview=preview)
    for chip, files in zip(chips, paths):
        rows, cols = chip.image.shape
        lit = chip.image[chip.image > 0]
        check_limits(profile, what=files["tif"].name, rows=rows, cols=cols, pixel=chip.pixel,
                     bits=8 * chip.image.itemsize, gray_low=int(lit.min()),
                     gray_high=int(chip.image.max()), file_format=mask_format(files["tif"]))
    responses = [response_manifest_path(files["manifest"])
                 for chip, files in zip(chips, paths) if chip.cells]
    check_outputs_writable([*(p for files in paths for p in files.values() if p), *responses],
                           force=force, names="the chip masks, manifests, sidecars and previews")
    keep = {p for files in paths for p in files.values() if p} | set(responses)

    def stale() -> list:
        return [p for p in chip_family(out, manifest, preview) if p not in keep]

    check_outputs_writable(stale(), force=force, names="the files of an earlier chip")
    with OutputSet(paths[0]["tif"], masks=[f["tif"] for f in paths[1:]], sidecar=None,
                   sidecars=[f["sidecar"] for f in paths],
                   others=[*(f[k] for f in paths for k in ("manifest", "preview")), *responses],
                   removed=stale, force=force) as out_set:
        for chip, files in zip(chips, paths):
            write_chip_parts(chip, out_set, files["tif"], files["manifest"])
        for k, (chip, files) in enumerate(zip(chips, paths), start=1):
            if files["preview"]:
                g = np.arange(chip.g_max + 1)
                write_preview(out_set.part(files["preview"]), chip.image, pixel=chip.pixel,
                              force=True, g_max=chip.g_max, level_table=(g, g),
                              depth=block_mean(chip.image) if chip.cells else None,
                              quantity="gray level" + (" (mean of 2 x 2 px)" if chip.cells
                                                       else ""), unit="",
                              colour_top=max([s.gray for s in chip.squares]
                                             + [c.gray for c in chip.cells]),
                              labels=chip_labels(chip),
                              title=f"calibration chip {k} of {len(chips)} for {profile.name}: "
                                    f"colour = gray level (no calibration yet); each square's "
                                    f"level printed in it at gray 0"
                                    + ("; response cells: level x the fraction of pixels lit, "
                                       "coloured by their mean level" if chip.cells else ""))
            rows, cols = chip.image.shape
            payload = {
                "graylitho_cad": __version__,
                "chip": {"number": k, "of": len(chips), "file": files["tif"].name,
                         "sha256": file_sha256(out_set.part(files["tif"])), "rows": rows,
                         "cols": cols, "pixel_um": chip.pixel, "g_max": chip.g_max,
                         "canvas_um": list(chip.canvas), "grid": list(chip.grid),
                         "mark_um": list(chip.mark)},
                "labels": {"font": "5 x 7 dots (graylitho_cad.design.labels)", "gray": 0,
                           "stroke_px": chip.label_stroke,
                           "place": "top-left corner of each square, two dots in"},
                "manifest_file": files["manifest"].name,
                "preview_file": files["preview"].name if files["preview"] else None,
                "squares": [{"id": s.id, "gray": s.gray, "x": s.x, "y": s.y, "size": s.size}
                            for s in chip.squares],
                **({"response_cells": [{"id": c.id, "gray": c.gray, "coverage": c.coverage,
                                        "x": c.x, "y": c.y, "size": c.size} for c in chip.cells],
                    "response_manifest_file": response_manifest_path(files["manifest"]).name}
                   if chip.cells else {}),
                "machine": profile.describe(),
                "orientation": {"row0": "top (largest y)", "col0": "left (x = 0)",
                                "mark": "L at gray g_max in the top-left cell"},
            }
            write_sidecar(out_set.part(files["sidecar"]), payload, force=True)
    return paths


def chip_labels(chip) -> list[tuple[float, float, str, float]]:
    """The preview's label of each square ("gray G") and response cell ("G x 1/2": its level
    and the fraction of its pixels lit), centred in it, with its width (a label wider than its
    cell is left out of the preview; the sidecar lists every value)."""
    from fractions import Fraction

    out = [(s.x, s.y, f"gray {s.gray}", s.size) for s in chip.squares]
    out += [(c.x, c.y, f"{c.gray} x {Fraction(c.coverage).limit_denominator(4)}", c.size)
            for c in chip.cells]
    return out


def block_mean(image):
    """The mean of each 2 x 2 block of pixels (the last row and column repeated): a response
    cell's pattern, whatever its phase, shows as its level times the fraction lit, a colour of
    the bar, not as stripes that beat with the screen."""
    import numpy as np

    padded = np.pad(image.astype(np.float64), ((0, 1), (0, 1)), mode="edge")
    return (padded[:-1, :-1] + padded[1:, :-1] + padded[:-1, 1:] + padded[1:, 1:]) / 4
