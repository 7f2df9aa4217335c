"""What every kind of ``graylitho render`` shares: the recipe read, the cache passed in, the lines
printed on success."""

from __future__ import annotations

import argparse


def disk_cache(args: argparse.Namespace):
    """The tessellation cache of a command, resolved here, once, from the environment (False
    with ``--no-cache``), and passed to the render."""
    from ..geometry.cache import DiskCache

    return False if args.no_cache else DiskCache.from_environment()


def load_for(args: argparse.Namespace):
    """The recipe of ``args``, handed to ``args.after_parse`` (when set: ``watch`` refuses a
    recipe saved while it was read) before anything is rendered; its files are read into
    ``args.loaded_files`` when set (the store of a command that renders many recipes), and
    ``args.loaded_recipe`` is the recipe itself when that command has read it already."""
    from ..design.recipe import load_recipe

    recipe = getattr(args, "loaded_recipe", None) or \
        load_recipe(args.recipe, files=getattr(args, "loaded_files", None))
    check = getattr(args, "after_parse", None)
    if check is not None:
        check(recipe)
    return recipe


def split_line(sidecar: dict) -> str | None:
    """One line on the polygons a GDSII or DXF writer fractured (None if it split none)."""
    for fmt in ("gds", "oasis", "dxf"):
        split = (sidecar.get(fmt) or {}).get("split")
        if split and split["polygons"]:
            return (f"split {split['polygons']} polygon{'s' * (split['polygons'] > 1)} into "
                    f"{split['pieces']} pieces along pixel grid lines (at most "
                    f"{sidecar[fmt]['max_vertices'] or 'any number of'} vertices each"
                    f"{', no holes' if fmt == 'dxf' else ''}; listed in the sidecar)")
    return None


def prediction_line(prediction: dict | None) -> str:
    """One line of the predicted depth error (and the correction's gain) for the terminal."""
    if not prediction:
        return "predicted: not computed"
    parts = []
    for key, what in (("without_blur", "as written"), ("with_blur", "with psf")):
        stats = prediction.get(key)
        if stats:
            parts.append(f"{what} RMS {stats['rms_um']:.3g} µm, max {stats['max_abs_um']:.3g} "
                         f"µm, {100 * stats['fraction_off']:.2g} % of pixels off by > 5 %")
    correction = prediction.get("correction")
    if correction:
        parts.append(f"corrected: RMS {correction['before']['rms_um']:.3g} -> "
                     f"{correction['after']['rms_um']:.3g} µm")
    return "predicted depth error: " + "; ".join(parts)
