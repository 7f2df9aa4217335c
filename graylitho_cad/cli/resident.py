"""Many renders in one process: ``graylitho render A.yaml B.yaml ... -o FOLDER``.

Imports, compiled kernels and meshes (:mod:`graylitho_cad.geometry.warm`) are paid for once.
Every recipe is read and every output checked before the first mask is written, so a bad
recipe or an existing output stops the batch with nothing written; a missing folder (``-o``, or
``--preview FOLDER/`` for one preview a recipe) is made then, inside an existing one.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def is_batch(recipes: list[str], output: str) -> bool:
    """Whether ``render`` was given several recipes, or a folder (existing, or ending in /)."""
    return len(recipes) > 1 or output.endswith(("/", "\\")) or Path(output).is_dir()


def batch_outputs(recipes: list[str], folder: str | Path) -> list[Path]:
    """``FOLDER/STEM.tif`` for each recipe; two recipes of one stem are refused."""
    from ..errors import UsageError

    folder = Path(folder)
    seen: dict[str, str] = {}
    for recipe in recipes:
        stem = Path(recipe).stem
        if stem in seen:
            raise UsageError(f"{seen[stem]} and {recipe} would both write {folder / stem}.tif; "
                             f"render them into different folders")
        seen[stem] = recipe
    return [folder / f"{Path(r).stem}.tif" for r in recipes]


def render_batch(args: argparse.Namespace, render_one) -> int:
    """Render every recipe of ``args.recipe`` into the folder ``args.output`` with
    ``render_one`` (the single-recipe handler), in this process."""
    from ..design.recipe import load_recipe
    from ..errors import OutputFolderError, UsageError
    from ..geometry.warm import WarmMeshes, keep_meshes
    from ..library.imports import LoadedFiles
    from ..pipeline.render_recipe import check_outputs

    previews = _batch_previews(args)
    single = [flag for flag, value in (
        ("--depth", args.depth), ("--preview", args.preview if previews is None else None),
        ("--predicted", getattr(args, "predicted", None)),
        ("--relief", getattr(args, "relief", None)),
        ("--predicted-relief", getattr(args, "predicted_relief", None)),
        ("--profile", getattr(args, "profile", None))) if value]
    if single:
        one = len(single) == 1
        names = "names one file" if one else "name one file each"
        raise UsageError(f"{' and '.join(single)} {names}"
                         f": render one recipe at a time to write {'it' if one else 'them'}"
                         + (" (a --preview FOLDER/ gets FOLDER/STEM.png each)"
                            if "--preview" in single else ""))
    folder = Path(args.output)
    folders = [folder] + ([previews] if previews is not None else [])
    for made in folders:
        if not made.is_dir() and not made.parent.is_dir():
            raise OutputFolderError(f"folder {made.parent} does not exist: create it first "
                                    f"(mkdir -p {made})")
    masks = batch_outputs(args.recipe, folder)
    shown = [None] * len(masks) if previews is None else \
        [previews / f"{Path(r).stem}.png" for r in args.recipe]
    for mask, preview in zip(masks, shown):
        if mask.parent.is_dir():
            check_outputs(mask, preview=preview, force=args.force)
    files = LoadedFiles()  # the files named, read and parsed once for the whole batch
    # Each recipe is read once: checked here, rendered below as it was checked.
    parsed = [load_recipe(recipe, files=files) for recipe in args.recipe]
    for made in folders:  # every recipe read and every output free: now the folders
        if not made.is_dir():
            made.mkdir()
            print(f"render: created folder {made}")
    with keep_meshes(WarmMeshes()):  # this command owns the stores
        for recipe, loaded, mask, preview in zip(args.recipe, parsed, masks, shown):
            status = render_one(argparse.Namespace(**{**vars(args), "recipe": recipe,
                                                      "output": str(mask),
                                                      "preview": None if preview is None
                                                      else str(preview),
                                                      "loaded_files": files,
                                                      "loaded_recipe": loaded}))
            if status:
                return status
    return 0


def _batch_previews(args: argparse.Namespace) -> Path | None:
    """The folder of a batch's previews, ``--preview FOLDER/`` (existing, or ending in /), each
    ``FOLDER/STEM.png``; None otherwise."""
    preview = args.preview
    if not preview:
        return None
    if preview.endswith(("/", "\\")) or Path(preview).is_dir():
        return Path(preview)
    return None
