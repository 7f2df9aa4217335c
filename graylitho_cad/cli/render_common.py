"""What every kind of ``graylitho render`` shares: the recipe read, the cache passed in, the lines
printed on success; and ``--psf``, which every command that predicts exposure reads alike."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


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


def split_line(sidecar) -> str | None:
    """One line on the polygons a GDSII or DXF writer fractured (None if it split none);
    ``sidecar`` is a :class:`~graylitho_cad.pipeline.results.Sidecar` or its content."""
    for fmt in ("gds", "oasis", "dxf"):
        split = (sidecar.get(fmt) or {}).get("split")
        if split and split["polygons"]:
            return (f"split {split['polygons']} polygon{'s' * (split['polygons'] > 1)} into "
                    f"{split['pieces']} pieces along pixel grid lines (at most "
                    f"{sidecar[fmt]['max_vertices'] or 'any number of'} vertices each"
                    f"{', no holes' if fmt == 'dxf' else ''}; listed in the sidecar)")
    return None


def prediction_line(prediction) -> str:
    """One line of the predicted depth error (and the correction's gain) for the terminal;
    ``prediction`` is a :class:`~graylitho_cad.pipeline.results.Prediction`, a sidecar's
    ``prediction`` as read from its JSON, or None."""
    if not prediction:
        return "predicted: not computed"
    if not hasattr(prediction, "without_blur"):  # a sidecar's JSON
        from ..pipeline.results import Prediction

        prediction = Prediction.from_dict(prediction)
    parts = []
    for stats, what in ((prediction.without_blur, "as written"),
                        (prediction.with_blur, "with psf")):
        if stats:
            parts.append(f"{what} RMS {stats.rms:.3g} µm, max {stats.max_abs:.3g} "
                         f"µm, {100 * stats.fraction_off:.2g} % of pixels off by > 5 %")
    correction = prediction.correction
    if correction:
        parts.append(f"corrected: RMS {correction.before.rms:.3g} -> "
                     f"{correction.after.rms:.3g} µm")
    return "predicted depth error: " + "; ".join(parts)


def psf_argument(text: str) -> Any:
    """The ``psf:`` value the text of ``--psf`` stands for: every PSF a recipe's ``psf:``
    takes.

    The shorthand (``'gaussian 1.5 um'``, and ``none``) is returned as it is; a mapping written
    as in YAML (``'{kind: sum, terms: [{weight: 0.85, kind: gaussian, sigma: 1.3}, ...]}'``,
    lorentzian, image) as the mapping; a ``.yaml`` file as the mapping it holds (alone or under
    ``psf:``), its image paths relative to the file. It is validated where it is used, by the
    recipe's own models (:mod:`graylitho_cad.exposure.psf.spec`), so a bad one is refused in
    the same words as in a recipe.

    >>> psf_argument("gaussian 1.5 um")
    'gaussian 1.5 um'
    >>> psf_argument("{kind: lorentzian, gamma: 0.8, radius: 6}")
    {'kind': 'lorentzian', 'gamma': 0.8, 'radius': 6}
    """
    import yaml

    stripped = text.strip()
    if stripped.startswith("{"):
        try:
            value = yaml.safe_load(stripped)
        except yaml.YAMLError as error:
            mark = getattr(error, "problem_mark", None)
            at = f" at column {mark.column + 1}" if mark is not None else ""
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a YAML mapping{at} (write it as in a recipe: "
                f"'{{kind: gaussian, sigma: 1.5}}')") from None
        return value
    path = Path(stripped)
    if stripped.endswith((".yaml", ".yml")):
        if not path.is_file():
            raise argparse.ArgumentTypeError(f"psf file {stripped} does not exist")
        try:
            value = yaml.safe_load(path.read_text(encoding="utf-8"))
        except (yaml.YAMLError, UnicodeDecodeError, OSError):
            raise argparse.ArgumentTypeError(f"psf file {stripped} is not readable YAML") \
                from None
        if isinstance(value, dict) and set(value) == {"psf"}:
            value = value["psf"]
        if isinstance(value, dict) and isinstance(value.get("file"), str):
            value = {**value, "file": str(path.parent / value["file"])}
        if isinstance(value, dict) and isinstance(value.get("terms"), list):
            value = {**value, "terms": [
                {**t, "file": str(path.parent / t["file"])}
                if isinstance(t, dict) and isinstance(t.get("file"), str) else t
                for t in value["terms"]]}
        return value
    return text
